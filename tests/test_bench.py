"""Smoke and unit tests of controller.bench (redctl bench): rows, keys, harness, helpers.

No timing is asserted: the machine is shared, only structure and arithmetic are checked.
"""

from __future__ import annotations

import contextlib
import gc
import io
import json
import math
import os

import numpy as np
import pytest

from controller.bench.cases import (
    PLANAR_LEVELS,
    SCALING_LEVELS_N,
    SCALING_METHODS,
    SCALING_N,
    bench_cases,
    panda_problem,
    planar_problem,
    planar_robot,
)
from controller.bench.cli import stdout_to_stderr
from controller.bench.harness import BenchRow, Timing, time_loop
from controller.bench.loop import Circle
from controller.bench.report import fit_power_law, format_report, format_table, growth_laws
from controller.bench.run import BENCHES, run_case, select
from controller.cli import main
from controller.errors import InputError, UnknownNameError
from controller.methods import method_names
from controller.qp import installed_backends

REQUIRED_KEYS = {"name", "method", "backend", "n", "levels", "cycle_us_p50", "cycle_us_p99"}


@pytest.fixture(scope="module")
def smoke_rows() -> list[dict]:
    """``redctl bench --cycles 3 --warmup 1 --json`` once for the module."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["bench", "--cycles", "3", "--warmup", "1", "--json", "--quiet"])
    assert code == 0
    return [json.loads(line) for line in buf.getvalue().splitlines()]


def test_every_line_is_a_row_with_the_keys(smoke_rows: list[dict]) -> None:
    assert smoke_rows
    for row in smoke_rows:
        assert REQUIRED_KEYS <= set(row), row
        if row["na"] is None:
            assert row["cycle_us_p50"] > 0 and row["cycle_us_p99"] >= row["cycle_us_p50"]
            assert row["cycles"] == 3 and row["warmup"] == 1
        else:
            assert row["cycle_us_p50"] is None and isinstance(row["na"], str)


def test_every_method_on_both_panda_cases(smoke_rows: list[dict]) -> None:
    for bench, levels in (("panda_pose", 1), ("panda_3level", 3)):
        rows = {r["method"]: r for r in smoke_rows if r["bench"] == bench}
        assert set(rows) == set(method_names())
        assert all(r["n"] == 7 and r["levels"] == levels for r in rows.values())
    three = {r["method"]: r for r in smoke_rows if r["bench"] == "panda_3level"}
    assert "one level" in three["reduced_gradient"]["na"]
    assert three["hqp"]["na"] is None and three["sns"]["na"] is None


def test_every_installed_backend_for_hqp(smoke_rows: list[dict]) -> None:
    rows = [r for r in smoke_rows if r["bench"] == "hqp_backends"]
    for name in ("panda_3level_box", "panda_3level_box_ref"):  # the kernel, the reference
        named = [r for r in rows if r["name"] == name]
        assert sorted(r["backend"] for r in named) == sorted(installed_backends())
    assert len(rows) == 2 * len(installed_backends())
    assert all(r["method"] == "hqp" and r["levels"] == 3 for r in rows)


def test_the_box_active_planar_rows(smoke_rows: list[dict]) -> None:
    rows = {r["n"]: r for r in smoke_rows if r["bench"] == "scaling_n_box"}
    assert sorted(rows) == sorted(SCALING_N)
    assert all(r["name"].endswith("_box") and r["method"] == "hqp" for r in rows.values())


def test_scaling_rows(smoke_rows: list[dict]) -> None:
    by_n = {(r["method"], r["n"]) for r in smoke_rows if r["bench"] == "scaling_n"}
    assert by_n == {(m, n) for m in SCALING_METHODS for n in SCALING_N}
    by_l = {(r["method"], r["levels"]) for r in smoke_rows if r["bench"] == "scaling_levels"}
    assert by_l == {(m, L) for m in SCALING_METHODS for L in PLANAR_LEVELS}
    assert all(r["n"] == SCALING_LEVELS_N for r in smoke_rows if r["bench"] == "scaling_levels")


def test_pink_rows_and_ratios(smoke_rows: list[dict]) -> None:
    pink = [r for r in smoke_rows if r["method"] == "pink"]
    assert {(r["backend"], r["levels"]) for r in pink} == {("daqp", 1), ("proxqp", 1), ("daqp", 3)}
    assert all(r["bench"] == "peer_pink" and r["n"] == 7 for r in pink)
    pytest.importorskip("pink")
    hqp3 = next(r for r in smoke_rows if r["bench"] == "panda_3level" and r["method"] == "hqp")
    ratio = hqp3["pink_ratio_p50"]["pink[daqp] L1"]
    pink1 = next(r for r in pink if r["backend"] == "daqp" and r["levels"] == 1)
    assert ratio == pytest.approx(hqp3["cycle_us_p50"] / pink1["cycle_us_p50"], rel=1e-3)


def test_closed_loops_track_the_circle(smoke_rows: list[dict]) -> None:
    """The measured loops really run the method: no fallback, the target followed."""
    for r in smoke_rows:
        if r["na"] is None and r["bench"] in ("panda_pose", "scaling_n") and r["method"] in (
                "hqp", "sns"):
            assert r["fallbacks"] == 0, r
            assert r["max_tracking_error_m"] < 1e-3, r


def test_only_selects_and_rejects(capsys: pytest.CaptureFixture[str]) -> None:
    assert select(None) == list(BENCHES)
    assert select("peer_pink,panda_pose") == ["panda_pose", "peer_pink"]
    with pytest.raises(UnknownNameError) as err:
        select("nope")
    assert "scaling_n" in err.value.known
    assert main(["bench", "--only", "nope", "--quiet"]) == 2
    assert "unknown bench" in capsys.readouterr().err
    assert main(["bench", "--cycles", "0", "--quiet"]) == 2


def test_table_output_of_one_bench(capfd: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "--only", "scaling_levels", "--cycles", "2", "--warmup", "0",
                 "--quiet"]) == 0
    out = capfd.readouterr().out
    assert "== scaling_levels" in out and "smoke run" in out
    assert out.count("planar_n20_L") == 2 * len(PLANAR_LEVELS)
    assert "growth of the p50 cycle time" in out


def test_timing_statistics() -> None:
    t = Timing.from_ns(np.arange(1, 101) * 1000, warmup=5)
    assert (t.cycles, t.warmup) == (100, 5)
    assert t.p50_us == pytest.approx(50.5)
    assert t.p99_us == pytest.approx(99.01)
    assert t.max_us == 100.0 and t.mean_us == pytest.approx(50.5)
    with pytest.raises(InputError):
        Timing.from_ns([], warmup=0)


class _Counting:
    def __init__(self) -> None:
        self.calls = self.observed = self.resets = 0
        self.gc_during: list[bool] = []

    def cycle(self) -> int:
        self.calls += 1
        self.gc_during.append(gc.isenabled())
        return self.calls

    def observe(self, result: int) -> None:
        self.observed += 1

    def reset_stats(self) -> None:
        self.resets += 1
        self.observed = 0

    def summary(self) -> dict:
        return {"observed": self.observed}


def test_time_loop_counts_warmup_and_disables_gc() -> None:
    loop = _Counting()
    was = gc.isenabled()
    timing, summary = time_loop(loop, cycles=7, warmup=3)
    assert loop.calls == 10 and loop.resets == 1 and summary == {"observed": 7}
    assert timing.cycles == 7 and timing.warmup == 3
    assert loop.gc_during[3:] == [False] * 7
    assert gc.isenabled() == was
    with pytest.raises(InputError):
        time_loop(loop, cycles=5, warmup=0, min_cycles=2000)
    with pytest.raises(InputError):
        time_loop(loop, cycles=5, warmup=-1)


def test_circle_is_periodic_and_velocity_is_its_derivative() -> None:
    c = Circle.through(np.array([1.0, 2.0, 3.0]), radius=0.05, period=2.0)
    pos, vel = c.sample(1e-3)
    assert pos.shape == vel.shape == (2000, 3)
    np.testing.assert_allclose(pos[0], [1.0, 2.0, 3.0], atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(pos[:, :2] - c.center[:2], axis=1), 0.05)
    fd = (np.roll(pos, -1, axis=0) - np.roll(pos, 1, axis=0)) / 2e-3  # wraps: periodic
    np.testing.assert_allclose(fd, vel, atol=1e-6)
    np.testing.assert_allclose(pos[:, 2], 3.0)


def test_problem_builders() -> None:
    p = panda_problem(3)
    assert p.n == 7 and p.levels == 3 and p.stack.level_names == ["hand", "elbow", "posture"]
    assert planar_problem(7, 5).stack.level_names == list(PLANAR_LEVELS[5])
    assert planar_robot(20).n == 20
    with pytest.raises(InputError):
        panda_problem(2)
    with pytest.raises(InputError):
        planar_problem(7, 6)
    with pytest.raises(InputError):
        bench_cases("nope")


def test_run_case_marks_n_a_without_timing() -> None:
    case = next(c for c in bench_cases("panda_3level") if c.method == "reduced_gradient")
    row = run_case(case, cycles=3, warmup=0)
    assert row.timing is None and "one level" in row.na
    assert "n/a: takes one level" in format_table("panda_3level", [row])
    assert math.isnan(row.p50)


def test_power_law_fit_recovers_the_exponent() -> None:
    n = np.array([7.0, 20.0, 50.0, 100.0])
    c, k = fit_power_law(n, 3.0 * n ** 1.7)
    assert c == pytest.approx(3.0) and k == pytest.approx(1.7)
    assert all(math.isnan(v) for v in fit_power_law([5.0], [1.0]))
    rows = [BenchRow("scaling_n", f"planar_n{x}_L3", "hqp", "daqp", int(x), 3,
                     timing=Timing.from_ns([2.0 * x ** 1.5 * 1e3], warmup=0)) for x in n]
    law = growth_laws(rows)[0]
    assert law["exponent"] == pytest.approx(1.5) and law["c_us"] == pytest.approx(2.0)
    assert "n^1.50" in format_report(rows)


def test_offset_power_law_fit() -> None:
    from controller.bench.report import fit_offset_power_law

    x = np.array([7.0, 20.0, 50.0, 100.0])
    a, b, k = fit_offset_power_law(x, 50.0 + 0.01 * x ** 2.5)
    assert (a, b, k) == pytest.approx((50.0, 0.01, 2.5), rel=1e-6)
    a, b, k = fit_offset_power_law(x, 4.0 * x)  # no fixed part: a clamps at 0
    assert a == pytest.approx(0.0, abs=1e-9) and b * x[0] ** k == pytest.approx(28.0, rel=1e-2)
    assert all(math.isnan(v) for v in fit_offset_power_law([1.0, 2.0], [1.0, 2.0]))


def test_c_level_stdout_goes_to_stderr(capfd: pytest.CaptureFixture[str]) -> None:
    with stdout_to_stderr():
        os.write(1, b"from C\n")
    os.write(1, b"after\n")
    out, err = capfd.readouterr()
    assert "from C" in err and "from C" not in out and "after" in out


def test_markdown_output(capfd: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "--only", "peer_pink", "--cycles", "2", "--warmup", "0", "--quiet",
                 "--markdown"]) == 0
    out = capfd.readouterr().out
    assert "| case | method | backend |" in out
    assert out.count("| pink |") == 3 and out.count("| hqp |") == 2 and out.count("| sns |") == 2


def test_cycle_breakdown_stages() -> None:
    from controller.bench.breakdown import (
        breakdown,
        evaluate_split,
        format_breakdown,
        problem_named,
        sequence_split,
    )

    stages = dict(breakdown(problem_named("panda_3level"), "hqp", settle=2, repeat=3, rounds=1))
    for label in ("Robot.update (FK + Jacobians)", "  hand.bounds", "  posture.jacobian",
                  "Stack.evaluate (total)", "hqp alone", "Controller.step (total)"):
        assert stages[label].cycles == 3
    split = sequence_split(problem_named("planar_n7_L3"), "sns", settle=2, cycles=4)
    assert [lab for lab, _ in split][-1] == "sum (one cycle)"
    assert split[-1][1].max_us >= max(t.max_us for _, t in split[:-1]) - 1e-9
    assert "Stack.evaluate" in format_breakdown("t", split)
    opened = evaluate_split(problem_named("panda_3level"), "hqp", settle=2, cycles=4)
    labels = [lab for lab, _ in opened]
    assert labels[1:6] == ["Robot.update", "  hand.fill", "  elbow.fill", "  posture.fill",
                           "  rows finite"]
    assert all(t.cycles == 4 for _, t in opened)
    assert opened[-1][1].max_us >= max(t.max_us for _, t in opened[:-1]) - 1e-9
    with pytest.raises(InputError):
        problem_named("planar_nX_L3")


def test_save_writes_the_rows_of_the_table_run(tmp_path) -> None:
    """``--save FILE`` beside the tables: one JSON row per line, the rows the table shows."""
    path = tmp_path / "rows.jsonl"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["bench", "--cycles", "3", "--warmup", "1", "--only", "panda_pose",
                     "--quiet", "--save", str(path)])
    assert code == 0
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    assert {r["method"] for r in rows} == set(method_names())
    assert all(r["bench"] == "panda_pose" and r["cycles"] == 3 for r in rows)
    table = buf.getvalue()
    assert all(f"{r['cycle_us_p50']:.1f}" in table for r in rows if r["na"] is None)
