"""QP backends: the registry, agreement with an exact active-set oracle, reuse, failures."""

import itertools
from typing import ClassVar

import numpy as np
import pytest

from controller.errors import InputError, SolverError, UnknownNameError
from controller.qp import (
    BACKENDS,
    DEFAULT_BACKEND,
    QPBackend,
    backend_class,
    get_backend,
    installed_backends,
    native_backends,
    qpsolvers_backends,
)
from controller.qp.base import definite, kkt_residuals

INSTALLED = installed_backends()


def oracle(H, f, C, lo, hi):
    """Exact minimiser of a strictly convex QP by enumerating active sets (tiny problems).

    The minimiser lies on some face; on that face's affine hull the unconstrained minimiser
    is the minimiser itself, so the best feasible face minimiser is the optimum.
    """
    n, m = H.shape[0], C.shape[0]
    best, best_val = None, np.inf
    for sides in itertools.product((0, 1, 2), repeat=m):  # 0 free, 1 at lo, 2 at hi
        rows = [i for i in range(m) if sides[i]]
        if any(not np.isfinite(lo[i] if sides[i] == 1 else hi[i]) for i in rows):
            continue
        E = C[rows]
        e = np.array([lo[i] if sides[i] == 1 else hi[i] for i in rows])
        K = np.block([[H, E.T], [E, np.zeros((len(rows), len(rows)))]])
        sol, *_ = np.linalg.lstsq(K, np.concatenate((-f, e)), rcond=None)
        x = sol[:n]
        if not np.allclose(E @ x, e, atol=1e-9):
            continue
        y = C @ x
        if np.all(y >= lo - 1e-9) and np.all(y <= hi + 1e-9):
            val = 0.5 * x @ H @ x + f @ x
            if val < best_val - 1e-12:
                best, best_val = x, val
    return best


def random_qp(rng, n=3, m=2, *, bounds=True):
    R = rng.standard_normal((n, n))
    H = R.T @ R + 0.1 * np.eye(n)
    f = 3.0 * rng.standard_normal(n)
    C = rng.standard_normal((m, n))
    lo = -rng.uniform(0.2, 1.0, m)
    hi = rng.uniform(0.2, 1.0, m)
    lo[rng.random(m) < 0.3] = -np.inf
    if m:
        hi[0] = np.inf if rng.random() < 0.3 else hi[0]
    lb = -rng.uniform(0.3, 1.0, n) if bounds else None
    ub = rng.uniform(0.3, 1.0, n) if bounds else None
    return H, f, C, lo, hi, lb, ub


def stacked(C, lo, hi, lb, ub):
    if lb is None:
        return C, lo, hi
    n = C.shape[1]
    return np.vstack((C, np.eye(n))), np.concatenate((lo, lb)), np.concatenate((hi, ub))


def test_all_four_backends_are_registered_and_the_declared_ones_installed():
    assert set(BACKENDS) == {"proxqp", "osqp", "daqp", "quadprog"}
    native = native_backends()
    assert native == [b for b in BACKENDS if b in INSTALLED]
    # then one qpsolvers backend per solver qpsolvers reports installed, sorted
    import qpsolvers

    assert INSTALLED == native + qpsolvers_backends()
    assert qpsolvers_backends() == [f"qpsolvers:{s}" for s in sorted(qpsolvers.available_solvers)]
    # daqp, proxqp (proxsuite) and osqp are dependencies of the package; quadprog is optional
    assert {"daqp", "proxqp", "osqp"} <= set(INSTALLED) and DEFAULT_BACKEND in INSTALLED


def test_unknown_backend_lists_the_installed_ones():
    with pytest.raises(UnknownNameError) as err:
        get_backend("mosek")
    assert err.value.known == sorted(INSTALLED)
    assert "mosek" in str(err.value) and all(b in str(err.value) for b in INSTALLED)
    with pytest.raises(UnknownNameError):
        backend_class("cplex")


def test_unknown_setting_is_refused_with_the_known_ones():
    with pytest.raises(UnknownNameError) as err:
        get_backend("daqp", primal_tolerance=1e-9)
    assert "primal_tol" in err.value.known


def test_get_backend_is_a_singleton_per_name_and_settings_make_a_private_one():
    assert get_backend("daqp") is get_backend("daqp") is get_backend(None) or DEFAULT_BACKEND != "daqp"
    private = get_backend("daqp", iter_limit=50)
    assert private is not get_backend("daqp") and private.settings["iter_limit"] == 50
    assert isinstance(private, QPBackend) and private.name == "daqp"


@pytest.mark.parametrize("backend", INSTALLED)
@pytest.mark.parametrize("bounds", [True, False])
def test_backend_matches_the_active_set_oracle(backend, bounds):
    be = get_backend(backend)
    rng = np.random.default_rng(7 if bounds else 8)
    worst = 0.0
    for _ in range(12):
        H, f, C, lo, hi, lb, ub = random_qp(rng, bounds=bounds)
        ref = oracle(H, f, *stacked(C, lo, hi, lb, ub))
        res = be.solve(H, f, C, lo, hi, lb, ub, level="t")
        worst = max(worst, float(np.max(np.abs(res.x - ref))))
        Ca, la, ha = stacked(C, lo, hi, lb, ub)
        assert np.all(Ca @ res.x >= la - 1e-8) and np.all(Ca @ res.x <= ha + 1e-8)
    assert worst < 1e-6, f"{backend}: max deviation {worst:.2e} from the oracle"


@pytest.mark.parametrize("backend", INSTALLED)
def test_equal_sides_and_infinite_sides_and_no_constraints(backend):
    be = get_backend(backend)
    H = np.diag([1.0, 2.0, 3.0])
    f = np.array([-1.0, -4.0, 3.0])
    # row 0 is an equality (lo == hi), row 1 one-sided
    C = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    lo = np.array([0.5, -np.inf])
    hi = np.array([0.5, -2.0])
    res = be.solve(H, f, C, lo, hi, level=0)
    ref = oracle(H, f, C, lo, hi)
    np.testing.assert_allclose(res.x, ref, atol=1e-6)
    free = be.solve(H, f)
    np.testing.assert_allclose(free.x, -f / np.diag(H), atol=1e-7)


@pytest.mark.parametrize("backend", INSTALLED)
def test_solver_objects_are_built_once_per_shape_and_reused(backend):
    be = backend_class(backend)()  # private instance: an empty cache
    rng = np.random.default_rng(3)
    for _ in range(4):
        be.solve(*random_qp(rng, n=3, m=2))
    if backend != "quadprog" and not backend.startswith("qpsolvers:"):  # stateless ones
        assert len(be._cache) == 1
        be.solve(*random_qp(rng, n=4, m=1))
        assert len(be._cache) == 2
    be.reset()
    assert len(be._cache) == 0


@pytest.mark.parametrize("backend", INSTALLED)
def test_infeasible_problem_raises_solver_error_with_backend_level_status(backend):
    be = get_backend(backend)
    H, f = np.eye(2), np.zeros(2)
    C = np.array([[1.0, 1.0]])
    with pytest.raises(SolverError) as err:  # x1 + x2 >= 3 with |x| <= 1
        be.solve(H, f, C, np.array([3.0]), np.array([np.inf]), -np.ones(2), np.ones(2), level=2)
    assert err.value.backend == backend and err.value.level == 2 and err.value.status
    # the backend still works afterwards (a failure must not poison the warm start)
    ok = be.solve(H, f, C, np.array([0.5]), np.array([np.inf]), -np.ones(2), np.ones(2))
    np.testing.assert_allclose(ok.x, [0.25, 0.25], atol=1e-6)


def test_shape_errors_are_input_errors():
    be = get_backend(DEFAULT_BACKEND)
    with pytest.raises(InputError):
        be.solve(np.eye(3), np.zeros(2))
    with pytest.raises(InputError):
        be.solve(np.eye(2), np.zeros(2), lb=np.zeros(3), ub=np.ones(3))


def test_definite_shift_is_minimal_and_only_when_needed():
    H = np.diag([1.0, 0.0])
    Hd = definite(H, floor=1e-12)
    assert np.linalg.eigvalsh(Hd).min() > 0 and np.abs(Hd - H).max() <= 1e-8
    np.testing.assert_array_equal(definite(np.eye(2)), np.eye(2))


# --- osqp: one cold retry with other settings after an iteration limit -------------------
@pytest.mark.skipif("osqp" not in INSTALLED, reason="osqp not installed")
def test_osqp_retries_a_solve_stopped_by_the_iteration_limit_and_says_so():
    from controller.qp.osqp import OsqpBackend

    class Patient(OsqpBackend):  # the retry may iterate; the first attempt may not
        retry_settings: ClassVar = {**OsqpBackend.retry_settings, "max_iter": 200000}

    rng = np.random.default_rng(3)
    H, f, C, lo, hi, lb, ub = random_qp(rng, n=3, m=2)
    be = Patient(max_iter=1)
    res = be.solve(H, f, C, lo, hi, lb, ub)
    assert res.status == "solved (retry)" and res.iterations > 1
    Cs, los, his = stacked(C, lo, hi, lb, ub)
    np.testing.assert_allclose(res.x, oracle(H, f, Cs, los, his), atol=1e-5)
    assert len(be._cache) == 0  # the retry's settings are not kept for the next solve
    assert be.solve(H, f, C, lo, hi, lb, ub).status == "solved (retry)"


@pytest.mark.skipif("osqp" not in INSTALLED, reason="osqp not installed")
def test_osqp_reports_both_statuses_when_the_retry_fails_too_or_is_off():
    from controller.qp.osqp import OsqpBackend

    class NoRetry(OsqpBackend):
        retry_settings = None

    rng = np.random.default_rng(3)
    qp = random_qp(rng, n=3, m=2)
    with pytest.raises(SolverError) as err:
        OsqpBackend(max_iter=1).solve(*qp, level=4)
    assert err.value.status == "maximum iterations reached; retry: maximum iterations reached"
    assert err.value.level == 4
    with pytest.raises(SolverError) as err:
        NoRetry(max_iter=1).solve(*qp)
    assert err.value.status == "maximum iterations reached"


# --- the KKT check (controller.qp.base.kkt_residuals) -------------------------------------
def projection_qp():
    """min 1/2 ||x - (1, 1, 0)||^2 s.t. x1 + x2 <= 1, |x| <= 1: x* = (.5, .5, 0), z = .5."""
    H, f = np.eye(3), -np.array([1.0, 1.0, 0.0])
    C = np.array([[1.0, 1.0, 0.0]])
    return H, f, C, np.array([-np.inf]), np.array([1.0]), -np.ones(3), np.ones(3)


def test_kkt_residuals_vanish_at_the_optimum_and_see_each_kind_of_error():
    qp = projection_qp()
    x, z = np.array([0.5, 0.5, 0.0]), np.array([0.5, 0.0, 0.0, 0.0])  # row, then box
    at_opt = kkt_residuals(*qp, x, z)
    assert at_opt.primal == 0.0 and at_opt.dual == 0.0 and at_opt.gap == 0.0
    assert at_opt.z_norm == 0.5 and at_opt.passed(1e-12, 1e-12, 1e-12)
    # infeasible point: the primal residual is the row's violation
    assert kkt_residuals(*qp, np.array([0.6, 0.5, 0.0]), z).primal == pytest.approx(0.1)
    # a multiplier pushing on the infinite lower side is not dual feasible: dropped
    wrong_sign = kkt_residuals(*qp, x, -z)
    assert wrong_sign.dual == pytest.approx(0.5) and wrong_sign.z_norm == 0.0
    # feasible, stationary for its multiplier, but not optimal: only the gap sees it
    inside = kkt_residuals(*qp, np.array([0.4, 0.4, 0.0]), np.array([0.6, 0.0, 0.0, 0.0]))
    assert inside.primal == 0.0 and inside.dual == pytest.approx(0.0, abs=1e-15)
    assert inside.gap == pytest.approx(0.12) and not inside.passed(1e-9, 1e-9, 1e-9)
    # the gap allowance grows with ||z||_1 times the primal tolerance (complementarity)
    assert inside.passed(0.2, 1e-9, 1e-9) and not inside.passed(0.19, 1e-9, 1e-9)


# --- proxqp: cold solves, every answer KKT-checked, cold retries ------------------------
needs_proxqp = pytest.mark.skipif("proxqp" not in INSTALLED, reason="proxsuite not installed")


@needs_proxqp
def test_proxqp_never_returns_a_solved_answer_that_fails_the_kkt_check():
    from controller.qp.proxqp import ProxqpBackend

    rng = np.random.default_rng(3)
    qp = random_qp(rng, n=3, m=2)
    sloppy = ProxqpBackend(eps_abs=1e-3, check_duality_gap=False)  # stops far too early
    with pytest.raises(SolverError) as err:
        sloppy.solve(*qp, level=1)
    assert err.value.status == "; retry: ".join(["PROXQP_SOLVED (KKT check failed)"] * 3)

    class Careful(ProxqpBackend):  # the same, but its retry iterates to 1e-9
        retries: ClassVar = ({"eps_abs": 1e-9, "check_duality_gap": True},)

    res = Careful(eps_abs=1e-3, check_duality_gap=False).solve(*qp)
    assert res.status == "PROXQP_SOLVED (KKT-verified, retry 1)"
    np.testing.assert_allclose(res.x, oracle(qp[0], qp[1], *stacked(*qp[2:])), atol=1e-8)


@needs_proxqp
def test_proxqp_retries_cold_after_a_failed_attempt_and_says_so():
    from controller.qp.proxqp import ProxqpBackend

    rng = np.random.default_rng(3)
    qp = random_qp(rng, n=3, m=2)
    be = ProxqpBackend(max_iter=1)  # the first attempt stops at its iteration limit
    res = be.solve(*qp)
    assert res.status.endswith("(KKT-verified, retry 1)") and res.iterations > 1
    np.testing.assert_allclose(res.x, oracle(qp[0], qp[1], *stacked(*qp[2:])), atol=1e-8)
    H, f = np.eye(2), np.zeros(2)
    with pytest.raises(SolverError) as err:  # x1 + x2 >= 3 in |x| <= 1: every attempt fails
        be.solve(H, f, np.array([[1.0, 1.0]]), np.array([3.0]), np.array([np.inf]),
                 -np.ones(2), np.ones(2), level=("slack", 0))
    assert err.value.status.count("; retry: ") == 2 and err.value.level == ("slack", 0)


@needs_proxqp
def test_proxqp_answers_do_not_depend_on_what_was_solved_before():
    from controller.qp.proxqp import ProxqpBackend

    rng = np.random.default_rng(5)
    used = ProxqpBackend()
    for _ in range(20):
        first, second = random_qp(rng, n=4, m=3), random_qp(rng, n=4, m=3)
        used.solve(*first)
        after = used.solve(*second)  # same shape: the cached object, updated
        fresh = ProxqpBackend().solve(*second)
        assert after.iterations == fresh.iterations
        np.testing.assert_array_equal(after.x, fresh.x)
    assert len(used._cache) == 1


# --- the qpsolvers backends: by name, KKT-checked, attempts listed ----------------------
QPSOLVERS = qpsolvers_backends()
needs_clarabel = pytest.mark.skipif("qpsolvers:clarabel" not in QPSOLVERS,
                                    reason="clarabel not installed (the solvers extra)")


@pytest.mark.parametrize("name", ["qpsolvers:mosek", "qpsolvers:", "qpsolvers:nope", "clarabel"])
def test_an_unknown_or_uninstalled_qpsolvers_name_lists_the_installed_ones(name):
    with pytest.raises(UnknownNameError) as err:
        get_backend(name)
    assert err.value.known == sorted(INSTALLED) and name in str(err.value)
    assert all(b in str(err.value) for b in QPSOLVERS)


def test_the_qpsolvers_class_refuses_an_uninstalled_solver_with_the_installed_ones():
    from controller.qp.qpsolvers_backend import QpsolversBackend, available_solvers

    with pytest.raises(UnknownNameError) as err:
        QpsolversBackend("mosek")
    assert err.value.known == available_solvers() and "mosek" in str(err.value)


@pytest.mark.parametrize("backend", QPSOLVERS)
def test_a_qpsolvers_backend_is_a_singleton_with_its_name_and_precise_settings(backend):
    from controller.qp.qpsolvers_backend import PRECISE, QpsolversBackend

    be = get_backend(backend)
    assert be is get_backend(backend) and isinstance(be, QpsolversBackend)
    solver = backend.split(":", 1)[1]
    assert be.name == backend and be.solver == solver and type(be) is backend_class(backend)
    assert PRECISE.get(solver, {}).items() <= be.settings.items()
    assert be.settings["primal_tol"] == be.settings["dual_tol"] == be.settings["gap_tol"] == 1e-9


@needs_clarabel
def test_a_qpsolvers_answer_that_fails_the_kkt_check_is_retried_and_said_so():
    rng = np.random.default_rng(3)
    qp = random_qp(rng, n=3, m=2)
    # tolerances 1e-3 stop clarabel early: the KKT check (1e-9) refuses it, the retry passes
    sloppy = get_backend("qpsolvers:clarabel", tol_gap_abs=1e-3, tol_gap_rel=1e-3, tol_feas=1e-3)
    res = sloppy.solve(*qp)
    assert res.status == "found (KKT-verified, retry 1)"
    np.testing.assert_allclose(res.x, oracle(qp[0], qp[1], *stacked(*qp[2:])), atol=1e-8)
    sloppy.retries = ()  # without the retry: a SolverError, never the unverified answer
    with pytest.raises(SolverError) as err:
        sloppy.solve(*qp, level=3)
    assert err.value.status == "found (KKT check failed)" and err.value.level == 3
    sloppy.retries = ({"max_iter": 1},) * 2  # every attempt listed
    with pytest.raises(SolverError) as err:
        sloppy.solve(*qp)
    assert err.value.status.count("; retry: ") == 2
    assert err.value.status.startswith("found (KKT check failed); retry: not found")


@needs_clarabel
def test_qpsolvers_multipliers_of_rows_and_bounds_with_infinite_sides_are_mapped_back():
    # an infinite simple bound moves the box into G; equality and one-sided rows
    be = get_backend("qpsolvers:clarabel")
    H, f = np.diag([1.0, 2.0, 3.0]), np.array([-1.0, -4.0, 3.0])
    C = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    lo, hi = np.array([0.5, -np.inf]), np.array([0.5, -2.0])
    lb, ub = np.array([-np.inf, -1.0, -5.0]), np.array([0.1, np.inf, 5.0])
    res = be.solve(H, f, C, lo, hi, lb, ub)
    ref = oracle(H, f, *stacked(C, lo, hi, lb, ub))
    np.testing.assert_allclose(res.x, ref, atol=1e-7)
    assert be._cache == {}  # stateless: every solve is cold


@pytest.mark.skipif("qpsolvers:highs" not in QPSOLVERS, reason="highspy not installed")
def test_highs_wrong_answer_on_a_slack_qp_of_the_cascade_is_refused():
    # hqp's slack QP of "x1 >= 3 in |x| <= 1" (then "x = (0, 1, 1)"): HiGHS 1.16 cycled on it
    # (with the iteration limit it stops at x2 = x3 = -1, not 0): a SolverError, not an answer
    H, f = np.diag([1e-4, 1e-4, 1e-4, 1.0]), np.array([-1e-4, 0.0, 0.0, 0.0])
    C, lo, hi = np.array([[1.0, 0.0, 0.0, -1.0]]), np.array([3.0]), np.array([np.inf])
    lb, ub = np.array([-1.0, -1.0, -1.0, -np.inf]), np.array([1.0, 1.0, 1.0, np.inf])
    try:
        res = get_backend("qpsolvers:highs").solve(H, f, C, lo, hi, lb, ub)
    except SolverError as err:  # what happens with HiGHS 1.16
        assert "KKT check failed" in err.status
    else:  # once HiGHS solves it
        np.testing.assert_allclose(res.x, [1.0, 0.0, 0.0, -2.0], atol=1e-7)


def test_register_backend_makes_a_class_available_by_name(monkeypatch):
    import controller.qp as registry
    from controller.qp import register_backend
    from controller.qp.quadprog import QuadprogBackend

    class Mine(QuadprogBackend):
        name = "mine"

    monkeypatch.setattr(registry, "BACKENDS", dict(BACKENDS))
    monkeypatch.setattr(registry, "_PACKAGES", dict(registry._PACKAGES))
    monkeypatch.setattr(registry, "_CLASSES", dict(registry._CLASSES))
    register_backend("mine", Mine)
    assert "mine" in registry.installed_backends() and backend_class("mine") is Mine
    register_backend("lazy", "controller.qp.quadprog:QuadprogBackend", package="quadprog")
    assert backend_class("lazy") is QuadprogBackend
    register_backend("absent", "controller.qp.quadprog:QuadprogBackend", package="no_such_pkg")
    assert "absent" not in registry.installed_backends()
    for bad in (("qpsolvers:x", Mine), ("x", "no_colon"), ("x", "a:B")):
        with pytest.raises(ValueError):
            register_backend(*bad)
