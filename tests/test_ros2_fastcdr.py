"""The accelerated CDR paths (controller.ros2.fastcdr) against rosbags, the reference.

Seeded random messages: the fast JointState reader gives what rosbags' reader gives (a reader
kept across messages, so its cache of the last names is hit and missed), declines what
rosbags rejects (truncations, flipped bytes, random bytes, big-endian) so the node's decoder
raises rosbags' own error, and the Float64MultiArray writer writes rosbags' bytes.
"""

from __future__ import annotations

import struct
from dataclasses import astuple

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from controller.node.wire import MAX_PAYLOAD_BYTES, Command, PayloadError, Status
from controller.ros2 import attachment as att
from controller.ros2 import messages as m
from controller.ros2.fastcdr import DiagnosticsWriter, JointStateReader

ALPHABET = list("abcdefghijklmnopqrstuvwxyz_0123456789/") + ["é", "中", "🦾", "\x00"]
REF = m.Ros2Messages("jazzy", fast=False)
FAST = m.Ros2Messages("jazzy")


def random_text(rng: np.random.Generator, most: int) -> str:
    """A string of 0..most characters, some of 2-4 bytes in UTF-8 (odd lengths, alignment)."""
    return "".join(rng.choice(ALPHABET, size=int(rng.integers(0, most + 1))))


def random_values(rng: np.random.Generator, k: int) -> np.ndarray:
    """``k`` float64 values, some not finite or -0.0 (the codec must not care)."""
    v = rng.normal(size=k) * 10.0 ** rng.integers(-3, 4)
    if k and rng.random() < 0.2:
        v[rng.integers(0, k)] = rng.choice([np.nan, np.inf, -np.inf, -0.0, 1e308])
    return v


def random_messages(rng: np.random.Generator, count: int, msgs: m.Ros2Messages = REF):
    """``count`` CDR JointStates; half repeat the previous names and frame (the cache)."""
    types = msgs.store.types
    names, frame = ["j"], ""
    for _ in range(count):
        if rng.random() < 0.5:
            names = [random_text(rng, 12) for _ in range(int(rng.integers(0, 13)))]
        if rng.random() < 0.5:
            frame = random_text(rng, 9)
        k = len(names) if rng.random() < 0.8 else int(rng.integers(0, 14))
        kv = rng.choice([0, k, int(rng.integers(0, 14))], p=[0.4, 0.5, 0.1])
        ke = rng.choice([0, k, int(rng.integers(0, 14))], p=[0.6, 0.3, 0.1])
        sec, nsec = int(rng.integers(-2**31, 2**31)), int(rng.integers(0, 2**32))
        msg = types[m.JOINT_STATE](types["std_msgs/msg/Header"](
            types["builtin_interfaces/msg/Time"](sec, nsec), frame), list(names),
            random_values(rng, k), random_values(rng, kv), random_values(rng, ke))
        yield msgs.serialize(msg, m.JOINT_STATE)


def assert_same_message(fast, ref) -> None:
    assert (fast.sec, fast.nanosec, fast.frame_id) == (
        ref.header.stamp.sec, ref.header.stamp.nanosec, ref.header.frame_id)
    assert fast.name == ref.name
    for a, b in ((fast.position, ref.position), (fast.velocity, ref.velocity),
                 (fast.effort, ref.effort)):
        assert a.dtype == b.dtype == np.float64
        assert a.tobytes() == b.tobytes()  # bit for bit: NaN, -0.0


def outcome(fn):
    """``fn()``'s value, or the (reason, text) of the PayloadError it raised."""
    try:
        return fn()
    except PayloadError as exc:
        return ("raised", exc.reason, str(exc))


def test_reader_equals_rosbags_on_random_messages():
    rng = np.random.default_rng(15)
    reader = FAST.joint_state_reader()
    hits = 0
    for payload in random_messages(rng, 600):
        before = reader._raw
        fast = reader.read(payload)
        assert fast is not None, payload.hex()
        hits += before is not None and payload.startswith(before, 12)
        assert_same_message(fast, REF.deserialize(payload, m.JOINT_STATE))
        # a reader without a cache reads it the same
        assert_same_message(FAST.joint_state_reader().read(payload),
                            REF.deserialize(payload, m.JOINT_STATE))
    assert 100 < hits < 550  # the cache was hit and missed


@pytest.mark.parametrize("distro", ["kilted", "rolling"])
def test_reader_of_other_distros(distro):
    ref, fast = m.Ros2Messages(distro, fast=False), m.Ros2Messages(distro)
    reader = fast.joint_state_reader()
    for payload in random_messages(np.random.default_rng(3), 20, ref):
        assert_same_message(reader.read(payload), ref.deserialize(payload, m.JOINT_STATE))


def corrupted(rng: np.random.Generator, payload: bytes):
    """Truncations, flipped bytes, garbage tails and random bytes made from ``payload``."""
    n = len(payload)
    for cut in sorted(set(rng.integers(0, n, size=6).tolist()) | {0, 3, 4, 15, n - 1}):
        yield payload[:cut]
    for _ in range(6):
        b = bytearray(payload)
        i = int(rng.integers(4, n))
        b[i] = int(rng.integers(0, 256))
        if rng.random() < 0.3:  # a length field: make it huge or zero
            b[i:i + 4] = rng.choice([b"\xff\xff\xff\xff", b"\0\0\0\0", b"\x01\0\0\0"])
        yield bytes(b)
    yield payload + bytes(rng.integers(0, 256, size=int(rng.integers(1, 12)), dtype=np.uint8))
    yield bytes(rng.integers(0, 256, size=int(rng.integers(0, 80)), dtype=np.uint8))
    yield b"\x00\x01\x00\x00" + bytes(rng.integers(0, 256, size=int(rng.integers(0, 80)),
                                                   dtype=np.uint8))


def test_bad_bytes_are_rejected_as_rosbags_rejects_them():
    rng = np.random.default_rng(16)
    names = ["panda_joint1", "b", "panda_joint2"]
    matcher = m.JointMatcher(names[:2])
    reader = FAST.joint_state_reader()
    cases = accepted = 0
    for payload in random_messages(rng, 60):
        for bad in corrupted(rng, payload):
            cases += 1
            fast = reader.read(bad)
            try:
                ref = REF.deserialize(bad, m.JOINT_STATE)
            except PayloadError:
                assert fast is None, bad.hex()  # never accepts what rosbags rejects
                ref = None
            if fast is not None:
                accepted += 1
                assert_same_message(fast, ref)
        # the node's decoder: the same value or the same error (reason and text)
        for bad in [payload, *corrupted(rng, payload)]:
            got = outcome(lambda b=bad: m.joint_state(FAST, b, matcher, reader))
            want = outcome(lambda b=bad: m.joint_state(REF, b, matcher))
            if isinstance(want, tuple):
                assert got == want
            else:
                assert (got.stamp_ns, got.position.tobytes(), got.velocity.tobytes()) == (
                    want.stamp_ns, want.position.tobytes(), want.velocity.tobytes())
    assert cases >= 500 and 0 < accepted < cases  # some corruptions still parse (values)


def test_declines_big_endian_oversized_and_other_layouts():
    rng = np.random.default_rng(17)
    reader = FAST.joint_state_reader()
    for payload in random_messages(rng, 20):
        msg = REF.deserialize(payload, m.JOINT_STATE)
        big = bytes(REF.store.serialize_cdr(msg, m.JOINT_STATE, little_endian=False))
        assert big[:2] == b"\x00\x00" and reader.read(big) is None
        # rosbags reads it: the node's decoder falls back and gets the same message
        assert_same_message(m.read_joint_state(FAST, payload, reader)[0],
                            m.read_joint_state(FAST, big, reader)[0])
    assert reader.read(b"\x00\x01\x00\x00" + bytes(MAX_PAYLOAD_BYTES)) is None
    assert reader.read(memoryview(payload)) is None and reader.read(payload) is not None
    with pytest.raises(PayloadError) as exc:
        m.joint_state(FAST, b"\x00\x01\x00\x00" + bytes(MAX_PAYLOAD_BYTES),
                      m.JointMatcher(["a"]), reader)
    assert exc.value.reason == "oversized"
    ros1 = JointStateReader(get_typestore(Stores.ROS1_NOETIC), max_bytes=MAX_PAYLOAD_BYTES)
    assert not ros1.enabled and ros1.read(payload) is None
    assert FAST.joint_state_reader().enabled and REF.joint_state_reader() is None


def test_command_bytes_equal_rosbags():
    rng = np.random.default_rng(18)
    for i in range(600):
        qdot = random_values(rng, int(rng.integers(0, 40)))
        if i % 7 == 0:
            qdot = np.clip(qdot, -1e30, 1e30).astype(np.float32)  # made float64 by both
        cmd = Command(seq=i, stamp_ns=i + 1, qdot=qdot, status="ok", scales=np.ones(1))
        want = REF.command(cmd)
        assert FAST.command(cmd) == want
        assert REF.deserialize(want, m.FLOAT64_ARRAY).data.tobytes() == \
            np.asarray(qdot, dtype=np.float64).tobytes()


@pytest.mark.parametrize("layout", ["positional", "keyed"])
def test_attachment_check_and_pack_equal_decode_and_encode(layout):
    rng = np.random.default_rng(19)
    for i in range(500):
        a = att.Attachment(int(rng.integers(-2**63, 2**63)), int(rng.integers(0, 2**63)),
                           bytes(rng.integers(0, 256, size=16, dtype=np.uint8)))
        good = att.encode(a, layout)
        if layout == "positional":
            assert att.encode_positional(*astuple(a)) == good
        b = bytearray(good)
        b[int(rng.integers(0, len(b)))] = int(rng.integers(0, 256))
        cut = good[:int(rng.integers(0, len(good)))]
        for data in (good, bytes(b), cut, good + b"\1", None if i % 50 == 0 else good):
            want = outcome_of(lambda d=data: att.decode(d, layout))
            got = outcome_of(lambda d=data: att.check(d, layout))
            assert got == (None if not isinstance(want, tuple) else want)


def outcome_of(fn):
    """``fn()``'s value, or the text of the AttachmentError it raised."""
    try:
        return fn()
    except att.AttachmentError as exc:
        return ("raised", str(exc))


def test_diagnostics_bytes_equal_rosbags():
    rng = np.random.default_rng(20)
    t = REF.store.types
    writer = DiagnosticsWriter(REF.store)
    assert writer.enabled and not DiagnosticsWriter(get_typestore(Stores.ROS1_NOETIC)).enabled
    for _ in range(500):
        sec, nsec = int(rng.integers(-2**31, 2**31)), int(rng.integers(0, 2**32))
        frame = random_text(rng, 5)
        statuses = [(int(rng.integers(0, 4)), random_text(rng, 20), random_text(rng, 30),
                     random_text(rng, 7),
                     [(random_text(rng, 12), random_text(rng, 15))
                      for _ in range(int(rng.integers(0, 12)))])
                    for _ in range(int(rng.integers(0, 3)))]
        msg = t[m.DIAGNOSTIC_ARRAY](
            t["std_msgs/msg/Header"](t["builtin_interfaces/msg/Time"](sec, nsec), frame),
            [t["diagnostic_msgs/msg/DiagnosticStatus"](
                level, name, text, hw, [t["diagnostic_msgs/msg/KeyValue"](k, v) for k, v in kv])
             for level, name, text, hw, kv in statuses])
        assert writer.encode(sec, nsec, frame, statuses) == REF.serialize(msg, m.DIAGNOSTIC_ARRAY)


def test_node_diagnostics_equal_rosbags():
    rng = np.random.default_rng(21)
    names = [f"joint{i}" for i in range(7)]
    for i in range(60):
        status = Status(
            seq=i, stamp_ns=int(rng.integers(1, 2**31 * 10**9)),
            status=str(rng.choice(["ok", "scaled", "stale_state", "guard_rejected"])),
            method="hqp", fallback=str(rng.choice(["", "dls"])), solve_time_s=1e-4,
            cycle_time_s=float(rng.random()), state_age_s=float(rng.random()), rate_hz=999.0,
            scales=rng.random(int(rng.integers(0, 4))), residuals=np.zeros(1),
            saturated=sorted(set(rng.integers(0, 9, size=int(rng.integers(0, 4))).tolist())),
            timed_out_targets=["hand"] * int(rng.integers(0, 2)),
            counters={f"c{k}": int(rng.integers(0, 10**6)) for k in range(36)},
            detail=random_text(rng, 500) if i % 3 else "")
        kw = {"name": "redctl: controller", "hardware_id": "panda", "joint_names": names}
        assert FAST.diagnostics(status, **kw) == REF.diagnostics(status, **kw)
    status.stamp_ns = 2**31 * 10**9  # past 2038: header.stamp.sec overflows int32, in both
    for msgs in (FAST, REF):
        with pytest.raises(struct.error):
            msgs.diagnostics(status, **kw)
