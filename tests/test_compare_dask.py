"""``redctl compare --executor dask``: same CSV as ``--jobs``, an unreachable scheduler, failing tasks."""

import argparse
import dataclasses
import io
import socket
import time
from pathlib import Path
from typing import ClassVar

import pytest

pytest.importorskip("distributed")

from controller.compare import cli, runner
from controller.compare.dask_exec import dask_executor
from controller.compare.report import TIMING_COLUMNS, read_csv
from controller.compare.scenario import (
    MethodEntry,
    load_scenario,
    select_methods,
    with_overrides,
)
from controller.methods import REGISTRY, Method, MethodOptions

SCENARIOS = Path(__file__).resolve().parent.parent / "config" / "scenarios"


def _run(*argv):
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    return cli.run(parser.parse_args([str(a) for a in argv]))


def _same_but_timings(rows_a, rows_b):
    assert [(r["scenario"], r["method"]) for r in rows_a] == [(r["scenario"], r["method"]) for r in rows_b]
    for ra, rb in zip(rows_a, rows_b):
        assert ra.keys() == rb.keys()
        for key in ra:
            if key not in TIMING_COLUMNS:
                assert ra[key] == rb[key], (ra["scenario"], ra["method"], key)


def test_local_cluster_of_2_workers_reproduces_the_jobs_2_csv(tmp_path):
    """Every shipped scenario (random_1000 cut to 100 problems, chunks of 30 against 100)."""
    shipped = sorted(SCENARIOS.glob("*.yaml"))
    common = [*shipped, "--count", "100", "--no-plots", "--quiet"]
    assert _run(*common, "--jobs", "2", "--out", tmp_path / "jobs") == 0
    rechunked = tmp_path / "random_1000.yaml"
    rechunked.write_text((SCENARIOS / "random_1000.yaml").read_text().replace("chunk: 100", "chunk: 30"))
    shipped_dask = [rechunked if p.name == "random_1000.yaml" else p for p in shipped]
    assert _run(*shipped_dask, "--count", "100", "--no-plots", "--quiet", "--executor", "dask",
                "--workers", "2", "--out", tmp_path / "dask") == 0
    jobs, dask = read_csv(tmp_path / "jobs" / "results.csv"), read_csv(tmp_path / "dask" / "results.csv")
    assert {r["scenario"] for r in jobs} == {p.stem for p in shipped}
    assert sum(r["scenario"] == "random_1000" for r in jobs) == 8
    _same_but_timings(jobs, dask)
    psutil = pytest.importorskip("psutil")  # a dependency of distributed
    left = [p.cmdline() for p in psutil.Process().children(recursive=True)]
    # the cluster's workers are gone (multiprocessing's resource tracker stays, by design)
    assert not [c for c in left if not any("resource_tracker" in a for a in c)], left


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_scheduler_that_does_not_answer_is_a_clear_error_exit_2(tmp_path, capsys):
    address = f"tcp://127.0.0.1:{_free_port()}"  # nothing listens there
    t0 = time.monotonic()
    code = _run(SCENARIOS / "seed_ex3_4r.yaml", "--executor", "dask", "--scheduler", address,
                "--out", tmp_path, "--quiet", "--no-plots")
    elapsed = time.monotonic() - t0
    err = capsys.readouterr().err
    assert code == 2
    assert f"no Dask scheduler answered at '{address}' within 3 s" in err and "dask worker" in err
    assert not (tmp_path / "results.csv").exists()
    assert elapsed < 60  # not a timing assertion: only that it does not hang


def test_usage_errors_of_the_dask_options(tmp_path, capsys):
    sc = SCENARIOS / "seed_ex3_4r.yaml"
    assert _run(sc, "--scheduler", "tcp://127.0.0.1:1", "--out", tmp_path) == 2
    assert "--scheduler needs --executor dask" in capsys.readouterr().err
    assert _run(sc, "--executor", "dask", "--workers", "0", "--out", tmp_path) == 2
    assert "--workers must be >= 1" in capsys.readouterr().err


@dataclasses.dataclass(frozen=True)
class BoomOptions(MethodOptions):
    method: ClassVar[str] = "boom"


class Boom(Method):
    """A method with a bug: raises an error that is not a method error (RuntimeError)."""

    name = "boom"
    Options = BoomOptions

    def solve(self, levels, box, gradient=None):
        raise RuntimeError("injected failure")


@pytest.fixture
def in_process_cluster(monkeypatch):
    """One single-threaded worker in this process (it sees the test's registered method)."""
    monkeypatch.setitem(REGISTRY, "boom", Boom)
    with dask_executor(workers=1, processes=False) as ex:
        yield ex


def test_a_task_that_raises_in_a_worker_is_reported_and_the_rest_is_written(in_process_cluster, tmp_path):
    ex = in_process_cluster
    address = ex.client.scheduler.address
    rnd = with_overrides(load_scenario(SCENARIOS / "random_1000.yaml"), count=40)
    rnd = dataclasses.replace(select_methods(rnd, ["pinv", "hqp_scaling"]), chunk=15)
    rnd = dataclasses.replace(rnd, methods=rnd.methods + (MethodEntry("boom", "boom"),))
    seed = load_scenario(SCENARIOS / "seed_ex3_4r.yaml")
    seed = dataclasses.replace(seed, methods=(MethodEntry("boom", "boom"), *seed.methods[:2]))
    stream = io.StringIO()
    out = runner.run_all([seed, rnd], progress=True, stream=stream, executor=ex)
    chunks = [f"random_1000/boom chunk {k} (problems {a}..{b}): problem {a}: RuntimeError: injected failure"
              for k, a, b in ((0, 0, 14), (1, 15, 29), (2, 30, 39))]
    assert sorted(f for f in out.failures if f.startswith("random")) == chunks
    assert any(f.startswith("seed_ex3_4r/boom: RuntimeError: injected failure") for f in out.failures)
    assert "injected failure" in stream.getvalue() and "Traceback" in stream.getvalue()
    assert "units" in stream.getvalue()  # the progress bar
    rows = {(r.scenario, r.label): r.row for r in out.results}
    assert set(rows) == {("seed_ex3_4r", e.label) for e in seed.methods[1:]} | {
        ("random_1000", "pinv"), ("random_1000", "hqp_scaling")}
    # the other methods' rows are complete and equal to a run without the failing method
    ref = runner.run_all([dataclasses.replace(rnd, methods=rnd.methods[:2])], jobs=1, progress=False)
    for r in ref.results:
        got = rows[("random_1000", r.label)]
        assert got["samples"] == 40
        assert {k: v for k, v in got.items() if k not in TIMING_COLUMNS} == pytest.approx(
            {k: v for k, v in r.row.items() if k not in TIMING_COLUMNS}, nan_ok=True)

    # through the CLI on the running scheduler: exit 2, the failures in results.md, rows written
    yaml_path = tmp_path / "rnd.yaml"
    yaml_path.write_text((SCENARIOS / "random_1000.yaml").read_text().replace("chunk: 100", "chunk: 15")
                         + "  - boom\n")
    code = _run(yaml_path, "--count", "30", "--methods", "pinv,boom", "--executor", "dask",
                "--scheduler", address, "--out", tmp_path / "o", "--quiet", "--no-plots")
    assert code == 2
    csv_rows = read_csv(tmp_path / "o" / "results.csv")
    assert [(r["method"], r["samples"]) for r in csv_rows] == [("pinv", "30")]
    md = (tmp_path / "o" / "results.md").read_text()
    assert "rnd/boom chunk 1 (problems 15..29): problem 15: RuntimeError: injected failure" in md
