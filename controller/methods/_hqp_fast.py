"""The closed-form HQP cascade of an equality-only stack: the common case of the control loop.

When every level is an equality level (and none is scaled), the optimistic run of
:func:`controller.methods.hqp.cascade.run` takes each level's minimum-norm least-squares step
in the freedom left by the levels above, shrinks the freedom to the null space of its rows,
ends with the minimum-norm (or closest-to-target) point, and checks that point against the
box once. When it is inside, it *is* the lexicographic optimum (see that module's docstring):
every level's unconstrained optimum is then feasible.

:func:`equality_cascade` is that run and nothing else: the same factorizations
(:class:`~controller.methods.hqp.rowspace.RowSpace`) in the same order, hence the same point,
without the bookkeeping the general cascade needs to resume with QPs (snapshots, pending runs,
fixed rows). When the point leaves the box it returns a :class:`Resume`: the general cascade
takes over at the first level whose point is outside, and its QPs handle the active box.

:mod:`controller.methods.hqp._kernel` is the compiled twin of this function (built by
``setup.py`` where a C compiler is found): hqp calls it first, and this one for the cases it
declines (a rank-deficient level, a point outside the box) or when it is not built.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.linalg import lapack

from controller.methods._common import is_identity
from controller.methods.hqp.rowspace import RowSpace
from controller.methods.hqp.state import Resume
from controller.problem import Level, _all_true

_dgeqp3 = lapack.dgeqp3
_dorgqr = lapack.dorgqr
_dtrtrs = lapack.dtrtrs
#: the (1, 0) null space of a nonzero one-column level (it takes the last degree of freedom)
_NO_FREEDOM = np.zeros((1, 0))
_NO_FREEDOM.flags.writeable = False
_INF = float("inf")
_min_reduce = np.minimum.reduce


def equality_cascade(levels: Sequence[Level], x: np.ndarray, at_origin: bool,
                     lower: np.ndarray, upper: np.ndarray, target: np.ndarray | None,
                     rank_tol: float, box_tol: float
                     ) -> tuple[np.ndarray, int, np.ndarray, float] | Resume:
    """The strict-priority solution of equality ``levels`` when it lies inside the box.

    Args:
        levels: equality levels, highest priority first (``A qdot = lower``).
        x: (n,) starting point [rad/s] (the point of the box closest to 0).
        at_origin: True when ``x`` is exactly 0 (saves two products per level).
        lower, upper: (n,) the box [rad/s].
        target: (n,) the final level's target (``step * gradient``), or None for min-norm.
        rank_tol: rank threshold of the QRs (as in :class:`RowSpace`).
        box_tol: relaxation of the box in the feasibility check [rad/s].

    Returns:
        ``(qdot, free_dims, margin, closest)``: the cascade's point, the dimension of the
        freedom left, the (n,) distance of each joint to its nearer bound [rad/s] and its
        minimum; a :class:`Resume` when the point is outside the box relaxed by ``box_tol``
        (the first level whose closed-form point is outside, as the general cascade's
        check of an optimistic run finds it, and the state before it).
    """
    Z: np.ndarray | None = None
    r = x.shape[0]
    trail = []  # (level, x before, Z before, at_origin before, x after)
    k = -1
    for k, lev in enumerate(levels):
        A = lev.A
        m = A.shape[0]
        if m == 0:
            continue
        if r == 0:
            k -= 1
            break
        before = (k, x, Z, at_origin)
        rhs = lev.lower if at_origin else lev.lower - A.dot(x)
        N: np.ndarray | None = None
        if m == A.shape[1] and r > 1 and is_identity(A):
            # a posture of every joint: M = Z has orthonormal columns, so its least-squares
            # solution is Z' rhs (no QR) and it takes all the freedom left
            z = rhs if Z is None else Z.T.dot(rhs)
            step = z if Z is None else Z.dot(z)
            x = step if at_origin else x + step
            at_origin, r = False, 0
            Z = np.zeros((A.shape[1], 0)) if Z is None else Z[:, :0]
            trail.append((*before, x))
            continue
        M = A if Z is None else A.dot(Z)
        if r == 1:  # one degree of freedom left: RowSpace's one-column rule
            col = M[:, 0]
            nn = float(col.dot(col))
            big = math.sqrt(nn)
            if big > rank_tol * max(1.0, big):
                z = np.array([float(col.dot(rhs)) / nn])
                N = _NO_FREEDOM
            else:
                z = np.zeros(1)
        else:
            qr = None
            if m < r:
                qr, jpvt, tau, _work, _info = _dgeqp3(M.T)
            if qr is not None and abs(qr[m - 1, m - 1]) > rank_tol * max(1.0, abs(qr[0, 0])):
                # full row rank, freedom left (RowSpace.lstsq's first case, Q formed once)
                y, _info = _dtrtrs(qr[:m, :m], rhs.take(jpvt - 1), 0, 1)  # R' y = rhs[piv]
                a = np.zeros((r, r), order="F")
                a[:, :m] = qr
                Q, _work, _info = _dorgqr(a, tau)
                z = Q[:, :m].dot(y)
                N = Q[:, m:]
            else:  # rank deficient, or as many rows as freedom: the general factorization
                # (a rank-deficient m < r level is factored twice: rare, and not on the loop)
                rs = RowSpace(M, rank_tol)
                z = rs.lstsq(rhs)
                if rs.rank:
                    N = rs.null()
        step = z if Z is None else Z.dot(z)
        if at_origin:
            x, at_origin = step, False
        else:
            x = x + step
        if N is not None:
            Z = N if Z is None else Z.dot(N)
            r = Z.shape[1]
        trail.append((*before, x))
    end = (len(levels) if r > 0 else k + 1, x, Z, at_origin)
    if r > 0:
        d = -x if target is None else target - x
        x = x + (d if Z is None else Z.dot(Z.T.dot(d)))
    margin = x - lower
    np.minimum(margin, upper - x, out=margin)
    closest = float(_min_reduce(margin)) if margin.size else _INF
    if not closest >= -box_tol:  # (NaN fails too)
        lb, ub = lower - box_tol, upper + box_tol
        for level, xb, Zb, ob, xa in trail:
            if not (_all_true(xa >= lb) and _all_true(xa <= ub)):
                return Resume(level, xb, Zb, ob)
        return Resume(*end)
    return x, r, margin, closest
