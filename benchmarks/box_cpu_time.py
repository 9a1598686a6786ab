"""Thread CPU time per cycle of the box-free and box-active loops of ``redctl bench`` (not a test).

The rows of ``scaling_n`` / ``scaling_n_box`` (planar nR chains, 3 levels, hqp + daqp, box
free and |qdot| <= 0.05 rad/s) and of the 3-level Panda (box free and |qdot| <= 0.3 rad/s),
each cycle timed with ``time.thread_time`` (the CPU time of this thread: a cycle preempted by
another process on a shared machine is not charged the wait, unlike the wall clock of
``redctl bench``). Prints p50 / mean / p99 [us] and, per chain, the ratios box active / box
free.

Usage (compare two checkouts back to back: run it from each, ``python -m`` imports the
current directory first)::

    cd <checkout> && PYTHONPATH=. .venv/bin/python benchmarks/box_cpu_time.py [--cycles 2000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from controller.bench.cases import (
    PLANAR_TIGHT_VELOCITY,
    SCALING_N,
    TIGHT_VELOCITY,
    panda_problem,
    planar_problem,
)
from controller.blas import limit_blas_threads


def _times(problem, cycles: int, warmup: int) -> np.ndarray:
    """CPU time of each of ``cycles`` cycles [us] after ``warmup`` untimed ones."""
    loop = problem.loop("hqp", {"backend": "daqp"})
    for _ in range(warmup):
        loop.cycle()
    out = np.empty(cycles)
    clock = time.thread_time
    for i in range(cycles):
        t0 = clock()
        loop.cycle()
        out[i] = clock() - t0
    return out * 1e6


def _stats(t: np.ndarray) -> tuple[float, float, float]:
    return float(np.median(t)), float(t.mean()), float(np.percentile(t, 99))


def main(argv: list[str] | None = None) -> int:
    """Print the table (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=2000)
    parser.add_argument("--warmup", type=int, default=200)
    args = parser.parse_args(argv)
    limit_blas_threads(1)
    print(f"{'case':<16} {'p50 us':>8} {'mean us':>8} {'p99 us':>8}   box / free: p50 mean p99")
    for n in SCALING_N:
        free = _stats(_times(planar_problem(n, 3), args.cycles, args.warmup))
        box = _stats(_times(planar_problem(n, 3, velocity_limit=PLANAR_TIGHT_VELOCITY),
                            args.cycles, args.warmup))
        print(f"{f'planar_n{n}':<16} {free[0]:8.1f} {free[1]:8.1f} {free[2]:8.1f}")
        ratios = " ".join(f"{b / f:.2f}" for b, f in zip(box, free))
        print(f"{f'planar_n{n}_box':<16} {box[0]:8.1f} {box[1]:8.1f} {box[2]:8.1f}   {ratios}")
    for name, problem in (("panda_3level", panda_problem(3)),
                          ("panda_3level_box", panda_problem(3, velocity_limit=TIGHT_VELOCITY))):
        s = _stats(_times(problem, args.cycles, args.warmup))
        print(f"{name:<16} {s[0]:8.1f} {s[1]:8.1f} {s[2]:8.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
