"""The key expressions of a node under its namespace ``<ns>`` (docs/node.md)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


class _Key:
    """A key under the node's namespace, read as an attribute of :class:`Keys`: ``<ns>/<suffix>``.

    Args:
        suffix: the key after ``<ns>/``.
        doc: what the key is for (the attribute's docstring, completed with the key).
    """

    def __init__(self, suffix: str, doc: str) -> None:
        self.suffix = suffix
        self.__doc__ = f"{doc}: ``<ns>/{suffix}``."

    def __get__(self, keys: Any, owner: Any = None) -> Any:
        return self if keys is None else f"{keys.namespace}/{self.suffix}"


@dataclass(frozen=True)
class Keys:
    """The key expressions of one node under ``namespace``."""

    namespace: str

    state = _Key("state/joints", "Key of the incoming joint states (JointState)")
    target_prefix = _Key("target/", "Prefix of the task target keys")
    cmd = _Key("cmd/joint_velocity", "Key of the outgoing joint-velocity commands (Command)")
    status = _Key("status", "Key of the outgoing status (Status)")
    config = _Key("config", "Key of the queryable that answers the JSON configuration")
    alive = _Key("alive", "Key of the liveliness token, present while the node runs")

    obstacle_prefix = _Key("obstacle/", "Prefix of the obstacle pose keys")

    def obstacle(self, name: str) -> str:
        """Key of the incoming poses (ObstaclePose) of obstacle ``name``: ``<ns>/obstacle/<name>``."""
        return f"{self.obstacle_prefix}{name}"

    def target(self, task: str) -> str:
        """Key of the incoming targets (Target) of the task ``task``: ``<ns>/target/<task>``."""
        return f"{self.target_prefix}{task}"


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
