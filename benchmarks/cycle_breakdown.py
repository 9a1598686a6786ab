"""Time each stage of one control cycle (target, FK, tasks, box, method, guard) on its own.

Usage: ``.venv/bin/python benchmarks/cycle_breakdown.py [--case panda_3level] [--method hqp]
[--backend daqp] [--repeat 3000]``. See :mod:`controller.bench.breakdown`.
"""

from __future__ import annotations

import argparse
import sys

from controller.bench.breakdown import (
    breakdown,
    evaluate_split,
    format_breakdown,
    problem_named,
    sequence_split,
)
from controller.blas import limit_blas_threads


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default="panda_3level")
    parser.add_argument("--method", default="hqp")
    parser.add_argument("--backend", default=None)
    parser.add_argument("--repeat", type=int, default=3000)
    args = parser.parse_args(argv)
    limit_blas_threads(1)
    options = {"backend": args.backend} if args.backend else {}
    stages = breakdown(problem_named(args.case), args.method, options, repeat=args.repeat)
    label = f"{args.method}[{args.backend}]" if args.backend else args.method
    print(format_breakdown(f"{args.case}, {label}: each stage alone (best of 3 rounds)", stages))
    print()
    split = sequence_split(problem_named(args.case), args.method, options, cycles=args.repeat)
    print(format_breakdown(f"{args.case}, {label}: stages inside closed-loop cycles", split))
    print()
    split = evaluate_split(problem_named(args.case), args.method, options, cycles=args.repeat)
    print(format_breakdown(f"{args.case}, {label}: Stack.evaluate opened, inside cycles", split))
    return 0


if __name__ == "__main__":
    sys.exit(main())
