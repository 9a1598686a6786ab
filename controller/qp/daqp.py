"""DAQP backend: the dual active-set solver's own ``daqp.Model`` (one workspace per shape).

The workspace is set up once per shape and then only updated; DAQP reuses the active set of
the previous solve of that shape (warm start). Semidefinite Hessians are handled by DAQP's
automatic proximal regularisation (``eps_prox < 0``), which still converges to an exact
minimiser. Exit flags > 0 are successes (1 optimal, 2 soft-optimal).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from controller.errors import SolverError
from controller.qp.base import BIG, QPBackend, QPResult

_EXITFLAGS = {
    1: "optimal", 2: "soft_optimal", -1: "infeasible", -2: "cycling", -3: "unbounded",
    -4: "iteration_limit", -5: "nonconvex", -6: "overdetermined_initial_active_set",
}


class DaqpBackend(QPBackend):
    """DAQP through its Python ``Model`` API (no qpsolvers layer)."""

    name = "daqp"
    package = "daqp"
    defaults = {"primal_tol": 1e-10, "dual_tol": 1e-12, "iter_limit": 2000}

    def _solve(self, key, H, f, C, lo, hi, lb, ub, level: Any) -> QPResult:
        import daqp

        n, m, has_bounds = key
        if has_bounds:
            upper = np.concatenate((ub, hi))
            lower = np.concatenate((lb, lo))
        else:
            upper, lower = hi, lo
        # DAQP's own infinity; a raw inf passed to Model.update gave NaN solutions
        upper = np.minimum(upper, BIG)
        lower = np.maximum(lower, -BIG)
        model = self._cache.get(key)
        if model is None:
            model = daqp.Model()
            settings = model.settings
            settings.update(self.settings)
            model.settings = settings
            sense = np.zeros(upper.shape[0], dtype=np.intc)
            flag = model.setup(H, f, C, upper, lower, sense)
            flag = flag[0] if isinstance(flag, tuple) else flag
            if flag < 0:
                raise SolverError(self.name, "setup failed", level=level, status=str(flag))
            self._cache[key] = model
        else:
            flag = model.update(H=H, f=f, A=C if m else None, bupper=upper, blower=lower)
            if flag < 0:
                # a degenerate update can leave the workspace unusable: rebuild it once
                del self._cache[key]
                return self._solve(key, H, f, C, lo, hi, lb, ub, level)
        x, _fval, exitflag, info = model.solve()
        status = _EXITFLAGS.get(int(exitflag), str(exitflag))
        if exitflag <= 0:
            self._cache.pop(key, None)  # do not warm-start the next problem from a failure
            raise SolverError(self.name, "no solution", level=level, status=status)
        return QPResult(x=np.array(x, dtype=float), status=status,
                        iterations=int(info.get("iterations", 0)))
