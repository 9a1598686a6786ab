"""quadprog backend: Goldfarb-Idnani dual active set through quadprog's own ``solve_qp``.

quadprog is stateless (nothing to build once) and needs a positive-definite Hessian: the
smallest diagonal shift that makes ``H`` definite is added (see :func:`definite`). Rows with
an infinite side are dropped; ``lo == hi`` rows are passed as equalities.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from controller.errors import SolverError
from controller.qp.base import QPBackend, QPResult, definite


class QuadprogBackend(QPBackend):
    """quadprog.solve_qp (``C' x >= b``, first ``meq`` rows equalities)."""

    name = "quadprog"
    package = "quadprog"
    defaults: ClassVar[dict[str, Any]] = {"definite_floor": 1e-12}

    def _solve(self, key, H, f, C, lo, hi, lb, ub, level: Any) -> QPResult:
        import quadprog

        n = key[0]
        if lb is not None:
            C = np.vstack((np.eye(n), C))
            lo = np.concatenate((lb, lo))
            hi = np.concatenate((ub, hi))
        eq = lo == hi
        up = ~eq & np.isfinite(hi)
        dn = ~eq & np.isfinite(lo)
        G = np.vstack((C[eq], -C[up], C[dn])).T
        b = np.concatenate((lo[eq], -hi[up], lo[dn]))
        args = (G, b, int(eq.sum())) if b.size else ()
        floor = self.settings["definite_floor"]
        for attempt in range(3):
            # Goldfarb-Idnani works with the inverse Cholesky factor of H: a nearly singular
            # H (cond ~1e10) can make it call feasible problems inconsistent; retry with a
            # larger diagonal shift (1e-12, 1e-9, 1e-6 of the scale of H)
            Hd = definite(H, floor=floor * 1e3 ** attempt)
            try:
                x, _f, _xu, iters, _lag, _act = quadprog.solve_qp(Hd, -f, *args)
                break
            except ValueError as exc:  # quadprog reports infeasibility and bad H this way
                error = str(exc)
        else:
            raise SolverError(self.name, error, level=level, status="failed")
        return QPResult(x=np.array(x, dtype=float), status="solved", iterations=int(iters[0]))
