"""Node hardening over real zenoh sessions on 127.0.0.1: implausible targets and states, stamps,
non-finite rows, and acceleration-continuous commands in every regime (docs/node.md)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from test_node_safety import PANDA, assert_commands_safe, commands, published, rig

from controller.config import load_config
from controller.node.client import Background, NodeClient
from controller.node.node import STALE_STATE, STEP_ERROR, ControlNode, NodeOptions
from controller.node.plausibility import Plausibility, Ranges, chain_reach
from controller.node.safety import command_is_safe
from controller.node.session import client_settings, free_tcp_port, node_settings
from controller.runtime import Controller

WAIT = 20.0  # liveness bound of every wait [s]: generous, a slow machine only waits longer


def _a_dt(node):
    return node.ramp.acceleration_limits * node.dt


def _running(client):
    return client.wait_for(lambda: (c := client.last_command()) is not None
                           and c.status != STALE_STATE, WAIT)


def _hand_position(robot, q):
    robot.update(q)
    return np.array(robot.data.oMf[robot.frame_id("panda_hand_tcp")].translation)


# ---------------------------------------------------------------- units
def test_ranges_are_validated_at_construction():
    for bad in ({"state_tolerance": -0.1}, {"state_velocity_factor": 0.5},
                {"max_linear_speed": 0.0}, {"max_angular_speed": float("nan")},
                {"target_reach_margin": True}):
        with pytest.raises(Exception, match=next(iter(bad))):
            Ranges(**bad)


def test_plausibility_of_each_field_kind():
    cfg = load_config(PANDA)
    robot, tasks = cfg.stack.robot, cfg.stack.tasks
    p = Plausibility(robot, tasks, Ranges())
    reach = chain_reach(robot, "panda_hand_tcp")
    # the reach bound holds over random configurations (an FK oracle)
    rng = np.random.default_rng(0)
    for _ in range(200):
        robot.update(robot.random_configuration(rng))
        assert np.linalg.norm(robot.data.oMf[robot.frame_id("panda_hand_tcp")].translation) <= reach
    assert p.target("hand", {"position": np.array([0.4, 0.0, 0.5])}) is None
    assert "reach" in p.target("hand", {"position": np.array([1e308, -1e308, 1e308])})
    assert "reach" in p.target("hand", {"position": np.array([reach + 0.6, 0.0, 0.0])})
    assert p.target("hand", {"quaternion": np.array([0.0, 0.0, 0.0, 2.0])}) is None
    assert "normalis" in p.target("hand", {"quaternion": np.zeros(4)})
    assert "normalis" in p.target("hand", {"quaternion": np.array([1e308, 0.0, 0.0, 0.0])})
    assert p.target("hand", {"twist": np.array([1.0, 0.0, 0.0, 0.0, 0.0, 3.0])}) is None
    assert "m/s" in p.target("hand", {"twist": np.array([2.5, 0.0, 0.0, 0.0, 0.0, 0.0])})
    assert "rad/s" in p.target("hand", {"twist": np.array([0.0, 0.0, 0.0, 7.0, 0.0, 0.0])})
    assert p.target("elbow", {"position": np.array([0.0, 0.2, 0.4])}) is None
    assert "reach" in p.target("elbow", {"position": np.array([0.0, 1.5, 0.0])})
    lo, hi = robot.lower_position_limits, robot.upper_position_limits
    assert p.state(0.5 * (lo + hi), np.zeros(0)) is None
    assert p.state(hi + 0.04, np.zeros(0)) is None  # within the tolerance
    assert "joint 0" in p.state(np.full(7, 10.0), np.zeros(0))
    assert "velocity" in p.state(0.5 * (lo + hi), 2.1 * robot.velocity_limits)


def test_final_check_includes_the_acceleration_step():
    lo, hi, step = -np.ones(2), np.ones(2), np.array([0.01, 0.02])
    prev = np.array([0.5, -0.5])
    assert command_is_safe(prev + [0.01, -0.02], lo, hi, previous=prev, max_step=step)
    assert not command_is_safe(prev + [0.011, 0.0], lo, hi, previous=prev, max_step=step)
    assert command_is_safe(prev + [0.011, 0.0], lo, hi)  # without a previous command: box only


def test_deeply_nested_json_is_refused_before_the_parser_recurses():
    """10,000 nested brackets once made the node's thread die of a fatal stack overflow (the
    JSON parser's recursion, then a garbage-collection callback at that depth)."""
    from controller.node.codec import MAX_JSON_BRACKETS
    from controller.node.wire import JointState, PayloadError, Status

    with pytest.raises(PayloadError) as err:
        JointState.decode(b"[" * 10_000 + b"]" * 10_000, "json")
    assert err.value.reason == "malformed" and "brackets" in err.value.detail
    status = Status(seq=1, stamp_ns=1, status="ok", method="hqp", fallback="", solve_time_s=0.0,
                    cycle_time_s=0.0, state_age_s=0.0, rate_hz=0.0, scales=np.ones(2),
                    residuals=np.zeros(2), saturated=[1, 2], timed_out_targets=["hand"],
                    counters={"cycles": 3}, detail="joints [3, 4]: " + "[x] " * 100)
    assert MAX_JSON_BRACKETS > 100 + 10
    assert Status.decode(status.encode("json"), "json").detail == status.detail


# ---------------------------------------------------------------- targets
def test_an_absurd_position_target_is_rejected_and_the_last_good_one_tracked():
    """The 1e308 position target of the hand (and of the elbow) is rejected whole and counted,
    the status detail says why, and in the following second every command keeps tracking the
    last good target: no step_error, the hand converges on it."""
    with rig(sim=True, target_timeout=60.0) as r:
        node, client = r.node, r.client
        assert _running(client)
        robot = load_config(PANDA).stack.robot
        start = _hand_position(robot, r.sim.q.copy())
        good = start + np.array([0.03, -0.02, 0.0])
        client.send_target("hand", position=good, twist=np.zeros(6))
        assert client.wait_for(lambda: node.counters["target_applied"] >= 1, WAIT)
        seq = client.last_command().seq
        client.send_target("hand", position=[1e308, -1e308, 1e308])
        client.send_target("elbow", position=[1e308, 0.0, 0.0])
        assert client.wait_for(lambda: node.counters["target_rejected"] == 2, WAIT)
        assert client.wait_for(
            lambda: any("rejected" in s.detail and "'hand'" in s.detail
                        for _, s in client.snapshot()[1]), WAIT)
        # the following second (in the node's cycles) of commands
        n_cycles = round(1.0 / node.dt)
        assert client.wait_for(lambda: client.last_command().seq >= seq + n_cycles, WAIT)
        after = [c for c in published(r) if c.seq > seq]  # all the node sent
        assert not [c for c in after if c.status in (STEP_ERROR, STALE_STATE)]
        assert node.counters["step_errors"] == 0 and node.counters["target_applied"] == 1
        error = np.linalg.norm(_hand_position(robot, r.sim.q.copy()) - good)
        assert error < 0.2 * np.linalg.norm(good - start), error
        assert_commands_safe(commands(client), node._v_hi, _a_dt(node))


def test_a_target_that_gives_non_finite_rows_costs_no_cycle():
    """A target that passed every check and still makes the rows non-finite (injected here
    into the task as a plausible target could not): the task's target is dropped, the same
    cycle is solved without it, and no command is a step_error."""
    with rig(sim=True) as r:
        node, client = r.node, r.client
        assert _running(client)
        seq = client.last_command().seq
        node.controller.stack.task("hand")._velocity[0] = np.inf  # what a bad target would leave
        assert client.wait_for(lambda: node.counters["target_holds"] >= 1, WAIT)
        assert client.wait_for(lambda: client.last_command().seq > seq + 50, WAIT)
        after = [c for c in published(r) if c.seq > seq]  # all the node sent
        assert [c.seq for c in after] == list(range(after[0].seq, after[-1].seq + 1))
        assert not [c for c in after if c.status in (STEP_ERROR, STALE_STATE)]
        assert node.counters["step_errors"] == 0 and node.counters["target_holds"] == 1
        assert any("holding still" in s.detail for _, s in client.snapshot()[1])
        assert_commands_safe(commands(client), node._v_hi, _a_dt(node))


# ---------------------------------------------------------------- states
def test_states_outside_the_limits_are_dropped_and_commands_stay_continuous():
    with rig(sim=True) as r:
        node, client = r.node, r.client
        assert _running(client)
        lo = node.controller.stack.robot.lower_position_limits
        for k in range(50):
            q = r.sim.q.copy()
            q[k % 7] = lo[k % 7] - 10.0  # 10 rad outside
            client.send_state(q)
            client.send_state(np.full(7, 1e308))
            time.sleep(0.002)
        assert client.wait_for(lambda: node.counters["state_out_of_range"] == 100, WAIT)
        seq = client.last_command().seq
        assert client.wait_for(lambda: client.last_command().seq > seq + 20, WAIT)
        assert node.counters["step_errors"] == 0 and node.counters["guard_rejected"] == 0
    assert_commands_safe(commands(client), node._v_hi, _a_dt(node))


@pytest.mark.parametrize("stamp, reason", [
    (0, "bad_stamp"), (-1, "bad_stamp"), (-(2**63), "bad_stamp"),
    (time.time_ns() + 95 * 365 * 86400 * 10**9, "bad_stamp"), (None, "out_of_order"),
])
def test_bad_stamps_are_dropped_and_counted(stamp, reason):
    """Stamps <= 0 and far in the future are bad, an older stamp than the last accepted state's
    (while that one is fresh) is out of order; none of them is ever echoed in a command."""
    with rig(sim=True) as r:
        node, client = r.node, r.client
        assert _running(client)
        sent = []
        for _ in range(5):
            s = time.time_ns() - 10 * 10**9 if stamp is None else stamp
            client.send_state(r.sim.q.copy(), stamp_ns=s)
            sent.append(s)
            time.sleep(0.005)
        assert client.wait_for(lambda: node.counters[f"state_{reason}"] == 5, WAIT), \
            node.counters.snapshot()
        seq = client.last_command().seq
        assert client.wait_for(lambda: client.last_command().seq > seq + 20, WAIT)
    solved = {c.state_stamp_ns for c in commands(client) if c.status != STALE_STATE}
    assert solved and not solved & set(sent)
    assert all(c.state_stamp_ns > 0 or c.status == STALE_STATE for c in commands(client))


# ---------------------------------------------------------------- acceleration continuity
def test_commands_stay_continuous_at_a_position_limit_and_across_a_stale_period():
    """The hand is commanded outward until the arm sits at its joint / reach limits; every
    consecutive pair of commands differs by at most a*dt, through a stale period and the
    resumption after it."""
    with rig(sim=True, target_timeout=60.0) as r:
        node, client = r.node, r.client
        assert _running(client)
        client.send_target("hand", twist=[0.4, 0.0, -0.2, 0.0, 0.0, 0.0])
        lo = node.controller.stack.robot.lower_position_limits
        hi = node.controller.stack.robot.upper_position_limits
        assert client.wait_for(
            lambda: (np.minimum(r.sim.q - lo, hi - r.sim.q) < 0.01).any(), WAIT)
        at_limit = client.last_command().seq
        assert client.wait_for(lambda: client.last_command().seq > at_limit + 500, WAIT)
        r.loops[1].stop()  # states stop: the stop ramp runs
        assert client.wait_for(lambda: client.last_command().status == STALE_STATE
                               and not client.last_command().qdot.any(), WAIT)
        r.loops[1] = Background(r.sim).start()  # states resume
        assert client.wait_for(lambda: client.last_command().status != STALE_STATE, WAIT)
        resumed = client.last_command().seq
        assert client.wait_for(lambda: client.last_command().seq > resumed + 200, WAIT)
        limited = [c for c in commands(client) if c.seq > at_limit]
        assert any(c.status == STALE_STATE for c in limited)
    assert_commands_safe(commands(client), node._v_hi, _a_dt(node))  # as a client received them
    cmds = published(r)  # every command the node sent: each consecutive pair checked
    assert_commands_safe(cmds, node._v_hi, _a_dt(node))
    seqs = [c.seq for c in cmds]
    assert seqs == list(range(seqs[0], seqs[-1] + 1))


def test_node_options_validate_the_switch_interval_and_the_ranges():
    with pytest.raises(Exception, match="switch_interval_s"):
        NodeOptions(namespace="redctl/x", switch_interval_s=0.0)
    with pytest.raises(Exception, match="ranges"):
        NodeOptions(namespace="redctl/x", ranges={"state_tolerance": 1.0})


def test_config_reply_names_yaml_task_types_and_plausibility():
    with rig() as r:
        doc = r.client.query_config(timeout=WAIT)
    assert {name: t["type"] for name, t in doc["tasks"].items()} == {"hand": "frame",
                                                                       "elbow": "point"}
    assert doc["plausibility"]["state_tolerance"] == 0.05


def test_yaml_node_keys_set_the_ranges(tmp_path):
    from controller.errors import ConfigError
    from controller.node.cli_common import node_options

    text = Path(PANDA).read_text().replace("  wire: zenoh-ext", "  wire: zenoh-ext\n"
                                      "  state_tolerance: 0.1\n  max_linear_speed: 0.5")
    (tmp_path / "p.yaml").write_text(text)
    opts = node_options(load_config(str(tmp_path / "p.yaml")), __import__("argparse").Namespace())
    assert opts.ranges.state_tolerance == 0.1 and opts.ranges.max_linear_speed == 0.5
    (tmp_path / "bad.yaml").write_text(text.replace("max_linear_speed: 0.5",
                                                    "max_linear_speed: -1"))
    with pytest.raises(ConfigError, match="node.max_linear_speed"):
        load_config(str(tmp_path / "bad.yaml"))


def test_the_backlog_drains_even_when_no_cycle_has_time_left():
    """A node whose every cycle is already past its input budget (as when cycles overrun on a
    loaded machine, so the clock never has slack) still validates at least one queued input
    per cycle: 40 bad targets are all counted, none applied."""
    port, sent = free_tcp_port(), 40
    with node_settings(port).open() as s_node, client_settings(port).open() as s_client:
        node = ControlNode(Controller.from_config(load_config(PANDA)), s_node,
                           NodeOptions(namespace="redctl/backlog"))
        client = NodeClient(s_client, "redctl/backlog", block=True)
        try:
            deadline = time.monotonic() + WAIT
            # a command reaching the client means the node's declarations (its target
            # subscriber among them, sent before on the same link) have reached the client's
            # session: targets published from then on are delivered
            while client.last_command() is None and time.monotonic() < deadline:
                node.cycle()
                time.sleep(0.005)
            assert client.last_command() is not None
            node._input_budget = -1.0  # every cycle starts with its input time already gone
            for k in range(sent):
                client.send_raw(client.keys.target("hand"), b"\x00" * (k + 1))
            while node.counters["target_dropped"] < sent and time.monotonic() < deadline:
                queued, dropped = len(node._backlog), node.counters["target_dropped"]
                node.cycle()
                if queued:  # each cycle that starts with a backlog validates at least one of it
                    assert node.counters["target_dropped"] >= dropped + 1
                time.sleep(0.001)  # zenoh delivers meanwhile
            assert node.counters["target_dropped"] == node.counters["target_received"] == sent, \
                node.counters.snapshot()
            assert node.counters["target_applied"] == 0
        finally:
            node.close()
            client.close()


def test_a_config_query_waits_for_a_node_that_comes_up_later():
    """A client that asks before the node's queryable exists (a query that reaches none ends at
    once) gets the document as soon as the node is up, within its timeout."""
    import threading

    port = free_tcp_port()
    with node_settings(port).open() as s_node, client_settings(port).open() as s_client:
        client = NodeClient(s_client, "redctl/late", block=True)
        answer: list = []
        asking = threading.Thread(target=lambda: answer.append(client.query_config(timeout=WAIT)))
        asking.start()
        time.sleep(0.3)  # the query has been asked (and, without a node, answered by nobody)
        node = ControlNode(Controller.from_config(load_config(PANDA)), s_node,
                           NodeOptions(namespace="redctl/late"))
        try:
            asking.join(WAIT + 5)
            assert answer and answer[0] is not None and answer[0]["namespace"] == "redctl/late"
        finally:
            node.close()
            client.close()
