"""Per-solve samples and the aggregated columns of a results row."""

import math

import numpy as np
import pytest

from controller.compare import metrics as mt
from controller.errors import MethodError
from controller.methods import get_method
from controller.problem import Box, Level, Solution

# seed Ex. 3: 4R planar arm at q = 0, v = (0, 10), |qdot| <= (4, 2, 1, 1)
J3 = np.array([[0.0, 0.0, 0.0, 0.0], [2.0, 1.5, 1.0, 0.5]])
V3 = np.array([0.0, 10.0])
BOX3 = Box.symmetric([4.0, 2.0, 1.0, 1.0])


def _solution(qdot, *, status="ok", scales=(1.0,), solve_time=1e-5, info=None):
    return Solution(qdot=np.asarray(qdot, float), scales=list(scales), residuals=[0.0],
                    saturated=(), status=status, solve_time=solve_time, method="test",
                    info=dict(info or {}))


def test_direction_error():
    assert mt.direction_error_deg(np.array([1.0, 0.0]), np.array([2.0, 0.0])) == pytest.approx(0.0)
    assert mt.direction_error_deg(np.array([1.0, 1.0]), np.array([1.0, 0.0])) == pytest.approx(45.0)
    assert mt.direction_error_deg(np.array([-1.0, 0.0]), np.array([1.0, 0.0])) == pytest.approx(180.0)
    assert math.isnan(mt.direction_error_deg(np.zeros(2), np.array([1.0, 0.0])))


def test_sample_of_the_seed_pinv_solution():
    levels = [Level(J3, V3, name="ee")]
    sol = get_method("pinv")(levels, BOX3)
    s = mt.make_sample(levels, BOX3, sol, t=0.0)
    np.testing.assert_allclose(s.qdot_raw, [8 / 3, 2.0, 4 / 3, 2 / 3], atol=1e-12)
    assert s.box_violation == pytest.approx(1 / 3)
    assert s.residuals[0] == pytest.approx(0.0, abs=1e-12)
    assert s.direction_errors[0] == pytest.approx(0.0, abs=1e-6)
    # the guard's clip, applied: the task is no longer met and the direction is kept
    applied = mt.box_point_nearest(BOX3, s.qdot_raw)
    c = mt.make_sample(levels, BOX3, sol, t=0.0, qdot=applied)
    assert c.box_violation == pytest.approx(1 / 3)  # always of the raw output
    assert c.residuals[0] == pytest.approx(1 / 3)
    assert BOX3.contains(c.qdot)


def test_aggregate_columns_by_hand():
    levels = [Level(np.eye(2), [1.0, 0.0], name="a"), Level([[0.0, 1.0]], [1.0], name="b")]
    box = Box.symmetric([2.0, 2.0])
    xs = [[1.0, 0.0], [1.0, 1.0], [0.5, 3.0]]
    statuses = ["ok", "ok", "box_violated"]
    samples = [mt.make_sample(levels, box, _solution(x, status=st, scales=(1.0, 0.5 * k),
                                                     solve_time=(k + 1) * 1e-6,
                                                     info={"minor": (0, k % 2)}),
                              t=0.01 * k, objective=float(k), tracking=[0.1 * k, 0.2])
               for k, (x, st) in enumerate(zip(xs, statuses))]
    row = mt.aggregate(samples, n_levels=2)
    r1 = [0.0, 1.0, math.hypot(0.5, 3.0)]  # |A1 x - b1| per sample
    assert row["samples"] == 3 and row["errors"] == 0
    assert row["task_error_rms"] == pytest.approx(math.sqrt(sum(r * r for r in r1) / 3))
    assert row["task_error_max"] == pytest.approx(r1[2])
    assert row["err_max_2"] == pytest.approx(2.0)
    assert row["scale_min_2"] == pytest.approx(0.0) and row["scale_mean_2"] == pytest.approx(0.5)
    assert row["box_violation_max"] == pytest.approx(1.0)
    assert row["qdot_norm_max"] == pytest.approx(math.hypot(0.5, 3.0))
    assert row["H_start"] == 0.0 and row["H_end"] == 2.0 and row["H_delta"] == 2.0
    assert row["track_max"] == pytest.approx(0.2) and row["track_rms_2"] == pytest.approx(0.2)
    assert row["n_switches"] == 2  # minor (0,0) -> (0,1) -> (0,0)
    assert row["status_counts"] == "box_violated:1;ok:2"
    assert row["time_max_us"] == pytest.approx(3.0) and row["time_p50_us"] == pytest.approx(2.0)
    ser = mt.series(samples)
    assert ser["residuals"].shape == (3, 2) and ser["qdot"].shape == (3, 2)
    np.testing.assert_allclose(ser["t"], [0.0, 0.01, 0.02])


def test_switch_flags_take_precedence_and_singularities_are_counted():
    levels = [Level(np.eye(2), [0.0, 0.0])]
    box = Box.symmetric([1.0, 1.0])
    flags = [False, True, False, True]
    samples = [mt.make_sample(levels, box, _solution([0.0, 0.0], info={"switched": f, "minor": (k,)},
                                                     status="algorithmic_singularity" if k == 1 else "ok"),
                              t=k) for k, f in enumerate(flags)]
    row = mt.aggregate(samples, n_levels=1)
    assert row["n_switches"] == 2
    assert row["n_algorithmic_singularity"] == 1


def test_error_samples():
    levels = [Level(np.eye(2), [1.0, 1.0])]
    box = Box([0.1, -1.0], [1.0, 1.0])  # 0 is outside: the zero command is the nearest point
    s = mt.error_sample(levels, box, MethodError("x", "cannot"), t=0.0, solve_time=2e-6)
    assert s.status == mt.ERROR and "MethodError" in s.error
    np.testing.assert_allclose(s.qdot, [0.1, 0.0])
    row = mt.aggregate([s], n_levels=1)
    assert row["errors"] == 1 and "cannot" in row["note"]
    assert math.isnan(row["box_violation_max"]) and math.isnan(row["scale_min"])


def test_random_columns():
    cols = mt.random_columns([1.0, 0.4, 0.5, 0.9, float("nan")], [1.0, 0.5, 0.5, 0.5, 0.3],
                             [True, None, None, False, None])
    assert cols["lp_below_share"] == pytest.approx(0.25)  # 1 of the 4 valid
    assert cols["lp_gap_mean"] == pytest.approx(0.1) and cols["lp_gap_max"] == pytest.approx(0.1)
    assert cols["lp_above_share"] == pytest.approx(0.25)
    assert cols["cert_checked"] == 2 and cols["cert_fail_share"] == pytest.approx(0.5)


def test_compare_expected():
    levels = [Level(J3, V3)]
    sol = get_method("pinv")(levels, BOX3)
    s = mt.make_sample(levels, BOX3, sol, t=0.0)
    row = mt.aggregate([s], n_levels=1)
    good = mt.compare_expected({"qdot": [2.6667, 2, 1.3333, 0.6667], "box_violation": 0.3333,
                                "status": "box_violated"}, s, row, tol=1e-4)
    assert good["expected_ok"] and good["expected_max_diff"] < 1e-4
    assert "qdot=(2.6667, 2.0000, 1.3333, 0.6667)" in good["expected"]
    bad = mt.compare_expected({"qdot": [2.8235, 2, 1, 0.7059]}, s, row, tol=1e-4)
    assert not bad["expected_ok"] and bad["expected_max_diff"] == pytest.approx(1 / 3, abs=1e-3)
    wrong_status = mt.compare_expected({"status": "ok"}, s, row, tol=1e-4)
    assert not wrong_status["expected_ok"]
