"""Mid-range objective: ``H(q) = -1/(2k) sum_i ((q_i - qbar_i) / (q_max_i - q_min_i))^2``.

``qbar_i`` is the middle of joint i's position limits; the sum runs over the k selected joints.
``H <= 0``, and ``H = 0`` at mid-range. Gradient ``-(q_i - qbar_i) / (k (q_max_i - q_min_i)^2)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from tasks import _common as c
from tasks.base import Objective


class MidRangeObjective(Objective):
    """Distance from mid-range of the joint limits (to maximise), dimensionless.

    The limits are read from the robot at every evaluation (``robot.lower_position_limits``,
    ``robot.upper_position_limits``), so limits set after construction are honoured.

    Args:
        name: label.
        robot: the robot.
        joints: joints with finite position limits, names or 1-based numbers; None = every
            joint with finite limits.
        weight: scale of value and gradient, > 0.
    """

    def __init__(self, name: str, robot: Any, *, joints: Sequence[str | int] | None = None,
                 weight: float = 1.0) -> None:
        super().__init__(name, weight=c.check_weight(weight))
        self.joints = c.limited_joints(robot, joints)
        self._n = robot.n
        self._scale = self.weight / self.joints.size
        #: (lower, upper) arrays the constants below were derived from (compared by identity:
        #: a robot's limit arrays are read-only and replaced when the limits change)
        self._limits_of: tuple[Any, Any] | None = None
        self._slope = self._offset = np.zeros(0)
        every = self.joints.size == self._n and bool(np.all(self.joints == np.arange(self._n)))
        self._sel: Any = slice(None) if every else self.joints

    def _terms(self, robot: Any) -> tuple[np.ndarray, np.ndarray]:
        """((q - qbar) / range, 1 / range) on the selected joints, from the robot's limits now."""
        lo = robot.lower_position_limits[self.joints]
        hi = robot.upper_position_limits[self.joints]
        inv_range = 1.0 / (hi - lo)
        return (robot.q[self.joints] - 0.5 * (lo + hi)) * inv_range, inv_range

    def value(self, robot: Any) -> float:
        """H at the robot's current configuration (weighted, <= 0), from the limits now."""
        z, _ = self._terms(robot)
        return -0.5 * self._scale * float(z @ z)

    def gradient(self, robot: Any) -> np.ndarray:
        """Return dH/dq, a new (n,) array [1/rad or 1/m]: ``slope * q + offset`` per joint.

        On the selected joints (0 elsewhere), with ``slope = -w / (k range^2)``,
        ``offset = -slope * qbar``.
        """
        lo, hi = robot.lower_position_limits, robot.upper_position_limits
        cached = self._limits_of
        if cached is None or cached[0] is not lo or cached[1] is not hi or lo.flags.writeable \
                or hi.flags.writeable:
            sel = self.joints
            inv_range = 1.0 / (hi[sel] - lo[sel])
            self._slope = -self._scale * inv_range * inv_range
            self._offset = -self._slope * (0.5 * (lo[sel] + hi[sel]))
            self._limits_of = (lo, hi)
        if type(self._sel) is slice:  # every joint
            g = robot.q * self._slope
            g += self._offset
            return g
        g = np.zeros(self._n)
        g[self.joints] = self._slope * robot.q[self.joints] + self._offset
        return g
