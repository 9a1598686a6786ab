"""The task and objective contracts.

A task computes its *error* (desired minus current, in task units) and its *Jacobian* at the
configuration the robot was last updated to (``robot.update(q)``). Shared code here turns them
into the rows of a priority level: ``A = J``, ``b = feedforward + gain * error``. Tasks know
nothing of methods. Inequality tasks override :meth:`Task.bounds`.

Below the contracts, the parts several tasks share: :class:`JointTask` (rows that select
joints), :class:`FeedforwardTask` (a run-time feedforward velocity), :class:`PoseTask` (a
frame's axes, with position / orientation targets that can be latched) and
:class:`CachedObjective` (value and gradient from one evaluation per configuration).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from controller.cycle_kernel import KERNEL
from controller.errors import InputError
from controller.problem import _all_true
from tasks import _common as c

#: the methods (and the gain, which specialised fills read as ``_gain_array``) a
#: :meth:`Task.fill` override must agree with
_ROW_METHODS = ("jacobian", "bounds", "error", "feedforward", "gain")
#: the dtype a run-time target array must already have to skip ``np.asarray``
_FLOAT = np.dtype(float)
#: compiled: "a finite float64 vector of this length" in one call (None: not compiled)
_finite_vector = None if KERNEL is None else KERNEL.finite_vector


class Task:
    """Base of every task.

    Args:
        name: unique name in the stack (also the zenoh target key ``<ns>/target/<name>``).
        gain: feedback gain on the error [1/s], >= 0.

    Subclasses implement :meth:`error` and :meth:`jacobian` and declare ``target_fields``
    (name -> length) for the references a user may set at run time (:meth:`set_target`).
    """

    #: ``"equality"`` or ``"inequality"``
    kind: ClassVar[str] = "equality"
    #: run-time reference fields: name -> number of floats
    target_fields: ClassVar[Mapping[str, int]] = {}

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """Give the generic :meth:`Task.fill` back to a subclass whose row override it would skip.

        A subclass that overrides a row method (``jacobian``, ``bounds``, ``error``,
        ``feedforward``) or ``gain`` below an inherited specialised :meth:`fill` gets the
        generic :meth:`Task.fill` back, so its override is never bypassed.
        """
        super().__init_subclass__(**kwargs)
        for klass in cls.__mro__:
            if "fill" in vars(klass):
                break
            if any(name in vars(klass) for name in _ROW_METHODS):
                cls.fill = Task.fill  # type: ignore[method-assign]
                break

    def __init__(self, name: str, *, gain: float = 1.0) -> None:
        if not name:
            raise InputError("task name", "a non-empty string", repr(name))
        gain = float(gain)
        if not np.isfinite(gain) or gain < 0.0:
            raise InputError(f"task {name!r} gain", "a finite number >= 0", gain)
        self.name = name
        self.gain = gain

    @property
    def gain(self) -> float:
        """Feedback gain on the error [1/s] (setting it also refreshes :attr:`_gain_array`)."""
        return self._gain

    @gain.setter
    def gain(self, value: float) -> None:
        self._gain = value
        #: the gain as a 0-d array: ``np.multiply(e, g, out=...)`` skips the scalar conversion
        #: (~0.1 us) and gives the same numbers as multiplying by the float
        self._gain_array = np.array(value, dtype=float)

    # --- to implement -------------------------------------------------------------------
    @property
    def dim(self) -> int:
        """Number of rows this task contributes."""
        raise NotImplementedError

    def error(self, robot: Any) -> np.ndarray:
        """Desired minus current, in task units, shape (dim,)."""
        raise NotImplementedError

    def jacobian(self, robot: Any) -> np.ndarray:
        """Task Jacobian at the robot's current configuration, shape (dim, n)."""
        raise NotImplementedError

    # --- shared ----------------------------------------------------------------------------
    def feedforward(self) -> np.ndarray:
        """Feedforward task velocity, shape (dim,); zero unless the task tracks one."""
        return np.zeros(self.dim)

    def bounds(self, robot: Any) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) of the rows ``lower <= J qdot <= upper``; equality tasks: both b."""
        b = self.feedforward() + self.gain * self.error(robot)
        return b, b

    def fill(self, robot: Any, A: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
        """Write this cycle's rows in place: ``A[...] = jacobian``, ``(lower, upper) = bounds``.

        The hot path of :meth:`controller.stack.Stack.evaluate`: ``A`` (dim, n), ``lower`` and
        ``upper`` (dim,) are views of the preallocated level arrays. Subclasses may override
        it to write without temporaries; the rows must equal :meth:`jacobian` and
        :meth:`bounds`.

        Raises:
            InputError: :meth:`jacobian` returned the wrong shape.
        """
        J = self.jacobian(robot)
        if J.shape != A.shape:
            raise InputError(f"task {self.name!r} jacobian", f"shape {A.shape}",
                             f"shape {np.shape(J)}")
        A[...] = J
        lo, up = self.bounds(robot)
        lower[...] = lo
        upper[...] = up

    def set_target(self, **fields: Any) -> None:
        """Set run-time references (validated); raises :class:`InputError` on a bad field.

        Fields are validated and applied one by one, in the order given. A value that is
        already a 1-D float64 ndarray is used as is (no conversion); every value is still
        checked for its length and finiteness. (The node checks its zenoh targets once, at
        decode, and applies them with :meth:`set_checked_target`.)
        """
        sizes = self.target_fields
        for key, value in fields.items():
            size = sizes.get(key)
            if size is None:
                raise InputError(f"task {self.name!r} target field {key!r}",
                                 f"one of {sorted(sizes)}", key)
            if _finite_vector is not None and _finite_vector(value, size):
                self._apply_target(key, value)  # the hot path, compiled: checked in one call
                continue
            if type(value) is np.ndarray and value.dtype is _FLOAT and value.ndim == 1:
                arr = value  # the hot path: a row of a float array
            else:
                arr = np.asarray(value, dtype=float)
                if arr.ndim != 1:
                    arr = arr.reshape(-1)
            if arr.size != size:
                raise InputError(f"task {self.name!r} target {key!r}", f"{size} floats",
                                 f"{arr.size} values")
            # a NaN / inf makes the (Python float) sum non-finite; only then the exact check
            # (a finite sum that overflows passes it). ~0.1 us less than np.isfinite, no warning
            if not math.isfinite(sum(arr.tolist())) and not _all_true(np.isfinite(arr)):
                raise InputError(f"task {self.name!r} target {key!r}", "finite values", "NaN or inf")
            self._apply_target(key, arr)

    def set_checked_target(self, fields: Mapping[str, np.ndarray]) -> None:
        """Apply run-time references already checked against :attr:`target_fields`, in order.

        For values checked once at a boundary, e.g. the node's ``Target.validate`` at decode:
        known names, 1-D float64 arrays of the right lengths, finite. They are not checked
        again (:meth:`set_target` is the checked entry for every other caller).

        Raises:
            InputError: the task refused a value (e.g. a quaternion of norm 0).
        """
        for key, value in fields.items():
            self._apply_target(key, value)

    def _apply_target(self, key: str, value: np.ndarray) -> None:
        raise NotImplementedError

    def reset_target(self) -> None:
        """Fall back to the safe reference (used when a target times out): zero feedforward."""

    def hold(self) -> None:
        """Drop every run-time reference and hold still where the task is now.

        Zero feedforward and, for tasks with a pose or position target, the current one latched
        at the next evaluation. Used when a target made the task's rows unusable (non-finite);
        tasks without such a target just :meth:`reset_target`.
        """
        self.reset_target()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


class JointTask(Task):
    """Base of the tasks with one row per selected joint: ``J`` is the selection matrix.

    The subclass validates its joints and calls :meth:`_select_joints` once.
    """

    def _select_joints(self, robot: Any, joints: np.ndarray) -> None:
        """Take the 0-based joint indices ``joints`` (validated) and build the selection."""
        self.joints = joints
        k = joints.size
        self._S = np.zeros((k, robot.n))
        self._S[np.arange(k), joints] = 1.0

    @property
    def dim(self) -> int:
        """Number of rows: one per selected joint."""
        return int(self.joints.size)

    def jacobian(self, robot: Any) -> np.ndarray:
        """(k, n) selection matrix of the chosen joints."""
        return self._S.copy()


class FeedforwardTask(Task):
    """Base of the tasks whose rows add a run-time feedforward velocity to the feedback.

    The subclass keeps the feedforward in ``_velocity`` (dim,): its fast fill reads it and a
    run-time target writes it in place.
    """

    _velocity: np.ndarray

    def feedforward(self) -> np.ndarray:
        """The feedforward velocity of the rows, in task units per second (a copy)."""
        return self._velocity.copy()

    def reset_target(self) -> None:
        """Zero the feedforward velocity; the position targets are kept."""
        self._velocity[:] = 0.0


class PoseTask(FeedforwardTask):
    """Base of the frame and point tasks: rows on a subset of a frame's world-aligned axes.

    Rows ``J_axes qdot = velocity + gain * error``. The position error (``p_target - p``) and
    the orientation error are zero for a part without a target. Run-time targets: the
    feedforward (``velocity_name``), ``position`` (3) and ``quaternion`` (4, ``[x, y, z, w]``)
    where the subclass's ``target_fields`` name it. ``reset_target()`` zeroes the feedforward
    and holds the pose: a target that was set is kept; a part (position / orientation, on the
    selected axes) that had no target is latched at the next evaluation (the subclass calls
    :meth:`_latch_pose` while ``_latch`` is set). A later feedforward target drops the latched
    parts again.

    Args:
        name: task name.
        robot: the robot.
        frame: frame name (default: ``robot.default_frame``).
        axes: the selected axes, names of ``allowed``; the rows follow this order.
        allowed: axis name -> row of the world-aligned frame Jacobian, linear rows 0-2 then
            angular 3-5 (:data:`~tasks._common.FRAME_AXES` or
            :data:`~tasks._common.LINEAR_AXES`).
        gain: feedback gain on the pose error [1/s], >= 0.
        target_position: (3,) target position [m, world], or None.
        target_orientation: (4,) target orientation quaternion ``[x, y, z, w]``, or None.
        velocity: the feedforward on the selected axes: ``len(axes)`` numbers (or one per
            allowed axis, of which the selected axes are taken); None is zero.
        velocity_name: the name of the feedforward (constructor parameter and target field).
    """

    def __init__(
        self,
        name: str,
        robot: Any,
        *,
        frame: str | None,
        axes: Sequence[str],
        allowed: Mapping[str, int],
        gain: float,
        target_position: Sequence[float] | None,
        target_orientation: Sequence[float] | None = None,
        velocity: Sequence[float] | None,
        velocity_name: str,
    ) -> None:
        super().__init__(name, gain=c.check_gain(gain))
        self.frame, self._fid = c.frame_id(robot, frame)
        self._rows = c.axes_rows(axes, allowed)
        self.axes = tuple(axes)
        full = len(allowed)
        self._all = self._rows.size == full and bool(np.all(self._rows == np.arange(full)))
        self._select = c.row_selector(self._rows)  # the rows for the hot path: a slice if it can
        self._has_lin = bool(np.any(self._rows < 3))
        self._has_ang = bool(np.any(self._rows >= 3))
        self._p_target = None if target_position is None else c.vector(target_position, 3,
                                                                       "target_position")
        self._R_target = None if target_orientation is None else c.quaternion_matrix(
            target_orientation, "target_orientation")
        self._velocity = np.zeros(self.dim) if velocity is None else c.axes_vector(
            velocity, self._rows, full, velocity_name)
        self._velocity_name = velocity_name
        self._latch = False
        self._latched_p = self._latched_R = False
        self._views = c.PlacementViews(self._fid)

    @property
    def dim(self) -> int:
        """Number of rows: one per selected axis."""
        return int(self._rows.size)

    @property
    def target_position(self) -> np.ndarray | None:
        """Current position target [m, world] (None: no position target)."""
        return None if self._p_target is None else self._p_target.copy()

    def _apply_target(self, key: str, value: np.ndarray) -> None:
        if key == self._velocity_name:  # streaming again: the latched parts are dropped
            self._velocity[...] = value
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
        """Zero the feedforward; keep the pose target or latch the current one where none is set."""
        self._velocity[:] = 0.0
        self._latch = (self._p_target is None and self._has_lin) or (
            self._R_target is None and self._has_ang)

    def hold(self) -> None:
        """Zero the feedforward and drop the pose target: the current pose is held (latched)."""
        self._velocity[:] = 0.0
        self._p_target = self._R_target = None
        self._latched_p = self._latched_R = False
        self._latch = self._has_lin or self._has_ang

    def _latch_pose(self, p: np.ndarray, R: np.ndarray | None) -> None:
        """Hold the current position ``p`` (3,) / rotation ``R`` (3, 3) where there is no target.

        ``R`` may be None when no angular axis is selected (it is not read then).
        """
        if self._p_target is None and self._has_lin:
            self._p_target, self._latched_p = p.copy(), True
        if self._R_target is None and self._has_ang:
            self._R_target, self._latched_R = R.copy(), True  # type: ignore[union-attr]
        self._latch = False


class Objective:
    """A scalar H(q) to maximise, with its analytic gradient.

    Args:
        name: label.
        weight: multiplies value and gradient (> 0).
    """

    def __init__(self, name: str, *, weight: float = 1.0) -> None:
        weight = float(weight)
        if not np.isfinite(weight) or weight <= 0.0:
            raise InputError(f"objective {name!r} weight", "a finite number > 0", weight)
        self.name = name
        self.weight = weight

    def value(self, robot: Any) -> float:
        """H at the robot's current configuration (weighted)."""
        raise NotImplementedError

    def gradient(self, robot: Any) -> np.ndarray:
        """dH/dq at the robot's current configuration (weighted), shape (n,)."""
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


class CachedObjective(Objective):
    """Base of the objectives whose value and gradient come from one evaluation per ``q``.

    The subclass implements :meth:`_compute`; it runs once per configuration (keyed on the
    bytes of ``robot.q``), and value and gradient are weighted here.

    Args:
        name: label.
        robot: the robot (its ``n`` sizes the gradient).
        weight: multiplies value and gradient (> 0).
    """

    def __init__(self, name: str, robot: Any, *, weight: float = 1.0) -> None:
        super().__init__(name, weight=weight)
        self._key: bytes | None = None
        self._value = 0.0
        self._gradient = np.zeros(robot.n)

    def _compute(self, robot: Any) -> tuple[float, np.ndarray]:
        """Unweighted ``(H, dH/dq)`` at the robot's configuration."""
        raise NotImplementedError

    def _evaluate(self, robot: Any) -> None:
        key = robot.q.tobytes()
        if key == self._key:
            return
        value, gradient = self._compute(robot)
        self._value, self._gradient, self._key = self.weight * value, self.weight * gradient, key

    def value(self, robot: Any) -> float:
        """H at the robot's configuration (weighted; one evaluation per configuration)."""
        self._evaluate(robot)
        return self._value

    def gradient(self, robot: Any) -> np.ndarray:
        """dH/dq (n,) at the robot's configuration (weighted), a new array."""
        self._evaluate(robot)
        return self._gradient.copy()
