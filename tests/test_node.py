"""The control node over real zenoh sessions on 127.0.0.1: end to end, keys, config, CLI."""

from __future__ import annotations

import json
import os
import signal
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
from controller.errors import ConfigError, InputError, UnknownNameError
from controller.node.cli_common import load_node_config, namespace_of
from controller.node.client import Background, NodeClient
from controller.node.clock import RateClock, frozen_heap
from controller.node.keys import Keys, default_namespace
from controller.node.node import ControlNode, NodeOptions
from controller.node.session import (
    DEFAULT_NODE_ENDPOINT,
    SessionSettings,
    client_settings,
    free_tcp_port,
    node_settings,
)
from controller.node.wire import ENCODINGS, JointState
from controller.runtime import Controller

ROOT = Path(__file__).resolve().parents[1]
PANDA = str(ROOT / "config" / "panda.yaml")
NS = "redctl/panda"


@contextmanager
def running_node(*, wire="zenoh-ext", status_every=1, node_extra=None, client_extra=None,
                 record=0, **option_kwargs):
    """A Panda node (config/panda.yaml) in a thread, and a client, on a free loopback port."""
    port = free_tcp_port()
    cfg = load_config(PANDA)
    controller = Controller.from_config(cfg)
    with node_settings(port, extra=node_extra).open() as s_node, \
            client_settings(port, extra=client_extra).open() as s_client:
        node = ControlNode(controller, s_node, NodeOptions(namespace=NS, wire=wire,
                                                           status_every=status_every,
                                                           **option_kwargs), record=record)
        client = NodeClient(s_client, NS, wire=wire, block=True)
        bg = Background(node).start()
        try:
            yield node, client, port
        finally:
            bg.stop()
            node.close()
            client.close()


def wait_connected(client: NodeClient, timeout: float = 5.0) -> None:
    assert client.wait_for(lambda: client.last_command() is not None, timeout), "no command arrived"


def command_for(client: NodeClient, stamp: int):
    """(arrival time, the first command computed from the state stamped ``stamp``, the one before)."""
    cmds, _ = client.snapshot()
    for k, (t, cmd) in enumerate(cmds):
        if cmd.state_stamp_ns == stamp:
            return t, cmd, (cmds[k - 1][1] if k > 0 else None)
    return None


def first_status_from(statuses, seq: int):
    """The first status received of a cycle ``>= seq`` (None when none arrived)."""
    return next((s for s in statuses if s.seq >= seq), None)


@pytest.mark.parametrize("wire", ["zenoh-ext", "json"])
def test_state_in_command_out_equals_controller_step(wire, record_steps):
    """Every command computed from a state equals ``Controller.step`` replayed on the same
    history (the state it names, the command before it, the node's step ``h``), and a new
    state is used by the next cycle that starts after it arrives -- on the node's clock and its own counters, never
    timed against a bound. Half the states come from the client over loopback, half are put
    on the node's own session: zenoh hands those to the node's queue before ``put`` returns,
    so their arrival is known exactly, without the machine's transport delay."""
    ref = Controller.from_config(load_config(PANDA))  # its own stack: same YAML, same targets
    cfg = load_config(PANDA)
    rng = np.random.default_rng(7)
    target = {"position": [0.45, 0.1, 0.45], "quaternion": [1.0, 0.0, 0.0, 0.0],
              "twist": [0.02, 0.0, 0.0, 0.0, 0.0, 0.0]}
    ref.set_target("hand", **target)
    states: dict[int, np.ndarray] = {}
    sent: list[int] = []  # stamps in the order sent: the i-th is the node's state_received i
    in_queue: dict[int, float] = {}  # local states: put() returned [perf_counter s]
    taken: dict[int, float] = {}  # node._state[1]: when the node's loop took it
    with running_node(wire=wire, target_timeout=60.0) as (node, client, _):
        step_of = record_steps(node)  # the acceleration step of each command (the node's h)
        local = node.session.declare_publisher(node.keys.state,
                                               encoding=zenoh.Encoding(ENCODINGS[wire]))
        wait_connected(client)
        client.send_target("hand", **target)
        assert client.wait_for(lambda: node.counters["target_applied"] >= 1, 10.0)
        # statuses too (their subscriber may match later than the commands'): the arrival of
        # each state is located by the status stream, so it must run before the first state
        assert client.wait_for(lambda: client.last_status() is not None, 10.0)
        for i in range(15):
            q = cfg.q0 + rng.normal(0.0, 0.05, 7)
            if i % 2:
                stamp = time.time_ns()
                local.put(JointState(stamp, q).encode(wire))
                in_queue[stamp] = time.perf_counter()
            else:
                stamp = client.send_state(q)
            states[stamp] = q
            sent.append(stamp)
            assert client.wait_for(lambda s=stamp: command_for(client, s) is not None, 10.0)
            state, taken[stamp] = node._state  # the latest until the next one is sent
            assert state.stamp_ns == stamp
            time.sleep(0.01)
        # the status of the cycle that used the last state (published after its command)
        last_use = command_for(client, sent[-1])[1].seq
        assert client.wait_for(
            lambda: first_status_from([s for _, s in client.snapshot()[1]], last_use) is not None,
            10.0)
        local.undeclare()
    cmds = [c for _, c in client.snapshot()[0]]
    statuses = [s for _, s in client.snapshot()[1]]
    first = next(k for k, c in enumerate(cmds) if c.state_stamp_ns)
    assert first > 0 and [c.seq for c in cmds[first - 1:]] == list(
        range(cmds[first - 1].seq, cmds[-1].seq + 1))  # nothing lost from there on
    stepped = 0
    for prev, cmd in zip(cmds[first - 1:], cmds[first:]):
        if cmd.status == "stale_state":
            continue  # the node did not step: the stop ramp ran
        expected = ref.step(states[cmd.state_stamp_ns], qdot_prev=prev.qdot,
                            h=step_of[cmd.seq])
        np.testing.assert_allclose(cmd.qdot, expected.qdot, rtol=0, atol=1e-9)
        assert cmd.status == expected.status
        np.testing.assert_allclose(cmd.scales, expected.scales, atol=1e-12)
        stepped += 1
    assert stepped >= 15
    first_use: dict[int, int] = {}
    for c in cmds:
        first_use.setdefault(c.state_stamp_ns, c.seq)
    by_seq = {s.seq: s for s in statuses}
    assert statuses[-1].counters["state_received"] == len(sent)
    assert statuses[-1].counters["state_dropped"] == 0
    for i, stamp in enumerate(sent):
        k = first_use[stamp]
        if stamp in in_queue:
            # the last cycle that did not use it began before it was in the node's queue:
            # its start is the take of the state it had (the one before) + its state age
            assert k - 1 in by_seq, "a status was lost"
            began = taken[sent[i - 1]] + by_seq[k - 1].state_age_s
            assert began < in_queue[stamp], (i, k, in_queue[stamp] - began)
        # and by the node's counters: cycle p, the last whose status does not count the state
        # (state_received), read its input before the state was counted; cycle m, the first
        # whose status counts it, took it (or ended after a zenoh callback counted it), so
        # cycles m or m + 1 use it -- later only when its loop ran late (a callback that lost
        # the interpreter lock to the loop between counting and storing): deadline misses
        base = [s for s in statuses if s.counters["state_received"] <= i][-1]
        m = min(s.seq for s in statuses if s.counters["state_received"] > i)
        misses = (first_status_from(statuses, k).counters["deadline_misses"]
                  - base.counters["deadline_misses"])  # at the waits after cycles p .. k - 1
        assert base.seq < k <= m + 1 + misses, (i, base.seq, m, k, misses)


def test_status_reports_solution_and_counters():
    """The status of the cycle that used a state: its solution, counters, and times that fit
    in what the client measured around it (the node runs in this process: its arrival clock,
    ``node._state[1]``, is the client's ``perf_counter``)."""
    with running_node(status_every=1) as (node, client, _):
        wait_connected(client)
        cfg = load_config(PANDA)
        sent = time.perf_counter()
        stamp = client.send_state(cfg.q0)
        assert client.wait_for(lambda: command_for(client, stamp) is not None, 10.0)
        used = command_for(client, stamp)[1]
        assert client.wait_for(lambda: first_status_from(
            [s for _, s in client.snapshot()[1]], used.seq) is not None, 10.0)
        received, status = next((t, s) for t, s in client.snapshot()[1] if s.seq == used.seq)
        arrival = node._state[1]  # the only state sent: still the latest
    assert node._state[0].stamp_ns == stamp
    assert status.status == used.status != "stale_state"
    assert status.method == "hqp" and status.fallback == ""
    assert len(status.scales) == 2 and len(status.residuals) == 2
    assert 0.0 < status.solve_time_s <= status.cycle_time_s
    # not stale: no older than the state timeout when the cycle began
    assert 0.0 <= status.state_age_s <= node.options.state_timeout
    # sent -> arrival -> cycle start (arrival + age) -> cycle end -> status received
    assert sent <= arrival
    assert arrival + status.state_age_s + status.cycle_time_s <= received
    assert status.counters["state_received"] == 1 and status.counters["state_dropped"] == 0
    assert status.counters["cycles"] >= status.seq


def test_status_decimation():
    with running_node(status_every=5) as (_, client, _):
        wait_connected(client)
        assert client.wait_for(lambda: len(client.snapshot()[1]) >= 10, 10.0)
        seqs = [s.seq for _, s in client.snapshot()[1]]
    # every 5th cycle, none between (counted in cycles: the status and command subscribers
    # may start receiving at different cycles)
    assert all(seq % 5 == 0 for seq in seqs)
    assert np.diff(seqs).tolist() == [5] * (len(seqs) - 1)


def test_config_queryable_and_liveliness():
    with running_node() as (node, client, _):
        wait_connected(client)
        doc = client.query_config(timeout=10.0)
        assert doc is not None
        assert doc["method"] == "hqp" and doc["fallback"] == ["sns", "zero"]
        assert doc["namespace"] == NS and doc["rate_hz"] == pytest.approx(1000.0)
        assert doc["tasks"]["hand"]["target_fields"] == {"twist": 6, "position": 3, "quaternion": 4}
        assert doc["keys"]["cmd"] == f"{NS}/cmd/joint_velocity"
        assert len(doc["joint_names"]) == 7
        assert client.node_alive(timeout=10.0)
        node.close()
        assert client.wait_for(lambda: not client.node_alive(timeout=0.3), 10.0)


def test_usrpwd_authentication_on_loopback(tmp_path):
    users = tmp_path / "users.txt"
    users.write_text("robot:s3cret\n")
    auth = {"transport/auth/usrpwd/user": "node", "transport/auth/usrpwd/password": "nodepw",
            "transport/auth/usrpwd/dictionary_file": str(users)}
    good = {"transport/auth/usrpwd/user": "robot", "transport/auth/usrpwd/password": "s3cret"}
    with running_node(node_extra=auth, client_extra=good) as (_, client, port):
        wait_connected(client)
        bad = {"transport/auth/usrpwd/user": "robot", "transport/auth/usrpwd/password": "wrong"}
        with client_settings(port, extra=bad).open() as s_bad:
            intruder = NodeClient(s_bad, NS)
            seq = client.last_command().seq
            # 500 cycles published to the authorised client, none to the intruder
            assert client.wait_for(lambda: client.last_command().seq >= seq + 500, 10.0)
            assert intruder.last_command() is None  # never connected: nothing received
            intruder.close()
        assert client.last_command().seq > 0


def test_keys_and_namespace():
    keys = Keys("redctl/panda")
    assert (keys.state, keys.cmd, keys.status, keys.config, keys.alive) == (
        "redctl/panda/state/joints", "redctl/panda/cmd/joint_velocity", "redctl/panda/status",
        "redctl/panda/config", "redctl/panda/alive")
    assert keys.target("hand") == "redctl/panda/target/hand"
    assert default_namespace("panda") == "redctl/panda"
    assert default_namespace("my robot*") == "redctl/my_robot_"
    cfg = load_config(PANDA)
    assert namespace_of(cfg) == "redctl/panda" and namespace_of(cfg, "x/y") == "x/y"
    seed = load_config(str(ROOT / "config" / "seed" / "ex3_4r.yaml"))
    assert namespace_of(seed) == "redctl/planar_4r"  # no node.namespace in that YAML


@pytest.mark.parametrize("kwargs, error", [
    ({"namespace": "/bad"}, InputError), ({"namespace": "a/*"}, InputError),
    ({"namespace": "a//b"}, InputError), ({"namespace": "a b"}, InputError),
    ({"namespace": "ok", "wire": "cdr"}, UnknownNameError),
    ({"namespace": "ok", "state_timeout": 0.0}, InputError),
    ({"namespace": "ok", "status_every": 0}, InputError),
    ({"namespace": "ok", "freeze_heap": 1}, InputError),
])
def test_node_options_validated(kwargs, error):
    with pytest.raises(error):
        NodeOptions(**kwargs)


def test_rate_override_rebuilds_the_stack(tmp_path):
    cfg = load_node_config(PANDA, rate_hz=500.0)
    assert cfg.dt == pytest.approx(0.002) and cfg.stack.dt == pytest.approx(0.002)
    assert cfg.file == PANDA
    assert load_node_config(PANDA).dt == pytest.approx(0.001)  # the YAML's 1 kHz
    raw = dict(load_config(PANDA).raw)
    raw.pop("control")  # no rate in the YAML: the node runs at 500 Hz
    no_rate = tmp_path / "no_rate.yaml"
    no_rate.write_text(json.dumps(raw))  # JSON is YAML
    assert load_node_config(str(no_rate)).rate_hz == pytest.approx(500.0)


def test_session_settings_defaults_and_overrides(tmp_path):
    node = SessionSettings.from_sources({}).zenoh_config_object()
    assert json.loads(node.get_json("mode")) == "peer"
    assert json.loads(node.get_json("scouting/multicast/enabled")) is False
    assert json.loads(node.get_json("listen/endpoints")) == [DEFAULT_NODE_ENDPOINT]
    client = SessionSettings.from_sources({"listen": ["tcp/127.0.0.1:7000"]}, role="client")
    cfg = client.zenoh_config_object()
    assert json.loads(cfg.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7000"]
    assert json.loads(cfg.get_json("listen/endpoints")) == ["tcp/127.0.0.1:0"]
    cli = SessionSettings.from_sources({"listen": ["tcp/127.0.0.1:7000"]},
                                       listen=["tcp/127.0.0.1:7001"])
    assert cli.listen == ("tcp/127.0.0.1:7001",)
    file = tmp_path / "z.json5"
    file.write_text('{ mode: "router", listen: { endpoints: ["tcp/127.0.0.1:7002"] } }')
    from_file = SessionSettings.from_sources({}, zenoh_config=str(file)).zenoh_config_object()
    assert json.loads(from_file.get_json("mode")) == "router"
    assert json.loads(from_file.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7002"]
    with pytest.raises(ConfigError) as info:
        SessionSettings.from_sources({"listen": ["nowhere"], "mode": "satellite"},
                                     zenoh_config=str(tmp_path / "missing.json5"))
    assert len(info.value.problems) == 3


def test_rate_clock_absolute_deadlines_and_skips():
    clock = RateClock(500.0)
    t0 = clock.start()
    deadlines = [clock.wait() for _ in range(50)]
    slots = np.diff([t0, *deadlines]) / 0.002  # whole periods apart: absolute, no drift
    np.testing.assert_allclose(slots, np.round(slots), rtol=0, atol=1e-6)
    assert round(sum(slots)) == 50 + clock.skipped_cycles
    assert time.perf_counter() >= deadlines[-1]
    misses, skipped = clock.deadline_misses, clock.skipped_cycles
    time.sleep(0.0075)  # overrun: the next deadline is missed by more than two periods
    before = time.perf_counter()
    late = clock.wait()
    now = time.perf_counter()
    assert clock.deadline_misses == misses + 1 and clock.skipped_cycles >= skipped + 2
    # the slot run is the last one already due when wait() looked (between before and now)
    assert late <= now and before < late + 0.002
    assert (late - t0) / 0.002 == pytest.approx(round((late - t0) / 0.002), abs=1e-6)
    span = time.perf_counter() - t0
    # every wake is at or after its deadline: never faster than the nominal rate, and at least
    # the rate seen from outside over the longer span
    assert 0.0 < clock.achieved_rate() <= 500.0 * (1 + 1e-9)
    assert clock.cycles / span <= clock.achieved_rate() * (1 + 1e-9)


def test_rate_clock_spin_lets_other_threads_run():
    # another Python thread (a client's zenoh callback in the node's process) needs the GIL: a
    # pure-Python spin would hold it until the interpreter forces a switch; the clock's spin
    # releases it on every turn. With forced switches turned off, another thread runs during
    # the spin only if it does.
    ran, stop = [], threading.Event()

    def sleeper() -> None:
        while not stop.is_set():
            time.sleep(0.001)
            ran.append(time.perf_counter())

    interval = sys.getswitchinterval()
    thread = threading.Thread(target=sleeper)
    thread.start()
    sys.setswitchinterval(1000.0)
    try:
        clock = RateClock(50.0, spin_s=1.0)  # spins the whole period, never sleeps
        t_start = clock.start()
        for _ in range(10):
            clock.wait()
        t_end = time.perf_counter()
    finally:
        sys.setswitchinterval(interval)
        stop.set()
        thread.join()
    assert clock.cycles == 10
    assert any(t_start < t < t_end for t in ran)  # the other thread ran while the clock spun


class _Cycle:
    """An object in a reference cycle: unreachable garbage only the cyclic collector frees."""

    def __init__(self, freed: list[str], name: str) -> None:
        self.me, self.name, self.freed = self, name, freed

    def __del__(self) -> None:
        self.freed.append(self.name)


def test_frozen_heap_keeps_old_objects_from_collections_and_hands_them_back():
    import gc

    assert gc.get_freeze_count() == 0
    freed: list[str] = []
    _Cycle(freed, "before")  # garbage on entry: frozen, so a collection in the body skips it
    with frozen_heap():
        frozen = gc.get_freeze_count()
        assert frozen > 1000  # the test process's objects
        _Cycle(freed, "inside")  # made in the body: collected as usual
        with frozen_heap():  # a second loop in the process (node + simulator): one freeze
            gc.collect()
            assert gc.get_freeze_count() == frozen
        assert freed == ["inside"]
        assert gc.get_freeze_count() == frozen  # the outermost body unfreezes, not the inner
    assert gc.get_freeze_count() == 0
    gc.collect()
    assert freed == ["inside", "before"]  # handed back: nothing leaks
    with frozen_heap(False):
        assert gc.get_freeze_count() == 0
    gc.freeze()  # frozen by someone else before: left frozen
    try:
        with frozen_heap():
            pass
        assert gc.get_freeze_count() > 0
    finally:
        gc.unfreeze()


@pytest.mark.parametrize("freeze", [True, False])
def test_the_node_loop_runs_in_a_frozen_heap_unless_told_not_to(freeze):
    import gc

    port = free_tcp_port()
    seen: list[int] = []
    with node_settings(port).open() as session:
        node = ControlNode(Controller.from_config(load_config(PANDA)), session,
                           NodeOptions(namespace="test/heap", freeze_heap=freeze))
        real_cycle = node.cycle

        def cycle():
            seen.append(gc.get_freeze_count())
            return real_cycle()

        node.cycle = cycle
        node.run(duration=0.05)
        node.close()
    assert seen and all((n > 1000) == freeze for n in seen)
    assert gc.get_freeze_count() == 0


def _redctl() -> list[str]:
    exe = Path(sys.executable).with_name("redctl")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "controller.node.cli_serve"]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_serve_subprocess_clean_shutdown(sig):
    port = free_tcp_port()
    cmd = [*_redctl(), "serve", PANDA, "--listen", f"tcp/127.0.0.1:{port}", "--rate", "500"]
    if cmd[1] == "-m":
        cmd.remove("serve")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        with client_settings(port).open() as session:
            client = NodeClient(session, NS)
            assert client.wait_for(lambda: client.last_command() is not None, 30.0), \
                proc.stderr.read1().decode() if proc.poll() is not None else "no command"
            assert client.query_config(timeout=10.0)["rate_hz"] == pytest.approx(500.0)
            signalled_ns = time.time_ns()  # the node stamps commands on the same clock
            proc.send_signal(sig)
            rc = proc.wait(timeout=30.0)
            time.sleep(0.1)  # commands still in flight
            after = [c.seq for _, c in client.snapshot()[0] if c.stamp_ns > signalled_ns]
            # the loop stops at once: at most the cycle under way computes a command after it
            assert len(after) <= 1, after
            client.close()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    err = proc.stderr.read().decode()
    assert rc == 0, err
    assert "stopped after" in err


def test_session_settings_mapping_applies_over_the_defaults():
    mapping = {"transport": {"auth": {"usrpwd": {"user": "u", "password": "p"}}},
               "scouting/gossip/enabled": False}
    settings = SessionSettings.from_sources({"zenoh_config": mapping, "mode": "peer"},
                                            listen=["tcp/127.0.0.1:7005"])
    cfg = settings.zenoh_config_object()
    assert json.loads(cfg.get_json("transport/auth/usrpwd/user")) == "u"
    assert json.loads(cfg.get_json("scouting/gossip/enabled")) is False
    assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False  # the default kept
    assert json.loads(cfg.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7005"]
    router = SessionSettings.from_sources({"mode": "client", "connect": ["tcp/10.0.0.1:7447"]})
    cfg = router.zenoh_config_object()
    assert json.loads(cfg.get_json("mode")) == "client"
    assert json.loads(cfg.get_json("listen/endpoints")) == []
    assert json.loads(cfg.get_json("connect/endpoints")) == ["tcp/10.0.0.1:7447"]
