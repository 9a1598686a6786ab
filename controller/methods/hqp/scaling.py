"""The task scaling of the HQP cascade: the largest scale of a scaled equality level.

``A x = s b`` with the largest ``s`` in [0, 1] in the freedom left by the levels above, the
box and the fixed inequality rows (the direction of the task kept, SNS-like); by the
backend's QP, by a ratio test when nothing else is free, or by HiGHS when the backend fails.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from controller.errors import SolverError
from controller.methods.hqp.rowspace import RowSpace
from controller.methods.hqp.state import LevelLabel

if TYPE_CHECKING:
    from controller.methods.hqp.cascade import Cascade


def scale_level(cas: Cascade, A: np.ndarray, b: np.ndarray, rs: RowSpace, level: LevelLabel,
                tol: float) -> tuple[np.ndarray, float] | None:
    """Largest ``s`` in [0, 1] with ``A x = s b`` in the freedom; the point and ``s``, or None.

    With ``M = A Z`` factored by ``rs``: ``x = xc + s d + N t`` where ``t`` spans the null
    space of ``M``; the dependent rows of ``M`` impose ``s beta + gamma = 0``. The LP
    ``max s`` is solved as the QP ``min 1/2 (s - 1)^2 + reg/2 ||t||^2`` (same maximiser: the
    objective decreases in ``s`` up to 1), or by a ratio test when ``t`` is empty. When the
    backend fails on that QP (or on the feasibility QP of a fixed ``s``), the same problem is
    solved as an LP by HiGHS (:func:`_scale_lp`, listed in ``qp_levels`` as ``("highs",
    level)``); if HiGHS fails too, the backend's error is raised (status ``solver_failed``).
    Returns None when no ``s`` in [0, 1] is feasible (the direction of ``b`` cannot be kept).
    """
    c = -(A @ cas.x)
    s_fixed: float | None = None
    beta = rs.consistency(b)
    if beta.size:
        gamma = rs.consistency(c)
        nb = float(beta @ beta)
        if nb <= tol * tol:
            if float(np.linalg.norm(gamma)) > tol:
                return None
        else:
            s_fixed = -float(beta @ gamma) / nb
            if np.linalg.norm(s_fixed * beta + gamma) > tol or not (-tol <= s_fixed <= 1 + tol):
                return None
            s_fixed = min(max(s_fixed, 0.0), 1.0)
    xc = cas.x + cas.lift(rs.exact_particular(c))
    d = cas.lift(rs.exact_particular(b))
    N = rs.null()
    N = N if cas.Z is None else cas.Z @ N
    q = N.shape[1]
    if s_fixed is not None:
        base = xc + s_fixed * d
        if q == 0:
            return (base, s_fixed) if cas.feasible(base) else None
        try:
            t = cas.qp(np.eye(q), np.zeros(q), level, base=base, D=N)
        except SolverError as err:
            t = _scale_lp(cas, base, N, False, level, err)
            if t is None:
                return None
        return base + N @ t, s_fixed
    if q == 0 and cas.fast:
        s = _ratio(cas, xc, d)
        return None if s is None else (xc + s * d, s)
    D = np.hstack((d[:, None], N))
    H = np.zeros((q + 1, q + 1))
    H[0, 0] = 1.0
    H.flat[q + 2:: q + 2] = cas.reg
    f = np.zeros(q + 1)
    f[0] = -1.0
    srow = (np.eye(1, q + 1), np.zeros(1), np.ones(1))
    try:
        v = cas.qp(H, f, level, rows=srow, base=xc, D=D)
    except SolverError as err:
        v = _scale_lp(cas, xc, D, True, level, err)
        if v is None:
            return None
    s = min(max(float(v[0]), 0.0), 1.0)
    return xc + D @ v, s


#: HiGHS feasibility tolerances of the scale LP (its smallest allowed values)
_LP_TOL = 1e-10


def _scale_lp(cas: Cascade, base: np.ndarray, D: np.ndarray, maximise_first: bool,
              level: LevelLabel, err: SolverError) -> np.ndarray | None:
    """The scale subproblem as an LP, by HiGHS, after the backend failed on it with ``err``.

    Variables ``v`` with ``x = base + D v`` in the box and the fixed rows (the constraints of
    the backend's QP); ``maximise_first``: ``max v[0]`` with ``0 <= v[0] <= 1`` (the scale),
    else any feasible ``v`` (a vertex). Returns ``v``, or None when HiGHS proves the problem
    infeasible; re-raises ``err`` when HiGHS fails too (or when ``err`` was exact already).
    """
    if err.backend == "interval":  # the exact one-variable solve: its infeasibility is proven
        return None
    from scipy.optimize import linprog

    blocks, rhs = [D, -D], [cas.upper - base, base - cas.lower]
    if cas.C is not None:
        CD, y = cas.C @ D, cas.C @ base
        up, dn = np.isfinite(cas.cu), np.isfinite(cas.cl)
        blocks += [CD[up], -CD[dn]]
        rhs += [(cas.cu - y)[up], (y - cas.cl)[dn]]
    nv = D.shape[1]
    cost = np.zeros(nv)
    bounds = [(None, None)] * nv
    if maximise_first:
        cost[0] = -1.0
        bounds[0] = (0.0, 1.0)
    res = linprog(cost, A_ub=np.vstack(blocks), b_ub=np.concatenate(rhs), bounds=bounds,
                  method="highs", options={"primal_feasibility_tolerance": _LP_TOL,
                                           "dual_feasibility_tolerance": _LP_TOL})
    if res.status == 2:  # proven infeasible: no scale in [0, 1] keeps the direction
        return None
    if res.status != 0 or res.x is None:
        raise err
    cas.qp_levels.append(level.step("highs").public)
    cas.iterations.append(int(res.nit))
    return np.asarray(res.x, dtype=float)


def _ratio(cas: Cascade, xc: np.ndarray, d: np.ndarray) -> float | None:
    """Largest ``s`` in [0, 1] with ``xc + s d`` feasible (an interval: convex constraints)."""
    lb, ub = cas.relaxed_box()
    rows = [(np.eye(cas.n), lb, ub)]
    if cas.C is not None:
        rows.append((cas.C, cas.cl, cas.cu))
    s_lo, s_hi = 0.0, 1.0
    for G, lo, hi in rows:
        y0 = G @ xc
        dy = G @ d
        with np.errstate(divide="ignore", invalid="ignore"):
            up = np.where(dy > 0, (hi - y0) / dy, np.where(dy < 0, (lo - y0) / dy, np.inf))
            dn = np.where(dy > 0, (lo - y0) / dy, np.where(dy < 0, (hi - y0) / dy, -np.inf))
        still = dy == 0
        if np.any(still & ((y0 < lo) | (y0 > hi))):
            return None
        s_hi = min(s_hi, float(np.min(up, initial=np.inf)))
        s_lo = max(s_lo, float(np.max(dn, initial=-np.inf)))
    if s_lo > s_hi:
        return None
    return s_hi
