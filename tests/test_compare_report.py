"""Console table, Markdown and CSV of the results."""

import math

from controller.compare import report

ROWS = [
    {"scenario": "a", "kind": "oneshot", "method": "pinv", "method_name": "pinv", "samples": 1,
     "status_counts": "box_violated:1", "qdot": "2.666666667;2;1.333333333;0.6666666667",
     "qdot_norm_max": 3.6515, "box_violation_max": 1 / 3, "scale_min": 1.0, "task_error_max": 0.0,
     "expected": "qdot=(2.6667, 2.0000, 1.3333, 0.6667)", "expected_ok": True,
     "expected_max_diff": 3e-5, "time_p50_us": 30.0, "time_p99_us": 90.0, "time_max_us": 120.0,
     "err_rms_1": 0.0, "err_max_1": 0.0},
    {"scenario": "t", "kind": "trajectory", "method": "hqp|x", "method_name": "hqp", "samples": 3,
     "track_rms": 0.01, "track_max": 0.02, "err_max_2": float("nan"), "track_max_2": 0.5,
     "H_start": 1.0, "H_end": 2.0, "status_counts": "ok:3", "err_rms_1": 0.1, "err_rms_2": 0.2},
    {"scenario": "r", "kind": "random", "method": "sns", "method_name": "sns", "samples": 10,
     "lp_below_share": 0.1, "lp_gap_mean": 0.05, "lp_gap_max": 0.2, "cert_fail_share": 0.0,
     "cert_checked": 4, "note": "a, \"quoted\" note"},
]


def test_fmt():
    assert report.fmt(None) == "-" and report.fmt(float("nan")) == "-"
    assert report.fmt(1 / 3) == "0.3333" and report.fmt(2.0, 2) == "2.00"
    assert report.fmt(1e-15) == "0.0000" and report.fmt(2e-9) == "2.000e-09"
    assert report.fmt(float("inf")) == "inf" and report.fmt(True) == "yes"
    assert report.fmt(1.5e6) == "1.500e+06" and report.fmt("ok:1") == "ok:1"


def test_csv_round_trip(tmp_path):
    path = report.write_csv(ROWS, tmp_path / "results.csv")
    rows = report.read_csv(path)
    assert len(rows) == 3
    header = list(rows[0])
    assert header[: len(report.CSV_COLUMNS)] == list(report.CSV_COLUMNS)
    # per-level columns up to the largest level index present (2), every metric of each level
    assert header[len(report.CSV_COLUMNS):] == [f"{m}_{k}" for k in (1, 2) for m in report.LEVEL_METRICS]
    assert rows[0]["box_violation_max"] == "0.3333333333" and rows[0]["expected_ok"] == "true"
    assert rows[1]["err_max_2"] == "" and rows[1]["track_max_2"] == "0.5"
    assert rows[2]["note"] == 'a, "quoted" note' and rows[2]["qdot"] == ""
    assert math.isclose(float(rows[0]["qdot"].split(";")[0]), 8 / 3, rel_tol=1e-9)


def test_tables_have_one_section_per_kind():
    text = report.tables(ROWS)
    assert text.index("One-shot") < text.index("Trajectories") < text.index("Random")
    assert "(2.6667, 2.0000, 1.3333, 0.6667)" in text and "0.3333" in text
    assert "qdot=(2.6667, 2.0000, 1.3333, 0.6667) ok" in text
    assert "30.0 / 90.0 / 120.0" in text and "1.000 / 2.000" in text
    lines = [ln for ln in text.splitlines() if ln.startswith("a ")]
    assert len(lines) == 1


def test_markdown(tmp_path):
    path = report.write_markdown(ROWS, tmp_path / "results.md", header="Scenarios: x",
                                 failures=["bad.yaml: invalid"], plots=[tmp_path / "a_scale.png"])
    text = path.read_text()
    assert text.startswith("# redctl compare results")
    assert "| scenario | method |" in text and "hqp\\|x" in text  # pipes escaped
    assert "## Scenarios that did not run" in text and "`bad.yaml: invalid`" in text
    assert "[a_scale.png](a_scale.png)" in text
    row_lines = [ln for ln in text.splitlines() if ln.startswith("| a |")]
    assert len(row_lines) == 1 and row_lines[0].count("|") == len(report.SECTIONS["oneshot"][1]) + 1


def test_expected_mismatch_is_visible():
    bad = dict(ROWS[0], expected_ok=False, expected_max_diff=0.3)
    assert "MISMATCH (max diff 0.3000)" in report.tables([bad])
