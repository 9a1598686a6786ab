"""Random suites streamed to disk (``stream: true`` / ``--stream``): same rows, read back from files."""

import argparse
import csv
from pathlib import Path

import pytest
import yaml

from controller.compare import cli
from controller.compare.report import TIMING_COLUMNS, read_csv
from controller.compare.scenario import parse_scenario
from controller.compare.stream import COLUMNS
from controller.errors import ConfigError

SCENARIOS = Path(__file__).resolve().parent.parent / "config" / "scenarios"


def _run(*argv):
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    return cli.run(parser.parse_args([str(a) for a in argv]))


def test_streamed_rows_equal_the_in_memory_ones(tmp_path):
    src = yaml.safe_load((SCENARIOS / "random_1000.yaml").read_text())
    src.update(count=60, chunk=20, stream=True)
    path = tmp_path / "big.yaml"
    path.write_text(yaml.safe_dump(src))
    common = ["--quiet", "--no-plots"]
    assert _run(SCENARIOS / "random_1000.yaml", "--count", "60", "--out", tmp_path / "mem", *common) == 0
    assert _run(path, "--out", tmp_path / "disk", "--jobs", "2", *common) == 0
    mem, disk = read_csv(tmp_path / "mem" / "results.csv"), read_csv(tmp_path / "disk" / "results.csv")
    assert [r["method"] for r in mem] == [r["method"] for r in disk] and len(mem) == 8
    for a, b in zip(mem, disk):
        for key in a:
            if key not in TIMING_COLUMNS and key != "scenario":
                assert a[key] == b[key], (a["method"], key)
    files = sorted(p.name for p in (tmp_path / "disk" / "big.problems").iterdir())
    assert files == sorted(f"{m['label'] if isinstance(m, dict) else m}.csv" for m in src["methods"])
    with (tmp_path / "disk" / "big.problems" / "hqp_scaling.csv").open() as fh:
        lines = list(csv.reader(fh))
    assert tuple(lines[0]) == COLUMNS and sorted(int(r[0]) for r in lines[1:]) == list(range(60))
    # a second run replaces the files, it does not append to them
    assert _run(path, "--out", tmp_path / "disk", "--count", "30", *common) == 0
    assert read_csv(tmp_path / "disk" / "results.csv")[0]["samples"] == "30"


def test_stream_option_is_checked():
    data = yaml.safe_load((SCENARIOS / "random_1000.yaml").read_text())
    with pytest.raises(ConfigError, match="stream: not a boolean"):
        parse_scenario({**data, "stream": "yes"}, file="x.yaml")
    assert parse_scenario({**data, "stream": True}, file="x.yaml").stream is True
