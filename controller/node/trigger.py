"""What starts a node cycle: the fixed clock, or each new joint state (``node.trigger``).

``clock`` (:class:`~controller.node.clock.RateClock`): a cycle at every deadline
``t0 + k / rate``; a state waits for the next one (half a period on average).

``state`` (:class:`StateTrigger`): a new joint state starts a cycle at once. The states
still wait in zenoh's own FIFO channel (no Python runs in zenoh's threads: a Python callback
per sample costs the loop an interpreter-lock handover per sample, and a flood of 5,000 bad
states/s then took the rate from 972 to 440 Hz in tests/test_node_flood.py); between cycles
the loop looks at that queue every ``poll_s`` (plus the sleep's overshoot: 10-15 us, the
node's loop thread running with a timer slack of :attr:`StateTrigger.timer_slack_ns`; 65 us
with Linux's default of 50 us) until the next clock tick:

- a new, valid, fresh state since the last cycle: the cycle runs now. At most one cycle is in
  flight (the loop is one thread). Its command waits, just before the publish, for a token of
  a bucket filled at one per period (:meth:`StateTrigger.send_time_ns`; at most
  :data:`BURST` in store): a flood of states cannot raise the command rate above ``rate``
  (over any window, plus :data:`BURST` commands), yet states that come once a period never
  queue behind a late cycle (the burst catches up);
- a tick (``t0 + k / rate``) with a stale or missing state: a cycle runs, the node's stop
  ramp (the watchdog runs on the clock, as with ``clock``), its command sent no sooner than a
  whole period after the last one; with a fresh state a tick runs nothing.

The acceleration rule is the clock trigger's: each command within ``a_max * h`` of the last,
``h <= period`` a time the two sends are at least apart, chosen by the node before the solve
and built into the controller's box (:mod:`controller.node.node`, ``step_length``): the
catch-up after a late cycle (at most :data:`BURST` commands closer than a period, as the clock
trigger after a deadline miss) gets a shorter step. Unlike the clock trigger, the state
trigger does not round an expected gap just short of a period up to it
(:attr:`StateTrigger.step_slack` = 0): with states exactly a period apart, that rounding held
each answer until a whole period after the last, so no answer came earlier than the one
before (a ratchet up to the slowest recent cycle, until a gap fell below 0.9 of the period):
hold p50 16-28 us, mean 29-37 us at 1 kHz (2-core AMD EPYC VM). The step is then ``h`` = the
expected gap, the command held only by that estimate's error. :attr:`min_gap_s` tells the
node when the send is held to a period after the last (a stop-ramp tick). Clipping the
command to ``a_max * elapsed`` after the solve was tried first and dropped: the box, built
for a whole period, then no longer held the clipped command (guard rejections, braking short of the braking rule's),
and clipping by the jitter of ``elapsed`` around the period took ``redctl demo``'s tracking
error from 0.5 to 3 mm.

Counters (``deadline_misses``, ``skipped_cycles`` of the status): a *deadline miss* is a
command sent more than one period after its cycle became due (its state taken from zenoh's
queue, or its tick); a tick cycle more than a period late skips the ticks already gone
(counted).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable

from controller.errors import UnknownNameError
from controller.node import TRIGGERS
from controller.node.clock import RateClock

#: the most commands the state trigger sends back to back (its token bucket's size): enough
#: for the answers to catch up after a cycle up to two periods late
BURST = 3
#: how long the state trigger's loop sleeps between two looks at zenoh's queue [s] (plus the
#: sleep's overshoot: see the module's docstring)
POLL_S = 5e-5
#: answers of the node's state predicate (``state_is(now)``)
NEW, FRESH, STALE = "new", "fresh", "stale"


class StateTrigger(RateClock):
    """Cycles on each new joint state, at most one per period; the clock runs the watchdog.

    Args:
        rate_hz: the node's rate [Hz]: the minimum period between commands is ``1 / rate_hz``.
        state_is: ``state_is(now)`` [s, perf_counter] -> :data:`NEW` (a valid, fresh state no
            cycle used yet), :data:`FRESH` or :data:`STALE` (stale or none): the node's view.
        spin_s: how long before a tick or a send time sleeping gives way to spinning [s].
        poll_s: how long the loop sleeps between two looks at zenoh's queue [s].
        budget_s: the longest each look at the inputs may validate (the ``idle`` callable of
            :meth:`wait`) [s] (default: a fifth of the period).
    """

    #: expected gaps are taken as they are (no rounding up to the period: see the module's
    #: docstring)
    step_slack = 0.0
    #: the polls' sleeps end on time: 10-15 us late instead of 65 us
    timer_slack_ns = 1000

    def __init__(self, rate_hz: float, *, state_is: Callable[[float], str],
                 spin_s: float = 2e-4, poll_s: float = POLL_S,
                 budget_s: float | None = None) -> None:
        super().__init__(rate_hz, spin_s=spin_s)
        self._state_is = state_is
        self._budget = 0.2 * self.period if budget_s is None else float(budget_s)
        self._period_ns = math.ceil(self.period * 1e9)
        self.poll_s = float(poll_s)
        self._due: float | None = None  # when the coming cycle became due [s, perf_counter]
        self._sent = -math.inf  # the last send [s, perf_counter]
        self._tat_ns = 0  # the token bucket's theoretical arrival time [ns, time.time_ns]
        self.state_cycles = 0  # cycles started by a state
        self.tick_cycles = 0  # cycles started by a tick (stale state: the stop ramp)
        self.held_s = 0.0  # how long the last send waited for the rate limit [s]
        self._tick = False  # the coming (or last) cycle is a tick's

    # -------------------------------------------------------------- the loop's side
    def wait(self, idle: Callable[[float], None] | None = None, *,
             stop: Callable[[], bool] | None = None) -> float:
        """Block until a cycle is due; returns when it became due [s, perf_counter].

        Args:
            idle: takes and validates the queued inputs until the time it is given [s,
                perf_counter] (the node's ``_take_inputs``); called at each look, every
                ``poll_s``.
            stop: returns True when the loop should end: checked at each tick, so a stopped
                loop returns within a period even while no cycle is due.
        """
        while True:
            if idle is not None:  # take zenoh's queue (a poll: no Python in zenoh's threads)
                idle(time.perf_counter() + self._budget)
            now = time.perf_counter()
            if self._state_is(now) == NEW:
                self._due = now
                self.state_cycles += 1
                self._tick = False
                self.min_gap_s = 0.0
                break
            deadline = self.next_deadline
            if now >= deadline:  # a tick: the watchdog's turn
                late = int((now - deadline) / self.period)
                self._k += 1 + late
                deadline += late * self.period
                if self._state_is(now) == STALE or (stop is not None and stop()):
                    self.skipped_cycles += late  # ticks gone by while the loop was late
                    self._tick = True
                    self.min_gap_s = self.period  # the stop ramp's sends: a period apart
                    self._due = deadline
                    self.tick_cycles += 1
                    break
                self._tick = False
                continue
            if deadline - now > self.spin_s:
                time.sleep(self.poll_s)
            else:
                os.sched_yield()  # releases the GIL
        self.cycles += 1
        self._wakes.append(time.perf_counter())
        return self._due

    def send_time_ns(self) -> int:
        """Wait until the command may be sent; its stamp [ns, time.time_ns].

        The rate limit is a token bucket on the stamp clock (the GCRA form, in integer ns):
        one token per period ``T``, at most :data:`BURST` kept, one per command. So ``k + 1``
        consecutive commands span at least ``(k + 1 - BURST) T``: over any window the rate is
        at most ``1 / T`` plus ``BURST`` commands. The burst lets the answers catch up after
        a late cycle; with no burst, states that come exactly once a period would wait ever
        after once a cycle ran late (the lateness is never given back). The wait is bounded
        by a period on ``time.perf_counter`` should the wall clock be set back.
        """
        begin = time.perf_counter()
        if self._tick:  # the stop ramp's steps are whole periods apart
            rest = self._sent + self.period - begin - self.spin_s
            if rest > 0.0:
                time.sleep(rest)
            while time.perf_counter() < self._sent + self.period:
                os.sched_yield()
        stamp = time.time_ns()
        allowed = self._tat_ns - (BURST - 1) * self._period_ns
        if stamp < allowed:
            cap = begin + self.period
            rest = (allowed - stamp) * 1e-9 - self.spin_s
            if rest > 0.0:
                time.sleep(rest)
            while (stamp := time.time_ns()) < allowed and time.perf_counter() < cap:
                os.sched_yield()  # releases the GIL
            if stamp < allowed:  # the wall clock went back: start the bucket again
                self._tat_ns = stamp
        self._tat_ns = max(self._tat_ns, stamp) + self._period_ns
        now = time.perf_counter()
        if self._due is not None and now - self._due > self.period:
            self.deadline_misses += 1
        self._due = None
        self._sent = now
        self.held_s = now - begin
        return stamp


def make_clock(trigger: str, rate_hz: float, *, spin_s: float,
               state_is: Callable[[float], str]) -> RateClock:
    """The node's clock for ``trigger`` (one of :data:`controller.node.TRIGGERS`)."""
    if trigger == "clock":
        return RateClock(rate_hz, spin_s=spin_s)
    if trigger == "state":
        return StateTrigger(rate_hz, state_is=state_is, spin_s=spin_s)
    raise UnknownNameError("node trigger", trigger, TRIGGERS)
