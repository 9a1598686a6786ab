"""Running (scenario, method) pairs: integration, the guard's clip, parallel runs, failures."""

import dataclasses
import io
import math
from pathlib import Path

import numpy as np
import pytest

from controller.compare import runner
from controller.compare.report import TIMING_COLUMNS
from controller.compare.scenario import MethodEntry, load_scenario, select_methods, with_overrides
from controller.errors import InputError
from controller.methods import OptionError

SCENARIOS = Path(__file__).resolve().parent.parent / "config" / "scenarios"


@pytest.fixture(scope="module")
def line_results():
    sc = load_scenario(SCENARIOS / "line_4r_saturation.yaml")
    sc = select_methods(sc, ["pinv", "sns", "hqp_scaling"])
    out = runner.run_all([sc], jobs=1, progress=False)
    assert not out.failures
    return {r.label: r for r in out.results}


def test_trajectory_rows_describe_the_executed_motion(line_results):
    steps = round(1.2 / 0.01) + 1
    for res in line_results.values():
        s = res.series
        assert res.row["samples"] == steps and s["t"].shape == (steps,)
        assert s["t"][-1] == pytest.approx(1.2)
        # the applied command is always inside the cycle's box (the guard's clip)
        assert np.all(s["qdot"] >= s["lower"] - 1e-12) and np.all(s["qdot"] <= s["upper"] + 1e-12)
        # q integrates the applied command
        np.testing.assert_allclose(np.diff(s["q"], axis=0), 0.01 * s["qdot"][:-1], atol=1e-12)
        assert res.level_names == ["ee"] and res.joint_names == ["joint1", "joint2", "joint3", "joint4"]


def test_saturation_line_separates_the_methods(line_results):
    pinv, sns, hqp = (line_results[k].row for k in ("pinv", "sns", "hqp_scaling"))
    # the raw pinv output leaves the box; SNS and HQP never do, and track far better
    assert pinv["box_violation_max"] > 0.5
    assert sns["box_violation_max"] <= 1e-9 and hqp["box_violation_max"] <= 1e-9
    assert sns["track_max"] < 0.25 * pinv["track_max"]
    # the line is fast enough that SNS and HQP must scale the task on some cycles, the same way
    assert sns["scale_min"] < 0.99 and sns["scale_min"] == pytest.approx(hqp["scale_min"], abs=1e-6)
    assert "scaled" in sns["status_counts"] and "box_violated" in pinv["status_counts"]
    # scaling keeps the direction of the task velocity
    assert sns["dir_err_max_deg"] < 1e-3 and pinv["dir_err_max_deg"] > 1.0


def test_algorithmic_singularity_scenario():
    sc = load_scenario(SCENARIOS / "circle_3r_algorithmic_singularity.yaml")
    out = runner.run_all([sc], jobs=1, progress=False)
    assert not out.failures
    rows = {r.label: r.row for r in out.results}
    # driven onto the singularity, the extended-Jacobian solution explodes (raw output)
    assert rows["augmented"]["box_violation_max"] > 100.0
    assert rows["augmented_rcond"]["n_algorithmic_singularity"] > 0
    assert rows["augmented"]["n_algorithmic_singularity"] == 0  # never exactly singular
    # the HQP and Chiaverini's variant keep the end-effector level and stay in the box
    for label in ("hqp", "task_priority_chiaverini", "reduced_gradient"):
        assert rows[label]["box_violation_max"] <= 1e-9
        assert rows[label]["track_max"] < 0.01
    # the reduced gradient ignores the circle (level 2) and raises H; the HQP keeps the circle better
    assert rows["reduced_gradient"]["track_max_2"] > 1.0
    assert rows["hqp"]["track_max_2"] < 0.5 * rows["reduced_gradient"]["track_max_2"]
    assert rows["reduced_gradient"]["H_delta"] > 0.0
    assert rows["reduced_gradient"]["n_switches"] >= 1


def test_panda_scenario_stays_short_and_the_box_holds_for_qp_methods():
    sc = select_methods(load_scenario(SCENARIOS / "panda_circle_limits.yaml"), ["pinv", "hqp"])
    out = runner.run_all([sc], jobs=1, progress=False)
    rows = {r.label: r for r in out.results}
    assert rows["hqp"].row["samples"] == 201
    assert rows["hqp"].row["box_violation_max"] <= 1e-9
    q = rows["hqp"].series["q"]
    assert q[:, 0].max() <= 2.8973 + 1e-9  # the base joint stays inside its limit
    assert rows["hqp"].row["track_max"] < rows["pinv"].row["track_max"]


def test_random_rows_do_not_depend_on_jobs_or_chunks():
    sc = with_overrides(load_scenario(SCENARIOS / "random_1000.yaml"), count=60)
    sc = select_methods(sc, ["pinv", "sns", "hqp_scaling"])
    one = runner.run_all([dataclasses.replace(sc, chunk=60)], jobs=1, progress=False)
    two = runner.run_all([dataclasses.replace(sc, chunk=17)], jobs=2, progress=False)
    assert not one.failures and not two.failures
    for a, b in zip(one.results, two.results):
        assert a.label == b.label
        for key, value in a.row.items():
            if key not in TIMING_COLUMNS:
                both_nan = isinstance(value, float) and math.isnan(value) and math.isnan(b.row[key])
                assert value == b.row[key] or both_nan, key
        np.testing.assert_array_equal(a.series["lp_scale"], b.series["lp_scale"])
    hqp = next(r for r in one.results if r.label == "hqp_scaling").row
    assert hqp["lp_below_share"] == 0.0 and hqp["cert_fail_share"] == 0.0 and hqp["cert_checked"] > 10


def test_a_failing_unit_is_reported_and_the_others_run():
    sc = load_scenario(SCENARIOS / "seed_ex4_3r.yaml")
    broken = dataclasses.replace(sc, name="broken", config="/nonexistent/config.yaml")
    stream = io.StringIO()
    out = runner.run_all([broken, sc], jobs=1, progress=False, stream=stream)
    assert len(out.failures) == len(sc.methods)
    assert all(f.startswith("broken/") for f in out.failures)
    assert "ConfigError" in stream.getvalue()
    assert [r.label for r in out.results] == [m.label for m in sc.methods]


def test_method_errors_become_error_samples():
    sc = load_scenario(SCENARIOS / "seed_ex3_4r.yaml")
    sc = dataclasses.replace(sc, methods=(MethodEntry("bad", "pinv", {"damping": -1.0}),
                                          MethodEntry("rg", "reduced_gradient", {"minor": [0, 1]})))
    bad, rg = runner.run_all([sc], jobs=1, progress=False).results
    assert bad.row["status_counts"] == "error:1" and bad.row["errors"] == 1
    # refused when the method is built: an OptionError, the InputError naming the option
    assert "damping" in bad.row["note"] and "OptionError" in bad.row["note"]
    assert issubclass(OptionError, InputError)
    # a fixed minor of the Ex. 3 Jacobian (first row zero at q = 0) is singular: pinv fallback
    assert rg.row["status_counts"] == "singular:1"
    np.testing.assert_allclose([float(x) for x in rg.row["qdot"].split(";")],
                               [8 / 3, 2.0, 4 / 3, 2 / 3], atol=1e-9)


def test_progress_bar_lines():
    stream = io.StringIO()
    bar = runner.Progress(4, stream=stream)
    for k in range(4):
        bar.update(f"unit{k}")
    text = stream.getvalue()
    assert "4/4 units" in text and "[" + "#" * 30 + "]" in text and "done" in text
    quiet = io.StringIO()
    off = runner.Progress(2, stream=quiet, enabled=False)
    off.update()
    assert quiet.getvalue() == ""
