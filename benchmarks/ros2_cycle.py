"""The node's whole cycle in native mode vs ``--ros2`` mode, in one process, interleaved.

Two :class:`~controller.node.node.ControlNode` s of config/panda.yaml share one zenoh session
(no peer): before each pair of cycles a joint state is put on each node's input key (native
zenoh-ext on ``<ns>/state/joints``; ROS 2 CDR with 9 joints, fingers included, plus the
attachment on ``/joint_states``), then one cycle of each is timed (``ControlNode.cycle``:
inputs, solve, guard, encode, publish; the ROS 2 node also publishes its native keys and
``/diagnostics`` at 10 Hz). Prints the median cycle of each and the difference.

Usage: ``python benchmarks/ros2_cycle.py [--cycles 3000]``.
"""

from __future__ import annotations

import argparse
import struct
import time
from pathlib import Path

import numpy as np
import zenoh

from controller.blas import limit_blas_threads
from controller.config import load_config
from controller.node.node import ControlNode, NodeOptions
from controller.node.wire import JointState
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
        put_native = session.declare_publisher(native.keys.state)
        put_ros = session.declare_publisher(next(k for k in ros.ros2.tokens
                                                 if "/joint_states/" in k))
        times = np.zeros((args.cycles, 2))
        for i in range(args.cycles):
            q = cfg.q0 + 0.01 * np.sin(0.01 * i)
            now = time.time_ns()
            put_native.put(JointState(now, q).encode("zenoh-ext"))
            js = msgs.store.types[m.JOINT_STATE](msgs.header(now), names,
                                                 np.concatenate([q, [0.02, 0.02]]),
                                                 np.zeros(0), np.zeros(0))
            put_ros.put(msgs.serialize(js, m.JOINT_STATE),
                        attachment=struct.pack("<qqB16s", i + 1, now, 16, b"\1" * 16))
            t0 = time.perf_counter()
            native.cycle()
            t1 = time.perf_counter()
            ros.cycle()
            times[i] = t1 - t0, time.perf_counter() - t1
        used = native.counters["state_received"], ros.counters["state_received"]
        native.close()
        ros.close()
    t = times[min(200, args.cycles // 10):] * 1e6
    p50, p99 = np.median(t, axis=0), np.percentile(t, 99, axis=0)
    print(f"native cycle   p50 {p50[0]:7.1f} us   p99 {p99[0]:7.1f} us")
    print(f"--ros2 cycle   p50 {p50[1]:7.1f} us   p99 {p99[1]:7.1f} us")
    print(f"added by --ros2: {p50[1] - p50[0]:.1f} us at p50 (ratio {p50[1] / p50[0]:.2f}); "
          f"states taken {used[0]} / {used[1]} of {args.cycles}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
