"""A kinematic simulator node: integrates commanded joint velocities, publishes joint states.

Each cycle (period ``dt``): ``q <- clip(q + dt * qdot_cmd, q_min, q_max)`` with the latest
command (zero when none arrived within ``cmd_timeout``, as a robot driver's own watchdog would
do), then the state is published on ``<ns>/state/joints``, after an optional transport
``latency`` and with optional Gaussian position ``noise``. Commands outside the velocity
limits are counted and clipped. The simulator also measures the state-to-command latency: for
each state, the time from its publication to the arrival of the first command computed from
it (``Command.state_stamp_ns``), split at the command's ``stamp_ns`` (the node's clock when
it sent the command; comparable when both run on one machine): :meth:`Simulator.latency_parts`.

Its commands come in a Python callback (zenoh's thread): while :meth:`Simulator.run` runs it
lowers the interpreter's switch interval to ``switch_interval_s`` (as the node does, see
:mod:`controller.node.node`), so a command arriving while the loop holds the interpreter lock
(its step, or its spin before a deadline) waits at most that long for it, not 5 ms.
"""

from __future__ import annotations

import sys
import threading
import time
from collections import deque
from typing import Any

import numpy as np
import zenoh

from controller.errors import InputError
from controller.node.clock import RateClock, frozen_heap
from controller.node.entities import DeclaredEntities
from controller.node.keys import Keys
from controller.node.safety import Counters, Watchdog
from controller.node.wire import ENCODINGS, Command, JointState, PayloadError
from controller.ros2.sim import SimWire


class Simulator(DeclaredEntities):
    """Kinematic joint-velocity integrator on zenoh.

    Args:
        session: an open zenoh session (not closed by the simulator).
        namespace: key prefix ``<ns>`` of the node it serves.
        q0: (n,) initial joint positions [rad or m].
        dt: integration and publication period [s].
        velocity_limits: (n,) [rad/s or m/s]; commands beyond them are clipped and counted.
        position_limits: ``(lower, upper)`` (n,) each [rad or m], ``inf`` allowed.
        wire: payload format, ``"zenoh-ext"`` or ``"json"``.
        latency: delay between integration and publication of a state [s], >= 0.
        noise: standard deviation of the Gaussian noise on published positions [rad or m].
        seed: seed of the noise generator.
        cmd_timeout: commands older than this are replaced by zero [s].
        record: how many latency samples to keep (0: none).
        switch_interval_s: the interpreter's switch interval while :meth:`run` runs [s]
            (None: leave it alone).
        ros2: :class:`controller.ros2.options.Ros2Options`: speak ROS 2 instead (joint states
            on its ``joint_states`` topic, the Float64MultiArray command in), or None.
        joint_names: the joint names of the ROS 2 joint states (needed with ``ros2``).
        freeze_heap: :meth:`run` keeps the garbage collector's full collections off the loop
            (:func:`controller.node.clock.frozen_heap`), as the node does.
    """

    def __init__(self, session: zenoh.Session, *, namespace: str, q0: Any, dt: float,
                 velocity_limits: Any, position_limits: tuple[Any, Any] | None = None,
                 wire: str = "zenoh-ext", latency: float = 0.0, noise: float = 0.0, seed: int = 0,
                 cmd_timeout: float = 0.1, record: int = 0, ros2: Any = None,
                 joint_names: Any = None, switch_interval_s: float | None = 1e-4,
                 freeze_heap: bool = True) -> None:
        self.freeze_heap = bool(freeze_heap)
        self.q = np.array(q0, dtype=float).reshape(-1)
        n = self.q.size
        if n == 0 or not np.isfinite(self.q).all():
            raise InputError("q0", "finite joint positions", self.q.tolist())
        self.n = n
        self.v_max = np.abs(np.asarray(velocity_limits, dtype=float).reshape(-1))
        if self.v_max.shape != (n,):
            raise InputError("velocity_limits", f"shape ({n},)", self.v_max.shape)
        lo, hi = position_limits if position_limits is not None else (np.full(n, -np.inf),
                                                                      np.full(n, np.inf))
        self.q_min = np.asarray(lo, dtype=float).reshape(-1)
        self.q_max = np.asarray(hi, dtype=float).reshape(-1)
        if self.q_min.shape != (n,) or self.q_max.shape != (n,):
            raise InputError("position_limits", f"two arrays of shape ({n},)",
                             (self.q_min.shape, self.q_max.shape))
        for name, value in (("latency", latency), ("noise", noise)):
            if not (np.isfinite(value) and value >= 0.0):
                raise InputError(name, "a finite number >= 0", value)
        self.dt = float(dt)
        self.clock = RateClock(1.0 / self.dt)
        self.wire = wire
        self.latency = float(latency)
        self.noise = float(noise)
        self.rng = np.random.default_rng(seed)
        self.cmd_watchdog = Watchdog(cmd_timeout)
        self.keys = Keys(namespace)
        self.counters = Counters(["cmd_received", "cmd_dropped", "cmd_clipped", "states"])
        self.qdot = np.zeros(n)
        self.last_command: Command | None = None
        self.last_publish: float | None = None  # perf_counter time of the last state published [s]
        self._lock = threading.Lock()
        self._pub_lock = threading.Lock()
        self._closed = False
        self._cmd: tuple[Command, float] | None = None
        self._outbox: deque[tuple[float, JointState]] = deque()
        self._published: dict[int, int] = {}  # state stamp -> publication time [ns]
        self._latency = np.zeros(max(int(record), 0))
        self._to_stamp = np.zeros(max(int(record), 0))  # publication -> the command's stamp [s]
        self._n_latency = 0
        self.switch_interval_s = switch_interval_s
        #: the ROS 2 side (controller.ros2.sim.SimWire), None on the native keys
        self.ros2 = None
        self._encode = lambda state: state.encode(wire)
        self._decode = lambda sample: Command.decode(sample.payload.to_bytes(), wire)
        if ros2 is None:
            self._pub = session.declare_publisher(
                self.keys.state, encoding=zenoh.Encoding(ENCODINGS[wire]),
                congestion_control=zenoh.CongestionControl.DROP, express=False)
            self._sub = session.declare_subscriber(self.keys.cmd, self._on_command)
        else:
            self.ros2 = SimWire(session, ros2, joint_names)
            self._encode, self._decode = self.ros2.encode_state, self.ros2.decode_command
            self._pub = self.ros2.state_publisher
            self._sub = self.ros2.subscribe_commands(self._on_command)

    def _on_command(self, sample: zenoh.Sample) -> None:
        now_ns = time.time_ns()
        arrival = time.perf_counter()
        self.counters.inc("cmd_received")
        try:
            cmd = self._decode(sample).check_sizes(n=self.n)
        except PayloadError:  # malformed, or qdot of the wrong length or not finite
            self.counters.inc("cmd_dropped")
            return
        with self._lock:
            self._cmd = (cmd, arrival)
            sent = self._published.pop(cmd.state_stamp_ns, None)
            if sent is not None and self._n_latency < self._latency.size:
                self._latency[self._n_latency] = (now_ns - sent) * 1e-9
                self._to_stamp[self._n_latency] = (cmd.stamp_ns - sent) * 1e-9
                self._n_latency += 1

    def step(self, elapsed: float | None = None) -> JointState:
        """Integrate ``elapsed`` [s] (default one period) with the latest command, then publish.

        The state is queued and published by the first step at which it is due: at once
        without a latency. Returns the state just integrated.
        """
        stamp_ns = time.time_ns()  # first: a state is never published before stamp + latency
        now = time.perf_counter()
        elapsed = self.dt if elapsed is None else elapsed
        with self._lock:
            latest = self._cmd
        if latest is None or self.cmd_watchdog.stale(latest[1], now):
            qdot = np.zeros(self.n)
        else:
            self.last_command = latest[0]
            qdot = latest[0].qdot
            if np.any(np.abs(qdot) > self.v_max):
                self.counters.inc("cmd_clipped")
                qdot = np.clip(qdot, -self.v_max, self.v_max)
        self.qdot = qdot
        self.q = np.clip(self.q + elapsed * qdot, self.q_min, self.q_max)
        position = self.q + self.rng.normal(0.0, self.noise, self.n) if self.noise else self.q.copy()
        state = JointState(stamp_ns=stamp_ns, position=position, velocity=qdot.copy())
        self._outbox.append((now + self.latency, state))
        while self._outbox and self._outbox[0][0] <= now:
            _, due = self._outbox.popleft()
            self._publish(due)
        return state

    def _publish(self, state: JointState) -> None:
        with self._lock:
            if self._latency.size:
                self._published[state.stamp_ns] = time.time_ns()
                if len(self._published) > 1000:  # states no command ever answered
                    self._published.pop(next(iter(self._published)))
        payload = self._encode(state)
        with self._pub_lock:  # close() may run in another thread
            if self._closed:
                return
            self._pub.put(payload)
        self.last_publish = time.perf_counter()
        self.counters.inc("states")

    def run(self, *, duration: float | None = None, stop: threading.Event | None = None) -> None:
        """Step at ``1 / dt`` until ``stop`` is set or ``duration`` [s] has passed.

        When the loop falls behind and skips slots, the next step integrates over the time
        they covered (at most ``cmd_timeout``): the simulated robot moves in real time.
        """
        stop = stop if stop is not None else threading.Event()
        interval = sys.getswitchinterval()
        wanted = self.switch_interval_s
        if wanted is not None and wanted < interval:
            sys.setswitchinterval(wanted)
        try:
            self._run(duration, stop)
        finally:
            if wanted is not None and wanted < interval:
                sys.setswitchinterval(interval)

    def _run(self, duration: float | None, stop: threading.Event) -> None:
        with frozen_heap(self.freeze_heap):  # no full collection stalls the robot's clock
            t_start = previous = self.clock.start()
            elapsed = self.dt
            while not stop.is_set():
                self.step(elapsed)
                if duration is not None and time.perf_counter() - t_start >= duration:
                    break
                deadline = self.clock.wait()
                # a robot driver stops a command older than its timeout: never integrate longer
                elapsed, previous = min(deadline - previous, self.cmd_watchdog.timeout), deadline

    def latencies(self) -> np.ndarray:
        """Recorded state-to-command latencies [s] (state publication to command arrival)."""
        with self._lock:
            return self._latency[: self._n_latency].copy()

    def latency_parts(self) -> tuple[np.ndarray, np.ndarray]:
        """The recorded latencies split at the command's ``stamp_ns`` [s], two arrays.

        First the state's publication to the command's stamp (the transport to the node, the
        node's wait and cycle, its hold of the send), then the stamp to the command's arrival
        (encoding, the transport back, this process's wake-up). Their sum is
        :meth:`latencies`.
        """
        with self._lock:
            n = self._n_latency
            return self._to_stamp[:n].copy(), self._latency[:n] - self._to_stamp[:n]

    def _zenoh_entities(self) -> tuple[Any, ...]:
        """What :meth:`close` undeclares: the command subscriber and the state publisher."""
        return (self._sub, self._pub)


def initial_configuration(cfg: Any) -> np.ndarray:
    """``cfg.q0``, else the middle of the finite position limits (0 where unlimited) [rad or m]."""
    if cfg.q0 is not None:
        return np.array(cfg.q0, dtype=float)
    lo = np.asarray(cfg.stack.lower_position_limits, dtype=float)
    hi = np.asarray(cfg.stack.upper_position_limits, dtype=float)
    mid = 0.5 * (lo + hi)
    return np.where(np.isfinite(mid), mid, 0.0)


def simulator_for(cfg: Any, session: zenoh.Session, *, namespace: str, wire: str,
                  rate_hz: float | None = None, **kwargs: Any) -> Simulator:
    """A :class:`Simulator` for a loaded configuration (its robot limits and ``q0``)."""
    dt = 1.0 / rate_hz if rate_hz else cfg.dt
    stack = cfg.stack
    if kwargs.get("ros2") is not None:
        kwargs.setdefault("joint_names", list(stack.robot.joint_names))
    return Simulator(session, namespace=namespace, q0=initial_configuration(cfg), dt=dt,
                     velocity_limits=stack.velocity_limits,
                     position_limits=(stack.lower_position_limits, stack.upper_position_limits),
                     wire=wire, **kwargs)
