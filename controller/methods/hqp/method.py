r"""Hierarchical QP (HQP): strict priorities by a lexicographic cascade of small QPs.

Kanoun, Lamiraux, Wieber (2011). Level 0 is the hard box ``lower <= qdot <= upper``. Each
level k, in priority order, minimises the norm of its slack ``w_k``

* equality level ``A_k qdot = b_k``: ``w_k = A_k qdot - b_k``,
* inequality level ``l_k <= A_k qdot <= u_k``: ``l_k <= A_k qdot - w_k <= u_k``,

while the optimal slacks of all higher levels stay fixed. A last level makes ``qdot`` unique:
the minimum ``||qdot||``, or, with a ``gradient``, the ``qdot`` closest to ``step * gradient``
in the freedom left (the HQP counterpart of the projected gradient).

How the slacks are fixed (see :mod:`controller.methods.hqp.cascade`): an equality level's
optimal slack is unique, so its optimal set is ``{x: A_k x = A_k x_k*}``; it is imposed by
parametrising the null space ``x = x_k* + Z z`` (pivoted QR; no equality is handed to a
solver). An inequality row met at the optimum stays as ``l - tol <= a x <= u + tol``; a row
violated at the optimum (or with ``l == u``) is pinned at its value the same way as an
equality. A level whose optimum is found in closed form (the least-squares optimum in the
current parametrisation is inside the box and the fixed rows) skips its QP: it *is* the
constrained optimum (``fast=True``).

``scaling``: a scaled equality level that cannot be met first maximises ``s in [0, 1]`` with
``A_k qdot = s b_k`` (higher levels fixed, box) so the task keeps its direction (SNS-like);
then the lower levels and the min-norm level act at that scale. ``Solution.scales[k]`` is s.

Compiled: the closed form (box free, equality levels) and the active-set cascade (box active,
inequality levels; its own dual active-set QP solver, warm-started by :class:`Hqp` across
cycles) of :mod:`controller.methods.hqp._kernel`; they decline what they do not cover, and
the reference cascade (:mod:`controller.methods.hqp.cascade` and the backend) answers.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from controller.errors import SolverError
from controller.guard import into_box
from controller.methods.base import Method, MethodOptions, OptionError, boolean, option, register
from controller.methods.hqp.cascade import Cascade, run
from controller.methods.hqp.state import Resume
from controller.problem import (
    INFEASIBLE,
    OK,
    PARTIAL,
    SOLVER_FAILED,
    Box,
    Level,
    Solution,
    check_stack,
    priority_status,
)
from controller.qp import QPBackend, get_backend

try:  # the compiled closed-form kernel (setup.py builds it where a C compiler is found)
    from controller.methods.hqp._kernel import active_cascade as _compiled_active
    from controller.methods.hqp._kernel import equality_cascade as _compiled_cascade
    from controller.methods.hqp._kernel import point_report as _compiled_report
except ImportError:  # not built: the reference path computes it (cascade.run, _solution)
    _compiled_cascade = _compiled_report = _compiled_active = None

#: True when the compiled closed-form kernel is in use (else the cascade's optimistic run)
COMPILED_KERNEL = _compiled_cascade is not None

_INF = float("inf")
#: key of the ``warm`` dict (beside the kernel's active sets): the last cycle needed QPs
_ACTIVE = "last_cycle_active"
_min_reduce = np.minimum.reduce
_any = np.logical_or.reduce


def _backend(method: str, name: str, value: Any) -> str | QPBackend:
    """A QPBackend instance, or the name of an installed backend (UnknownNameError lists them)."""
    if isinstance(value, QPBackend):
        return value
    if not isinstance(value, str):
        raise OptionError(method, name, "a QP backend name or instance", repr(value))
    get_backend(value)  # (the shared instance: cheap once it exists)
    return value


def _scaling(method: str, name: str, value: Any) -> bool | tuple[bool, ...]:
    """A bool, or one bool per level (the count is checked against the stack)."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    try:
        flags = tuple(value)
    except TypeError:
        raise OptionError(method, name, "a bool or one bool per level", repr(value)) from None
    for k, flag in enumerate(flags):
        if not isinstance(flag, (bool, np.bool_)):
            raise OptionError(method, name, f"a bool or one bool per level (entry {k}: a bool)",
                              repr(value))
    return tuple(bool(f) for f in flags)


def _finite(method: str, name: str, value: Any) -> float:
    if isinstance(value, bool):
        raise OptionError(method, name, "a finite number", repr(value))
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise OptionError(method, name, "a finite number", repr(value)) from None
    if not abs(x) < _INF:
        raise OptionError(method, name, "a finite number", value)
    return x


def _nonneg(method: str, name: str, value: Any) -> float:
    x = _finite(method, name, value)
    if not 0.0 <= x:
        raise OptionError(method, name, "a finite number >= 0", value)
    return x


@dataclass(frozen=True)
class HqpOptions(MethodOptions):
    """Options of :func:`hqp`.

    Attributes:
        backend: QP backend name (see :func:`controller.qp.installed_backends`: a native
            one such as ``"daqp"``, or ``"qpsolvers:<name>"`` for a solver qpsolvers has
            installed) or instance; None for :data:`controller.qp.DEFAULT_BACKEND`.
        scaling: True to scale every unmet equality level, or one bool per level.
        regularization: weight of ``||z||^2`` in every equality-level QP, relative to the
            largest diagonal entry of its Hessian ``M'M`` (at least 1); keeps the QP definite
            when the level leaves freedom and biases the level optimum by O(it); a level met
            as well as without the box is then refined on its least-squares set (no bias).
        step: gain on ``gradient`` [s, or the objective's units per rad/s].
        fast: skip a level's QP when its closed-form optimum is feasible (exact shortcut).
        tol: slack norm above which a level counts as unmet (status ``infeasible``).
        rank_tol: rank threshold of the QRs, times ``max(1, largest row norm of A Z)``.
        box_tol: relaxation of the box inside the cascade [rad/s]; the output is clipped.
        ineq_tol: slack under which an inequality row counts as met; relaxation of fixed rows.
        kernel: use the compiled kernel where it is built and covers the stack (``fast``, no
            scaled level): the closed form, else the active-set cascade, whose own QP solver
            then replaces the backend (the backend solves what the kernel declines); False:
            the reference cascade and the backend only.
    """

    method: ClassVar[str] = "hqp"
    backend: str | QPBackend | None = option(None, _backend)
    scaling: bool | tuple[bool, ...] = option(False, _scaling)
    regularization: float = option(1e-10, _nonneg)
    step: float = option(1.0, _finite)
    fast: bool = option(True, boolean)
    tol: float = option(1e-6, _nonneg)
    rank_tol: float = option(1e-10, _nonneg)
    box_tol: float = option(1e-10, _nonneg)
    ineq_tol: float = option(1e-9, _nonneg)
    kernel: bool = option(True, boolean)


_DEFAULTS = HqpOptions()


def hqp(levels: Sequence[Level], box: Box, *, gradient: Any = None, **options: Any) -> Solution:
    """Strict-priority joint velocity by the HQP cascade.

    Args:
        levels: priority levels, highest first (equality or inequality rows in qdot).
        box: the hard joint-velocity bounds [rad/s or m/s].
        gradient: (n,) gradient of an objective to ascend; the last level then seeks the
            qdot closest to ``step * gradient`` (else the minimum-norm qdot).
        **options: the fields of :class:`HqpOptions` (``backend``, ``scaling``,
            ``regularization``, ``step``, ``fast``, ``tol``, ``rank_tol``, ``box_tol``,
            ``ineq_tol``, ``kernel``).

    Returns:
        A :class:`Solution`; ``info`` holds ``backend``, ``slacks`` (per level, against the
        scaled target), ``qp_levels`` (levels that needed a QP; ``("exact", k)``: the
        refinement of level k), ``iterations``,
        ``box_violation_raw`` (before clipping), ``free_dims`` (freedom left at the end);
        ``kernel`` (``"active_set"``) when the compiled active-set cascade answered, or
        ``kernel_declined`` (why it left the cycle to the reference cascade).
    """
    t0 = time.perf_counter()
    opts = HqpOptions.of(options) if options else _DEFAULTS
    be = opts.backend if isinstance(opts.backend, QPBackend) else get_backend(opts.backend)
    return _hqp(levels, box, gradient, opts, be, t0, None)


def _hqp(levels: Sequence[Level], box: Box, gradient: Any, opts: HqpOptions, be: QPBackend,
         t0: float, warm: dict | None) -> Solution:
    """The HQP solution with validated options and the backend ``be``.

    ``warm``: the compiled active-set kernel's active sets of the previous cycle (updated),
    or None (cold starts).
    """
    g = check_stack(levels, box, gradient, method="hqp")
    flags = _scaling_flags(opts.scaling, levels)
    fast, step, tol, rank_tol, box_tol = opts.fast, opts.step, opts.tol, opts.rank_tol, opts.box_tol
    lower, upper = box.lower, box.upper
    target = None if g is None else step * g
    resume = None
    declined = None
    if _compiled_cascade is not None and opts.kernel and fast and not any(flags):
        # (the closed form is skipped while the last cycle needed the active-set QPs: the
        # box stays active for many cycles in a row, and the active-set cascade gives the
        # closed form's point too when nothing is active)
        if not (warm and warm.get(_ACTIVE)) and all(lev.is_equality for lev in levels):
            # equality-only stack: the compiled closed-form cascade (the optimistic run of
            # cascade.run, exact when its point is in the box)
            compiled = _compiled_cascade(levels, lower, upper, target, rank_tol, box_tol)
            if type(compiled) is Resume:  # its point leaves the box: QPs are needed
                resume = compiled
            elif compiled is not None:  # (None: a case it declines)
                return _closed_solution(compiled, levels, be, tol, t0)
        # the box active, inequality levels, a declined level: the compiled active-set
        # cascade; when it declines (a QP it cannot solve), the reference cascade below
        active = _compiled_active(levels, lower, upper, target, opts.regularization, rank_tol,
                                  box_tol, opts.ineq_tol, warm)
        if type(active) is tuple:
            x, free_dims, qp_levels, iterations = active
            if warm is not None:
                warm[_ACTIVE] = bool(qp_levels)
            sol = _solution(x, qp_levels, iterations, free_dims, levels, box, be,
                            [1.0] * len(levels), [], tol, t0)
            sol.info["kernel"] = "active_set"
            return sol
        declined = active
    x0 = np.minimum(np.maximum(lower, 0.0), upper)
    cas = Cascade(lower, upper, x0, be, fast=fast, reg=opts.regularization, rank_tol=rank_tol,
                  box_tol=box_tol, ineq_tol=opts.ineq_tol)
    start = 0
    if resume is not None:  # the levels above resume.level are solved already (closed form)
        start = resume.level
        cas.x, cas.Z, cas.at_origin = resume.x, resume.Z, resume.at_origin
    try:
        scales, fallback = run(cas, levels, flags, target, tol, start=start,
                               resumed=resume is not None)
    except SolverError as err:
        sol = _failed(cas, levels, box, be, err, t0)
    else:
        sol = _solution(cas.x, cas.qp_levels, cas.iterations, cas.dim, levels, box, be, scales,
                        fallback, tol, t0)
    if declined is not None:  # why the compiled kernel left this cycle to the reference
        sol.info["kernel_declined"] = declined
    return sol


@register
class Hqp(Method):
    """:func:`hqp` as a method object; the backend is looked up once, at construction."""

    name = "hqp"
    Options = HqpOptions

    def __init__(self, options: HqpOptions | None = None, **kwargs: Any) -> None:
        super().__init__(options, **kwargs)
        be = self.options.backend
        #: the QP backend instance used by every solve
        self.backend = be if isinstance(be, QPBackend) else get_backend(be)
        #: the compiled kernel's active sets of the last cycle, by QP (its warm start: they
        #: change the iteration counts, not the solution)
        self.warm: dict = {}

    def solve(self, levels: Sequence[Level], box: Box, gradient: Any = None) -> Solution:
        """The :func:`hqp` solution with this object's options and backend."""
        return _hqp(levels, box, gradient, self.options, self.backend, time.perf_counter(),
                    self.warm)

    def reset(self) -> None:
        """Forget the compiled kernel's warm-start active sets (cold starts next cycle)."""
        self.warm.clear()

    def check(self, levels: Sequence[Level], box: Box) -> None:
        """Any level; ``scaling`` must fit the levels (one bool each, False for inequality)."""
        _scaling_flags(self.options.scaling, levels)


def _scaling_flags(scaling: bool | Sequence[bool], levels: Sequence[Level]) -> list[bool]:
    if scaling is False:  # the default
        return [False] * len(levels)
    if isinstance(scaling, (bool, np.bool_)):
        return [bool(scaling) and lev.is_equality for lev in levels]
    flags = list(scaling)
    if len(flags) != len(levels):
        raise OptionError("hqp", "scaling", f"a bool or {len(levels)} bools (one per level)",
                          f"{len(flags)} values")
    for k, (flag, lev) in enumerate(zip(flags, levels)):
        if not isinstance(flag, (bool, np.bool_)):
            raise OptionError("hqp", "scaling", f"a bool at entry {k}", repr(flag))
        if flag and not lev.is_equality:
            raise OptionError("hqp", "scaling", f"False at entry {k}: level {lev.name!r} is an "
                              "inequality level", True)
    return [bool(f) for f in flags]


def _slack(lev: Level, qdot: np.ndarray, scale: float) -> float:
    """Norm of the level's violation by ``qdot`` against its (scaled) target."""
    y = lev.A.dot(qdot)
    if lev.is_equality:
        w = np.subtract(y, lev.lower if scale == 1.0 else scale * lev.lower, out=y)
    else:
        w = np.maximum(lev.lower - y, 0.0) + np.maximum(y - lev.upper, 0.0)
    return math.sqrt(float(w.dot(w)))


def _solution(qdot: np.ndarray, qp_levels: list[Any], iterations: list[int | None],
              free_dims: int, levels: Sequence[Level], box: Box, be: QPBackend,
              scales: list[float], fallback: list[int], tol: float, t0: float) -> Solution:
    """The Solution of the cascade's point ``qdot``.

    The point is clipped into the box when it leaves it by the cascade's tolerance.
    """
    lower, upper = box.lower, box.upper
    unscaled = all(s == 1.0 for s in scales)
    report = None
    if unscaled and _compiled_report is not None:
        report = _compiled_report(levels, qdot, lower, upper)  # (None: unusual arrays)
    if report is not None:  # margins, clip and slacks in one compiled call
        qdot, margin, closest, raw, slacks = report
        residuals = slacks.copy()
    else:
        qdot, margin, closest, raw = into_box(qdot, lower, upper)
        slacks, residuals = _slacks(levels, qdot, scales, unscaled)
    unmet = [k for k, sl in enumerate(slacks) if sl > tol]
    status = priority_status(unmet, scales)
    # the rule of Box.saturated (tolerance 1e-9), without its per-element Python loop
    saturated = () if closest > 1e-9 else tuple((margin <= 1e-9).nonzero()[0].tolist())
    info = {"backend": be.name, "slacks": slacks, "qp_levels": qp_levels,
            "iterations": iterations, "box_violation_raw": raw, "free_dims": free_dims,
            "unmet_levels": unmet}
    if fallback:
        info["scale_fallback"] = fallback
    return Solution(qdot=qdot, scales=scales, residuals=residuals, saturated=saturated,
                    status=status, solve_time=time.perf_counter() - t0, method="hqp", info=info)


def _slacks(levels: Sequence[Level], qdot: np.ndarray, scales: list[float],
            unscaled: bool) -> tuple[list[float], list[float]]:
    """(each level's slack against its scaled target, against its full target)."""
    if unscaled:
        slacks = []
        for lev in levels:
            if lev.is_equality:  # _slack inlined: the common case
                w = lev.A.dot(qdot)
                w -= lev.lower
                slacks.append(math.sqrt(w.dot(w)))
            else:
                slacks.append(_slack(lev, qdot, 1.0))
        return slacks, slacks.copy()
    slacks = [_slack(lev, qdot, s) for lev, s in zip(levels, scales)]
    residuals = [sl if s == 1.0 else _slack(lev, qdot, 1.0)
                 for lev, s, sl in zip(levels, scales, slacks)]
    return slacks, residuals


def _closed_solution(compiled: tuple[np.ndarray, int, np.ndarray, float, float, list[float]],
                     levels: Sequence[Level], be: QPBackend, tol: float, t0: float) -> Solution:
    """The Solution of the compiled kernel's output.

    It is what :func:`_solution` makes of the reference cascade's point, with the margins, the
    clipping and the slacks done in C.
    """
    qdot, free_dims, margin, closest, raw, slacks = compiled
    unmet = [k for k, sl in enumerate(slacks) if sl > tol]
    # priority_status with every scale 1
    status = OK if not unmet else INFEASIBLE if unmet[0] == 0 else PARTIAL
    saturated = () if closest > 1e-9 else tuple((margin <= 1e-9).nonzero()[0].tolist())
    info = {"backend": be.name, "slacks": slacks, "qp_levels": [], "iterations": [],
            "box_violation_raw": raw, "free_dims": free_dims, "unmet_levels": unmet}
    return Solution(qdot=qdot, scales=[1.0] * len(levels), residuals=slacks.copy(),
                    saturated=saturated, status=status, solve_time=time.perf_counter() - t0,
                    method="hqp", info=info)


def _failed(cas: Cascade, levels: Sequence[Level], box: Box, be: QPBackend, err: SolverError,
            t0: float) -> Solution:
    qdot = cas.x
    info = {"backend": be.name, "error": str(err), "failed_level": err.level,
            "solver_status": err.status, "qp_levels": cas.qp_levels, "iterations": cas.iterations}
    return Solution(qdot=qdot, scales=[1.0] * len(levels),
                    residuals=[lev.violation(qdot) for lev in levels],
                    saturated=box.saturated(qdot), status=SOLVER_FAILED,
                    solve_time=time.perf_counter() - t0, method="hqp", info=info)
