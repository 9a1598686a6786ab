"""The node on the ROS 2 wire, end to end on loopback, against an independent ROS 2 client.

The client below is written from the rmw_zenoh wire as documented (docs/ros2.md,
tests/test_ros2_wire.py): rosbags for CDR and type hashes, zenoh for transport, the key
expressions and the 33-byte attachment built here with ``struct`` -- none of controller.ros2.
"""

from __future__ import annotations

import struct
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_typestore

from controller.config import load_config
from controller.node.client import Background, NodeClient
from controller.node.node import ControlNode, NodeOptions
from controller.node.session import client_settings, free_tcp_port, node_settings
from controller.ros2.options import Ros2Options
from controller.runtime import Controller

ROOT = Path(__file__).resolve().parents[1]
PANDA = str(ROOT / "config" / "panda.yaml")
TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types
JS, F64 = "sensor_msgs/msg/JointState", "std_msgs/msg/Float64MultiArray"


def key(domain: int, topic: str, msgtype: str, type_hash: str | None = None) -> str:
    """``<domain>/<topic>/<pkg>::msg::dds_::<Name>_/<RIHS01 hash>`` (rmw_zenoh's data key)."""
    pkg, _, name = msgtype.split("/")
    return f"{domain}/{topic.strip('/')}/{pkg}::msg::dds_::{name}_/" \
           f"{type_hash or TS.hash_rihs01(msgtype)}"


def header(stamp_ns: int, frame: str = "") -> object:
    return T["std_msgs/msg/Header"](T["builtin_interfaces/msg/Time"](
        stamp_ns // 10**9, stamp_ns % 10**9), frame)


def joint_state_cdr(names, position, stamp_ns, velocity=()) -> bytes:
    msg = T[JS](header(stamp_ns), list(names), np.asarray(position, dtype=float),
                np.asarray(velocity, dtype=float), np.zeros(0))
    return bytes(TS.serialize_cdr(msg, JS))


class RosClient:
    """Publishes with rmw_zenoh's attachment (int64 seq, int64 stamp, 0x10, 16-byte gid)."""

    def __init__(self, session, domain: int) -> None:
        self.session, self.domain, self.seq = session, domain, 0
        self.commands: list[tuple[int, np.ndarray]] = []  # (attachment seq, data)
        self._lock = threading.Lock()
        self._sub = session.declare_subscriber(
            key(domain, "/forward_velocity_controller/commands", F64), self._on_cmd)
        self._pubs: dict[str, object] = {}

    def _on_cmd(self, sample) -> None:
        raw = sample.attachment.to_bytes()
        data = TS.deserialize_cdr(sample.payload.to_bytes(), F64).data
        if len(raw) != 33:  # another layout (seq -1; the keyed test reads it itself)
            with self._lock:
                self.commands.append((-1, np.array(data)))
            return
        seq, _, n, _ = struct.unpack("<qqB16s", raw)
        assert n == 16
        with self._lock:
            self.commands.append((seq, np.array(data)))

    def put(self, k: str, payload: bytes, *, attach: bool = True) -> None:
        pub = self._pubs.get(k) or self._pubs.setdefault(k, self.session.declare_publisher(k))
        self.seq += 1
        a = struct.pack("<qqB16s", self.seq, time.time_ns(), 16, b"\x07" * 16)
        pub.put(payload, attachment=a if attach else None)

    def close(self) -> None:
        self._sub.undeclare()
        for p in self._pubs.values():
            p.undeclare()


@contextmanager
def ros2_node(domain: int, namespace: str, **ros2_options):
    port = free_tcp_port()
    controller = Controller.from_config(load_config(PANDA))
    with node_settings(port).open() as s_node, client_settings(port).open() as s_client:
        node = ControlNode(controller, s_node, NodeOptions(namespace=namespace, target_timeout=60.0),
                           ros2=Ros2Options(domain_id=domain, **ros2_options))
        ros, native = RosClient(s_client, domain), NodeClient(s_client, namespace, block=True)
        bg = Background(node).start()
        try:
            assert native.wait_for(lambda: native.last_command() is not None and ros.commands,
                                   10.0), "no command arrived"
            yield node, ros, native
        finally:
            bg.stop()
            node.close()
            ros.close()
            native.close()


def test_shuffled_joint_states_give_commands_in_model_order_equal_to_the_solve(record_steps):
    cfg = load_config(PANDA)
    ref = Controller.from_config(load_config(PANDA))
    names = list(ref.joint_names)
    rng = np.random.default_rng(3)
    states: dict[int, np.ndarray] = {}
    # pose targets for both tasks (as the native end-to-end test: no pose latched at a first
    # evaluation, whose state would differ between the node and the replay)
    hand = {"position": [0.45, 0.1, 0.45], "quaternion": [1.0, 0.0, 0.0, 0.0],
            "twist": [0.02, 0.0, 0.0, 0.0, 0.0, 0.0]}
    ref.set_target("hand", **hand)
    ref.set_target("elbow", position=[0.0, 0.05, 0.0])
    with ros2_node(31, "redctl/ros2_e2e") as (node, ros, native):
        step_of = record_steps(node)  # the acceleration step h of each command [s]
        assert node.ros2.world_frame == "panda_link0"  # the model's root frame
        g, t = "geometry_msgs/msg/", time.time_ns()
        v3, pt = T[g + "Vector3"], T[g + "Point"]
        ros.put(key(31, "/redctl/hand/pose", g + "PoseStamped"), bytes(TS.serialize_cdr(
            T[g + "PoseStamped"](header(t, "panda_link0"), T[g + "Pose"](
                pt(*hand["position"]), T[g + "Quaternion"](*hand["quaternion"]))),
            g + "PoseStamped")))
        ros.put(key(31, "/redctl/hand/twist", g + "TwistStamped"), bytes(TS.serialize_cdr(
            T[g + "TwistStamped"](header(t, "panda_link0"), T[g + "Twist"](
                v3(*hand["twist"][:3]), v3(*hand["twist"][3:]))), g + "TwistStamped")))
        ros.put(key(31, "/redctl/elbow/point", g + "PointStamped"), bytes(TS.serialize_cdr(
            T[g + "PointStamped"](header(t, "panda_link0"), pt(0.0, 0.05, 0.0)),
            g + "PointStamped")))
        assert native.wait_for(lambda: node.counters["target_received"] == 3
                               and node.counters["target_applied"] >= 1
                               and not node._pending, 10.0), node.counters.snapshot()
        assert node.counters["target_dropped"] == 0
        js_key = key(31, "/joint_states", JS)
        for _ in range(12):
            q = cfg.q0 + rng.normal(0.0, 0.05, 7)
            order = rng.permutation(9)  # 7 arm joints + the 2 fingers, shuffled
            all_names = names + ["panda_finger_joint1", "panda_finger_joint2"]
            all_q = np.concatenate([q, [0.02, 0.02]])
            stamp = time.time_ns()
            ros.put(js_key, joint_state_cdr([all_names[i] for i in order], all_q[order], stamp))
            states[stamp] = q
            assert native.wait_for(lambda s=stamp: any(
                c.state_stamp_ns == s for _, c in native.snapshot()[0]), 10.0)
        last = native.last_command().seq
        assert native.wait_for(lambda: ros.commands and ros.commands[-1][0] >= last + 1, 10.0)
    cmds = {c.seq: c for _, c in native.snapshot()[0]}
    seqs = [s for s, _ in ros.commands]
    assert seqs == sorted(set(seqs)) and len(seqs) > 20  # strictly increasing
    compared = set()
    for seq, data in ros.commands:
        cmd, prev = cmds.get(seq - 1), cmds.get(seq - 2)  # rmw_zenoh counts from 1, the node from 0
        if cmd is None:
            continue
        np.testing.assert_array_equal(data, cmd.qdot)  # the same command, model order
        if cmd.state_stamp_ns in states and prev is not None and cmd.status != "stale_state":
            expected = ref.step(states[cmd.state_stamp_ns], qdot_prev=prev.qdot,
                                h=step_of[cmd.seq])
            np.testing.assert_allclose(data, expected.qdot, rtol=0, atol=1e-9)
            compared.add(cmd.state_stamp_ns)
    assert len(compared) >= 10  # (a state superseded before its first cycle is never used)
    assert node.counters["state_received"] == 12 and node.counters["state_dropped"] == 0


def test_liveliness_tokens_on_the_wire_and_the_command_gid():
    with ros2_node(32, "redctl/ros2_graph", command_joint_state=True) as (node, ros, _):
        replies = ros.session.liveliness().get("@ros2_lv/32/**", timeout=5.0)
        tokens = {str(r.ok.key_expr) for r in replies if r.ok is not None}
        zid = str(node.session.info.zid())
        f64_hash = TS.hash_rihs01(F64)
        base = f"@ros2_lv/32/{zid}/0"
        assert f"{base}/0/NN/%/%/redctl" in tokens
        mp = [t for t in tokens if "/MP/" in t and "%forward_velocity_controller%commands" in t]
        assert mp == [(f"{base}/{mp[0].split('/')[4]}/MP/%/%/redctl/%forward_velocity_controller"
                       f"%commands/std_msgs::msg::dds_::Float64MultiArray_/{f64_hash}/::,10:,:,:,,")]
        assert any(t.endswith(f"/MS/%/%/redctl/%joint_states/sensor_msgs::msg::dds_::JointState_/"
                              f"{TS.hash_rihs01(JS)}/::,10:,:,:,,") for t in tokens)
        assert any("/MS/%/%/redctl/%redctl%hand%twist/" in t for t in tokens)
        assert any("/MP/%/%/redctl/%diagnostics/diagnostic_msgs::msg::dds_::DiagnosticArray_/"
                   in t for t in tokens)
        # the command's attachment carries the GID rmw_zenoh derives from the MP token
        import xxhash
        d = xxhash.xxh3_128_digest(mp[0].encode())
        got: list[bytes] = []
        sub = ros.session.declare_subscriber(
            key(32, "/forward_velocity_controller/commands", F64),
            lambda s: got.append(s.attachment.to_bytes()))
        deadline = time.monotonic() + 10.0
        while not got and time.monotonic() < deadline:
            time.sleep(0.01)
        sub.undeclare()
        assert got and got[0][17:] == d[8:][::-1] + d[:8][::-1]
        # the JointState command (command_joint_state) and /diagnostics, decoded by rosbags
        seen: dict[str, object] = {}
        subs = [ros.session.declare_subscriber(
            key(32, topic, msgtype), lambda s, t=msgtype: seen.setdefault(
                t, TS.deserialize_cdr(s.payload.to_bytes(), t)))
            for topic, msgtype in (("/redctl/joint_velocity", JS),
                                   ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"))]
        deadline = time.monotonic() + 10.0
        while len(seen) < 2 and time.monotonic() < deadline:
            time.sleep(0.01)
        for sub in subs:
            sub.undeclare()
    js_cmd, diag = seen[JS], seen["diagnostic_msgs/msg/DiagnosticArray"]
    assert list(js_cmd.name) == list(node.controller.joint_names)
    assert len(js_cmd.velocity) == 7 and len(js_cmd.position) == 0
    (status,) = diag.status
    values = {kv.key: kv.value for kv in status.values}
    # no joint state was sent: the node holds still, an ERROR with its reason and counters
    assert status.level == 2 and values["status"] == "stale_state"
    assert {"method", "fallback", "scales", "saturated_joints", "state_dropped"} <= set(values)


CASES = ["wrong_hash", "garbage", "truncated", "nan", "lengths", "missing_joint",
         "no_attachment", "wrong_frame"]


def bad_input(case: str, names, q0, js_key: str, stamp: int):
    """(key, payload, with attachment, the counter that counts its drop or None)."""
    payload = joint_state_cdr(names, q0 + 0.01, stamp)
    if case == "wrong_hash":  # another type hash is another key: never delivered
        return key(33, "/joint_states", JS, "RIHS01_" + "0" * 64), payload, True, None
    if case == "garbage":
        return js_key, b"\x00\x01\x00\x00" + bytes(range(200, 255)), True, "state_malformed"
    if case == "truncated":
        return js_key, payload[: len(payload) // 2], True, "state_malformed"
    if case == "nan":
        q = q0.copy()
        q[3] = np.nan
        return js_key, joint_state_cdr(names, q, stamp), True, "state_non_finite"
    if case == "lengths":  # 7 names, 6 positions
        return js_key, joint_state_cdr(names, q0[:6], stamp), True, "state_wrong_length"
    if case == "missing_joint":
        return js_key, joint_state_cdr(names[:6], q0[:6], stamp), True, "state_missing_joint"
    if case == "no_attachment":
        return js_key, payload, False, "state_malformed"
    assert case == "wrong_frame"
    v3 = T["geometry_msgs/msg/Vector3"]
    tw = T["geometry_msgs/msg/TwistStamped"](
        header(stamp, "camera_link"), T["geometry_msgs/msg/Twist"](v3(0.1, 0.0, 0.0),
                                                                   v3(0.0, 0.0, 0.0)))
    return (key(33, "/redctl/hand/twist", "geometry_msgs/msg/TwistStamped"),
            bytes(TS.serialize_cdr(tw, "geometry_msgs/msg/TwistStamped")), True,
            "target_wrong_frame")


def test_bad_ros_input_is_dropped_and_counted():
    """Each bad input is counted under its reason, the last good state stays in force, and
    every command stays finite and comes from a good state. After each bad input a good
    state follows on the same link: once it is counted, the bad one was handled (zenoh keeps
    the order of one session's samples), so a never-delivered input is checked too."""
    cfg = load_config(PANDA)
    names = [f"panda_joint{k}" for k in range(1, 8)]
    with ros2_node(33, "redctl/ros2_bad") as (node, ros, native):
        js_key = key(33, "/joint_states", JS)
        goods = {0}  # the stamps commands may come from (0: none, the stop ramp)
        for i, case in enumerate(CASES):
            before = node.counters.snapshot()
            k, payload, attach, counter = bad_input(case, names, cfg.q0, js_key, time.time_ns())
            ros.put(k, payload, attach=attach)
            good = time.time_ns()
            goods.add(good)
            ros.put(js_key, joint_state_cdr(names, cfg.q0, good))
            assert native.wait_for(lambda g=good: node._state is not None
                                   and node._state[0].stamp_ns == g, 10.0), case
            if counter is not None:  # targets are validated after states (the backlog)
                assert native.wait_for(lambda c=counter, b=before: node.counters[c] > b.get(c, 0),
                                       10.0), case
            after = node.counters.snapshot()
            dropped = {c: after[c] - before.get(c, 0) for c in after
                       if after[c] != before.get(c, 0) and ("dropped" in c or c.startswith(
                           ("state_", "target_")) and not c.endswith("received"))}
            if counter is None:
                assert dropped == {}, case
                assert after["state_received"] - before["state_received"] == 1
            else:
                kind = counter.split("_")[0]
                assert dropped == {counter: 1, f"{kind}_dropped": 1}, (case, dropped)
        assert node.counters["target_applied"] == 0
        seen = native.last_command().seq
        assert native.wait_for(lambda: native.last_command().seq >= seen + 5, 10.0)
    assert ros.commands and all(np.all(np.isfinite(d)) and d.shape == (7,)
                                for _, d in ros.commands)
    assert all(c.state_stamp_ns in goods for _, c in native.snapshot()[0])


def test_the_keyed_attachment_of_jazzy_0_2_3_is_selected_by_the_option():
    """``attachment: keyed`` (rmw_zenoh jazzy 0.2.0-0.2.3): the node reads and writes the
    names-before-values layout, built here with zenoh.ext as that release's
    ze_serializer calls do, and drops a positional one as malformed."""
    from zenoh.ext import Int64, z_serialize

    cfg = load_config(PANDA)
    names = [f"panda_joint{k}" for k in range(1, 8)]
    with ros2_node(35, "redctl/ros2_keyed", attachment="keyed") as (node, ros, native):
        js_key = key(35, "/joint_states", JS)
        pub = ros.session.declare_publisher(js_key)
        stamp = time.time_ns()
        keyed = z_serialize(("sequence_number", Int64(1), "source_timestamp", Int64(stamp),
                             "source_gid", b"\x09" * 16)).to_bytes()
        pub.put(joint_state_cdr(names, cfg.q0, stamp), attachment=keyed)
        assert native.wait_for(lambda: node._state is not None
                               and node._state[0].stamp_ns == stamp, 10.0)
        ros.put(js_key, joint_state_cdr(names, cfg.q0, time.time_ns()))  # positional
        assert native.wait_for(lambda: node.counters["state_malformed"] == 1, 10.0)
        got: list[bytes] = []
        sub = ros.session.declare_subscriber(
            key(35, "/forward_velocity_controller/commands", F64),
            lambda s: got.append(s.attachment.to_bytes()))
        assert native.wait_for(lambda: len(got) > 0, 10.0)
        sub.undeclare()
        pub.undeclare()
    assert len(got[0]) == 77 and got[0][:16] == b"\x0fsequence_number"
