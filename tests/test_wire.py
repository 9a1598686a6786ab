"""Wire payloads: both formats round-trip, hand-built bytes (docs/node.md) decode, strictness."""

from __future__ import annotations

import json
import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.errors import WireError
from controller.node.wire import (
    MAX_PAYLOAD_BYTES,
    Command,
    JointState,
    PayloadError,
    Status,
    Target,
)

FMT = ("zenoh-ext", "json")


# ---------------------------------------------------------------- hand-built zenoh-ext bytes
# Written from docs/node.md alone: int64 / float64 little-endian, sequences and strings
# prefixed by their LEB128 element (byte) count, tuples are their fields back to back.
def leb128(n: int) -> bytes:
    out = bytearray()
    while True:
        byte = n & 0x7F
        n >>= 7
        if n:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def i64(x: int) -> bytes:
    return struct.pack("<q", x)


def f64(x: float) -> bytes:
    return struct.pack("<d", x)


def f64s(xs) -> bytes:
    return leb128(len(xs)) + struct.pack(f"<{len(xs)}d", *xs)


def text(s: str) -> bytes:
    b = s.encode()
    return leb128(len(b)) + b


def test_hand_built_joint_state_decodes():
    q = [0.1, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
    v = [0.0, 0.5, 0.0, 0.0, 0.0, 0.0, -0.25]
    data = i64(1_700_000_000_123_456_789) + f64s(q) + f64s(v)
    msg = JointState.decode(data)
    assert msg.stamp_ns == 1_700_000_000_123_456_789
    assert msg.position.tolist() == q
    assert msg.velocity.tolist() == v
    # no velocity: an empty sequence
    msg = JointState.decode(i64(5) + f64s(q) + f64s([]))
    assert msg.velocity.size == 0
    assert JointState(5, q).encode() == i64(5) + f64s(q) + f64s([])


def test_hand_built_target_decodes():
    data = i64(42) + leb128(2) + text("position") + f64s([0.4, 0.1, 0.5]) \
        + text("quaternion") + f64s([1.0, 0.0, 0.0, 0.0])
    msg = Target.decode(data)
    assert msg.stamp_ns == 42
    assert msg.fields["position"].tolist() == [0.4, 0.1, 0.5]
    assert msg.fields["quaternion"].tolist() == [1.0, 0.0, 0.0, 0.0]


def test_hand_built_command_matches_encoder():
    qdot = [0.25, -1.0, 0.0]
    data = i64(7) + i64(123) + f64s(qdot) + text("scaled") + f64s([0.5, 1.0]) + i64(99)
    msg = Command.decode(data)
    assert (msg.seq, msg.stamp_ns, msg.status, msg.state_stamp_ns) == (7, 123, "scaled", 99)
    assert msg.qdot.tolist() == qdot and msg.scales.tolist() == [0.5, 1.0]
    assert Command(7, 123, qdot, "scaled", [0.5, 1.0], 99).encode() == data


def test_hand_built_status_matches_encoder():
    data = (i64(3) + i64(4) + text("ok") + text("hqp") + text("") + f64(1e-4) + f64(2e-4)
            + f64(0.003) + f64(999.5) + f64s([1.0]) + f64s([0.0]) + leb128(2) + i64(0) + i64(6)
            + leb128(1) + text("ee") + leb128(1) + text("state_malformed") + i64(17)
            + text("hqp: infeasible"))
    msg = Status.decode(data)
    assert msg.saturated == [0, 6] and msg.timed_out_targets == ["ee"]
    assert msg.counters == {"state_malformed": 17}
    assert msg.rate_hz == 999.5 and msg.fallback == ""
    assert msg.detail == "hqp: infeasible"
    again = Status(3, 4, "ok", "hqp", "", 1e-4, 2e-4, 0.003, 999.5, [1.0], [0.0], [0, 6], ["ee"],
                   {"state_malformed": 17}, "hqp: infeasible")
    assert again.encode() == data


def test_leb128_long_sequence():
    q = [float(i) for i in range(200)]  # 200 needs two LEB128 bytes: 0xC8 0x01
    data = i64(1) + f64s(q) + f64s([])
    assert data[8:10] == b"\xc8\x01"
    assert JointState.decode(data).position.tolist() == q


# ---------------------------------------------------------------- JSON as documented
def test_json_documented_shapes():
    state = JointState.decode(b'{"stamp_ns": 5, "position": [0.1, 0.2]}', "json")
    assert state.position.tolist() == [0.1, 0.2] and state.velocity.size == 0
    state = JointState.decode(b'{"stamp_ns": 5, "position": [1, 2], "velocity": [0, 0]}', "json")
    assert state.velocity.tolist() == [0.0, 0.0]
    tgt = Target.decode(b'{"twist": [0.1, 0, 0], "stamp_ns": 9}', "json")
    assert tgt.stamp_ns == 9 and tgt.fields["twist"].tolist() == [0.1, 0.0, 0.0]
    cmd = json.loads(Command(1, 2, [0.5], "ok", [1.0], 3).encode("json"))
    assert cmd == {"seq": 1, "stamp_ns": 2, "qdot": [0.5], "status": "ok", "scales": [1.0],
                   "state_stamp_ns": 3}


# ---------------------------------------------------------------- round trips
floats = st.floats(allow_nan=False, allow_infinity=False, width=64)
int64s = st.integers(min_value=-(2**63), max_value=2**63 - 1)
names = st.text(min_size=1, max_size=12)


@settings(derandomize=True, deadline=None, max_examples=150)
@given(stamp=int64s, q=st.lists(floats, max_size=12), v=st.lists(floats, max_size=12),
       wire=st.sampled_from(FMT))
def test_joint_state_round_trip(stamp, q, v, wire):
    back = JointState.decode(JointState(stamp, q, v).encode(wire), wire)
    assert back.stamp_ns == stamp
    assert back.position.tolist() == q and back.velocity.tolist() == v


@settings(derandomize=True, deadline=None, max_examples=150)
@given(stamp=int64s, fields=st.dictionaries(names.filter(lambda s: s != "stamp_ns"),
                                            st.lists(floats, max_size=7), max_size=4),
       wire=st.sampled_from(FMT))
def test_target_round_trip(stamp, fields, wire):
    back = Target.decode(Target(stamp, {k: np.array(v) for k, v in fields.items()}).encode(wire), wire)
    assert back.stamp_ns == stamp
    assert {k: v.tolist() for k, v in back.fields.items()} == fields


@settings(derandomize=True, deadline=None, max_examples=150)
@given(seq=int64s, stamp=int64s, qdot=st.lists(floats, max_size=9), status=st.text(max_size=20),
       scales=st.lists(floats, max_size=4), sstamp=int64s, wire=st.sampled_from(FMT))
def test_command_round_trip(seq, stamp, qdot, status, scales, sstamp, wire):
    back = Command.decode(Command(seq, stamp, qdot, status, scales, sstamp).encode(wire), wire)
    assert (back.seq, back.stamp_ns, back.status, back.state_stamp_ns) == (seq, stamp, status, sstamp)
    assert back.qdot.tolist() == qdot and back.scales.tolist() == scales


@settings(derandomize=True, deadline=None, max_examples=100)
@given(counters=st.dictionaries(names, st.integers(0, 2**40), max_size=6),
       sat=st.lists(st.integers(0, 30), max_size=7), timed=st.lists(names, max_size=3),
       x=floats, wire=st.sampled_from(FMT))
def test_status_round_trip(counters, sat, timed, x, wire):
    msg = Status(1, 2, "ok", "sns", "zero", x, x, x, x, [x], [x], sat, timed, counters, "why")
    back = Status.decode(msg.encode(wire), wire)
    assert back.counters == counters and back.saturated == sat and back.timed_out_targets == timed
    assert back.solve_time_s == x and back.residuals.tolist() == [x] and back.fallback == "zero"
    assert back.detail == "why"


# ---------------------------------------------------------------- strictness
def test_zenoh_ext_rejects_trailing_and_truncated_bytes():
    good = JointState(1, [1.0, 2.0]).encode()
    for bad in (good + b"\x00", good[:-1], b"", b"\xff" * 9, good[:8]):
        with pytest.raises(PayloadError) as info:
            JointState.decode(bad)
        assert info.value.reason == "malformed"
    # a non-canonical LEB128 length (0x82 0x00 for 2) is refused too
    noncanon = i64(1) + b"\x82\x00" + struct.pack("<2d", 1.0, 2.0) + f64s([])
    with pytest.raises(PayloadError):
        JointState.decode(noncanon)


@pytest.mark.parametrize("payload, reason", [
    (b"not json", "malformed"),
    (b"[1, 2]", "malformed"),
    (b'{"position": [1.0]}', "malformed"),
    (b'{"stamp_ns": 1.5, "position": [1.0]}', "malformed"),
    (b'{"stamp_ns": true, "position": [1.0]}', "malformed"),
    (b'{"stamp_ns": 1, "position": [true]}', "malformed"),
    (b'{"stamp_ns": 1, "position": ["1"]}', "malformed"),
    (b'{"stamp_ns": 1, "position": 1.0}', "malformed"),
    (b'{"stamp_ns": 99999999999999999999, "position": [1.0]}', "malformed"),
    (b'{"stamp_ns": 1, "position": [1.0], "effort": [0]}', "unknown_field"),
    (b'{"stamp_ns": 1, "position": [1' + b"0" * 400 + b"]}", "non_finite"),
    (b"\xff\xfe", "malformed"),
    (b"[" * 50_000, "malformed"),
])
def test_json_rejects(payload, reason):
    with pytest.raises(PayloadError) as info:
        JointState.decode(payload, "json")
    assert info.value.reason == reason


@pytest.mark.parametrize("wire", FMT)
def test_oversized_is_refused_before_decoding(wire):
    q = [0.123456] * (MAX_PAYLOAD_BYTES // 8 + 10)  # > 64 KiB in both formats
    with pytest.raises(PayloadError) as info:
        JointState.decode(JointState(1, q).encode(wire), wire)
    assert info.value.reason == "oversized"


def test_validate_lengths_and_finiteness():
    assert JointState(1, [0.0, 1.0]).validate(2).position.size == 2
    for msg, reason in ((JointState(1, [0.0]), "wrong_length"),
                        (JointState(1, [0.0, 1.0], [1.0]), "wrong_length"),
                        (JointState(1, [0.0, math.nan]), "non_finite"),
                        (JointState(1, [0.0, 1.0], [math.inf, 0.0]), "non_finite")):
        with pytest.raises(PayloadError) as info:
            msg.validate(2)
        assert info.value.reason == reason
    fields = {"twist": 3, "position": 3}
    assert Target(1, {"twist": np.zeros(3)}).validate(fields)
    for msg, reason in ((Target(1, {}), "wrong_length"),
                        (Target(1, {"twist": np.zeros(2)}), "wrong_length"),
                        (Target(1, {"force": np.zeros(3)}), "unknown_field"),
                        (Target(1, {"position": np.array([0, np.nan, 0])}), "non_finite")):
        with pytest.raises(PayloadError) as info:
            msg.validate(fields)
        assert info.value.reason == reason


def test_unknown_wire_format():
    with pytest.raises(WireError):
        JointState(1, [0.0]).encode("cdr")
    with pytest.raises(WireError):
        JointState.decode(b"", "cdr")


# ---------------------------------------------------------------- hostile bytes
@pytest.mark.parametrize("cls", [JointState, Target, Command, Status])
@pytest.mark.parametrize("tail", ["ffffffffffffffff7f", "ffffffffffffffffff01", "01ffffffffffffffff7f",
                                  "8080808080808080808001"])
def test_huge_declared_lengths_are_refused_before_z_deserialize(cls, tail):
    # zenoh 1.10's z_deserialize allocates a string's declared length up front: 2**63 bytes
    # aborts the process. The walker must refuse these before z_deserialize sees them.
    for head in (b"", bytes(8), bytes(16)):
        with pytest.raises(PayloadError) as info:
            cls.decode(head + bytes.fromhex(tail))
        assert info.value.reason == "malformed"


def _valid_payloads():
    return [JointState(1, [0.5] * 7, [0.1] * 7).encode(),
            Target(2, {"position": np.ones(3), "quaternion": np.array([0, 0, 0, 1.0])}).encode(),
            Command(3, 4, [0.1] * 7, "ok", [1.0, 0.5], 5).encode(),
            Status(1, 2, "ok", "hqp", "", 1e-4, 2e-4, 1e-3, 1e3, [1.0], [0.0], [3], ["hand"],
                   {"cycles": 7}, "").encode()]


@settings(derandomize=True, deadline=None, max_examples=400)
@given(base=st.sampled_from(range(4)), cls=st.sampled_from([JointState, Target, Command, Status]),
       cut=st.integers(0, 200), junk=st.binary(max_size=24), where=st.integers(0, 200))
def test_mutated_payloads_decode_or_raise_payload_error(base, cls, cut, junk, where):
    data = _valid_payloads()[base]
    where = min(where, len(data))
    mutated = data[:where] + junk + data[where + len(junk) // 2:][: max(cut, 0)]
    try:
        msg = cls.decode(mutated)
    except PayloadError:
        return
    assert isinstance(msg, cls)  # decoded: a well-formed message of that type


# ---------------------------------------------------------------- the struct encoder == z_serialize
def zenoh_serialize(msg) -> bytes:
    """The reference bytes: ``zenoh.ext.z_serialize`` of the message's fields as a tuple."""
    import zenoh.ext as zext

    from controller.node.codec import _to_z

    return zext.z_serialize(tuple(_to_z(kind, getattr(msg, name))
                                  for name, kind in msg.SCHEMA)).to_bytes()


@settings(derandomize=True, deadline=None, max_examples=150)
@given(seq=int64s, qdot=st.lists(floats, max_size=200), status=st.text(max_size=200),
       counters=st.dictionaries(st.text(max_size=140), st.integers(-2**63, 2**63 - 1),
                                max_size=140),
       sat=st.lists(int64s, max_size=150), timed=st.lists(st.text(max_size=5), max_size=130),
       fields=st.dictionaries(names, st.lists(floats, max_size=130), max_size=3))
def test_encoder_is_byte_identical_to_z_serialize(seq, qdot, status, counters, sat, timed, fields):
    # counts and lengths over 127 and 16383 exercise multi-byte LEB128; non-ASCII text its bytes
    messages = [
        Command(seq, -seq - 1, qdot, status, qdot[:3], seq),
        Status(seq, 2, status, "hqp", "", 1e-4, float(len(qdot)), -1.0, 999.5, qdot, qdot[::-1],
               sat, timed, counters, status * 100),
        JointState(seq, qdot, qdot),
        Target(seq, {k: np.array(v) for k, v in fields.items()}),
    ]
    for msg in messages:
        assert msg.encode() == zenoh_serialize(msg)


def test_encoder_refuses_out_of_range_integers():
    for msg in (Command(2**63, 0, [0.0], "ok", [], 0),
                Status(0, 0, "ok", "", "", 0.0, 0.0, 0.0, 0.0, [], [], [-2**63 - 1], [], {}, ""),
                Status(0, 0, "ok", "", "", 0.0, 0.0, 0.0, 0.0, [], [], [], [], {"c": 2**64}, "")):
        with pytest.raises(WireError, match="outside int64"):
            msg.encode()


def zenoh_deserialize(cls, data: bytes) -> dict:
    """The reference decoding: ``zenoh.ext.z_deserialize`` into the schema's tuple type."""
    import zenoh
    import zenoh.ext as zext

    types = {"i64": zext.Int64, "f64": float, "str": str, "f64[]": list[float],
             "i64[]": list[zext.Int64], "str[]": list[str], "map<i64>": dict[str, zext.Int64],
             "map<f64[]>": dict[str, list[float]]}
    raw = zext.z_deserialize(tuple[tuple(types[k] for _, k in cls.SCHEMA)], zenoh.ZBytes(data))
    return {name: value for (name, _), value in zip(cls.SCHEMA, raw)}


def plain(value):
    """numpy arrays and dicts of them -> lists, for comparing decoded values."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [int(v) if isinstance(v, int) else v for v in value]
    return int(value) if isinstance(value, int) else value


@settings(derandomize=True, deadline=None, max_examples=150)
@given(seq=int64s, qdot=st.lists(floats, max_size=200), status=st.text(max_size=200),
       counters=st.dictionaries(st.text(max_size=140), int64s, max_size=140),
       sat=st.lists(int64s, max_size=150), timed=st.lists(st.text(max_size=5), max_size=130),
       fields=st.dictionaries(names, st.lists(floats, max_size=130), max_size=3))
def test_decoder_agrees_with_z_deserialize(seq, qdot, status, counters, sat, timed, fields):
    messages = [
        Command(seq, 1, qdot, status, qdot[:3], seq),
        Status(seq, 2, status, "hqp", "x", 1e-4, 2.0, -1.0, 999.5, qdot, qdot[::-1], sat, timed,
               counters, status),
        JointState(seq, qdot, qdot),
        Target(seq, {k: np.array(v) for k, v in fields.items()}),
    ]
    for msg in messages:
        data = msg.encode()
        back = type(msg).decode(data)
        ref = zenoh_deserialize(type(msg), data)
        assert {name: plain(getattr(back, name)) for name, _ in msg.SCHEMA} == \
            {name: plain(v) for name, v in ref.items()}


def test_decoded_arrays_are_writable_float64():
    back = JointState.decode(JointState(1, [0.5, 1.5], [0.0, 1.0]).encode())
    assert back.position.dtype == np.float64 and back.position.flags.writeable
    back.position[0] = 2.0
    assert back.position.tolist() == [2.0, 1.5]


@pytest.mark.parametrize("bad", [b"\xff", b"\xed\xa0\x80", b"\xc3"])
def test_invalid_utf8_is_malformed(bad):
    data = i64(1) + i64(2) + f64s([0.0]) + leb128(len(bad)) + bad + f64s([]) + i64(3)
    with pytest.raises(PayloadError) as info:
        Command.decode(data)
    assert info.value.reason == "malformed"


def test_counter_maps_with_the_same_keys_encode_their_own_values():
    """The per-key-set layout is cached; the values are not."""
    a = Status(1, 2, "ok", "hqp", "", 0.0, 0.0, 0.0, 0.0, [], [], [], [], {"x": 1, "y": 2}, "")
    b = Status(1, 2, "ok", "hqp", "", 0.0, 0.0, 0.0, 0.0, [], [], [], [], {"x": 7, "y": -3}, "")
    assert Status.decode(a.encode()).counters == {"x": 1, "y": 2}
    assert Status.decode(b.encode()).counters == {"x": 7, "y": -3}
    assert a.encode() == zenoh_serialize(a) and b.encode() == zenoh_serialize(b)
    big = Status(1, 2, "ok", "hqp", "", 0.0, 0.0, 0.0, 0.0, [], [], [], [], {"x": 2**63}, "")
    with pytest.raises(WireError, match="map<i64>"):
        big.encode()


# ---------------------------------------------------------------- the schema in the fields
def test_schema_is_derived_from_the_dataclass_fields_in_wire_order():
    import dataclasses

    from controller.node.codec import WIRE
    for cls in (JointState, Target, Command, Status):
        fields = dataclasses.fields(cls)
        assert cls.SCHEMA == tuple((f.name, f.metadata[WIRE].kind) for f in fields)
    assert JointState.SCHEMA == (("stamp_ns", "i64"), ("position", "f64[]"),
                                 ("velocity", "f64[]"))
    assert Target.SCHEMA == (("stamp_ns", "i64"), ("fields", "map<f64[]>"))
    assert [kind for _, kind in Status.SCHEMA] == [
        "i64", "i64", "str", "str", "str", "f64", "f64", "f64", "f64", "f64[]", "f64[]",
        "i64[]", "str[]", "map<i64>", "str"]  # docs/node.md, Status table


def test_a_new_message_gets_both_codecs_from_its_fields():
    from dataclasses import dataclass, field

    from controller.node.codec import Message, message, wire

    @message
    @dataclass(eq=False)
    class Probe(Message):
        count: int = field(metadata=wire("i64"))
        values: np.ndarray = field(metadata=wire("f64[]", size="k"))
        names: list = field(metadata=wire("str[]"))
        totals: dict = field(metadata=wire("map<i64>"))

    msg = Probe(-3, [1, 2], ["a", "é"], {"x": 5})
    assert msg.values.dtype == np.float64  # f64[] values become float arrays
    assert msg.encode() == zenoh_serialize(msg)
    assert json.loads(msg.encode("json")) == {"count": -3, "values": [1.0, 2.0],
                                              "names": ["a", "é"], "totals": {"x": 5}}
    for wire_format in FMT:
        back = Probe.decode(msg.encode(wire_format), wire_format)
        assert (back.count, back.values.tolist(), back.names, back.totals) == \
            (-3, [1.0, 2.0], ["a", "é"], {"x": 5})
    back.check_sizes(k=2)
    with pytest.raises(PayloadError) as info:
        back.check_sizes(k=3)
    assert info.value.reason == "wrong_length"


def test_message_refuses_a_field_without_a_wire_kind_or_a_size_on_a_scalar():
    from dataclasses import dataclass, field

    from controller.node.codec import Message, message, wire

    with pytest.raises(TypeError, match="no wire kind"):
        @message
        @dataclass(eq=False)
        class NoKind(Message):
            stamp_ns: int

    with pytest.raises(TypeError, match="have a size"):
        @message
        @dataclass(eq=False)
        class SizedScalar(Message):
            stamp_ns: int = field(metadata=wire("i64", size="n"))

    with pytest.raises(KeyError, match="u128"):
        wire("u128")


def test_command_check_sizes_checks_qdot_length_and_finiteness():
    cmd = Command(1, 2, [0.0, 1.0], "ok", [math.nan])
    assert cmd.check_sizes(n=2) is cmd  # scales: any length, not checked
    for qdot, reason in (([0.0], "wrong_length"), ([0.0, math.inf], "non_finite")):
        with pytest.raises(PayloadError) as info:
            Command(1, 2, qdot, "ok", []).check_sizes(n=2)
        assert info.value.reason == reason


def test_finiteness_check_sees_through_an_overflowing_sum():
    # the float-sum shortcut overflows to inf for huge finite values: the exact check decides
    assert JointState(1, [1e308, 1e308]).validate(2)
    assert Target(1, {"twist": np.array([1e308, 1e308, -1e308])}).validate({"twist": 3})
    for values in ([1e308, math.nan], [math.inf, -math.inf], [1.0, -math.inf]):
        with pytest.raises(PayloadError) as info:
            JointState(1, values).validate(2)
        assert info.value.reason == "non_finite"
