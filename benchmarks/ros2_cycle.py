"""The node's whole cycle in native mode vs ``--ros2`` mode, in one process, interleaved.

Three :class:`~controller.node.node.ControlNode` s of config/panda.yaml share one zenoh
session (no peer): native, ``--ros2`` (controller.ros2.fastcdr for the JointState in and the
command out, the default) and ``--ros2`` with rosbags alone (the reference codec,
``Ros2Messages(fast=False)``). Before each round a joint state is put on each node's input
key (native zenoh-ext on ``<ns>/state/joints``; ROS 2 CDR with 9 joints, fingers included,
plus the attachment on ``/joint_states``), then one cycle of each is timed
(``ControlNode.cycle``: inputs, solve, guard, encode, publish; the ROS 2 nodes also publish
their native keys and ``/diagnostics`` at 10 Hz). Prints the median cycle of each and the
differences.

Usage: ``python benchmarks/ros2_cycle.py [--cycles 3000]``.
"""

from __future__ import annotations

import argparse
import functools
import struct
import time
from pathlib import Path
from unittest import mock

import numpy as np
import zenoh

from controller.blas import limit_blas_threads
from controller.config import load_config
from controller.node.node import ControlNode, NodeOptions
from controller.node.wire import JointState
from controller.ros2 import graph as ros2_graph
from controller.ros2 import messages as m
from controller.ros2.options import Ros2Options
from controller.runtime import Controller

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=3000, help="cycles of each node (3000)")
    args = parser.parse_args(argv)
    limit_blas_threads(1)
    cfg = load_config(str(ROOT / "config" / "panda.yaml"))
    msgs = m.Ros2Messages()
    names = [*cfg.stack.robot.joint_names, "panda_finger_joint1", "panda_finger_joint2"]
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(conf) as session:
        native = ControlNode(Controller.from_config(cfg), session,
                             NodeOptions(namespace="bench/native", state_timeout=10.0))
        ros = ControlNode(Controller.from_config(cfg), session,
                          NodeOptions(namespace="bench/ros2", state_timeout=10.0),
                          ros2=Ros2Options(domain_id=99))
        # the reference: the same node whose graph builds Ros2Messages(fast=False)
        with mock.patch.object(ros2_graph, "Ros2Messages",
                               functools.partial(m.Ros2Messages, fast=False)):
            ref = ControlNode(Controller.from_config(cfg), session,
                              NodeOptions(namespace="bench/ros2ref", state_timeout=10.0),
                              ros2=Ros2Options(domain_id=98))
        assert ros.ros2.msgs.fast and not ref.ros2.msgs.fast
        nodes = (native, ros, ref)
        put_native = session.declare_publisher(native.keys.state)
        put_ros = [session.declare_publisher(next(k for k in node.ros2.tokens
                                                  if "/joint_states/" in k))
                   for node in (ros, ref)]
        times = np.zeros((args.cycles, 3))
        for i in range(args.cycles):
            q = cfg.q0 + 0.01 * np.sin(0.01 * i)
            now = time.time_ns()
            put_native.put(JointState(now, q).encode("zenoh-ext"))
            js = msgs.store.types[m.JOINT_STATE](msgs.header(now), names,
                                                 np.concatenate([q, [0.02, 0.02]]),
                                                 np.zeros(0), np.zeros(0))
            payload = msgs.serialize(js, m.JOINT_STATE)
            for pub in put_ros:
                pub.put(payload, attachment=struct.pack("<qqB16s", i + 1, now, 16, b"\1" * 16))
            for j in np.roll(np.arange(3), i):  # rotate the order: no node always goes first
                t0 = time.perf_counter()
                nodes[j].cycle()
                times[i, j] = time.perf_counter() - t0
        used = [node.counters["state_received"] for node in nodes]
        for node in nodes:
            node.close()
    t = times[min(200, args.cycles // 10):] * 1e6
    p50, p99 = np.median(t, axis=0), np.percentile(t, 99, axis=0)
    labels = ("native", "--ros2 (fastcdr)", "--ros2 (rosbags)")
    for k, label in enumerate(labels):
        print(f"{label:18s} cycle p50 {p50[k]:7.1f} us   p99 {p99[k]:7.1f} us")
    for k in (1, 2):
        print(f"added by {labels[k]}: {p50[k] - p50[0]:.1f} us at p50 "
              f"(ratio {p50[k] / p50[0]:.2f})")
    # per-round differences: the same state, the same moment of load
    d = np.median(t[:, 1:] - t[:, :1], axis=0)
    print(f"median of per-round differences vs native: fastcdr {d[0]:.1f} us, "
          f"rosbags {d[1]:.1f} us; states taken {used} of {args.cycles}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
