r"""Opt-SNS for one level: the minimum-norm increment at the largest feasible scale.

In the coordinates ``y`` of ``Z`` (``delta = Z y``, ``Z = I`` for the first level) a level is
the QP ``min |y|^2 s.t. C y = s z_b - z_c, lo - qd <= Z y <= hi - qd`` (``C`` orthonormal rows
spanning the row space of ``J Z``, ``z_b`` / ``z_c`` the least-squares coordinates of ``b`` and
``J qd``), solved by a primal active-set method whose working set ``W`` is the pinned joints:

1. *multiplier check* at a fixed scale: the pinned joint with the most wrong-signed multiplier
   is released (a joint at its upper bound needs ``mu <= 0``, at its lower bound ``mu >= 0``);
   a step that would leave the box is cut at the first bound met and that joint is pinned.
2. *scale continuation*: the optimum is piecewise linear in ``s`` and is followed as ``s``
   grows (pin, release, or swap a dependent bound for a pinned joint that can give way) to
   ``s = 1`` or to the largest feasible scale (the LP optimum).
3. *phase 1*, when basic SNS found no feasible scale: from a box point (the one nearest ``qd``)
   it follows the optimum of the rows of ``C`` orthogonal to ``z_b`` to their target, which
   gives a feasible ``(y, s0)`` for some real ``s0`` (or proves that no scale at all fits), then
   continues in ``s`` from ``s0`` to 1. This also covers a first level whose box excludes 0.

Units: increments in rad/s (or m/s); ``y`` in the same units (``Z`` is orthonormal).
"""

from __future__ import annotations

import math

import numpy as np

from controller.methods.sns._direct import (
    absolute,
    geqrf,
    max_reduce,
    min_reduce,
    orgqr,
    trtrs,
    where,
)
from controller.methods.sns.level import LevelResult, QRFactor, coords


class _Working:
    """Equality system of a working set: rows ``A = [C; Z[W]]`` factored as ``A^T = Q R``."""

    def __init__(self, C: np.ndarray, Zm: np.ndarray, W: list[int]) -> None:
        p, d = C.shape[0] + len(W), Zm.shape[1]
        if p > d:  # more equations than unknowns: dependent by construction
            self.ok = False
            return
        A = np.concatenate((C, Zm[W])) if W else C
        qr, tau, _, _ = geqrf(A.T)
        # R is the leading p x p block of qr (d, p): dtrtrs reads it in place (lda = d)
        self.R = qr
        diag = absolute(qr.diagonal())
        self.ok = bool(diag.min() > 1e-7 * diag.max())
        self.Q = orgqr(qr, tau)[0]

    def forward(self, rhs: np.ndarray) -> np.ndarray:
        """``w = R^-T rhs``.

        ``Q w`` is the minimum-norm ``y`` with ``A y = rhs`` and ``R^-1 w`` the multipliers
        ``nu`` with ``A A^T nu = rhs``.
        """
        return trtrs(self.R, rhs, 0, 1)[0]

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """Minimum-norm ``y`` with ``A y = rhs`` (``Q R^-T rhs``, one triangular solve)."""
        return self.Q.dot(trtrs(self.R, rhs, 0, 1)[0])

    def nu_w(self, w: np.ndarray) -> np.ndarray:
        """Multipliers ``nu = R^-1 w`` from ``w = R^-T rhs`` (:meth:`forward`)."""
        return trtrs(self.R, w)[0]

    def express(self, w: np.ndarray) -> tuple[np.ndarray, float]:
        """Coefficients ``alpha`` of ``w`` on the rows of ``A`` and the relative residual."""
        qw = self.Q.T.dot(w)
        e = w - self.Q.dot(qw)
        res = math.sqrt(e.dot(e)) / max(math.sqrt(w.dot(w)), 1e-300)
        return trtrs(self.R, qw)[0], res


def _ratio(free: np.ndarray, x: np.ndarray, g: np.ndarray, lo: np.ndarray, hi: np.ndarray,
           limit: float) -> tuple[float, int, int]:
    """Largest t <= limit keeping the free entries of ``x + t g`` in [lo, hi]: (t, joint, side)."""
    eps = 1e-10 * (1.0 + float(max_reduce(absolute(g))))
    best, who, side = limit, -1, 0
    for sign, bound in ((1, hi), (-1, lo)):
        cand = free & ((g > eps) if sign > 0 else (-g > eps))
        if cand.any():
            ratio = where(cand, (bound - x) / where(cand, g, 1.0), np.inf)
            i = int(ratio.argmin())
            if ratio[i] < best:
                best, who, side = max(float(ratio[i]), 0.0), i, sign
    return best, who, side


class _LevelQP:
    r"""One level as the QP ``min |y|^2 s.t. C y = target, lo <= Z y <= hi`` (y coordinates of Z).

    The working set ``W`` (with ``sides``, +1 upper / -1 lower) lists the pinned joints; with it
    the solution is ``y = A^T nu``, ``A = [C; Z[W]]``, and ``mu = nu[r:]`` are the pinned-joint
    multipliers (a joint at its upper bound needs ``mu <= 0``, at its lower bound ``mu >= 0``).
    ``it`` counts the equality solves against the budget ``max_iter``.
    """

    def __init__(self, C: np.ndarray, Zm: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 max_iter: int, it: int = 0) -> None:
        self.C, self.Zm, self.lo, self.hi = C, Zm, lo, hi
        self.r, self.n = C.shape[0], Zm.shape[0]
        self.budget = max_iter
        self.it = it

    def _rhs(self, target: np.ndarray, W: list[int], sides: list[int]) -> np.ndarray:
        e = [self.hi[j] if sd > 0 else self.lo[j] for j, sd in zip(W, sides)]
        return np.concatenate((target, e))

    def _free(self, W: list[int]) -> np.ndarray:
        free = np.empty(self.n, dtype=bool)
        free.fill(True)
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
            w = ws.forward(self._rhs(target, W, sides))
            y_star = ws.Q.dot(w)
            p = y_star - y
            if max_reduce(absolute(p)) <= 1e-12 * (1.0 + max_reduce(absolute(y_star))):
                y = y_star
                if not W:
                    return y
                nu = ws.nu_w(w)
                wrong = np.asarray(sides) * nu[r:]  # > 0: wrong sign
                j = int(wrong.argmax())
                if wrong[j] <= 1e-10 * (1.0 + max_reduce(absolute(nu))):
                    return y
                del W[j], sides[j]  # the multiplier check: release it
                continue
            alpha, who, side = _ratio(self._free(W), self.Zm.dot(y), self.Zm.dot(p), self.lo,
                                      self.hi, 1.0)
            y = y + alpha * p
            if who >= 0:
                W.append(who)
                sides.append(side)
        return y

    def follow(self, W: list[int], sides: list[int], t: float, base: np.ndarray,
               direction: np.ndarray) -> tuple[float, np.ndarray] | None:
        """Follow the optimum of ``target = base + t direction`` as t grows.

        From an optimum at ``t`` up to 1 or to the largest feasible t. Returns (t reached, y)
        or None (failed).
        """
        r = self.r
        y = np.zeros(self.C.shape[1])
        while self.it < self.budget:
            self.it += 1
            ws = _Working(self.C, self.Zm, W)
            if not ws.ok:
                return None
            w = ws.forward(self._rhs(base + t * direction, W, sides))
            w1 = ws.forward(np.concatenate((direction, np.zeros(len(W)))))
            nu, nu1 = ws.nu_w(w), ws.nu_w(w1)
            y = ws.Q.dot(w)
            if t >= 1.0:
                return t, y
            dt, who, side = _ratio(self._free(W), self.Zm.dot(y), self.Zm.dot(ws.Q.dot(w1)),
                                   self.lo, self.hi, 1.0 - t)
            kind = "end" if who < 0 else "pin"
            if W:
                sg = np.asarray(sides, dtype=float)
                mu, mu1 = sg * nu[r:], sg * nu1[r:]  # mu <= 0 is the right sign
                grow = mu1 > 1e-12 * (1.0 + max_reduce(absolute(nu1)))
                if grow.any():
                    ratio = where(grow, -mu / where(grow, mu1, 1.0), np.inf)
                    j = int(ratio.argmin())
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
            cand = side * np.asarray(sides) * aw > 1e-7 * max(1.0, float(max_reduce(absolute(alpha))))
            if not cand.any():
                return t, y  # largest feasible t reached
            ratio = where(cand, absolute(nu[r:]) / where(cand, absolute(aw), 1.0), np.inf)
            # Harris-style: among (near-)ties of the ratio test take the largest pivot |alpha_j|
            tie = float(min_reduce(ratio)) + 1e-9 * (1.0 + float(max_reduce(absolute(nu))))
            j = int(where(cand & (ratio <= tie), absolute(aw), -1.0).argmax())
            W[j], sides[j] = who, side
        return t, y


def _complement(u: np.ndarray) -> np.ndarray:
    """(r, r - 1) orthonormal basis of the complement of the unit vector ``u`` (r >= 2).

    The last columns of the Householder reflector that maps ``e_0`` to ``-sign(u_0) u``.
    """
    w = u.copy()
    w[0] += 1.0 if u[0] >= 0.0 else -1.0
    H = np.eye(u.shape[0]) - np.outer(w, w) * (2.0 / float(w @ w))
    return H[:, 1:]


def _phase1(qp: _LevelQP, zb: np.ndarray, zc: np.ndarray, y0: np.ndarray
            ) -> tuple[float, np.ndarray, list[int], list[int]] | None:
    """A feasible start ``(s0, y, W, sides)``, or None when no ``s0`` exists.

    ``C y = s0 z_b - z_c`` in the box, ``s0`` real, ``y`` the minimum-norm point at ``s0``
    with its working set.

    The rows of ``C`` orthogonal to ``z_b`` (``C' = B^T C``) are driven from their value at the
    box point ``y0`` to their target ``-B^T z_c`` by following the optimum (a parametric QP
    whose largest reachable parameter is the LP optimum); ``s0`` is then read off along ``z_b``.
    """
    nzb = math.sqrt(float(zb @ zb))
    W1: list[int] = []
    sides1: list[int] = []
    if nzb <= 1e-13 * (1.0 + math.sqrt(float(zc @ zc))):  # the scale has no effect
        s0, Cp, goal = 1.0, qp.C, -zc
    else:
        u = zb / nzb
        if u.shape[0] == 1:
            s0, Cp, goal = float("nan"), qp.C[:0], zc[:0]
        else:
            B = _complement(u)
            s0, Cp, goal = float("nan"), B.T @ qp.C, -(B.T @ zc)
    y = y0
    if Cp.shape[0]:
        p1 = _LevelQP(Cp, qp.Zm, qp.lo, qp.hi, qp.budget, qp.it)
        start = Cp @ y0
        # y0 = 0 (inside the box) is already the minimum-norm point of its own target
        ok = not y0.any() or p1.active_set(y0, W1, sides1, start) is not None
        out = p1.follow(W1, sides1, 0.0, start, goal - start) if ok else None
        qp.it = p1.it
        if out is None or out[0] < 1.0:
            return None  # not even the rows orthogonal to b can be met in the box
        y = out[1]
    if np.isnan(s0):
        s0 = float(u @ (qp.C @ y + zc) if y.any() else u @ zc) / nzb
    if not y.any():
        return s0, y, [], []
    for W, sides in ((list(W1), list(sides1)), ([], [])):  # phase 1's working set, else none
        y_opt = qp.active_set(y, W, sides, s0 * zb - zc)
        if y_opt is not None:
            return s0, y_opt, W, sides
        if not W1:
            break
    return None


def optimal_level(J: np.ndarray, b: np.ndarray, qd: np.ndarray, Z: np.ndarray | None,
                  lo: np.ndarray, hi: np.ndarray, res: LevelResult, f: QRFactor, *,
                  tol: float, max_iter: int) -> LevelResult:
    r"""Opt-SNS for one level (rank > 0), from the basic SNS result ``res``.

    Args:
        J: (m, n) task Jacobian.
        b: (m,) its right-hand side [task units].
        qd: (n,) joint velocity of the levels above (0 for the first level) [rad/s].
        Z: (n, d) orthonormal null-space basis of the levels above (None: identity).
        lo: (n,) lower bounds of the box [rad/s]; the box may exclude 0 for the first level.
        hi: (n,) upper bounds of the box [rad/s].
        res: the basic SNS result of this level.
        f: QR factor of ``J Z``.
        tol: box slack [rad/s] (decides whether ``qd`` is inside the box).
        max_iter: budget of active-set steps.

    Returns:
        LevelResult: the minimum-norm increment at the largest feasible scale (the LP optimum),
        with the working set as ``saturated`` / ``sides``, the active-set steps as
        ``iterations`` and ``rank`` / ``base`` those of ``res``.
        When basic SNS found a feasible scale it starts there (multiplier check, then scale
        continuation); otherwise phase 1 looks for a feasible scale first. The basic SNS
        result is returned unchanged (``feasible`` as it was) when no scale in [0, 1] fits or
        a working set turns out numerically dependent.
    """
    n = qd.shape[0]
    Zm = np.eye(n) if Z is None else Z
    zb, zc = coords(f, b), coords(f, J @ qd)
    lo_d, hi_d = lo - qd, hi - qd
    qp = _LevelQP(f.Q1.T, Zm, lo_d, hi_d, max_iter)
    keep = LevelResult(res.delta, res.scale, list(res.saturated), list(res.sides), 0, res.feasible,
                       res.rank, res.base, res.partial)
    if res.feasible:
        s0, W, sides = res.scale, list(res.saturated), list(res.sides)
        y = qp.active_set(Zm.T @ res.delta, W, sides, s0 * zb - zc)
        if y is None:
            return keep._replace(iterations=qp.it)
    else:
        if Z is None:
            y0 = np.clip(0.0, lo_d, hi_d)  # the box point nearest qd
        elif (lo_d <= tol).all() and (hi_d >= -tol).all():
            y0 = np.zeros(Zm.shape[1])  # qd itself (inside the box)
        else:
            return keep
        start = _phase1(qp, zb, zc, y0)
        if start is None:
            return keep._replace(iterations=qp.it)
        s0, y, W, sides = start
    s = s0
    if s0 != 1.0:
        if 0.0 <= s0 < 1.0:
            out = qp.follow(W, sides, s0, -zc, zb)
        else:  # a start outside [0, 1]: s = s0 + t (1 - s0), t from 0 to 1
            out = qp.follow(W, sides, 0.0, s0 * zb - zc, (1.0 - s0) * zb)
        if out is None:
            return keep._replace(iterations=qp.it)
        t, y = out
        s = t if 0.0 <= s0 < 1.0 else (1.0 if t >= 1.0 else s0 + t * (1.0 - s0))
    if not -1e-9 <= s <= 1.0 + 1e-9:
        return keep._replace(iterations=qp.it)  # no scale in [0, 1] fits
    return LevelResult(Zm @ y, min(max(s, 0.0), 1.0), W, sides, qp.it, True, res.rank, res.base)
