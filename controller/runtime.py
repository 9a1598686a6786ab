"""The runtime controller: stack + method + fallback chain + final guard.

One :meth:`Controller.cycle` = ``stack.evaluate(q)`` + the method + the guard
(:func:`controller.guard.check_command`), returned as a :class:`~controller.guard.CycleResult`
(solution, box, fallback used, errors); :meth:`Controller.step` is the same cycle returning
its Solution. The guard makes the structural guarantee: **every command ``cycle`` / ``step``
returns is finite and inside this cycle's box**. A method output that is finite and leaves the
box by at most ``guard_tolerance`` (1e-9 rad/s) is clipped into it; anything else (NaN, inf,
farther out, a ``solver_failed`` status, or a RedctlError / LinAlgError raised by the method)
makes the controller try the next method of the fallback chain. The chain always ends with
``"zero"``: hold still, i.e. the point of the box closest to 0 (0 itself unless the position /
acceleration bounds exclude it).

Which levels a method sees: its class says (``Method.levels``): every level, treated as its
own docstring says (pinv and augmented stack all equality levels, flattened; task_priority,
sns and hqp keep the priorities), or the primary level only (reduced_gradient: the primary
level and the objective gradient; the lower levels are not passed to it).

Methods are :class:`~controller.methods.base.Method` objects built once, with their options
validated, when the controller is built; each cycle calls one prebuilt closure per method
(:func:`cycle_call`), which passes the levels it takes and, for a weighted source, W.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from controller import guard
from controller.errors import InputError, RedctlError, UnknownNameError
from controller.guard import PASSED, CycleResult, Verdict
from controller.methods import method_names
from controller.methods.base import (
    ZERO,
    FunctionMethod,
    LevelsTaken,
    Method,
    method_class,
    split_weights,
    zero_command,
)
from controller.problem import SOLVER_FAILED, Box, Solution
from controller.qp import installed_backends
from controller.stack import INERTIA, EvaluatedStack, Stack

#: errors a method may raise that make the controller fall back (and are reported in info)
_METHOD_ERRORS = (RedctlError, np.linalg.LinAlgError, ArithmeticError)
#: one cycle of a method on an evaluated stack: the levels it takes, the box, the gradient
#: and, for a weighted source, this cycle's weights
CycleCall = Callable[[EvaluatedStack], Solution]


def build_method(method: str | Method | Callable[..., Solution],
                 options: Mapping[str, Any] | None = None) -> tuple[Method, Any]:
    """(the method object, its weights source) for a method name, object or callable.

    Args:
        method: a method name (``controller.methods.method_names()`` or ``"zero"``), a
            :class:`~controller.methods.base.Method` (then no options), or a callable with the
            method signature ``f(levels, box, *, gradient=None, **options) -> Solution`` (a
            custom method; its ``__name__`` becomes the name).
        options: the method's keyword options; ``weights`` is the weights source: None,
            ``"inertia"`` (B(q) of the robot each cycle), or a constant (n,) diagonal / (n, n)
            matrix (a method whose options have ``weights`` gets it there, validated once).

    Raises:
        UnknownNameError: an unknown method name. InputError (OptionError): a bad option.
    """
    weights = (options or {}).get("weights")
    name = method if isinstance(method, str) else getattr(method, "name", None) or getattr(
        method, "__name__", "custom")
    if isinstance(weights, str) and weights != INERTIA:
        raise InputError(f"{name} option 'weights'", f"{INERTIA!r} or a matrix", weights)
    # a constant goes into the options of a method that takes it (validated once, there)
    cls = method_class(method) if isinstance(method, str) else FunctionMethod
    opts, weights = split_weights(cls, options)  # UnknownNameError lists the methods
    if isinstance(method, Method):
        if opts:
            raise InputError(f"{method.name} options", "none (the method object has its own)",
                             sorted(opts))
        return method, weights
    if isinstance(method, str):
        return cls(cls.Options.of(opts)), weights
    return FunctionMethod(method, opts), weights


def cycle_call(method: Method, weights: Any = None, robot: Any = None) -> CycleCall:
    """The per-cycle call of ``method`` on an :class:`EvaluatedStack`.

    Args:
        method: the method object (its ``levels`` decide what it is handed).
        weights: None; ``"evaluated"`` (the stack's per-cycle W); ``"inertia"`` (B(q) of the
            robot each call); or a constant (n, n) matrix.
        robot: needed for ``weights="inertia"``.

    Raises:
        InputError: weights for a method that takes none.
    """
    solve = method.solve
    primary = method.levels is LevelsTaken.PRIMARY
    if weights is None:
        if primary:
            return lambda ev: solve(ev.levels[:1], ev.box, ev.gradient)
        return lambda ev: solve(ev.levels, ev.box, ev.gradient)
    if not method.weighted:
        raise InputError(f"{method.name} option 'weights'", "not given (the method takes no "
                         "weights)", weights if isinstance(weights, str) else "a matrix")
    if isinstance(weights, str):
        if weights == "evaluated":
            def weights_of(ev: EvaluatedStack) -> Any:
                return ev.weights
        else:
            def weights_of(ev: EvaluatedStack) -> Any:
                return robot.inertia()
    else:
        def weights_of(ev: EvaluatedStack) -> Any:
            return weights

    def call(ev: EvaluatedStack) -> Solution:
        return solve(ev.levels[:1] if primary else ev.levels, ev.box, ev.gradient,
                     weights=weights_of(ev))
    return call


_new_tuple = tuple.__new__  # CycleResult from a tuple: ~0.12 us, CycleResult(...) ~0.3 us


def _reported(sol: Solution, ev: EvaluatedStack, fallback: str | None, raw_violation: float,
              errors: list[str], t0: float) -> Solution:
    """``sol`` with the cycle's entries in ``info``.

    The entries are the ones :meth:`Controller.cycle` returns as a CycleResult (see
    :meth:`Controller.step`).
    """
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


class Controller:
    """Stack + method + fallback chain + final guard.

    Every command ``step`` returns is finite and inside the box.

    Args:
        stack: the evaluated task stack.
        method: method name, a :class:`~controller.methods.base.Method` object, or a callable
            with the method signature (a custom method).
        options: the method's options (``weights`` handled as in :func:`build_method`).
        weights: per-cycle weights of the primary method: None or ``"evaluated"`` (the stack's).
        fallback: method names tried in order when the primary fails the guard; ``"zero"`` is
            appended when missing.
        fallback_options: per fallback name, its options.
        guard_tolerance: box tolerance before clipping [rad/s], >= 0.

    Attributes:
        primary: the configured method object (e.g. a ReducedGradient, with its state).
        methods: the method objects of the chain: the primary, then the fallbacks.
    """

    def __init__(self, stack: Stack, method: str | Method | Callable[..., Solution], *,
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
        self._work = np.empty(self.n)  # scratch of the guard's fast path (check_command)
        self.joint_names = list(self.robot.joint_names)
        self.dt = stack.dt
        self.guard_tolerance = tol
        opts = dict(options or {})
        if weights is not None:
            opts.pop("weights", None)
        self.primary, source = build_method(method, opts)
        self.method = self.primary.name
        chain = [f for f in fallback if f != self.method or f == ZERO]
        if ZERO not in chain:
            chain.append(ZERO)
        chain = chain[: chain.index(ZERO) + 1]
        fb_opts = fallback_options or {}
        self.fallback = chain
        built = [(self.primary, source if weights is None else weights)]
        built += [build_method(f, fb_opts.get(f, {})) for f in chain]
        self.methods = [m for m, _ in built]
        #: (name, per-cycle call) of the primary and of every fallback, in order
        self._chain = [(m.name, cycle_call(m, w, self.robot)) for m, w in built]
        self._solve = self._chain[0][1]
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
        """Set references already checked against the task's ``target_fields``.

        Their names, lengths and finiteness were checked (the node's ``Target.validate``) and
        are not checked again (``Task.set_checked_target``); UnknownNameError / InputError when
        refused.
        """
        self.stack.task(task_name).set_checked_target(fields)

    def reset_target(self, task_name: str) -> None:
        """The task's target timed out: fall back to its safe reference (zero feedforward)."""
        self.stack.task(task_name).reset_target()

    # ------------------------------------------------------------------ per cycle
    def _guarded(self, sol: Solution, box: Box,
                 verdict: Verdict | None = None) -> tuple[Solution | None, str]:
        """(solution made to pass the guard, or None, and the reason).

        ``verdict``: the guard's verdict on ``sol.qdot`` when the caller already has it
        (:func:`controller.guard.check_command` with this box and ``guard_tolerance``).
        """
        if sol.status == SOLVER_FAILED:
            why = sol.info.get("error")
            return None, f"status {SOLVER_FAILED}" + (f" ({why})" if why else "")
        if verdict is None:
            verdict = guard.check_command(sol.qdot, box.lower, box.upper,
                                          tol=self.guard_tolerance)
        if not verdict.passed:
            return None, verdict.reason
        if verdict.excess > 0.0:  # within the tolerance: clipped into the box
            sol.qdot = np.clip(np.asarray(sol.qdot, dtype=float), box.lower, box.upper)
            sol.saturated = box.saturated(sol.qdot)
        return sol, "ok"

    def cycle(self, q: Any, *, qdot_prev: Any = None, h: float | None = None) -> CycleResult:
        """Evaluate, solve, guard: one control cycle, as a typed result.

        Args:
            q: (n,) measured joint positions [rad or m].
            qdot_prev: (n,) last command [rad/s or m/s] (acceleration bounds), or None.
            h: the time since ``qdot_prev`` was sent [s], ``0 < h <= dt`` (None: ``dt``): the
                box's acceleration bound is ``a_max * h`` (:meth:`Stack.evaluate
                <controller.stack.Stack.evaluate>`).

        Returns:
            A :class:`~controller.guard.CycleResult`: the Solution of the method that passed
            the guard (its ``qdot`` finite and inside ``box``), this cycle's ``box``,
            ``fallback`` (that method's name when it is not the configured one, else None),
            ``errors`` (``"method: reason"`` of each rejected attempt), ``raw_violation`` (box
            violation of the configured method's raw output [rad/s]; inf when non-finite or
            when it raised), ``evaluated`` (the EvaluatedStack) and ``cycle_time`` [s]: the
            entries :meth:`step` writes into the solution's ``info``, read back in this one
            place (``step`` builds no result object: it stays as fast as before).

        Raises:
            InputError: bad ``q`` / ``qdot_prev`` (nothing is solved).
        """
        sol = self.step(q, qdot_prev=qdot_prev, h=h)
        info = sol.info
        errors = info["errors"]
        return _new_tuple(CycleResult, (sol, info["box"], info["fallback"],
                                        tuple(errors) if errors else (), info["raw_violation"],
                                        info["evaluated"], info["cycle_time"]))

    def step(self, q: Any, *, qdot_prev: Any = None, h: float | None = None) -> Solution:
        """Evaluate, solve, guard: :meth:`cycle` without the result object.

        The arguments ``q``, ``qdot_prev`` and ``h`` are :meth:`cycle`'s. The returned ``qdot``
        is finite and inside ``info["box"]``.

        Returns:
            The Solution of the method that passed the guard (``cycle(q).solution``); its
            ``info`` adds the entries of the :class:`~controller.guard.CycleResult`:
            ``fallback`` (that method's name when it is not the configured one, else None),
            ``raw_violation`` (box violation of the configured method's raw output [rad/s];
            inf when non-finite or when it raised), ``errors`` (``"method: reason"`` of each
            rejected attempt, a list), ``evaluated`` (the EvaluatedStack), ``levels``, ``box``,
            ``cycle_time``, and ``method_fallback`` (a method's own ``info["fallback"]``, e.g.
            reduced_gradient -> pinv, moved here).

        Raises:
            InputError: bad ``q`` / ``qdot_prev`` (nothing is solved).
        """
        t0 = time.perf_counter()
        ev = self.stack.evaluate(q, qdot_prev=qdot_prev, h=h)
        self.last = ev
        box = ev.box
        try:
            sol = self._solve(ev)
        except _METHOD_ERRORS as exc:
            return self._step_checked(ev, f"{self.method}: {exc}", None, t0)
        verdict = guard.check_command(sol.qdot, box.lower, box.upper, tol=self.guard_tolerance,
                                      work=self._work)
        if verdict is PASSED and sol.status != SOLVER_FAILED:
            # the common case: the configured method's command is inside the box as it is
            return _reported(sol, ev, None, 0.0, [], t0)
        return self._step_checked(ev, sol, verdict, t0)

    def _step_checked(self, ev: EvaluatedStack, first: Solution | str, verdict: Verdict | None,
                      t0: float) -> Solution:
        """The guard and fallback chain of :meth:`step`.

        ``first`` is the configured method's output, with ``verdict`` the guard's verdict on
        it, or the message of the error it raised.
        """
        box = ev.box
        errors: list[str] = []
        raw_violation = math.inf
        for k, (name, call) in enumerate(self._chain):
            if k == 0:
                if isinstance(first, str):
                    errors.append(first)
                    continue
                sol = first
                raw_violation = verdict.excess if verdict is not None else math.inf
            else:
                try:
                    sol = call(ev)
                except _METHOD_ERRORS as exc:
                    errors.append(f"{name}: {exc}")
                    continue
                verdict = None
            good, reason = self._guarded(sol, box, verdict)
            if good is None:
                errors.append(f"{name}: {reason}")
                continue
            return _reported(good, ev, None if k == 0 else name, raw_violation, errors, t0)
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
            call = self._solve
        else:
            call = cycle_call(*build_method(method or self.method, options), self.robot)
        sol = call(ev)
        sol.info.setdefault("evaluated", ev)
        return sol

    def reset(self) -> None:
        """Forget the state of stateful methods (e.g. after a jump in q)."""
        for method in self.methods:
            method.reset()

    def __repr__(self) -> str:
        return f"Controller({self.stack!r}, method={self.method!r}, fallback={self.fallback})"


__all__ = ["Controller", "build_method", "cycle_call", "zero_command"]
