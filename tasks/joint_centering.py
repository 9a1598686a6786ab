"""Joint-centering task: drive joints toward the middle of their position limits.

Rows (one per selected joint): ``qdot_i = gain * ((q_min_i + q_max_i) / 2 - q_i)`` [rad/s or m/s].
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from tasks import _common as c
from tasks.base import JointTask


class JointCenteringTask(JointTask):
    """Selected joints toward their mid-range.

    Args:
        name: task name.
        robot: the robot.
        joints: joints with finite position limits, names or 1-based numbers; None = every
            joint with finite limits.
        gain: gain on the distance from mid-range [1/s], >= 0.

    The limits are read from the robot at every evaluation. No run-time targets; ``reset_target()`` does nothing (mid-range is fixed).
    """

    target_fields: ClassVar[Mapping[str, int]] = {}

    def __init__(self, name: str, robot: Any, *, joints: Sequence[str | int] | None = None,
                 gain: float = 1.0) -> None:
        super().__init__(name, gain=c.check_gain(gain))
        self._select_joints(robot, c.limited_joints(robot, joints))

    def error(self, robot: Any) -> np.ndarray:
        """``(q_min + q_max) / 2 - q`` on the selected joints [rad or m]."""
        lo = robot.lower_position_limits[self.joints]
        hi = robot.upper_position_limits[self.joints]
        return 0.5 * (lo + hi) - robot.q[self.joints]
