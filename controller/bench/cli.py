"""``redctl bench [--cycles N] [--warmup W] [--only NAME[,NAME]] [--json | --markdown]``.

Times closed control loops (one cycle = target in, FK + Jacobians, stack evaluation, solve,
guard, integration) and prints one table per bench, the redctl / pink ratios and the growth
laws; with ``--json`` one JSON object per row and line instead (keys: bench, name, method,
backend, n, levels, cycle_us_p50, cycle_us_p99, cycle_us_max, cycle_us_mean, cycles, warmup,
na, and the loop's statuses / fallbacks / tracking error). Progress goes to stderr.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import math
import os
import platform
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from controller.bench.harness import DEFAULT_WARMUP, MIN_CYCLES
from controller.bench.report import format_markdown, format_report
from controller.bench.run import BENCHES, run_benches, select
from controller.blas import blas_threads, limit_blas_threads

HELP = "time the control cycle of every method, backend, size and the pink peer"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``bench`` arguments to ``parser``."""
    parser.add_argument("--cycles", type=int, default=MIN_CYCLES, metavar="N",
                        help="timed cycles per case (default %(default)s; fewer is a smoke run, "
                             "not a measurement)")
    parser.add_argument("--warmup", type=int, default=DEFAULT_WARMUP, metavar="W",
                        help="untimed warm-up cycles per case (default %(default)s)")
    parser.add_argument("--only", default=None, metavar="NAME",
                        help="comma-separated benches to run: " + ", ".join(BENCHES))
    out = parser.add_mutually_exclusive_group()
    parser.add_argument("--save", default=None, metavar="FILE",
                        help="also write the rows to FILE, one JSON object per line (as --json)")
    out.add_argument("--json", action="store_true",
                     help="one JSON object per row and line on stdout instead of the tables")
    out.add_argument("--markdown", action="store_true",
                     help="Markdown tables on stdout (as in docs/performance.md)")
    parser.add_argument("--blas-threads", type=int, default=1, metavar="T",
                        help="OpenBLAS threads while timing (default %(default)s, as a control "
                             "loop runs; 0 leaves the libraries' default)")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")


def machine() -> dict[str, Any]:
    """Where the numbers were measured: cores, CPU model, Python."""
    cpu = platform.processor() or ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f
                        if line.startswith("model name")), cpu)
    except OSError:
        pass
    threads = sorted(set(blas_threads().values()))
    return {"nproc": os.cpu_count(), "cpu": cpu, "python": platform.python_version(),
            "date": time.strftime("%Y-%m-%d %H:%M"),
            "blas_threads": ",".join(map(str, threads)) or "?", "kernels": compiled_kernels()}


def compiled_kernels() -> str:
    """Which hot paths run compiled (setup.py builds them where a C compiler is found)."""
    from controller import cycle_kernel
    from controller.collision import scene as collision
    from controller.methods import hqp, sns

    names = [name for name, module in (("hqp", hqp), ("sns", sns), ("collision", collision))
             if module.COMPILED_KERNEL]
    names += ["cycle"] if cycle_kernel.COMPILED else []
    return "compiled kernels: " + (", ".join(names) if names else "none (Python references)")


@contextlib.contextmanager
def stdout_to_stderr() -> Iterator[None]:
    """Send file descriptor 1 to stderr for the duration of the ``with`` block.

    Solver libraries that print from C, e.g. OSQP's polishing notes, must not mix with the
    tables or the JSON lines.
    """
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        yield
    finally:
        sys.stdout.flush()
        _flush_c_stdio()
        os.dup2(saved, 1)
        os.close(saved)


def _flush_c_stdio() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


def _finite(value: Any) -> Any:
    """JSON-safe copy: NaN / inf floats become None, numpy scalars plain numbers."""
    if isinstance(value, dict):
        return {str(k): _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def run(args: argparse.Namespace) -> int:
    """Run ``redctl bench``; exit code 0, or 2 for bad arguments (raised as InputError)."""
    from controller.errors import InputError

    if args.cycles < 1:
        raise InputError("--cycles", "an integer >= 1", args.cycles)
    if args.warmup < 0:
        raise InputError("--warmup", "an integer >= 0", args.warmup)
    if args.blas_threads < 0:
        raise InputError("--blas-threads", "an integer >= 0", args.blas_threads)
    names = select(args.only)
    if args.blas_threads > 0:
        limit_blas_threads(args.blas_threads)
    progress = None if args.quiet else (lambda msg: print(f"  {msg}", file=sys.stderr,
                                                          flush=True))
    t0 = time.perf_counter()
    with stdout_to_stderr():
        rows = run_benches(names, cycles=args.cycles, warmup=args.warmup, progress=progress)
    wall = time.perf_counter() - t0
    lines = [json.dumps(_finite(row.as_dict()), allow_nan=False) for row in rows]
    if args.save:
        Path(args.save).write_text("".join(line + "\n" for line in lines), encoding="utf-8")
    if args.json:
        print("\n".join(lines))
        return 0
    info = machine()
    if args.markdown:
        print(f"Measured {info['date']}: {info['nproc']} cores, {info['cpu']}, Python "
              f"{info['python']}, BLAS threads {info['blas_threads']}, {info['kernels']}; "
              f"whole run {wall:.1f} s.\n")
        print(format_markdown(rows))
        return 0
    print(f"redctl bench {info['date']}: {info['nproc']} cores, {info['cpu']}, "
          f"Python {info['python']}, BLAS threads {info['blas_threads']}, {info['kernels']}; "
          f"{wall:.1f} s")
    if args.cycles < MIN_CYCLES:
        print(f"note: {args.cycles} cycles per case (< {MIN_CYCLES}): a smoke run, not a "
              "measurement")
    print()
    print(format_report(rows))
    return 0
