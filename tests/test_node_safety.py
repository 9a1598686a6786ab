"""Node safety over real zenoh sessions: watchdogs, stop ramp, bad input, fallback, final guard."""

from __future__ import annotations

import itertools
import math
import threading
import time
import types
from collections import Counter
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import zenoh.ext as zext
from conftest import NodeRecorder
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controller import methods
from controller.config import load_config
from controller.errors import InputError, SolverError
from controller.methods import Method
from controller.node.client import Background, NodeClient
from controller.node.node import GUARD_REJECTED, STALE_STATE, STEP_ERROR, ControlNode, NodeOptions
from controller.node.safety import Counters, InputChecker, StopRamp, Watchdog, command_is_safe
from controller.node.session import client_settings, free_tcp_port, node_settings
from controller.node.sim import simulator_for
from controller.node.wire import MAX_PAYLOAD_BYTES, JointState, Target
from controller.runtime import Controller

ROOT = Path(__file__).resolve().parents[1]
PANDA = str(ROOT / "config" / "panda.yaml")
NS = "redctl/panda"


def published(r):
    """Every command the node of rig ``r`` published, in order (:class:`conftest.NodeRecorder`)."""
    return r.published.commands()


@contextmanager
def rig(*, controller=None, wire="zenoh-ext", sim=False, **option_kwargs):
    """A Panda node in a thread, a client and optionally a simulator, on a free loopback port."""
    port = free_tcp_port()
    cfg = load_config(PANDA)
    controller = controller if controller is not None else Controller.from_config(cfg)
    with node_settings(port).open() as s_node, client_settings(port).open() as s_client, \
            client_settings(port).open() as s_sim:
        node = ControlNode(controller, s_node, NodeOptions(namespace=NS, wire=wire, **option_kwargs))
        recorder = NodeRecorder(node)  # before the loop starts: every command and its step h
        client = NodeClient(s_client, NS, wire=wire, block=True)
        simulator = simulator_for(load_config(PANDA), s_sim, namespace=NS, wire=wire) if sim else None
        loops = [Background(node).start()]
        if simulator is not None:
            loops.append(Background(simulator).start())
        try:
            yield types.SimpleNamespace(node=node, client=client, sim=simulator, loops=loops, cfg=cfg,
                                        published=recorder, steps=recorder.steps)
        finally:
            for loop in reversed(loops):
                loop.stop()
            for obj in (simulator, node, client):
                if obj is not None:
                    obj.close()


def commands(client):
    return [c for _, c in client.snapshot()[0]]


def assert_commands_safe(cmds, v_max, a_dt):
    """Every command finite, within the velocity limits, and steps within the acceleration bounds."""
    qd = np.array([c.qdot for c in cmds])
    assert np.isfinite(qd).all()
    assert (np.abs(qd) <= v_max + 1e-9).all()
    seqs = np.array([c.seq for c in cmds])
    consecutive = np.diff(seqs) == 1
    assert (np.abs(np.diff(qd, axis=0))[consecutive] <= a_dt + 1e-9).all()


# ---------------------------------------------------------------- units
def test_stop_ramp_respects_acceleration_and_stops_exactly():
    ramp = StopRamp([10.0, 5.0, np.inf], 0.001)
    qdot = np.array([0.237, -0.1, 3.0])
    path = [qdot]
    while np.any(path[-1] != 0.0):
        path.append(ramp.next(path[-1]))
    path = np.array(path)
    steps = np.abs(np.diff(path, axis=0))
    assert (steps[:, 0] <= 10.0 * 0.001 + 1e-15).all() and (steps[:, 1] <= 5.0 * 0.001 + 1e-15).all()
    assert path[1, 2] == 0.0  # no acceleration bound: stops at once
    assert (np.sign(path[:, :2]) * np.sign(qdot[:2]) >= 0).all()  # never overshoots through 0
    assert len(path) - 1 == ramp.cycles_to_stop(qdot) == math.ceil(0.237 / 0.01)
    assert ramp.time_to_stop(qdot) == pytest.approx(24 * 0.001)
    assert ramp.cycles_to_stop(np.zeros(3)) == 0
    for bad in ([0.0, 1.0, 1.0], [np.nan, 1.0, 1.0]):
        with pytest.raises(InputError):
            StopRamp(bad, 0.001)
    with pytest.raises(InputError):
        StopRamp([1.0], 0.0)


def test_watchdog_and_guard_helpers():
    dog = Watchdog(0.1)
    assert dog.stale(None, 5.0) and not dog.stale(4.95, 5.0) and dog.stale(4.8, 5.0)
    assert dog.age(None, 1.0) is None and dog.age(0.5, 1.0) == 0.5
    with pytest.raises(InputError):
        Watchdog(-1.0)
    lo, hi = -np.ones(3), np.ones(3)
    assert command_is_safe(np.array([1.0, -1.0, 0.0]), lo, hi)
    assert not command_is_safe(np.array([1.0 + 1e-6, 0.0, 0.0]), lo, hi)
    assert not command_is_safe(np.array([np.nan, 0.0, 0.0]), lo, hi)
    assert not command_is_safe(np.zeros(2), lo, hi)


def test_counters_are_thread_safe():
    counters = Counters(["a"])
    threads = [threading.Thread(target=lambda: [counters.inc("a") for _ in range(5000)])
               for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert counters["a"] == 20000 and counters.snapshot() == {"a": 20000}


def test_input_checker_counts_by_reason():
    counters = Counters()
    check = InputChecker(2, {"ee": {"twist": 3}}, wire="zenoh-ext", counters=counters)
    assert check.state(JointState(1, [0.0, 1.0]).encode()) is not None
    assert check.state(b"\x00") is None
    assert check.state(JointState(1, [0.0]).encode()) is None
    assert check.state(JointState(1, [0.0, np.inf]).encode()) is None
    assert check.target("ee", Target(1, {"twist": np.zeros(3)}).encode()) is not None
    assert check.target("arm", Target(1, {"twist": np.zeros(3)}).encode()) is None
    assert check.target("ee", Target(1, {"force": np.zeros(3)}).encode()) is None
    c = counters.snapshot()
    assert (c["state_received"], c["state_dropped"], c["state_malformed"], c["state_wrong_length"],
            c["state_non_finite"]) == (4, 3, 1, 1, 1)
    assert (c["target_received"], c["target_dropped"], c["target_unknown_task"],
            c["target_unknown_field"]) == (3, 2, 1, 1)


# ---------------------------------------------------------------- watchdogs
@pytest.mark.parametrize("trigger", ["clock", "state"])
def test_no_state_ever_gives_stale_zero_commands(trigger):
    with rig(trigger=trigger) as r:
        # (each cycle publishes its command, then its status: wait for the status too)
        assert r.client.wait_for(lambda: len(commands(r.client)) >= 20
                                 and (s := r.client.last_status()) is not None
                                 and s.counters["stale_cycles"] >= 20, 10.0)
        status = r.client.last_status()
    cmds = commands(r.client)
    assert all(c.status == STALE_STATE and not c.qdot.any() and c.state_stamp_ns == 0 for c in cmds)
    assert status.state_age_s == -1.0 and status.counters["stale_cycles"] >= 20


def lost_slots(status) -> int:
    """Deadline misses + skipped cycles the node's clock had counted when it built ``status``."""
    return status.counters["deadline_misses"] + status.counters["skipped_cycles"]


def first_status_from(statuses, seq):
    """The first status received of a cycle ``>= seq`` (None when none arrived)."""
    return next((s for s in statuses if s.seq >= seq), None)


@pytest.mark.parametrize("trigger", ["clock", "state"])
def test_stale_state_ramps_to_zero_within_bound_then_control_resumes(trigger):
    """The joint states stop: the node ramps the command to zero, exactly as the ramp counts;
    they resume: control resumes at the next cycle.

    Staleness is measured on the node's arrival clock: ``time.perf_counter`` when the node's
    loop took the state from its zenoh queue (``ControlNode._take_inputs``; the latest is
    ``node._state[1]``); a cycle is stale when it starts more than ``state_timeout`` after
    that. The node runs in this process, so that clock is the client's receipt clock too, and
    each status gives its cycle's start on it: arrival + ``state_age_s``. The simulator's
    publication time is not that clock (the delivery lies in between). Margins are whole
    periods from the node's own counters (deadline misses, skipped cycles), never seconds.
    """
    with rig(sim=True, trigger=trigger) as r:
        node, client = r.node, r.client
        step_of = r.steps  # the acceleration step h of each command [s]
        period, timeout = node.dt, node.options.state_timeout
        a_dt = node.ramp.acceleration_limits * period
        # the YAML's one-shot twist target keeps the arm moving
        assert client.wait_for(lambda: (c := client.last_command()) is not None
                               and c.status != STALE_STATE and np.abs(c.qdot).max() > 0.02, 10.0)
        time.sleep(0.2)
        r.loops[1].stop()  # the simulator stops: no more joint states
        assert client.wait_for(lambda: (c := client.last_command()) is not None
                               and c.status == STALE_STATE and not c.qdot.any(), 10.0)
        last_state, arrival = node._state  # the node's arrival clock [perf_counter s]
        seq = client.last_command().seq
        # a few more cycles, and the status of each cycle up to there
        assert client.wait_for(lambda: client.last_status().seq > seq + 2, 10.0)
        timeline, received = client.snapshot()
        assert node._state[1] == arrival  # no state arrived meanwhile
        statuses = {s.seq: s for _, s in received}
        cmds = [c for _, c in timeline]
        onset = max(k for k, c in enumerate(cmds) if c.status != STALE_STATE) + 1
        # the last state used is the last that arrived: the stale cycles are measured from it
        assert cmds[onset - 1].state_stamp_ns == last_state.stamp_ns
        zero = next(k for k in range(onset, len(timeline)) if not cmds[k].qdot.any())
        moving = cmds[onset - 1].qdot
        # exact in cycles: the ramp takes the cycles whose steps a_max * h add up to |qdot|
        # (cycles_to_stop(last command) when every h is the period, the common case)
        a = node.ramp.acceleration_limits
        reach = np.cumsum([step_of[c.seq] for c in cmds[onset:]])[:, None] * a
        count = 1 + int(np.argmax((reach >= np.abs(moving)).all(axis=1)))
        assert zero - onset + 1 == count >= 2
        assert count >= node.ramp.cycles_to_stop(moving)
        # in time, on the node's clock: each cycle from the onset on began at arrival + its
        # state age, before its command reached the client
        assert all(c.seq in statuses for c in cmds[onset - 1:zero + 1]), "a status was lost"
        start = {c.seq: arrival + statuses[c.seq].state_age_s for c in cmds[onset:zero + 1]}
        for t, c in timeline[onset:zero + 1]:
            assert arrival < start[c.seq] <= t
        # not before the timeout: the onset cycle began after arrival + timeout (its command's
        # receipt, later still, is checked against the same clock independently of the age)
        assert timeline[onset][0] - arrival > timeout
        assert statuses[cmds[onset].seq].state_age_s > timeout
        assert statuses[cmds[onset - 1].seq].state_age_s <= timeout  # the first cycle past it
        # not later than the first cycle past the timeout, plus the ramp: a cycle starts at most
        # one period after the last, plus the periods its clock lost (late cycles, skipped slots)
        lost = (lost_slots(first_status_from(list(statuses.values()), cmds[zero].seq + 1))
                - lost_slots(statuses[cmds[onset - 1].seq]))
        assert start[cmds[onset].seq] - arrival < timeout + (2 + lost) * period, lost
        bound = timeout + 2 * period + node.ramp.time_to_stop(moving) + lost * period
        assert start[cmds[zero].seq] - arrival < bound, (start[cmds[zero].seq] - arrival, bound)
        assert_commands_safe(cmds, node._v_hi, a_dt)
        # the states resume: control resumes at the next cycle after the first one arrives
        received_before = node.counters["state_received"]
        n_before = len(timeline)
        r.loops[1] = Background(r.sim).start()
        assert client.wait_for(lambda: client.last_command().status != STALE_STATE, 10.0)
        seq = client.last_command().seq
        assert client.wait_for(lambda: client.last_status().seq >= seq, 10.0)
        timeline, received = client.snapshot()
        back = next(c.seq for _, c in timeline[n_before:] if c.status != STALE_STATE)
        after = [s for _, s in received]
        base = [s for s in after if s.counters["state_received"] <= received_before][-1]
        m = min(s.seq for s in after if s.counters["state_received"] > received_before)
        # as in test_node: cycle m's status first counts the new state, cycle m or m + 1 uses
        # it, later only when the loop ran late (a first state stale on a late cycle waits for
        # the next one: the late slots are counted)
        lost = lost_slots(first_status_from(after, back)) - lost_slots(base)
        assert base.seq < back <= m + 1 + lost, (base.seq, m, back, lost)
        assert client.wait_for(lambda: np.abs(client.last_command().qdot).max() > 0.02, 10.0)
        assert_commands_safe(commands(client), node._v_hi, a_dt)


class RecordingTargets:
    """A controller proxy that records, in the node's thread, each target set or reset, the
    task's feedforward right after it and when (perf_counter s): no race with the watchdog."""

    def __init__(self, inner):
        self._inner, self.log = inner, []

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def _record(self, what, task):
        ff = self._inner.stack.tasks[task].feedforward().tolist()
        self.log.append((what, task, ff, time.perf_counter()))

    def set_checked_target(self, task, fields):
        self._inner.set_checked_target(task, fields)
        self._record("set", task)

    def reset_target(self, task):
        self._inner.reset_target(task)
        self._record("reset", task)


def test_target_timeout_resets_the_task_target():
    """A streamed target is applied, then reset when older than ``target_timeout`` -- measured
    on the node's arrival clock, which is after this client's send (same process): a reset
    comes after send + timeout."""
    recording = RecordingTargets(Controller.from_config(load_config(PANDA)))
    with rig(controller=recording, sim=True, target_timeout=0.2) as r:
        node, client = r.node, r.client
        timeout = node.options.target_timeout
        hand = node.controller.stack.tasks["hand"]
        twist = [0.0, 0.05, 0.0, 0.0, 0.0, 0.0]
        assert client.wait_for(lambda: client.last_command() is not None, 10.0)
        sent = time.perf_counter()
        client.send_target("hand", twist=twist)
        assert client.wait_for(lambda: node.counters["target_applied"] == 1, 10.0)
        assert recording.log[0][:3] == ("set", "hand", twist)
        assert client.wait_for(lambda: client.last_status().timed_out_targets == ["hand"], 10.0)
        status = client.last_status()
        assert status.counters["target_timeouts"] == 1
        assert [e[:3] for e in recording.log[1:]] == [("reset", "hand", [0.0] * 6)]
        assert recording.log[1][3] - sent > timeout  # not before its timeout
        assert not hand.feedforward().any()  # reset: zero feedforward, the pose is held
        n_statuses = len(client.snapshot()[1])
        sent = time.perf_counter()
        client.send_target("hand", twist=twist)
        assert client.wait_for(lambda: node.counters["target_applied"] == 2, 10.0)
        assert recording.log[2][:3] == ("set", "hand", twist)

        def cleared() -> bool:  # a status shows it applied (no timed-out target)
            return any(s.timed_out_targets == [] for _, s in client.snapshot()[1][n_statuses:])

        # the cycle that applied it reports no timed-out target -- unless that cycle already
        # found it older than the timeout (a loaded machine) and reset it at once
        assert client.wait_for(lambda: cleared() or len(recording.log) > 3, 10.0)
        if not cleared():
            assert recording.log[3][:2] == ("reset", "hand")
            assert recording.log[3][3] - sent > timeout  # not before its timeout
        assert node.counters["target_applied"] == 2


# ---------------------------------------------------------------- bad input
N = 7
STATE_SIZES = (8 + 1 + 8 * N + 1, 8 + 1 + 8 * N + 1 + 8 * N)  # the only valid zenoh-ext sizes
MIN_TARGET = 8 + 1 + (1 + 8) + (1 + 3 * 8)  # smallest valid target: one "position" field
nonfinite = st.sampled_from([math.nan, math.inf, -math.inf])
some_floats = st.lists(st.floats(-10, 10), max_size=12)
int32s = st.integers(-(2**31), 2**31 - 1)  # z_serialize's default int width
z_junk = st.one_of(  # other zenoh-ext layouts (wrong types)
    st.text(max_size=30), int32s, st.lists(st.integers(-5, 5), max_size=9),
    st.tuples(st.text(max_size=8), some_floats), st.tuples(int32s, st.text(max_size=8)),
    st.lists(st.text(max_size=4), max_size=4), st.dictionaries(st.text(max_size=5), int32s,
                                                               max_size=3),
).map(lambda v: zext.z_serialize(v).to_bytes())


def bad_state_zext():
    q = [0.1] * N
    return st.one_of(
        st.binary(max_size=300).filter(lambda b: len(b) not in STATE_SIZES),
        z_junk.filter(lambda b: len(b) not in STATE_SIZES),
        st.integers(0, 20).filter(lambda n: n != N).map(lambda n: JointState(1, [0.0] * n).encode()),
        st.integers(1, 20).filter(lambda n: n != N).map(lambda n: JointState(1, q, [0.0] * n).encode()),
        st.tuples(st.integers(0, N - 1), nonfinite, st.booleans()).map(
            lambda a: JointState(1, *([[x if i != a[0] else a[1] for i, x in enumerate(q)], q][::-1]
                                      if a[2] else [[x if i != a[0] else a[1] for i, x in enumerate(q)]]
                                      )).encode()),
        st.binary(min_size=1, max_size=8).map(lambda tail: JointState(1, q).encode() + tail),
        st.integers(MAX_PAYLOAD_BYTES + 1, MAX_PAYLOAD_BYTES + 4000).map(lambda n: b"\x07" * n),
        st.integers(MAX_PAYLOAD_BYTES // 8 + 1, MAX_PAYLOAD_BYTES // 8 + 50).map(
            lambda n: JointState(1, [0.0] * n).encode()),  # well formed, but too large
    )


def bad_target_zext():
    return st.one_of(
        st.binary(max_size=MIN_TARGET - 1),
        z_junk.filter(lambda b: len(b) < MIN_TARGET),
        st.sampled_from(["force", "pose", ""]).map(lambda k: Target(1, {k: np.zeros(3)}).encode()),
        st.sampled_from([("twist", 5), ("position", 4), ("quaternion", 3), ("twist", 0)]).map(
            lambda f: Target(1, {f[0]: np.zeros(f[1])}).encode()),
        nonfinite.map(lambda x: Target(1, {"position": np.array([0.4, x, 0.4])}).encode()),
        st.just(Target(1, {}).encode()),
        st.binary(min_size=1, max_size=8).map(
            lambda tail: Target(1, {"position": np.zeros(3)}).encode() + tail),
        st.integers(MAX_PAYLOAD_BYTES + 1, MAX_PAYLOAD_BYTES + 4000).map(lambda n: b"\x01" * n),
    )


def bad_json():
    def is_json(b):
        try:
            import json
            json.loads(b)
        except ValueError:
            return False
        return True

    good_q = "[" + ",".join(["0.1"] * N) + "]"
    return st.one_of(
        st.binary(max_size=200).filter(lambda b: not is_json(b)),
        st.sampled_from([
            b"{}", b"[]", b"null", b"1", b'"stamp_ns"',
            b'{"stamp_ns": 1.5, "position": ' + good_q.encode() + b"}",
            b'{"stamp_ns": "1", "position": ' + good_q.encode() + b"}",
            b'{"stamp_ns": true, "position": ' + good_q.encode() + b"}",
            b'{"stamp_ns": 1, "position": "0.1"}',
            b'{"stamp_ns": 1, "position": {"a": 1}}',
            b'{"stamp_ns": 1, "position": [[0.1]]}',
            b'{"stamp_ns": 1, "position": [true, 0, 0, 0, 0, 0, 0]}',
            b'{"stamp_ns": 1, "position": [NaN, 0, 0, 0, 0, 0, 0]}',
            b'{"stamp_ns": 1, "position": [Infinity, 0, 0, 0, 0, 0, 0]}',
            b'{"stamp_ns": 1, "position": [1e999, 0, 0, 0, 0, 0, 0]}',
            b'{"stamp_ns": 99999999999999999999, "position": ' + good_q.encode() + b"}",
            b'{"stamp_ns": 1, "position": ' + good_q.encode() + b', "effort": []}',
            b'{"stamp_ns": 1, "position": ' + good_q.encode() + b', "velocity": [0]}',
            b"[" * 10000 + b"]" * 10000,
        ]),
        st.integers(MAX_PAYLOAD_BYTES + 1, MAX_PAYLOAD_BYTES + 4000).map(
            lambda n: b'{"stamp_ns": 1, "position": [' + b"0," * (n // 2) + b"0]}"),
    )


def bad_json_state():
    return st.one_of(bad_json(), st.integers(0, 20).filter(lambda n: n != N).map(
        lambda n: ('{"stamp_ns": 1, "position": [' + ",".join(["0"] * n) + "]}").encode()))


def bad_json_target():
    """Bad for the Panda's "hand" task (twist 6, position 3, quaternion 4)."""
    sizes = {"twist": 6, "position": 3, "quaternion": 4}
    wrong = st.sampled_from(sorted(sizes)).flatmap(
        lambda f: st.integers(0, 9).filter(lambda n: n != sizes[f]).map(lambda n: (f, n)))
    return st.one_of(
        bad_json(),
        wrong.map(lambda fn: (f'{{"stamp_ns": 1, "{fn[0]}": [' + ",".join(["0"] * fn[1])
                              + "]}").encode()),
        st.just(b'{"stamp_ns": 1}'), st.just(b'{"stamp_ns": 1, "force": [0, 0, 0]}'),
        st.just(b'{"stamp_ns": 1, "position": [0, NaN, 0]}'),
        st.just(b'{"position": [0, 0, 0]}'),
    )


@pytest.mark.parametrize("wire, key, trigger", [
    *[(wire, key, "clock") for key in ("state", "target") for wire in ("zenoh-ext", "json")],
    ("zenoh-ext", "state", "state")])
def test_bad_input_is_dropped_counted_and_never_reaches_the_command(wire, key, trigger):
    """1000 malformed payloads on each input key (joint state; the targets: the "hand" task's
    key, an unknown task's and a nested one), in each wire format; the states also with
    ``trigger: state`` (there each one rings the loop's bell)."""
    examples = 1000
    with rig(sim=True, wire=wire, trigger=trigger) as r:
        node, client = r.node, r.client
        assert client.wait_for(lambda: (c := client.last_command()) is not None
                               and c.status != STALE_STATE, 10.0)
        sent: Counter = Counter()
        keys = {"state": client.keys.state, "hand": client.keys.target("hand"),
                "nope": client.keys.target("nope"), "deep": client.keys.target("hand/extra")}
        if wire == "zenoh-ext" and key == "state":
            payloads = st.tuples(st.just("state"), bad_state_zext())
        elif wire == "zenoh-ext":
            payloads = st.one_of(st.tuples(st.just("hand"), bad_target_zext()),
                                 st.tuples(st.sampled_from(["nope", "deep"]), st.binary(max_size=80)))
        elif key == "state":
            payloads = st.tuples(st.just("state"), bad_json_state())
        else:
            payloads = st.one_of(st.tuples(st.just("hand"), bad_json_target()),
                                 st.tuples(st.just("nope"), bad_json_target()))

        @settings(derandomize=True, deadline=None, max_examples=examples, database=None,
                  suppress_health_check=list(HealthCheck))
        @given(case=payloads)
        def bombard(case):
            kind, payload = case
            client.send_raw(keys[kind], payload)
            sent["all_state" if kind == "state" else "all_target"] += 1

        bombard()
        assert sent["all_state" if key == "state" else "all_target"] == examples
        done = client.wait_for(lambda: node.counters["state_dropped"] == sent["all_state"]
                               and node.counters["target_dropped"] == sent["all_target"], 30.0)
        counts = node.counters.snapshot()
        assert done, (dict(sent), {k: v for k, v in counts.items() if k.startswith(key)
                                   or k in ("cycles", "deadline_misses", "skipped_cycles")},
                      f"backlog {len(node._backlog)}")
        # the status over zenoh reports the counts, and the loop is still controlling
        assert client.wait_for(
            lambda: client.last_status().counters["state_dropped"] == sent["all_state"]
            and client.last_status().counters["target_dropped"] == sent["all_target"], 2.0)
        seq = client.last_command().seq
        assert client.wait_for(lambda: client.last_command().seq > seq + 20
                               and client.last_command().status != STALE_STATE, 5.0)
        assert node.counters["target_applied"] == 0 and node.counters["guard_rejected"] == 0
        assert r.loops[0].running
    assert_commands_safe(commands(client), node._v_hi, node.ramp.acceleration_limits * node.dt)


# ---------------------------------------------------------------- solver failure: fallback
class _AlwaysFail(Method):
    """A method whose solve always raises a SolverError."""

    name = "always_fail"

    def solve(self, levels, box, gradient=None):
        raise SolverError("injected", "always fails", status="injected")


class _NanOut(Method):
    """A method whose command is NaN."""

    name = "nan_out"

    def solve(self, levels, box, gradient=None):
        from controller.problem import Solution
        return Solution(qdot=np.full(box.n, np.nan), scales=[1.0] * len(levels),
                        residuals=[0.0] * len(levels), saturated=(), status="ok",
                        solve_time=0.0, method="nan_out")


@pytest.mark.parametrize("bad_method", ["always_fail", "nan_out"])
def test_solver_failure_falls_back_along_the_chain(monkeypatch, bad_method):
    monkeypatch.setitem(methods.REGISTRY, bad_method,
                        {"always_fail": _AlwaysFail, "nan_out": _NanOut}[bad_method])
    cfg = load_config(PANDA)
    ctrl = Controller.from_config(cfg, method=bad_method)
    backup = ctrl.fallback[0]  # the next method of the chain (then ..., zero)
    assert backup != "zero" and ctrl.fallback[-1] == "zero"
    ref = Controller.from_config(load_config(PANDA), method=backup)
    rng = np.random.default_rng(3)
    states = {}
    with rig(controller=ctrl) as r:
        client = r.client
        step_of = r.steps  # the acceleration step of each command (the node's h)
        assert client.wait_for(lambda: client.last_command() is not None, 10.0)
        for _ in range(10):
            q = cfg.q0 + rng.normal(0.0, 0.05, 7)
            stamp = client.send_state(q)
            states[stamp] = q
            assert client.wait_for(
                lambda s=stamp: any(c.state_stamp_ns == s for c in commands(client)), 10.0)
            time.sleep(0.005)
        assert client.wait_for(lambda: client.last_status().counters["fallbacks"] >= 10, 10.0)
        # the last status of a solved cycle: on a slow machine the state may have timed out
        # since the last one was sent (then the node holds still: stale, no method)
        status = next(s for _, s in reversed(client.snapshot()[1]) if s.method)
        assert status.method == backup and status.fallback == backup
        assert status.status not in (STALE_STATE, GUARD_REJECTED, STEP_ERROR)
    # replay the node's history on the backup method alone: the same commands (all it sent)
    cmds = published(r)
    first = next(k for k, c in enumerate(cmds) if c.state_stamp_ns)
    tail = cmds[first - 1:]
    assert [c.seq for c in tail] == list(range(tail[0].seq, tail[-1].seq + 1))
    checked = 0
    for prev, cmd in itertools.pairwise(tail):
        if cmd.status == STALE_STATE:
            continue
        expected = ref.step(states[cmd.state_stamp_ns], qdot_prev=prev.qdot,
                            h=step_of[cmd.seq])
        np.testing.assert_allclose(cmd.qdot, expected.qdot, rtol=0, atol=1e-9)
        assert cmd.status == expected.status
        checked += 1
    assert checked >= 10
    assert_commands_safe(cmds, r.node._v_hi, r.node.ramp.acceleration_limits * r.node.dt)


# ---------------------------------------------------------------- the node's own final guard
class Misbehaving:
    """A controller proxy whose cycle returns a bad command or raises (the node must not publish
    it)."""

    def __init__(self, inner, mode):
        self._inner, self.mode, self.calls = inner, mode, 0

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def cycle(self, q, *, qdot_prev=None, h=None):
        self.calls += 1
        result = self._inner.cycle(q, qdot_prev=qdot_prev, h=h)
        if self.calls <= 30:  # behave at first: the arm moves, the ramp has work to do
            return result
        if self.mode == "raise":
            raise InputError("q", "something", "injected")
        sol = result.solution
        sol.qdot = np.full(self._inner.n, np.nan) if self.mode == "nan" else result.box.upper + 0.5
        return result


@pytest.mark.parametrize("mode, status, trigger", [
    ("nan", GUARD_REJECTED, "clock"), ("outside", GUARD_REJECTED, "clock"),
    ("raise", STEP_ERROR, "clock"), ("outside", GUARD_REJECTED, "state"),
    ("raise", STEP_ERROR, "state")])
def test_final_guard_never_publishes_a_bad_command(mode, status, trigger):
    bad = Misbehaving(Controller.from_config(load_config(PANDA)), mode)
    with rig(controller=bad, sim=True, trigger=trigger) as r:
        assert r.client.wait_for(lambda: (c := r.client.last_command()) is not None
                                 and c.status == status and not c.qdot.any(), 10.0)
        counters = r.node.counters.snapshot()
    assert counters["guard_rejected" if status == GUARD_REJECTED else "step_errors"] > 0
    cmds = commands(r.client)
    assert_commands_safe(cmds, r.node._v_hi, r.node.ramp.acceleration_limits * r.node.dt)
