"""``--jobs N`` against ``--executor dask --workers N`` on one random suite: CSV, throughput, memory.

    PYTHONPATH=. .venv/bin/python benchmarks/compare_dask.py --count 10000 [--workers 2]
        [--chunk 100] [--stream] [--methods pinv,sns] [--out out/bench_dask]

Runs ``redctl compare config/scenarios/random_1000.yaml --count K`` twice, each in a fresh
Python process: with ``--jobs N`` and with ``--executor dask --workers N`` (a LocalCluster),
both with ``--no-plots --quiet`` (and ``--stream`` when given). Prints, per run, the wall time,
the throughput [problems/s], the worker time per problem [ms] (wall x N / K: the number to
project a cluster from) and the client's peak RSS [MiB] (``ru_maxrss`` of the client process
alone: worker processes are its children and not counted), then whether the two CSVs agree on
every column except the timings.
"""

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SUITE = ROOT / "config" / "scenarios" / "random_1000.yaml"

CHILD = """
import json, resource, sys
from controller.compare.cli import main
code = main(sys.argv[1:])
print(json.dumps({"code": code, "maxrss_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
"""


def run(argv):
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", CHILD, *map(str, argv)], capture_output=True, check=False,
                          text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        sys.stderr.write(proc.stderr)
        raise SystemExit(f"run failed: {argv}")
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    return wall, info


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--count", type=int, default=10000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--chunk", type=int, default=None, help="problems per unit (default: the file's)")
    ap.add_argument("--methods", default=None)
    ap.add_argument("--stream", action="store_true")
    ap.add_argument("--only", choices=("jobs", "dask"), default=None)
    ap.add_argument("--out", default=str(ROOT / "out" / "bench_dask"))
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    suite = SUITE
    if args.chunk is not None:
        suite = out / "random_1000.yaml"
        text = SUITE.read_text().replace("chunk: 100", f"chunk: {args.chunk}")
        suite.write_text(text)
    common = [suite, "--count", args.count, "--no-plots", "--quiet"]
    if args.methods:
        common += ["--methods", args.methods]
    if args.stream:
        common.append("--stream")
    runs = {"jobs": ["--jobs", args.workers], "dask": ["--executor", "dask", "--workers", args.workers]}
    if args.only:
        runs = {args.only: runs[args.only]}
    results = {}
    for name, extra in runs.items():
        wall, info = run([*common, *extra, "--out", out / name])
        results[name] = wall
        print(f"{name:5s} {' '.join(map(str, extra)):24s} {args.count} problems: {wall:7.1f} s wall, "
              f"{args.count / wall:7.1f} problems/s, {wall * args.workers / args.count * 1e3:6.2f} ms "
              f"worker time per problem, client peak RSS {info['maxrss_kib'] / 1024:6.1f} MiB, "
              f"exit {info['code']}", flush=True)
    if len(results) == 2:
        sys.path.insert(0, str(ROOT))
        from controller.compare.report import TIMING_COLUMNS, read_csv

        a, b = read_csv(out / "jobs" / "results.csv"), read_csv(out / "dask" / "results.csv")
        diff = [(ra["method"], k) for ra, rb in zip(a, b) for k in ra
                if k not in TIMING_COLUMNS and ra[k] != rb[k]]
        same = len(a) == len(b) and not diff
        print(f"CSV: {len(a)} rows; identical except {', '.join(TIMING_COLUMNS)}: {same}"
              + ("" if same else f" (differ: {diff[:5]})"))


if __name__ == "__main__":
    main()
