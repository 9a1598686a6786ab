"""The task stack: ordered priority levels of tasks, objectives, limits, evaluated per cycle.

:meth:`Stack.evaluate` is the hot path of a control cycle: one ``robot.update(q)``, then every
task fills its rows of preallocated level arrays in place (``Task.fill``; the levels' arrays
are row blocks of one shared buffer that also holds the bounds, checked for NaN / inf by one
reduction), the cycle box comes from the preallocated :class:`controller.bounds.CycleBounds`,
and the objective gradients are summed.
No dict or YAML work happens per cycle.

Mixed levels: a level that holds both equality and inequality tasks becomes ONE inequality
:class:`Level`; the equality rows have ``lower == upper == b``. The priority order is kept
(the level is not split); methods that only take equality levels (pinv, task priority,
augmented, reduced gradient, sns) reject such a level with a :class:`MethodError`, hqp takes
it as is.

Reuse: the :class:`Level` objects (and their arrays), the box, the gradient and ``q`` of an
:class:`EvaluatedStack` are filled in place by the next ``evaluate``; call
:meth:`EvaluatedStack.copy` to keep one. The :class:`EvaluatedStack` object itself is also the
same every cycle (its fields re-set), except with ``weights="inertia"``, where each cycle's
B(q) is a new array in a new object.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import numpy as np

from controller.bounds import CycleBounds
from controller.cycle_kernel import KERNEL
from controller.errors import InputError, NonFiniteRowsError, UnknownNameError
from controller.problem import Box, Level
from tasks.base import Task

#: ``weights`` value meaning W = B(q), the joint-space inertia, evaluated each cycle
INERTIA = "inertia"
#: the compiled "every entry finite" (None: not compiled, a BLAS dot with ones decides)
_all_finite = None if KERNEL is None else KERNEL.all_finite


@dataclass
class EvaluatedStack:
    """One cycle's evaluated stack, the input of every method.

    Attributes:
        levels: one :class:`Level` per stack level, in priority order (rows of its tasks stacked).
        box: this cycle's joint-velocity box [rad/s or m/s].
        gradient: (n,) summed objective gradient dH/dq, or None without objectives.
        weights: (n, n) joint-space weight matrix W (e.g. B(q) [kg m^2]), or None.
        q: (n,) the configuration it was evaluated at [rad or m].
    """

    levels: list[Level]
    box: Box
    gradient: np.ndarray | None
    weights: np.ndarray | None
    q: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def copy(self) -> EvaluatedStack:
        """A deep copy that the next :meth:`Stack.evaluate` will not overwrite."""
        levels = []
        for lev in self.levels:
            new = Level(lev.A.copy(), lower=lev.lower.copy(), upper=lev.upper.copy(), name=lev.name)
            new.is_equality = lev.is_equality
            levels.append(new)
        return EvaluatedStack(
            levels=levels,
            box=Box(self.box.lower.copy(), self.box.upper.copy()),
            gradient=None if self.gradient is None else self.gradient.copy(),
            weights=None if self.weights is None else self.weights.copy(),
            q=self.q.copy(),
        )


class Stack:
    """Prioritised levels of tasks plus objectives and joint limits for one robot.

    Args:
        robot: the :class:`controller.robot.Robot` every task was built for.
        levels: ``[(level name, [Task, ...]), ...]`` highest priority first.
        objectives: objectives H(q) whose weighted gradients are summed.
        dt: control period [s] (position limits are turned into velocity bounds over it).
        velocity_limits: (n,) [rad/s or m/s] (default the robot's).
        position_limits: ``(lower (n,), upper (n,))`` [rad or m] (default the robot's).
        acceleration_limits: (n,) [rad/s^2 or m/s^2] (default the robot's; inf = none).
        position_margin: distance kept from the position limits [rad or m], >= 0.
        weights: None, ``"inertia"`` (W = B(q) each cycle) or a constant (n, n) / (n,) weight.

    The box of each cycle comes from :class:`controller.bounds.CycleBounds` (velocity, position
    one period ahead, braking distance and acceleration rules; see that module).

    Raises:
        InputError: bad dt, limits of the wrong shape, a task of the wrong robot size,
            duplicate task or level names, an empty level.
    """

    def __init__(self, robot: Any, levels: Sequence[tuple[str, Sequence[Any]]],
                 objectives: Sequence[Any] = (), *, dt: float,
                 velocity_limits: Any = None, position_limits: Any = None,
                 acceleration_limits: Any = None, position_margin: float = 0.0,
                 weights: Any = None) -> None:
        dt = float(dt)
        if not np.isfinite(dt) or dt <= 0.0:
            raise InputError("dt", "a finite number > 0 [s]", dt)
        self.robot = robot
        self.dt = dt
        n = robot.n
        self.n = n
        self.levels: list[tuple[str, list[Any]]] = [(str(name), list(ts)) for name, ts in levels]
        self.objectives: list[Any] = list(objectives)
        self.tasks: dict[str, Any] = {}
        seen_levels: set[str] = set()
        for name, tasks in self.levels:
            if name in seen_levels:
                raise InputError("level name", "unique level names", name)
            seen_levels.add(name)
            if not tasks:
                raise InputError(f"level {name!r}", "at least one task", "no task")
            for task in tasks:
                if task.name in self.tasks:
                    raise InputError("task name", "unique task names", task.name)
                self.tasks[task.name] = task
        self.velocity_limits = self._limit(velocity_limits, robot.velocity_limits, "velocity_limits")
        if position_limits is None:
            q_min, q_max = robot.lower_position_limits, robot.upper_position_limits
        else:
            q_min, q_max = position_limits
        self.lower_position_limits = self._limit(q_min, None, "lower position limits", signed=True)
        self.upper_position_limits = self._limit(q_max, None, "upper position limits", signed=True)
        if np.any(self.lower_position_limits > self.upper_position_limits):
            raise InputError("position limits", "lower <= upper",
                             (self.lower_position_limits.tolist(), self.upper_position_limits.tolist()))
        self.acceleration_limits = self._limit(acceleration_limits, robot.acceleration_limits,
                                               "acceleration_limits")
        acc = self.acceleration_limits if np.isfinite(self.acceleration_limits).any() else None
        self.bounds = CycleBounds(self.lower_position_limits, self.upper_position_limits,
                                  self.velocity_limits, dt=dt, a_max=acc, margin=position_margin)
        self.weights_spec = self._weights(weights)
        self._build_levels()
        self._gradient = np.zeros(n) if self.objectives else None
        #: the EvaluatedStack every evaluate returns (None with ``weights="inertia"``)
        self._evaluated: EvaluatedStack | None = None
        if not isinstance(self.weights_spec, str):
            self._evaluated = EvaluatedStack(levels=self._levels, box=self.bounds._box,
                                             gradient=self._gradient, weights=self.weights_spec,
                                             q=robot.q)

    # ------------------------------------------------------------------ construction
    def _limit(self, value: Any, default: Any, what: str, *, signed: bool = False) -> np.ndarray:
        arr = np.array(default if value is None else value, dtype=float)
        if arr.ndim == 0:
            arr = np.full(self.n, float(arr))
        if arr.shape != (self.n,):
            raise InputError(what, f"a number or shape ({self.n},)", f"shape {arr.shape}")
        if np.isnan(arr).any() or (not signed and (arr <= 0.0).any()):
            raise InputError(what, "no NaN" if signed else "values > 0 (inf allowed)", arr.tolist())
        return arr

    def _weights(self, weights: Any) -> Any:
        if weights is None or (isinstance(weights, str) and weights == INERTIA):
            return weights
        if isinstance(weights, str):
            raise InputError("weights", f"{INERTIA!r}, a list of {self.n} numbers or an (n, n) matrix",
                             weights)
        w = np.array(weights, dtype=float)
        if w.shape == (self.n,):
            w = np.diag(w)
        if w.shape != (self.n, self.n) or not np.isfinite(w).all():
            raise InputError("weights", f"(n,) or (n, n) finite with n = {self.n}", f"shape {w.shape}")
        if not np.allclose(w, w.T) or np.linalg.eigvalsh(0.5 * (w + w.T)).min() <= 0.0:
            raise InputError("weights", "a symmetric positive definite matrix", w.tolist())
        return 0.5 * (w + w.T)

    def _build_levels(self) -> None:
        """Preallocate the rows of every level and each task's views of them.

        All levels share one (rows, n) matrix and one (2, rows) array of lower / upper bounds
        (both views of one flat buffer); a level's arrays are contiguous row blocks (views) of
        them, a task's rows views of its level's. The Level objects are built once
        (:meth:`Level._trusted`) and refilled every cycle.
        """
        self._levels: list[Level] = []
        self._plan: list[tuple[Level, list[tuple[Any, Any, np.ndarray, np.ndarray,
                                                 np.ndarray]]]] = []
        sizes = []
        for name, tasks in self.levels:
            dims = []
            for task in tasks:
                dim = int(task.dim)
                if dim <= 0:
                    raise InputError(f"task {task.name!r} dim", "at least one row", dim)
                dims.append(dim)
            sizes.append(dims)
        total = sum(sum(d) for d in sizes)
        size_A = total * self.n
        # one buffer: every A row, then every lower bound, then every upper bound, so that one
        # dot product checks them all in the common case (everything finite)
        self._buffer = np.zeros(size_A + 2 * total)
        self._ones_all = np.ones(self._buffer.size)
        self._A_flat = self._buffer[:size_A]  # a view (C-contiguous)
        self._A_all = self._A_flat.reshape(total, self.n)
        self._bounds_all = self._buffer[size_A:].reshape(2, total)  # row 0 lower, row 1 upper
        self._lower_all, self._upper_all = self._bounds_all[0], self._bounds_all[1]
        self._ones_A, self._ones_rows = self._ones_all[:size_A], self._ones_all[:total]
        self._any_equality = False
        #: a task may leave rows inactive (bounds -inf..+inf, e.g. collision): quiet NaN sums
        self._inactive_rows = any(getattr(t, "inactive_rows", False) for _n, ts in self.levels
                                  for t in ts)
        start = 0
        for (name, tasks), dims in zip(self.levels, sizes):
            stop = start + sum(dims)
            A = self._A_all[start:stop]
            lower, upper = self._lower_all[start:stop], self._upper_all[start:stop]
            is_equality = not any(task.kind == "inequality" for task in tasks)
            self._any_equality = self._any_equality or is_equality
            level = Level._trusted(A, lower, upper, name, is_equality)
            plan, row = [], 0
            for task, dim in zip(tasks, dims):
                rows = slice(row, row + dim)
                # a task without its own ``fill`` (duck-typed) gets the generic one of
                # :class:`tasks.base.Task` (jacobian + bounds, shape checked)
                fill = getattr(task, "fill", None) or partial(Task.fill, task)
                plan.append((task, fill, A[rows], lower[rows], upper[rows]))
                row += dim
            self._levels.append(level)
            self._plan.append((level, plan))
            start = stop
        #: every task's (task, fill, A rows, lower rows, upper rows), in level order
        self._rows = [entry for _level, plan in self._plan for entry in plan]

    # ------------------------------------------------------------------ queries
    @property
    def level_names(self) -> list[str]:
        """Names of the levels, highest priority first."""
        return [name for name, _ in self.levels]

    def task(self, name: str) -> Any:
        """The task called ``name``; UnknownNameError lists the task names."""
        try:
            return self.tasks[name]
        except KeyError:
            raise UnknownNameError("task", name, self.tasks) from None

    def weights(self) -> np.ndarray | None:
        """This cycle's weight matrix W: B(q) at the last update for ``"inertia"``."""
        if self.weights_spec is None:
            return None
        if isinstance(self.weights_spec, str):
            return self.robot.inertia()
        return self.weights_spec

    # ------------------------------------------------------------------ per cycle
    def evaluate(self, q: Any, *, qdot_prev: Any = None, h: float | None = None) -> EvaluatedStack:
        """Update the robot at ``q`` and evaluate every level, the box, gradient and weights.

        Args:
            q: (n,) joint positions [rad or m].
            qdot_prev: (n,) last commanded joint velocity [rad/s or m/s] for the
                acceleration bounds (None: acceleration limits not applied this cycle).
            h: the time since ``qdot_prev`` was sent [s], ``0 < h <= dt``: the acceleration
                bound is ``a_max * h`` (None: ``dt``; the position and braking bounds keep
                ``dt``, see :mod:`controller.bounds`).

        Raises:
            InputError: bad ``q`` / ``qdot_prev``, or a task returned rows of the wrong shape
                or non-finite values (named), or ``h`` not in ``(0, dt]``.
        """
        robot = self.robot
        robot.update(q)
        for _task, fill, A_rows, lower_rows, upper_rows in self._rows:
            fill(robot, A_rows, lower_rows, upper_rows)  # the task writes its rows in place
        # one reduction over every row and bound: finite, the rows are usable. Otherwise one
        # per array, and the exact per-level check runs only when a sum is suspicious (a NaN;
        # +inf and -inf bounds of an inequality level in one sum; an infinite lower sum while
        # some level is an equality one). All tasks are filled before the check, so a task
        # error of a later level is raised before a NaN of an earlier one.
        # (sums as BLAS dot products with ones: NaN / inf propagate alike, half the call cost;
        # compiled, an exact test of every entry decides the common case instead)
        if _all_finite is not None:
            finite = _all_finite(self._buffer)
        elif self._inactive_rows:  # -inf and +inf bounds in one sum: NaN, quietly
            with np.errstate(invalid="ignore"):
                finite = math.isfinite(self._buffer.dot(self._ones_all))
        else:
            finite = math.isfinite(self._buffer.dot(self._ones_all))
        if not finite:
            a_sum = float(self._A_flat.dot(self._ones_A))
            l_sum, u_sum = self._bounds_all.dot(self._ones_rows).tolist()
            if not math.isfinite(a_sum) or math.isnan(l_sum) or math.isnan(u_sum) or (
                    self._any_equality and not math.isfinite(l_sum) and not (
                        self._inactive_rows and self._equality_bounds_finite())):
                for level, plan in self._plan:
                    self._check_rows(level, plan)
        box = self.bounds._box_at(robot.q, qdot_prev, h)  # q checked by robot.update
        gradient = self._gradient
        if gradient is not None:
            gradient[:] = 0.0
            for objective in self.objectives:
                gradient += objective.gradient(robot)
            if not math.isfinite(float(gradient.sum())):
                raise InputError("objective gradient", "finite values", gradient.tolist())
        ev = self._evaluated
        if ev is None:  # weights="inertia": B(q) is a new array each cycle, so a new object
            return EvaluatedStack(levels=self._levels, box=box, gradient=gradient,
                                  weights=self.weights(), q=robot.q)
        # every field is the same object each cycle: only re-set, in case a caller replaced one
        ev.levels, ev.box, ev.gradient, ev.weights, ev.q = (self._levels, box, gradient,
                                                            self.weights_spec, robot.q)
        return ev

    def _equality_bounds_finite(self) -> bool:
        """Every equality level's bound is finite (an inequality level's -inf lower is fine)."""
        return all(math.isfinite(float(lev.lower.sum())) for lev in self._levels
                   if lev.is_equality)

    def _check_rows(self, level: Level, plan: list) -> None:
        """Raise NonFiniteRowsError naming the level and its tasks whose rows are not usable."""
        if self._rows_bad(level.A, level.lower, level.upper, level.is_equality):
            tasks = [task.name for task, _fill, A, lower, upper in plan
                     if self._rows_bad(A, lower, upper, level.is_equality)]
            raise NonFiniteRowsError(level.name, tasks, detail=f"at q = {self.robot.q.tolist()}")

    @staticmethod
    def _rows_bad(A: np.ndarray, lower: np.ndarray, upper: np.ndarray, equality: bool) -> bool:
        """Rows with a non-finite entry, a NaN bound, or (equality) an infinite bound."""
        bad = not np.isfinite(A).all() or np.isnan(lower).any() or np.isnan(upper).any()
        return bad or (equality and not np.isfinite(lower).all())

    def objective_value(self) -> float:
        """Sum of the objectives' (weighted) values at the last evaluated configuration."""
        return float(sum(o.value(self.robot) for o in self.objectives))

    def __repr__(self) -> str:
        shape = ", ".join(f"{name}:{len(ts)}" for name, ts in self.levels)
        return f"Stack({self.robot.name!r}, levels=[{shape}], objectives={len(self.objectives)})"
