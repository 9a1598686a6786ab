"""Profile the control cycle of one benchmark case with pyinstrument.

Usage: ``.venv/bin/python benchmarks/profile_cycle.py [--case panda_3level] [--method hqp]
[--backend daqp] [--cycles 5000]`` (or ``-m pyinstrument benchmarks/profile_cycle.py ...``
to use pyinstrument's own options). Prints pyinstrument's call tree of the timed cycles
(warm-up excluded), BLAS pinned to one thread as in ``redctl bench``.
"""

from __future__ import annotations

import argparse
import sys

from controller.bench.cases import panda_problem, planar_problem
from controller.blas import limit_blas_threads


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default="panda_3level",
                        help="panda_pose, panda_3level or planar_n<N>_L<L> (default %(default)s)")
    parser.add_argument("--method", default="hqp")
    parser.add_argument("--backend", default=None)
    parser.add_argument("--cycles", type=int, default=5000)
    parser.add_argument("--warmup", type=int, default=200)
    parser.add_argument("--interval", type=float, default=1e-4, help="sampling interval [s]")
    args = parser.parse_args(argv)
    from pyinstrument import Profiler

    limit_blas_threads(1)
    if args.case == "panda_pose":
        problem = panda_problem(1)
    elif args.case == "panda_3level":
        problem = panda_problem(3)
    else:
        n, levels = args.case.removeprefix("planar_n").split("_L")
        problem = planar_problem(int(n), int(levels))
    options = {"backend": args.backend} if args.backend else {}
    loop = problem.loop(args.method, options)
    for _ in range(args.warmup):
        loop.cycle()
    profiler = Profiler(interval=args.interval)
    profiler.start()
    for _ in range(args.cycles):
        loop.cycle()
    profiler.stop()
    print(profiler.output_text(unicode=False, color=False, show_all=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
