"""The control node: joint states and targets in over zenoh, joint velocity commands out.

One :class:`ControlNode` wraps a :class:`controller.runtime.Controller` and a zenoh session.
Inputs wait in zenoh's own queues (FIFO channels, no Python callback); each cycle first takes
every queued input, decodes and validates it (counting drops) and keeps the latest joint state
and the latest fields of each task target, then runs a controller cycle
(``Controller.cycle``: a :class:`~controller.guard.CycleResult`), re-checks the command with
the same guard (:func:`controller.guard.check_command`: finite, inside the box, within
``a_max * h`` of the last one, below) and publishes it. Keys
(``<ns>`` = namespace, default ``redctl/<robot name>``):

- in  ``<ns>/state/joints``        :class:`~controller.node.wire.JointState`
- in  ``<ns>/target/<task name>``  :class:`~controller.node.wire.Target`
- out ``<ns>/cmd/joint_velocity``  :class:`~controller.node.wire.Command`, every cycle
- out ``<ns>/status``              :class:`~controller.node.wire.Status`, every N cycles
- queryable ``<ns>/config``        the running stack and method as JSON
- liveliness token ``<ns>/alive``

Watchdogs: a joint state older than ``state_timeout`` (or none yet) makes the node ramp the
command to zero within the acceleration bounds (status ``stale_state``); a streamed target
older than ``target_timeout`` is reset (``Controller.reset_target``: zero feedforward).
Staleness is measured on the node's own clock, from the *arrival* of the last accepted state
(``time.perf_counter`` when the loop took it from the queue, at the start of the first cycle
after it reached the process), never from the sender's stamp.

Inputs are checked on arrival (:class:`~controller.node.safety.InputChecker`): malformed,
non-finite, implausible (:mod:`controller.node.plausibility`: joints outside their limits, a
target out of reach, a twist too fast) and out-of-order states are dropped and counted; the
last good input stays in force. If a level's rows still come out non-finite, the targets of
its offending tasks are dropped (``Task.hold``: hold still where they are) and the cycle is
solved again at once, so a target never stops the robot for a cycle.

Every published command is acceleration-continuous: it differs from the previous one by at
most ``a_max * h`` per joint, ``h <= dt`` a time the two publishes are at least apart
(``time.perf_counter``). ``h`` is chosen before the solve (:func:`step_length`) from the
expected gap: the time since the last publish when the cycle starts plus the median compute
time of recent cycles (start to ready), or the least gap the clock holds the send to (the
state trigger's stop ramp: a period). An expected gap of at least ``(1 - STEP_SLACK) dt``
gives ``h = dt`` (the common case: the box, and every command, as before); a shorter one (a
catch-up after a late cycle) gives ``h`` = that gap, at least ``MIN_STEP_FRACTION * dt``. The
command is then held, if it is ready sooner, until ``h`` after the last publish, so the real
gap is never below the ``h`` used. The controller's box is built at that ``h`` (its
acceleration rule above the position rule), the node's final check verifies the step with the
same ``h``, and the stop ramp steps by it.

Python threads: the node runs no Python in zenoh's threads (its inputs are queued in Rust and
taken by the loop), but a program that embeds it may (a client's callbacks, other threads).
They share the interpreter lock: with the default switch interval (5 ms) a thread that wants
the lock while the loop computes waits up to 5 ms, and the loop, once it handed the lock
over, waits as long to get it back. Measured on a 2-core VM with a client in the same process:
``Controller.step`` p99 4 ms instead of 0.5 ms. While :meth:`ControlNode.run` runs it lowers
the switch interval to ``NodeOptions.switch_interval_s`` (default 1e-4 s; None leaves it
alone) and restores it after. It also keeps the garbage collector's full collections off
the loop (``NodeOptions.freeze_heap``, :func:`controller.node.clock.frozen_heap`).
"""

from __future__ import annotations

import json
import os
import struct
import sys
import threading
import time
from collections import deque
from collections.abc import Mapping
from dataclasses import asdict
from typing import Any

import numpy as np
import zenoh

from controller import guard
from controller.errors import InputError, NonFiniteRowsError, RedctlError, UnknownNameError
from controller.guard import CycleResult
from controller.node.clock import RateClock, fine_timer_slack, frozen_heap
from controller.node.entities import DeclaredEntities
from controller.node.keys import Keys
from controller.node.obstacles import ObstacleInput
from controller.node.options import NodeOptions
from controller.node.plausibility import Plausibility
from controller.node.safety import (
    Counters,
    InputChecker,
    StopRamp,
    Watchdog,
    drop_counter_names,
)
from controller.node.trigger import FRESH, NEW, STALE, make_clock
from controller.node.wire import ENCODINGS, Command, Status, finite_or
from controller.ros2.bridge import Ros2Bridge
from controller.ros2.messages import ROS2_DROP_REASONS
from tasks import TASK_TYPES

#: command status while the joint state is stale or missing (the stop ramp runs)
STALE_STATE = "stale_state"
#: command status when the controller's command failed the node's final check (stop ramp)
GUARD_REJECTED = "guard_rejected"
#: command status when ``Controller.step`` raised a RedctlError (stop ramp)
STEP_ERROR = "step_error"
#: the floor of the acceleration rule's step ``h``, as a fraction of the period: a command
#: sent sooner than that after the previous one waits for it (a back-to-back catch-up)
MIN_STEP_FRACTION = 0.05
#: an expected gap this close to the period (a fraction of it) counts as a whole period: the
#: command is held to a period after the last one instead of a shorter acceleration step (the
#: clock trigger's; each trigger has its own, ``step_slack``: 0 for the state trigger)
STEP_SLACK = RateClock.step_slack
#: cycles whose compute time (start -> ready to send) gives the median added to the time since
#: the last publish in the acceleration step ``h`` (the median is renewed every as many cycles)
LEAD_WINDOW = 16
#: zenoh's queue of each input key, and the most inputs the node holds unvalidated: samples
#: beyond that are dropped by zenoh before the node sees them (not counted). The node
#: validates ~20,000 malformed inputs per second beside a 1 kHz loop on a slow 2-core VM
INPUT_QUEUE = 4096
STATE, TARGET = 0, 1  # the kinds of input in the backlog
#: backlog inputs validated by each take of inputs even when its time is up (one validation
#: of at most MAX_PAYLOAD_BYTES): the backlog drains even when no cycle has slack
MIN_BACKLOG_PER_CALL = 1
#: counters of the node besides the input drop counters
NODE_COUNTERS: tuple[str, ...] = (
    "cycles", "commands", "stale_cycles", "target_applied", "target_timeouts", "target_holds",
    "fallbacks", "guard_rejected", "step_errors", "publish_errors", "deadline_misses",
    "skipped_cycles", "bound_conflicts",
)


class ControlNode(DeclaredEntities):
    """The streaming controller: declares its zenoh entities at construction.

    Args:
        controller: a :class:`controller.runtime.Controller` (``n``, ``dt``, ``stack``,
            ``cycle``, ``set_checked_target``, ``reset_target``).
        session: an open zenoh session (not closed by the node).
        options: keys, wire format, timeouts.
        description: extra JSON-ready data served on ``<ns>/config`` (e.g. the raw YAML).
        record: number of cycle compute times kept for :meth:`stats` (0: none).
        ros2: :class:`controller.ros2.options.Ros2Options` to speak ROS 2 over rmw_zenoh in the
            same session as well (:class:`controller.ros2.bridge.Ros2Bridge`), or None.

    The loop rate is ``1 / controller.dt``: the controller's acceleration-shaped bounds and
    the node's stop ramp both assume that period.
    """

    def __init__(self, controller: Any, session: zenoh.Session, options: NodeOptions, *,
                 description: Mapping[str, Any] | None = None, record: int = 0,
                 ros2: Any = None) -> None:
        self.controller = controller
        self.session = session
        self.options = options
        self.keys = Keys(options.namespace)
        stack = controller.stack
        self.n = int(controller.n)
        self.dt = float(controller.dt)
        self.rate_hz = 1.0 / self.dt
        self.ramp = StopRamp(stack.acceleration_limits, self.dt)
        a = np.asarray(self.ramp.acceleration_limits, dtype=float)
        #: largest change of a joint velocity between two commands [rad/s]; None: no limit
        self._max_step = a * self.dt if np.isfinite(a).any() else None
        self._a = a
        self._h_min = MIN_STEP_FRACTION * self.dt
        self._sent_at = -float("inf")  # the last publish [s, perf_counter]
        self._computes: deque[float] = deque(maxlen=LEAD_WINDOW)  # start -> ready [s]
        self._lead = 0.0  # their median, renewed every LEAD_WINDOW cycles [s]
        #: the acceleration step of the last cycle [s]: ``a_max * h`` bounds its change
        self.last_h = self.dt
        self._guard_work = np.empty(self.n)  # scratch of the final guard's fast path
        v = np.abs(np.asarray(stack.velocity_limits, dtype=float))
        self._v_lo, self._v_hi = -v, v
        self.state_watchdog = Watchdog(options.state_timeout)
        self.target_watchdog = Watchdog(options.target_timeout)
        self.counters = Counters([*drop_counter_names(), *NODE_COUNTERS])
        fields = {name: dict(task.target_fields) for name, task in stack.tasks.items()}
        self.plausibility = Plausibility(stack.robot, stack.tasks, options.ranges)
        self.checker = InputChecker(self.n, fields, wire=options.wire, counters=self.counters,
                                    plausibility=self.plausibility,
                                    order_window=options.state_timeout)
        # node.trigger: the fixed clock, or each new state (controller/node/trigger.py)
        self.clock = make_clock(options.trigger, self.rate_hz, spin_s=options.spin_s,
                                state_is=self._state_is)
        self._pub_lock = threading.Lock()  # publishing vs close()
        self._state: tuple[Any, float] | None = None  # (JointState, arrival [perf_counter s])
        self._pending: dict[str, dict[str, np.ndarray]] = {}
        self._target_arrival: dict[str, float] = {}
        self._timed_out: set[str] = set()
        self._last_qdot = np.zeros(self.n)
        self._seq = -1
        self._last_error = ""
        self._notes: list[str] = []  # this cycle's reasons for the status detail
        self._times = np.zeros(max(int(record), 0))  # cycle compute times [s]
        self._n_times = 0
        self._latency = np.zeros(max(int(record), 0))  # state arrival -> command publish [s]
        self._n_latency = 0
        self._used_stamp: int | None = None
        #: the CycleResult of the last cycle (None when it solved nothing: stale state, error)
        self.last_result: CycleResult | None = None
        self._description = self._describe(description)
        self._closed = False
        encoding = zenoh.Encoding(ENCODINGS[options.wire])
        drop = zenoh.CongestionControl.DROP
        self._pub_cmd = session.declare_publisher(self.keys.cmd, encoding=encoding,
                                                  congestion_control=drop, express=False)
        self._pub_status = session.declare_publisher(self.keys.status, encoding=encoding,
                                                     congestion_control=drop, express=False)
        self._state_sub = session.declare_subscriber(
            self.keys.state, zenoh.handlers.FifoChannel(INPUT_QUEUE))
        self._target_sub = session.declare_subscriber(
            self.keys.target_prefix + "**", zenoh.handlers.FifoChannel(INPUT_QUEUE))
        self._subs = [self._state_sub, self._target_sub]
        # ---- inputs: (subscriber, decoder) of states, (subscriber, task, decoder) of targets;
        # decoder None: the native codec, the task from the key (None)
        self._state_inputs: list[tuple[Any, Any]] = [(self._state_sub, None)]
        self._target_inputs: list[tuple[Any, Any, Any]] = [(self._target_sub, None, None)]
        #: the ROS 2 side (controller.ros2.bridge.Ros2Bridge), None without ``ros2`` options
        self.ros2 = None
        if ros2 is not None:
            self.ros2 = Ros2Bridge(session, controller, ros2, queue=INPUT_QUEUE)
            self._state_inputs += self.ros2.state_inputs
            self._target_inputs += self.ros2.target_inputs
            for reason in ROS2_DROP_REASONS:
                self.counters.inc(f"state_{reason}", 0)
                self.counters.inc(f"target_{reason}", 0)
            self._description = self._describe({**(description or {}),
                                                "ros2": self.ros2.describe()})
        # -- obstacles (controller/node/obstacles.py): <ns>/obstacle/<name> poses, when the
        # robot's collision scene has obstacles; polled once per cycle, before the solve
        self.obstacles = ObstacleInput.for_node(session, self.keys, stack.robot,
                                                wire=options.wire, counters=self.counters,
                                                dt=self.dt)
        if self.obstacles is not None:
            self._subs.append(self.obstacles.subscriber)
        # -- end obstacles
        #: inputs taken from zenoh, not validated yet: (STATE or TARGET, arrival, sample,
        #: the last accepted stamp before it, task, decoder); its states are superseded
        self._backlog: deque[tuple[int, float, zenoh.Sample, int, Any, Any]] = deque()
        #: the share of a cycle spent on validating inputs before the solve [s]; the rest of
        #: the backlog is validated in the slack before the next deadline (RateClock.wait)
        self._input_budget = 0.2 * self.dt
        self._queryable = session.declare_queryable(self.keys.config, self._on_config_query)
        self._token = session.liveliness().declare_token(self.keys.alive)

    # ------------------------------------------------------------------ inputs
    def _take_inputs(self, until: float, now: float | None = None) -> None:
        """Take the inputs zenoh has queued and validate them, counting drops.

        The inputs are stamped with the time taken: their arrival. They are validated until
        ``until`` or until all are done.

        States are searched newest first: the newest one that passes every check becomes
        the state, and the older ones of the batch are superseded (validated later only to be
        counted). So a flood of bad states delays no good one behind it. Targets are applied
        in arrival order (their fields accumulate). What the time does not allow waits in the
        backlog for the next call (the slack before the next deadline, or the next cycle).

        Args:
            until: when to stop validating [s, perf_counter].
            now: the arrival time to give the inputs [s, perf_counter] (default: the time of
                the call).
        """
        if self._closed:
            return
        now = time.perf_counter() if now is None else now
        try:
            states = []
            for sub, decode in self._state_inputs:
                receive = sub.try_recv
                while len(states) + len(self._backlog) < INPUT_QUEUE \
                        and (sample := receive()) is not None:
                    states.append((sample, decode))
            for sub, task, decode in self._target_inputs:
                receive = sub.try_recv
                while len(self._backlog) < INPUT_QUEUE and (sample := receive()) is not None:
                    self._backlog.append((TARGET, now, sample, 0, task, decode))
        except zenoh.ZError:  # close() undeclared the subscribers meanwhile
            return
        check, before = self.checker.state, self.checker.last_stamp
        for k in range(len(states) - 1, -1, -1):
            sample, decode = states[k]
            state = check(_payload(sample, decode), decode=decode)
            if state is not None or time.perf_counter() > until:
                if state is not None:
                    self._state = (state, now)
                self._backlog.extend((STATE, now, s, before, None, d) for s, d in states[:k])
                break
        self._work_backlog(until, MIN_BACKLOG_PER_CALL)

    def _work_backlog(self, until: float, at_least: int = 0) -> None:
        """Validate backlog inputs in order until ``until`` [s, perf_counter] or none is left.

        At least ``at_least`` of them are validated, even after ``until`` (so a loop whose
        cycles overrun, and so never has slack, still works its backlog off): superseded
        states are only counted, targets are kept for the next cycle.
        """
        backlog, prefix = self._backlog, len(self.keys.target_prefix)
        while backlog and (at_least > 0 or time.perf_counter() <= until):
            at_least -= 1
            kind, arrival, sample, before, task, decode = backlog.popleft()
            if kind == STATE:
                self.checker.state(_payload(sample, decode), superseded=before, decode=decode)
                continue
            task = str(sample.key_expr)[prefix:] if task is None else task
            target = self.checker.target(task, _payload(sample, decode), decode=decode)
            if target is not None:
                self._pending.setdefault(task, {}).update(target.fields)
                self._target_arrival[task] = arrival

    def _on_config_query(self, query: zenoh.Query) -> None:
        query.reply(self.keys.config, self._description,
                    encoding=zenoh.Encoding(ENCODINGS["json"]))

    def _describe(self, extra: Mapping[str, Any] | None) -> bytes:
        stack = self.controller.stack
        doc: dict[str, Any] = {
            "namespace": self.options.namespace,
            "robot": getattr(stack.robot, "name", ""),
            "joint_names": list(self.controller.joint_names),
            "method": self.controller.method,
            "fallback": list(getattr(self.controller, "fallback", []) or []),
            "rate_hz": self.rate_hz,
            "wire": self.options.wire,
            "state_timeout": self.options.state_timeout,
            "target_timeout": self.options.target_timeout,
            "velocity_limits": self._v_hi.tolist(),
            "acceleration_limits": [finite_or(a, -1.0) for a in self.ramp.acceleration_limits],
            "levels": [{"name": name, "tasks": [t.name for t in tasks]} for name, tasks in stack.levels],
            "tasks": {name: {"type": _yaml_type(t), "target_fields": dict(t.target_fields)}
                      for name, t in stack.tasks.items()},
            "plausibility": asdict(self.options.ranges),
            "keys": {"state": self.keys.state, "target": self.keys.target("<task>"),
                     "cmd": self.keys.cmd, "status": self.keys.status,
                     "config": self.keys.config, "alive": self.keys.alive},
        }
        scene = getattr(stack.robot, "collision", None)  # obstacles: names, key
        if scene is not None and scene.obstacle_names:
            doc["obstacles"] = list(scene.obstacle_names)
            doc["keys"]["obstacle"] = self.keys.obstacle("<name>")
        if extra:
            doc.update(extra)
        return json.dumps(doc, default=str).encode()

    # ------------------------------------------------------------------ one cycle
    def _apply_targets(self, now: float) -> None:
        pending, self._pending = self._pending, {}
        arrivals = self._target_arrival
        for task, fields in pending.items():
            try:  # names, lengths and finiteness were checked at decode (InputChecker.target)
                self.controller.set_checked_target(task, fields)
            except (InputError, UnknownNameError) as exc:  # the task refused a value
                self.checker.rejected_target(str(exc))
                continue
            self.counters.inc("target_applied")
            self._timed_out.discard(task)
        for task, arrival in arrivals.items():
            if task not in self._timed_out and self.target_watchdog.stale(arrival, now):
                self.controller.reset_target(task)
                self._timed_out.add(task)
                self.counters.inc("target_timeouts")

    def cycle(self) -> tuple[Command, Any]:
        """Run one control cycle now: targets, watchdog, step, guard, publish.

        Returns the published command and the controller's Solution (None when no solve ran;
        the whole CycleResult is :attr:`last_result`).
        """
        t0 = time.perf_counter()
        self.counters.inc("cycles")
        self._take_inputs(t0 + self._input_budget, t0)
        if self.obstacles is not None:  # obstacles: the newest pose of each, this cycle
            self.obstacles.poll()
        self._apply_targets(t0)
        latest = self._state
        # the acceleration rule's step: the real time since the last publish, in [floor, dt]
        h = step_length(max(t0 - self._sent_at + self._lead, self.clock.min_gap_s), self.dt,
                        self._h_min, slack=self.clock.step_slack)
        self.last_h = h
        result, sol, status, state_stamp, age = None, None, STALE_STATE, 0, -1.0
        lo, hi = self._v_lo, self._v_hi
        if latest is not None:
            age = t0 - latest[1]
        if latest is None or self.state_watchdog.stale(latest[1], t0):
            qdot = self.ramp.next(self._last_qdot, h=h)
            self.counters.inc("stale_cycles")
        else:
            state = latest[0]
            state_stamp = state.stamp_ns
            try:
                result = self._step(state.position, h)
            except RedctlError as exc:
                self.counters.inc("step_errors")
                self._last_error = str(exc)
                qdot, status = self.ramp.next(self._last_qdot, h=h), STEP_ERROR
            else:
                sol = result.solution
                # str(): the plain status string on the wire (a SolutionStatus prints as one)
                qdot, status = np.asarray(sol.qdot, dtype=float), str(sol.status)
                box = result.box  # this cycle's Box
                lo, hi = np.maximum(lo, box.lower), np.minimum(hi, box.upper)
                if result.fallback:
                    self.counters.inc("fallbacks")
        conflicts = self.controller.stack.bounds.conflicts if sol is not None else ()
        if conflicts:
            self.counters.inc("bound_conflicts")
            self._note(f"joints {list(conflicts)}: the position limit and the "
                               "acceleration limit conflict; the acceleration limit wins")
        if not guard.check_command(qdot, lo, hi, previous=self._last_qdot,
                                   max_step=None if self._max_step is None else self._a * h,
                                   work=self._guard_work).passed:
            # the ramp from the last (safe) command stays between it and 0: inside the limits
            self.counters.inc("guard_rejected")
            qdot, status = self.ramp.next(self._last_qdot, h=h), GUARD_REJECTED
        self._seq += 1
        scales = np.asarray(sol.scales, dtype=float) if sol is not None else np.zeros(0)
        ready = time.perf_counter()
        held = _hold_until(self._sent_at + h)  # a cycle ready sooner than h after the last send
        # (the state trigger holds the send to one period after the last command)
        cmd = Command(seq=self._seq, stamp_ns=self.clock.send_time_ns(), qdot=qdot, status=status,
                      scales=scales, state_stamp_ns=state_stamp)
        self._sent_at = time.perf_counter()  # after the stamp: the stamps' gap is >= h
        self._put(self._pub_cmd, cmd)
        if self.ros2 is not None:
            self._put_ros2(self.ros2.publish_command, cmd)
        t1 = time.perf_counter()  # the command is out: the rest is bookkeeping
        self.counters.inc("commands")
        self._last_qdot = qdot
        self._computes.append(ready - t0)
        if self._seq % LEAD_WINDOW == 0:
            self._lead = sorted(self._computes)[len(self._computes) // 2]
        elapsed = t1 - t0 - self.clock.held_s - held  # (not the waits for the send time)
        if self._n_times < self._times.size:
            self._times[self._n_times] = elapsed
            self._n_times += 1
            if state_stamp and state_stamp != self._used_stamp:  # first command from this state
                self._latency[self._n_latency] = t1 - latest[1]
                self._n_latency += 1
        self._used_stamp = state_stamp
        self.last_result = result
        if self._seq % self.options.status_every == 0:
            status_msg = self._status(cmd, result, age, elapsed)
            self._put(self._pub_status, status_msg)
            if self.ros2 is not None:
                self._put_ros2(self.ros2.publish_status, status_msg)
            self._notes.clear()
        return cmd, sol

    def _state_is(self, now: float) -> str:
        """The latest joint state at ``now`` [s, perf_counter] for the trigger: new, fresh, stale."""
        latest = self._state
        if latest is None or self.state_watchdog.stale(latest[1], now):
            return STALE
        return NEW if latest[0].stamp_ns != self._used_stamp else FRESH

    def _note(self, text: str) -> None:
        """Keep ``text`` for the detail of the next status (a few at most)."""
        if len(self._notes) < 4 and text not in self._notes:
            self._notes.append(text)

    def _step(self, position: np.ndarray, h: float) -> CycleResult:
        """``Controller.cycle`` from the last command.

        When a level's rows are not finite, the offending tasks' targets are dropped (held) and
        the cycle is run again, once.
        """
        try:
            return self.controller.cycle(position, qdot_prev=self._last_qdot, h=h)
        except NonFiniteRowsError as exc:
            if not exc.tasks:
                raise
            for task in exc.tasks:
                self.controller.stack.task(task).hold()
                self.counters.inc("target_holds")
            self._note(f"{exc}; targets of {list(exc.tasks)} dropped, holding still")
        return self.controller.cycle(position, qdot_prev=self._last_qdot, h=h)

    def _put(self, publisher: zenoh.Publisher, message: Any) -> None:
        payload = message.encode(self.options.wire)
        with self._pub_lock:  # close() may run in another thread
            if self._closed:
                return
            try:
                publisher.put(payload)
            except zenoh.ZError:
                self.counters.inc("publish_errors")

    def _put_ros2(self, publish: Any, message: Any) -> None:
        """``publish(message)`` on the ROS 2 side, unless closed (publish errors counted).

        An encoding error (a value CDR cannot hold, e.g. a stamp past 2038 in a 32-bit
        ``sec``) is counted too: the ROS side never stops the native command stream.
        """
        with self._pub_lock:
            if self._closed:
                return
            try:
                publish(message)
            except (zenoh.ZError, ValueError, OverflowError, struct.error):
                self.counters.inc("publish_errors")

    def _status(self, cmd: Command, result: CycleResult | None, age: float,
                elapsed: float) -> Status:
        counters = self.counters.snapshot()
        counters["deadline_misses"] = self.clock.deadline_misses
        counters["skipped_cycles"] = self.clock.skipped_cycles
        sol = result.solution if result is not None else None
        fallback = (result.fallback or "") if result is not None else ""
        return Status(
            seq=cmd.seq, stamp_ns=cmd.stamp_ns, status=cmd.status,
            method=sol.method if sol is not None else "", fallback=str(fallback),
            solve_time_s=finite_or(float(sol.solve_time), -1.0) if sol is not None else 0.0,
            cycle_time_s=elapsed, state_age_s=finite_or(age, -1.0),
            rate_hz=self.clock.achieved_rate(), scales=cmd.scales,
            residuals=np.array([finite_or(float(r), -1.0) for r in sol.residuals])
            if sol is not None else np.zeros(0),
            saturated=[int(i) for i in sol.saturated] if sol is not None else [],
            timed_out_targets=sorted(self._timed_out), counters=counters,
            detail=self._detail(cmd, result),
        )

    def _detail(self, cmd: Command, result: CycleResult | None) -> str:
        """The reasons behind a fallback, a stop, a rejected input or a bound conflict.

        Those since the last status, joined; the length is bounded (500 characters).
        """
        parts = []
        if cmd.status == STEP_ERROR:
            parts.append(self._last_error)
        elif cmd.status == GUARD_REJECTED:
            parts.append("the command failed the node's final check (finite, inside the box, "
                         "within a_max * h of the previous command)")
        elif result is not None and result.fallback:
            parts.append("; ".join(result.errors))
        parts += self._notes
        parts += self.checker.take_notes()
        return " | ".join(parts)[:500]

    # ------------------------------------------------------------------ the loop
    def run(self, *, duration: float | None = None, stop: threading.Event | None = None) -> None:
        """Run cycles at ``1 / dt`` until ``stop`` is set or ``duration`` [s] has passed."""
        stop = stop if stop is not None else threading.Event()
        interval = sys.getswitchinterval()
        wanted = self.options.switch_interval_s
        if wanted is not None and wanted < interval:
            sys.setswitchinterval(wanted)
        t_start = self.clock.start()

        def done() -> bool:
            return stop.is_set() or (duration is not None
                                     and time.perf_counter() - t_start >= duration)

        try:
            with frozen_heap(self.options.freeze_heap), \
                    fine_timer_slack(self.clock.timer_slack_ns):
                while not stop.is_set():
                    self.cycle()
                    if done():
                        break
                    self.clock.wait(self._take_inputs, stop=done)
        finally:
            if wanted is not None and wanted < interval:
                sys.setswitchinterval(interval)

    def stats(self) -> dict[str, float]:
        """Loop statistics: cycles, deadline misses, skipped cycles, compute time and latency.

        When recorded: cycle compute time and state-to-command latency (arrival of a new state
        to the publication of the first command computed from it), p50 / p99 / max [s].
        """
        out: dict[str, float] = {
            "cycles": float(self.counters["cycles"]),
            "deadline_misses": float(self.clock.deadline_misses),
            "skipped_cycles": float(self.clock.skipped_cycles),
        }
        if self._n_times:
            t = self._times[: self._n_times]
            out["compute_p50_s"] = float(np.percentile(t, 50))
            out["compute_p99_s"] = float(np.percentile(t, 99))
            out["compute_max_s"] = float(t.max())
        if self._n_latency:
            t = self._latency[: self._n_latency]
            out["latency_p50_s"] = float(np.percentile(t, 50))
            out["latency_p99_s"] = float(np.percentile(t, 99))
            out["latency_max_s"] = float(t.max())
        return out

    # ------------------------------------------------------------------ shutdown
    def _zenoh_entities(self) -> tuple[Any, ...]:
        """What :meth:`close` undeclares: token, queryable, subscribers, publishers."""
        return (self._token, self._queryable, *self._subs, self._pub_cmd, self._pub_status)


def step_length(expected: float, period: float, floor: float, *,
                slack: float = STEP_SLACK) -> float:
    """The acceleration step ``h`` [s] of a command expected ``expected`` [s] after the last.

    ``period`` when ``expected >= (1 - slack) period``, else ``max(expected, floor)``.
    """
    if expected >= (1.0 - slack) * period:
        return period
    return max(floor, expected)


def _hold_until(when: float) -> float:
    """Wait until ``when`` [s, perf_counter] (a spin: at most the step's floor); the wait [s]."""
    begin = time.perf_counter()
    if begin >= when:
        return 0.0
    while time.perf_counter() < when:
        os.sched_yield()  # releases the GIL
    return time.perf_counter() - begin


def _payload(sample: zenoh.Sample, decode: Any) -> Any:
    """What the input's decoder takes: the bytes for the native codec, else the sample."""
    return sample.payload.to_bytes() if decode is None else sample


def _yaml_type(task: Any) -> str:
    """The YAML ``type:`` name of a task (its class name for a task class not in the registry)."""
    return next((name for name, cls in TASK_TYPES.items() if type(task) is cls),
                type(task).__name__)
