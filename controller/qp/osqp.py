"""OSQP backend: one OSQP workspace per shape with a dense sparsity pattern, updated in place.

The matrices are stored with every entry of the pattern (explicit zeros kept), so ``update``
with new ``Px``/``Ax`` values is always legal. Tolerances are tightened (``eps_abs`` and
``eps_rel`` 1e-7) and solution polishing is on, so OSQP agrees with the active-set backends.

A solve that stops at the iteration limit or "solved inaccurate" is retried once, cold, with
the same tolerances and :data:`OsqpBackend.retry_settings`; only a retry that OSQP reports
solved is returned (status ``"solved (retry)"``); otherwise the :class:`SolverError` carries
both statuses (``"<first>; retry: <second>"``).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from controller.errors import SolverError
from controller.qp.base import QPBackend, QPResult

_SOLVED = 1  # OSQP_SOLVED
#: OSQP_SOLVED_INACCURATE, OSQP_MAX_ITER_REACHED: worth a retry (an infeasibility is not)
_RETRY = frozenset((2, 7))


class _Workspace:
    """An OSQP solver and the index arrays that map dense data to its CSC values."""

    __slots__ = ("has_bounds", "p_cols", "p_rows", "solver")

    def __init__(self, solver: Any, p_rows: np.ndarray, p_cols: np.ndarray, has_bounds: bool):
        self.solver = solver
        self.p_rows = p_rows
        self.p_cols = p_cols
        self.has_bounds = has_bounds


def _csc(dense_values: np.ndarray, rows: np.ndarray, col_counts: np.ndarray, shape: tuple[int, int]):
    import scipy.sparse as sp

    indptr = np.concatenate(([0], np.cumsum(col_counts))).astype(np.int64)
    return sp.csc_matrix((dense_values, rows.astype(np.int64), indptr), shape=shape)


def _constraint_values(C: np.ndarray, has_bounds: bool) -> np.ndarray:
    """CSC values of ``[C; I]`` (or ``C``), column by column, with the full dense pattern."""
    if has_bounds:
        return np.vstack((C, np.ones((1, C.shape[1])))).ravel(order="F")
    return C.ravel(order="F")


class OsqpBackend(QPBackend):
    """OSQP (ADMM) built once per shape; ``update`` + warm start on later solves."""

    name = "osqp"
    package = "osqp"
    #: eps 1e-7 with polishing: 1e-9 made the LP-like scale problems of ``scaling=True`` hit
    #: the iteration limit (7 of 150 random problems; 1 with these settings), while the
    #: polished solutions agree with the active-set backends either way
    defaults: ClassVar[dict[str, Any]] = {"eps_abs": 1e-7, "eps_rel": 1e-7, "polishing": True,
                                          "max_iter": 200000, "polish_refine_iter": 10}
    #: the retry after an iteration limit / inaccurate stop: OSQP 1.x also stops only when
    #: the duality gap is below eps (``check_dualgap``), which stalled on the degenerate
    #: vertices scaling mode leaves (more active rows than variables, multipliers ~1e3);
    #: without it, Ruiz scaling off, rho 1 and sigma 1e-3 solved 30 of the 32 such QPs of
    #: 600 random scaled problems (the same tolerances, so the answer is as accurate)
    retry_settings: ClassVar[dict[str, Any] | None] = {"check_dualgap": 0, "scaling": 0,
                                                        "rho": 1.0, "sigma": 1e-3}

    def _build(self, key, H, f, C, lo, hi, settings: dict[str, Any] | None = None) -> _Workspace:
        import osqp

        n, m, has_bounds = key
        # P: upper triangle, column by column
        cols = np.repeat(np.arange(n), np.arange(1, n + 1))
        rows = np.concatenate([np.arange(j + 1) for j in range(n)]) if n else np.zeros(0, int)
        P = _csc(H[rows, cols], rows, np.arange(1, n + 1), (n, n))
        mm = m + (n if has_bounds else 0)
        a_rows = np.concatenate([
            np.concatenate((np.arange(m), [m + j] if has_bounds else [])) for j in range(n)
        ]) if n else np.zeros(0, int)
        counts = np.full(n, m + (1 if has_bounds else 0))
        A = _csc(_constraint_values(C, has_bounds), a_rows, counts, (mm, n))
        solver = osqp.OSQP()
        solver.setup(P, f, A, np.zeros(mm), np.zeros(mm), verbose=False, warm_starting=True,
                     **(self.settings if settings is None else settings))
        return _Workspace(solver, rows, cols, has_bounds)

    def _solve(self, key, H, f, C, lo, hi, lb, ub, level: Any) -> QPResult:
        ws = self._cache.get(key)
        l = np.concatenate((lo, lb)) if lb is not None else lo
        u = np.concatenate((hi, ub)) if ub is not None else hi
        if ws is None:
            ws = self._cache[key] = self._build(key, H, f, C, lo, hi)
            ws.solver.update(l=l, u=u)
        else:
            ws.solver.update(q=f, l=l, u=u, Px=H[ws.p_rows, ws.p_cols],
                             Ax=_constraint_values(C, ws.has_bounds))
        res = ws.solver.solve(raise_error=False)
        status = str(res.info.status)
        if res.info.status_val != _SOLVED:
            self._cache.pop(key, None)  # the next solve of this shape starts cold
            if res.info.status_val in _RETRY and self.retry_settings is not None:
                retry = self._build(key, H, f, C, lo, hi, {**self.settings, **self.retry_settings})
                retry.solver.update(l=l, u=u)
                again = retry.solver.solve(raise_error=False)
                if again.info.status_val == _SOLVED:
                    return QPResult(x=np.array(again.x, dtype=float), status="solved (retry)",
                                    iterations=int(res.info.iter) + int(again.info.iter))
                status = f"{status}; retry: {again.info.status}"
            raise SolverError(self.name, "no solution", level=level, status=status)
        return QPResult(x=np.array(res.x, dtype=float), status=status, iterations=int(res.info.iter))
