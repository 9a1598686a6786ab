"""The key expressions of a node under its namespace ``<ns>`` (docs/node.md)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Keys:
    """The key expressions of one node under ``namespace``."""

    namespace: str

    @property
    def state(self) -> str:
        """Key of the incoming joint states (JointState): ``<ns>/state/joints``."""
        return f"{self.namespace}/state/joints"

    @property
    def target_prefix(self) -> str:
        """Prefix of the task target keys: ``<ns>/target/``."""
        return f"{self.namespace}/target/"

    def target(self, task: str) -> str:
        """Key of the incoming targets (Target) of the task ``task``: ``<ns>/target/<task>``."""
        return f"{self.namespace}/target/{task}"

    @property
    def cmd(self) -> str:
        """Key of the outgoing joint-velocity commands (Command): ``<ns>/cmd/joint_velocity``."""
        return f"{self.namespace}/cmd/joint_velocity"

    @property
    def status(self) -> str:
        """Key of the outgoing status (Status): ``<ns>/status``."""
        return f"{self.namespace}/status"

    @property
    def config(self) -> str:
        """Key of the queryable that answers the JSON configuration: ``<ns>/config``."""
        return f"{self.namespace}/config"

    @property
    def alive(self) -> str:
        """Key of the liveliness token, present while the node runs: ``<ns>/alive``."""
        return f"{self.namespace}/alive"


#: what a namespace (key prefix) looks like, for messages
NAMESPACE_RULE = "chunks separated by '/', without * $ ? # or spaces"


def is_namespace(namespace: str) -> bool:
    """True when ``namespace`` is a key prefix: non-empty chunks separated by ``/``.

    No leading, trailing or double ``/``; no wildcard or special character (``* $ ? #``) and
    no space.
    """
    return bool(namespace) and not (any(c in namespace for c in "*$?# ")
                                    or namespace.startswith("/") or namespace.endswith("/")
                                    or "//" in namespace)


def default_namespace(robot_name: str) -> str:
    """``redctl/<robot name>`` (characters zenoh keys do not allow become ``_``)."""
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in robot_name) or "robot"
    return f"redctl/{safe}"
