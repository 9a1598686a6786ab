"""Wire cost per control cycle: the node's native zenoh-ext codec vs the ROS 2 wire.

What one cycle of ``redctl serve`` does on the wire, timed on the same machine in the same
run, interleaved (median of ``--reps`` blocks of ``--n`` calls each):

* native: decode + validate one JointState (7 joints), encode the Command, ``put`` it;
* ROS 2 (``--ros2``): check the attachment and decode one CDR ``sensor_msgs/msg/JointState``
  of 9 joints in shuffled order (Panda + 2 fingers), match the names, validate; encode the
  ``Float64MultiArray`` and its attachment, ``put`` it; plus ``/diagnostics`` (its encode,
  10 Hz) spread over the cycles of a 1 kHz loop. In ``--ros2`` mode the node also keeps the
  native command (and status) keys: the added cost is ROS 2 state in instead of native, plus
  the ROS 2 outputs.
* each ROS 2 case twice: ``fastcdr`` (what the node runs: controller.ros2.fastcdr, the
  attachment packed and checked by ``attachment.encode_positional`` / ``check``) and
  ``rosbags`` (the reference: ``Ros2Messages(fast=False)``, ``attachment.encode`` /
  ``decode``); ``/diagnostics`` through fastcdr's writer or rosbags' message objects.

Usage: ``python benchmarks/ros2_wire.py [--n 2000] [--reps 7]``. Prints us per cycle and the
ratio; a figure for docs/ros2.md, not a test.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import zenoh

from controller.config import load_config
from controller.node.wire import Command, JointState, Status
from controller.ros2 import attachment as att
from controller.ros2 import messages as m
from controller.ros2.graph import Ros2Graph
from controller.ros2.options import Ros2Options

ROOT = Path(__file__).resolve().parents[1]


def timed(fn, n: int) -> float:
    """Mean seconds per call of ``fn`` over ``n`` calls."""
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=2000, help="calls per block (2000)")
    parser.add_argument("--reps", type=int, default=7, help="blocks per case (7)")
    args = parser.parse_args(argv)
    cfg = load_config(str(ROOT / "config" / "panda.yaml"))
    names = list(cfg.stack.robot.joint_names)
    n = len(names)
    q = np.asarray(cfg.q0, dtype=float)
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(conf) as session:
        graph = Ros2Graph(session, Ros2Options(domain_id=0))
        ros_pub = graph.advertise("/forward_velocity_controller/commands", m.FLOAT64_ARRAY)
        native_pub = session.declare_publisher("redctl/bench/cmd/joint_velocity")
        msgs, matcher = graph.msgs, m.JointMatcher(names)
        ref, reader = m.Ros2Messages(fast=False), msgs.joint_state_reader()
        rng = np.random.default_rng(0)
        order = rng.permutation(n + 2)
        all_names = [*names, "panda_finger_joint1", "panda_finger_joint2"]
        all_q = np.concatenate([q, [0.02, 0.02]])
        js = msgs.store.types[m.JOINT_STATE](msgs.header(time.time_ns()),
                                            [all_names[i] for i in order], all_q[order],
                                            np.zeros(n + 2)[order], np.zeros(0))
        ros_payload = msgs.serialize(js, m.JOINT_STATE)
        ros_attachment = zenoh.ZBytes(att.encode(att.Attachment(1, time.time_ns(), b"\1" * 16)))
        sample = SimpleNamespace(payload=zenoh.ZBytes(ros_payload), attachment=ros_attachment)
        native_payload = JointState(time.time_ns(), q, np.zeros(n)).encode("zenoh-ext")
        cmd = Command(seq=1, stamp_ns=time.time_ns(), qdot=np.linspace(-0.1, 0.1, n),
                      status="ok", scales=np.ones(2), state_stamp_ns=1)
        status = Status(seq=1, stamp_ns=time.time_ns(), status="ok", method="hqp", fallback="",
                        solve_time_s=1e-4, cycle_time_s=2e-4, state_age_s=1e-3, rate_hz=1000.0,
                        scales=np.ones(2), residuals=np.zeros(2), saturated=[1],
                        timed_out_targets=[], counters={f"c{i}": i for i in range(36)})

        def native_state():
            JointState.decode(native_payload, "zenoh-ext").validate(n)

        def native_cmd():
            native_pub.put(cmd.encode("zenoh-ext"))

        def ros_state():
            att.check(sample.attachment.to_bytes())
            m.joint_state(msgs, sample.payload.to_bytes(), matcher, reader).validate(n)

        def ros_state_ref():
            graph.check_attachment(sample)
            m.joint_state(ref, sample.payload.to_bytes(), matcher).validate(n)

        def ros_cmd():
            ros_pub.put(msgs.command(cmd))

        def ros_cmd_ref():
            a = att.Attachment(ros_pub.seq, time.time_ns(), ros_pub.gid)
            ros_pub.seq += 1
            ros_pub.publisher.put(ref.command(cmd), attachment=att.encode(a))

        def ros_diag():
            msgs.diagnostics(status, name="redctl: controller", hardware_id="panda",
                             joint_names=names)

        def ros_diag_ref():
            ref.diagnostics(status, name="redctl: controller", hardware_id="panda",
                            joint_names=names)

        cases = {"native state in": native_state, "native command out": native_cmd,
                 "ROS 2 state in, fastcdr": ros_state, "ROS 2 state in, rosbags": ros_state_ref,
                 "ROS 2 command out, fastcdr": ros_cmd,
                 "ROS 2 command out, rosbags": ros_cmd_ref,
                 "ROS 2 diagnostics (one), fastcdr": ros_diag,
                 "ROS 2 diagnostics (one), rosbags": ros_diag_ref}
        blocks: dict[str, list[float]] = {k: [] for k in cases}
        for _ in range(args.reps):  # interleaved: load changes hit every case alike
            for name, fn in cases.items():
                blocks[name].append(timed(fn, args.n))
        us = {k: 1e6 * statistics.median(v) for k, v in blocks.items()}
        graph.close()
        native_pub.undeclare()
    for k, v in us.items():
        print(f"{k:30s} {v:8.2f} us")
    native = us["native state in"] + us["native command out"]
    print(f"per 1 kHz cycle: native {native:.2f} us")
    for codec in ("fastcdr", "rosbags"):
        diag = us[f"ROS 2 diagnostics (one), {codec}"] / 100  # 10 Hz over a 1 kHz loop
        ros = us[f"ROS 2 state in, {codec}"] + us[f"ROS 2 command out, {codec}"] + diag
        added = ros - us["native state in"]  # --ros2: ROS state instead of native, both commands
        print(f"  ROS 2 wire, {codec}: {ros:.2f} us (x{ros / native:.2f} native, "
              f"/diagnostics {diag:.2f} us of it); added by --ros2 {added:.2f} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
