"""Posture task: drive all or some joints toward a target configuration.

Rows (one per selected joint): ``qdot_i = velocity_i + gain * (target_i - q_i)`` [rad/s or m/s].
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from controller.cycle_kernel import KERNEL
from tasks import _common as c
from tasks.base import FeedforwardTask, JointTask

_subtract = np.subtract  # bound once for the hot path
#: the compiled rows (None: not compiled, the Python fill below runs)
_posture_rows = None if KERNEL is None else KERNEL.posture_rows


class PostureTask(FeedforwardTask, JointTask):
    """Joint-space posture: selected joints toward ``target``.

    Args:
        name: task name.
        robot: the robot.
        joints: joints to control, names or 1-based numbers (``2`` is q2); None = all, in q order.
        target: target positions of the selected joints [rad or m], a number (every joint) or
            one per joint; None holds the configuration of the first evaluation.
        velocity: feedforward joint velocities [rad/s or m/s], number or one per joint; default 0.
        gain: gain on the joint error [1/s], >= 0.

    Run-time targets: ``position`` (one float per selected joint, rad or m), ``velocity`` (one per
    selected joint). ``reset_target()`` zeroes the velocity and keeps the position target.
    """

    def __init__(
        self,
        name: str,
        robot: Any,
        *,
        joints: Sequence[str | int] | None = None,
        target: float | Sequence[float] | None = None,
        velocity: float | Sequence[float] | None = None,
        gain: float = 1.0,
    ) -> None:
        super().__init__(name, gain=c.check_gain(gain))
        self._select_joints(robot, c.joint_indices(robot, joints))
        self._n = robot.n
        k = self.joints.size
        self.target_fields = {"position": k, "velocity": k}
        self._target = None if target is None else c.per_joint(target, k, "target")
        self._velocity = np.zeros(k) if velocity is None else c.per_joint(velocity, k, "velocity")
        #: every joint in q order (robot.q is read without an index)
        self._every = k == robot.n and bool(np.all(self.joints == np.arange(k)))

    @property
    def target(self) -> np.ndarray | None:
        """Target of the selected joints [rad or m], or None before the first evaluation."""
        return None if self._target is None else self._target.copy()

    def error(self, robot: Any) -> np.ndarray:
        """``target - q`` on the selected joints [rad or m]."""
        q = robot.q[self.joints]
        if self._target is None:
            self._target = q.copy()
        return self._target - q

    def fill(self, robot: Any, A: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
        """Write the rows in place (the stack's hot path).

        ``A`` = the selection, both bounds ``b`` (``gain * (target - q) + velocity``, the
        numbers of :meth:`bounds`).

        ``A`` is rewritten every call (~0.1 us): the rows are public arrays a caller may have
        overwritten since the last cycle. With the compiled kernel the rows are written in
        one call (:func:`controller._cycle_kernel.posture_rows`, the same numbers).
        """
        if self._target is None:  # latched at the first evaluation
            self._target = (robot.q if self._every else robot.q[self.joints]).copy()
        if _posture_rows is not None and _posture_rows(self._S, robot.q, self.joints,
                                                       self._target, self._gain,
                                                       self._velocity, A, lower, upper):
            return
        A[...] = self._S
        q = robot.q if self._every else robot.q[self.joints]
        _subtract(self._target, q, out=lower)
        if self._gain != 1.0:  # x * 1.0 == x exactly: the product is skipped, not changed
            lower *= self._gain_array
        lower += self._velocity
        upper[...] = lower

    def _apply_target(self, key: str, value: np.ndarray) -> None:
        if key == "velocity":
            self._velocity[...] = value
        else:
            self._target = value.copy()

    def hold(self) -> None:
        """Zero the velocity and drop the position target: the current joints are held."""
        self.reset_target()
        self._target = None
