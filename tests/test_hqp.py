"""hqp: seed golden values, degenerate levels, options, statuses, and its QR helper."""

import numpy as np
import pytest

from controller import Box, InputError, Level, UnknownNameError
from controller.methods import get_method
from controller.methods.hqp import hqp
from controller.methods.hqp.rowspace import RowSpace
from controller.problem import INFEASIBLE, OK, PARTIAL, SCALED, SOLVER_FAILED
from controller.qp import get_backend, installed_backends, verified_backends

BACKENDS = verified_backends()  # the native ones and the qpsolvers ones of the extra

# Seed exam, Exercise 3: planar 4R at q = 0, l = 0.5 m, v = (0, 10) m/s, |qdot| <= (4, 2, 1, 1)
EX3_J = np.array([[0.0, 0.0, 0.0, 0.0], [2.0, 1.5, 1.0, 0.5]])
EX3_V = np.array([0.0, 10.0])
EX3_BOX = Box.symmetric([4.0, 2.0, 1.0, 1.0])
EX3_QDOT = np.array([2.8235, 2.0, 1.0, 0.7059])


@pytest.mark.parametrize("fast", [True, False])
@pytest.mark.parametrize("backend", BACKENDS)
def test_seed_ex3_min_norm_feasible_solution_every_backend(backend, fast):
    sol = hqp([Level(EX3_J, EX3_V, name="ee")], EX3_BOX, backend=backend, fast=fast)
    np.testing.assert_allclose(sol.qdot, EX3_QDOT, atol=1e-4)
    assert round(float(np.linalg.norm(sol.qdot)), 4) == 3.6702
    assert sol.status == OK and sol.scales == [1.0] and sol.residuals[0] < 1e-6
    assert sol.saturated == (1, 2) and sol.method == "hqp" and sol.info["backend"] == backend
    assert sol.info["box_violation_raw"] <= 1e-9 and EX3_BOX.contains(sol.qdot, tol=0.0)


def test_seed_ex3_with_scaling_does_not_scale_a_feasible_task():
    sol = hqp([Level(EX3_J, EX3_V)], EX3_BOX, scaling=True)
    assert sol.scales == [1.0] and sol.status == OK
    np.testing.assert_allclose(sol.qdot, EX3_QDOT, atol=1e-4)


def test_seed_ex3_doubled_velocity_is_scaled_keeping_direction():
    # max s with J qdot = s (0, 20) in the box: J (4, 2, 1, 1) = 12.5, so s = 0.625
    sol = hqp([Level(EX3_J, 2 * EX3_V)], EX3_BOX, scaling=True)
    assert sol.status == SCALED and sol.scales[0] == pytest.approx(0.625, abs=1e-9)
    np.testing.assert_allclose(EX3_J @ sol.qdot, 0.625 * 2 * EX3_V, atol=1e-8)
    np.testing.assert_allclose(sol.qdot, [4.0, 2.0, 1.0, 1.0], atol=1e-8)
    assert sol.residuals[0] == pytest.approx(7.5, abs=1e-8) and sol.info["slacks"][0] < 1e-8
    unscaled = hqp([Level(EX3_J, 2 * EX3_V)], EX3_BOX)
    assert unscaled.status == INFEASIBLE and unscaled.residuals[0] == pytest.approx(7.5, abs=1e-6)


def test_registry_finds_hqp():
    assert get_method("hqp") is hqp


# --- degenerate levels: none of them may be reported infeasible ---------------------------
BOX3 = Box.symmetric([1.0, 2.0, 3.0])
DEGENERATE = {
    # the box leaves a single point for level 1: x1 + x2 + x3 = 6 only at the vertex (1, 2, 3)
    "single_point_vertex": ([Level([[1.0, 1.0, 1.0]], [6.0]), Level([[0.0, 0.0, 1.0]], [3.0])],
                            [1.0, 2.0, 3.0]),
    # a level with a unique solution (square, full rank), then one fully determined by it
    "single_point_square": ([Level(np.eye(3), [0.5, -1.0, 2.0]), Level([[1.0, 1.0, 1.0]], [1.5])],
                            [0.5, -1.0, 2.0]),
    # rank-deficient rows (a zero row) and duplicated rows, consistent right-hand sides
    "rank_deficient_duplicated": ([Level([[1.0, 2.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 0.0]],
                                         [1.0, 1.0, 0.0]), Level([[0.0, 0.0, 1.0]], [2.5])],
                                  [0.2, 0.4, 2.5]),
    # level 2 is a combination of the rows of level 1, level 3 fixes the last freedom
    "determined_by_higher": ([Level([[1.0, 2.0, 0.0], [0.0, 1.0, 1.0]], [1.0, 0.5]),
                              Level([[1.0, 3.0, 1.0]], [1.5]), Level([[1.0, 0.0, 0.0]], [0.3])],
                             [0.3, 0.35, 0.15]),
    # an inequality level with lower == upper on one row, one-sided rows on the others
    "inequality_equal_sides": ([Level(np.eye(3), lower=[-np.inf, 0.5, -1.0], upper=[0.2, 0.5, np.inf]),
                                Level([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], [0.1, -0.5])],
                               [0.1, 0.5, -0.5]),
    # an equality level met only with bounds active, then a level in its thin freedom
    "thin_after_active_bounds": ([Level([[1.0, 1.0, 0.0]], [3.0]),
                                  Level([[0.0, 1.0, 1.0]], [2.0 + 0.25])],
                                 [1.0, 2.0, 0.25]),
}


@pytest.mark.parametrize("fast", [True, False])
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("case", sorted(DEGENERATE))
def test_degenerate_levels_are_not_reported_infeasible(case, backend, fast):
    levels, expected = DEGENERATE[case]
    sol = hqp(levels, BOX3, backend=backend, fast=fast)
    assert sol.status == OK, (sol.status, sol.residuals, sol.info)
    np.testing.assert_allclose(sol.qdot, expected, atol=1e-6)
    assert max(sol.residuals) < 1e-6 and BOX3.contains(sol.qdot, tol=0.0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_lower_level_conflict_is_partial_with_its_residual_and_higher_level_kept(backend):
    # level 1 pins x at the vertex (1, 1); level 2 (x1 - x2 = 0.5) cannot move it
    box = Box.symmetric([1.0, 1.0])
    sol = hqp([Level([[1.0, 1.0]], [2.0]), Level([[1.0, -1.0]], [0.5])], box, backend=backend)
    np.testing.assert_allclose(sol.qdot, [1.0, 1.0], atol=1e-7)
    assert sol.status == PARTIAL and sol.info["unmet_levels"] == [1]
    assert sol.residuals[0] < 1e-7 and sol.residuals[1] == pytest.approx(0.5, abs=1e-6)


@pytest.mark.parametrize("backend", BACKENDS)
def test_violated_inequality_keeps_its_optimal_slack_for_lower_levels(backend):
    # x1 >= 3 is out of reach (x1 <= 1): slack 2 at x1 = 1; level 2 asks x1 = 0 in vain
    lev1 = Level([[1.0, 0.0, 0.0]], lower=[3.0])
    lev2 = Level(np.eye(3), [0.0, 1.0, 1.0])
    sol = hqp([lev1, lev2], BOX3, backend=backend)
    np.testing.assert_allclose(sol.qdot, [1.0, 1.0, 1.0], atol=1e-6)
    assert sol.residuals == pytest.approx([2.0, 1.0], abs=1e-6)


@pytest.mark.parametrize("backend", BACKENDS)
def test_met_inequality_constrains_lower_levels(backend):
    # x1 + x2 <= 0.5 is met at the start; level 2 wants (1, 1, 0): the best is on the plane
    lev1 = Level([[1.0, 1.0, 0.0]], upper=[0.5])
    lev2 = Level(np.eye(3), [1.0, 1.0, 0.0])
    sol = hqp([lev1, lev2], BOX3, backend=backend)
    np.testing.assert_allclose(sol.qdot, [0.25, 0.25, 0.0], atol=1e-6)
    assert sol.residuals[0] < 1e-8


def test_gradient_gives_the_closest_qdot_to_step_times_gradient_in_the_null_space():
    J = np.array([[1.0, 1.0, 0.0]])
    g = np.array([0.3, -0.1, 0.4])
    box = Box.symmetric([5.0, 5.0, 5.0])
    sol = hqp([Level(J, [1.0])], box, gradient=g, step=2.0)
    Jp = np.linalg.pinv(J)
    N = np.eye(3) - Jp @ J
    expected = Jp @ [1.0] + N @ (2.0 * g)
    np.testing.assert_allclose(sol.qdot, expected, atol=1e-10)
    plain = hqp([Level(J, [1.0])], box)
    np.testing.assert_allclose(plain.qdot, Jp @ [1.0], atol=1e-12)


def test_no_levels_is_the_min_norm_point_of_the_box():
    box = Box([0.5, -2.0], [1.0, 2.0])
    sol = hqp([], box)
    np.testing.assert_allclose(sol.qdot, [0.5, 0.0], atol=1e-9)
    assert sol.status == OK
    assert sol.scales == [] and sol.residuals == [] and sol.saturated == (0,)


def test_solution_fields_agree_with_the_contract_helpers():
    rng = np.random.default_rng(0)
    levels = [Level(rng.standard_normal((2, 5)), rng.standard_normal(2) * 3),
              Level(rng.standard_normal((2, 5)), lower=[-0.1, -np.inf], upper=[0.1, 0.2])]
    box = Box.symmetric(np.full(5, 0.8))
    sol = hqp(levels, box)
    assert sol.residuals == pytest.approx([lev.violation(sol.qdot) for lev in levels], abs=1e-12)
    assert sol.saturated == box.saturated(sol.qdot)
    assert {"backend", "slacks", "qp_levels", "iterations", "box_violation_raw"} <= set(sol.info)
    assert sol.solve_time > 0.0 and sol.as_dict()["method"] == "hqp"


def test_unknown_backend_lists_the_installed_ones():
    with pytest.raises(UnknownNameError) as err:
        hqp([Level(EX3_J, EX3_V)], EX3_BOX, backend="gurobi")
    assert err.value.known == sorted(installed_backends())


def test_unknown_option_is_refused_with_the_known_ones():
    with pytest.raises(UnknownNameError) as err:
        hqp([Level(EX3_J, EX3_V)], EX3_BOX, stpe=1.0)
    assert "step" in err.value.known and "stpe" in str(err.value)


@pytest.mark.parametrize("kwargs", [{"scaling": [True, False]}, {"scaling": ["yes"]},
                                    {"regularization": -1.0}, {"tol": float("nan")},
                                    {"step": float("inf")}])
def test_bad_options_are_input_errors(kwargs):
    with pytest.raises(InputError):
        hqp([Level(EX3_J, EX3_V)], EX3_BOX, **kwargs)


def test_scaling_an_inequality_level_is_refused_but_true_skips_it():
    levels = [Level([[1.0, 0.0]], upper=[0.5]), Level([[0.0, 1.0]], [9.0])]
    box = Box.symmetric([1.0, 1.0])
    with pytest.raises(InputError, match="inequality"):
        hqp(levels, box, scaling=[True, False])
    sol = hqp(levels, box, scaling=True)
    assert sol.scales == pytest.approx([1.0, 1.0 / 9.0]) and sol.status == PARTIAL


def test_shape_mismatch_is_an_input_error():
    with pytest.raises(InputError):
        hqp([Level(np.eye(3), np.zeros(3))], Box.symmetric([1.0, 1.0]))


def test_backend_failure_is_reported_as_solver_failed_with_its_data():
    be = get_backend("daqp", iter_limit=1)  # a real backend, starved of iterations
    rng = np.random.default_rng(1)
    levels = [Level(rng.standard_normal((3, 6)), 10.0 * rng.standard_normal(3))]
    sol = hqp(levels, Box.symmetric(np.full(6, 0.1)), backend=be, kernel=False)  # (the kernel would solve it)
    assert sol.status == SOLVER_FAILED
    assert sol.info["backend"] == "daqp" and sol.info["failed_level"] == 0
    assert sol.info["solver_status"] == "iteration_limit" and "daqp" in sol.info["error"]


def test_fast_path_skips_every_qp_when_nothing_is_active():
    rng = np.random.default_rng(4)
    levels = [Level(rng.standard_normal((2, 6)), 0.01 * rng.standard_normal(2)),
              Level(rng.standard_normal((2, 6)), 0.01 * rng.standard_normal(2))]
    box = Box.symmetric(np.full(6, 10.0))
    fast = hqp(levels, box)
    plain = hqp(levels, box, fast=False)
    assert fast.info["qp_levels"] == [] and len(plain.info["qp_levels"]) == 3
    np.testing.assert_allclose(fast.qdot, plain.qdot, atol=1e-6)


def test_fast_run_is_redone_from_its_first_infeasible_level():
    # level 1 alone is fine, its null-space step for level 2 leaves the box
    box = Box.symmetric([1.0, 1.0, 1.0])
    levels = [Level([[1.0, 0.0, 0.0]], [0.5]), Level([[0.0, 1.0, 1.0]], [3.0])]
    sol = hqp(levels, box)
    assert sol.info["qp_levels"][0] == 1
    np.testing.assert_allclose(sol.qdot, [0.5, 1.0, 1.0], atol=1e-8)


# --- the pivoted-QR helper ------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(6))
def test_rowspace_rank_lstsq_null_space_match_numpy(seed):
    rng = np.random.default_rng(seed)
    for _ in range(60):
        m, r = int(rng.integers(1, 8)), int(rng.integers(1, 8))
        k = int(rng.integers(1, min(m, r) + 1))
        M = rng.standard_normal((m, k)) @ rng.standard_normal((k, r))
        if rng.random() < 0.3:
            M[rng.integers(m)] = 0.0
        rhs = rng.standard_normal(m)
        rs = RowSpace(M, 1e-10)
        assert rs.rank == np.linalg.matrix_rank(M, tol=1e-9)
        np.testing.assert_allclose(rs.lstsq(rhs), np.linalg.lstsq(M, rhs, rcond=1e-10)[0],
                                   atol=1e-8)
        N = rs.null_basis()
        assert N.shape == (r, r - rs.rank)
        if N.size:
            np.testing.assert_allclose(M @ N, 0.0, atol=1e-9)
            np.testing.assert_allclose(N.T @ N, np.eye(N.shape[1]), atol=1e-12)
        consistent = M @ rng.standard_normal(r)
        assert np.allclose(rs.consistency(consistent), 0.0, atol=1e-8)
        if rs.rank < m and np.linalg.norm(rhs - M @ np.linalg.pinv(M) @ rhs) > 1e-6:
            assert np.linalg.norm(rs.consistency(rhs)) > 1e-9


def test_rowspace_empty_shapes():
    assert RowSpace(np.zeros((0, 3)), 1e-10).rank == 0
    assert RowSpace(np.zeros((2, 0)), 1e-10).null_basis().shape == (0, 0)
    rs = RowSpace(np.zeros((2, 3)), 1e-10)
    assert rs.rank == 0 and rs.null_basis().shape == (3, 3)


# --- regression: random_1000 problem #499 (rank-deficient J, feasible) ------------------------


def _random_1000_problem(index):
    from pathlib import Path

    from controller.compare.random_suite import make_suite
    from controller.compare.scenario import load_scenario

    path = Path(__file__).resolve().parents[1] / "config" / "scenarios" / "random_1000.yaml"
    (problem,) = make_suite(load_scenario(path).spec, indices=[index])
    return problem


@pytest.mark.parametrize("fast", [True, False])
@pytest.mark.parametrize("backend", BACKENDS)
def test_feasible_rank_deficient_problem_is_met_exactly_at_the_min_norm_point(backend, fast):
    # J (3 x 4) of rank 2, v in its range, J qdot = v feasible in the box (LP scale 1) but the
    # least-squares point leaves the box: the level QP with the 1e-10-regularised, singular
    # Hessian left a slack of ~1e-8 (quadprog) to ~1e-5 (daqp) and reported "infeasible"

    from controller.compare.random_suite import lp_optimal_scale, min_norm_certificate

    p = _random_1000_problem(499)
    assert p.kind == "rank_deficient" and p.rank == 2 < min(p.J.shape)
    box = p.box()
    assert lp_optimal_scale(p.J, p.v, box)[0] == pytest.approx(1.0, abs=1e-9)
    assert not box.contains(np.linalg.pinv(p.J) @ p.v, tol=0.0)  # the fast path cannot finish
    sol = hqp(p.levels(), box, backend=backend, fast=fast)
    assert sol.status == OK and sol.scales == [1.0]
    assert sol.residuals[0] <= (1e-9 if backend in ("daqp", "quadprog") else 5e-9)
    assert float(np.linalg.norm(p.J @ sol.qdot - p.v)) <= 5e-9
    assert box.contains(sol.qdot, tol=0.0) and sol.info["box_violation_raw"] <= 1e-9
    cert = min_norm_certificate(p.J, p.v, box, sol.qdot, tol=1e-6)
    assert cert.passed, cert.reason
    # independent reference: quadprog on the 2 independent rows (U1' J qdot = U1' v), box
    import quadprog

    U, sv, _ = np.linalg.svd(p.J)
    U1 = U[:, : int(np.count_nonzero(sv > 1e-10 * sv[0]))]
    eye = np.eye(p.n)
    C = np.hstack(((U1.T @ p.J).T, eye, -eye))
    rhs = np.concatenate((U1.T @ p.v, box.lower, -box.upper))
    ref = quadprog.solve_qp(eye, np.zeros(p.n), C, rhs, meq=U1.shape[1])[0]
    np.testing.assert_allclose(sol.qdot, ref, atol=1e-7)


#: residual bound of a met level per backend: proxqp's KKT check accepts 1e-9 per QP, which
#: adds up over the cascade (measured up to 3e-9, all with the certificate passing)
MET_RESIDUAL = {"proxqp": 5e-9}


@pytest.mark.parametrize("backend", BACKENDS)
def test_random_suite_feasible_problems_are_met_at_the_min_norm_point(backend):
    # the first 300 problems of random_1000: ok exactly when the LP scale is 1 (then met to
    # 1e-9, 5e-9 for proxqp, and the KKT certificate passes), never ok when it is below 1
    from pathlib import Path

    from controller.compare.random_suite import lp_optimal_scale, make_suite, min_norm_certificate
    from controller.compare.scenario import load_scenario

    path = Path(__file__).resolve().parents[1] / "config" / "scenarios" / "random_1000.yaml"
    feasible = 0
    for p in make_suite(load_scenario(path).spec, indices=range(300)):
        s_lp = lp_optimal_scale(p.J, p.v, p.box())[0]
        if np.isnan(s_lp):
            continue
        sol = hqp(p.levels(), p.box(), backend=backend)
        if s_lp >= 1.0 - 1e-9:
            feasible += 1
            assert sol.status == OK, (p.index, sol.status, sol.residuals)
            residual = float(np.linalg.norm(p.J @ sol.qdot - p.v))
            assert residual <= MET_RESIDUAL.get(backend, 1e-9), (p.index, residual)
            cert = min_norm_certificate(p.J, p.v, p.box(), sol.qdot, tol=1e-6)
            assert cert.passed, (p.index, cert.reason)
        elif backend in ("osqp", "proxqp"):  # they fail some QPs on thin sets (quantified
            # in docs/methods_hqp.md): an honest solver_failed, never a wrong "ok"
            assert sol.status in (INFEASIBLE, SOLVER_FAILED), (p.index, sol.status)
        else:
            assert sol.status == INFEASIBLE, (p.index, sol.status)
    assert feasible >= 100  # the check is not vacuous


def test_level_labels_are_shared_immutable_values_with_the_documented_public_form():
    from controller.methods.hqp.state import FINAL, LevelLabel

    two = LevelLabel.level(2)
    assert LevelLabel.level(2) is two and two == LevelLabel("level", 2) and two != FINAL
    assert hash(two) == hash(LevelLabel("level", 2))
    assert (two.kind, two.index, two.public) == ("level", 2, 2)
    assert FINAL.public == "final" and FINAL.step("retry").public == ("retry", "final")
    assert two.step("exact").public == ("exact", 2) and two.step("exact") is two.step("exact")
    assert two.step("scale").step("highs").public == ("highs", ("scale", 2))
    with pytest.raises(AttributeError):
        two.kind = "final"
