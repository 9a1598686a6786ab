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

Speed: a level whose unsaturated increment already fits the box is exactly what SNS (and
Opt-SNS) makes of it, so :func:`_unsaturated` solves the levels in order as long as that holds,
with the same kernels and a minimum of numpy calls (one pivoted QR per level, a division for a
one-dimensional null space, a norm test against the box's inner radius), and hands over to the
plain per-level path (:func:`~controller.methods.sns.level.sns_level`, with the factor and
increment it computed) at the first level that saturates: on the Panda shapes (6-D pose on 7
joints with a gradient; pose + point + posture) about 0.55x and 0.45x of the plain path's time.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np
from scipy.linalg import lapack

from controller.errors import MethodError
from controller.methods._common import is_identity
from controller.methods.base import Method, MethodOptions, OptionError, boolean, option, register
from controller.methods.sns.level import (
    LevelResult,
    QRFactor,
    coords,
    from_qr,
    increment,
    level_factor,
    lstsq,
    one_dim,
    one_dim_rank,
    sns_level,
)
from controller.methods.sns.optimal import optimal_level
from controller.problem import (
    BOX_VIOLATED,
    Box,
    Level,
    Solution,
    check_stack,
    priority_status,
)

try:  # the compiled unsaturated path (setup.py builds it where a C compiler is found)
    from controller.methods.sns._kernel import sns_unsaturated as _compiled_unsaturated
except ImportError:  # not built: the Python fast path (_unsaturated) does the same
    _compiled_unsaturated = None

#: True when the compiled unsaturated path is in use
COMPILED_KERNEL = _compiled_unsaturated is not None

#: try the fast path first (the levels whose unsaturated increment fits the box; exactly what
#: the plain path computes for them); tests switch it off to compare the two
_FAST = True

_F64 = np.dtype(np.float64)
_geqp3 = lapack.dgeqp3
_orgqr = lapack.dorgqr
_trtrs = lapack.dtrtrs
_minimum = np.minimum
_min_reduce = np.minimum.reduce
_and_reduce = np.logical_and.reduce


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
    """Whether ``b`` is in the range of ``J`` (first level, factor ``base`` of ``J``): the
    least-squares residual ``|J J^# b - b|`` is at most ``res_tol * max(1, |b|)``."""
    d = -b if base is None or base.rank == 0 else J @ lstsq(base, b) - b
    return math.sqrt(float(d @ d)) <= res_tol * max(1.0, math.sqrt(float(b @ b)))


def _level(J: np.ndarray, b: np.ndarray, qd: np.ndarray, Z: np.ndarray | None, lo: np.ndarray,
           hi: np.ndarray, kw: dict[str, Any], first: bool, base: QRFactor | None = None,
           full: np.ndarray | None = None) -> tuple[LevelResult, bool]:
    """Basic SNS for one level. For the first level with a box excluding 0, when SNS from 0
    does not meet the task unscaled, SNS is also run from ``q0``, the box point nearest 0, as
    if a level above had produced it (the task compensating ``J q0``), and the larger feasible
    scale is kept (``delta`` is then the whole velocity ``q0 + increment``). ``base``,
    ``full``: the factor of ``J Z`` and the unsaturated increment (known to leave the box)
    when the caller has them (see :func:`sns_level`). Returns the result and whether it is
    the one from ``q0``."""
    res = sns_level(J, b, qd, Z, lo, hi, at_rest=first, base=base, full=full, **kw)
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


class _Prefix(NamedTuple):
    """State after the levels the fast path solved; the plain path goes on from level ``k``.

    Attributes:
        k: first level left to the plain path (``len(levels)``: none).
        qd: (n,) velocity of levels ``< k``; ``Z``: null-space basis left by them (or None).
        scales, records, iterations: their scales, :data:`_Record` s and iterations.
        base: the factor of level ``k``'s ``J Z`` when the fast path computed it, else None.
        full: level ``k``'s unsaturated increment (as :func:`sns_level` computes it) when the
            fast path stopped because ``qd + full`` leaves the box, else None.
        done: the fast path did everything (every level, and the gradient step if any).
        margin: when ``done``, ``min(qd - lo, hi - qd)`` of the final ``qd`` if it was
            computed, else None (then ``clear``).
        clear: ``done``, and every joint of the final ``qd`` is more than 1e-9 inside its
            bounds (no clip, nothing at a bound).
        gradient_scale: 1.0 when the fast path did the gradient step, else None.
    """

    k: int
    qd: np.ndarray
    Z: np.ndarray | None
    scales: list[float]
    records: list[_Record]
    iterations: int
    base: QRFactor | None = None
    done: bool = False
    margin: np.ndarray | None = None
    clear: bool = False
    gradient_scale: float | None = None
    full: np.ndarray | None = None


def identity_rank_is_clear(n: int, d: int, rcond: float, atol: float) -> bool:
    """Whether the identity level's ``J Z = Z`` ((n, d), orthonormal columns) certainly has
    rank ``d`` under :func:`~controller.methods.sns.level.level_factor`'s rule.

    The pivoted QR of ``Z'`` has ``R`` with orthonormal rows, and pivoting picks the largest
    remaining column, so its last pivot is at least ``1 / sqrt(n - d + 1)``; the threshold is
    ``max(rcond |I|_F, atol) = max(rcond sqrt(n), atol)`` (a relative margin of 1e-8 on top).
    """
    thr = max(rcond * math.sqrt(n), atol)
    return 1.0 / math.sqrt(n - d + 1) > thr * (1.0 + 1e-8)


def _fits(x: np.ndarray, lo: np.ndarray, hi: np.ndarray, tol: float) -> bool:
    """``lo - tol <= x <= hi + tol`` (the test of :func:`sns_level`)."""
    return bool(_and_reduce(x <= hi + tol) and _and_reduce(x >= lo - tol))


def _unsaturated(levels: Sequence[Level], lo: np.ndarray, hi: np.ndarray, tol: float,
                 rcond: float, atol: float, res_tol: float, grad: np.ndarray | None
                 ) -> _Prefix:
    """The fast path: the levels (then the gradient step ``grad``) as long as each one's
    unsaturated increment fits the box, with the plain path's results and records.

    Such a level is exactly what the plain path makes of it: :func:`sns_level` returns the
    unsaturated increment (scale 1, nothing pinned, one iteration), :func:`_level` keeps it,
    and Opt-SNS leaves it (the pseudoinverse is optimal). The same kernels compute it, except
    a one-dimensional null space with levels below (``(J z)^# t = (J z . t) / |J z|^2``
    instead of a QR; equal to round-off, same rank decision). Stops at the first level that
    leaves the box or is unusual (an empty first level, a rank-0 or unreachable first level),
    handing over its factor.

    The box test of a velocity ``x`` is first ``|x|^2 <= (rho - 2e-9)^2`` with ``rho`` the
    inner radius of the box around 0 (one dot product; then every joint is more than 1e-9
    inside its bounds), else the per-joint margin.
    """
    n = lo.shape[0]
    nlev = len(levels)
    scales: list[float] = []
    records: list[_Record] = []
    if n == 0 or nlev == 0:
        return _Prefix(0, np.zeros(n), None, scales, records, 0)
    rho = float(_min_reduce(_minimum(hi, -lo)))  # < 0 when the box excludes 0
    lim = rho - 2e-9
    lim2 = lim * lim * (1.0 - 1e-10) if lim > 0.0 else -1.0
    # the first level (qd = 0, Z = I)
    lev = levels[0]
    J, b = lev.A, lev.lower
    m = J.shape[0]
    null = nlev > 1 or grad is not None
    if m == 0:
        return _Prefix(0, np.zeros(n), None, scales, records, 0)
    qr, jpvt, tau, _, _ = _geqp3(J.T)  # (what level_factor(J, None) does)
    thr = max(rcond * abs(qr[0, 0]), atol)
    if null and m < n and abs(qr[m - 1, m - 1]) > thr:  # full row rank, a null space below
        full = np.zeros((n, n), order="F")  # (factor, inline)
        full[:, :m] = qr
        Q = _orgqr(full, tau, 3 * n, 1)[0]
        piv = jpvt - 1
        Q1 = Q[:, :m]
        qd = Q1.dot(_trtrs(qr, b.take(piv), 0, 1)[0])  # (coords: R_11^T z = b[piv])
        Z = Q[:, m:]
        f = None
        r = m
    else:
        f = from_qr(qr, jpvt, tau, m, n, thr, null)
        r = f.rank
        if r == 0 or (r < m and not _first_reachable(J, b, f, res_tol)):
            return _Prefix(0, np.zeros(n), None, scales, records, 0, f)
        qd = f.Q1.dot(coords(f, b))
        Z = f.null if null else None
    mg = None
    if qd.dot(qd) > lim2:
        mg = _minimum(qd - lo, hi - qd)
        if not _min_reduce(mg) >= 0.0 and not _fits(qd, lo, hi, tol):
            if f is None:
                f = QRFactor(m, Q1, qr, piv, Z, thr)
            return _Prefix(0, np.zeros(n), None, scales, records, 0, f, full=qd)
    scales.append(1.0)
    records.append((lev.name, 1.0, [], [], 1, r, True, 0.0, True))
    it = 1
    for k in range(1, nlev):
        lev = levels[k]
        J, b = lev.A, lev.lower
        d = Z.shape[1]
        full = None
        f = None
        if d and J.shape[0]:
            null = k < nlev - 1 or grad is not None
            t = b - J.dot(qd)
            r = -1
            if d == 1:
                z = Z[:, 0]
                if null:  # (J Z)^# t = (Mv . t) / |Mv|^2, Mv = J z; then no room is left
                    Mv = J.dot(z)
                    nn = float(Mv.dot(Mv))
                    r = one_dim_rank(J, Mv, nn, rcond, atol)
                    if r > 0:
                        full = z * (float(Mv.dot(t)) / nn)
                else:
                    full = one_dim(J, z, t, rcond, atol)
                    r = 0 if full is None else 1
            elif J.shape[0] == n and is_identity(J) and identity_rank_is_clear(n, d, rcond, atol):
                # a posture of every joint: J Z = Z has orthonormal columns (rank d), so
                # (J Z)^# t = Z' t, no QR; it takes all the freedom left (Z = Z[:, :0] below)
                full = Z.dot(Z.T.dot(t))
                r = d
            if r < 0:
                f = level_factor(J, Z, rcond, atol, null=null)
                r = f.rank
                if r:
                    full = increment(f, Z, t)
        if full is None:  # rank 0 (or nothing to act on): the level cannot act, qd stays
            scales.append(1.0)
            records.append((lev.name, 1.0, [], [], 0, 0, True, 0.0, None))
            continue
        new = qd + full
        if new.dot(new) <= lim2:
            mg = None
        else:
            mg = _minimum(new - lo, hi - new)
            if not _min_reduce(mg) >= 0.0 and not _fits(new, lo, hi, tol):
                if f is None and (null or r > 1):  # (1-D kernel or identity level: the
                    full = None  # plain path factors; it takes a bare full as one-dimensional)
                return _Prefix(k, qd, Z, scales, records, it, f, full=full)
        qd = new
        it += 1
        scales.append(1.0)
        records.append((lev.name, 1.0, [], [], 1, r, True, 0.0, None))
        if null:
            Z = Z[:, :0] if f is None else Z.dot(f.null)  # (f None: the 1-D space is used up)
    if grad is None or Z.shape[1] == 0:  # (no room left for the gradient)
        return _Prefix(nlev, qd, Z, scales, records, it, None, True, mg, mg is None)
    new = qd + Z.dot(Z.T.dot(grad))
    if new.dot(new) <= lim2:
        mg = None
    else:
        mg = _minimum(new - lo, hi - new)
        if not _min_reduce(mg) >= 0.0 and not _fits(new, lo, hi, tol):
            return _Prefix(nlev, qd, Z, scales, records, it)
    return _Prefix(nlev, new, Z, scales, records, it + 1, None, True, mg, mg is None, 1.0)


def _finish(levels: Sequence[Level], records: list[_Record], qd: np.ndarray,
            res_tol: float) -> tuple[list[dict[str, Any]], list[float], list[int], list[int]]:
    """``info["levels"]`` (each record plus ``residual`` = ``|A_k qd - s_k b_k|``,
    ``met_residual`` and ``met``), the residuals ``|A_k qd - b_k|``, the unmet levels and
    the levels whose residual after scaling is above tolerance."""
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
                       tol: float, optimal: bool, t0: float) -> Solution:
    """The Solution of the compiled unsaturated path's output: what :func:`sns` makes of the
    Python fast path's records when it did everything (every scale 1, nothing saturated, no
    clip), with the residuals computed in C."""
    qd, margin, ranks, residuals, b_norms, iterations, gradient_step = compiled
    per_level, unmet = [], []
    for k, lev in enumerate(levels):
        rank = ranks[k]
        r = residuals[k]
        ok = r <= res_tol or r <= res_tol * b_norms[k]  # res_tol * max(1, |b|), as _finish
        per_level.append({"name": lev.name, "scale": 1.0, "saturated": [], "sides": [],
                          "iterations": 1 if rank >= 0 else 0, "rank": max(rank, 0),
                          "feasible": True, "partial": 0.0, "reachable": True if k == 0 else None,
                          "residual": r, "met_residual": ok, "met": ok})
        if not ok:
            unmet.append(k)
    scales = [1.0] * len(levels)
    info = {"iterations": iterations, "levels": per_level, "unmet_levels": unmet,
            "saturated_sets": [lev["saturated"] for lev in per_level],
            "gradient_scale": 1.0 if gradient_step else None, "box_correction": 0.0,
            "optimal": bool(optimal)}
    return Solution(qdot=qd, scales=scales, residuals=residuals, saturated=_at_bound(margin),
                    status=_status(unmet, scales, 0.0, tol), solve_time=time.perf_counter() - t0,
                    method="sns", info=info)


def _at_bound(margin: np.ndarray) -> tuple[int, ...]:
    """Joints within 1e-9 of a bound (the rule of ``Box.saturated``, from the margins)."""
    return tuple((margin <= 1e-9).nonzero()[0].tolist())


def _status(off: list[int], scales: list[float], correction: float, tol: float) -> str:
    """:func:`controller.problem.priority_status` from the levels ``off`` whose residual after
    scaling is above ``res_tol`` (a first level that found no feasible scale has scale 0:
    ``infeasible``); ``box_violated`` (never expected) when the final clip was larger than
    ~``1e3 tol``."""
    if correction > 1e3 * tol + 1e-9:
        return BOX_VIOLATED  # the saturation keeps every level inside: an internal error
    return priority_status(off, scales)


def _valid(levels: Sequence[Level], box: Box, gradient: Any) -> np.ndarray | None:
    """The checks of :func:`controller.problem.check_stack` plus equality levels only; returns
    the gradient (the caller's array when it is a valid float (n,) array already: sns only
    reads it)."""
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
    n = box.n
    lo, hi = box.lower, box.upper
    tol, rcond, atol, res_tol = opts.tol, opts.rcond, opts.atol, opts.res_tol
    optimal = opts.optimal
    want_grad = g is not None and opts.step != 0.0
    if _FAST:
        step = opts.step
        grad = None if not want_grad else g if step == 1.0 else step * g  # (read only)
        if _compiled_unsaturated is not None:
            compiled = _compiled_unsaturated(levels, lo, hi, grad, rcond, atol)
            if compiled is not None:  # (None: a case it declines; the Python path takes it)
                return _compiled_solution(compiled, levels, res_tol, tol, optimal, t0)
        pre = _unsaturated(levels, lo, hi, tol, rcond, atol, res_tol, grad)
    else:
        pre = _Prefix(0, np.zeros(n), None, [], [], 0)
    qd, Z, scales, records, total_it = pre.qd, pre.Z, pre.scales, pre.records, pre.iterations
    nlev = len(levels)
    if pre.k < nlev:
        max_iter = opts.max_iter or 10 * n + 10
        slack = (lo - tol, hi + tol)
        kw: dict[str, Any] = {"rcond": rcond, "atol": atol, "tol": tol, "box_slack": slack}
        for k in range(pre.k, nlev):
            lev = levels[k]
            need_null = k < nlev - 1 or want_grad
            b = lev.lower
            kw["null"] = need_null
            res, shifted = _level(lev.A, b, qd, Z, lo, hi, kw, k == 0,
                                  *((pre.base, pre.full) if k == pre.k else (None, None)))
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
    correction = 0.0
    grad_scale = pre.gradient_scale
    if pre.clear:  # the fast path did everything, every joint inside its bounds
        saturated: tuple[int, ...] = ()
    else:
        margin = pre.margin  # (None unless the fast path did everything)
        if not pre.done:
            if not levels and not want_grad:
                qd = np.clip(0.0, lo, hi)  # nothing asked: the smallest velocity in the box
            if want_grad and (Z is None or Z.shape[1] > 0):
                res = sns_level(None, opts.step * g, qd, Z, lo, hi, rcond=rcond, atol=atol,
                                tol=tol, null=False)
                qd = qd + res.delta
                grad_scale, total_it = res.scale, total_it + res.iterations
        if margin is None:
            margin = np.minimum(qd - lo, hi - qd)  # distance to the nearest bound, < 0 outside
        if margin.min(initial=0.0) < 0.0:  # remove round-off beyond the box (<= tol)
            raw = qd
            qd = np.minimum(np.maximum(raw, lo), hi)
            correction = float(np.max(np.abs(qd - raw)))
            margin = np.minimum(qd - lo, hi - qd)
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
