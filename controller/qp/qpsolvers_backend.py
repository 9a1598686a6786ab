"""Any solver qpsolvers reports installed, as the backend ``"qpsolvers:<name>"``.

The standard-form QP (:mod:`controller.qp.base`) is mapped once per call to qpsolvers' form
and solved by ``qpsolvers.solve_problem``::

    minimise 1/2 x'Px + q'x   subject to   G x <= h,   A x = b,   lb <= x <= ub

* rows with ``lo == hi`` become ``A x = b``; the finite sides of the other rows become
  ``G x <= h`` (``C`` for an upper side, ``-C`` for a lower one); rows with no finite side
  are dropped;
* the simple bounds stay ``lb``/``ub`` when all finite, else their finite sides join ``G``.

Every answer is checked against the KKT conditions of the original problem with
:func:`~controller.qp.base.kkt_residuals` (the multipliers ``y``, ``z``, ``z_box`` mapped
back to one per row and bound): primal 1e-9 absolute, dual and gap 1e-9 relative (the
settings ``primal_tol``, ``dual_tol``, ``gap_tol``; the same as proxqp's). qpsolvers' own
``found`` flag is recorded in the status but never trusted alone; an answer without
multipliers cannot be checked and fails. A failed first attempt is solved again, cold, with
each of the solver's :data:`RETRIES` in turn; when no attempt passes,
:class:`~controller.errors.SolverError` lists every attempt's status
(``"<first>; retry: <second>"``): never an unverified "solved".

Settings that make each solver precise enough for that check are in :data:`PRECISE`
(measured on the cascade's level QPs, Hessians ``M'M + 1e-10 I`` with cond ~1e10):

* clarabel (interior point): ``tol_gap_abs``, ``tol_gap_rel``, ``tol_feas`` 1e-10
  (defaults 1e-8, which left duality gaps ~1e-8);
* piqp (proximal interior point): ``eps_abs`` 1e-10, ``eps_rel`` 0, ``eps_duality_gap_abs``
  1e-10, ``eps_duality_gap_rel`` 0, ``check_duality_gap`` on;
* highs (active set for QPs): ``qp_regularization_value`` 0 (its default 1e-7 is added to
  the Hessian: dual residuals ~1e-7, every answer failed the check), retried with 1e-10;
  ``primal_feasibility_tolerance`` and ``dual_feasibility_tolerance`` 1e-10 (defaults 1e-7);
  ``qp_iteration_limit`` 1000 (HiGHS 1.16 cycled forever on a slack QP of the cascade, and
  stops there with a wrong point the KKT check rejects: see :data:`controller.qp.EXTRA_SOLVERS`);
* daqp: ``eps_prox`` 1e-6 (as the native backend, for the nearly singular Hessians), retried
  with 0 (the proximal iterations stopped at dual residuals ~1e-8 on one bench QP) then 1e-2;
* osqp: ``eps_abs``, ``eps_rel`` 1e-9 with polishing (``polishing`` on, as the native one);
* proxqp: ``eps_abs`` 1e-9, ``eps_rel`` 0, ``check_duality_gap`` with 1e-9, at most 300 outer
  iterations (retry 200), as the native adapter (unbounded, one level QP ran over 15 min);
* quadprog: none (exact), but its Hessian must be definite: the smallest diagonal shift
  that makes it so is added (:func:`~controller.qp.base.definite`, 1e-12 of its scale), as in
  the native adapter; the KKT check still uses the original Hessian.

Any other keyword of the constructor is passed to the solver as one of its options (the
names are the solver's own, see qpsolvers' documentation). A solver not in :data:`PRECISE`
runs with its own defaults and the same check.

These backends build nothing per shape (qpsolvers' functions are stateless): ``_cache``
stays empty, and every solve is cold, so an answer depends on the problem only. The native
adapters (daqp, osqp, proxqp, quadprog) are faster: they keep solver objects per shape and
skip the qpsolvers layer (measured in docs/performance.md).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from controller.errors import SolverError, UnknownNameError
from controller.qp.base import QPBackend, QPResult, definite, kkt_residuals

#: prefix of the registry names of these backends
PREFIX = "qpsolvers:"

#: the KKT check's settings (not passed to the solver)
_CHECK = {"primal_tol": 1e-9, "dual_tol": 1e-9, "gap_tol": 1e-9}

#: solver options that make each solver precise enough for the KKT check (see the module doc)
PRECISE: dict[str, dict[str, Any]] = {
    "clarabel": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10},
    "piqp": {"eps_abs": 1e-10, "eps_rel": 0.0, "check_duality_gap": True,
             "eps_duality_gap_abs": 1e-10, "eps_duality_gap_rel": 0.0},
    "highs": {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10,
              "qp_regularization_value": 0.0, "qp_iteration_limit": 1000},
    "daqp": {"eps_prox": 1e-6},
    "osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9, "polishing": True, "max_iter": 200000},
    "proxqp": {"eps_abs": 1e-9, "eps_rel": 0.0, "check_duality_gap": True,
               "eps_duality_gap_abs": 1e-9, "eps_duality_gap_rel": 1e-9,
               # bounded as the native adapter's (controller/qp/proxqp.py; qpsolvers calls
               # proxsuite's solve(), which takes no max_iter_in): proxsuite's own 10,000
               # outer iterations ran one of the kernel test's level QPs for over 15 minutes
               "max_iter": 300},
}

#: options of the cold retries after an attempt fails the KKT check, per solver, in order
RETRIES: dict[str, tuple[dict[str, Any], ...]] = {
    "clarabel": ({"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12,
                  "max_iter": 400},),
    "piqp": ({"eps_abs": 1e-12, "eps_duality_gap_abs": 1e-12, "max_iter": 1000},),
    # eps_prox 1e-6 stops the proximal iterations with dual residuals up to ~1e-8 on cond
    # ~1e10 Hessians (1 level QP in 500 bench cycles failed the check; the same x as the
    # native daqp, which is not KKT-checked); without it DAQP solved that QP exactly
    "daqp": ({"eps_prox": 0.0}, {"eps_prox": 1e-2}),
    "highs": ({"qp_regularization_value": 1e-10},),
    "proxqp": ({"primal_infeasibility_solving": True, "max_iter": 200},),
}

#: solvers that need a positive-definite Hessian
_DEFINITE = frozenset({"quadprog"})


def available_solvers() -> list[str]:
    """The solvers qpsolvers reports installed (``qpsolvers.available_solvers``), sorted."""
    import qpsolvers

    return sorted(qpsolvers.available_solvers)


class QpsolversBackend(QPBackend):
    """One qpsolvers solver behind the standard form, every answer KKT-checked.

    Args:
        solver: the qpsolvers name (``"clarabel"``, ``"piqp"``, ...); may be omitted on a
            subclass that sets :attr:`solver` (what :func:`solver_class` returns).
        **settings: ``primal_tol``, ``dual_tol``, ``gap_tol`` (the KKT check's, absolute and
            relative, see :meth:`~controller.qp.base.KKTResiduals.passed`) and any option of
            the solver, overriding :data:`PRECISE`.

    Raises:
        UnknownNameError: ``solver`` is not installed (the installed ones listed).
    """

    package = "qpsolvers"
    #: the qpsolvers solver name (set per solver by :func:`solver_class`)
    solver: ClassVar[str] = ""

    def __init__(self, solver: str | None = None, **settings: Any) -> None:
        solver = solver or self.solver
        installed = available_solvers()
        if solver not in installed:

            raise UnknownNameError("qpsolvers solver (installed)", str(solver), installed)
        self.solver = solver
        self.name = PREFIX + solver
        self.defaults = {**_CHECK, **PRECISE.get(solver, {})}
        super().__init__()
        self.settings.update(settings)  # any solver option: the solver checks the names
        self._options = {k: v for k, v in self.settings.items() if k not in _CHECK}
        #: the options of the cold retries, in order (:data:`RETRIES` of the solver)
        self.retries: tuple[dict[str, Any], ...] = RETRIES.get(solver, ())
        import qpsolvers

        #: the solver takes sparse matrices only (qpsolvers converts and warns otherwise)
        self._sparse = solver not in qpsolvers.dense_solvers

    def _solve(self, key, H, f, C, lo, hi, lb, ub, level: Any) -> QPResult:
        from qpsolvers import Problem, solve_problem

        n, m, _has_bounds = key
        eq = lo == hi
        up = ~eq & (hi < np.inf)
        dn = ~eq & (lo > -np.inf)
        Gs, hs = [C[up], -C[dn]], [hi[up], -lo[dn]]
        box_rows = lb is not None and not (np.isfinite(lb).all() and np.isfinite(ub).all())
        if box_rows:  # infinite simple bounds: their finite sides as rows of G
            eye = np.eye(n)
            bu, bl = ub < np.inf, lb > -np.inf
            Gs += [eye[bu], -eye[bl]]
            hs += [ub[bu], -lb[bl]]
        G = np.vstack(Gs)
        h = np.concatenate(hs)
        n_eq = int(eq.sum())
        P = definite(H) if self.solver in _DEFINITE else H
        A = C[eq] if n_eq else None
        G = G if h.size else None
        if self._sparse:  # what qpsolvers would convert to, with a warning, on every call
            P = _csc(P)
            G = None if G is None else _csc(G)
            A = None if A is None else _csc(A)
        problem = Problem(P, f, G, h if h.size else None, A, lo[eq] if n_eq else None,
                          None if box_rows else lb, None if box_rows else ub)
        statuses: list[str] = []
        attempts = (self._options, *({**self._options, **r} for r in self.retries))
        for i, options in enumerate(attempts):
            try:
                sol = solve_problem(problem, self.solver, **options)
            except Exception as exc:  # noqa: BLE001 - any solver error is an attempt that failed
                statuses.append(f"error: {type(exc).__name__}: {exc}")
                continue
            status = "found" if sol.found else "not found"
            if sol.x is None or sol.z is None and h.size or sol.y is None and n_eq or (
                    sol.z_box is None and lb is not None and not box_rows):
                statuses.append(status + " (no solution or multipliers to check)")
                continue
            x = np.asarray(sol.x, dtype=float)
            z = self._multipliers(sol, m, n, eq, up, dn, lb, ub, box_rows, h.size)
            res = kkt_residuals(H, f, C, lo, hi, lb, ub, x, z)
            st = self.settings
            if res.passed(st["primal_tol"], st["dual_tol"], st["gap_tol"]):
                if i or not sol.found:
                    status += f" (KKT-verified{f', retry {i}' if i else ''})"
                return QPResult(x=x, status=status, iterations=_iterations(sol))
            statuses.append(status + " (KKT check failed)")
        raise SolverError(self.name, "no solution", level=level, status="; retry: ".join(statuses))

    @staticmethod
    def _multipliers(sol: Any, m: int, n: int, eq, up, dn, lb, ub, box_rows: bool,
                     n_g: int) -> np.ndarray:
        """The multipliers of ``sol`` as kkt_residuals wants them: rows (m,), then box (n,)."""
        z = np.zeros(m + (n if lb is not None else 0))
        if eq.any():
            z[:m][eq] = sol.y
        if n_g:
            zg = np.asarray(sol.z, dtype=float)
            k_up, k_dn = int(up.sum()), int(dn.sum())
            z[:m][up] += zg[:k_up]
            z[:m][dn] -= zg[k_up:k_up + k_dn]
            if box_rows:
                bu, bl = ub < np.inf, lb > -np.inf
                k_bu = int(bu.sum())
                z[m:][bu] += zg[k_up + k_dn:k_up + k_dn + k_bu]
                z[m:][bl] -= zg[k_up + k_dn + k_bu:]
        if lb is not None and not box_rows:
            z[m:] = sol.z_box
        return z


def _iterations(sol: Any) -> int | None:
    """The iteration count a solver leaves in ``sol.extras`` under a common key, or None."""
    extras = sol.extras if isinstance(sol.extras, dict) else {}
    for key in ("iter", "iterations", "iters", "qp_iteration_count"):
        value = extras.get(key)
        if isinstance(value, (int, np.integer)):
            return int(value)
    return None


def _csc(M: np.ndarray) -> Any:
    """``M`` as a scipy CSC matrix."""
    import scipy.sparse as sp

    return sp.csc_matrix(M)


_CLASSES: dict[str, type[QpsolversBackend]] = {}


def solver_class(solver: str) -> type[QpsolversBackend]:
    """The :class:`QpsolversBackend` subclass for ``solver`` (built once, then cached).

    Its constructor takes settings only, like the native backends' classes.

    Args:
        solver: the qpsolvers name, without the ``"qpsolvers:"`` prefix.
    """
    cls = _CLASSES.get(solver)
    if cls is None:
        cls = _CLASSES[solver] = type(f"Qpsolvers_{solver}", (QpsolversBackend,),
                                      {"solver": solver, "name": PREFIX + solver,
                                       "__doc__": f"qpsolvers' {solver} (see QpsolversBackend)."})
    return cls
