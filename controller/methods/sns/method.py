r"""Saturation in the Null Space (SNS) for a stack of prioritised equality tasks under a box.

Flacco, De Luca, Khatib, "Control of redundant robots under hard joint constraints:
Saturation in the Null Space", IEEE T-RO 31(3), 2015: multi-task SNS with task scaling, and
``optimal=True`` for Opt-SNS (minimum norm at the largest feasible scale, per level; see
:mod:`controller.methods.sns.optimal`).

Level k acts in the null space ``Z`` of the levels above (orthonormal basis, so a lower level
never changes what a higher one realises) and produces an increment
``delta = delta_N + Zf (J_k Zf)^# (s_k b_k - J_k (qdot_{k-1} + delta_N))``:
joints that would leave the box are pinned at their bound one by one (most critical first),
the task right-hand side ``b_k`` is scaled by ``s_k in [0, 1]`` only as much as needed, so the
task keeps its direction: ``J_k qdot = s_k b_k``. The first level must meet this exactly: when
``b_1`` is outside the range of ``J_1`` (a singular Jacobian), the only direction-keeping command
is ``J_1 qdot = 0``, scale 0 (as the LP ``max s : J qdot = s b, box``). Lower levels keep the
least-squares answer of task priority (what they can reach in the space left to them) and are
listed in ``info["unmet_levels"]`` when not met. Velocities in rad/s (or m/s), task rows in the
task's units.

Speed: a cycle where no joint saturates (every level's unsaturated increment fits the box) is
what the plain path makes of it level by level, and the compiled kernel
(``sns_unsaturated`` of :mod:`controller.methods.sns._kernel`, built by setup.py) computes
it in one call; it declines every other case (a saturating level, a rank decision too close
to call, see its docstring), which the plain per-level path below
(:func:`~controller.methods.sns.level.sns_level`) then solves from the first level. That
path is the reference: the test oracle of the kernel, and what runs without a C compiler.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from controller.errors import MethodError
from controller.guard import into_box
from controller.methods.base import Method, MethodOptions, OptionError, boolean, option, register
from controller.methods.sns.level import (
    LevelResult,
    QRFactor,
    level_factor,
    lstsq,
    sns_level,
)
from controller.methods.sns.optimal import optimal_level
from controller.problem import (
    BOX_VIOLATED,
    INFEASIBLE,
    OK,
    PARTIAL,
    Box,
    Level,
    Solution,
    check_stack,
    priority_status,
)

try:  # the compiled unsaturated path (setup.py builds it where a C compiler is found)
    from controller.methods.sns._kernel import sns_unsaturated as _compiled_unsaturated
except ImportError:  # not built: the reference path (the loop of _sns) computes it
    _compiled_unsaturated = None

#: True when the compiled unsaturated path is in use
COMPILED_KERNEL = _compiled_unsaturated is not None

_F64 = np.dtype(np.float64)


def _finite(method: str, name: str, value: Any) -> float:
    """A finite float (bool refused)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise OptionError(method, name, "a finite number", repr(value)) from None
    if isinstance(value, bool) or not math.isfinite(x):
        raise OptionError(method, name, "a finite number", repr(value))
    return x


def _nonneg(method: str, name: str, value: Any) -> float:
    x = _finite(method, name, value)
    if x < 0.0:
        raise OptionError(method, name, "a number >= 0", repr(value))
    return x


def _rcond(method: str, name: str, value: Any) -> float:
    x = _finite(method, name, value)
    if not 0.0 < x < 1.0:
        raise OptionError(method, name, "a number in (0, 1)", repr(value))
    return x


def _max_iter(method: str, name: str, value: Any) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise OptionError(method, name, "an integer >= 1 or None", repr(value))
    return int(value)


@dataclass(frozen=True)
class SnsOptions(MethodOptions):
    """Options of :func:`sns`.

    Attributes:
        optimal: Opt-SNS: minimum-norm increment per level at the largest feasible scale.
        step: gain on the gradient (negative descends).
        tol: slack on the box in the saturation tests [rad/s]; the output is finally clipped
            to the box (the clip size is ``info["box_correction"]``).
        rcond, atol: rank tolerances: a pivot of the QR of ``(J Z)^T`` counts when above
            ``max(rcond * scale, atol)``, scale ``|R_00|`` for the first level and ``|J|_F``
            below it (a task in the row space of the levels above has rank 0, it is not
            inverted).
        max_iter: Opt-SNS active-set steps per level (None: ``10 n + 10``).
        res_tol: a level is met when ``|J_k qdot - s_k b_k|`` is at most
            ``res_tol * max(1, |b_k|)`` [task units]; the same test decides whether the first
            level's ``b`` is in the range of its Jacobian.
    """

    method: ClassVar[str] = "sns"
    optimal: bool = option(False, boolean)
    step: float = option(1.0, _finite)
    tol: float = option(1e-10, _nonneg)
    rcond: float = option(1e-9, _rcond)
    atol: float = option(1e-12, _nonneg)
    max_iter: int | None = option(None, _max_iter)
    res_tol: float = option(1e-7, _nonneg)


_DEFAULTS = SnsOptions()


def _first_reachable(J: np.ndarray, b: np.ndarray, base: QRFactor | None,
                     res_tol: float) -> bool:
    """Whether ``b`` is in the range of ``J`` (first level, factor ``base`` of ``J``).

    It is when the least-squares residual ``|J J^# b - b|`` is at most
    ``res_tol * max(1, |b|)`` [task units].
    """
    d = -b if base is None or base.rank == 0 else J @ lstsq(base, b) - b
    return math.sqrt(float(d @ d)) <= res_tol * max(1.0, math.sqrt(float(b @ b)))


def _level(J: np.ndarray, b: np.ndarray, qd: np.ndarray, Z: np.ndarray | None, lo: np.ndarray,
           hi: np.ndarray, kw: dict[str, Any], first: bool, base: QRFactor | None = None
           ) -> tuple[LevelResult, bool]:
    """Basic SNS for one level.

    For the first level with a box excluding 0, when SNS from 0 does not meet the task
    unscaled, SNS is also run from ``q0``, the box point nearest 0, as if a level above had
    produced it (the task compensating ``J q0``), and the larger feasible scale is kept
    (``delta`` is then the whole velocity ``q0 + increment`` [rad/s]). ``base``: the factor
    of ``J Z`` when the caller has it (see :func:`sns_level`). Returns the result and whether
    it is the one from ``q0``.
    """
    res = sns_level(J, b, qd, Z, lo, hi, at_rest=first, base=base, **kw)
    if not first or (res.feasible and res.scale >= 1.0) or (
            np.maximum.reduce(lo, initial=0.0) <= 0.0 <= np.minimum.reduce(hi, initial=0.0)):
        return res, False
    q0 = np.minimum(np.maximum(0.0, lo), hi)
    alt = sns_level(J, b, q0, Z, lo, hi, at_rest=False, base=res.base, **kw)
    it = res.iterations + alt.iterations
    if alt.feasible and (not res.feasible or alt.scale > res.scale):
        return alt._replace(delta=q0 + alt.delta, iterations=it), True
    return res._replace(iterations=it), False


#: what is recorded of a level: name, scale, saturated, sides, iterations, rank, feasible,
#: partial, reachable (the first keys of its ``info["levels"]`` entry, in this order)
_Record = tuple


def _finish(levels: Sequence[Level], records: list[_Record], qd: np.ndarray,
            res_tol: float) -> tuple[list[dict[str, Any]], list[float], list[int], list[int]]:
    """The per-level report of the velocity ``qd``.

    Returns ``info["levels"]`` (each record plus ``residual`` = ``|A_k qd - s_k b_k|``,
    ``met_residual`` and ``met``), the residuals ``|A_k qd - b_k|``, the unmet levels and
    the levels whose residual after scaling is above tolerance.
    """
    per_level, residuals, unmet, off = [], [], [], []
    for k, lev in enumerate(levels):
        name, s, sat, sides, it, rank, feasible, partial, reachable = records[k]
        b = lev.lower
        y = lev.A.dot(qd)
        d = y - b
        r = math.sqrt(d.dot(d))
        if s == 1.0:
            r_s = r
        elif s == 0.0:
            r_s = math.sqrt(y.dot(y))
        else:
            d = y - s * b
            r_s = math.sqrt(d.dot(d))
        ok = r_s <= res_tol or r_s <= res_tol * math.sqrt(b.dot(b))  # res_tol * max(1, |b|)
        met = ok and s >= 1.0 - 1e-9
        per_level.append({"name": name, "scale": s, "saturated": sat, "sides": sides,
                          "iterations": it, "rank": rank, "feasible": feasible,
                          "partial": partial, "reachable": reachable, "residual": r_s,
                          "met_residual": ok, "met": met})
        residuals.append(r)
        if not met:
            unmet.append(k)
            if not ok:
                off.append(k)
    return per_level, residuals, unmet, off


def _compiled_solution(compiled: tuple[Any, ...], levels: Sequence[Level], res_tol: float,
                       optimal: bool, t0: float) -> Solution:
    """The Solution of the compiled unsaturated path's output.

    It is what the reference path makes of such a cycle (every scale 1, nothing saturated,
    no clip), with the residuals computed in C.
    """
    qd, margin, ranks, residuals, b_norms, iterations, gradient_step = compiled
    per_level, unmet, saturated_sets = [], [], []
    reachable: bool | None = True  # the first level's b is in range; None below it
    for k, (lev, rank, r, b_norm) in enumerate(zip(levels, ranks, residuals, b_norms)):
        ok = r <= res_tol or r <= res_tol * b_norm  # res_tol * max(1, |b|), as _finish
        sat: list[int] = []  # the same list in the level's entry and in saturated_sets
        saturated_sets.append(sat)
        per_level.append({"name": lev.name, "scale": 1.0, "saturated": sat, "sides": [],
                          "iterations": 1 if rank >= 0 else 0, "rank": max(rank, 0),
                          "feasible": True, "partial": 0.0, "reachable": reachable,
                          "residual": r, "met_residual": ok, "met": ok})
        reachable = None
        if not ok:
            unmet.append(k)
    scales = [1.0] * len(levels)
    info = {"iterations": iterations, "levels": per_level, "unmet_levels": unmet,
            "saturated_sets": saturated_sets,
            "gradient_scale": 1.0 if gradient_step else None, "box_correction": 0.0,
            "optimal": bool(optimal)}
    # _status(unmet, scales, 0.0, tol) with every scale 1 and no clip, written out
    status = OK if not unmet else INFEASIBLE if unmet[0] == 0 else PARTIAL
    # positional (the field order of Solution): ~0.4 us less than keywords
    return Solution(qd, scales, residuals, _at_bound(margin), status,
                    time.perf_counter() - t0, "sns", None, None, info)


def _at_bound(margin: np.ndarray) -> tuple[int, ...]:
    """Joints within 1e-9 of a bound (the rule of ``Box.saturated``, from the margins).

    (A comprehension over the floats: half the cost of ``nonzero`` for a few joints.)
    """
    return tuple([i for i, m in enumerate(margin.tolist()) if m <= 1e-9])


def _status(off: list[int], scales: list[float], correction: float, tol: float) -> str:
    """The status: :func:`controller.problem.priority_status`, or ``box_violated``.

    From the levels ``off`` whose residual after scaling is above ``res_tol`` (a first level
    that found no feasible scale has scale 0: ``infeasible``); ``box_violated`` (never
    expected) when the final clip was larger than ~``1e3 tol`` [rad/s].
    """
    if correction > 1e3 * tol + 1e-9:
        return BOX_VIOLATED  # the saturation keeps every level inside: an internal error
    return priority_status(off, scales)


def _valid(levels: Sequence[Level], box: Box, gradient: Any) -> np.ndarray | None:
    """The checks of :func:`controller.problem.check_stack`, plus equality levels only.

    Returns the gradient (the caller's array when it is a valid float (n,) array already:
    sns only reads it).
    """
    lo = box.lower
    n = lo.shape[0]
    for lev in levels:
        if type(lev) is not Level or lev.A.shape[1] != n or not lev.is_equality:
            break
    else:
        if gradient is None:
            return None
        if (type(gradient) is np.ndarray and gradient.dtype == _F64
                and gradient.shape == lo.shape and math.isfinite(gradient.dot(gradient))):
            return gradient
    g = check_stack(levels, box, gradient, method="sns")
    for k, lev in enumerate(levels):
        if not lev.is_equality:
            raise MethodError("sns", f"level {k} {lev.name!r} is an inequality level; sns handles "
                              "equality levels only (use hqp)", level=lev.name or str(k))
    return g


def sns(levels: Sequence[Level], box: Box, *, gradient: Any = None, **options: Any) -> Solution:
    """SNS (or Opt-SNS) joint velocity for prioritised equality levels under a hard box.

    Args:
        levels: equality levels, highest priority first (inequality levels are refused).
        box: joint-velocity bounds of this cycle [rad/s]; need not contain 0.
        gradient: (n,) gradient of H(q) to maximise; ``step * gradient`` is the desired
            increment of a last, lowest-priority level acting in the null space of all tasks,
            saturated like a task and scaled (its scale is ``info["gradient_scale"]``) but never
            stopped by a rank test.
        **options: the fields of :class:`SnsOptions` (``optimal`` for Opt-SNS, ``step``,
            ``tol``, ``rcond``, ``atol``, ``max_iter``, ``res_tol``).

    Returns:
        Solution: ``scales`` one per level; ``status`` from
        :func:`controller.problem.priority_status`: ``infeasible`` (the first level got scale
        0, found no feasible scale, or its residual is above ``res_tol``), ``scaled`` (the first
        level at 0 < s < 1), ``partial`` (the first level met, a lower one scaled or unmet),
        ``ok``. ``info``: ``iterations`` (total), ``levels`` (per level: ``name``,
        ``scale``, ``saturated``, ``sides``, ``iterations``, ``rank``, ``feasible``,
        ``partial``, ``residual`` = ``|J_k qdot - s_k b_k|``, ``met_residual``, ``met``,
        ``reachable`` (first level: ``b`` in range; None below)), ``unmet_levels`` (indices of
        levels with ``s_k < 1`` or a residual above tolerance), ``saturated_sets``,
        ``gradient_scale``, ``box_correction``, ``optimal``.

    Raises:
        MethodError: an inequality level (named). InputError: shapes, gradient or options.
    """
    t0 = time.perf_counter()
    opts = SnsOptions.of(options) if options else _DEFAULTS
    return _sns(levels, box, gradient, opts, t0)


def _sns(levels: Sequence[Level], box: Box, gradient: Any, opts: SnsOptions, t0: float
         ) -> Solution:
    """The SNS solution with validated options."""
    g = _valid(levels, box, gradient)
    lo, hi = box.lower, box.upper
    rcond, atol = opts.rcond, opts.atol
    want_grad = g is not None and opts.step != 0.0
    if _compiled_unsaturated is not None:  # the common case (no joint saturates), compiled
        step = opts.step
        grad = None if not want_grad else g if step == 1.0 else step * g  # (read only)
        compiled = _compiled_unsaturated(levels, lo, hi, grad, rcond, atol)
        if compiled is not None:  # (None: a case it declines; the reference path takes it)
            return _compiled_solution(compiled, levels, opts.res_tol, opts.optimal, t0)
    n = box.n
    tol, res_tol, optimal = opts.tol, opts.res_tol, opts.optimal
    qd, Z = np.zeros(n), None
    scales: list[float] = []
    records: list[_Record] = []
    total_it = 0
    nlev = len(levels)
    if nlev:
        max_iter = opts.max_iter or 10 * n + 10
        slack = (lo - tol, hi + tol)
        kw: dict[str, Any] = {"rcond": rcond, "atol": atol, "tol": tol, "box_slack": slack}
        for k in range(nlev):
            lev = levels[k]
            need_null = k < nlev - 1 or want_grad
            b = lev.lower
            kw["null"] = need_null
            res, shifted = _level(lev.A, b, qd, Z, lo, hi, kw, k == 0)
            reachable = None
            if k == 0:
                reachable = res.rank == lev.m or _first_reachable(lev.A, b, res.base, res_tol)
                if not reachable:  # J qdot = s b only for s = 0: solve J qdot = 0
                    b = np.zeros(lev.m)
                    res, shifted = _level(lev.A, b, qd, Z, lo, hi, kw, True, res.base)
            delta, s, sat, sides, it = res.delta, res.scale, res.saturated, res.sides, res.iterations
            feasible, partial = res.feasible, res.partial
            if optimal and res.rank > 0 and (sat or s < 1.0 or shifted):  # else the pinv is optimal
                base = res.base if res.base is not None else level_factor(lev.A, Z, rcond, atol)
                opt = optimal_level(lev.A, b, qd, Z, lo, hi, res, base, tol=tol, max_iter=max_iter)
                delta, s, sat, sides = opt.delta, opt.scale, opt.saturated, opt.sides
                it += opt.iterations
                if opt.feasible and not feasible:
                    feasible, partial = True, 0.0
            if reachable is False:
                s = 0.0
            qd = delta if k == 0 else qd + delta
            if need_null and res.base is not None and res.rank > 0:
                Z = res.base.null if Z is None else Z.dot(res.base.null)
            total_it += it
            scales.append(s)
            records.append((lev.name, s, sat, sides, it, res.rank, feasible, partial, reachable))
    grad_scale = None
    if not levels and not want_grad:
        qd = np.clip(0.0, lo, hi)  # nothing asked: the smallest velocity in the box
    if want_grad and (Z is None or Z.shape[1] > 0):
        res = sns_level(None, opts.step * g, qd, Z, lo, hi, rcond=rcond, atol=atol,
                        tol=tol, null=False)
        qd = qd + res.delta
        grad_scale, total_it = res.scale, total_it + res.iterations
    qd, margin, _, correction = into_box(qd, lo, hi)  # round-off beyond the box (<= tol)
    saturated = _at_bound(margin)
    per_level, residuals, unmet, off = _finish(levels, records, qd, res_tol)
    info = {"iterations": total_it, "levels": per_level, "unmet_levels": unmet,
            "saturated_sets": [rec[2] for rec in records],
            "gradient_scale": grad_scale, "box_correction": correction, "optimal": bool(optimal)}
    return Solution(qdot=qd, scales=scales, residuals=residuals, saturated=saturated,
                    status=_status(off, scales, correction, tol),
                    solve_time=time.perf_counter() - t0, method="sns", info=info)


@register
class Sns(Method):
    """:func:`sns` (SNS, or Opt-SNS with ``optimal``) as a method object."""

    name = "sns"
    Options = SnsOptions

    def solve(self, levels: Sequence[Level], box: Box, gradient: Any = None) -> Solution:
        """The :func:`sns` solution with this object's options."""
        return _sns(levels, box, gradient, self.options, time.perf_counter())

    def check(self, levels: Sequence[Level], box: Box) -> None:
        """Equality levels only."""
        _valid(levels, box, None)
