"""Frame task: a commanded twist and/or a target pose for a frame, on any subset of 6 axes.

Rows (one per axis in ``axes``, in the order given): ``J_axes qdot = twist + gain * error``.

* ``J`` is the frame's world-aligned Jacobian (pinocchio ``LOCAL_WORLD_ALIGNED``): the rows give
  the linear velocity of the frame origin [m/s] and the angular velocity [rad/s], both in world
  axes.
* position error ``p_target - p`` [m], world frame;
* orientation error ``log3(R_target R^T)`` [rad]: the rotation vector, in world axes, that takes
  the current orientation to the target. Near the target ``d(error)/dt = -omega``; in general
  ``d(error)/dt = -Jr^-1(error) omega``, and since ``Jr^-1(e) e = e`` the closed loop
  ``omega = gain * error`` converges along the geodesic with ``d(error)/dt = -gain * error``.
* Without a position (orientation) target the position (orientation) error is zero: pure
  velocity tracking of ``twist``.

Quaternions (constructor and wire) are ordered ``[x, y, z, w]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from tasks import _common as c
from tasks.base import Task

# hot-path callables bound once (a module attribute lookup each is ~0.05 us per cycle)
_frame_jacobian, _log3 = pin.getFrameJacobian, pin.log3
_subtract, _multiply = np.subtract, np.multiply
_WORLD_ALIGNED = c.WORLD_ALIGNED


class FrameTask(Task):
    """Track a twist and/or a pose of a frame on a subset of its 6 world-aligned axes.

    Args:
        name: task name (zenoh targets arrive on ``<ns>/target/<name>``).
        robot: the robot the task is evaluated on.
        frame: frame name (default: ``robot.default_frame``).
        axes: subset of ``["x", "y", "z", "rx", "ry", "rz"]`` (linear, then angular, world
            axes); the rows follow this order.
        gain: feedback gain on the pose error [1/s], >= 0.
        target_position: (3,) target position of the frame origin [m, world], or None.
        target_orientation: (4,) target orientation quaternion ``[x, y, z, w]`` (world), or None.
        twist: feedforward on the selected axes [m/s, rad/s], world-aligned: ``len(axes)``
            numbers (or 6, of which the selected axes are taken). Default zero.

    Run-time targets (``target_fields``): ``twist`` (len(axes) floats), ``position`` (3),
    ``quaternion`` (4, ``[x, y, z, w]``).
    ``reset_target()`` zeroes the twist and holds the pose: a pose target that was set is kept;
    a position / orientation that had no target is latched at the next evaluation (the frame is
    held where it is). A later ``twist`` target drops the latched parts again.
    """

    def __init__(
        self,
        name: str,
        robot: Any,
        *,
        frame: str | None = None,
        axes: Sequence[str] = ("x", "y", "z", "rx", "ry", "rz"),
        gain: float = 1.0,
        target_position: Sequence[float] | None = None,
        target_orientation: Sequence[float] | None = None,
        twist: Sequence[float] | None = None,
    ) -> None:
        super().__init__(name, gain=c.check_gain(gain))
        self.frame, self._fid = c.frame_id(robot, frame)
        self._rows = c.axes_rows(axes, c.FRAME_AXES)
        self.axes = tuple(axes)
        self._all = self._rows.size == 6 and bool(np.all(self._rows == np.arange(6)))
        self._select = c.row_selector(self._rows)  # the rows for the hot path: a slice if it can
        self._has_lin = bool(np.any(self._rows < 3))
        self._has_ang = bool(np.any(self._rows >= 3))
        self.target_fields = {"twist": self.dim, "position": 3, "quaternion": 4}
        self._p_target = None if target_position is None else c.vector(target_position, 3,
                                                                       "target_position")
        self._R_target = None if target_orientation is None else c.quaternion_matrix(
            target_orientation, "target_orientation")
        self._twist = np.zeros(self.dim) if twist is None else self._twist_vector(twist, "twist")
        self._latch = False
        self._latched_p = self._latched_R = False
        self._err6 = np.zeros(6)
        self._err_lin, self._err_ang = self._err6[:3], self._err6[3:]
        self._views = c.PlacementViews(self._fid)

    def _twist_vector(self, value: Any, what: str) -> np.ndarray:
        """``len(axes)`` numbers, or 6 numbers of which the selected axes are taken."""
        size = len(value) if hasattr(value, "__len__") and not isinstance(value, str) else -1
        if size == 6 and self.dim != 6:
            return c.vector(value, 6, what)[self._rows]
        return c.vector(value, self.dim, what)

    @property
    def dim(self) -> int:
        """Number of rows: one per selected axis."""
        return int(self._rows.size)

    @property
    def target_position(self) -> np.ndarray | None:
        """Current position target [m, world] (None: no position target)."""
        return None if self._p_target is None else self._p_target.copy()

    @property
    def target_rotation(self) -> np.ndarray | None:
        """Current orientation target as a rotation matrix (world), or None."""
        return None if self._R_target is None else self._R_target.copy()

    def error(self, robot: Any) -> np.ndarray:
        """Pose error on the selected axes: [m] for x/y/z, [rad] for rx/ry/rz (world axes)."""
        e = self._pose_error(robot)
        return e.copy() if self._all else e[self._rows]

    def _pose_error(self, robot: Any) -> np.ndarray:
        """All six error components into the work array (latching held parts first).

        Reads the placement through views of ``robot.data``
        (:class:`~tasks._common.PlacementViews`): the numbers of ``robot.data.oMf[fid]``,
        without building SE3 / ndarray wrappers.
        """
        views = self._views
        p, R, R_T = views.views if robot.data is views.data else views(robot)
        if self._latch:
            self._latch_pose(p, R)
        if self._has_lin:
            if self._p_target is None:
                self._err_lin[...] = 0.0
            else:
                _subtract(self._p_target, p, out=self._err_lin)
        if self._has_ang:
            if self._R_target is None:
                self._err_ang[...] = 0.0
            else:  # log3(R_target R^T); R_T is R's transposed view, as ``rotation.T``
                self._err_ang[...] = _log3(self._R_target.dot(R_T))
        return self._err6

    def jacobian(self, robot: Any) -> np.ndarray:
        """(len(axes), n) rows of the world-aligned frame Jacobian."""
        jac = pin.getFrameJacobian(robot.model, robot.data, self._fid, c.WORLD_ALIGNED)
        return jac if self._all else jac[self._rows]

    def fill(self, robot: Any, A: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
        """Write the rows in place (the stack's hot path).

        ``A`` = :meth:`jacobian`, both bounds ``b`` (``gain * error + twist``, the numbers of
        :meth:`bounds`).
        """
        jac = _frame_jacobian(robot.model, robot.data, self._fid, _WORLD_ALIGNED)
        if jac.ndim == 1:  # pinocchio gives (6,) for a one-joint model
            jac = jac.reshape(6, 1)
        e = self._pose_error(robot)
        if self._all:
            A[...] = jac
            _multiply(e, self._gain_array, out=lower)
        else:
            select = self._select
            A[...] = jac[select]
            _multiply(e[select], self._gain_array, out=lower)
        lower += self._twist
        upper[...] = lower

    def feedforward(self) -> np.ndarray:
        """The commanded twist on the selected axes [m/s, rad/s], world-aligned."""
        return self._twist.copy()

    def _apply_target(self, key: str, value: np.ndarray) -> None:
        if key == "twist":
            self._twist[...] = value
            if self._latched_p:
                self._p_target, self._latched_p = None, False
            if self._latched_R:
                self._R_target, self._latched_R = None, False
            self._latch = False
        elif key == "position":
            self._p_target, self._latched_p = value.copy(), False
        else:
            self._R_target = c.quaternion_matrix(value, f"task {self.name!r} target 'quaternion'")
            self._latched_R = False

    def reset_target(self) -> None:
        """Zero the twist; keep the pose target, latching the current pose where there is none."""
        self._twist[:] = 0.0
        self._latch = (self._p_target is None and self._has_lin) or (
            self._R_target is None and self._has_ang)

    def hold(self) -> None:
        """Zero the twist and drop the pose target: the current pose is held (latched)."""
        self._twist[:] = 0.0
        self._p_target = self._R_target = None
        self._latched_p = self._latched_R = False
        self._latch = self._has_lin or self._has_ang

    def _latch_pose(self, p: np.ndarray, R: np.ndarray) -> None:
        """Hold the current position ``p`` (3,) / rotation ``R`` (3, 3) where there is no target."""
        if self._p_target is None and self._has_lin:
            self._p_target, self._latched_p = p.copy(), True
        if self._R_target is None and self._has_ang:
            self._R_target, self._latched_R = R.copy(), True
        self._latch = False
