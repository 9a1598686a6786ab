"""A fixed-rate loop with absolute deadlines on ``time.perf_counter``.

Deadline k is ``t0 + k * period``: errors do not accumulate. :meth:`RateClock.wait` sleeps
until shortly before the deadline, then spins for the rest (``time.sleep`` overshoots by tens
of microseconds); the spin calls ``os.sched_yield``, which releases the GIL, so other Python
threads (e.g. a client's zenoh callbacks in the same process) run during it instead of
waiting for the interpreter's switch interval. An ``idle`` callable given to
:meth:`RateClock.wait` uses the slack before that (the node validates queued inputs there).
When the loop arrives after its deadline the cycle is a *deadline miss*; when
it is more than a whole period late the missed slots are skipped (counted) instead of run back
to back.

:func:`frozen_heap` keeps the cyclic garbage collector's full collections off a running loop:
a full (generation 2) collection walks every tracked object of the process while every thread
waits, and a loop that allocates a little each cycle triggers one now and then. Measured on a
2-core AMD EPYC VM: 32 ms for the 56,000 objects of ``redctl serve config/panda.yaml`` (32
periods at 1 kHz), 200-370 ms in the test suite's process (the node's state timeout is 100 ms).

:func:`fine_timer_slack` makes the loop thread's sleeps end on time: Linux lets a sleep of a
normal thread end up to its *timer slack* late (50 us by default, to batch wake-ups), so a
``time.sleep(50e-6)`` took 115 us p50 on a 2-core AMD EPYC VM, 63 us with a slack of 1 us.
"""

from __future__ import annotations

import ctypes
import gc
import math
import os
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from controller.errors import InputError


class RateClock:
    """Absolute-deadline pacing of a loop at ``rate_hz``.

    Args:
        rate_hz: loop rate [Hz], > 0.
        spin_s: how long before a deadline sleeping gives way to spinning [s].
    """

    #: the loop thread's timer slack while the node runs [ns] (:func:`fine_timer_slack`);
    #: None: the system's (this clock spins the last ``spin_s`` before each deadline anyway,
    #: and a shorter overshoot of its one sleep a period would only lengthen the spin)
    timer_slack_ns: int | None = None
    #: an expected gap between two commands this close to the period (a fraction of it)
    #: counts as a whole period in the node's acceleration step (its ``step_length``): the
    #: send is held to a period after the last, so the jitter of the cycles around the
    #: deadlines changes no command
    step_slack = 0.1

    def __init__(self, rate_hz: float, *, spin_s: float = 2e-4) -> None:
        rate_hz = float(rate_hz)
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise InputError("rate_hz", "a finite number > 0 [Hz]", rate_hz)
        if not (math.isfinite(spin_s) and spin_s >= 0.0):
            raise InputError("spin_s", "a finite number >= 0 [s]", spin_s)
        self.rate_hz = rate_hz
        self.period = 1.0 / rate_hz
        self.spin_s = float(spin_s)
        self.deadline_misses = 0
        self.skipped_cycles = 0
        self.cycles = 0
        #: how long the last :meth:`send_time_ns` waited [s] (always 0 here)
        self.held_s = 0.0
        #: the least time the coming command's send is held after the last send [s] (0 here)
        self.min_gap_s = 0.0
        self._t0 = time.perf_counter()
        self._k = 0
        self._wakes: deque[float] = deque(maxlen=int(min(max(rate_hz, 2.0), 10_000)) + 1)

    def start(self) -> float:
        """(Re)start the schedule now; returns the first deadline (= now) [s]."""
        self._t0 = time.perf_counter()
        self._k = 0
        self._wakes.clear()
        self._wakes.append(self._t0)
        return self._t0

    @property
    def next_deadline(self) -> float:
        """The deadline :meth:`wait` will wait for [s, perf_counter]."""
        return self._t0 + (self._k + 1) * self.period

    def wait(self, idle: Callable[[float], None] | None = None, *,
             stop: Callable[[], bool] | None = None) -> float:
        """Block until the next deadline; returns that deadline [s, perf_counter].

        Args:
            idle: called first, when the deadline is still ahead, with the time by which it
                must return (the deadline less ``spin_s`` and a margin of a tenth of the
                period) [s, perf_counter]: work that may use the slack of the period.
            stop: not needed here (the wait ends within a period anyway); accepted so that
                the node's loop calls every trigger alike
                (:class:`controller.node.trigger.StateTrigger` checks it).
        """
        if idle is not None:
            limit = self._t0 + (self._k + 1) * self.period - self.spin_s - 0.1 * self.period
            if time.perf_counter() < limit:
                idle(limit)
        self._k += 1
        deadline = self._t0 + self._k * self.period
        now = time.perf_counter()
        if now > deadline:
            self.deadline_misses += 1
            late = int((now - deadline) / self.period)
            if late > 0:  # more than a period behind: skip the slots already gone
                self.skipped_cycles += late
                self._k += late
                deadline += late * self.period
        else:
            rest = deadline - now - self.spin_s
            if rest > 0.0:
                time.sleep(rest)
            while time.perf_counter() < deadline:
                os.sched_yield()  # releases the GIL: other threads are not held off
        self.cycles += 1
        self._wakes.append(time.perf_counter())
        return deadline

    def send_time_ns(self) -> int:
        """The stamp of a command about to be sent [ns, time.time_ns].

        No wait: the deadlines pace the loop.
        """
        return time.time_ns()

    def achieved_rate(self) -> float:
        """Cycles per second over the last second or so [Hz] (0.0 before two cycles)."""
        if len(self._wakes) < 2:
            return 0.0
        span = self._wakes[-1] - self._wakes[0]
        return (len(self._wakes) - 1) / span if span > 0.0 else 0.0


_heap_lock = threading.Lock()
_heap_depth = 0  # loops inside frozen_heap() now (a node and a simulator may share a process)
_heap_ours = False  # whether the outermost of them froze the heap (and so unfreezes it)


@contextmanager
def frozen_heap(enabled: bool = True) -> Iterator[None]:
    """Exempt the objects that exist on entry from the cyclic garbage collector in the body.

    ``gc.freeze()`` moves every object tracked now into a permanent generation that
    collections do not walk, so a full collection while the body runs walks only what was
    made since (the loop's own few objects): milliseconds become microseconds. On exit of the
    outermost body ``gc.unfreeze()`` gives them back to the oldest generation, so garbage
    among them is collected later and nothing leaks. Nested and concurrent bodies (a node and
    a simulator in one process) share one freeze; a heap another part of the program froze
    before is left frozen.

    Args:
        enabled: False makes this a no-op (``NodeOptions.freeze_heap``).
    """
    global _heap_depth, _heap_ours
    if not enabled:
        yield
        return
    with _heap_lock:
        if _heap_depth == 0:
            _heap_ours = gc.get_freeze_count() == 0
            gc.freeze()
        _heap_depth += 1
    try:
        yield
    finally:
        with _heap_lock:
            _heap_depth -= 1
            if _heap_depth == 0 and _heap_ours:
                gc.unfreeze()


#: Linux's prctl options that set and read the calling thread's timer slack [ns]
PR_SET_TIMERSLACK, PR_GET_TIMERSLACK = 29, 30


@contextmanager
def fine_timer_slack(slack_ns: int | None = 1000) -> Iterator[None]:
    """Set the calling thread's timer slack to ``slack_ns`` [ns] in the body (Linux only).

    The slack is how late the kernel may end a sleep of the thread; the previous one is
    restored on exit. With ``slack_ns`` None, elsewhere (no ``prctl``), or when the call
    fails, a no-op.
    """
    prctl = None
    if slack_ns is not None and sys.platform.startswith("linux"):
        try:
            prctl = ctypes.CDLL(None, use_errno=True).prctl
        except (OSError, AttributeError):
            prctl = None
    previous = prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0) if prctl is not None else -1
    if previous <= 0 or prctl(PR_SET_TIMERSLACK, int(slack_ns), 0, 0, 0) != 0:
        yield
        return
    try:
        yield
    finally:
        prctl(PR_SET_TIMERSLACK, previous, 0, 0, 0)
