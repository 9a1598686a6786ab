"""Per-cycle performance benchmarks of redctl's control loop, and the pink peer.

``redctl bench`` (:mod:`controller.bench.cli`) runs the benches of :mod:`controller.bench.run`:
each case is a closed loop (:mod:`controller.bench.loop`: target in, ``Controller.step`` =
FK + Jacobians + stack evaluation + solve + guard, integrate q) timed by
:mod:`controller.bench.harness` (warm-up, then ``perf_counter_ns`` per cycle, gc disabled).
Problems are built in :mod:`controller.bench.cases`; the pink loop is in
:mod:`controller.bench.peer_pink`; tables and power-law fits in :mod:`controller.bench.report`.
See docs/performance.md.
"""

from controller.bench.harness import BenchRow, Timing, time_call, time_loop

__all__ = ["BenchRow", "Timing", "time_call", "time_loop"]
