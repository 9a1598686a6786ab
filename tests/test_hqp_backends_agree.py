"""hqp gives the same answers on every backend: seed Ex. 3 with scaling, scaling-mode
problems that once failed on osqp, and the exact (HiGHS) fallback of the scale step."""

import numpy as np
import pytest
import scipy.optimize

from controller import Box, Level
from controller.compare.random_suite import lp_optimal_scale
from controller.errors import SolverError
from controller.methods.hqp import hqp
from controller.problem import OK, PARTIAL, SCALED, SOLVER_FAILED
from controller.qp import backend_class, verified_backends
from controller.qp.base import QPBackend

BACKENDS = verified_backends()  # the native ones and the qpsolvers ones of the extra

# Seed exam, Exercise 3 (as in tests/test_hqp.py)
EX3_J = np.array([[0.0, 0.0, 0.0, 0.0], [2.0, 1.5, 1.0, 0.5]])
EX3_V = np.array([0.0, 10.0])
EX3_BOX = Box.symmetric([4.0, 2.0, 1.0, 1.0])
EX3_QDOT = np.array([2.8235, 2.0, 1.0, 0.7059])


@pytest.mark.parametrize("backend", BACKENDS)
def test_seed_ex3_with_scaling_does_not_scale_a_feasible_task_on_every_backend(backend):
    sol = hqp([Level(EX3_J, EX3_V)], EX3_BOX, scaling=True, backend=backend_class(backend)())
    assert sol.scales == [1.0] and sol.status == OK
    np.testing.assert_allclose(sol.qdot, EX3_QDOT, atol=1e-4)


@pytest.mark.parametrize("backend", BACKENDS)
def test_seed_ex3_doubled_velocity_is_scaled_keeping_direction_on_every_backend(backend):
    # max s with J qdot = s (0, 20) in the box: J (4, 2, 1, 1) = 12.5, so s = 0.625
    sol = hqp([Level(EX3_J, 2 * EX3_V)], EX3_BOX, scaling=True, backend=backend_class(backend)())
    assert sol.status == SCALED and sol.scales[0] == pytest.approx(0.625, abs=1e-6)
    np.testing.assert_allclose(EX3_J @ sol.qdot, sol.scales[0] * 2 * EX3_V, atol=1e-6)
    np.testing.assert_allclose(sol.qdot, [4.0, 2.0, 1.0, 1.0], atol=1e-6)


def lp_scale(J, v, box):
    """max s s.t. J qdot = s v, box, 0 <= s <= 1 (HiGHS, through the comparison suite's LP,
    the oracle the Batch comparison uses)."""
    s, _ = lp_optimal_scale(J, v, box)
    assert not np.isnan(s)
    return s


def task_and_posture(seed):
    """A 1-7 row task on 7 joints, a posture level, a random box around 0."""
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 8))
    J = rng.standard_normal((m, 7))
    v = rng.standard_normal(m) * rng.uniform(0.1, 20.0)
    box = Box(-rng.uniform(0.1, 1.5, 7), rng.uniform(0.1, 1.5, 7))
    return J, v, box, Level(np.eye(7), rng.standard_normal(7))


#: before the osqp retry and the HiGHS fallback, a fresh osqp failed on these: the scale QP
#: hit the iteration limit (0, 73: scale fallback, status infeasible) or the posture QP on the
#: thin set the scale leaves did (35: iteration limit, 25: solved inaccurate: solver_failed);
#: 4294967295 is the hypothesis seed that failed in a warm-started sequence
ONCE_FAILED = [0, 25, 35, 73, 4294967295]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("seed", ONCE_FAILED)
def test_scaled_task_with_posture_reaches_the_lp_scale_on_every_backend(backend, seed):
    J, v, box, posture = task_and_posture(seed)
    sol = hqp([Level(J, v), posture], box, scaling=[True, False], backend=backend_class(backend)())
    assert sol.status in (OK, SCALED, PARTIAL), (sol.status, sol.info)
    assert "scale_fallback" not in sol.info
    assert sol.scales[0] == pytest.approx(lp_scale(J, v, box), abs=1e-6)
    ref = hqp([Level(J, v), posture], box, scaling=[True, False], backend="daqp")
    np.testing.assert_allclose(sol.qdot, ref.qdot, atol=1e-5)
    assert box.contains(sol.qdot, tol=0.0)


#: residual failures (fresh instances, measured 2026-12 on 2001 random problems: osqp 2,
#: proxqp 7): the posture QP on the (near) single point the scale leaves; osqp: an
#: ill-conditioned degenerate vertex (smallest singular value of the active rows 2e-5, more
#: active rows than variables) at the iteration limit, also after its retry; proxqp: no
#: attempt passes its KKT check there (x within 3e-9 of daqp's vertex for seed 84, but a
#: duality gap of 8.4e-9 against the 6.5e-9 its tolerances allow)
RESIDUAL = [("osqp", 284), ("proxqp", 84)]


@pytest.mark.parametrize(("backend", "seed"), [p for p in RESIDUAL if p[0] in BACKENDS])
def test_a_residual_failure_is_reported_never_a_wrong_scale(backend, seed):
    J, v, box, posture = task_and_posture(seed)
    sol = hqp([Level(J, v), posture], box, scaling=[True, False], backend=backend_class(backend)())
    if sol.status == SOLVER_FAILED:  # what happens today
        assert sol.info["failed_level"] == 1 and sol.info["solver_status"]
        assert sol.scales == [1.0, 1.0] and "slacks" not in sol.info
    else:  # once the backend copes
        assert sol.scales[0] == pytest.approx(lp_scale(J, v, box), abs=1e-4)
        assert sol.status in (OK, SCALED, PARTIAL)


class ScaleRefused(QPBackend):
    """daqp, except that it fails on every scale QP (as osqp did now and then)."""

    name = "scale_refused"
    package = "daqp"

    def __init__(self):
        super().__init__()
        self.inner = backend_class("daqp")()

    def _solve(self, key, H, f, C, lo, hi, lb, ub, level):
        if isinstance(level, tuple) and level[0] == "scale":
            raise SolverError(self.name, "refused", level=level, status="maximum iterations reached")
        return self.inner._solve(key, H, f, C, lo, hi, lb, ub, level)


@pytest.mark.parametrize("seed", [0, 35, 4294967295])
def test_a_failed_scale_qp_is_solved_as_an_lp_and_recorded(seed):
    J, v, box, posture = task_and_posture(seed)
    sol = hqp([Level(J, v), posture], box, scaling=[True, False], backend=ScaleRefused())
    s_lp = lp_scale(J, v, box)
    assert s_lp < 1.0  # the scale step runs
    assert ("highs", ("scale", 0)) in sol.info["qp_levels"]
    assert sol.scales[0] == pytest.approx(s_lp, abs=1e-8) and sol.status == SCALED
    ref = hqp([Level(J, v), posture], box, scaling=[True, False], backend="daqp")
    assert ("highs", ("scale", 0)) not in ref.info["qp_levels"]
    np.testing.assert_allclose(sol.qdot, ref.qdot, atol=1e-6)
    assert box.contains(sol.qdot, tol=0.0)


def infeasible_scale():
    """x1 + x2 + x3 = 2.8 in |x| <= 1 forces x1 >= 0.8, so x1 = -s (s in [0, 1]) is impossible."""
    return [Level(np.ones((1, 3)), [2.8]), Level(np.array([[1.0, 0.0, 0.0]]), [-1.0])], Box.symmetric(np.ones(3))


@pytest.mark.parametrize("backend", [*BACKENDS, "scale_refused"])
def test_an_infeasible_scale_problem_stays_infeasible_on_every_backend(backend):
    levels, box = infeasible_scale()
    be = ScaleRefused() if backend == "scale_refused" else backend_class(backend)()
    sol = hqp(levels, box, scaling=True, backend=be)
    # the level keeps its least-squares point at scale 1 and is reported unmet
    assert sol.info["scale_fallback"] == [1] and sol.scales == [1.0, 1.0]
    assert sol.status == PARTIAL and sol.info["unmet_levels"] == [1]
    assert sol.qdot[0] == pytest.approx(0.8, abs=1e-6)


def test_the_scale_step_reports_solver_failed_when_highs_fails_too(monkeypatch):
    def broken(*args, **kwargs):
        return scipy.optimize.OptimizeResult(status=4, x=None, nit=0, message="numerical difficulties")

    monkeypatch.setattr(scipy.optimize, "linprog", broken)
    J, v, box, posture = task_and_posture(0)
    sol = hqp([Level(J, v), posture], box, scaling=[True, False], backend=ScaleRefused())
    assert sol.status == SOLVER_FAILED and sol.info["failed_level"] == ("scale", 0)
    assert sol.info["solver_status"] == "maximum iterations reached"


def test_without_scaling_no_scale_step_runs():
    levels, box = infeasible_scale()
    sol = hqp(levels, box, backend=ScaleRefused())  # would fail any scale QP
    assert sol.status == PARTIAL and sol.scales == [1.0, 1.0] and "scale_fallback" not in sol.info
    assert not any(isinstance(lev, tuple) for lev in sol.info["qp_levels"])
    assert sol.qdot[0] == pytest.approx(0.8, abs=1e-6)
