"""Joint-range inequality: keep joints inside a sub-range ``[lower, upper]`` of their limits.

Rows (one per selected joint), velocity dampers:
``gain * (lower_i - q_i) <= qdot_i <= gain * (upper_i - q_i)`` [rad/s or m/s]. Inside the range
the row allows motion toward the middle freely and toward a side at most exponentially; outside
it the joint may only move back (the violated side has the wrong sign).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from controller.errors import InputError
from tasks import _common as c
from tasks.base import JointTask


class JointRangeTask(JointTask):
    """Damped inequality rows keeping the selected joints in ``[lower, upper]``.

    Args:
        name: task name.
        robot: the robot.
        lower: lower ends [rad or m], a number (every joint) or one per selected joint.
        upper: upper ends [rad or m], same form; ``lower < upper`` joint by joint.
        joints: joints, names or 1-based numbers; None = all.
        gain: damper gain [1/s], > 0 (0 would freeze the joints).

    No run-time targets; ``reset_target()`` does nothing.
    """

    kind = "inequality"
    target_fields: ClassVar[Mapping[str, int]] = {}

    def __init__(
        self,
        name: str,
        robot: Any,
        *,
        lower: float | Sequence[float],
        upper: float | Sequence[float],
        joints: Sequence[str | int] | None = None,
        gain: float = 1.0,
    ) -> None:
        super().__init__(name, gain=c.number(gain, "gain", minimum=0.0, strict=True))
        self._select_joints(robot, c.joint_indices(robot, joints))
        k = self.joints.size
        self.lower = c.per_joint(lower, k, "lower")
        self.upper = c.per_joint(upper, k, "upper")
        if np.any(self.lower >= self.upper):
            i = int(np.argmax(self.lower >= self.upper))
            raise InputError("lower", "lower < upper for every joint",
                             f"joint {robot.joint_names[self.joints[i]]!r}: "
                             f"[{self.lower[i]}, {self.upper[i]}]")
        self.middle = 0.5 * (self.lower + self.upper)

    def error(self, robot: Any) -> np.ndarray:
        """``(lower + upper) / 2 - q`` on the selected joints [rad or m] (signed offset)."""
        return self.middle - robot.q[self.joints]

    def bounds(self, robot: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(gain (lower - q), gain (upper - q))`` [rad/s or m/s]."""
        q = robot.q[self.joints]
        return self.gain * (self.lower - q), self.gain * (self.upper - q)
