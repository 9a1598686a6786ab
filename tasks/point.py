"""Point task: the position of a point fixed on a link, on a subset of the world x/y/z axes.

Rows (one per axis in ``axes``): ``J_p qdot = velocity + gain * (p_target - p)``, with ``p`` the
world position of the point [m] and ``J_p`` its world-aligned linear Jacobian. The point is
``offset`` (coordinates in ``frame``, m) from the frame origin; e.g. the endpoint of link 2 of a
planar DH arm is ``frame: link2, offset: [0, 0, 0]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from controller.cycle_kernel import KERNEL
from tasks import _common as c
from tasks.base import PoseTask

# hot-path callables bound once (a module attribute lookup each is ~0.05 us per cycle)
_frame_jacobian, _subtract = pin.getFrameJacobian, np.subtract
_WORLD_ALIGNED = c.WORLD_ALIGNED
#: the compiled rows of a point at the frame origin (None: not compiled)
_frame_rows = None if KERNEL is None else KERNEL.frame_rows


class PointTask(PoseTask):
    """Track a linear velocity and/or a target position of a point fixed on a link.

    Args:
        name: task name.
        robot: the robot.
        frame: frame the point is fixed in (default: ``robot.default_frame``).
        offset: (3,) point coordinates in ``frame`` [m] (default the frame origin).
        axes: subset of ``["x", "y", "z"]`` (world axes); the rows follow this order.
        gain: feedback gain on the position error [1/s], >= 0.
        target_position: (3,) target position [m, world], or None (pure velocity tracking).
        velocity: feedforward linear velocity on the selected axes [m/s, world]:
            ``len(axes)`` numbers (or 3, of which the selected axes are taken). Default zero.

    Run-time targets: ``velocity`` (len(axes) floats), ``position`` (3).
    ``reset_target()`` zeroes the velocity and holds position: the target that was set is kept,
    or, without one, the current position is latched at the next evaluation (until a new
    ``velocity`` target arrives).
    """

    def __init__(
        self,
        name: str,
        robot: Any,
        *,
        frame: str | None = None,
        offset: Sequence[float] = (0.0, 0.0, 0.0),
        axes: Sequence[str] = ("x", "y", "z"),
        gain: float = 1.0,
        target_position: Sequence[float] | None = None,
        velocity: Sequence[float] | None = None,
    ) -> None:
        super().__init__(name, robot, frame=frame, axes=axes, allowed=c.LINEAR_AXES, gain=gain,
                         target_position=target_position, velocity=velocity,
                         velocity_name="velocity")
        off = c.vector(offset, 3, "offset")
        self.offset = off
        self._offset = off if np.any(off != 0.0) else None
        self._kin = c.PointKinematics(self._fid, self._offset)
        self.target_fields = {"velocity": self.dim, "position": 3}

    def position(self, robot: Any) -> np.ndarray:
        """(3,) world position of the point [m]."""
        return self._kin(robot)[0].copy()

    def error(self, robot: Any) -> np.ndarray:
        """``p_target - p`` on the selected axes [m] (zero without a target)."""
        if self._latch:
            self._latch_pose(self._kin(robot)[0], None)
        if self._p_target is None:
            return np.zeros(self.dim)
        e = self._p_target - self._kin(robot)[0]
        return e if self._all else e[self._rows]

    def jacobian(self, robot: Any) -> np.ndarray:
        """(len(axes), n) world-aligned linear Jacobian of the point."""
        jac = self._kin(robot)[1]
        return jac.copy() if self._all else jac[self._rows]

    def fill(self, robot: Any, A: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
        """Write the rows in place (the stack's hot path).

        ``A`` = :meth:`jacobian`, both bounds ``b`` (``gain * (p_target - p) + velocity``, the
        numbers of :meth:`bounds`). A point at the frame origin with the compiled kernel: the
        frame's rows in one call (:func:`controller._cycle_kernel.frame_rows`, the same
        numbers).
        """
        if self._latch:
            self._latch_pose(self._kin(robot)[0], None)
        views = self._views
        if (_frame_rows is not None and self._offset is None and views.jacobians is not None
                and robot.data is views.data):
            target = self._p_target
            if _frame_rows(views.jacobians, views.support, views.views[0], target, None,
                           self._rows, self._gain, target is not None, self._velocity, A,
                           lower, upper):
                return
        if self._offset is None:  # the frame origin: read pinocchio directly, no cache
            data = robot.data
            jac = _frame_jacobian(robot.model, data, self._fid, _WORLD_ALIGNED)
            if jac.ndim == 1:  # pinocchio gives (6,) for a one-joint model
                jac = jac.reshape(6, 1)
            jac = jac[:3]
            views = self._views
            p = (views.views if data is views.data else views(robot))[0]
        else:
            p, jac = self._kin(robot)
        target = self._p_target
        if self._all:
            A[...] = jac
            if target is not None:
                _subtract(target, p, out=lower)
        else:
            select = self._select
            A[...] = jac[select]
            if target is not None:
                _subtract(target[select], p[select], out=lower)
        if target is None:
            lower[...] = self._velocity
        else:
            lower *= self._gain_array
            lower += self._velocity
        upper[...] = lower
