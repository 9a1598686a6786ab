"""SNS and Opt-SNS: seed golden values (Ex. 3), scaling, boxes without 0, priorities, errors."""

import numpy as np
import pytest
from scipy.optimize import linprog

from controller import Box, InputError, Level, MethodError
from controller.methods import get_method
from controller.methods.sns import sns

# Seed Ex. 3: 4R planar, l = 0.5, q = 0: the x row of J is zero (rank 1), v = (0, 10) m/s.
L = 0.5
J_EX3 = np.array([[0.0, 0.0, 0.0, 0.0], [4 * L, 3 * L, 2 * L, L]])
V_EX3 = np.array([0.0, 10.0])
BOX_EX3 = Box.symmetric([4.0, 2.0, 1.0, 1.0])


def ex3(v=V_EX3, box=BOX_EX3, **kw):
    return sns([Level(J_EX3, v, name="ee")], box, **kw)


@pytest.mark.parametrize("optimal", [False, True])
def test_seed_ex3_golden_solution(optimal):
    sol = ex3(optimal=optimal)
    np.testing.assert_allclose(np.round(sol.qdot, 4), [2.8235, 2.0, 1.0, 0.7059])
    assert round(float(np.linalg.norm(sol.qdot)), 4) == 3.6702
    np.testing.assert_allclose(J_EX3 @ sol.qdot, V_EX3, atol=1e-12)
    assert sol.scales == [1.0] and sol.status == "ok" and sol.method == "sns"
    assert sol.saturated == (1, 2)  # joints 2 and 3 at V_2, V_3
    assert sorted(sol.info["saturated_sets"][0]) == [1, 2]
    assert sol.residuals[0] < 1e-12


def test_seed_ex3_basic_sns_follows_the_seed_steps():
    sol = ex3()
    lev = sol.info["levels"][0]
    assert lev["saturated"] == [2, 1] and lev["sides"] == [1, 1]  # joint 3 first, then joint 2
    assert lev["iterations"] == 3 and lev["rank"] == 1  # rank(J) = 1, not m = 2
    assert sol.info["iterations"] == 3


def test_seed_ex3_alternative_with_joint1_saturated_is_feasible_but_longer():
    # saturate joint 1 at V_1 = 4 and pseudo-invert the rest (the seed's q_diamond)
    J_rest = J_EX3[:, 1:]
    alt = np.concatenate(([4.0], np.linalg.pinv(J_rest) @ (V_EX3 - J_EX3[:, 0] * 4.0)))
    np.testing.assert_allclose(np.round(alt, 4), [4.0, 0.8571, 0.5714, 0.2857])
    assert round(float(np.linalg.norm(alt)), 4) == 4.1404
    assert BOX_EX3.contains(alt) and np.allclose(J_EX3 @ alt, V_EX3)
    for optimal in (False, True):
        assert np.linalg.norm(ex3(optimal=optimal).qdot) < np.linalg.norm(alt) - 0.4


@pytest.mark.parametrize("optimal", [False, True])
def test_seed_ex3_scaled_up_target_is_scaled_in_its_direction(optimal):
    v = np.array([0.0, 20.0])
    sol = ex3(v, optimal=optimal)
    s = sol.scales[0]
    # the largest reachable y velocity is with every joint at +V: J @ upper
    assert s == pytest.approx(float(J_EX3[1] @ BOX_EX3.upper) / 20.0, abs=1e-12)
    assert 0.0 < s < 1.0 and sol.status == "scaled"
    np.testing.assert_allclose(J_EX3 @ sol.qdot, s * v, atol=1e-12)
    assert BOX_EX3.contains(sol.qdot, tol=1e-12)


@pytest.mark.parametrize("optimal", [False, True])
def test_target_outside_the_range_of_a_singular_jacobian_gets_scale_zero(optimal):
    # the x component cannot be produced at q = 0: J qdot = s v only for s = 0 (the LP's answer)
    v = np.array([1.0, 10.0])
    sol = ex3(v, optimal=optimal)
    np.testing.assert_array_equal(sol.qdot, np.zeros(4))
    assert sol.scales == [0.0] and sol.status == "infeasible"
    lev = sol.info["levels"][0]
    assert lev["reachable"] is False and lev["feasible"] is True and lev["met"] is False
    assert lev["residual"] == 0.0  # |J qdot - s v| with the reported s = 0
    assert sol.residuals[0] == pytest.approx(np.linalg.norm(v))  # unscaled: the whole target
    assert sol.info["unmet_levels"] == [0]


def test_out_of_range_part_within_res_tol_is_met_in_least_squares():
    v = np.array([1e-9, 10.0])  # round-off size x component: below res_tol * |v|
    sol = ex3(v)
    np.testing.assert_allclose(sol.qdot, ex3().qdot, atol=1e-12)
    assert sol.scales == [1.0] and sol.status == "ok" and sol.info["unmet_levels"] == []
    assert sol.info["levels"][0]["reachable"] is True
    strict = ex3(v, res_tol=1e-12)  # a tighter tolerance calls it unreachable
    assert strict.scales == [0.0] and strict.status == "infeasible"


def test_unreachable_first_level_leaves_its_null_space_to_the_levels_below():
    v = np.array([1.0, 10.0])
    post = np.array([0.3, -0.2, 0.1, 0.4])
    sol = sns([Level(J_EX3, v), Level(np.eye(4), post)], BOX_EX3)
    np.testing.assert_allclose(J_EX3 @ sol.qdot, 0.0, atol=1e-12)  # level 1 holds J qdot = 0
    P = np.eye(4) - np.linalg.pinv(J_EX3) @ J_EX3
    np.testing.assert_allclose(sol.qdot, P @ post, atol=1e-12)  # posture in ker J
    assert sol.status == "infeasible" and sol.info["unmet_levels"] == [0, 1]


def test_unbounded_box_gives_the_pseudoinverse():
    sol = ex3(box=Box.unbounded(4))
    np.testing.assert_allclose(sol.qdot, np.linalg.pinv(J_EX3) @ V_EX3, atol=1e-12)
    assert sol.info["iterations"] == 1 and sol.info["saturated_sets"] == [[]]


@pytest.mark.parametrize("optimal", [False, True])
def test_infeasible_target_is_scaled_below_one(optimal):
    J = np.array([[1.0, 1.0, 1.0]])
    box = Box.symmetric([1.0, 1.0, 1.0])
    sol = sns([Level(J, [5.0])], box, optimal=optimal)
    assert sol.scales[0] == pytest.approx(3.0 / 5.0)
    np.testing.assert_allclose(sol.qdot, [1.0, 1.0, 1.0])
    assert sol.status == "scaled"


@pytest.mark.parametrize("optimal", [False, True])
def test_box_excluding_zero_still_gives_a_result_in_the_box(optimal):
    # joint 4 beyond a position limit: the cycle box pushes it back, 0.8 <= qdot_4 <= 1
    box = Box([-4.0, -2.0, -1.0, 0.8], [4.0, 2.0, 1.0, 1.0])
    sol = ex3(box=box, optimal=optimal)
    assert box.contains(sol.qdot, tol=1e-12) and sol.qdot[3] >= 0.8
    np.testing.assert_allclose(J_EX3 @ sol.qdot, sol.scales[0] * V_EX3, atol=1e-10)
    assert sol.scales[0] == pytest.approx(1.0)


def test_box_excluding_zero_with_an_impossible_task_is_infeasible_but_in_the_box():
    # qdot_1 + qdot_2 = 0 needs qdot_2 <= -1, but |qdot_2| <= 0.5
    box = Box([1.0, -0.5], [2.0, 0.5])
    sol = sns([Level([[1.0, 1.0]], [0.0], name="hold")], box)
    assert sol.status == "infeasible" and sol.scales == [0.0]
    assert box.contains(sol.qdot, tol=1e-12)
    assert sol.info["levels"][0]["feasible"] is False


# random_1000 problem #522 (controller/compare, seed 2017): a 3 x 10 task in a shifted box that
# excludes 0 (joints 3 and 8 must move down); basic SNS finds no feasible scale.
J_522 = np.array([
    [0.21642655728869795, -1.1749823510281765, -1.704782363541451, 1.3481042373786438,
     0.573380194319107, 1.2812135853028626, 0.40962918874323084, -0.48235904261453344,
     0.40886819522163775, -0.24264438448860878],
    [-0.3516791764066818, 0.7616438033180849, -0.19916522222566804, 0.402413067051556,
     -1.2253590272182882, -0.44835088614042656, -0.4224833762511162, -0.9677945221163256,
     0.5422367990019106, 1.142873075445776],
    [0.47183339627053006, 0.4504761253444816, -0.7445332428216731, 0.49266876717037644,
     1.5132435711903898, 0.5001070606840577, 1.3275009991348363, 0.956079817186272,
     -0.6917342413275155, -1.7567215722880536]])
V_522 = np.array([6.362650148678666, 0.3582869600507419, -6.744093559505454])
BOX_522 = Box([-0.6749650503353953, -1.107412828318084, -2.8337460777767403, -0.2481044864613306,
               -2.210621023631982, -0.8872658335344095, -0.37564168189592484, -2.8591539020382655,
               -0.9261508120822948, -1.5098654139990915],
              [1.2263303480178087, 1.085680292151892, -0.3986005100197567, 0.35713746721501277,
               0.8674725675357382, 1.1814672617732582, 2.119916488351753, -0.2451784225134046,
               1.4124925463308902, 1.249041661175831])


def _lp_scale(J, v, box):
    n = J.shape[1]
    c = np.zeros(n + 1)
    c[-1] = -1.0
    res = linprog(c, A_eq=np.hstack([J, -v[:, None]]), b_eq=np.zeros(J.shape[0]),
                  bounds=list(zip(box.lower, box.upper)) + [(0.0, 1.0)], method="highs")
    assert res.status == 0, res.message
    return float(res.x[-1])


def test_opt_sns_phase_one_reaches_the_lp_scale_in_a_box_excluding_zero_problem_522():
    s_lp = _lp_scale(J_522, V_522, BOX_522)
    assert s_lp == pytest.approx(0.3374, abs=1e-4)
    basic = sns([Level(J_522, V_522)], BOX_522)
    assert basic.info["levels"][0]["feasible"] is False and basic.scales == [0.0]
    assert basic.status == "infeasible" and BOX_522.contains(basic.qdot, tol=1e-12)
    opt = sns([Level(J_522, V_522)], BOX_522, optimal=True)
    assert opt.scales[0] == pytest.approx(s_lp, abs=1e-9)
    assert opt.status == "scaled" and opt.info["levels"][0]["feasible"] is True
    np.testing.assert_allclose(J_522 @ opt.qdot, opt.scales[0] * V_522, atol=1e-10)
    assert BOX_522.contains(opt.qdot, tol=1e-12) and opt.info["unmet_levels"] == [0]


@pytest.mark.parametrize(("b", "s", "qdot"), [(1.0, 1.0, [0.5, 0.5]), (3.0, 2.0 / 3.0, [1.0, 1.0])])
def test_box_excluding_zero_where_scale_zero_does_not_fit(b, s, qdot):
    # qdot_1 + qdot_2 >= 0.7 in this box: s b >= 0.7 is needed, s = 0 is infeasible
    box = Box([0.5, 0.2], [1.0, 1.0])
    for optimal in (False, True):
        sol = sns([Level([[1.0, 1.0]], [b])], box, optimal=optimal)
        assert sol.scales[0] == pytest.approx(s, abs=1e-12)
        np.testing.assert_allclose(sol.qdot, qdot, atol=1e-12)  # the min-norm point at s
        assert sol.status == ("ok" if s == 1.0 else "scaled")
    none = sns([Level([[1.0, 1.0]], [0.5])], box, optimal=True)  # s b <= 0.5 < 0.7: no scale
    assert none.status == "infeasible" and none.info["levels"][0]["feasible"] is False
    assert box.contains(none.qdot, tol=1e-12)


def _two_tasks(limit=2.0):
    rng = np.random.default_rng(4)
    J1, J2 = rng.standard_normal((2, 6)), rng.standard_normal((3, 6))
    box = Box.symmetric(np.full(6, limit))
    return J1, np.array([0.8, -1.5]), J2, np.array([1.0, 2.0, -1.0]), box


@pytest.mark.parametrize("optimal", [False, True])
def test_lower_level_never_disturbs_the_higher_one(optimal):
    J1, b1, J2, b2, box = _two_tasks()
    alone = sns([Level(J1, b1)], box, optimal=optimal)
    both = sns([Level(J1, b1), Level(J2, b2)], box, optimal=optimal)
    np.testing.assert_allclose(J1 @ both.qdot, J1 @ alone.qdot, atol=1e-10)
    assert both.scales[0] == alone.scales[0] == 1.0
    s = both.scales[1]
    assert 0.0 < s < 1.0
    assert both.status == "partial"  # level 1 met in full, level 2 scaled: listed unmet
    assert both.info["unmet_levels"] == [1] and both.info["levels"][1]["met_residual"] is True
    np.testing.assert_allclose(J2 @ both.qdot, s * b2, atol=1e-10)  # kept its direction
    assert box.contains(both.qdot, tol=1e-12)


@pytest.mark.parametrize("optimal", [False, True])
def test_lower_level_that_fits_at_no_scale_moves_part_way_and_reports_infeasible(optimal):
    J1, b1, J2, b2, box = _two_tasks(limit=0.9)  # J2 qdot = s b2 has no solution in the box
    alone = sns([Level(J1, b1)], box, optimal=optimal)
    both = sns([Level(J1, b1), Level(J2, b2)], box, optimal=optimal)
    np.testing.assert_allclose(J1 @ both.qdot, J1 @ alone.qdot, atol=1e-10)
    lev = both.info["levels"][1]
    assert both.scales[1] == 0.0 and lev["feasible"] is False and lev["met"] is False
    assert both.status == "partial" and both.info["unmet_levels"] == [1]  # level 1 is met
    assert 0.0 < lev["partial"] <= 1.0
    assert both.residuals[1] < np.linalg.norm(J2 @ alone.qdot - b2) - 1e-3
    assert box.contains(both.qdot, tol=1e-12)


def test_second_task_is_scaled_in_its_direction_when_it_fits():
    J1 = np.array([[1.0, 0.0, 0.0, 0.0]])
    J2 = np.array([[0.0, 1.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    box = Box.symmetric([1.0, 1.0, 1.0, 1.0])
    b2 = np.array([4.0, 0.5])
    sol = sns([Level(J1, [0.5]), Level(J2, b2)], box)
    s = sol.scales[1]
    assert sol.scales[0] == 1.0 and s == pytest.approx(0.5)  # 2 joints at 1 give 2 = 0.5 * 4
    np.testing.assert_allclose(J2 @ sol.qdot, s * b2, atol=1e-12)
    assert sol.qdot[0] == pytest.approx(0.5)
    assert sol.status == "partial" and sol.info["unmet_levels"] == [1]


def test_task_in_the_row_space_of_a_higher_one_has_rank_zero_and_does_nothing():
    J = np.array([[1.0, 2.0, 0.5]])
    box = Box.symmetric([3.0, 3.0, 3.0])
    one = sns([Level(J, [1.0])], box)
    two = sns([Level(J, [1.0]), Level(2.0 * J, [5.0], name="dup")], box)
    np.testing.assert_allclose(two.qdot, one.qdot, atol=1e-12)
    assert two.info["levels"][1]["rank"] == 0 and np.all(np.isfinite(two.qdot))


def test_numerically_zero_jacobian_has_rank_zero_not_a_huge_inverse():
    J = np.array([[1e-17, -3e-17, 2e-17]])  # e.g. a trigonometric zero
    sol = sns([Level(J, [1.0])], Box.symmetric([1.0, 1.0, 1.0]))
    np.testing.assert_array_equal(sol.qdot, np.zeros(3))
    assert sol.info["levels"][0]["rank"] == 0
    loose = sns([Level(J, [1.0])], Box.symmetric([1.0, 1.0, 1.0]), atol=0.0)
    assert loose.info["levels"][0]["rank"] == 1  # without atol it would be inverted ...
    assert Box.symmetric([1.0, 1.0, 1.0]).contains(loose.qdot)  # ... and then saturated


@pytest.mark.parametrize("optimal", [False, True])
def test_nothing_to_do_with_a_box_excluding_zero_gives_the_nearest_box_point(optimal):
    box = Box([0.5, -1.0], [1.0, 1.0])
    zero_J = np.zeros((1, 2))
    # no level; a rank-0 level asking nothing (met); a rank-0 level asking 1 (cannot: scale 0)
    for levels, status in (([], "ok"), ([Level(zero_J, [0.0])], "ok"),
                           ([Level(zero_J, [1.0])], "infeasible")):
        sol = sns(levels, box, optimal=optimal)
        np.testing.assert_array_equal(sol.qdot, [0.5, 0.0])
        assert sol.info["box_correction"] == 0.0 and sol.status == status
        assert sol.info["unmet_levels"] == ([] if status == "ok" else [0])


def test_gradient_alone_is_the_box_clipped_step():
    box = Box([-1.0, -0.2, 0.1], [1.0, 0.2, 0.5])
    g = np.array([0.5, -3.0, 0.0])
    sol = sns([], box, gradient=g, step=2.0)
    np.testing.assert_allclose(sol.qdot, np.clip(2.0 * g, box.lower, box.upper), atol=1e-12)
    assert sol.scales == [] and sol.info["gradient_scale"] == 1.0


@pytest.mark.parametrize("optimal", [False, True])
def test_gradient_moves_in_the_null_space_and_increases_h(optimal):
    J1, b1, _, _, box = _two_tasks()
    g = np.array([1.0, -2.0, 0.5, 0.0, 3.0, -1.0])
    without = sns([Level(J1, b1)], box, optimal=optimal)
    with_g = sns([Level(J1, b1)], box, gradient=g, step=0.5, optimal=optimal)
    np.testing.assert_allclose(J1 @ with_g.qdot, J1 @ without.qdot, atol=1e-10)
    assert g @ with_g.qdot > g @ without.qdot + 1e-3
    assert box.contains(with_g.qdot, tol=1e-12)
    assert 0.0 <= with_g.info["gradient_scale"] <= 1.0


def test_posture_level_in_a_one_dimensional_null_space():
    rng = np.random.default_rng(2)
    J = rng.standard_normal((6, 7))
    v, post = 0.1 * rng.standard_normal(6), 0.3 * rng.standard_normal(7)
    box = Box.symmetric(np.full(7, 10.0))
    sol = sns([Level(J, v), Level(np.eye(7), post)], box)
    z = np.linalg.svd(J)[2][-1]  # ker J
    # task priority: the posture level adds the projection of its target on ker J
    np.testing.assert_allclose(sol.qdot, np.linalg.pinv(J) @ v + z * (z @ post), atol=1e-12)
    # the posture target is not reachable in ker J: level 2 unmet (least squares), level 1 met
    assert sol.status == "partial" and sol.info["levels"][1]["rank"] == 1
    assert sol.info["unmet_levels"] == [1] and sol.info["levels"][1]["met_residual"] is False


def test_solution_info_has_per_level_scales_and_sets():
    J1, b1, J2, b2, box = _two_tasks()
    sol = sns([Level(J1, b1, name="a"), Level(J2, b2, name="b")], box)
    assert [e["name"] for e in sol.info["levels"]] == ["a", "b"]
    assert [e["scale"] for e in sol.info["levels"]] == sol.scales
    assert len(sol.info["saturated_sets"]) == 2
    assert sol.info["iterations"] == sum(e["iterations"] for e in sol.info["levels"])
    assert sol.info["box_correction"] <= 1e-10 and sol.info["optimal"] is False
    assert sol.status in ("ok", "scaled", "partial", "infeasible")
    for k, (lev, e) in enumerate(zip((Level(J1, b1), Level(J2, b2)), sol.info["levels"])):
        assert e["residual"] == pytest.approx(np.linalg.norm(lev.A @ sol.qdot - e["scale"] * lev.b))
        assert e["met"] == (e["scale"] == 1.0 and e["residual"] <= 1e-7 * max(1, np.linalg.norm(lev.b)))
        assert (k in sol.info["unmet_levels"]) == (not e["met"])
    assert sol.info["levels"][0]["reachable"] is True and sol.info["levels"][1]["reachable"] is None


def test_registry_and_errors():
    assert get_method("sns") is sns
    box = Box.symmetric([1.0, 1.0])
    with pytest.raises(MethodError, match="level 1 'lim'.*inequality"):
        sns([Level(np.eye(2), [0.0, 0.0]), Level(np.eye(2), upper=[1.0, 1.0], name="lim")], box)
    with pytest.raises(InputError, match="unknown option"):
        sns([Level(np.eye(2), [0.0, 0.0])], box, damping=0.1)
    with pytest.raises(InputError, match="rcond"):
        sns([Level(np.eye(2), [0.0, 0.0])], box, rcond=2.0)
    with pytest.raises(InputError, match="res_tol"):
        sns([Level(np.eye(2), [0.0, 0.0])], box, res_tol=-1.0)
    with pytest.raises(InputError, match="max_iter"):
        sns([Level(np.eye(2), [0.0, 0.0])], box, max_iter=0)
    with pytest.raises(InputError, match="3 columns"):
        sns([Level(np.ones((1, 2)), [0.0])], Box.symmetric([1.0, 1.0, 1.0]))


def test_zero_joints_give_an_empty_command():
    box = Box([], [])
    assert sns([], box).status == "ok"
    asks = sns([Level(np.zeros((1, 0)), [1.0])], box)  # nothing can produce 1
    assert asks.qdot.shape == (0,) and asks.scales == [0.0] and asks.status == "infeasible"
    assert sns([Level(np.zeros((1, 0)), [0.0])], box).status == "ok"
