"""Hand-run timing of hqp on Panda-like problems, per QP backend (not a test).

Problems: 7 joints; a 6-row pose equality, a 3-row elbow position equality and a 7-row posture
equality (the 3-level stack), or the pose level and the posture only (1 level + posture),
plus a box. Each sequence drifts slowly (as in a 1 kHz loop, so warm starts are realistic);
the "active" sequences ask for velocities large enough that joint bounds are active.

Usage::

    .venv/bin/python benchmarks/hqp_micro.py [--cycles 2000] [--backends daqp proxqp ...]

Prints p50/p99 [us] of one ``hqp`` call per backend and problem (best of ``--repeat`` passes, to
damp the noise of a shared machine), the share of calls that needed at least one QP, and
(once) the cost of building the three Level objects.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from controller import Box, Level
from controller.bench.cli import stdout_to_stderr
from controller.methods.hqp import hqp
from controller.qp import installed_backends

N = 7


def sequence(cycles: int, *, active: bool, levels: int, seed: int) -> list[tuple[list, Box]]:
    """A slowly drifting sequence of Panda-like stacks."""
    rng = np.random.default_rng(seed)
    J1 = rng.standard_normal((6, N)) * 0.5
    J2 = rng.standard_normal((3, N)) * 0.4
    d1 = rng.standard_normal((6, N)) * 0.5
    d2 = rng.standard_normal((3, N)) * 0.4
    gain = 1.5 if active else 0.15
    limits = np.array([2.0, 2.0, 2.0, 2.0, 2.5, 2.5, 2.5])
    out = []
    for k in range(cycles):
        t = k * 1e-3
        A1 = J1 + 0.2 * np.sin(3.0 * t) * d1
        A2 = J2 + 0.2 * np.cos(2.0 * t) * d2
        v1 = gain * np.array([np.sin(t + i) for i in range(6)])
        v2 = 0.5 * gain * np.array([np.cos(2 * t + i) for i in range(3)])
        post = 0.3 * np.array([np.sin(0.5 * t + i) for i in range(N)])
        stack = [Level(A1, v1, name="pose")]
        if levels == 3:
            stack.append(Level(A2, v2, name="elbow"))
        stack.append(Level(np.eye(N), post, name="posture"))
        out.append((stack, Box.symmetric(limits)))
    return out


def time_calls(problems: list, backend: str) -> tuple[np.ndarray, float]:
    """Per-call wall time [us] (after a warm-up pass) and the share of calls with a QP."""
    for stack, box in problems[:50]:
        hqp(stack, box, backend=backend)
    times = np.empty(len(problems))
    with_qp = 0
    for i, (stack, box) in enumerate(problems):
        t0 = time.perf_counter()
        sol = hqp(stack, box, backend=backend)
        times[i] = time.perf_counter() - t0
        with_qp += bool(sol.info["qp_levels"])
    return times * 1e6, with_qp / len(problems)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=2000)
    parser.add_argument("--backends", nargs="*", default=installed_backends())
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=3,
                        help="passes per case; the best p50/p99 is shown (shared-machine noise)")
    args = parser.parse_args(argv)
    cases = [(f"{lv} level{'s' if lv > 1 else ''} + box, {kind}", lv, kind == "active")
             for lv in (3, 1) for kind in ("free", "active")]
    print(f"{'problem':34s} {'backend':9s} {'p50 us':>8s} {'p99 us':>8s} {'QP share':>9s}")
    for label, lv, active in cases:
        problems = sequence(args.cycles, active=active, levels=lv, seed=args.seed)
        for backend in args.backends:
            with stdout_to_stderr():  # OSQP's C code prints "Polishing not needed" on fd 1
                runs = [time_calls(problems, backend) for _ in range(max(1, args.repeat))]
            p50 = min(np.percentile(t, 50) for t, _ in runs)
            p99 = min(np.percentile(t, 99) for t, _ in runs)
            print(f"{label:34s} {backend:9s} {p50:8.1f} {p99:8.1f} {runs[0][1]:9.0%}")
    rng = np.random.default_rng(1)
    A1, A2 = rng.standard_normal((6, N)), rng.standard_normal((3, N))
    b1, b2, p = rng.standard_normal(6), rng.standard_normal(3), rng.standard_normal(N)
    eye = np.eye(N)
    t = []
    for _ in range(2000):
        t0 = time.perf_counter()
        Level(A1, b1), Level(A2, b2), Level(eye, p)
        t.append(time.perf_counter() - t0)
    print(f"building the 3 Level objects (caller side): p50 {np.percentile(t, 50) * 1e6:.1f} us")


if __name__ == "__main__":
    main()
