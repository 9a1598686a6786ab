"""ProxQP backend: proxsuite's dense solver, built once per shape, updated and warm-started.

Tolerances are tightened (``eps_abs`` 1e-9, ``eps_rel`` 0) so that its solutions agree with
the active-set backends; a semidefinite Hessian is fine (proximal augmented Lagrangian).
A warm-started solve that does not converge is retried once from a cold start (measured:
warm starts from an unrelated previous problem sometimes stall at the iteration limit).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from controller.errors import SolverError
from controller.qp.base import QPBackend, QPResult


class ProxqpBackend(QPBackend):
    """proxsuite.proxqp.dense.QP with ``update`` + ``WARM_START_WITH_PREVIOUS_RESULT``."""

    name = "proxqp"
    package = "proxsuite"
    defaults: ClassVar[dict[str, Any]] = {"eps_abs": 1e-9, "eps_rel": 0.0, "max_iter": 5000}

    def _build(self, key, H, f, C, lo, hi, lb, ub) -> Any:
        from proxsuite import proxqp

        n, m, has_bounds = key
        qp = proxqp.dense.QP(n, 0, m, has_bounds)
        qp.settings.eps_abs = self.settings["eps_abs"]
        qp.settings.eps_rel = self.settings["eps_rel"]
        qp.settings.max_iter = int(self.settings["max_iter"])
        qp.settings.verbose = False
        args = (H, f, None, None, C if m else None, lo if m else None, hi if m else None)
        if has_bounds:
            qp.init(*args, lb, ub)
        else:
            qp.init(*args)
        qp.solve()  # the first solve is cold: a warm start needs a previous result
        qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        return qp

    def _solve(self, key, H, f, C, lo, hi, lb, ub, level: Any) -> QPResult:
        from proxsuite import proxqp

        _n, m, has_bounds = key
        qp = self._cache.get(key)
        if qp is None:
            qp = self._cache[key] = self._build(key, H, f, C, lo, hi, lb, ub)
        else:
            kwargs: dict[str, Any] = {"H": H, "g": f}
            if m:
                kwargs.update(C=C, l=lo, u=hi)
            if has_bounds:
                kwargs.update(l_box=lb, u_box=ub)
            qp.update(**kwargs)
            qp.solve()
            if qp.results.info.status != proxqp.QPSolverOutput.PROXQP_SOLVED:
                qp = self._cache[key] = self._build(key, H, f, C, lo, hi, lb, ub)
        info = qp.results.info
        status = str(info.status).rsplit(".", 1)[-1]
        if info.status != proxqp.QPSolverOutput.PROXQP_SOLVED:
            self._cache.pop(key, None)
            raise SolverError(self.name, "no solution", level=level, status=status)
        return QPResult(x=np.array(qp.results.x, dtype=float), status=status,
                        iterations=int(info.iter))
