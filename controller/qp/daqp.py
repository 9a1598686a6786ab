"""DAQP backend: the dual active-set solver's own ``daqp.Model`` (one workspace per shape).

The workspace is set up once per shape and then only updated; DAQP reuses the active set of
the previous solve of that shape (warm start). Proximal regularisation is forced
(``eps_prox = 1e-6``): the level QPs of the cascade have nearly singular Hessians
(cond ~1e10), on which DAQP's automatic mode returned bound-violating points flagged optimal
or called feasible problems infeasible; the proximal iterations converge to the exact
minimiser with well-conditioned subproblems. Exit flags > 0 are successes.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from controller.errors import SolverError
from controller.qp.base import BIG, QPBackend, QPResult

_any = np.logical_or.reduce  # ndarray.any without its Python-level wrapper

_EXITFLAGS = {
    1: "optimal", 2: "soft_optimal", -1: "infeasible", -2: "cycling", -3: "unbounded",
    -4: "iteration_limit", -5: "nonconvex", -6: "overdetermined_initial_active_set",
}


#: proximal weight of the one cold retry after an "infeasible" or cycling exit
RETRY_EPS_PROX = 1e-2


class DaqpBackend(QPBackend):
    """DAQP through its Python ``Model`` API (no qpsolvers layer)."""

    name = "daqp"
    package = "daqp"
    defaults: ClassVar[dict[str, Any]] = {"primal_tol": 1e-9, "dual_tol": 1e-12, "iter_limit": 2000, "eps_prox": 1e-6}

    def _solve(self, key, H, f, C, lo, hi, lb, ub, level: Any) -> QPResult:
        import daqp

        _n, m, has_bounds = key
        if has_bounds:
            upper = np.concatenate((ub, hi)) if m else ub
            lower = np.concatenate((lb, lo)) if m else lb
        else:
            upper, lower = hi, lo
        # DAQP's own infinity; a raw inf passed to Model.update gave NaN solutions
        upper = np.minimum(upper, BIG)
        lower = np.maximum(lower, -BIG)
        # rows with lower == upper are passed as equalities (sense 5): as two inequalities
        # they are degenerate and DAQP reported such problems infeasible
        eq = lower == upper
        any_eq = bool(_any(eq))
        entry = self._cache.get(key)
        if entry is None:
            model = daqp.Model()
            settings = model.settings
            settings.update(self.settings)
            model.settings = settings
            sense = np.where(eq, 5, 0).astype(np.intc)
            flag = model.setup(H, f, C, upper, lower, sense)
            flag = flag[0] if isinstance(flag, tuple) else flag
            if flag < 0:
                raise SolverError(self.name, "setup failed", level=level, status=str(flag))
            self._cache[key] = (model, eq if any_eq else None)
        else:
            model, eq_before = entry
            same = eq_before is None if not any_eq else (
                eq_before is not None and not _any(eq != eq_before))
            sense = None if same else np.where(eq, 5, 0).astype(np.intc)
            flag = model.update(H=H, f=f, A=C if m else None, bupper=upper, blower=lower,
                                sense=sense)
            if not same:
                self._cache[key] = (model, eq if any_eq else None)
            if flag < 0:
                # a degenerate update can leave the workspace unusable: rebuild it once
                del self._cache[key]
                return self._solve(key, H, f, C, lo, hi, lb, ub, level)
        x, _fval, exitflag, info = model.solve()
        status = _EXITFLAGS.get(int(exitflag), str(exitflag))
        if exitflag <= 0:
            self._cache.pop(key, None)  # do not warm-start the next problem from a failure
            if exitflag in (-1, -2):  # "infeasible" / cycling: once more, more proximal
                retried = self._retry(H, f, C, upper, lower, eq)
                if retried is not None:
                    return retried
            raise SolverError(self.name, "no solution", level=level, status=status)
        return QPResult(x=np.array(x, dtype=float), status=status,
                        iterations=int(info.get("iterations", 0)))

    def _retry(self, H, f, C, upper, lower, eq) -> QPResult | None:
        """A cold solve with ``eps_prox = RETRY_EPS_PROX``, or None when it fails too.

        On the level QPs of the cascade (Hessian ``M'M + 1e-10 I``, cond ~1e10) DAQP called
        feasible problems infeasible when the point sat within 1e-10 of a bound (the demo's
        acceleration-shaped box); a stronger proximal term converges to the same minimiser
        through better conditioned subproblems (more iterations). A truly infeasible problem
        fails again.
        """
        import daqp

        model = daqp.Model()
        settings = model.settings
        settings.update({**self.settings, "eps_prox": RETRY_EPS_PROX})
        model.settings = settings
        flag = model.setup(H, f, C, upper, lower, np.where(eq, 5, 0).astype(np.intc))
        flag = flag[0] if isinstance(flag, tuple) else flag
        if flag < 0:
            return None
        x, _fval, exitflag, info = model.solve()
        if exitflag <= 0:
            return None
        return QPResult(x=np.array(x, dtype=float),
                        status=_EXITFLAGS.get(int(exitflag), str(exitflag)) + " (retry)",
                        iterations=int(info.get("iterations", 0)))
