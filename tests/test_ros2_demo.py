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
