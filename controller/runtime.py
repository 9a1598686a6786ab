"""The runtime controller: stack + method + fallback chain + final guard.

One :meth:`Controller.step` = ``stack.evaluate(q)`` + the method + the guard. The guard makes
the structural guarantee: **every command ``step`` returns is finite and inside this cycle's
box**. A method output that is finite and leaves the box by at most ``guard_tolerance``
(1e-9 rad/s) is clipped into it; anything else (NaN, inf, farther out, a ``solver_failed``
status, or a RedctlError / LinAlgError raised by the method) makes the controller try the next
method of the fallback chain. The chain always ends with ``"zero"``: hold still, i.e. the point
of the box closest to 0 (0 itself unless the position / acceleration bounds exclude it).

Which levels a method sees: every method is handed all levels, and treats them as its own
docstring says: pinv and augmented stack all equality levels (flattened), task_priority, sns
and hqp keep the priorities, reduced_gradient uses the primary level and the objective
gradient only (the lower levels are not passed to it).
"""

from __future__ import annotations

import importlib
import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from controller.bounds import _clip
from controller.errors import InputError, RedctlError, UnknownNameError
from controller.problem import SOLVER_FAILED, Box, Solution, _all_true, finish
from controller.stack import INERTIA, EvaluatedStack, Stack

#: the last resort of every fallback chain
ZERO = "zero"
#: methods that take only the primary level (plus the objective gradient)
PRIMARY_LEVEL_ONLY = frozenset({"reduced_gradient"})
#: stateful classes used instead of the plain function when their module defines them
#: (method name -> class name); built once with the options, called like the function
STATEFUL = {"reduced_gradient": "ReducedGradient"}
#: errors a method may raise that make the controller fall back (and are reported in info)
_METHOD_ERRORS = (RedctlError, np.linalg.LinAlgError, ArithmeticError)
_FLOAT = np.dtype(float)


def _finite(qdot: np.ndarray) -> bool:
    """True when every entry of the float array ``qdot`` is finite.

    NaN / inf make the Python float sum non-finite (~0.2 us, half a ufunc and reduction);
    only then the exact check runs, so a finite ``qdot`` whose sum overflows still passes.
    """
    return math.isfinite(sum(qdot.tolist())) or _all_true(np.isfinite(qdot))


def _inside(qdot: np.ndarray, box: Box, work: np.ndarray) -> bool:
    """True when ``box.lower <= qdot <= box.upper`` for every joint, for a finite ``qdot``.

    Clipping into the box leaves such a ``qdot`` unchanged, bit for bit: one clip ufunc into
    the (n,) ``work`` array and a bytes comparison (~0.3 us; two comparisons ~0.6 us). A zero
    at a zero bound may come out of the clip with the other sign: False, and the caller's
    exact path decides. A NaN passes a clip unchanged: the caller checks finiteness too.
    """
    return _clip(qdot, box.lower, box.upper, out=work).tobytes() == qdot.tobytes()


def zero_command(box: Box) -> np.ndarray:
    """The point of ``box`` closest to 0 [rad/s] (0 where the box contains it)."""
    return np.clip(np.zeros(box.n), box.lower, box.upper)


def _reported(sol: Solution, ev: EvaluatedStack, fallback: str | None, raw_violation: float,
              errors: list[str], t0: float) -> Solution:
    """``sol`` with the controller's entries in ``info`` (see :meth:`Controller.step`)."""
    info = sol.info
    if "fallback" in info:  # the method's own internal fallback (e.g. RG -> pinv)
        info["method_fallback"] = info.pop("fallback")
    # item by item: half the cost of ``info.update(**entries)`` (no keyword dict), same order
    info["fallback"] = fallback
    info["raw_violation"] = raw_violation
    info["errors"] = errors
    info["evaluated"] = ev
    info["levels"] = ev.levels
    info["box"] = ev.box
    info["cycle_time"] = time.perf_counter() - t0
    return sol


class MethodRunner:
    """One method with its options, ready to be called on an :class:`EvaluatedStack`.

    Args:
        name: a method name (``controller.methods.method_names()``), ``"zero"``, or a callable
            with the method signature ``f(levels, box, *, gradient=None, **options) ->
            Solution`` (a custom method; its ``__name__`` becomes the name).
        options: keyword options of the method (``weights`` excluded, see ``weights``).
        weights: None; ``"evaluated"`` (pass the stack's per-cycle W); ``"inertia"`` (B(q) of
            the robot each call); or a constant (n, n) matrix.
        robot: needed for ``weights="inertia"``.
    """

    def __init__(self, name: str | Callable[..., Solution],
                 options: Mapping[str, Any] | None = None, *,
                 weights: Any = None, robot: Any = None) -> None:
        self.options = dict(options or {})
        self.weights = weights
        self.robot = robot
        self._call: Callable[..., Solution] | None = None
        self._options_bound = False
        #: the stateful method object (e.g. a ReducedGradient), or None
        self.state: Any = None
        if callable(name):
            self.name = str(getattr(name, "__name__", "custom"))
            self.primary_only = False
            self._call = name
            return
        self.name = name
        self.primary_only = name in PRIMARY_LEVEL_ONLY
        if name == ZERO:
            return
        from controller.methods import METHOD_MODULES, get_method

        func = get_method(name)  # UnknownNameError lists the methods
        cls_name = STATEFUL.get(name)
        module = importlib.import_module(METHOD_MODULES[name])
        cls = getattr(module, cls_name, None) if cls_name else None
        if cls is not None:
            self._call = self.state = cls(**self.options)
            self._options_bound = True
        else:
            self._call = func

    def __call__(self, ev: EvaluatedStack) -> Solution:
        """Solve; the raw method output (no guard)."""
        if self.weights is None and not self.primary_only and self._call is not None:
            # the common case: every level, no weights (the callee gets its own kwargs dict);
            # no options: a plain call (``**{}`` costs ~0.12 us)
            if self._options_bound or not self.options:
                return self._call(ev.levels, ev.box, gradient=ev.gradient)
            return self._call(ev.levels, ev.box, gradient=ev.gradient, **self.options)
        levels = ev.levels[:1] if self.primary_only else ev.levels
        if self._call is None:  # "zero"
            t0 = time.perf_counter()
            qdot = zero_command(ev.box)
            return finish(qdot, levels, ev.box, method=ZERO, t0=t0,
                          scales=[0.0 if lev.violation(qdot) > 1e-9 else 1.0 for lev in levels])
        kwargs: dict[str, Any] = {} if self._options_bound else dict(self.options)
        W = self._weights(ev)
        if W is not None:
            kwargs["weights"] = W
        return self._call(levels, ev.box, gradient=ev.gradient, **kwargs)

    def _weights(self, ev: EvaluatedStack) -> np.ndarray | None:
        if self.weights is None:
            return None
        if isinstance(self.weights, str):
            if self.weights == "evaluated":
                return ev.weights
            return self.robot.inertia()
        return self.weights

    def reset(self) -> None:
        """Forget the state of a stateful method (e.g. the reduced-gradient minor)."""
        if self.state is not None and hasattr(self.state, "reset"):
            self.state.reset()

    def __repr__(self) -> str:
        return f"MethodRunner({self.name!r}, {self.options})"


def _runner_from(name: str | Callable[..., Solution], options: Mapping[str, Any],
                 robot: Any) -> MethodRunner:
    """A runner whose ``weights`` option ("inertia", a list, a matrix) is handled per cycle."""
    opts = dict(options)
    weights = opts.pop("weights", None)
    if isinstance(weights, str) and weights != INERTIA:
        raise InputError(f"{name} option 'weights'", f"{INERTIA!r} or a matrix", weights)
    if weights is not None and not isinstance(weights, str):
        w = np.array(weights, dtype=float)
        weights = np.diag(w) if w.ndim == 1 else w
    return MethodRunner(name, opts, weights=weights, robot=robot)


class Controller:
    """Stack + method + fallback chain + final guard. Every command ``step`` returns is finite
    and inside the box.

    Args:
        stack: the evaluated task stack.
        method: method name, or a callable with the method signature (a custom method).
        options: the method's options (``weights`` handled as in :class:`MethodRunner`).
        weights: per-cycle weights of the primary method: None or ``"evaluated"`` (the stack's).
        fallback: method names tried in order when the primary fails the guard; ``"zero"`` is
            appended when missing.
        fallback_options: per fallback name, its options.
        guard_tolerance: box tolerance before clipping [rad/s], >= 0.
    """

    def __init__(self, stack: Stack, method: str | Callable[..., Solution], *,
                 options: Mapping[str, Any] | None = None,
                 weights: Any = None, fallback: Sequence[str] = (ZERO,),
                 fallback_options: Mapping[str, Mapping[str, Any]] | None = None,
                 guard_tolerance: float = 1e-9) -> None:
        tol = float(guard_tolerance)
        if not math.isfinite(tol) or tol < 0.0:
            raise InputError("guard_tolerance", "a finite number >= 0 [rad/s]", guard_tolerance)
        self.stack = stack
        self.robot = stack.robot
        self.n = stack.n
        self._shape = (self.n,)
        self._work = np.empty(self.n)  # the clipped command of the guard's fast check (_inside)
        self.joint_names = list(self.robot.joint_names)
        self.dt = stack.dt
        self.guard_tolerance = tol
        opts = dict(options or {})
        if weights is not None:
            opts.pop("weights", None)
            self._primary = MethodRunner(method, opts, weights=weights, robot=self.robot)
        else:
            self._primary = _runner_from(method, opts, self.robot)
        #: the configured method (a MethodRunner; ``runner.state`` for stateful methods)
        self.runner = self._primary
        self.method = self._primary.name
        chain = [f for f in fallback if f != self.method or f == ZERO]
        if ZERO not in chain:
            chain.append(ZERO)
        chain = chain[: chain.index(ZERO) + 1]
        fb_opts = fallback_options or {}
        self.fallback = chain
        self._chain = [self._primary] + [_runner_from(f, fb_opts.get(f, {}), self.robot)
                                         for f in chain]
        self.last: EvaluatedStack | None = None

    @classmethod
    def from_config(cls, cfg: Any, *, method: str | None = None,
                    solver: str | None = None) -> Controller:
        """The controller a :class:`~controller.config.RedctlConfig` describes.

        Args:
            cfg: a loaded configuration (its one-shot ``targets`` are (re)applied).
            method: override the configured method. The configured options (and weights)
                belong to the configured method: another method gets the options of the
                fallback entry of that name (else none), and the configured method (with its
                options) becomes the first fallback.
            solver: QP backend (the ``backend`` option), e.g. ``"daqp"``; must be installed.

        Raises:
            UnknownNameError: unknown method or backend (the known ones listed).
        """
        from controller.methods import method_names

        name = cfg.method if method is None else method
        if name not in method_names():
            raise UnknownNameError("method", name, method_names())
        weights = None
        if name == cfg.method:
            options = dict(cfg.method_options)
            weights = "evaluated" if cfg.stack.weights_spec is not None else None
        else:
            options = dict(cfg.fallback_options.get(name, {}))
        if solver is not None:
            from controller.config import installed_backends

            known = installed_backends()
            if solver not in known:
                raise UnknownNameError("QP backend (installed)", solver, known)
            options["backend"] = solver
        fallback = list(cfg.fallback)
        fb_options = dict(cfg.fallback_options)
        if name != cfg.method:  # the configured method becomes the first fallback
            fallback.insert(0, cfg.method)
            fb_options[cfg.method] = dict(cfg.method_options)
            if cfg.stack.weights_spec is not None:
                fb_options[cfg.method]["weights"] = cfg.stack.weights_spec
        for task, fields in cfg.targets.items():
            cfg.stack.tasks[task].set_target(**fields)
        return cls(cfg.stack, name, options=options, weights=weights,
                   fallback=[f for f in fallback if f != name],
                   fallback_options=fb_options,
                   guard_tolerance=getattr(cfg, "guard_tolerance", 1e-9))

    # ------------------------------------------------------------------ targets
    def set_target(self, task_name: str, **fields: Any) -> None:
        """Set run-time references of a task; UnknownNameError / InputError on bad input."""
        self.stack.task(task_name).set_target(**fields)

    def set_checked_target(self, task_name: str, fields: Mapping[str, np.ndarray]) -> None:
        """Set references already checked against the task's ``target_fields`` (names,
        lengths, finiteness: the node's ``Target.validate``) without checking them again
        (``Task.set_checked_target``); UnknownNameError / InputError when refused."""
        self.stack.task(task_name).set_checked_target(fields)

    def reset_target(self, task_name: str) -> None:
        """The task's target timed out: fall back to its safe reference (zero feedforward)."""
        self.stack.task(task_name).reset_target()

    # ------------------------------------------------------------------ per cycle
    def _guarded(self, sol: Solution, box: Box, *,
                 violation: float | None = None) -> tuple[Solution | None, str]:
        """(solution made to pass the guard, or None, and the reason).

        ``violation``: ``box.violation(sol.qdot)`` when the caller already computed it for
        this finite, well-shaped ``qdot`` (the box check is then not repeated).
        """
        if sol.status == SOLVER_FAILED:
            why = sol.info.get("error")
            return None, f"status {SOLVER_FAILED}" + (f" ({why})" if why else "")
        qdot = sol.qdot
        if violation is None:
            qdot = np.asarray(qdot, dtype=float)
            if qdot.shape != self._shape:
                return None, f"qdot of shape {qdot.shape}"
            if not _finite(qdot):
                return None, "non-finite qdot"
            violation = box.violation(qdot)
        v = violation
        if v > self.guard_tolerance:
            return None, f"outside the box by {v:.3g}"
        if v > 0.0:
            sol.qdot = np.clip(qdot, box.lower, box.upper)
            sol.saturated = box.saturated(sol.qdot)
        return sol, "ok"

    def step(self, q: Any, *, qdot_prev: Any = None) -> Solution:
        """Evaluate, solve, guard. The returned ``qdot`` is finite and inside ``info["box"]``.

        Args:
            q: (n,) measured joint positions [rad or m].
            qdot_prev: (n,) last command [rad/s or m/s] (acceleration bounds), or None.

        Returns:
            The Solution of the method that passed the guard; ``info`` adds ``fallback``
            (that method's name when it is not the configured one, else None),
            ``raw_violation`` (box violation of the configured method's raw output [rad/s];
            inf when non-finite or when it raised), ``method_fallback`` (a method's own
            ``info["fallback"]``, e.g. reduced_gradient -> pinv, moved here), ``errors`` (``"method: reason"`` of each
            rejected attempt), ``evaluated`` (the EvaluatedStack), ``levels``, ``box``.

        Raises:
            InputError: bad ``q`` / ``qdot_prev`` (nothing is solved).
        """
        t0 = time.perf_counter()
        ev = self.stack.evaluate(q, qdot_prev=qdot_prev)
        self.last = ev
        box = ev.box
        try:
            sol = self._primary(ev)
        except _METHOD_ERRORS as exc:
            first: Solution | str = f"{self._primary.name}: {exc}"
        else:
            qd = sol.qdot
            if (sol.status != SOLVER_FAILED and type(qd) is np.ndarray and qd.dtype is _FLOAT
                    and qd.shape == self._shape and _inside(qd, box, self._work)
                    and _finite(qd)):
                # the common case: the configured method's command is inside the box as it is
                return _reported(sol, ev, None, 0.0, [], t0)
            first = sol
        return self._step_checked(ev, first, t0)

    def _step_checked(self, ev: EvaluatedStack, first: Solution | str, t0: float) -> Solution:
        """The guard and fallback chain of :meth:`step`, given the configured method's output
        (or the message of the error it raised)."""
        box = ev.box
        errors: list[str] = []
        raw_violation = math.inf
        for k, runner in enumerate(self._chain):
            if k == 0 and isinstance(first, str):
                errors.append(first)
                continue
            try:
                sol = first if k == 0 else runner(ev)
            except _METHOD_ERRORS as exc:
                errors.append(f"{runner.name}: {exc}")
                continue
            v = None
            if k == 0:
                qd = sol.qdot
                if type(qd) is not np.ndarray or qd.dtype != _FLOAT:
                    qd = np.asarray(qd, dtype=float)
                if qd.shape == self._shape and _finite(qd):
                    raw_violation = v = box.violation(qd)
            good, reason = self._guarded(sol, box, violation=v)
            if good is None:
                errors.append(f"{runner.name}: {reason}")
                continue
            return _reported(good, ev, None if k == 0 else runner.name, raw_violation, errors,
                             t0)
        raise AssertionError("unreachable: the zero fallback always passes the guard")

    def solve_raw(self, q: Any, *, method: str | None = None, qdot_prev: Any = None,
                  **options: Any) -> Solution:
        """Evaluate and solve with no guard and no fallback: the raw method output.

        Args:
            q: (n,) joint positions [rad or m].
            method: a method name (default the controller's, with its options).
            qdot_prev: (n,) last command (acceleration bounds), or None.
            **options: the method's options (only with ``method``); ``weights="inertia"``
                gives W = B(q).
        """
        ev = self.stack.evaluate(q, qdot_prev=qdot_prev)
        self.last = ev
        if method is None and not options:
            runner = self._primary
        else:
            runner = _runner_from(method or self.method, options, self.robot)
        sol = runner(ev)
        sol.info.setdefault("evaluated", ev)
        return sol

    def reset(self) -> None:
        """Forget the state of stateful methods (e.g. after a jump in q)."""
        for runner in self._chain:
            runner.reset()

    def __repr__(self) -> str:
        return f"Controller({self.stack!r}, method={self.method!r}, fallback={self.fallback})"
