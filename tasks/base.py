"""The task and objective contracts.

A task computes its *error* (desired minus current, in task units) and its *Jacobian* at the
configuration the robot was last updated to (``robot.update(q)``). Shared code here turns them
into the rows of a priority level: ``A = J``, ``b = feedforward + gain * error``. Tasks know
nothing of methods. Inequality tasks override :meth:`Task.bounds`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from controller.errors import InputError
from controller.problem import _all_true

#: the methods (and the gain, which specialised fills read as ``_gain_array``) a
#: :meth:`Task.fill` override must agree with
_ROW_METHODS = ("jacobian", "bounds", "error", "feedforward", "gain")
#: the dtype a run-time target array must already have to skip ``np.asarray``
_FLOAT = np.dtype(float)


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
