"""Timing of closed control loops: warm-up, then per-cycle ``perf_counter_ns`` with gc disabled.

A *loop* is any object with ``cycle() -> Any`` (one full control cycle: target in, FK +
Jacobians, stack evaluation, solve, guard, integration of q) and ``observe(result) -> None``
(book-keeping on the cycle's result, called *outside* the timed region) and
``summary() -> dict`` (what the loop saw: statuses, fallbacks, tracking error).

Times are wall-clock per cycle in microseconds; percentiles by linear interpolation
(``numpy.percentile``).
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from controller.errors import InputError

#: smallest number of timed cycles :func:`time_loop` accepts by default (``redctl bench``)
MIN_CYCLES = 2000
#: default number of untimed warm-up cycles
DEFAULT_WARMUP = 200


class Loop(Protocol):
    """A closed control loop the harness can time."""

    def cycle(self) -> Any:
        """Run one full control cycle; return whatever :meth:`observe` wants to see."""

    def observe(self, result: Any) -> None:
        """Book-keeping on a cycle's result (not timed)."""

    def reset_stats(self) -> None:
        """Forget what :meth:`observe` saw (called once, after the warm-up)."""

    def summary(self) -> dict[str, Any]:
        """JSON-ready facts about the timed cycles (statuses, fallbacks, errors)."""


@dataclass(frozen=True)
class Timing:
    """Per-cycle wall-clock statistics [us] over ``cycles`` timed cycles after ``warmup``."""

    cycles: int
    warmup: int
    p50_us: float
    p99_us: float
    max_us: float
    mean_us: float

    @classmethod
    def from_ns(cls, samples_ns: Any, *, warmup: int) -> Timing:
        """Statistics of per-cycle durations given in nanoseconds."""
        us = np.asarray(samples_ns, dtype=float) / 1e3
        if us.size == 0:
            raise InputError("timing samples", "at least one sample", "none")
        p50, p99 = np.percentile(us, [50.0, 99.0])
        return cls(cycles=int(us.size), warmup=int(warmup), p50_us=float(p50),
                   p99_us=float(p99), max_us=float(us.max()), mean_us=float(us.mean()))


def time_loop(loop: Loop, *, cycles: int, warmup: int = DEFAULT_WARMUP,
              min_cycles: int = 1) -> tuple[Timing, dict[str, Any]]:
    """Warm ``loop`` up, then time ``cycles`` cycles one by one.

    The garbage collector is collected once and disabled while timing (restored after), so a
    gc pass does not land in a cycle; the clock is ``time.perf_counter_ns``.

    Args:
        loop: the closed loop (see :class:`Loop`).
        cycles: number of timed cycles, >= ``min_cycles``.
        warmup: untimed cycles first (solver warm start, caches), >= 0.
        min_cycles: lower bound on ``cycles`` (``redctl bench`` uses 1 for smoke tests only).

    Returns:
        (the :class:`Timing`, ``loop.summary()`` after the timed cycles).

    Raises:
        InputError: ``cycles`` or ``warmup`` out of range.
    """
    cycles, warmup = _count(cycles, "cycles", min_cycles), _count(warmup, "warmup", 0)
    for _ in range(warmup):
        loop.observe(loop.cycle())
    loop.reset_stats()
    samples = [0] * cycles
    clock = time.perf_counter_ns
    cycle, observe = loop.cycle, loop.observe
    gc.collect()
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        for i in range(cycles):
            t0 = clock()
            result = cycle()
            samples[i] = clock() - t0
            observe(result)
    finally:
        if was_enabled:
            gc.enable()
    return Timing.from_ns(samples, warmup=warmup), loop.summary()


def time_call(func: Callable[[], Any], *, repeat: int = 2000, warmup: int = DEFAULT_WARMUP
              ) -> Timing:
    """Per-call statistics of a zero-argument function (micro-benchmarks, profiling aids)."""
    return time_loop(_CallLoop(func), cycles=repeat, warmup=warmup)[0]


class _CallLoop:
    def __init__(self, func: Callable[[], Any]) -> None:
        self.cycle = func

    def observe(self, result: Any) -> None:
        return None

    def reset_stats(self) -> None:
        return None

    def summary(self) -> dict[str, Any]:
        return {}


def _count(value: Any, what: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InputError(what, f"an integer >= {minimum}", repr(value))
    return int(value)


@dataclass
class RowKey:
    """What a row of a benchmark table is of: table, case, method / backend and size.

    The fields :class:`BenchRow` and :class:`~controller.bench.cases.Case` (the row to
    measure) share.

    Attributes:
        bench: the table it belongs to (``"panda_pose"``, ``"scaling_n"``, ...).
        name: the case (``"panda_3level"``, ``"planar_n20_L3"``, ...).
        method: redctl method name, or ``"pink"`` for the peer.
        backend: QP backend (hqp, pink), else None.
        n: number of joints.
        levels: number of priority levels (pink: number of weighted tasks).
    """

    bench: str
    name: str
    method: str
    backend: str | None
    n: int
    levels: int


@dataclass
class BenchRow(RowKey):
    """One row of a benchmark table (one case, one method / backend): its key, then the result.

    Attributes:
        timing: the measured :class:`Timing`, or None when not applicable.
        na: why the method cannot run this case (then ``timing`` is None).
        extra: facts about the run (statuses, fallbacks, tracking error, ratios).
    """

    timing: Timing | None = None
    na: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def p50(self) -> float:
        """Median cycle time [us] (NaN when not applicable)."""
        return self.timing.p50_us if self.timing is not None else math.nan

    @property
    def p99(self) -> float:
        """99th-percentile cycle time [us] (NaN when not applicable)."""
        return self.timing.p99_us if self.timing is not None else math.nan

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: the keys of the ``--json`` output (times in us, None when n/a)."""
        t = self.timing
        out: dict[str, Any] = {
            "bench": self.bench, "name": self.name, "method": self.method,
            "backend": self.backend, "n": self.n, "levels": self.levels,
            "cycle_us_p50": None if t is None else round(t.p50_us, 3),
            "cycle_us_p99": None if t is None else round(t.p99_us, 3),
            "cycle_us_max": None if t is None else round(t.max_us, 3),
            "cycle_us_mean": None if t is None else round(t.mean_us, 3),
            "cycles": None if t is None else t.cycles,
            "warmup": None if t is None else t.warmup,
            "na": self.na,
        }
        out.update(self.extra)
        return out
