"""``redctl compare``: the seed numbers in results.csv, determinism, plots, errors and exit codes."""

import argparse
from pathlib import Path

import pytest
import yaml

from controller import cli as redctl_cli
from controller.compare import cli
from controller.compare.report import TIMING_COLUMNS, read_csv

SCENARIOS = Path(__file__).resolve().parent.parent / "config" / "scenarios"
SEEDS = [str(SCENARIOS / "seed_ex3_4r.yaml"), str(SCENARIOS / "seed_ex4_3r.yaml")]


def _run(*argv):
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    return cli.run(parser.parse_args([str(a) for a in argv]))


def _qdot(row):
    return [float(x) for x in row["qdot"].split(";")]


@pytest.fixture(scope="module")
def seed_rows(tmp_path_factory):
    out = tmp_path_factory.mktemp("seeds")
    assert redctl_cli.main(["compare", *SEEDS, "--out", str(out), "--quiet"]) == 0
    return {(r["scenario"], r["method"]): r for r in read_csv(out / "results.csv")}, out


def test_seed_ex3_numbers(seed_rows):
    rows, _ = seed_rows
    pinv = rows[("seed_ex3_4r", "pinv")]
    assert _qdot(pinv) == pytest.approx([2.6667, 2.0, 1.3333, 0.6667], abs=1e-4)
    assert float(pinv["box_violation_max"]) == pytest.approx(0.3333, abs=1e-4)
    assert pinv["status_counts"] == "box_violated:1"
    for label in ("sns", "sns_optimal", "hqp"):
        row = rows[("seed_ex3_4r", label)]
        assert _qdot(row) == pytest.approx([2.8235, 2.0, 1.0, 0.7059], abs=1e-4), label
        assert float(row["qdot_norm_max"]) == pytest.approx(3.6702, abs=1e-4)
        assert float(row["box_violation_max"]) <= 1e-9 and float(row["scale_min"]) == pytest.approx(1.0)
        assert row["expected_ok"] == "true"


def test_seed_ex4_numbers(seed_rows):
    rows, _ = seed_rows
    assert _qdot(rows[("seed_ex4_3r", "reduced_gradient")]) == pytest.approx([-0.4330, 0.8660, -2.0], abs=1e-4)
    for label in ("augmented", "hqp", "task_priority"):
        assert _qdot(rows[("seed_ex4_3r", label)]) == pytest.approx([0.0, 0.0, -2.0], abs=1e-4), label
    assert rows[("seed_ex4_3r", "augmented")]["n_algorithmic_singularity"] == "0"
    assert len(rows) == 8  # one row per (scenario, method)


def test_seed_outputs_and_plots(seed_rows):
    _, out = seed_rows
    md = (out / "results.md").read_text()
    assert "seed_ex3_4r" in md and "(2.8235, 2.0000, 1.0000, 0.7059)" in md
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs == ["seed_ex3_4r_compute_time.png", "seed_ex3_4r_joint_velocities.png",
                    "seed_ex4_3r_compute_time.png", "seed_ex4_3r_joint_velocities.png"]
    for name in pngs:
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


def test_table_on_stdout(tmp_path, capsys):
    assert _run(SEEDS[0], "--out", tmp_path, "--no-plots", "--methods", "pinv,hqp") == 0
    captured = capsys.readouterr()
    assert "One-shot problems" in captured.out and "(2.6667, 2.0000, 1.3333, 0.6667)" in captured.out
    assert "2/2 units" in captured.err
    assert [r["method"] for r in read_csv(tmp_path / "results.csv")] == ["pinv", "hqp"]


def test_random_suite_is_deterministic(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    common = [SCENARIOS / "random_1000.yaml", "--count", "60", "--seed", "9", "--quiet", "--no-plots"]
    assert _run(*common, "--out", a, "--jobs", "2") == 0
    assert _run(*common, "--out", b) == 0
    rows_a, rows_b = read_csv(a / "results.csv"), read_csv(b / "results.csv")
    assert len(rows_a) == len(yaml.safe_load((SCENARIOS / "random_1000.yaml").read_text())["methods"])
    for ra, rb in zip(rows_a, rows_b):
        for key in ra:
            if key not in TIMING_COLUMNS:
                assert ra[key] == rb[key], (ra["method"], key)
        assert ra["samples"] == "60"
    hqp = next(r for r in rows_a if r["method"] == "hqp_scaling")
    assert float(hqp["lp_below_share"]) == 0.0 and float(hqp["cert_fail_share"]) == 0.0
    other = tmp_path / "c"
    assert _run(SCENARIOS / "random_1000.yaml", "--count", "60", "--seed", "10", "--quiet",
                "--no-plots", "--out", other) == 0
    assert read_csv(other / "results.csv")[0]["scale_mean"] != rows_a[0]["scale_mean"] or \
        read_csv(other / "results.csv")[0]["task_error_rms"] != rows_a[0]["task_error_rms"]


def test_plots_for_trajectories_and_random_suites(tmp_path):
    code = _run(SCENARIOS / "line_4r_saturation.yaml", SCENARIOS / "random_1000.yaml", "--count", "30",
                "--methods", "pinv,sns,hqp_scaling", "--out", tmp_path, "--quiet")
    assert code == 0
    rows = read_csv(tmp_path / "results.csv")
    assert [(r["scenario"], r["method"]) for r in rows] == [
        (s, m) for s in ("line_4r_saturation", "random_1000") for m in ("pinv", "sns", "hqp_scaling")]
    expected = {f"line_4r_saturation_{k}.png" for k in ("compute_time", "task_error", "scale", "joint_velocities")}
    expected |= {"random_1000_compute_time.png", "random_1000_scale_vs_lp.png"}
    assert {p.name for p in tmp_path.glob("*.png")} == expected
    for name in expected:
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
    assert all(f"]({n})" in (tmp_path / "results.md").read_text() for n in expected)


def test_invalid_scenario_is_reported_and_the_others_still_run(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"kind": "oneshot", "config": str(SCENARIOS.parent / "seed" / "ex3_4r.yaml"),
                                   "methods": ["pinv", {"name": "hqp", "optionz": {}}]}))
    code = _run(bad, SEEDS[1], "--out", tmp_path / "out", "--no-plots", "--quiet")
    assert code == cli.EXIT_SCENARIO_ERROR == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "methods[1].optionz" in err
    rows = read_csv(tmp_path / "out" / "results.csv")
    assert {r["scenario"] for r in rows} == {"seed_ex4_3r"} and len(rows) == 4
    assert "bad.yaml: invalid" in (tmp_path / "out" / "results.md").read_text()


def test_expected_mismatch_exit_code(tmp_path, capsys):
    sc = yaml.safe_load((SCENARIOS / "seed_ex3_4r.yaml").read_text())
    sc["config"] = str(SCENARIOS.parent / "seed" / "ex3_4r.yaml")
    sc["methods"] = [{"name": "pinv", "expected": {"qdot": [2.8235, 2.0, 1.0, 0.7059]}}]
    path = tmp_path / "wrong.yaml"
    path.write_text(yaml.safe_dump(sc))
    assert _run(path, "--out", tmp_path / "o", "--no-plots", "--quiet") == cli.EXIT_MISMATCH == 1
    assert "wrong/pinv" in capsys.readouterr().err
    assert read_csv(tmp_path / "o" / "results.csv")[0]["expected_ok"] == "false"


def test_usage_errors(tmp_path, capsys):
    assert _run(SEEDS[0], "--methods", "magic", "--out", tmp_path) == 2
    assert "unknown method 'magic'" in capsys.readouterr().err
    assert _run(SEEDS[0], "--jobs", "0", "--out", tmp_path) == 2
    assert _run(SEEDS[0], SEEDS[0], "--out", tmp_path, "--quiet") == 2  # one name twice
