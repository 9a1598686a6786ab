r"""Building blocks of the SNS family: small rank-revealing least squares and the task scaling.

Everything here is matrix-level and unit-agnostic: joint increments ``delta`` are in rad/s (or
m/s), task rows in whatever the task is in. Coordinates: a level acts in the span of an
orthonormal basis ``Z`` (n, d) of the null space of the levels above (``Z is None`` = all of
R^n); saturated joints are pinned at a bound, the rest (the *free* space) is spanned by
``Zf``.

Least squares use one column-pivoted Householder QR (LAPACK ``dgeqp3``) of ``M^T`` for an
(m, d) matrix ``M``: ``M^T Pi = Q R``. It gives the numerical rank (pivoted ``|R_ii|`` are
non-increasing), the minimum-norm least-squares solution ``M^# t = Q_1 z`` with
``R_1^T z = Pi^T t`` (one triangular solve when ``M`` has full row rank), and a null-space
basis ``Q[:, r:]`` of ``M`` -- no SVD on the hot path.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from controller.methods._qr import pivoted_rank
from controller.methods.sns._direct import (
    absolute,
    and_reduce,
    einsum,
    geqp3,
    geqrf,
    max_reduce,
    min_reduce,
    or_reduce,
    orgqr,
    posv,
    trtrs,
    where,
    zeros,
)

#: a joint counts as movable by a free space when its row there is longer than 1e-6: pinning a
#: joint the free space barely moves would need a huge motion of the others
MOVABLE_SQ = 1e-12


class QRFactor(NamedTuple):
    """Column-pivoted QR of ``M^T`` for an (m, d) matrix ``M``.

    Attributes:
        rank: numerical rank of ``M``.
        Q1: (d, rank) orthonormal basis of the row space of ``M``.
        qr: LAPACK output: ``R`` in its upper triangle (pivoted columns), reflectors below.
        piv: (m,) 0-based pivot order of the rows of ``M``.
        null: (d, d - rank) orthonormal basis of ker ``M``, or None when not asked for.
        thr: the pivot threshold the rank was decided with (reused for saturated sub-matrices).
    """

    rank: int
    Q1: np.ndarray
    qr: np.ndarray
    piv: np.ndarray
    null: np.ndarray | None
    thr: float


def factor(M: np.ndarray, threshold: float | None, rcond: float, atol: float = 0.0, *,
           null: bool = False) -> QRFactor:
    """Rank-revealing QR of ``M^T``.

    Args:
        M: (m, d) matrix, m >= 1, d >= 1.
        threshold: a pivot ``|R_ii|`` counts when above it; None means
            ``max(rcond * |R_00|, atol)``.
        rcond: relative rank tolerance (used when ``threshold`` is None).
        atol: absolute rank tolerance (used when ``threshold`` is None).
        null: also return an orthonormal basis of ker ``M``.
    """
    m, d = M.shape
    qr, jpvt, tau, _, _ = geqp3(M.T)
    thr = max(rcond * abs(qr[0, 0]), atol) if threshold is None else threshold
    return from_qr(qr, jpvt, tau, m, d, thr, null)


def from_qr(qr: np.ndarray, jpvt: np.ndarray, tau: np.ndarray, m: int, d: int, thr: float,
            null: bool) -> QRFactor:
    """:func:`factor` from the ``dgeqp3`` output of ``M^T`` and the pivot threshold ``thr``.

    ``M`` is (m, d); ``qr``, ``jpvt``, ``tau`` are what ``dgeqp3`` returns for ``M^T``.
    """
    k = min(m, d)
    rank = pivoted_rank(qr, k, thr)
    piv = jpvt - 1
    # (f2py calls with positional arguments: the default lwork 3 d, overwrite_a for a fresh
    # array that needs no copy)
    if null:
        if k < d:
            full = zeros((d, d), order="F")
            full[:, :k] = qr
            Q = orgqr(full, tau, 3 * d, 1)[0]
        else:
            Q = orgqr(qr[:, :d], tau)[0]
        return QRFactor(rank, Q[:, :rank], qr, piv, Q[:, rank:], thr)
    if rank == 0:
        return QRFactor(0, zeros((d, 0)), qr, piv, None, thr)
    Q = orgqr(qr if k == m else qr[:, :k], tau)[0]
    return QRFactor(rank, Q if rank == k else Q[:, :rank], qr, piv, None, thr)


def level_factor(J: np.ndarray, Z: np.ndarray | None, rcond: float, atol: float, *,
                 null: bool = False) -> QRFactor:
    """Factor of a level's ``M = J Z``; with ``Z`` the rank is judged against ``rcond |J|_F``.

    The pivot threshold is ``max(rcond * |R_00|, atol)`` without ``Z`` and
    ``max(rcond * |J|_F, atol)`` with it; ``atol`` gives a numerically zero Jacobian (entries of
    ~1e-16 from trigonometry) rank 0 instead of a pseudoinverse of ~1e16.

    (Relative to ``J`` itself, not to ``J Z``: a task lying in the row space of the levels above
    gives ``J Z`` of round-off size, which must count as rank 0, not be inverted.)
    """
    if Z is None:
        return factor(J, None, rcond, atol, null=null)
    thr = max(rcond * math.sqrt(einsum("ij,ij->", J, J)), atol)
    return factor(J.dot(Z), thr, rcond, null=null)


def coords(f: QRFactor, t: np.ndarray) -> np.ndarray:
    """``z`` (rank,) with ``M^# t = Q1 z``: least squares of ``R_1^T z = Pi^T t``; t is (m,)."""
    r = f.rank
    tp = t.take(f.piv)
    if r == tp.shape[0]:  # full row rank: one triangular solve R_11^T z = tp
        # (qr is (d, r), d >= r: dtrtrs reads its leading r x r block, lda = d, no copy)
        return trtrs(f.qr, tp, 0, 1)[0]
    # rank-deficient rows: normal equations of the full-column-rank (m, r) matrix R_1^T
    R1 = f.qr[:r, :].copy()
    for i in range(1, r):  # keep the upper trapezoid (LAPACK stores reflectors below it)
        R1[i, :i] = 0.0
    return posv(R1.dot(R1.T), R1.dot(tp))[1]


def lstsq(f: QRFactor, t: np.ndarray) -> np.ndarray:
    """Minimum-norm least-squares solution ``M^# t`` (d,); zeros when the rank is 0."""
    if f.rank == 0:
        return np.zeros(f.Q1.shape[0])
    return f.Q1.dot(coords(f, t))


class FreeSpace(NamedTuple):
    """The motions left to a level once joints in ``S`` are pinned.

    Attributes:
        Zf: (n, d_f) orthonormal basis of ``{Z y : (Z y)_S = 0}``; None when ``Z`` is None
            (then the free space is the coordinate axes of the free joints ``F``).
        F: (n,) bool mask of the free (not saturated) joints.
        delta_n: (n,) smallest motion in span Z that puts the saturated joints at their values.
        movable: (n,) bool, joints the free space can still move (row of ``Zf`` non-zero).
    """

    Zf: np.ndarray | None
    F: np.ndarray
    delta_n: np.ndarray
    movable: np.ndarray


def free_space(Z: np.ndarray | None, n: int, S: list[int], c: list[float]) -> FreeSpace:
    """Free space and saturation motion for the saturated joints ``S`` pinned at increments ``c``.

    With ``E = Z[S]`` (independent rows by construction of the saturation order), the pinning
    motion is ``Z E^# c`` and the free space ``Z ker(E)`` (one QR of ``E^T``).
    """
    F = np.empty(n, dtype=bool)
    F.fill(True)
    delta_n = zeros(n)
    if S:
        F[S] = False
    if Z is None:
        if S:
            delta_n[S] = c
        return FreeSpace(None, F, delta_n, F)  # (read only: the free joints are movable)
    d = Z.shape[1]
    if not S:
        return FreeSpace(Z, F, delta_n, np.einsum("ij,ij->i", Z, Z) > MOVABLE_SQ)
    ns = len(S)
    qr, tau, _, _ = geqrf(Z[S].T)  # E^T = Q R, (d, ns)
    full = np.zeros((d, d), order="F")
    full[:, :ns] = qr
    Q = orgqr(full, tau, overwrite_a=1)[0]
    y_n = Q[:, :ns].dot(trtrs(qr[:ns, :ns], np.asarray(c, dtype=float), 0, 1)[0])
    delta_n = Z.dot(y_n)
    Zf = Z.dot(Q[:, ns:])
    movable = np.einsum("ij,ij->i", Zf, Zf) > MOVABLE_SQ
    movable &= F
    return FreeSpace(Zf, F, delta_n, movable)


class Scaling(NamedTuple):
    """Outcome of the task scaling factor computation for ``delta(s) = beta + s a``.

    Attributes:
        scale: largest s in [0, 1] keeping ``lo <= delta(s) <= hi``; -1.0 when none does.
        joint: the joint to saturate next (-1: none can be), chosen as described in
            :func:`task_scaling`.
        side: +1 to pin it at its upper bound, -1 at its lower bound.
    """

    scale: float
    joint: int
    side: int


def task_scaling(a: np.ndarray, beta: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 movable: np.ndarray, tol: float) -> Scaling:
    """Task scaling factor and most critical joint (Flacco et al. 2015, getTaskScalingFactor).

    Per joint, ``beta_i + s a_i`` stays in ``[lo_i, hi_i]`` for s in an interval; the scale is
    ``min(1, min_i s_max_i)`` provided it is ``>= max(0, max_i s_min_i)`` and joints with
    ``a_i = 0`` already fit. The most critical joint is the one attaining ``min_i s_max_i``
    (pinned at the bound it reaches). When no s in [0, 1] fits (possible when the box excludes
    the motion of the levels above, or 0), the joint that is most out of the box at s = 1
    among those the free space can move is pinned at the bound it violates.

    Args:
        a: task-dependent part of the increment (n,).
        beta: the rest (saturation motion and compensation of the levels above) (n,).
        lo: lower bounds on the increment (n,) (box minus the velocity of the levels above).
        hi: upper bounds on the increment (n,), likewise.
        movable: free (not yet saturated) joints the free space can move; the others are
            treated as not moving and must already fit.
        tol: slack on the bounds [rad/s].
    """
    absa = absolute(a)
    moving = absa > 1e-12 * max_reduce(absa)  # all False when a == 0
    moving &= movable
    still = ~moving
    hb = hi - beta  # room left above, with the slack
    hb += tol
    lb = lo - beta  # room left below (<= 0 when inside)
    lb -= tol
    pos = a > 0.0
    up_room = where(pos, hb, lb)  # the bound each moving joint runs into as s grows
    a_safe = where(moving, a, 1.0)  # no division by 0 (those entries are overwritten)
    up = up_room / a_safe
    up[still] = np.inf
    k = int(up.argmin())
    s_hi = float(up[k])
    if min_reduce(hb) >= 0.0 and max_reduce(lb) <= 0.0:  # beta fits: s = 0 fits, every
        s_lo, fits = 0.0, True  # lower limit on s is <= 0
    else:
        inside = (hb >= 0.0) & (lb <= 0.0)
        dn = (hb + lb - up_room) / a_safe
        dn[still] = -np.inf
        s_lo = float(dn.max())
        fits = bool(and_reduce(inside | moving))  # joints that do not move must fit already
    if fits and s_hi >= 1.0 and s_lo <= 1.0 + 1e-12:
        return Scaling(1.0, -1, 0)
    if fits and min(s_hi, 1.0) >= max(s_lo, 0.0) - 1e-12:  # a scale in [0, 1) fits
        # exact landing of the critical joint on its bound (the slack only decided feasibility)
        s = max(((hb[k] - tol) if pos[k] else (lb[k] + tol)) / a[k], 0.0)
        return Scaling(min(float(s), s_hi, 1.0), k, 1 if pos[k] else -1)
    # no scale fits: pin the worst offender of the unscaled increment
    full = beta + a
    over = np.where(movable, np.maximum(full - hi, lo - full), -np.inf)
    j = int(over.argmax())
    if not np.isfinite(over[j]) or over[j] <= tol:
        return Scaling(-1.0, -1, 0)
    return Scaling(-1.0, j, 1 if full[j] > hi[j] else -1)


class LevelResult(NamedTuple):
    """What one SNS level returns.

    Attributes:
        delta: (n,) increment of the joint velocity produced by the level.
        scale: the scale applied to the level's right-hand side (0.0 when none fits).
        saturated: joints pinned by the level, in the order they were pinned.
        sides: +1 / -1 (upper / lower bound) for each of ``saturated``.
        iterations: number of solutions computed.
        feasible: False when no scale in [0, 1] fitted the box (see ``partial``).
        rank: rank of the level's Jacobian in the space left by the levels above.
        base: QR factor of ``J Z`` (unsaturated), reused by Opt-SNS and the next null space;
            None when the fast one-dimensional path did without it.
        partial: when no scale fitted (``feasible`` False): the fraction ``sigma`` of the
            unsaturated increment ``delta(1)`` that was applied instead (largest fitting one,
            so the level still moves towards its target); 0.0 otherwise.
    """

    delta: np.ndarray
    scale: float
    saturated: list[int]
    sides: list[int]
    iterations: int
    feasible: bool
    rank: int
    base: QRFactor | None
    partial: float = 0.0


def _increment(f: QRFactor, Z: np.ndarray | None, F: np.ndarray | None, n: int,
               t: np.ndarray) -> np.ndarray:
    """``Zf (J Zf)^# t`` as an (n,) joint increment (``F``: free joints when ``Z`` is None)."""
    if f.rank == 0:
        return np.zeros(n)
    x = f.Q1.dot(coords(f, t))
    if Z is not None:
        return Z.dot(x)
    if F is None:
        return x
    out = np.zeros(n)
    out[F] = x
    return out


def increment(f: QRFactor, Z: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``Z (J Z)^# t`` (n,) from the factor ``f`` of ``J Z`` (rank > 0)."""
    return Z.dot(f.Q1.dot(coords(f, t)))


#: unit round-off of float64 (bounds for the certified rank decisions below)
_EPS = 2.3e-16


def one_dim(J: np.ndarray, z: np.ndarray, t: np.ndarray, rcond: float,
            atol: float) -> np.ndarray | None:
    """``z (J z)^# t`` (n,) for a one-dimensional space ``z`` left by the levels above.

    ``z`` is a unit (n,) vector. None when ``J z`` is numerically zero (rank 0: ``|J z|^2``
    at most ``max(rcond^2 |J|_F^2, atol^2)``, with ``|J|_F^2`` summed by einsum; a BLAS sum
    decides unless it is too close to call).
    """
    Mv = J.dot(z)
    nn = float(Mv.dot(Mv))
    v = J.ravel()  # |J|_F^2 by a BLAS dot, within rel of the einsum sum (J.size terms >= 0)
    rel = 4.0 * (v.shape[0] + 2) * _EPS
    lim = max((rcond * rcond) * float(v.dot(v)), atol * atol)
    if nn > lim * (1.0 + rel):
        act = True
    elif nn <= lim * (1.0 - rel):
        act = False
    else:
        act = nn > max((rcond * rcond) * float(einsum("ij,ij->", J, J)), atol * atol)
    return z * (float(Mv.dot(t)) / nn) if act else None


def one_dim_rank(J: np.ndarray, Mv: np.ndarray, nn: float, rcond: float, atol: float) -> int:
    """Rank (1 or 0) of the (m, 1) matrix ``J z`` by the rule of :func:`level_factor`.

    From ``Mv = J z`` (z a unit vector) and ``nn = |Mv|^2``; -1 when too close to call
    without the QR (the compiled kernel's certified rule, stated and tested here).

    The rule is ``max_i |(J z)_i| > max(rcond |J|_F, atol)`` (``|R_00|`` of the pivoted QR of a
    single row is its largest entry); ``max_i |Mv_i|`` lies in ``[|Mv| / sqrt(m), |Mv|]``, and
    the bounds allow for the round-off of ``|J|_F`` and of the entries of ``J z`` (at most
    ``~n eps |J|_F`` each, however ``J z`` is formed).
    """
    v = J.ravel()  # |J|_F^2 by a BLAS dot, within rel of the einsum sum (J.size terms >= 0)
    rel = 4.0 * (v.shape[0] + 2) * _EPS
    fro = math.sqrt(v.dot(v))
    err = 2.0 * (J.shape[1] + 2) * _EPS * fro
    thr = max(rcond * fro, atol)
    if math.sqrt(nn / Mv.shape[0]) * (1.0 - rel) - err > thr * (1.0 + rel):
        return 1
    if math.sqrt(nn) * (1.0 + rel) + err <= thr * (1.0 - rel):
        return 0
    return -1


def identity_rank_is_clear(n: int, d: int, rcond: float, atol: float) -> bool:
    """Whether the identity level's ``J Z = Z`` certainly has rank ``d`` (QR rule).

    ``Z`` is (n, d) with orthonormal columns; the rank is :func:`level_factor`'s (the
    compiled kernel's shortcut for a posture level, stated and tested here).

    The pivoted QR of ``Z'`` has ``R`` with orthonormal rows, and pivoting picks the largest
    remaining column, so its last pivot is at least ``1 / sqrt(n - d + 1)``; the threshold is
    ``max(rcond |I|_F, atol) = max(rcond sqrt(n), atol)`` (a relative margin of 1e-8 on top).
    """
    thr = max(rcond * math.sqrt(n), atol)
    return 1.0 / math.sqrt(n - d + 1) > thr * (1.0 + 1e-8)


def _stay(qd: np.ndarray, Z: np.ndarray | None, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The increment [rad/s] of a level that cannot act.

    None, or for the first level (``Z`` None) the move to the nearest box point when the box
    excludes ``qd``.
    """
    return np.clip(0.0, lo - qd, hi - qd) if Z is None else np.zeros(qd.shape[0])


def sns_level(J: np.ndarray | None, b: np.ndarray, qd: np.ndarray, Z: np.ndarray | None,
              lo: np.ndarray, hi: np.ndarray, *, rcond: float, atol: float, tol: float,
              null: bool, at_rest: bool = False,
              box_slack: tuple[np.ndarray, np.ndarray] | None = None,
              base: QRFactor | None = None) -> LevelResult:
    r"""One SNS level (Flacco, De Luca, Khatib 2015, Alg. 3 with task scaling).

    Iterates: with the saturated joints ``S`` pinned, the increment is
    ``delta(s) = delta_N + Zf (J Zf)^# (s b - J (qd + delta_N))``; if it leaves the box, the
    task scaling factor is computed, the best scale seen (with its ``S``) is kept, the most
    critical joint is pinned, and the loop repeats until ``delta(1)`` fits or pinning one more
    joint would lower ``rank(J Zf)`` below ``rank(J Z)`` (then the best scale seen is used).

    ``J is None`` is the gradient level: ``b`` is then the desired increment (``step * grad``),
    projected on the free space, ``delta(s) = delta_N + s Zf Zf^T b``, with no rank stop.

    Args:
        J: (m, n) task Jacobian, or None for the gradient level.
        b: (m,) task right-hand side, or (n,) desired increment for the gradient level.
        qd: (n,) joint velocity produced by the levels above (inside the box).
        Z: (n, d) orthonormal basis of the null space of the levels above (None: identity).
        lo: (n,) lower bounds of the box [rad/s].
        hi: (n,) upper bounds of the box [rad/s].
        rcond: relative rank tolerance (see :func:`level_factor`).
        atol: absolute rank tolerance (see :func:`level_factor`).
        tol: box slack [rad/s].
        null: also compute the null space of ``J Z`` (stored in ``base.null``).
        at_rest: ``qd`` is known to be zero (first level): skips ``J qd``.
        box_slack: ``(lo - tol, hi + tol)`` when the caller has them already.
        base: :func:`level_factor` of ``J`` and ``Z`` (with this ``null``) when the caller has
            it already (task levels only).
    """
    n = qd.shape[0]
    task = J is not None
    r0 = 0
    Jqd = None
    if task:
        if J.shape[0] == 0 or J.shape[1] == 0 or (Z is not None and Z.shape[1] == 0):
            return LevelResult(_stay(qd, Z, lo, hi), 1.0, [], [], 0, True, 0, None)
        Jqd = None if at_rest else J.dot(qd)
        t = b if at_rest else b - Jqd
        if base is None and Z is not None and Z.shape[1] == 1 and not null:  # 1-D null space
            full = one_dim(J, Z[:, 0], t, rcond, atol)
            r0 = 0 if full is None else 1
        else:
            if base is None:
                base = level_factor(J, Z, rcond, atol, null=null)
            r0 = base.rank
            full = _increment(base, Z, None, n, t) if r0 else None
        if full is None:  # rank 0: the level cannot act
            return LevelResult(_stay(qd, Z, lo, hi), 1.0, [], [], 0, True, 0, base)
    else:
        full = b if Z is None else Z.dot(Z.T.dot(b))
    new = full if at_rest else qd + full
    lo_t, hi_t = (lo - tol, hi + tol) if box_slack is None else box_slack
    if and_reduce(new <= hi_t) and and_reduce(new >= lo_t):  # the common case: no pinning
        return LevelResult(full, 1.0, [], [], 1, True, r0, base)
    if task and base is None:
        base = level_factor(J, Z, rcond, atol)
    return _saturate(J, b, qd, Z, lo - qd, hi - qd, base, r0, rcond, tol,
                     np.zeros(J.shape[0]) if task and at_rest else Jqd,
                     full if task and at_rest else None)


def _saturate(J: np.ndarray | None, b: np.ndarray, qd: np.ndarray, Z: np.ndarray | None,
              lo_d: np.ndarray, hi_d: np.ndarray, base: QRFactor | None, r0: int,
              rcond: float, tol: float, Jqd: np.ndarray | None,
              a0: np.ndarray | None = None) -> LevelResult:
    """The saturation loop of :func:`sns_level` once the unsaturated increment left the box.

    ``a0``: at rest (first level, ``qd = 0``, ``Jqd = 0``), the unsaturated increment
    ``J^# b`` the caller computed and tested: the first step's ``a`` (its ``beta`` is 0, and
    its box test the caller's).
    """
    n = qd.shape[0]
    task = J is not None
    thr = base.thr if task else 0.0
    S: list[int] = []
    sides: list[int] = []
    c: list[float] = []
    best = (-1.0, None, 0)  # scale, delta, number of pinned joints
    it = 0
    lo_t, hi_t = lo_d - tol, hi_d + tol
    while True:
        if Z is not None and len(S) >= Z.shape[1]:  # the pinned joints use up the null space
            break
        it += 1
        fs = free_space(Z, n, S, c)
        left = bool(or_reduce(fs.F)) if Z is None else fs.Zf.shape[1] > 0  # a free motion
        if a0 is not None and not S:  # at rest: beta = 0 - J^# 0 = 0 exactly
            a, beta = a0, np.zeros(n)
            first = full = beta + a
        elif task:
            if not S:
                f = base
            else:
                if not left:  # every joint pinned: no task rank left
                    break
                Mf = J[:, fs.F] if Z is None else J.dot(fs.Zf)
                f = factor(Mf, thr, rcond)
                if f.rank < r0:  # pinning the last joint lost task rank: stop
                    break
            F = fs.F if (Z is None and S) else None
            Zf = fs.Zf
            a = _increment(f, Zf, F, n, b)
            beta = fs.delta_n - _increment(f, Zf, F, n, Jqd + J.dot(fs.delta_n) if S else Jqd)
        else:
            if Z is None:
                a = np.where(fs.F, b, 0.0)
            else:
                a = fs.Zf.dot(fs.Zf.T.dot(b)) if left else np.zeros(n)
            beta = fs.delta_n
        if a0 is None or S:
            full = beta + a
            if it == 1:
                first = full
            if and_reduce(full <= hi_t) and and_reduce(full >= lo_t):
                return LevelResult(full, 1.0, S, sides, it, True, r0, base)
        sc = task_scaling(a, beta, lo_d, hi_d, fs.movable, tol)
        if sc.scale >= 1.0:  # fits within the slack of the scaling test
            return LevelResult(full, 1.0, S, sides, it, True, r0, base)
        if sc.scale > best[0]:
            best = (sc.scale, beta + sc.scale * a, len(S))
        if sc.joint < 0 or len(S) >= n:
            break
        S = S + [sc.joint]
        sides = sides + [sc.side]
        c = c + [float(hi_d[sc.joint] if sc.side > 0 else lo_d[sc.joint])]
    s_best, d_best, k = best
    if d_best is None:  # nothing fitted: move part of the way, or to the nearest box point
        if max_reduce(lo_d) <= tol and min_reduce(hi_d) >= -tol:  # qd is in the box
            every = np.empty(n, dtype=bool)
            every.fill(True)
            sigma = max(task_scaling(first, zeros(n), lo_d, hi_d, every, tol).scale, 0.0)
            return LevelResult(sigma * first, 0.0, [], [], it, False, r0, base, sigma)
        return LevelResult(np.clip(0.0, lo_d, hi_d), 0.0, [], [], it, False, r0, base)
    return LevelResult(d_best, s_best, S[:k], sides[:k], it, True, r0, base)
