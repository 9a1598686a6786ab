r"""Saturation in the Null Space (SNS) for a stack of prioritised equality tasks under a box.

Flacco, De Luca, Khatib, "Control of redundant robots under hard joint constraints:
Saturation in the Null Space", IEEE T-RO 31(3), 2015: multi-task SNS with task scaling, and
``optimal=True`` for an Opt-SNS variant (minimum norm *and* largest scale, see below).

Level k acts in the null space ``Z`` of the levels above (orthonormal basis, so a lower level
never changes what a higher one realises) and produces an increment
``delta = delta_N + Zf (J_k Zf)^# (s_k b_k - J_k (qdot_{k-1} + delta_N))``:
joints that would leave the box are pinned at their bound one by one (most critical first),
the task right-hand side ``b_k`` is scaled by ``s_k in [0, 1]`` only as much as needed, so the
task keeps its direction: ``J_k qdot = s_k b_k`` (least squares when ``b_k`` is outside the
reachable range). Velocities in rad/s (or m/s), task rows in the task's units.

Opt-SNS (``optimal=True``), per level, starting from the SNS result:
1. *multiplier check* at the SNS scale: with the pinned joints as a working set, the
   stationarity ``y = C^T lambda + sum_j mu_j Z_j^T`` gives one multiplier per pinned joint; a
   joint at its upper bound needs ``mu_j <= 0`` (at its lower bound ``mu_j >= 0``). The joint with
   the most wrong-signed multiplier is released and the equality-constrained minimum-norm
   solution re-solved; if that would leave the box, the motion is cut at the first bound met
   and that joint is pinned (a primal active-set method). It ends at the minimum-norm
   increment for that scale.
2. *scale continuation*: the minimum-norm solution is followed as ``s`` grows (piecewise
   linear; joints are pinned when they reach a bound and released when their multiplier
   reaches 0) up to ``s = 1`` or to the scale where no exchange lets it grow: the largest
   feasible scale (the LP optimum), with the minimum-norm increment at that scale.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from scipy.linalg import lapack

from controller.errors import InputError, MethodError
from controller.methods._sns_scaling import LevelResult, QRFactor, coords, level_factor, sns_level
from controller.problem import (
    BOX_VIOLATED,
    INFEASIBLE,
    OK,
    SCALED,
    Box,
    Level,
    Solution,
    check_stack,
    finish,
)

_DEFAULTS: dict[str, Any] = {"step": 1.0, "tol": 1e-10, "rcond": 1e-9, "atol": 1e-12,
                             "max_iter": None}


def _options(options: dict[str, Any]) -> dict[str, Any]:
    out = dict(_DEFAULTS)
    for name, value in options.items():
        if name not in _DEFAULTS:
            raise InputError(f"sns option {name!r}", f"one of {sorted(_DEFAULTS)}",
                             "unknown option")
        if name == "max_iter":
            bad = isinstance(value, bool) or not isinstance(value, (int, np.integer))
            if value is not None and (bad or value < 1):
                raise InputError("sns option 'max_iter'", "an integer >= 1 or None", repr(value))
            out[name] = None if value is None else int(value)
            continue
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise InputError(f"sns option {name!r}", "a finite number", repr(value)) from None
        if isinstance(value, bool) or not np.isfinite(x):
            raise InputError(f"sns option {name!r}", "a finite number", repr(value))
        if name in ("tol", "atol") and x < 0.0:
            raise InputError(f"sns option {name!r}", "a number >= 0", repr(value))
        if name == "rcond" and not 0.0 < x < 1.0:
            raise InputError("sns option 'rcond'", "a number in (0, 1)", repr(value))
        out[name] = x
    return out


class _Opt(NamedTuple):
    delta: np.ndarray
    scale: float
    saturated: list[int]
    sides: list[int]
    iterations: int
    feasible: bool


class _Working:
    """Equality system of a working set: rows ``A = [C; Z[W]]`` factored as ``A^T = Q R``."""

    def __init__(self, C: np.ndarray, Zm: np.ndarray, W: list[int]) -> None:
        A = np.vstack((C, Zm[W])) if W else C
        qr, tau, _, _ = lapack.dgeqrf(A.T)
        p = A.shape[0]
        self.R = qr[:p, :p]
        diag = np.abs(self.R.diagonal())
        self.ok = bool(diag.min() > 1e-7 * diag.max())
        self.Q = lapack.dorgqr(qr, tau)[0]

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """Minimum-norm ``y`` with ``A y = rhs`` (``Q R^-T rhs``, one triangular solve)."""
        return self.Q @ lapack.dtrtrs(self.R, rhs, trans=1)[0]

    def nu(self, rhs: np.ndarray) -> np.ndarray:
        """Multipliers ``nu`` with ``A A^T nu = rhs`` (``A^T nu`` solves ``A y = rhs``)."""
        w = lapack.dtrtrs(self.R, rhs, trans=1)[0]
        return lapack.dtrtrs(self.R, w)[0]

    def express(self, w: np.ndarray) -> tuple[np.ndarray, float]:
        """Coefficients ``alpha`` of ``w`` on the rows of ``A`` and the relative residual."""
        qw = self.Q.T @ w
        res = float(np.linalg.norm(w - self.Q @ qw)) / max(float(np.linalg.norm(w)), 1e-300)
        return lapack.dtrtrs(self.R, qw)[0], res


def _ratio(free: np.ndarray, x: np.ndarray, g: np.ndarray, lo: np.ndarray, hi: np.ndarray,
           limit: float) -> tuple[float, int, int]:
    """Largest t <= limit keeping the free entries of ``x + t g`` in [lo, hi]: (t, joint, side)."""
    eps = 1e-10 * (1.0 + float(np.max(np.abs(g))))
    best, who, side = limit, -1, 0
    for sign, bound in ((1, hi), (-1, lo)):
        cand = free & (sign * g > eps)
        if cand.any():
            ratio = np.where(cand, (bound - x) / np.where(cand, g, 1.0), np.inf)
            i = int(np.argmin(ratio))
            if ratio[i] < best:
                best, who, side = max(float(ratio[i]), 0.0), i, sign
    return best, who, side


class _LevelQP:
    r"""One level as the QP ``min |y|^2 s.t. C y = target, lo <= Z y <= hi`` (y coordinates of Z).

    The working set ``W`` (with ``sides``, +1 upper / -1 lower) lists the pinned joints; with it
    the solution is ``y = A^T nu``, ``A = [C; Z[W]]``, and ``mu = nu[r:]`` are the pinned-joint
    multipliers (a joint at its upper bound needs ``mu <= 0``, at its lower bound ``mu >= 0``).
    """

    def __init__(self, C: np.ndarray, Zm: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 max_iter: int) -> None:
        self.C, self.Zm, self.lo, self.hi = C, Zm, lo, hi
        self.r, self.n = C.shape[0], Zm.shape[0]
        self.budget = max_iter
        self.it = 0

    def _rhs(self, target: np.ndarray, W: list[int], sides: list[int]) -> np.ndarray:
        e = [self.hi[j] if sd > 0 else self.lo[j] for j, sd in zip(W, sides)]
        return np.concatenate((target, e))

    def _free(self, W: list[int]) -> np.ndarray:
        free = np.ones(self.n, dtype=bool)
        free[W] = False
        return free

    def active_set(self, y: np.ndarray, W: list[int], sides: list[int],
                   target: np.ndarray) -> np.ndarray | None:
        """Primal active set from a feasible ``y``: the minimum-norm solution (None: failed)."""
        r = self.r
        while self.it < self.budget:
            self.it += 1
            ws = _Working(self.C, self.Zm, W)
            if not ws.ok:
                return None
            rhs = self._rhs(target, W, sides)
            y_star = ws.solve(rhs)
            p = y_star - y
            if np.max(np.abs(p)) <= 1e-12 * (1.0 + np.max(np.abs(y_star))):
                y = y_star
                if not W:
                    return y
                nu = ws.nu(rhs)
                wrong = np.asarray(sides) * nu[r:]  # > 0: wrong sign
                j = int(np.argmax(wrong))
                if wrong[j] <= 1e-10 * (1.0 + np.max(np.abs(nu))):
                    return y
                del W[j], sides[j]  # the multiplier check: release it
                continue
            alpha, who, side = _ratio(self._free(W), self.Zm @ y, self.Zm @ p, self.lo, self.hi, 1.0)
            y = y + alpha * p
            if who >= 0:
                W.append(who)
                sides.append(side)
        return y

    def follow(self, W: list[int], sides: list[int], t: float, base: np.ndarray,
               direction: np.ndarray) -> tuple[float, np.ndarray] | None:
        """Follow the optimum of ``target = base + t direction`` as t grows from an optimum at
        ``t`` up to 1 or to the largest feasible t. Returns (t reached, y) or None (failed)."""
        r = self.r
        y = np.zeros(self.C.shape[1])
        while self.it < self.budget:
            self.it += 1
            ws = _Working(self.C, self.Zm, W)
            if not ws.ok:
                return None
            rhs = self._rhs(base + t * direction, W, sides)
            rhs1 = np.concatenate((direction, np.zeros(len(W))))
            nu, nu1 = ws.nu(rhs), ws.nu(rhs1)
            y = ws.solve(rhs)
            if t >= 1.0:
                return t, y
            dt, who, side = _ratio(self._free(W), self.Zm @ y, self.Zm @ ws.solve(rhs1),
                                   self.lo, self.hi, 1.0 - t)
            kind = "end" if who < 0 else "pin"
            if W:
                sg = np.asarray(sides, dtype=float)
                mu, mu1 = sg * nu[r:], sg * nu1[r:]  # mu <= 0 is the right sign
                grow = mu1 > 1e-12 * (1.0 + np.max(np.abs(nu1)))
                if grow.any():
                    ratio = np.where(grow, -mu / np.where(grow, mu1, 1.0), np.inf)
                    j = int(np.argmin(ratio))
                    if ratio[j] < dt:
                        dt, kind, who = max(float(ratio[j]), 0.0), "release", j
            t = min(1.0, t + dt)
            nu = nu + dt * nu1
            y = ws.solve(self._rhs(base + t * direction, W, sides))
            if kind == "end":
                return t, y
            if kind == "release":
                del W[who], sides[who]
                continue
            alpha, resid = ws.express(self.Zm[who])
            if resid > 1e-7:  # independent of the working set: pin it
                W.append(who)
                sides.append(side)
                continue
            # the bound met depends on the working set: swap it for a pinned joint that can give
            aw = alpha[r:]
            cand = side * np.asarray(sides) * aw > 1e-7 * max(1.0, float(np.max(np.abs(alpha))))
            if not cand.any():
                return t, y  # largest feasible t reached
            ratio = np.where(cand, np.abs(nu[r:]) / np.where(cand, np.abs(aw), 1.0), np.inf)
            # Harris-style: among (near-)ties of the ratio test take the largest pivot |alpha_j|
            tie = float(np.min(ratio)) + 1e-9 * (1.0 + float(np.max(np.abs(nu))))
            j = int(np.argmax(np.where(cand & (ratio <= tie), np.abs(aw), -1.0)))
            W[j], sides[j] = who, side
        return t, y


def optimal_level(J: np.ndarray, b: np.ndarray, qd: np.ndarray, Z: np.ndarray | None,
                  lo: np.ndarray, hi: np.ndarray, res: LevelResult, f: QRFactor, *,
                  tol: float, max_iter: int) -> _Opt:
    r"""Opt-SNS for one level (rank > 0), from the SNS result ``res``.

    In the coordinates ``y`` of ``Z`` (``delta = Z y``) the level is the QP
    ``min |y|^2  s.t.  C y = s z_b - z_c,  lo - qd <= Z y <= hi - qd`` with ``C`` orthonormal
    rows spanning the range of ``(J Z)^T`` and ``z_b, z_c`` the least-squares coordinates of
    ``b`` and ``J qd`` (``f`` is the QR factor of ``J Z``). Step 1 (multiplier check / primal
    active set at the SNS scale) and step 2 (continuation in s) are described in the module
    docstring. When SNS found no feasible scale and ``qd`` is inside the box, a phase 1 first
    follows ``C y = -t z_c`` from ``y = 0`` (t: 0 -> 1) to reach the scale 0. Returns the SNS
    result unchanged if a working set turns out numerically dependent.
    """
    n = qd.shape[0]
    Zm = np.eye(n) if Z is None else Z
    zb, zc = coords(f, b), coords(f, J @ qd)
    lo_d, hi_d = lo - qd, hi - qd
    qp = _LevelQP(f.Q1.T, Zm, lo_d, hi_d, max_iter)
    keep = _Opt(res.delta, res.scale, list(res.saturated), list(res.sides), 0, res.feasible)
    W, sides = list(res.saturated), list(res.sides)
    if res.feasible:
        s = res.scale
        y = qp.active_set(Zm.T @ res.delta, W, sides, s * zb - zc)
        if y is None:
            return keep._replace(iterations=qp.it)
    else:
        if not ((lo_d <= tol).all() and (hi_d >= -tol).all()):
            return keep  # no feasible start (first level with a box excluding 0)
        W, sides = [], []
        out = qp.follow(W, sides, 0.0, np.zeros_like(zc), -zc)  # phase 1: reach scale 0
        if out is None or out[0] < 1.0:
            return keep._replace(iterations=qp.it)
        s, y = 0.0, out[1]
    if s < 1.0:
        out = qp.follow(W, sides, s, -zc, zb)
        if out is None:
            return keep._replace(iterations=qp.it)
        s, y = out
    return _Opt(Zm @ y, s, W, sides, qp.it, True)


def sns(levels: Sequence[Level], box: Box, *, gradient: Any = None, optimal: bool = False,
        **options: Any) -> Solution:
    """SNS (or Opt-SNS) joint velocity for prioritised equality levels under a hard box.

    Args:
        levels: equality levels, highest priority first (inequality levels are refused).
        box: joint-velocity bounds of this cycle [rad/s]; need not contain 0.
        gradient: (n,) gradient of H(q) to maximise; ``step * gradient`` is the desired
            increment of a last, lowest-priority level acting in the null space of all tasks,
            saturated like a task and scaled (its scale is ``info["gradient_scale"]``) but never
            stopped by a rank test.
        optimal: Opt-SNS: minimum-norm increment per level at the largest feasible scale.
        **options:
            step (float, 1.0): gain on the gradient (negative descends).
            tol (float, 1e-10): slack on the box in the saturation tests [rad/s]; the output
                is finally clipped to the box (the clip size is ``info["box_correction"]``).
            rcond (float, 1e-9), atol (float, 1e-12): rank tolerances: a pivot of the QR of
                ``(J Z)^T`` counts when above ``max(rcond * scale, atol)``, scale ``|R_00|``
                for the first level and ``|J|_F`` below it (a task in the row space of the
                levels above has rank 0, it is not inverted).
            max_iter (int | None): Opt-SNS active-set steps per level (default ``10 n + 10``).

    Returns:
        Solution: ``scales`` one per level; status ``ok``, ``scaled`` (a scale < 1) or
        ``infeasible`` (a level got scale 0 or no scale fitted). ``info``: ``iterations``
        (total), ``levels`` (per level: ``name``, ``scale``, ``saturated``, ``sides``,
        ``iterations``, ``rank``, ``feasible``, ``partial``),
        ``saturated_sets``, ``gradient_scale``, ``box_correction``, ``optimal``.

    Raises:
        MethodError: an inequality level (named). InputError: shapes, gradient or options.
    """
    t0 = time.perf_counter()
    opts = _options(options)
    g = check_stack(levels, box, gradient, method="sns")
    for k, lev in enumerate(levels):
        if not lev.is_equality:
            raise MethodError("sns", f"level {k} {lev.name!r} is an inequality level; sns handles "
                              "equality levels only (use hqp)", level=lev.name or str(k))
    n = box.n
    lo, hi = box.lower, box.upper
    tol, rcond, atol = opts["tol"], opts["rcond"], opts["atol"]
    max_iter = opts["max_iter"] or 10 * n + 10
    want_grad = g is not None and opts["step"] != 0.0
    slack = (lo - tol, hi + tol)
    qd = np.zeros(n)
    Z: np.ndarray | None = None
    scales: list[float] = []
    per_level: list[dict[str, Any]] = []
    total_it, feasible_all = 0, True
    for k, lev in enumerate(levels):
        need_null = k < len(levels) - 1 or want_grad
        b = lev.lower
        res = sns_level(lev.A, b, qd, Z, lo, hi, rcond=rcond, atol=atol, tol=tol, null=need_null,
                        at_rest=k == 0, box_slack=slack)
        delta, s, sat, sides, it = res.delta, res.scale, res.saturated, res.sides, res.iterations
        feasible, partial = res.feasible, res.partial
        if optimal and res.rank > 0 and (sat or s < 1.0):  # else the pinv is already optimal
            base = res.base if res.base is not None else level_factor(lev.A, Z, rcond, atol)
            opt = optimal_level(lev.A, b, qd, Z, lo, hi, res, base, tol=tol, max_iter=max_iter)
            delta, s, sat, sides = opt.delta, opt.scale, opt.saturated, opt.sides
            it += opt.iterations
            if opt.feasible and not feasible:
                feasible, partial = True, 0.0
        qd = delta if k == 0 else qd + delta
        if need_null and res.base is not None and res.rank > 0:
            Z = res.base.null if Z is None else Z @ res.base.null
        total_it += it
        feasible_all &= feasible
        scales.append(s)
        per_level.append({"name": lev.name, "scale": s, "saturated": sat, "sides": sides,
                          "iterations": it, "rank": res.rank, "feasible": feasible,
                          "partial": partial})
    if not levels and not want_grad:
        qd = np.clip(0.0, lo, hi)  # nothing asked: the smallest velocity in the box
    grad_scale = None
    if want_grad and (Z is None or Z.shape[1] > 0):
        res = sns_level(None, opts["step"] * g, qd, Z, lo, hi, rcond=rcond, atol=atol, tol=tol,
                        null=False, box_slack=slack)
        qd = qd + res.delta
        grad_scale, total_it = res.scale, total_it + res.iterations
    correction = 0.0
    if not ((qd <= hi).all() and (qd >= lo).all()):  # remove round-off beyond the box (<= tol)
        raw = qd
        qd = np.minimum(np.maximum(raw, lo), hi)
        correction = float(np.max(np.abs(qd - raw)))
    if correction > 1e3 * tol + 1e-9:
        status = BOX_VIOLATED  # never expected: the saturation keeps every level inside
    elif not feasible_all or any(s <= 0.0 for s in scales):
        status = INFEASIBLE
    elif any(s < 1.0 - 1e-9 for s in scales):
        status = SCALED
    else:
        status = OK
    info = {"iterations": total_it, "levels": per_level,
            "saturated_sets": [e["saturated"] for e in per_level],
            "gradient_scale": grad_scale, "box_correction": correction, "optimal": bool(optimal)}
    return finish(qd, levels, box, method="sns", t0=t0, scales=scales, status=status, info=info)
