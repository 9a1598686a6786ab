"""``redctl demo --ros2``: the whole loop on the ROS 2 wire (states, commands, targets)."""

from __future__ import annotations

import json

import numpy as np

from controller.cli import main as redctl


def test_demo_on_the_ros2_wire_passes_like_the_native_one(tmp_path, capsys):
    out = tmp_path / "demo"
    rc = redctl(["demo", "--ros2", "--duration", "2", "--out", str(out), "--quiet"])
    text = capsys.readouterr().out
    assert rc == 0, text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["node_rc"] == 0
    # the same bars as tests/test_demo.py: the loop ran (500 Hz slots after the first command
    # ran a cycle or were counted as skipped), no command beyond a bound, nothing dropped
    slots = summary["commands"] + summary["skipped_cycles"]
    assert slots > 0.9 * 500 * 2, text
    assert summary["max_velocity_ratio"] <= 1.0 + 1e-9
    assert summary["dropped_inputs"] == 0
    # the simulator heard only the ROS 2 command (Float64MultiArray) and the node only ROS 2
    # joint states: commands computed from states are all but the first stale ones
    sim = summary["sim"]
    assert sim["cmd_dropped"] == 0 and sim["cmd_clipped"] == 0
    assert sim["cmd_received"] > 0.8 * summary["commands"], sim
    assert summary["statuses"].get("stale_state", 0) < 0.1 * summary["commands"], text
    assert np.isfinite(summary["error_mean_mm"]), text
    if summary["stale_cycles"] == 0 and summary["skipped_cycles"] <= 0.1 * slots:
        assert summary["error_mean_mm"] < 50.0, text  # the targets arrived (TwistStamped + Point)


def test_sim_cli_on_the_ros2_wire_integrates_the_float64multiarray_command():
    """``redctl sim --ros2`` (domain from ROS_DOMAIN_ID) against a client from rosbags + zenoh."""
    import os
    import re
    import struct
    import subprocess
    import sys
    import time
    from pathlib import Path

    from rosbags.typesys import Stores, get_typestore

    from controller.config import load_config
    from controller.node.session import free_tcp_port, node_settings

    root = Path(__file__).resolve().parents[1]
    ts = get_typestore(Stores.ROS2_JAZZY)
    js_t, f64_t = "sensor_msgs/msg/JointState", "std_msgs/msg/Float64MultiArray"
    js_key = f"34/joint_states/sensor_msgs::msg::dds_::JointState_/{ts.hash_rihs01(js_t)}"
    cmd_key = ("34/forward_velocity_controller/commands/std_msgs::msg::dds_::Float64MultiArray_/"
               + ts.hash_rihs01(f64_t))
    cfg = load_config(str(root / "config" / "panda.yaml"))
    port = free_tcp_port()
    got = []
    with node_settings(port).open() as session:
        sub = session.declare_subscriber(
            js_key, lambda s: got.append(ts.deserialize_cdr(s.payload.to_bytes(), js_t)))
        pub = session.declare_publisher(cmd_key)
        cmd = ts.types[f64_t](ts.types["std_msgs/msg/MultiArrayLayout"]([], 0),
                              np.array([0.1, 0, 0, 0, 0, 0, 0], dtype=float))
        payload = bytes(ts.serialize_cdr(cmd, f64_t))
        proc = subprocess.Popen(
            [sys.executable, "-m", "controller.node.cli_sim", str(root / "config" / "panda.yaml"),
             "--ros2", "--connect", f"tcp/127.0.0.1:{port}", "--duration", "1.0",
             "--rate", "200"], stderr=subprocess.PIPE, text=True,
            env={**os.environ, "ROS_DOMAIN_ID": "34"})
        seq = 0
        deadline = time.monotonic() + 60.0
        while proc.poll() is None and time.monotonic() < deadline:
            seq += 1
            pub.put(payload, attachment=struct.pack("<qqB16s", seq, time.time_ns(), 16,
                                                    b"\x05" * 16))
            time.sleep(0.01)
        _, err = proc.communicate(timeout=30)
        sub.undeclare()
        pub.undeclare()
    assert proc.returncode == 0, err
    match = re.search(r"stopped after (\d+) states, (\d+) commands \((\d+) dropped", err)
    assert match and int(match.group(2)) > 0 and int(match.group(3)) == 0, err
    assert got and list(got[-1].name) == list(cfg.stack.robot.joint_names)
    q = np.array([m.position for m in got])
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in got]
    assert stamps == sorted(set(stamps))
    assert q[-1, 0] - cfg.q0[0] > 0.02 and np.allclose(q[-1, 1:], cfg.q0[1:])  # joint 1 moved
