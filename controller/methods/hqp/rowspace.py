"""Small dense linear algebra of the HQP cascade: one pivoted QR per level.

For a level's rows restricted to the current freedom, ``M = A Z`` (m x r), a column-pivoted
QR of ``M'`` (LAPACK ``dgeqp3``, ~2 us at 7x6) gives at once

* the numerical rank ``p`` (diagonal of R against a threshold),
* the minimum-norm least-squares solution of ``M z = rhs``,
* an orthonormal basis ``Q2`` (r x (r - p)) of the null space of ``M``.

LAPACK is called directly (scipy.linalg.lapack) because numpy.linalg's wrappers cost 5-15 us
per call on matrices this small, more than the arithmetic. Likewise ``a.dot(b)`` stands for
``a @ b`` on the hot path (hqp and its cascade): the same BLAS result for 1-D / 2-D operands
(checked bit for bit), at about half the call overhead (~0.3 us instead of ~0.6 us).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lapack

from controller.methods._qr import pivoted_rank

_dgeqp3 = lapack.dgeqp3
_dorgqr = lapack.dorgqr
_dtrtrs = lapack.dtrtrs
_dgels = lapack.dgels

#: entries of a null-space basis below this are set to zero (they caused spurious solver
#: failures when left at ~1e-16, see NOTES.md)
ZERO_ENTRY = 1e-15

_ONE = np.ones((1, 1))
_ONE.flags.writeable = False


class RowSpace:
    """Pivoted QR of ``M'`` for ``M`` (m x r): rank, least squares and null space of ``M``.

    ``M[piv] = R1' Q1'`` with ``R1`` (p x m) upper trapezoidal and ``Q = [Q1 Q2]`` (r x r)
    orthogonal; ``p`` is the number of diagonal entries of R above
    ``rank_tol * max(1, |R_00|)`` (|R_00| is the largest row norm of ``M``).

    Attributes:
        M: the factored matrix.
        Q: (r, r) orthogonal matrix, first ``rank`` columns span the row space of ``M``
            (formed on first use: a full-column-rank level needs no basis, see :meth:`null`).
        R: (min(m, r), m) factor as LAPACK returns it (only its upper triangle is meaningful).
        piv: (m,) row permutation of ``M`` (0-based).
        rank: numerical rank ``p``.
    """

    __slots__ = ("M", "R", "_Q", "_tau", "m", "piv", "r", "rank")

    def __init__(self, M: np.ndarray, rank_tol: float) -> None:
        m, r = M.shape
        self.M, self.m, self.r = M, m, r
        if m == 0 or r == 0:
            self._Q = np.eye(r)
            self.R = np.zeros((0, m))
            self.piv = np.arange(m)
            self.rank = 0
            return
        if r == 1:  # one degree of freedom left: the QR of a single row, by hand
            col = M[:, 0]
            big = math.sqrt(float(col.dot(col)))
            self.rank = int(big > rank_tol * max(1.0, big))
            self._Q = _ONE
            self.R = self.piv = None  # built on demand by _pivot_one (scaling only)
            return
        qr, jpvt, tau, _work, _info = _dgeqp3(M.T)
        self.rank = pivoted_rank(qr, min(m, r), rank_tol * max(1.0, abs(qr[0, 0])))
        self.piv = jpvt - 1
        self.R = qr
        self._tau = tau
        self._Q = None

    @property
    def Q(self) -> np.ndarray:
        """(r, r) orthogonal factor (LAPACK ``dorgqr`` on first use)."""
        if self._Q is None:
            qr, tau, m, r = self.R, self._tau, self.m, self.r
            if m >= r:
                Q, _work, _info = _dorgqr(qr[:, :r], tau[:r])
            else:
                a = np.zeros((r, r), order="F")
                a[:, :m] = qr
                Q, _work, _info = _dorgqr(a, tau)
            self._Q = Q
        return self._Q

    def null(self) -> np.ndarray:
        """(r, r - rank) orthonormal basis of the null space of ``M``.

        A view of ``Q``; empty, without forming ``Q``, when ``M`` has full column rank.
        """
        if self.rank == self.r:
            return np.zeros((self.r, 0))
        return self.Q[:, self.rank:]

    def _pivot_one(self) -> None:
        """``piv`` and ``R`` of the one-column case (``M' = Q R`` with ``Q = [[1]]``)."""
        if self.piv is None:
            col = self.M[:, 0]
            i = int(np.argmax(np.abs(col)))
            order = np.arange(self.m)
            order[0], order[i] = i, 0
            self.piv = order
            sgn = 1.0 if col[i] >= 0.0 else -1.0
            self._Q = np.array([[sgn]])
            self.R = (sgn * col[order])[None, :]

    def null_basis(self) -> np.ndarray:
        """(r, r - rank) orthonormal basis of the null space of ``M``, tiny entries zeroed."""
        N = self.Q[:, self.rank:].copy()
        N[np.abs(N) < ZERO_ENTRY] = 0.0
        return N

    def lstsq(self, rhs: np.ndarray) -> np.ndarray:
        """Minimum-norm least-squares solution ``z`` (r,) of ``M z = rhs``."""
        p, m, r = self.rank, self.m, self.r
        if p == 0:
            return np.zeros(r)
        if r == 1:
            col = self.M[:, 0]
            return np.array([float(col.dot(rhs)) / float(col.dot(col))])
        if p == m:  # full row rank: Q1 R11^{-T} rhs[piv]
            y, _info = _dtrtrs(self.R[:p, :p], rhs[self.piv], lower=0, trans=1)
            return self.Q[:, :p].dot(y)
        if p == r:  # full column rank, more rows than freedom: plain QR least squares
            _qr, x, _info = _dgels(self.M, rhs)[:3]
            return x[:r]
        # rank deficient both ways (rare): least squares on the (m x p) factor R1'
        R1 = np.triu(self.R[:p, :])
        y = np.linalg.lstsq(R1.T, rhs[self.piv], rcond=None)[0]
        return self.Q[:, :p] @ y

    def consistency(self, rhs: np.ndarray) -> np.ndarray:
        """Residual of the dependent rows once the independent ones are met exactly.

        ``M z = rhs`` is solvable iff this (m - rank,) vector is zero. Linear in ``rhs``.
        """
        p = self.rank
        if self.r == 1:
            self._pivot_one()
        b = rhs[self.piv]
        if p == self.m:
            return np.zeros(0)
        if p == 0:
            return b
        y, _info = _dtrtrs(self.R[:p, :p], b[:p], lower=0, trans=1)
        return self.R[:p, p:].T @ y - b[p:]

    def exact_particular(self, rhs: np.ndarray) -> np.ndarray:
        """``z = Q1 y`` meeting the first ``rank`` (independent) rows of ``M z = rhs`` exactly."""
        p = self.rank
        if p == 0:
            return np.zeros(self.r)
        if self.r == 1:
            self._pivot_one()
        y, _info = _dtrtrs(self.R[:p, :p], rhs[self.piv[:p]], lower=0, trans=1)
        return self.Q[:, :p] @ y
