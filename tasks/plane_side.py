"""Plane-side inequality: keep a point fixed on a link on one side of a plane.

Distance ``d = n . (p - origin)`` [m] (``n`` the unit normal, pointing to the allowed side).
One row, a velocity damper: ``n^T J_p qdot >= -gain * (d - margin)`` (upper side ``+inf``), so
the point may approach the plane ``d = margin`` at most exponentially and is pushed back when
``d < margin``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from tasks import _common as c
from tasks.base import Task


class PlaneSideTask(Task):
    """``n . (p - origin) >= margin`` for a point on a link, as a damped inequality row.

    Args:
        name: task name.
        robot: the robot.
        normal: (3,) plane normal, towards the allowed side (normalised here) [world].
        origin: (3,) a point of the plane [m, world].
        frame: frame the point is fixed in (default ``robot.default_frame``).
        offset: (3,) point coordinates in ``frame`` [m].
        margin: minimum distance to keep [m] (may be negative).
        gain: damper gain [1/s], >= 0 (0: the point may not approach the plane at all).

    Run-time targets: ``origin`` (3 floats, m) moves the plane. ``reset_target()`` keeps it.
    """

    kind = "inequality"
    target_fields: ClassVar[Mapping[str, int]] = {"origin": 3}

    def __init__(
        self,
        name: str,
        robot: Any,
        *,
        normal: Sequence[float],
        origin: Sequence[float] = (0.0, 0.0, 0.0),
        frame: str | None = None,
        offset: Sequence[float] = (0.0, 0.0, 0.0),
        margin: float = 0.0,
        gain: float = 1.0,
    ) -> None:
        super().__init__(name, gain=c.check_gain(gain))
        self.frame, self._fid = c.frame_id(robot, frame)
        off = c.vector(offset, 3, "offset")
        self._offset = off if np.any(off != 0.0) else None
        self._kin = c.PointKinematics(self._fid, self._offset)
        self.normal = c.unit_vector(normal, "normal")
        self.origin = c.vector(origin, 3, "origin")
        self.margin = c.number(margin, "margin")

    @property
    def dim(self) -> int:
        """Number of rows: one (the distance to the plane)."""
        return 1

    def distance(self, robot: Any) -> float:
        """Signed distance of the point to the plane [m] (positive on the allowed side)."""
        return float(self.normal @ (self._kin(robot)[0] - self.origin))

    def error(self, robot: Any) -> np.ndarray:
        """``margin - d`` [m]: positive when the point is closer than the margin."""
        return np.array([self.margin - self.distance(robot)])

    def jacobian(self, robot: Any) -> np.ndarray:
        """(1, n) row ``n^T J_p``."""
        return (self.normal @ self._kin(robot)[1]).reshape(1, -1)

    def bounds(self, robot: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(gain * (margin - d), +inf)`` [m/s]."""
        return self.gain * self.error(robot), np.array([np.inf])

    def _apply_target(self, key: str, value: np.ndarray) -> None:
        self.origin = value.copy()
