"""Obstacles streamed to a node over a real zenoh session on 127.0.0.1.

The test drives the node in lock step (its own clock is not used): each cycle of simulated
time publishes the obstacle's pose and the joint state, waits until the node took both, runs
one node cycle and integrates the command. So the obstacle's 0.2 m/s is in simulated time,
whatever the machine's speed. The distance is the independent mesh oracle of
tests/test_collision.py.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from test_collision import Q0, MeshOracle

from controller.config import load_config
from controller.node.client import NodeClient
from controller.node.keys import Keys
from controller.node.node import ControlNode, NodeOptions
from controller.node.session import client_settings, free_tcp_port, node_settings
from controller.node.wire import ObstaclePose
from controller.runtime import Controller

NS = "redctl/test_collision_stream"
RATE_HZ = 125.0
SPEED = 0.2  # m/s, the obstacle's, towards the arm
RADIUS, D_S = 0.05, 0.03


def _config() -> dict:
    return {
        "robot": {"model": "panda"}, "control": {"rate_hz": RATE_HZ},
        "limits": {"acceleration": 10.0},
        "obstacles": [{"name": "ball", "shape": "sphere", "radius": RADIUS,
                       "position": [0.307, 0.35, 0.487]}],
        "stack": [
            {"name": "safety", "tasks": [{"type": "collision", "name": "avoid",
                                          "obstacles": ["ball"], "self": False,
                                          "safety_distance": D_S, "influence_distance": 0.15,
                                          "damping_speed": 0.5}]},
            {"name": "posture", "tasks": [{"type": "posture", "name": "hold",
                                           "target": Q0, "gain": 1.0}]}],
        "method": {"name": "hqp", "fallback": ["zero"]}, "q0": Q0,
    }


def _until(predicate, timeout: float = 10.0) -> bool:
    """Poll ``predicate`` until it holds (True) or ``timeout`` [s] passes (False)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(2e-4)
    return False


@pytest.mark.parametrize("wire", ["zenoh-ext", "json"])
def test_a_streamed_obstacle_moving_at_0_2_m_s_is_avoided(wire):
    """The ball flies at the hand at 0.2 m/s for 1.5 s (0.3 m): the arm yields, within bounds.

    Its path ends in the hand's initial place, so an arm that held still would be hit
    (checked); the node estimates the ball's velocity from the stamped poses. Unknown names
    and bad payloads are counted and dropped, and the last pose stays.
    """
    cfg = load_config(_config())
    scene = cfg.robot.collision
    oracle = MeshOracle(cfg.robot)
    start = np.array([0.307, 0.35, 0.487])
    direction = np.array([0.0, -1.0, 0.0])
    dt, cycles = 1.0 / RATE_HZ, int(1.5 * RATE_HZ)
    v_max = cfg.robot.velocity_limits
    port = free_tcp_port()
    keys = Keys(NS)
    with node_settings(port).open() as s_node, client_settings(port).open() as s_client:
        node = ControlNode(Controller.from_config(cfg), s_node,
                           NodeOptions(namespace=NS, wire=wire, state_timeout=30.0))
        client = NodeClient(s_client, NS, wire=wire, block=True)
        pub = s_client.declare_publisher(keys.obstacle("ball"))
        try:
            assert _until(lambda: client.node_alive(timeout=0.2))
            described = client.query_config()
            assert described["obstacles"] == ["ball"]
            assert described["keys"]["obstacle"] == f"{NS}/obstacle/<name>"
            q, seen, worst_speed = cfg.q0.copy(), [], 0.0
            for k in range(cycles):
                centre = start + SPEED * k * dt * direction
                stamp_ns = 10**18 + round(k * dt * 1e9)  # the sender's clock: simulated time
                pub.put(ObstaclePose(stamp_ns, centre, [0.0, 0.0, 0.0, 1.0]).encode(wire))
                assert _until(lambda c=centre: (node.obstacles.poll() or True)
                              and np.allclose(scene.pose("ball")[1], c, atol=1e-12))
                stamp = client.send_state(q, stamp_ns=1_000 + k)
                cmd = None
                for _ in range(20000):  # until the node took this state (bounded)
                    cmd, _sol = node.cycle()
                    if cmd.state_stamp_ns == stamp:
                        break
                    time.sleep(2e-4)
                assert cmd is not None and cmd.state_stamp_ns == stamp
                assert cmd.status in ("ok", "scaled", "partial"), cmd.status
                worst_speed = max(worst_speed, float(np.max(np.abs(cmd.qdot) / v_max)))
                q = q + dt * cmd.qdot
                if k % 10 == 0 or k == cycles - 1:
                    seen.append(oracle.to_sphere(q, centre, RADIUS))
            end_centre = start + SPEED * (cycles - 1) * dt * direction
            # the rest of the contract: unknown names, bad payloads, the pose kept
            s_client.put(keys.obstacle("nobody"), ObstaclePose(5, [0, 0, 0]).encode(wire))
            pub.put(b"\x00garbage")
            pub.put(ObstaclePose(6, [np.nan, 0.0, 0.0]).encode(wire) if wire == "zenoh-ext"
                    else b'{"stamp_ns": 6, "position": [1, 2]}')
            assert _until(lambda: (node.obstacles.poll() or True)
                          and node.counters["obstacle_dropped"] >= 3)
            counters = node.counters.snapshot()
        finally:
            pub.undeclare()
            node.close()
            client.close()
    assert oracle.to_sphere(cfg.q0, end_centre, RADIUS) < 0.0  # holding still: hit
    assert min(seen) >= D_S - 0.002
    assert worst_speed <= 1.0 + 1e-9  # within the velocity bounds
    assert counters["obstacle_unknown_name"] == 1
    assert counters["obstacle_malformed"] + counters["obstacle_non_finite"] \
        + counters["obstacle_wrong_length"] == 2
    assert counters["obstacle_applied"] == cycles
    assert np.allclose(scene.pose("ball")[1], end_centre)  # the last good pose stays


def test_no_obstacles_no_subscriber():
    """A node whose robot has no obstacles declares no obstacle input."""
    cfg = load_config({"robot": {"model": "panda"},
                       "stack": [{"name": "p", "tasks": [{"type": "posture", "name": "p"}]}],
                       "method": {"name": "hqp", "fallback": ["zero"]}})
    port = free_tcp_port()
    with node_settings(port).open() as session:
        node = ControlNode(Controller.from_config(cfg), session, NodeOptions(namespace=NS))
        try:
            assert node.obstacles is None
        finally:
            node.close()


def test_demo_obstacle_records_the_distance_and_plots_it_against_d_s(tmp_path):
    """The ``--obstacle`` parts of ``redctl demo`` without the processes (kept short).

    Its config puts the sphere on the default demo circle; the recorder's distances along a
    closed loop through it (library level, 250 Hz) stay above the safety distance, and the
    summary line and distance.png come out. (The full run: ``redctl demo --obstacle``.)
    """
    from controller.cli import build_parser
    from controller.node.demo import Circle
    from controller.node.demo_obstacle import OBSTACLE_CONFIG, DistanceRecorder, format_distance

    args = build_parser().parse_args(["demo", "--obstacle", "--duration", "1"])
    assert args.obstacle is True
    cfg = load_config(str(OBSTACLE_CONFIG))
    circle = Circle(center=(0.5, 0.1, 0.15), radius=0.25, period=5.0, start=(0.307, 0.0, 0.487))
    ball = cfg.robot.collision.pose("ball")[1]
    assert min(np.linalg.norm(circle.reference(t)[0] - ball) for t in np.arange(1.5, 6.5, 0.01)) \
        < 0.01  # the sphere sits on the circle
    raw = dict(cfg.raw, control={"rate_hz": 250.0})
    raw["stack"] = [raw["stack"][0], {"name": "hand", "tasks": [
        {"type": "point", "name": "hand", "frame": "panda_hand_tcp", "gain": 5.0,
         "target_position": (ball + [0.0, 0.0, -0.02]).tolist()}]}]
    run = load_config(raw)
    rec = DistanceRecorder(cfg)
    ctrl = Controller.from_config(run)
    q, qd = run.q0.copy(), np.zeros(7)
    for k in range(500):
        sol = ctrl.step(q, qdot_prev=qd)
        qd = sol.qdot
        q = q + run.dt * qd
        if k % 10 == 0:
            rec.sample(k * run.dt, q)
    summary = rec.summary()
    assert summary["safety_distance_mm"] == pytest.approx(30.0)
    assert 30.0 - 2.0 <= summary["min_distance_mm"] < 60.0  # it got close, and no closer
    assert "obstacles ball: smallest distance" in format_distance(summary)
    (png,) = rec.write(tmp_path)
    assert Path(png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
