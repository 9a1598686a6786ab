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

from controller.cycle_kernel import KERNEL
from tasks import _common as c
from tasks.base import PoseTask

# hot-path callables bound once (a module attribute lookup each is ~0.05 us per cycle)
_frame_jacobian, _log3 = pin.getFrameJacobian, pin.log3
_subtract, _multiply = np.subtract, np.multiply
_WORLD_ALIGNED = c.WORLD_ALIGNED
#: the compiled rows (None: not compiled, the Python fill below runs)
_frame_rows = None if KERNEL is None else KERNEL.frame_rows


class FrameTask(PoseTask):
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
        axes: Sequence[str] = c.ALL_FRAME_AXES,
        gain: float = 1.0,
        target_position: Sequence[float] | None = None,
        target_orientation: Sequence[float] | None = None,
        twist: Sequence[float] | None = None,
    ) -> None:
        super().__init__(name, robot, frame=frame, axes=axes, allowed=c.FRAME_AXES, gain=gain,
                         target_position=target_position, target_orientation=target_orientation,
                         velocity=twist, velocity_name="twist")
        self.target_fields = {"twist": self.dim, "position": 3, "quaternion": 4}
        self._err6 = np.zeros(6)
        self._err_lin, self._err_ang = self._err6[:3], self._err6[3:]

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
        :meth:`bounds`). With the compiled kernel, the Jacobian comes from the joint
        Jacobians the views alias and the rows are written in one call
        (:func:`controller._cycle_kernel.frame_rows`, the same numbers); the orientation
        error is ``pinocchio.log3`` of the same product either way.
        """
        views = self._views
        if _frame_rows is not None and views.jacobians is not None and robot.data is views.data:
            p, R, R_T = views.views
            if self._latch:
                self._latch_pose(p, R)
            R_target = self._R_target
            angular = None if R_target is None or not self._has_ang else _log3(R_target.dot(R_T))
            if _frame_rows(views.jacobians, views.support, p,
                           self._p_target if self._has_lin else None, angular, self._rows,
                           self._gain, True, self._velocity, A, lower, upper):
                return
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
        lower += self._velocity
        upper[...] = lower
