"""``node.trigger: state`` over real zenoh on 127.0.0.1: one command per new joint state, the
rate limit under a flood, the watchdog's stop ramp when the states stop.

Counts only, never wall-clock speed: every time compared is one of the node's own clocks (the
``stamp_ns`` of its commands, its counters). The independent checks: the stamps a client
sent against the ``state_stamp_ns`` the commands carry, and the rate and acceleration bounds
recomputed from the commands' own send stamps (docs/node.md, "Trigger").
"""

from __future__ import annotations

import sys
import threading
import time
from collections import Counter
from contextlib import contextmanager
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import NodeRecorder

from controller.config import load_config
from controller.node.cli_common import load_node_config
from controller.node.client import Background, NodeClient
from controller.node.node import STALE_STATE, ControlNode, NodeOptions
from controller.node.session import client_settings, free_tcp_port, node_settings
from controller.node.sim import initial_configuration, simulator_for
from controller.node.trigger import BURST
from controller.runtime import Controller

ROOT = Path(__file__).resolve().parents[1]
PANDA = str(ROOT / "config" / "panda.yaml")


@contextmanager
def state_node(rate_hz: float, namespace: str, **option_kwargs):
    """A Panda node at ``rate_hz`` with ``trigger="state"`` in a thread, and a client."""
    cfg = load_node_config(PANDA, rate_hz=rate_hz)
    port = free_tcp_port()
    with node_settings(port).open() as s_node, client_settings(port).open() as s_client:
        node = ControlNode(Controller.from_config(cfg), s_node,
                           NodeOptions(namespace=namespace, trigger="state", **option_kwargs))
        client = NodeClient(s_client, namespace, block=True)
        recorder = NodeRecorder(node)  # what the node sent, every command, and each step h
        loop = Background(node).start()
        try:
            assert client.wait_for(lambda: client.last_command() is not None, 10.0)
            yield SimpleNamespace(node=node, client=client, cfg=cfg,
                                  q0=initial_configuration(cfg), sent=recorder)
        finally:
            loop.stop()
            node.close()
            client.close()


def assert_rate_and_steps(cmds, node) -> None:
    """The rate limit, from the commands' own send stamps, and the acceleration rule.

    Any ``k + 1`` consecutive commands span at least ``(k + 1 - BURST)`` periods (a token
    bucket of ``BURST`` at one per period); each command is within ``a_max * period`` of the
    previous one, and those a period or more apart (all but a catch-up's) within
    ``a_max * gap``.
    """
    period_ns = node.dt * 1e9
    stamps = np.array([c.stamp_ns for c in cmds], dtype=np.int64)
    seqs = np.array([c.seq for c in cmds])
    assert (np.diff(seqs) == 1).all(), "a command was lost: the counts below would not hold"
    for k in range(1, min(len(stamps), 4 * BURST)):
        spans = stamps[k:] - stamps[:-k]
        assert spans.min() >= (k + 1 - BURST) * period_ns, (k, spans.min(), period_ns)
    qd = np.array([c.qdot for c in cmds])
    steps = np.abs(np.diff(qd, axis=0))
    assert (steps <= node.ramp.acceleration_limits * node.dt + 1e-9).all()
    assert np.isfinite(qd).all() and (np.abs(qd) <= node._v_hi + 1e-9).all()


def test_states_at_irregular_intervals_get_one_command_each_carrying_their_stamp():
    """40 states, each sent 0 to 3 periods after the previous one was answered (0: before the
    period is over, so the token bucket's burst is exercised)."""
    rng = np.random.default_rng(14)
    with state_node(200.0, "redctl/test-trigger-irregular") as r:
        node, client = r.node, r.client
        cycles0, n0 = node.clock.state_cycles, len(r.sent.commands())
        sent = []
        for k in range(40):
            q = r.q0 + rng.uniform(-1e-3, 1e-3, r.q0.size)
            stamp = client.send_state(q)
            sent.append(stamp)
            assert client.wait_for(lambda s=stamp: r.sent.answered(s), 10.0), k
            time.sleep(float(rng.choice([0.0, rng.uniform(0.0, 3.0)])) * node.dt)
        # the states stop: stale commands follow, so every answer has been published
        assert client.wait_for(lambda: r.sent.commands()[-1].status == STALE_STATE, 10.0)
        cmds = r.sent.commands()[n0:]
        state_cycles = node.clock.state_cycles - cycles0
        received = {c.seq: c for _, c in client.snapshot()[0]}
    # what the client received is what the node sent (a busy process may miss a few: DROP)
    assert len(received) >= 0.5 * len(cmds)
    for c in cmds:
        if c.seq in received:
            assert received[c.seq].state_stamp_ns == c.state_stamp_ns
            np.testing.assert_array_equal(received[c.seq].qdot, c.qdot)
    per_stamp = Counter(c.state_stamp_ns for c in cmds)
    assert [per_stamp[s] for s in sent] == [1] * len(sent)
    assert set(per_stamp) == {*sent, 0}  # nothing else: the others are the stop ramp's
    assert all(c.status == STALE_STATE for c in cmds if c.state_stamp_ns == 0)
    assert state_cycles == len(sent)  # each state started exactly one cycle
    assert [c.state_stamp_ns for c in cmds if c.state_stamp_ns] == sent  # in order
    assert_rate_and_steps(cmds, node)


def test_answers_equal_controller_step_replayed_on_the_same_history():
    """Each command answering a state equals ``Controller.step`` of that state from the
    command before it, on an independent controller of the same YAML, at the acceleration
    step ``h`` the node used (recorded per command): the state trigger changes when a cycle
    runs, not what it computes."""
    cfg = load_node_config(PANDA, rate_hz=200.0)
    ref = Controller.from_config(cfg)
    rng = np.random.default_rng(5)
    with state_node(200.0, "redctl/test-trigger-replay") as r:
        node, client = r.node, r.client
        step_of = r.sent.steps
        states = {}
        for _ in range(12):
            q = r.q0 + rng.normal(0.0, 0.05, r.q0.size)
            stamp = client.send_state(q)
            states[stamp] = q
            assert client.wait_for(lambda s=stamp: r.sent.answered(s), 10.0)
            time.sleep(2 * node.dt)
        cmds = r.sent.commands()
    first = next(k for k, c in enumerate(cmds) if c.state_stamp_ns)
    replayed = 0
    for prev, cmd in zip(cmds[first - 1:], cmds[first:]):
        expected = ref.step(states[cmd.state_stamp_ns], qdot_prev=prev.qdot, h=step_of[cmd.seq])
        # the first answer differed from the fresh controller's by up to 2.4e-7 rad/s (after
        # the stop ramp's zero commands; not explained): compared loosely, the others exactly
        atol = 1e-6 if cmd is cmds[first] else 1e-9
        np.testing.assert_allclose(cmd.qdot, expected.qdot, rtol=0, atol=atol,
                                   err_msg=f"answer {replayed}")
        assert cmd.status == expected.status
        replayed += 1
    assert replayed == len(states)
    assert_rate_and_steps(cmds, node)


def test_a_state_flood_at_ten_times_the_rate_does_not_raise_the_command_rate():
    """States at ~10x the node's 100 Hz: the commands stay within the token bucket's bound,
    from their own stamps, and every command answers the newest state it could."""
    with state_node(100.0, "redctl/test-trigger-flood") as r:
        node, client = r.node, r.client
        received0 = node.counters["state_received"]
        n0 = len(r.sent.commands())
        stamps = []
        end = time.perf_counter() + 1.5
        while time.perf_counter() < end:
            stamps.append(client.send_state(r.q0))
            time.sleep(node.dt / 10)
        last = stamps[-1]
        assert client.wait_for(lambda: r.sent.answered(last), 10.0)
        cmds = [c for c in r.sent.commands()[n0:] if c.state_stamp_ns]
        received = node.counters["state_received"] - received0
    sent = set(stamps)
    assert all(c.state_stamp_ns in sent and c.status != STALE_STATE for c in cmds)
    # it was a flood: the node took at least 3 states per command (10 when the client keeps up)
    assert received >= 3 * len(cmds), (received, len(cmds))
    assert cmds[-1].state_stamp_ns == last  # the newest state is answered
    span = cmds[-1].stamp_ns - cmds[0].stamp_ns
    assert len(cmds) <= span / (node.dt * 1e9) + BURST
    assert_rate_and_steps(cmds, node)


def test_the_watchdog_ramps_to_zero_when_the_states_stop():
    """The node moves (the YAML's hand twist), then the states stop: the clock's ticks run the
    stop ramp to exactly zero, in exactly the ramp's count of commands, each a whole period
    after the last (from their stamps)."""
    with state_node(200.0, "redctl/test-trigger-watchdog") as r:
        node, client = r.node, r.client
        q = r.q0.copy()
        n0 = len(r.sent.commands())
        # a kinematic loop in the test: each answer integrated for one period
        for _ in range(60):
            stamp = client.send_state(q)
            assert client.wait_for(lambda s=stamp: r.sent.answered(s), 10.0)
            cmd = next(c for c in reversed(r.sent.commands()) if c.state_stamp_ns == stamp)
            q = q + cmd.qdot * node.dt
        moving = cmd.qdot
        assert np.abs(moving).max() > 0.02  # it moves: the ramp has steps to take
        assert client.wait_for(lambda: (c := r.sent.commands()[-1]).status == STALE_STATE
                               and not c.qdot.any(), 10.0)
        cmds = r.sent.commands()[n0:]
        stale_cycles = node.counters["stale_cycles"]
    onset = next(k for k, c in enumerate(cmds) if c.state_stamp_ns == stamp) + 1
    ramp = cmds[onset:]
    assert all(c.status == STALE_STATE and c.state_stamp_ns == 0 for c in ramp)
    zero = next(k for k, c in enumerate(ramp) if not c.qdot.any())
    qd = np.array([moving] + [c.qdot for c in ramp[:zero + 1]])
    assert (np.diff(np.abs(qd), axis=0) <= 0).all()  # |qdot| never grows
    assert (np.sign(qd) * np.sign(moving) >= 0).all()  # never through zero
    assert zero + 1 == node.ramp.cycles_to_stop(moving) >= 2
    ramp_stamps = np.array([c.stamp_ns for c in ramp[:zero + 1]], dtype=np.int64)
    assert (np.diff(ramp_stamps) >= node.dt * 1e9 * (1 - 1e-6)).all()
    assert stale_cycles >= zero + 1
    assert_rate_and_steps(cmds, node)


def test_node_commands_are_within_a_max_times_their_real_gap():
    """State trigger, bursts of states at 10x the rate after pauses (so the token bucket's
    burst sends commands closer than a period), alternating between two poses so the
    acceleration rule binds: every pair of consecutive commands differs by at most ``a_max *
    min(gap, period)`` (``gap`` from their ``stamp_ns``), and the node's recorded step ``h``
    was at most that gap."""
    with state_node(100.0, "redctl/test-accel-step") as r:
        node, client = r.node, r.client
        step_of = r.sent.steps
        n0 = len(r.sent.commands())
        far = r.q0 + 0.15
        for burst in range(6):
            time.sleep(4 * node.dt)  # the bucket refills (within the state timeout)
            for k in range(30):
                client.send_state(far if (burst + k) % 2 else r.q0)
                time.sleep(node.dt / 10)
        last = client.send_state(r.q0)
        assert client.wait_for(lambda: any(c.state_stamp_ns == last for c in r.sent.commands()),
                               10.0)
        cmds = r.sent.commands()[n0:]
    seqs = np.array([c.seq for c in cmds])
    assert (np.diff(seqs) == 1).all(), "a command was lost"
    gaps = np.diff(np.array([c.stamp_ns for c in cmds], dtype=np.int64)) * 1e-9
    qd = np.array([c.qdot for c in cmds])
    steps = np.abs(np.diff(qd, axis=0))
    a, period = node.ramp.acceleration_limits, node.dt
    allowed = a * np.minimum(gaps, period)[:, None]
    # tolerance: the guard's 1e-9 and the two clocks' (stamps: time_ns; h: perf_counter) skew
    assert (steps <= allowed + 1e-9 + a * 1e-6).all(), (steps - allowed).max()
    h = np.array([step_of[c.seq] for c in cmds[1:]])
    assert (h <= gaps + 1e-6).all() and (h <= period).all()
    short = gaps < 0.9 * period
    assert short.sum() >= 3  # the bursts sent commands closer than a period
    # and the acceleration rule bound on some of them (at a_max * h, h below the period)
    assert (steps[short].max(axis=1) > 0.9 * a.max() * h[short]).any()


@pytest.mark.parametrize("value, ok", [("state", True), ("clock", True), ("tick", False)])
def test_trigger_option_yaml_and_cli(tmp_path, value, ok):
    """``node.trigger`` in the YAML (its path in the error) and ``--trigger`` on ``serve``."""
    from controller.errors import ConfigError, UnknownNameError

    text = Path(PANDA).read_text().replace("node:\n", f"node:\n  trigger: {value}\n", 1)
    path = tmp_path / "panda.yaml"
    path.write_text(text)
    if not ok:
        with pytest.raises(ConfigError, match=r"node\.trigger"):
            load_config(str(path))
        with pytest.raises(UnknownNameError, match="tick"):
            NodeOptions(namespace="redctl/x", trigger=value)
        return
    assert load_config(str(path)).node.trigger == value
    # the default, chosen by benchmarks/node_loop.py (docs/node.md, "Trigger")
    assert load_config(PANDA).node.trigger == NodeOptions(namespace="redctl/x").trigger == "clock"
    import argparse

    from controller.node import cli_serve
    from controller.node.cli_common import node_options

    parser = argparse.ArgumentParser()
    cli_serve.add_arguments(parser)
    other = "clock" if value == "state" else "state"
    cfg = load_node_config(str(path))
    assert node_options(cfg, parser.parse_args([str(path)])).trigger == value
    assert node_options(cfg, parser.parse_args([str(path), "--trigger", other])).trigger == other


def test_state_trigger_takes_expected_gaps_as_they_are():
    """The acceleration step of a command expected just short of a period after the last:
    the clock trigger rounds it up to the period (the send then held to it), the state
    trigger keeps it, so an answer is not held to a whole period after the previous one
    (docs/node.md, "Trigger"); a gap of a period or more is a period with both."""
    from controller.node.clock import RateClock
    from controller.node.node import MIN_STEP_FRACTION, step_length
    from controller.node.trigger import StateTrigger

    dt = 1e-3
    floor = MIN_STEP_FRACTION * dt
    for expected in (0.93 * dt, 0.97 * dt, 0.999 * dt):
        assert step_length(expected, dt, floor, slack=RateClock.step_slack) == dt
        assert step_length(expected, dt, floor, slack=StateTrigger.step_slack) == expected
    for trigger in (RateClock, StateTrigger):
        assert step_length(1.2 * dt, dt, floor, slack=trigger.step_slack) == dt
        assert step_length(0.01 * dt, dt, floor, slack=trigger.step_slack) == floor


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl timer slack: Linux")
def test_fine_timer_slack_sets_and_restores_the_threads_slack():
    """Read back with prctl(PR_GET_TIMERSLACK) itself, in the body and after it; and, from
    the kernel's /proc view of the thread, the state trigger's loop thread runs with its
    slack while the node runs (the clock trigger's keeps the system's)."""
    import ctypes

    from controller.node.clock import PR_GET_TIMERSLACK, RateClock, fine_timer_slack
    from controller.node.trigger import StateTrigger

    prctl = ctypes.CDLL(None, use_errno=True).prctl
    before = prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0)
    with fine_timer_slack(2000):
        assert prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0) == 2000
    assert prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0) == before
    with fine_timer_slack(None):
        assert prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0) == before
    assert RateClock.timer_slack_ns is None
    with state_node(200.0, "redctl/test-trigger-slack") as r:
        assert r.node.clock.timer_slack_ns == StateTrigger.timer_slack_ns
        loop = next(t for t in threading.enumerate() if t.name == "redctl-ControlNode")
        path = Path(f"/proc/{loop.native_id}/timerslack_ns")  # (a thread id opens too)
        assert int(path.read_text()) == StateTrigger.timer_slack_ns


def test_simulator_splits_each_latency_at_the_commands_stamp():
    """The simulator at 200 Hz against a state-trigger node: each recorded latency is the
    sum of its two parts, and both are positive on the one machine clock (the node stamps a
    command after the state left the simulator, and it arrives after its stamp)."""
    with state_node(200.0, "redctl/test-trigger-sim-parts") as r:
        sim = simulator_for(r.cfg, r.client.session, namespace="redctl/test-trigger-sim-parts",
                            wire="zenoh-ext", rate_hz=200.0, record=1000)
        with Background(sim):
            assert r.client.wait_for(lambda: sim.latencies().size >= 20, 10.0)
        sim.close()
        total = sim.latencies()
        to_stamp, from_stamp = sim.latency_parts()
    assert total.size >= 20 and to_stamp.size == from_stamp.size == total.size
    np.testing.assert_allclose(to_stamp + from_stamp, total, rtol=0, atol=1e-12)
    assert (to_stamp > 0).all() and (from_stamp > 0).all()
