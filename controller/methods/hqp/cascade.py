"""The HQP cascade: its state and the loop that solves the levels one after the other.

The freedom left by the levels solved so far is ``x = x0 + Z z`` (``Z`` orthonormal, n x r;
``None`` stands for the identity) intersected with the box and the inequality rows fixed so
far (``cl <= C x <= cu``). Equality rows of a level (and inequality rows that end up pinned)
shrink ``Z`` to the null space of their rows; the other inequality rows join ``C``. Every QP
is posed in ``z``, so the QPs shrink level after level and no equality is ever handed to a
solver (fixing ``A1 x = A1 x1*`` as an equality made solvers report thin sets infeasible).

Fast path (exact): a level's unconstrained optimum in the current parametrisation (the
minimum-norm least-squares step) that is feasible *is* its constrained optimum. Feasibility
is checked once, after a run of such levels: if the last point is feasible, every level of
the run had a feasible unconstrained optimum (the last point is one of them), so the run is
exactly what level-by-level checking gives. Otherwise the first level of the run whose point
is infeasible is solved again, by its QP, and the cascade goes on checking level by level.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from controller.errors import SolverError
from controller.methods.hqp.level_qp import interval_qp
from controller.methods.hqp.rowspace import ZERO_ENTRY, RowSpace
from controller.methods.hqp.scaling import scale_level
from controller.methods.hqp.state import FINAL, LevelLabel, Pending, Resume, Snapshot
from controller.problem import Level, _all_true
from controller.qp.base import QPBackend

# the ufunc reductions themselves (ndarray.any adds a Python-level wrapper, ~0.5 us)
_any = np.logical_or.reduce
_min_reduce = np.minimum.reduce
_max_reduce = np.maximum.reduce


def _norm(v: np.ndarray) -> float:
    """Euclidean norm of a 1-D array."""
    return math.sqrt(float(v.dot(v)))

#: an inequality row whose optimal slack exceeds PIN_FACTOR * ineq_tol is pinned at its value
#: (solver inexactness below that is absorbed by widening the row instead)
PIN_FACTOR = 100.0
#: proximal weight (relative) and step count of the slack phase of an unmet inequality level
SLACK_PROX = 1e-4
SLACK_STEPS = 6
#: an equality level's QP optimum whose image M z is within EXACT_GATE (relative to the
#: right-hand side) of the least-squares image is refined on the least-squares set (exact
#: when that set is feasible)
EXACT_GATE = 1e-4
#: margin [rad/s] around the current point given to a QP once more when the backend failed
#: on it although the point is feasible (a numerical failure; see Cascade.qp)
RETRY_MARGIN = 1e-8
#: closed-form levels checked together (1: each level checked at once, which wastes no work
#: when an early level needs its QP; larger saves one check per level when none does)
MAX_RUN = 8


class Cascade:
    """Current point, freedom and fixed inequality rows of the cascade.

    Args:
        lower, upper: (n,) the box [rad/s].
        x: (n,) starting point, inside the box.
        backend: the QP backend.
        fast: take a level's closed-form optimum when it is feasible (skip its QP).
        reg: Tikhonov weight on ``z`` added to the Hessian of every level QP.
        rank_tol: rank threshold of the pivoted QRs (relative to max(1, largest pivot)).
        box_tol: relaxation of the box inside the cascade (QP bounds, feasibility) [rad/s].
        ineq_tol: slack below which an inequality row counts as met; relaxation of fixed rows
            (a row is pinned when its optimal slack exceeds ``PIN_FACTOR * ineq_tol``).
    """

    __slots__ = (
        "C",
        "Z",
        "_lb",
        "_ub",
        "at_origin",
        "backend",
        "box_tol",
        "cl",
        "cu",
        "fast",
        "final_at",
        "handover",
        "ineq_tol",
        "iterations",
        "lower",
        "n",
        "qp_levels",
        "rank_tol",
        "reg",
        "target",
        "upper",
        "x",
    )

    def __init__(self, lower: np.ndarray, upper: np.ndarray, x: np.ndarray, backend: QPBackend,
                 *, fast: bool, reg: float, rank_tol: float, box_tol: float,
                 ineq_tol: float) -> None:
        self.n = lower.shape[0]
        self.lower, self.upper, self.box_tol = lower, upper, box_tol
        self._lb = self._ub = None
        self.x = x
        self.Z: np.ndarray | None = None
        self.C: np.ndarray | None = None
        self.cl = self.cu = None
        self.backend = backend
        self.fast, self.reg, self.rank_tol, self.ineq_tol = fast, reg, rank_tol, ineq_tol
        self.qp_levels: list[Any] = []
        self.iterations: list[int | None] = []
        #: True while ``x`` is exactly the origin (saves two products per level)
        self.at_origin = not _any(x)
        #: the final level's target (None: the origin), set by :func:`run`
        self.target: np.ndarray | None = None
        #: the point a level refinement left that already solves the final level (the final
        #: QP is skipped while ``x`` is this very object: from its own optimum, with several
        #: bounds active within box_tol, OSQP stalled)
        self.final_at: np.ndarray | None = None
        #: where the optimistic run handed over to the QPs (as the compiled kernel does)
        self.handover: Resume | None = None

    # --- the freedom ---------------------------------------------------------------------
    @property
    def dim(self) -> int:
        """Dimension ``r`` of the remaining freedom."""
        return self.n if self.Z is None else self.Z.shape[1]

    def lift(self, z: np.ndarray) -> np.ndarray:
        """``Z z`` (a move in the freedom, as joint velocities)."""
        return z if self.Z is None else self.Z.dot(z)

    def commit(self, x: np.ndarray, rs: RowSpace) -> None:
        """Move to ``x`` and keep only the null space of the rows factored in ``rs``."""
        self.x = x
        self.at_origin = False
        if rs.rank:
            N = rs.null()
            self.Z = N if self.Z is None else self.Z.dot(N)

    # --- feasibility and QPs ---------------------------------------------------------------
    def relaxed_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The box widened by ``box_tol`` (computed on first use)."""
        if self._lb is None:
            self._lb = self.lower - self.box_tol
            self._ub = self.upper + self.box_tol
        return self._lb, self._ub

    def feasible(self, x: np.ndarray) -> bool:
        """``x`` inside the box (relaxed by ``box_tol``) and the fixed inequality rows."""
        if not (_all_true(x >= self.lower) and _all_true(x <= self.upper)):
            lb, ub = self.relaxed_box()
            if not (_all_true(x >= lb) and _all_true(x <= ub)):
                return False
        if self.C is not None:
            y = self.C.dot(x)
            return _all_true(y >= self.cl) and _all_true(y <= self.cu)
        return True

    def fix_rows(self, A: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
        """Add rows ``lo <= A x <= hi`` (relaxed by ``ineq_tol``) to the fixed inequalities."""
        if A.shape[0] == 0:
            return
        lo = lo - self.ineq_tol
        hi = hi + self.ineq_tol
        if self.C is None:
            self.C, self.cl, self.cu = A, lo, hi
        else:
            self.C = np.vstack((self.C, A))
            self.cl = np.concatenate((self.cl, lo))
            self.cu = np.concatenate((self.cu, hi))

    def qp(self, H: np.ndarray, f: np.ndarray, level: LevelLabel, *, extra: int = 0,
           rows: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
           base: np.ndarray | None = None, D: np.ndarray | None = None) -> np.ndarray:
        """Solve ``min 1/2 v'Hv + f'v`` over ``v = (z, extra variables)``.

        The constraints are the box and the fixed rows on ``x = base + D z`` (defaults: the
        current point and ``Z``), plus optional level ``rows`` ``(G, lo, hi)`` on all of ``v``.
        At the current point the box and fixed rows are widened just enough to contain it
        (``z = 0`` is feasible), so a solver's tolerance never makes a later level infeasible.
        """
        at_x = base is None
        x = self.x if at_x else base
        D = self.Z if D is None else D
        r = self.n if D is None else D.shape[1]
        nv = r + extra
        blocks, los, his = [], [], []
        lb = ub = None
        box_lo, box_hi = self.lower - x, self.upper - x
        if at_x:  # the current point stays feasible: solver tolerance cannot accumulate
            t = self.box_tol
            box_lo, box_hi = np.minimum(box_lo, -t), np.maximum(box_hi, t)
        if D is None:
            lb, ub = box_lo, box_hi
            if extra:
                lb = np.concatenate((lb, np.full(extra, -np.inf)))
                ub = np.concatenate((ub, np.full(extra, np.inf)))
            if self.C is not None:
                blocks.append(self.C)
        else:
            D = D.copy()
            D[np.abs(D) < ZERO_ENTRY] = 0.0  # ~1e-16 entries caused spurious failures
            blocks.append(D)
            los.append(box_lo)
            his.append(box_hi)
            if self.C is not None:
                blocks.append(self.C.dot(D))
        if self.C is not None:
            y = self.C.dot(x)
            c_lo, c_hi = self.cl - y, self.cu - y
            if at_x:
                c_lo, c_hi = np.minimum(c_lo, -self.box_tol), np.maximum(c_hi, self.box_tol)
            los.append(c_lo)
            his.append(c_hi)
        if blocks:
            G = np.vstack(blocks) if len(blocks) > 1 else blocks[0]
            if extra:
                G = np.hstack((G, np.zeros((G.shape[0], extra))))
        else:
            G = np.zeros((0, nv))
        widened = sum(part.shape[0] for part in los)  # the box / fixed rows made to hold x
        if rows is not None:
            G = np.vstack((G, rows[0]))
            los.append(rows[1])
            his.append(rows[2])
        lo = np.concatenate(los) if los else np.zeros(0)
        hi = np.concatenate(his) if his else np.zeros(0)
        label = level.public  # (as the backend, its errors and info["qp_levels"] name it)
        if nv == 1:  # one variable: exact, and immune to the thin sets that trip solvers
            z = interval_qp(float(H[0, 0]), float(f[0]), G[:, 0], lo, hi, lb, ub, label)
            self.qp_levels.append(label)
            self.iterations.append(0)
            return z
        try:
            res = self.backend.solve(H, f, G, lo, hi, lb, ub, level=label)
        except SolverError:
            if not at_x or rows is not None:
                raise
            # z = 0 is feasible by construction (the box and the fixed rows were widened to
            # hold the current point), so the failure is numerical: seen with DAQP calling a
            # level infeasible when the point sat within box_tol of a bound of a nearly
            # singular level (demo, acceleration-shaped box). Once more with that margin
            # widened to RETRY_MARGIN; the output is clipped into the box at the end.
            lo, hi = lo.copy(), hi.copy()
            np.minimum(lo[:widened], -RETRY_MARGIN, out=lo[:widened])
            np.maximum(hi[:widened], RETRY_MARGIN, out=hi[:widened])
            if lb is not None:
                lb, ub = np.minimum(lb, -RETRY_MARGIN), np.maximum(ub, RETRY_MARGIN)
            res = self.backend.solve(H, f, G, lo, hi, lb, ub, level=label)
            label = level.step("retry").public
        self.qp_levels.append(label)
        self.iterations.append(res.iterations)
        return res.x

    # --- the steps of one level ----------------------------------------------------------
    def factor(self, A: np.ndarray, b: np.ndarray) -> tuple[RowSpace, np.ndarray]:
        """QR of the level's rows in the freedom, and the right-hand side there."""
        M = A if self.Z is None else A.dot(self.Z)
        rhs = b if self.at_origin else b - A.dot(self.x)
        return RowSpace(M, self.rank_tol), rhs

    def ls_point(self, rs: RowSpace, rhs: np.ndarray) -> np.ndarray:
        """The level's unconstrained optimum: the min-norm least-squares step from ``x``."""
        step = self.lift(rs.lstsq(rhs))
        return step if self.at_origin else self.x + step

    def qp_point(self, rs: RowSpace, rhs: np.ndarray, level: LevelLabel) -> np.ndarray:
        """The level's constrained optimum ``min ||M z - rhs||^2``, by QP.

        First ``min ||M z - rhs||^2 + reg ||z||^2`` (the Hessian is singular on the null
        space ``N`` of ``M``: the 1e-10 weight keeps it definite, at a bias of ~reg ||z|| /
        sigma_min(M), and DAQP's proximal iterations on it stopped ~1e-5 short). When that
        point's image ``M z`` is within EXACT_GATE of the least-squares image ``M z_ls``,
        the level may be met as well as without the box: the least-squares point itself
        when it is feasible (also for a full-rank ``M``, where DAQP stopped ~1e-4 short on
        an ill-conditioned one), else ``min ||t||^2`` on the least-squares set
        ``z_ls + N t`` (H = I, well posed, no bias) gives an exact optimum, if that set is feasible (else the QP optimum stands). The refinement takes
        the point closest to the final target, so with nothing left below it is final.
        """
        M = rs.M
        H = M.T.dot(M)
        if self.reg:
            H.flat[:: M.shape[1] + 1] += self.reg * max(1.0, float(H.diagonal().max()))
        z = self.qp(H, -(M.T.dot(rhs)), level)
        q = rs.r - rs.rank
        if q < rs.r:
            z_ls = rs.lstsq(rhs)
            # ||M (z - z_ls)||: the residual of z_ls is orthogonal to the range of M, so this
            # is sqrt(slack(z)^2 - slack(z_ls)^2), which separates "met up to the solver's
            # inaccuracy" from "cut off by the box" far better than the slacks' difference
            if _norm(M.dot(z - z_ls)) <= EXACT_GATE * max(1.0, _norm(rhs)):
                base = self.x + self.lift(z_ls)
                if self.feasible(base):  # the least-squares point itself (t = 0)
                    return base
                if q:
                    N = rs.null()
                    D = N if self.Z is None else self.Z.dot(N)
                    g = D.T.dot(base if self.target is None else base - self.target)
                    try:
                        t = self.qp(np.eye(q), g, level.step("exact"), base=base, D=D)
                    except SolverError:
                        pass  # the box cuts the least-squares set off: keep the QP optimum
                    else:
                        self.final_at = base + D.dot(t)
                        return self.final_at
        return self.x + self.lift(z)

    def inequality(self, A: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                   level: LevelLabel) -> None:
        """Minimise the slack of ``lo <= A x <= hi``; fix met rows, pin violated/equal ones."""
        keep = np.isfinite(lo) | np.isfinite(hi)
        if not _all_true(keep):
            A, lo, hi = A[keep], lo[keep], hi[keep]
        m = A.shape[0]
        if m == 0:
            return
        y = A @ self.x
        w = y - np.clip(y, lo, hi)
        if not (self.fast and np.max(np.abs(w)) <= self.ineq_tol) and self.dim:
            M = A if self.Z is None else A @ self.Z
            r = M.shape[1]
            try:
                # phase 1: the rows as hard constraints, closest point (H = I: well posed)
                z = self.qp(np.eye(r), np.zeros(r), level, rows=(M, lo - y, hi - y))
            except SolverError:
                z = self._slack_phase(M, lo - y, hi - y, level)
            self.x = self.x + self.lift(z)
            self.at_origin = False
            y = A @ self.x
            w = y - np.clip(y, lo, hi)
        # a row violated at the optimum keeps its value (the optimal slack is unique); rows
        # with lower == upper likewise; the others stay inequalities, widened by their slack
        pinned = (np.abs(w) > PIN_FACTOR * self.ineq_tol) | (hi - lo <= self.ineq_tol)
        if _any(pinned):
            Ap = A[pinned]
            rs = RowSpace(Ap if self.Z is None else Ap @ self.Z, self.rank_tol)
            self.commit(self.x, rs)
            keep = ~pinned
            A, lo, hi, w = A[keep], lo[keep], hi[keep], w[keep]
        self.fix_rows(A, lo + np.minimum(w, 0.0), hi + np.maximum(w, 0.0))

    def _slack_phase(self, M: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                     level: LevelLabel) -> np.ndarray:
        """``min ||w||^2`` s.t. ``lo <= M z - w <= hi`` (the rows cannot all be met).

        A zero weight on ``z`` makes this QP semidefinite, and a tiny one made solvers call
        it infeasible, so it is solved by proximal-point steps
        ``min ||w||^2 + eps ||z - z_k||^2`` with a well-conditioned ``eps`` (SLACK_PROX of
        the rows' scale): each step divides the bias of the slack by ~1/eps.
        """
        m, r = M.shape
        eps = SLACK_PROX * max(1.0, float(np.max(np.sum(M * M, axis=1))))
        H = np.diag(np.concatenate((np.full(r, eps), np.ones(m))))
        G = np.hstack((M, -np.eye(m)))
        zk = np.zeros(r)
        slack = level.step("slack")
        for _ in range(SLACK_STEPS):
            f = np.concatenate((-eps * zk, np.zeros(m)))
            z = self.qp(H, f, slack, extra=m, rows=(G, lo, hi))[:r]
            done = float(np.max(np.abs(z - zk), initial=0.0)) <= 1e-12 * (1.0 + float(np.max(np.abs(z), initial=0.0)))
            zk = z
            if done:
                break
        return zk

    def final_point(self, target: np.ndarray | None) -> np.ndarray:
        """Closest point to ``target`` (the origin when None) in the freedom, unconstrained."""
        d = -self.x if target is None else target - self.x
        return self.x + (d if self.Z is None else self.Z.dot(self.Z.T.dot(d)))

    def final_qp(self, target: np.ndarray | None, level: LevelLabel = FINAL) -> np.ndarray:
        """Closest point to ``target`` (the origin when None) in the freedom, by QP.

        The box and the fixed rows hold; ``level`` labels the QP.
        """
        d = -self.x if target is None else target - self.x
        z0 = d if self.Z is None else self.Z.T.dot(d)
        return self.x + self.lift(self.qp(np.eye(z0.shape[0]), -z0, level))


def run(cas: Cascade, levels: Sequence[Level], flags: Sequence[bool], target: np.ndarray | None,
        tol: float, *, start: int = 0, resumed: bool = False) -> tuple[list[float], list[int]]:
    """Solve ``levels`` (then the final min-norm level) in ``cas``; scales and scale fallbacks.

    Equality levels without scaling run optimistically (closed form, one feasibility check
    for the whole run, see the module docstring); a failed run is redone from its first
    infeasible level with QPs, checking level by level from then on.

    This optimistic run is the reference of the compiled closed form
    (``equality_cascade`` of :mod:`controller.methods.hqp._kernel`). When it fails, the
    hand-over the compiled kernel gives in that case is left in ``cas.handover`` (a
    :class:`~controller.methods.hqp.state.Resume`).

    ``resumed``: the optimistic run was made already (by the compiled kernel) and failed at
    level ``start``: ``cas`` holds the state before it, the levels above are solved, and the
    cascade goes on from ``start`` as after a failed run here (level ``start`` by its QP;
    ``start == len(levels)``: the final level).
    """
    scales = [1.0] * len(levels)
    cas.target = target
    fallback: list[int] = []
    optimistic = cas.fast and not resumed
    pending: list[Pending] = []  # the closed-form levels not checked yet
    redo: tuple | None = None  # (rs, rhs) of a level whose least-squares point is infeasible
    final_done = False
    k, L = start, len(levels)
    if resumed and k < L and cas.dim > 0:
        redo = cas.factor(levels[k].A, levels[k].lower)
    while True:
        if k < L and cas.dim > 0:
            lev = levels[k]
            if lev.m == 0:
                k += 1
                continue
            if optimistic and lev.is_equality and not flags[k] and len(pending) < MAX_RUN:
                snap = Snapshot(cas.x, cas.Z, cas.at_origin)
                rs, rhs = cas.factor(lev.A, lev.lower)
                x = cas.ls_point(rs, rhs)
                pending.append(Pending(LevelLabel.level(k), snap, rs, rhs, x))
                cas.commit(x, rs)
                k += 1
                continue
        at_end = k >= L or cas.dim == 0
        if at_end and optimistic and cas.dim > 0 and not final_done:
            snap = Snapshot(cas.x, cas.Z, cas.at_origin)
            x = cas.final_point(target)
            pending.append(Pending(FINAL, snap, None, None, x))
            cas.x, cas.at_origin, final_done = x, False, True
        if pending:  # confirm the run of unchecked levels
            bad = _verify(cas, pending)
            pending = []
            if bad is not None:
                optimistic, final_done = False, False
                label, (cas.x, cas.Z, cas.at_origin), rs, rhs = bad[:4]
                final = label is FINAL
                if cas.handover is None:
                    cas.handover = Resume(L if final else label.index, *bad.before)
                if final:
                    cas.x, cas.at_origin = cas.final_qp(target), False
                    return scales, fallback
                k = label.index
                redo = (rs, rhs)
                continue
        if at_end:
            if cas.dim > 0 and not final_done and cas.final_at is not cas.x:
                x = cas.final_point(target) if cas.fast else None
                if x is None or not cas.feasible(x):
                    x = cas.final_qp(target)
                cas.x, cas.at_origin = x, False
            return scales, fallback
        lev = levels[k]
        if not lev.is_equality:
            cas.inequality(lev.A, lev.lower, lev.upper, LevelLabel.level(k))
            k += 1
            continue
        # a checked equality level (scaled, after a failed run, or with fast=False)
        label = LevelLabel.level(k)
        if redo is not None:
            rs, rhs = redo
            x = cas.qp_point(rs, rhs, label)
            redo = None
        else:
            rs, rhs = cas.factor(lev.A, lev.lower)
            x = cas.ls_point(rs, rhs) if cas.fast else None
            if x is None or not cas.feasible(x):
                x = cas.qp_point(rs, rhs, label)
        if flags[k]:
            w = lev.A @ x - lev.lower
            if float(w @ w) > tol * tol:
                scaled = scale_level(cas, lev.A, lev.lower, rs, label.step("scale"), tol)
                if scaled is None:
                    fallback.append(k)
                else:
                    x, scales[k] = scaled
        cas.commit(x, rs)
        k += 1


def _verify(cas: Cascade, pending: list[Pending]) -> Pending | None:
    """None when the last pending point is feasible, else the first infeasible entry."""
    if cas.feasible(pending[-1].after):
        return None
    for entry in pending:
        if not cas.feasible(entry.after):
            return entry
    return pending[-1]  # unreachable in exact arithmetic; be safe
