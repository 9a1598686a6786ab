"""The kinematic simulator node over real zenoh sessions on 127.0.0.1."""

from __future__ import annotations

import re
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import zenoh

from controller.config import load_config
from controller.errors import InputError
from controller.node.keys import Keys
from controller.node.session import client_settings, free_tcp_port, node_settings
from controller.node.sim import Simulator, initial_configuration
from controller.node.wire import Command, JointState

ROOT = Path(__file__).resolve().parents[1]
NS = "test/sim"


class FakeNode:
    """Stands in for the control node: publishes commands, records the simulator's states."""

    def __init__(self, session: zenoh.Session, *, answer: bool = False) -> None:
        self.keys = Keys(NS)
        self.pub = session.declare_publisher(self.keys.cmd,
                                             congestion_control=zenoh.CongestionControl.BLOCK)
        self.states: list[tuple[float, int, JointState]] = []  # (perf_counter, time_ns, state)
        self.lock = threading.Lock()
        self.answer = answer
        self.answer_from_ns = 0  # answer only the states stamped from then on
        self.seq = 0
        self.sub = session.declare_subscriber(self.keys.state, self._on_state)

    def _on_state(self, sample: zenoh.Sample) -> None:
        state = JointState.decode(sample.payload.to_bytes())
        with self.lock:
            self.states.append((time.perf_counter(), time.time_ns(), state))
        if self.answer and state.stamp_ns >= self.answer_from_ns:  # a zero command "from" it
            self.command([0.0] * state.position.size, state_stamp_ns=state.stamp_ns)

    def command(self, qdot, *, state_stamp_ns: int = 0) -> None:
        self.seq += 1
        self.pub.put(Command(self.seq, time.time_ns(), qdot, "ok", [1.0], state_stamp_ns).encode())

    def close(self) -> None:
        self.sub.undeclare()
        self.pub.undeclare()


@contextmanager
def sim_and_node(*, answer=False, **sim_kwargs):
    port = free_tcp_port()
    with node_settings(port).open() as s_node, client_settings(port).open() as s_sim:
        fake = FakeNode(s_node, answer=answer)
        kwargs = {"q0": [0.0, 0.0, 0.0], "dt": 0.01, "velocity_limits": [1.0, 1.0, 1.0],
                  "position_limits": ([-1.0, -1.0, -0.05], [1.0, 1.0, 0.05])}
        kwargs.update(sim_kwargs)
        sim = Simulator(s_sim, namespace=NS, **kwargs)
        try:
            yield sim, fake
        finally:
            sim.close()
            fake.close()


def wait(predicate, timeout=10.0):
    end = time.perf_counter() + timeout
    while not predicate():
        if time.perf_counter() > end:
            return False
        time.sleep(0.002)
    return True


def connected(sim, fake):
    """Commands reach the simulator and its states reach the fake node."""
    assert wait(lambda: (sim.step(), len(fake.states) > 0)[1])
    fake.command([0.0, 0.0, 0.0])
    assert wait(lambda: sim.counters["cmd_received"] > 0)


def test_integrates_the_latest_command_and_clips_at_the_limits():
    # commands never time out here: the steps below may come late on a loaded machine
    with sim_and_node(cmd_timeout=3600.0) as (sim, fake):
        connected(sim, fake)
        fake.command([0.5, -0.25, 0.8])
        assert wait(lambda: sim.counters["cmd_received"] >= 2)
        q_before = sim.q.copy()
        for _ in range(10):
            state = sim.step()
        expected = q_before + 10 * 0.01 * np.array([0.5, -0.25, 0.8])
        expected[2] = 0.05  # clipped at its upper position limit
        np.testing.assert_allclose(sim.q, expected, atol=1e-12)
        np.testing.assert_allclose(state.velocity, [0.5, -0.25, 0.8])
        assert wait(lambda: np.allclose(fake.states[-1][2].position, expected))
        fake.command([3.0, 0.0, 0.0])  # beyond the 1 rad/s limit: clipped, counted
        assert wait(lambda: sim.counters["cmd_received"] >= 3)
        q_before = sim.q.copy()
        sim.step()
        assert sim.q[0] == pytest.approx(q_before[0] + 0.01 * 1.0)
        assert sim.counters["cmd_clipped"] == 1


def test_stale_or_bad_commands_mean_zero_velocity():
    with sim_and_node(cmd_timeout=0.05) as (sim, fake):
        connected(sim, fake)
        fake.command([0.5, 0.0, 0.0])
        assert wait(lambda: sim.counters["cmd_received"] >= 2)
        time.sleep(0.1)
        q_before = sim.q.copy()
        sim.step()
        np.testing.assert_array_equal(sim.q, q_before)  # the command timed out
        fake.pub.put(b"\x00\x01")
        fake.command([0.1, 0.1])  # wrong length
        fake.command([np.nan, 0.0, 0.0])
        assert wait(lambda: sim.counters["cmd_dropped"] == 3)


def test_latency_delays_publication():
    """A state is published at the first step at least ``latency`` after its own step -- in
    steps, each bracketed by this test's clock -- and never received before stamp + latency."""
    latency = 0.05
    with sim_and_node(latency=latency) as (sim, fake):
        steps = []  # (perf_counter before, after, states published so far)
        end = time.perf_counter() + 60.0
        while len(fake.states) <= 20 and time.perf_counter() < end:
            before = time.perf_counter()
            sim.step()
            steps.append((before, time.perf_counter(), sim.counters["states"]))
            time.sleep(0.002)
        with fake.lock:
            delays = [(arrival_ns - state.stamp_ns) * 1e-9 for _, arrival_ns, state in fake.states]
    assert len(delays) > 20
    assert min(delays) >= latency
    # states go out in the order they were made: the one of step i is the (i + 1)-th published
    checked = 0
    for i, (before_i, after_i, _) in enumerate(steps):
        j = next((j for j, (_, _, n) in enumerate(steps) if n >= i + 1), None)
        if j is None:
            break  # not due yet when the loop ended
        assert j > i and steps[j][1] >= before_i + latency  # not before it was due
        assert steps[j - 1][0] < after_i + latency  # not held past a step where it was due
        checked += 1
    assert checked > 20


def test_noise_is_seeded_and_only_on_the_published_positions():
    runs = []
    for _ in range(2):
        with sim_and_node(noise=0.01, seed=4, position_limits=None) as (sim, _):
            published = np.array([sim.step().position for _ in range(400)])
            assert not sim.q.any()  # the true state does not move: no command
            runs.append(published)
    assert np.std(runs[0]) == pytest.approx(0.01, rel=0.1)
    np.testing.assert_array_equal(runs[0], runs[1])


def test_state_to_command_latency_is_measured():
    """For each state, the simulator records the time from its publication to the arrival of
    the first command computed from it: checked against this test's clock around each round
    trip (the fake node answers each state at once)."""
    with sim_and_node(answer=True, record=1000) as (sim, fake):
        fake.answer_from_ns = 2**63  # not the states of the connection
        connected(sim, fake)
        fake.answer_from_ns = time.time_ns()
        for _ in range(50):
            n = sim.latencies().size
            before = time.time_ns()
            state = sim.step()
            stepped = time.time_ns()
            assert wait(lambda n=n: sim.latencies().size > n)
            observed = time.time_ns()
            lat = sim.latencies()
            assert lat.size == n + 1  # one sample per state answered
            with fake.lock:
                received = next(ns for _, ns, s in fake.states if s.stamp_ns == state.stamp_ns)
            # published during step(); answered after the fake received it; seen here after
            assert lat[n] > 0
            assert (received - stepped) * 1e-9 <= lat[n] <= (observed - before) * 1e-9


def test_validation_and_initial_configuration():
    port = free_tcp_port()
    with node_settings(port).open() as session:
        for kwargs in ({"q0": [np.nan]}, {"q0": [0.0], "velocity_limits": [1.0, 1.0]},
                       {"q0": [0.0], "latency": -1.0}):
            args = {"q0": [0.0], "dt": 0.01, "velocity_limits": [1.0]}
            args.update(kwargs)
            with pytest.raises(InputError):
                Simulator(session, namespace=NS, **args)
    panda = load_config(str(ROOT / "config" / "panda.yaml"))
    np.testing.assert_allclose(initial_configuration(panda), panda.q0)
    raw = dict(panda.raw)
    raw.pop("q0")
    no_q0 = load_config(raw, base_dir=ROOT / "config")
    q = initial_configuration(no_q0)
    np.testing.assert_allclose(q, 0.5 * (no_q0.stack.lower_position_limits
                                         + no_q0.stack.upper_position_limits))


def test_sim_cli_publishes_states_and_stops():
    port = free_tcp_port()
    with node_settings(port).open() as session:
        got = []
        sub = session.declare_subscriber("redctl/panda/state/joints",
                                         lambda s: got.append(JointState.decode(s.payload.to_bytes())))
        proc = subprocess.run(
            [sys.executable, "-m", "controller.node.cli_sim", str(ROOT / "config" / "panda.yaml"),
             "--connect", f"tcp/127.0.0.1:{port}", "--duration", "1.0", "--rate", "200"],
            capture_output=True, text=True, timeout=60, check=False)
        sub.undeclare()
    assert proc.returncode == 0, proc.stderr
    match = re.search(r"redctl sim: stopped after (\d+) states", proc.stderr)
    assert match, proc.stderr
    # every state received was published, in order (the first may precede the subscription)
    assert 0 < len(got) <= int(match.group(1)) and got[-1].position.size == 7
    stamps = [s.stamp_ns for s in got]
    assert stamps == sorted(set(stamps))
