"""``redctl compare SCENARIO... [--methods m1,m2] [--out DIR] [--jobs N | --executor dask ...]``.

Runs every (scenario, method) pair (in this process, in ``--jobs`` worker processes, or as Dask
tasks with ``--executor dask [--scheduler ADDRESS] [--workers N]``) and writes ``results.csv``, ``results.md`` and the PNG plots
into DIR; prints the table on stdout, progress and errors on stderr.

Exit codes:
    0: every scenario ran and every ``expected:`` value matched.
    1: every scenario ran, but at least one ``expected:`` value did not match.
    2: at least one scenario file is invalid (its path and YAML key are printed) or one of its
       units failed to run; the valid scenarios still ran and their rows are written. Usage
       errors, and a ``--scheduler`` that does not answer, also exit 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path

from controller.compare import report
from controller.compare.scenario import (
    RandomScenario,
    check_config,
    load_scenario,
    select_methods,
    with_overrides,
)
from controller.errors import ConfigError, UnknownNameError

EXIT_OK, EXIT_MISMATCH, EXIT_SCENARIO_ERROR = 0, 1, 2
#: one-line help of the subcommand (``redctl --help``)
HELP = "compare methods side by side on scenario files: table, results.md, results.csv, PNG plots"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``compare`` arguments to ``parser``."""
    parser.add_argument("scenarios", nargs="+", metavar="SCENARIO",
                        help="scenario YAML files (config/scenarios/*.yaml)")
    parser.add_argument("--methods", default=None, metavar="M1,M2",
                        help="comma-separated method labels or names to run instead of each "
                             "scenario's list (a name it does not list runs with default options)")
    parser.add_argument("--out", default="out/compare", metavar="DIR",
                        help="output directory for results.csv, results.md and PNGs (default %(default)s)")
    parser.add_argument("--jobs", type=int, default=1, metavar="N",
                        help="worker processes (default %(default)s: run in this process)")
    parser.add_argument("--executor", choices=("local", "dask"), default="local",
                        help="local: this process or --jobs processes (default); dask: Dask tasks "
                             "on a LocalCluster of --workers workers, or on --scheduler")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="with --executor dask: a running `dask scheduler` (tcp://host:8786)")
    parser.add_argument("--workers", type=int, default=2, metavar="N",
                        help="with --executor dask and no --scheduler: LocalCluster workers "
                             "(default %(default)s)")
    parser.add_argument("--seed", type=int, default=None, metavar="S",
                        help="seed replacing the random scenarios' seeds")
    parser.add_argument("--count", type=int, default=None, metavar="K",
                        help="number of problems replacing the random scenarios' counts")
    parser.add_argument("--stream", action="store_true",
                        help="stream the random scenarios' per-problem results to "
                             "DIR/<scenario>.problems/ and summarise from there (as `stream: true`)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument("--quiet", action="store_true", help="no progress bar and no table on stdout")


def run(args: argparse.Namespace) -> int:
    """Run ``redctl compare``; returns the exit code (see the module docstring)."""
    err = sys.stderr
    if args.jobs < 1:
        err.write(f"redctl compare: --jobs must be >= 1, got {args.jobs}\n")
        return EXIT_SCENARIO_ERROR
    executor = getattr(args, "executor", "local")
    if executor != "dask" and (getattr(args, "scheduler", None) is not None):
        err.write("redctl compare: --scheduler needs --executor dask\n")
        return EXIT_SCENARIO_ERROR
    if getattr(args, "workers", 2) < 1:
        err.write(f"redctl compare: --workers must be >= 1, got {args.workers}\n")
        return EXIT_SCENARIO_ERROR
    if args.count is not None and args.count < 1:
        err.write(f"redctl compare: --count must be >= 1, got {args.count}\n")
        return EXIT_SCENARIO_ERROR
    names = [m.strip() for m in args.methods.split(",") if m.strip()] if args.methods else None
    scenarios, failures = [], []
    for path in args.scenarios:
        try:
            sc = load_scenario(path)
            if names is not None:
                sc = select_methods(sc, names)
            check_config(sc)
        except ConfigError as exc:
            err.write(f"redctl compare: invalid scenario {exc}\n")
            failures.append(f"{path}: invalid ({len(exc.problems)} error(s))")
            continue
        except UnknownNameError as exc:
            err.write(f"redctl compare: {exc}\n")
            return EXIT_SCENARIO_ERROR
        sc = with_overrides(sc, seed=args.seed, count=args.count)
        if getattr(args, "stream", False) and isinstance(sc, RandomScenario):
            sc = dataclasses.replace(sc, stream=True)
        scenarios.append(sc)
    seen: dict[str, str] = {}
    for sc in scenarios:
        if sc.name in seen:
            err.write(f"redctl compare: scenario name {sc.name!r} used by {seen[sc.name]} and {sc.file}\n")
            return EXIT_SCENARIO_ERROR
        seen[sc.name] = sc.file

    from controller.compare.runner import run_all

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    if executor == "dask":
        from controller.compare.dask_exec import SchedulerUnreachableError, dask_executor
        from controller.compare.random_suite import MissingDependencyError

        try:
            with dask_executor(args.scheduler, workers=args.workers) as ex:
                outcome = run_all(scenarios, progress=not args.quiet, stream=err, executor=ex,
                                  stream_out=str(out))
        except (SchedulerUnreachableError, MissingDependencyError) as exc:
            err.write(f"redctl compare: {exc}\n")
            return EXIT_SCENARIO_ERROR
    else:
        outcome = run_all(scenarios, jobs=args.jobs, progress=not args.quiet, stream=err,
                          stream_out=str(out))
    failures += outcome.failures
    rows = [r.row for r in outcome.results]
    report.write_csv(rows, out / "results.csv")
    plot_paths: list[Path] = []
    if not args.no_plots:
        from controller.compare.plots import plot_scenario

        for sc in scenarios:
            plot_paths += plot_scenario([r for r in outcome.results if r.scenario == sc.name], out)
    header = "Scenarios: " + ", ".join(f"`{sc.file}`" for sc in scenarios)
    report.write_markdown(rows, out / "results.md", header=header, failures=failures, plots=plot_paths)
    if not args.quiet:
        sys.stdout.write(report.tables(rows) + "\n")
    err.write(f"redctl compare: {len(rows)} rows -> {out / 'results.csv'}, {out / 'results.md'}, "
              f"{len(plot_paths)} plots\n")
    if failures:
        err.write("redctl compare: failed: " + "; ".join(failures) + "\n")
        return EXIT_SCENARIO_ERROR
    mismatches = [f"{r['scenario']}/{r['method']}" for r in rows if r.get("expected") and not r.get("expected_ok")]
    if mismatches:
        err.write("redctl compare: expected values not matched: " + ", ".join(mismatches) + "\n")
        return EXIT_MISMATCH
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry: ``python -m controller.compare.cli SCENARIO...``."""
    parser = argparse.ArgumentParser(prog="redctl compare", description=__doc__.split("\n\n")[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
