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

from tasks import _common as c
from tasks.base import Task

# hot-path callables bound once (a module attribute lookup each is ~0.05 us per cycle)
_frame_jacobian, _subtract = pin.getFrameJacobian, np.subtract
_WORLD_ALIGNED = c.WORLD_ALIGNED


class PointTask(Task):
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
        super().__init__(name, gain=c.check_gain(gain))
        self.frame, self._fid = c.frame_id(robot, frame)
        off = c.vector(offset, 3, "offset")
        self.offset = off
        self._offset = off if np.any(off != 0.0) else None
        self._kin = c.PointKinematics(self._fid, self._offset)
        self._views = c.PlacementViews(self._fid)
        self._rows = c.axes_rows(axes, c.LINEAR_AXES)
        self.axes = tuple(axes)
        self._all = self._rows.size == 3 and bool(np.all(self._rows == np.arange(3)))
        self._select = c.row_selector(self._rows)  # the rows for the hot path: a slice if it can
        self.target_fields = {"velocity": self.dim, "position": 3}
        self._p_target = None if target_position is None else c.vector(target_position, 3,
                                                                       "target_position")
        self._velocity = np.zeros(self.dim)
        if velocity is not None:
            size = len(velocity) if hasattr(velocity, "__len__") and not isinstance(velocity, str) else -1
            if size == 3 and self.dim != 3:
                self._velocity = c.vector(velocity, 3, "velocity")[self._rows]
            else:
                self._velocity = c.vector(velocity, self.dim, "velocity")
        self._latch = False
        self._latched = False

    @property
    def dim(self) -> int:
        """Number of rows: one per selected axis."""
        return int(self._rows.size)

    @property
    def target_position(self) -> np.ndarray | None:
        """Current position target [m, world], or None."""
        return None if self._p_target is None else self._p_target.copy()

    def position(self, robot: Any) -> np.ndarray:
        """(3,) world position of the point [m]."""
        return self._kin(robot)[0].copy()

    def error(self, robot: Any) -> np.ndarray:
        """``p_target - p`` on the selected axes [m] (zero without a target)."""
        if self._latch:
            self._latch_position(robot)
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
        numbers of :meth:`bounds`).
        """
        if self._latch:
            self._latch_position(robot)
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

    def feedforward(self) -> np.ndarray:
        """Commanded linear velocity on the selected axes [m/s, world]."""
        return self._velocity.copy()

    def _apply_target(self, key: str, value: np.ndarray) -> None:
        if key == "velocity":
            self._velocity[...] = value
            if self._latched:
                self._p_target, self._latched = None, False
            self._latch = False
        else:
            self._p_target, self._latched = value.copy(), False

    def _latch_position(self, robot: Any) -> None:
        """Hold the current position where there is no target (a target set since is kept)."""
        if self._p_target is None:
            self._p_target, self._latched = self.position(robot), True
        self._latch = False

    def reset_target(self) -> None:
        """Zero the velocity; keep the position target or latch the current position."""
        self._velocity[:] = 0.0
        self._latch = self._p_target is None

    def hold(self) -> None:
        """Zero the velocity and drop the position target: the current position is held."""
        self._velocity[:] = 0.0
        self._p_target, self._latched, self._latch = None, False, True
