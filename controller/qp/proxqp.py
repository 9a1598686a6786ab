"""ProxQP backend: proxsuite's dense solver, one object per shape, every result KKT-checked.

Every solve starts cold (``EQUALITY_CONSTRAINED_INITIAL_GUESS``, no Ruiz preconditioner),
so an answer depends on the problem only, bit for bit, never on what was solved before. Warm
starts from unrelated problems of the same shape moved answers by O(1) along the nearly flat
directions of the level Hessians and once gave a wrong "solved" point; a preconditioner is
computed at ``init`` and kept by ``update`` (history again), and recomputing it cost ~20 us
per solve while, on these small well-scaled QPs (orthonormal null-space bases, unit box
rows), it changed no outcome for the better (measured).

ProxQP's own stopping tests are not trusted alone. Measured on the cascade's QPs, it reported
"solved" 2.8e-4 above the optimum (small primal and dual residuals, large duality gap),
``PROXQP_PRIMAL_INFEASIBLE`` on feasible problems and ran some infeasible ones to
``max_iter`` instead of detecting infeasibility (3-50 s at 5000 outer iterations of up to 1500
inner ones; at 300 outer iterations it detects only about 60 % of them). So:

* the duality gap is part of its stopping test (``check_duality_gap``, 1e-9 abs + rel) and the
  iterations are bounded (300 outer x 20 inner, retries 200 x 20; an infeasible problem, which
  runs every attempt, cost 4-5 ms on average and ~20 ms at worst on this machine);
* whatever the status, ``(x, z)`` is accepted only when :func:`~controller.qp.base.kkt_residuals`
  passes: primal 1e-9 absolute, dual 1e-9 relative, gap 1e-9 relative plus ``1e-9 ||z||_1``
  (see :meth:`~controller.qp.base.KKTResiduals.passed`); status ``"PROXQP_SOLVED"``, or the
  status with ``" (KKT-verified)"`` / ``" (KKT-verified, retry k)"`` appended;
* otherwise it is solved again, cold, with each of :data:`ProxqpBackend.retries` in turn
  (``primal_infeasibility_solving``: ProxQP minimises the constraint violation instead of
  stopping on its infeasibility test, which rescued most spurious ``PRIMAL_INFEASIBLE``; the
  closest feasible point of a feasible problem is its solution, of an infeasible one it fails
  the primal check);
* if no attempt passes, :class:`SolverError` carries every attempt's status
  (``"<first>; retry: <second>; retry: <third>"``): a problem infeasible by more than the
  primal tolerance always ends there, and so does a feasible one proxqp cannot solve to these
  tolerances, never as a wrong "solved" answer.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from controller.errors import SolverError
from controller.qp.base import QPBackend, QPResult, kkt_residuals

#: settings of this backend that are not proxsuite settings (the KKT check's tolerances)
_CHECK = ("primal_tol", "dual_tol", "gap_tol")


class ProxqpBackend(QPBackend):
    """proxsuite.proxqp.dense.QP, cold solves, KKT-verified results, retries on failure."""

    name = "proxqp"
    package = "proxsuite"
    defaults: ClassVar[dict[str, Any]] = {
        "eps_abs": 1e-9, "eps_rel": 0.0, "max_iter": 300, "max_iter_in": 20,
        "check_duality_gap": True, "eps_duality_gap_abs": 1e-9, "eps_duality_gap_rel": 1e-9,
        "primal_tol": 1e-9, "dual_tol": 1e-9, "gap_tol": 1e-9,
    }
    #: the cold retries after an attempt fails the KKT check, in order (on 3320 QPs recorded
    #: from random cascades, 2924 of them feasible: the first attempt passed on 2878, the
    #: first retry on 28 more, the second on 2; 16 failed all three, see docs/methods_hqp.md)
    retries: ClassVar[tuple[dict[str, Any], ...]] = (
        {"primal_infeasibility_solving": True, "max_iter": 200},
        {"primal_infeasibility_solving": True, "default_mu_in": 1e-3, "max_iter": 200},
    )

    def _build(self, key, H, f, C, lo, hi, lb, ub, extra: dict[str, Any] | None = None) -> Any:
        from proxsuite import proxqp

        n, m, has_bounds = key
        qp = proxqp.dense.QP(n, 0, m, has_bounds)
        s = qp.settings
        for name, value in {**self.settings, **(extra or {})}.items():
            if name not in _CHECK:
                setattr(s, name, value)
        s.verbose = False
        s.initial_guess = proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS
        args = (H, f, None, None, C if m else None, lo if m else None, hi if m else None)
        if has_bounds:
            qp.init(*args, lb, ub, compute_preconditioner=False)
        else:
            qp.init(*args, compute_preconditioner=False)
        return qp

    def _check(self, qp: Any, H, f, C, lo, hi, lb, ub) -> bool:
        """The KKT check of the last solve (a NaN anywhere fails it)."""
        res = kkt_residuals(H, f, C, lo, hi, lb, ub, qp.results.x, qp.results.z)
        st = self.settings
        return res.passed(st["primal_tol"], st["dual_tol"], st["gap_tol"])

    def _solve(self, key, H, f, C, lo, hi, lb, ub, level: Any) -> QPResult:
        _n, m, has_bounds = key
        qp = self._cache.get(key)
        if qp is None:
            qp = self._cache[key] = self._build(key, H, f, C, lo, hi, lb, ub)
        else:  # same object, new data, a cold start again
            kwargs: dict[str, Any] = {"H": H, "g": f}
            if m:
                kwargs.update(C=C, l=lo, u=hi)
            if has_bounds:
                kwargs.update(l_box=lb, u_box=ub)
            qp.update(**kwargs, update_preconditioner=False)
        statuses: list[str] = []
        iterations = 0
        for attempt in range(len(self.retries) + 1):
            if attempt:
                qp = self._build(key, H, f, C, lo, hi, lb, ub, self.retries[attempt - 1])
            qp.solve()
            info = qp.results.info
            iterations += int(info.iter)
            status = str(info.status).rsplit(".", 1)[-1]
            if self._check(qp, H, f, C, lo, hi, lb, ub):
                if attempt or status != "PROXQP_SOLVED":
                    status += f" (KKT-verified{f', retry {attempt}' if attempt else ''})"
                return QPResult(x=np.array(qp.results.x, dtype=float), status=status,
                                iterations=iterations)
            statuses.append(status + (" (KKT check failed)" if status == "PROXQP_SOLVED" else ""))
        raise SolverError(self.name, "no solution", level=level, status="; retry: ".join(statuses))
