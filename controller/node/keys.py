"""The key expressions of a node under its namespace ``<ns>`` (docs/node.md)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Keys:
    """The key expressions of one node under ``namespace``."""

    namespace: str

    @property
    def state(self) -> str:
        return f"{self.namespace}/state/joints"

    @property
    def target_prefix(self) -> str:
        return f"{self.namespace}/target/"

    def target(self, task: str) -> str:
        return f"{self.namespace}/target/{task}"

    @property
    def cmd(self) -> str:
        return f"{self.namespace}/cmd/joint_velocity"

    @property
    def status(self) -> str:
        return f"{self.namespace}/status"

    @property
    def config(self) -> str:
        return f"{self.namespace}/config"

    @property
    def alive(self) -> str:
        return f"{self.namespace}/alive"


def default_namespace(robot_name: str) -> str:
    """``redctl/<robot name>`` (characters zenoh keys do not allow become ``_``)."""
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in robot_name) or "robot"
    return f"redctl/{safe}"
