"""Golden wire bytes: every message kind encodes to the same bytes, every bad payload is refused
for the same reason, in both wire formats.

The expected values below (``ENCODED``, ``ENCODE_ERRORS``, ``DECODED``, ``CHECKER_COUNTS``)
were generated once, by ``python tests/test_wire_golden.py`` run on the code of commit f89c3a0
(before the wire schema moved into the dataclass fields), and pasted here. They are not to be
regenerated: an independent Rust client and an attack client were written from docs/node.md,
so a change of any byte or of any drop reason is a change of the wire format. (Regenerate only
for a deliberate, documented format change.)
"""

from __future__ import annotations

import math
import struct
import sys

import numpy as np
import pytest

from controller.errors import WireError
from controller.node.safety import Counters, InputChecker
from controller.node.wire import (
    MAX_PAYLOAD_BYTES,
    Command,
    JointState,
    PayloadError,
    Status,
    Target,
)

FMT = ("zenoh-ext", "json")
N = 7
TARGET_FIELDS = {"twist": 6, "position": 3, "quaternion": 4}

Q7 = [0.1, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
V7 = [0.0, 0.5, -0.0, 1e-310, 0.0, 0.0, -0.25]
LONG = [i * 0.5 - 7.25 for i in range(200)]  # 200 values: a two-byte LEB128 count
COUNTERS = {"cycles": 12, "commands": 12, "state_received": 2**40, "target_dropped": 0,
            "deadline_misses": -1, "state_malformed": 2**63 - 1, "zähler": -(2**63)}

#: representative messages of each kind (name -> a factory)
MESSAGES = {
    "state_7": lambda: JointState(1_700_000_000_123_456_789, Q7, V7),
    "state_no_velocity": lambda: JointState(1_700_000_000_000_000_000, [0.5, -1.0]),
    "state_long": lambda: JointState(-5, LONG, LONG[::-1]),
    "state_extremes": lambda: JointState(2**63 - 1, [1.7976931348623157e308, -5e-324, -0.0],
                                         [0.0, 2.2250738585072014e-308, -1e300]),
    "state_empty": lambda: JointState(0, []),
    "target_position": lambda: Target(42, {"position": np.array([0.4, 0.1, 0.5])}),
    "target_three": lambda: Target(1_700_000_000_000_000_001, {
        "twist": np.array([0.1, 0.0, -0.2, 0.0, 0.0, 0.3]),
        "position": np.array([0.4, 0.1, 0.5]), "quaternion": np.array([0.0, 0.0, 0.0, 1.0])}),
    "target_empty": lambda: Target(-(2**63), {}),
    "target_unicode_long": lambda: Target(7, {"Größe": np.array(LONG), "": np.zeros(0),
                                              "x" * 130: np.array([1.0])}),
    "command_ok": lambda: Command(7, 1_700_000_000_000_123_000, [0.25, -1.0, 0.0], "ok",
                                  [1.0, 0.5], 1_700_000_000_000_000_000),
    "command_stale": lambda: Command(0, 123, [0.0] * N, "stale_state", [], 0),
    "command_long": lambda: Command(2**62, -1, LONG, "é" * 70, LONG[:3]),
    "status_full": lambda: Status(
        3, 4, "ok", "hqp", "", 1e-4, 2e-4, 0.003, 999.5, [1.0, 0.25], [0.0, 1e-9], [0, 6],
        ["ee", "hand"], COUNTERS, "hqp: infeasible | target rejected: task 'hand' field 'position'"),
    "status_empty": lambda: Status(0, 0, "", "", "", 0.0, -0.0, -1.0, 0.0, [], [], [], [], {}),
    "status_long": lambda: Status(
        2**63 - 1, -(2**63), "scaled", "sns", "zero", 1.5e-5, 0.000123, 12.5, 1000.0, LONG,
        LONG[::-1], list(range(150)), [f"task{i}" for i in range(130)],
        {f"counter_{i}": i * 1000 for i in range(140)}, "d" * 300),
}

#: messages that cannot be encoded (name -> (factory, wire))
ENCODE_FAILURES = {
    "command_seq_too_big": (lambda: Command(2**63, 0, [0.0], "ok", [], 0), "zenoh-ext"),
    "command_seq_too_big_json": (lambda: Command(2**63, 0, [0.0], "ok", [], 0), "json"),
    "status_saturated_too_small": (lambda: Status(0, 0, "ok", "", "", 0.0, 0.0, 0.0, 0.0, [], [],
                                                  [-(2**63) - 1], [], {}, ""), "zenoh-ext"),
    "status_counter_too_big": (lambda: Status(0, 0, "ok", "", "", 0.0, 0.0, 0.0, 0.0, [], [], [],
                                              [], {"c": 2**64}, ""), "zenoh-ext"),
    "state_nan_json": (lambda: JointState(1, [math.nan]), "json"),
    "state_inf_json": (lambda: JointState(1, [0.0], [math.inf]), "json"),
    "command_nan_json": (lambda: Command(1, 2, [0.0], "ok", [math.nan], 3), "json"),
    "unknown_wire": (lambda: JointState(1, [0.0]), "cdr"),
    "state_int64_min_json": (lambda: JointState(-(2**63) - 1, [0.0]), "json"),
    "status_counter_too_big_json": (lambda: Status(0, 0, "ok", "", "", 0.0, 0.0, 0.0, 0.0, [],
                                                   [], [], [], {"c": 2**64}, ""), "json"),
}


def _i64(x: int) -> bytes:
    return struct.pack("<q", x)


def _f64s(xs) -> bytes:
    return bytes((len(xs),)) + struct.pack(f"<{len(xs)}d", *xs)


def _text(s: str | bytes) -> bytes:
    b = s.encode() if isinstance(s, str) else s
    return bytes((len(b),)) + b


_STATE = _i64(5) + _f64s([0.5, -1.0]) + _f64s([])
_TARGET = _i64(42) + b"\x01" + _text("position") + _f64s([0.4, 0.1, 0.5])
_COMMAND = _i64(7) + _i64(123) + _f64s([0.25]) + _text("ok") + _f64s([1.0]) + _i64(9)
_STATUS_HEAD = _i64(3) + _i64(4) + _text("ok") + _text("hqp") + _text("") + _i64(0) * 4 \
    + _f64s([1.0]) + _f64s([0.0])
_STATUS = _STATUS_HEAD + b"\x01" + _i64(6) + b"\x01" + _text("ee") + b"\x01" \
    + _text("cycles") + _i64(17) + _text("")
_BIG = b"{" + b'"a":0,' * (MAX_PAYLOAD_BYTES // 6) + b'"b":0}'

#: (case name, message class, wire, payload, validate argument or None)
DECODE_CASES = [
    # ---- zenoh-ext, JointState
    ("z_state_ok", JointState, "zenoh-ext", _STATE, 2),
    ("z_state_ok_bytearray", JointState, "zenoh-ext", bytearray(_STATE), 2),
    ("z_state_ok_memoryview", JointState, "zenoh-ext", memoryview(_STATE), 2),
    ("z_state_empty", JointState, "zenoh-ext", b"", None),
    ("z_state_short_stamp", JointState, "zenoh-ext", _STATE[:5], None),
    ("z_state_truncated", JointState, "zenoh-ext", _STATE[:-1], None),
    ("z_state_truncated_vector", JointState, "zenoh-ext", _STATE[:20], None),
    ("z_state_trailing", JointState, "zenoh-ext", _STATE + b"\x00", None),
    ("z_state_noncanonical_leb", JointState, "zenoh-ext",
     _i64(1) + b"\x82\x00" + struct.pack("<2d", 1.0, 2.0) + b"\x00", None),
    ("z_state_overlong_leb", JointState, "zenoh-ext", _i64(1) + b"\x80" * 10 + b"\x01", None),
    ("z_state_unterminated_leb", JointState, "zenoh-ext", _i64(1) + b"\xff\xff", None),
    ("z_state_huge_count", JointState, "zenoh-ext", _i64(1) + bytes.fromhex("ffffffffffffffff7f"),
     None),
    ("z_state_oversized", JointState, "zenoh-ext", b"\x00" * (MAX_PAYLOAD_BYTES + 1), None),
    ("z_state_max_size_garbage", JointState, "zenoh-ext", b"\x00" * MAX_PAYLOAD_BYTES, None),
    ("z_state_wrong_length", JointState, "zenoh-ext", _STATE, 3),
    ("z_state_wrong_velocity_length", JointState, "zenoh-ext",
     _i64(5) + _f64s([0.5, -1.0]) + _f64s([1.0]), 2),
    ("z_state_nan", JointState, "zenoh-ext", _i64(5) + _f64s([0.5, math.nan]) + _f64s([]), 2),
    ("z_state_inf_velocity", JointState, "zenoh-ext",
     _i64(5) + _f64s([0.5, 1.0]) + _f64s([0.0, -math.inf]), 2),
    ("z_state_nan_and_short_velocity", JointState, "zenoh-ext",
     _i64(5) + _f64s([math.nan, 1.0]) + _f64s([0.0]), 2),
    ("z_state_nan_position_inf_velocity", JointState, "zenoh-ext",
     _i64(5) + _f64s([1.0, math.nan]) + _f64s([math.inf, 0.0]), 2),
    ("z_state_zero_stamp", JointState, "zenoh-ext", _i64(0) + _f64s([0.5, -1.0]) + _f64s([]), 2),
    ("z_state_negative_stamp", JointState, "zenoh-ext",
     _i64(-3) + _f64s([0.5, -1.0]) + _f64s([]), 2),
    ("z_state_nan_and_zero_stamp", JointState, "zenoh-ext",
     _i64(0) + _f64s([0.5, math.nan]) + _f64s([]), 2),
    ("z_state_as_command", JointState, "zenoh-ext", _COMMAND, None),
    # ---- zenoh-ext, Target
    ("z_target_ok", Target, "zenoh-ext", _TARGET, TARGET_FIELDS),
    ("z_target_no_field", Target, "zenoh-ext", _i64(42) + b"\x00", TARGET_FIELDS),
    ("z_target_unknown_field", Target, "zenoh-ext",
     _i64(42) + b"\x01" + _text("force") + _f64s([0.0] * 3), TARGET_FIELDS),
    ("z_target_wrong_length", Target, "zenoh-ext",
     _i64(42) + b"\x01" + _text("twist") + _f64s([0.0] * 5), TARGET_FIELDS),
    ("z_target_nan", Target, "zenoh-ext",
     _i64(42) + b"\x01" + _text("position") + _f64s([0.0, math.nan, 0.0]), TARGET_FIELDS),
    ("z_target_nan_then_wrong_length", Target, "zenoh-ext",
     _i64(42) + b"\x02" + _text("position") + _f64s([0.0, math.inf, 0.0]) + _text("twist")
     + _f64s([0.0]), TARGET_FIELDS),
    ("z_target_wrong_length_then_unknown", Target, "zenoh-ext",
     _i64(42) + b"\x02" + _text("twist") + _f64s([0.0]) + _text("force") + _f64s([0.0]),
     TARGET_FIELDS),
    ("z_target_duplicate_key", Target, "zenoh-ext",
     _i64(42) + b"\x02" + _text("position") + _f64s([0.0] * 3) + _text("position")
     + _f64s([1.0] * 3), TARGET_FIELDS),
    ("z_target_bad_utf8_key", Target, "zenoh-ext",
     _i64(42) + b"\x01" + _text(b"\xff\xfe") + _f64s([0.0] * 3), None),
    ("z_target_count_past_end", Target, "zenoh-ext", _i64(42) + b"\x05" + _text("ab"), None),
    ("z_target_key_past_end", Target, "zenoh-ext", _i64(42) + b"\x01" + b"\x09abc", None),
    ("z_target_truncated_value", Target, "zenoh-ext", _TARGET[:-3], None),
    ("z_target_trailing", Target, "zenoh-ext", _TARGET + b"\x01", None),
    # ---- zenoh-ext, Command and Status
    ("z_command_ok", Command, "zenoh-ext", _COMMAND, None),
    ("z_command_no_state_stamp", Command, "zenoh-ext", _COMMAND[:-8], None),
    ("z_command_bad_utf8", Command, "zenoh-ext",
     _i64(7) + _i64(123) + _f64s([0.25]) + _text(b"\xed\xa0\x80") + _f64s([]) + _i64(9), None),
    ("z_status_ok", Status, "zenoh-ext", _STATUS, None),
    ("z_status_truncated_counters", Status, "zenoh-ext", _STATUS[:-12], None),
    ("z_status_strs_past_end", Status, "zenoh-ext", _STATUS_HEAD + b"\x00" + b"\x7f\x01a",
     None),
    ("z_status_ints_past_end", Status, "zenoh-ext", _STATUS_HEAD + b"\x03" + _i64(1), None),
    ("z_status_counters_past_end", Status, "zenoh-ext",
     _STATUS_HEAD + b"\x00\x00" + b"\x09" + _text("a"), None),
    ("z_status_trailing", Status, "zenoh-ext", _STATUS + b"\x00", None),
    # ---- JSON, JointState
    ("j_state_ok", JointState, "json", b'{"stamp_ns": 5, "position": [0.5, -1.0]}', 2),
    ("j_state_ok_velocity", JointState, "json",
     b'{"velocity": [0, 0.1], "position": [1, -1.0e0], "stamp_ns": 5}', 2),
    ("j_state_ok_empty_velocity", JointState, "json",
     b'{"stamp_ns": 5, "position": [1, 2], "velocity": []}', 2),
    ("j_state_ok_bom", JointState, "json",
     b'\xef\xbb\xbf{"stamp_ns": 5, "position": [1, 2]}', 2),
    ("j_state_ok_utf16", JointState, "json",
     '{"stamp_ns": 5, "position": [1, 2]}'.encode("utf-16"), 2),
    ("j_state_ok_duplicate_key", JointState, "json",
     b'{"stamp_ns": 5, "position": [9], "position": [1, 2]}', 2),
    ("j_state_not_json", JointState, "json", b"not json", None),
    ("j_state_array", JointState, "json", b"[1, 2]", None),
    ("j_state_string", JointState, "json", b'"x"', None),
    ("j_state_empty", JointState, "json", b"", None),
    ("j_state_missing_stamp", JointState, "json", b'{"position": [1.0]}', None),
    ("j_state_missing_position", JointState, "json", b'{"stamp_ns": 1}', None),
    ("j_state_float_stamp", JointState, "json", b'{"stamp_ns": 1.5, "position": [1.0]}', None),
    ("j_state_float_stamp_integral", JointState, "json",
     b'{"stamp_ns": 1.0, "position": [1.0]}', None),
    ("j_state_bool_stamp", JointState, "json", b'{"stamp_ns": true, "position": [1.0]}', None),
    ("j_state_string_stamp", JointState, "json", b'{"stamp_ns": "1", "position": [1.0]}', None),
    ("j_state_big_stamp", JointState, "json",
     b'{"stamp_ns": 9223372036854775808, "position": [1.0]}', None),
    ("j_state_small_stamp", JointState, "json",
     b'{"stamp_ns": -9223372036854775809, "position": [1.0]}', None),
    ("j_state_bool_value", JointState, "json", b'{"stamp_ns": 1, "position": [true]}', None),
    ("j_state_string_value", JointState, "json", b'{"stamp_ns": 1, "position": ["1"]}', None),
    ("j_state_null_value", JointState, "json", b'{"stamp_ns": 1, "position": [null]}', None),
    ("j_state_nested_value", JointState, "json", b'{"stamp_ns": 1, "position": [[1]]}', None),
    ("j_state_scalar_position", JointState, "json", b'{"stamp_ns": 1, "position": 1.0}', None),
    ("j_state_null_velocity", JointState, "json",
     b'{"stamp_ns": 1, "position": [1.0], "velocity": null}', None),
    ("j_state_unknown_key", JointState, "json",
     b'{"stamp_ns": 1, "position": [1.0], "effort": [0]}', None),
    ("j_state_two_unknown_keys", JointState, "json",
     b'{"zz": 1, "stamp_ns": 1, "position": [1.0], "aa": [0]}', None),
    ("j_state_unknown_key_and_bad_type", JointState, "json",
     b'{"stamp_ns": "1", "position": [1.0], "effort": [0]}', None),
    ("j_state_huge_int_value", JointState, "json",
     b'{"stamp_ns": 1, "position": [1' + b"0" * 400 + b"]}", None),
    ("j_state_nan_literal", JointState, "json", b'{"stamp_ns": 1, "position": [NaN, 1]}', 2),
    ("j_state_infinity_literal", JointState, "json",
     b'{"stamp_ns": 1, "position": [1, 2], "velocity": [-Infinity, 0]}', 2),
    ("j_state_overflow_float", JointState, "json", b'{"stamp_ns": 1, "position": [1e400, 0]}',
     2),
    ("j_state_wrong_length", JointState, "json", b'{"stamp_ns": 1, "position": [1, 2, 3]}', 2),
    ("j_state_zero_stamp", JointState, "json", b'{"stamp_ns": 0, "position": [1, 2]}', 2),
    ("j_state_bad_utf8", JointState, "json", b"\xff\xfe", None),
    ("j_state_bad_utf8_in_string", JointState, "json",
     b'{"stamp_ns": 1, "position": [1], "\xc3": 1}', None),
    ("j_state_deep_nesting", JointState, "json", b"[" * 50_000, None),
    ("j_state_257_brackets", JointState, "json",
     b'{"stamp_ns": 1, "position": [1], "x": "' + b"[" * 256 + b'"}', None),
    ("j_state_256_brackets", JointState, "json",
     b'{"stamp_ns": 1, "position": [1], "x": "' + b"[" * 254 + b'"}', None),
    ("j_state_oversized", JointState, "json", _BIG, None),
    # ---- JSON, Target
    ("j_target_ok", Target, "json", b'{"stamp_ns": 9, "twist": [0.1, 0, 0, 0, 0, 0]}',
     TARGET_FIELDS),
    ("j_target_ok_two", Target, "json",
     b'{"position": [0.4, 0.1, 0.5], "stamp_ns": 42, "quaternion": [1, 0, 0, 0]}',
     TARGET_FIELDS),
    ("j_target_no_field", Target, "json", b'{"stamp_ns": 9}', TARGET_FIELDS),
    ("j_target_missing_stamp", Target, "json", b'{"twist": [0, 0, 0, 0, 0, 0]}', None),
    ("j_target_bad_stamp", Target, "json", b'{"stamp_ns": null, "twist": [0]}', None),
    ("j_target_scalar_field", Target, "json", b'{"stamp_ns": 9, "twist": 0.5}', None),
    ("j_target_object_field", Target, "json", b'{"stamp_ns": 9, "twist": {"a": 1}}', None),
    ("j_target_string_value", Target, "json", b'{"stamp_ns": 9, "twist": ["0"]}', None),
    ("j_target_huge_int", Target, "json", b'{"stamp_ns": 9, "twist": [1' + b"0" * 400 + b"]}",
     None),
    ("j_target_unknown_field", Target, "json", b'{"stamp_ns": 9, "force": [0, 0, 0]}',
     TARGET_FIELDS),
    ("j_target_wrong_length", Target, "json", b'{"stamp_ns": 9, "position": [0, 0]}',
     TARGET_FIELDS),
    ("j_target_nan", Target, "json", b'{"stamp_ns": 9, "position": [0, NaN, 0]}', TARGET_FIELDS),
    ("j_target_array", Target, "json", b"[]", None),
    ("j_target_fields_key", Target, "json",
     b'{"stamp_ns": 9, "fields": [1], "twist": [0, 0, 0, 0, 0, 0]}', TARGET_FIELDS),
    ("j_target_only_fields_key", Target, "json", b'{"stamp_ns": 9, "fields": {}}',
     TARGET_FIELDS),
    # ---- JSON, Command and Status
    ("j_command_ok", Command, "json",
     (b'{"seq": 1, "stamp_ns": 2, "qdot": [0.5], "status": "ok", "scales": [1.0], '
     b'"state_stamp_ns": 3}'), None),
    ("j_command_no_state_stamp", Command, "json",
     b'{"seq": 1, "stamp_ns": 2, "qdot": [0.5], "status": "ok", "scales": [1.0]}', None),
    ("j_command_no_scales", Command, "json",
     b'{"seq": 1, "stamp_ns": 2, "qdot": [0.5], "status": "ok", "state_stamp_ns": 3}', None),
    ("j_command_number_status", Command, "json",
     (b'{"seq": 1, "stamp_ns": 2, "qdot": [0.5], "status": 1, "scales": [], '
     b'"state_stamp_ns": 3}'), None),
    ("j_command_unknown_key", Command, "json",
     (b'{"seq": 1, "stamp_ns": 2, "qdot": [0.5], "status": "ok", "scales": [], '
     b'"state_stamp_ns": 3, "x": 0}'), None),
    ("j_status_ok", Status, "json",
     (b'{"seq": 3, "stamp_ns": 4, "status": "ok", "method": "hqp", "fallback": "", '
     b'"solve_time_s": 0.0001, "cycle_time_s": 2, "state_age_s": -1, "rate_hz": 999.5, '
     b'"scales": [1.0], "residuals": [0.0], "saturated": [0, 6], "timed_out_targets": ["ee"], '
     b'"counters": {"cycles": 17}, "detail": ""}'), None),
    ("j_status_no_detail", Status, "json",
     (b'{"seq": 3, "stamp_ns": 4, "status": "ok", "method": "hqp", "fallback": "", '
     b'"solve_time_s": 0.0001, "cycle_time_s": 2, "state_age_s": -1, "rate_hz": 999.5, '
     b'"scales": [1.0], "residuals": [0.0], "saturated": [0, 6], "timed_out_targets": ["ee"], '
     b'"counters": {"cycles": 17}}'), None),
    ("j_status_counters_list", Status, "json",
     (b'{"seq": 3, "stamp_ns": 4, "status": "ok", "method": "hqp", "fallback": "", '
     b'"solve_time_s": 0.0001, "cycle_time_s": 2, "state_age_s": -1, "rate_hz": 999.5, '
     b'"scales": [1.0], "residuals": [0.0], "saturated": [0, 6], "timed_out_targets": ["ee"], '
     b'"counters": [], "detail": ""}'), None),
    ("j_status_counter_float", Status, "json",
     (b'{"seq": 3, "stamp_ns": 4, "status": "ok", "method": "hqp", "fallback": "", '
     b'"solve_time_s": 0.0001, "cycle_time_s": 2, "state_age_s": -1, "rate_hz": 999.5, '
     b'"scales": [1.0], "residuals": [0.0], "saturated": [0, 6], "timed_out_targets": ["ee"], '
     b'"counters": {"cycles": 1.5}, "detail": ""}'), None),
    ("j_status_saturated_float", Status, "json",
     (b'{"seq": 3, "stamp_ns": 4, "status": "ok", "method": "hqp", "fallback": "", '
     b'"solve_time_s": 0.0001, "cycle_time_s": 2, "state_age_s": -1, "rate_hz": 999.5, '
     b'"scales": [1.0], "residuals": [0.0], "saturated": [0.0], "timed_out_targets": ["ee"], '
     b'"counters": {}, "detail": ""}'), None),
    ("j_status_timed_out_number", Status, "json",
     (b'{"seq": 3, "stamp_ns": 4, "status": "ok", "method": "hqp", "fallback": "", '
     b'"solve_time_s": 0.0001, "cycle_time_s": 2, "state_age_s": -1, "rate_hz": 999.5, '
     b'"scales": [1.0], "residuals": [0.0], "saturated": [], "timed_out_targets": [1], '
     b'"counters": {}, "detail": ""}'), None),
    ("j_status_bool_rate", Status, "json",
     (b'{"seq": 3, "stamp_ns": 4, "status": "ok", "method": "hqp", "fallback": "", '
     b'"solve_time_s": 0.0001, "cycle_time_s": 2, "state_age_s": -1, "rate_hz": false, '
     b'"scales": [1.0], "residuals": [0.0], "saturated": [], "timed_out_targets": [], '
     b'"counters": {}, "detail": ""}'), None),
]


def _encoded(msg, wire: str) -> str:
    return msg.encode(wire).hex()


def _decode_outcome(cls, wire, payload, fields) -> tuple[str, str]:
    """("ok", zenoh-ext hex of the decoded message) or (reason, detail)."""
    try:
        msg = cls.decode(payload, wire)
        if fields is not None:
            msg.validate(fields)
    except PayloadError as exc:
        return exc.reason, exc.detail
    return "ok", _encoded(msg, "zenoh-ext")


def _encode_failure(factory, wire) -> tuple[str, str]:
    try:
        factory().encode(wire)
    except (WireError, ValueError, AssertionError) as exc:
        return type(exc).__name__, str(exc)
    return "encoded", ""


def _checker_counts(wire: str) -> dict[str, int]:
    """The drop counters of an InputChecker fed every JointState and Target case of ``wire``
    (targets also on an unknown task)."""
    counters = Counters()
    check = InputChecker(2, {"hand": TARGET_FIELDS}, wire=wire, counters=counters)
    tag = "z_" if wire == "zenoh-ext" else "j_"
    for name, cls, case_wire, payload, _ in DECODE_CASES:
        if not name.startswith(tag):
            continue
        if cls is JointState:
            check.state(bytes(payload))
        elif cls is Target:
            check.target("hand", bytes(payload))
            check.target("elbow", bytes(payload))
    return counters.snapshot()


def _wrapped(text: str, indent: str) -> str:
    """``repr(text)`` cut into lines of at most 88 characters of text (implicit concatenation)."""
    if len(text) <= 80:
        return repr(text)
    return "(" + ("\n" + indent).join(repr(text[k:k + 80]) for k in range(0, len(text), 80)) + ")"


def regenerate() -> None:  # pragma: no cover - run by hand, once
    """Print the expected tables of this file from the code as it is."""
    ind = " " * 8
    print("ENCODED: dict[str, tuple[str, bytes]] = {")
    for name, factory in MESSAGES.items():
        json_bytes = factory().encode("json")
        json_lines = ("\n" + ind).join(repr(json_bytes[k:k + 80])
                                         for k in range(0, len(json_bytes), 80))
        if len(json_bytes) > 80:
            json_lines = f"({json_lines})"
        print(f"    {name!r}: (\n{ind}{_wrapped(_encoded(factory(), 'zenoh-ext'), ind)},\n"
              f"{ind}{json_lines}),")
    print("}")
    print("ENCODE_ERRORS: dict[str, tuple[str, str]] = {")
    for name, (factory, wire) in ENCODE_FAILURES.items():
        print(f"    {name!r}: {_encode_failure(factory, wire)!r},")
    print("}")
    print("DECODED: dict[str, tuple[str, str]] = {")
    for name, cls, wire, payload, fields in DECODE_CASES:
        reason, detail = _decode_outcome(cls, wire, payload, fields)
        if len(detail) > 60:
            print(f"    {name!r}: ({reason!r},\n{ind}{_wrapped(detail, ind)}),")
        else:
            print(f"    {name!r}: ({reason!r}, {detail!r}),")
    print("}")
    print("CHECKER_COUNTS: dict[str, dict[str, int]] = {")
    for wire in FMT:
        print(f"    {wire!r}: {{")
        for key, value in _checker_counts(wire).items():
            print(f"        {key!r}: {value},")
        print("    },")
    print("}")


# ---------------------------------------------------------------- expected (f89c3a0)
ENCODED: dict[str, tuple[str, bytes]] = {
    'state_7': (
        ('15cd853dfe9c9717079a9999999999b93f1f85eb51b81ee9bf00000000000000000c022b8716d902'
        'c00000000000000000894160e5d022f93f1f85eb51b81ee93f070000000000000000000000000000'
        'e03f00000000000000802be6708b6812000000000000000000000000000000000000000000000000'
        'd0bf'),
        (b'{"stamp_ns":1700000000123456789,"position":[0.1,-0.785,0.0,-2.356,0.0,1.571,0.78'
        b'5],"velocity":[0.0,0.5,-0.0,1e-310,0.0,0.0,-0.25]}')),
    'state_no_velocity': (
        '00002a36fe9c971702000000000000e03f000000000000f0bf00',
        b'{"stamp_ns":1700000000000000000,"position":[0.5,-1.0]}'),
    'state_long': (
        ('fbffffffffffffffc8010000000000001dc00000000000001bc000000000000019c0000000000000'
        '17c000000000000015c000000000000013c000000000000011c00000000000000ec0000000000000'
        '0ac000000000000006c000000000000002c0000000000000fcbf000000000000f4bf000000000000'
        'e8bf000000000000d0bf000000000000d03f000000000000e83f000000000000f43f000000000000'
        'fc3f000000000000024000000000000006400000000000000a400000000000000e40000000000000'
        '11400000000000001340000000000000154000000000000017400000000000001940000000000000'
        '1b400000000000001d400000000000001f4000000000008020400000000000802140000000000080'
        '22400000000000802340000000000080244000000000008025400000000000802640000000000080'
        '2740000000000080284000000000008029400000000000802a400000000000802b40000000000080'
        '2c400000000000802d400000000000802e400000000000802f4000000000004030400000000000c0'
        '304000000000004031400000000000c0314000000000004032400000000000c03240000000000040'
        '33400000000000c0334000000000004034400000000000c0344000000000004035400000000000c0'
        '354000000000004036400000000000c0364000000000004037400000000000c03740000000000040'
        '38400000000000c0384000000000004039400000000000c039400000000000403a400000000000c0'
        '3a400000000000403b400000000000c03b400000000000403c400000000000c03c40000000000040'
        '3d400000000000c03d400000000000403e400000000000c03e400000000000403f400000000000c0'
        '3f40000000000020404000000000006040400000000000a040400000000000e04040000000000020'
        '414000000000006041400000000000a041400000000000e041400000000000204240000000000060'
        '42400000000000a042400000000000e04240000000000020434000000000006043400000000000a0'
        '43400000000000e04340000000000020444000000000006044400000000000a044400000000000e0'
        '4440000000000020454000000000006045400000000000a045400000000000e04540000000000020'
        '464000000000006046400000000000a046400000000000e046400000000000204740000000000060'
        '47400000000000a047400000000000e04740000000000020484000000000006048400000000000a0'
        '48400000000000e04840000000000020494000000000006049400000000000a049400000000000e0'
        '49400000000000204a400000000000604a400000000000a04a400000000000e04a40000000000020'
        '4b400000000000604b400000000000a04b400000000000e04b400000000000204c40000000000060'
        '4c400000000000a04c400000000000e04c400000000000204d400000000000604d400000000000a0'
        '4d400000000000e04d400000000000204e400000000000604e400000000000a04e400000000000e0'
        '4e400000000000204f400000000000604f400000000000a04f400000000000e04f40000000000010'
        '504000000000003050400000000000505040000000000070504000000000009050400000000000b0'
        '50400000000000d050400000000000f0504000000000001051400000000000305140000000000050'
        '5140000000000070514000000000009051400000000000b051400000000000d051400000000000f0'
        '51400000000000105240000000000030524000000000005052400000000000705240000000000090'
        '52400000000000b052400000000000d052400000000000f052400000000000105340000000000030'
        '53400000000000505340000000000070534000000000009053400000000000b053400000000000d0'
        '53400000000000f05340000000000010544000000000003054400000000000505440000000000070'
        '544000000000009054400000000000b054400000000000d054400000000000f05440000000000010'
        '554000000000003055400000000000505540000000000070554000000000009055400000000000b0'
        '55400000000000d055400000000000f0554000000000001056400000000000305640000000000050'
        '5640000000000070564000000000009056400000000000b056400000000000d056400000000000f0'
        '56400000000000105740c80100000000001057400000000000f056400000000000d0564000000000'
        '00b05640000000000090564000000000007056400000000000505640000000000030564000000000'
        '001056400000000000f055400000000000d055400000000000b05540000000000090554000000000'
        '007055400000000000505540000000000030554000000000001055400000000000f0544000000000'
        '00d054400000000000b0544000000000009054400000000000705440000000000050544000000000'
        '0030544000000000001054400000000000f053400000000000d053400000000000b0534000000000'
        '00905340000000000070534000000000005053400000000000305340000000000010534000000000'
        '00f052400000000000d052400000000000b052400000000000905240000000000070524000000000'
        '00505240000000000030524000000000001052400000000000f051400000000000d0514000000000'
        '00b05140000000000090514000000000007051400000000000505140000000000030514000000000'
        '001051400000000000f050400000000000d050400000000000b05040000000000090504000000000'
        '007050400000000000505040000000000030504000000000001050400000000000e04f4000000000'
        '00a04f400000000000604f400000000000204f400000000000e04e400000000000a04e4000000000'
        '00604e400000000000204e400000000000e04d400000000000a04d400000000000604d4000000000'
        '00204d400000000000e04c400000000000a04c400000000000604c400000000000204c4000000000'
        '00e04b400000000000a04b400000000000604b400000000000204b400000000000e04a4000000000'
        '00a04a400000000000604a400000000000204a400000000000e049400000000000a0494000000000'
        '0060494000000000002049400000000000e048400000000000a04840000000000060484000000000'
        '002048400000000000e047400000000000a047400000000000604740000000000020474000000000'
        '00e046400000000000a04640000000000060464000000000002046400000000000e0454000000000'
        '00a04540000000000060454000000000002045400000000000e044400000000000a0444000000000'
        '0060444000000000002044400000000000e043400000000000a04340000000000060434000000000'
        '002043400000000000e042400000000000a042400000000000604240000000000020424000000000'
        '00e041400000000000a04140000000000060414000000000002041400000000000e0404000000000'
        '00a04040000000000060404000000000002040400000000000c03f400000000000403f4000000000'
        '00c03e400000000000403e400000000000c03d400000000000403d400000000000c03c4000000000'
        '00403c400000000000c03b400000000000403b400000000000c03a400000000000403a4000000000'
        '00c0394000000000004039400000000000c0384000000000004038400000000000c0374000000000'
        '004037400000000000c0364000000000004036400000000000c03540000000000040354000000000'
        '00c0344000000000004034400000000000c0334000000000004033400000000000c0324000000000'
        '004032400000000000c0314000000000004031400000000000c03040000000000040304000000000'
        '00802f400000000000802e400000000000802d400000000000802c400000000000802b4000000000'
        '00802a40000000000080294000000000008028400000000000802740000000000080264000000000'
        '00802540000000000080244000000000008023400000000000802240000000000080214000000000'
        '008020400000000000001f400000000000001d400000000000001b40000000000000194000000000'
        '000017400000000000001540000000000000134000000000000011400000000000000e4000000000'
        '00000a4000000000000006400000000000000240000000000000fc3f000000000000f43f00000000'
        '0000e83f000000000000d03f000000000000d0bf000000000000e8bf000000000000f4bf00000000'
        '0000fcbf00000000000002c000000000000006c00000000000000ac00000000000000ec000000000'
        '000011c000000000000013c000000000000015c000000000000017c000000000000019c000000000'
        '00001bc00000000000001dc0'),
        (b'{"stamp_ns":-5,"position":[-7.25,-6.75,-6.25,-5.75,-5.25,-4.75,-4.25,-3.75,-3.25'
        b',-2.75,-2.25,-1.75,-1.25,-0.75,-0.25,0.25,0.75,1.25,1.75,2.25,2.75,3.25,3.75,4.2'
        b'5,4.75,5.25,5.75,6.25,6.75,7.25,7.75,8.25,8.75,9.25,9.75,10.25,10.75,11.25,11.75'
        b',12.25,12.75,13.25,13.75,14.25,14.75,15.25,15.75,16.25,16.75,17.25,17.75,18.25,1'
        b'8.75,19.25,19.75,20.25,20.75,21.25,21.75,22.25,22.75,23.25,23.75,24.25,24.75,25.'
        b'25,25.75,26.25,26.75,27.25,27.75,28.25,28.75,29.25,29.75,30.25,30.75,31.25,31.75'
        b',32.25,32.75,33.25,33.75,34.25,34.75,35.25,35.75,36.25,36.75,37.25,37.75,38.25,3'
        b'8.75,39.25,39.75,40.25,40.75,41.25,41.75,42.25,42.75,43.25,43.75,44.25,44.75,45.'
        b'25,45.75,46.25,46.75,47.25,47.75,48.25,48.75,49.25,49.75,50.25,50.75,51.25,51.75'
        b',52.25,52.75,53.25,53.75,54.25,54.75,55.25,55.75,56.25,56.75,57.25,57.75,58.25,5'
        b'8.75,59.25,59.75,60.25,60.75,61.25,61.75,62.25,62.75,63.25,63.75,64.25,64.75,65.'
        b'25,65.75,66.25,66.75,67.25,67.75,68.25,68.75,69.25,69.75,70.25,70.75,71.25,71.75'
        b',72.25,72.75,73.25,73.75,74.25,74.75,75.25,75.75,76.25,76.75,77.25,77.75,78.25,7'
        b'8.75,79.25,79.75,80.25,80.75,81.25,81.75,82.25,82.75,83.25,83.75,84.25,84.75,85.'
        b'25,85.75,86.25,86.75,87.25,87.75,88.25,88.75,89.25,89.75,90.25,90.75,91.25,91.75'
        b',92.25],"velocity":[92.25,91.75,91.25,90.75,90.25,89.75,89.25,88.75,88.25,87.75,'
        b'87.25,86.75,86.25,85.75,85.25,84.75,84.25,83.75,83.25,82.75,82.25,81.75,81.25,80'
        b'.75,80.25,79.75,79.25,78.75,78.25,77.75,77.25,76.75,76.25,75.75,75.25,74.75,74.2'
        b'5,73.75,73.25,72.75,72.25,71.75,71.25,70.75,70.25,69.75,69.25,68.75,68.25,67.75,'
        b'67.25,66.75,66.25,65.75,65.25,64.75,64.25,63.75,63.25,62.75,62.25,61.75,61.25,60'
        b'.75,60.25,59.75,59.25,58.75,58.25,57.75,57.25,56.75,56.25,55.75,55.25,54.75,54.2'
        b'5,53.75,53.25,52.75,52.25,51.75,51.25,50.75,50.25,49.75,49.25,48.75,48.25,47.75,'
        b'47.25,46.75,46.25,45.75,45.25,44.75,44.25,43.75,43.25,42.75,42.25,41.75,41.25,40'
        b'.75,40.25,39.75,39.25,38.75,38.25,37.75,37.25,36.75,36.25,35.75,35.25,34.75,34.2'
        b'5,33.75,33.25,32.75,32.25,31.75,31.25,30.75,30.25,29.75,29.25,28.75,28.25,27.75,'
        b'27.25,26.75,26.25,25.75,25.25,24.75,24.25,23.75,23.25,22.75,22.25,21.75,21.25,20'
        b'.75,20.25,19.75,19.25,18.75,18.25,17.75,17.25,16.75,16.25,15.75,15.25,14.75,14.2'
        b'5,13.75,13.25,12.75,12.25,11.75,11.25,10.75,10.25,9.75,9.25,8.75,8.25,7.75,7.25,'
        b'6.75,6.25,5.75,5.25,4.75,4.25,3.75,3.25,2.75,2.25,1.75,1.25,0.75,0.25,-0.25,-0.7'
        b'5,-1.25,-1.75,-2.25,-2.75,-3.25,-3.75,-4.25,-4.75,-5.25,-5.75,-6.25,-6.75,-7.25]'
        b'}')),
    'state_extremes': (
        ('ffffffffffffff7f03ffffffffffffef7f0100000000000080000000000000008003000000000000'
        '000000000000000010009c7500883ce437fe'),
        (b'{"stamp_ns":9223372036854775807,"position":[1.7976931348623157e+308,-5e-324,-0.0'
        b'],"velocity":[0.0,2.2250738585072014e-308,-1e+300]}')),
    'state_empty': (
        '00000000000000000000',
        b'{"stamp_ns":0,"position":[]}'),
    'target_position': (
        ('2a000000000000000108706f736974696f6e039a9999999999d93f9a9999999999b93f0000000000'
        '00e03f'),
        b'{"stamp_ns":42,"position":[0.4,0.1,0.5]}'),
    'target_three': (
        ('01002a36fe9c971703057477697374069a9999999999b93f00000000000000009a9999999999c9bf'
        '00000000000000000000000000000000333333333333d33f08706f736974696f6e039a9999999999'
        'd93f9a9999999999b93f000000000000e03f0a7175617465726e696f6e0400000000000000000000'
        '0000000000000000000000000000000000000000f03f'),
        (b'{"stamp_ns":1700000000000000001,"twist":[0.1,0.0,-0.2,0.0,0.0,0.3],"position":[0'
        b'.4,0.1,0.5],"quaternion":[0.0,0.0,0.0,1.0]}')),
    'target_empty': (
        '000000000000008000',
        b'{"stamp_ns":-9223372036854775808}'),
    'target_unicode_long': (
        ('070000000000000003074772c3b6c39f65c8010000000000001dc00000000000001bc00000000000'
        '0019c000000000000017c000000000000015c000000000000013c000000000000011c00000000000'
        '000ec00000000000000ac000000000000006c000000000000002c0000000000000fcbf0000000000'
        '00f4bf000000000000e8bf000000000000d0bf000000000000d03f000000000000e83f0000000000'
        '00f43f000000000000fc3f000000000000024000000000000006400000000000000a400000000000'
        '000e4000000000000011400000000000001340000000000000154000000000000017400000000000'
        '0019400000000000001b400000000000001d400000000000001f4000000000008020400000000000'
        '80214000000000008022400000000000802340000000000080244000000000008025400000000000'
        '8026400000000000802740000000000080284000000000008029400000000000802a400000000000'
        '802b400000000000802c400000000000802d400000000000802e400000000000802f400000000000'
        '4030400000000000c0304000000000004031400000000000c0314000000000004032400000000000'
        'c0324000000000004033400000000000c0334000000000004034400000000000c034400000000000'
        '4035400000000000c0354000000000004036400000000000c0364000000000004037400000000000'
        'c0374000000000004038400000000000c0384000000000004039400000000000c039400000000000'
        '403a400000000000c03a400000000000403b400000000000c03b400000000000403c400000000000'
        'c03c400000000000403d400000000000c03d400000000000403e400000000000c03e400000000000'
        '403f400000000000c03f40000000000020404000000000006040400000000000a040400000000000'
        'e04040000000000020414000000000006041400000000000a041400000000000e041400000000000'
        '20424000000000006042400000000000a042400000000000e0424000000000002043400000000000'
        '6043400000000000a043400000000000e04340000000000020444000000000006044400000000000'
        'a044400000000000e04440000000000020454000000000006045400000000000a045400000000000'
        'e04540000000000020464000000000006046400000000000a046400000000000e046400000000000'
        '20474000000000006047400000000000a047400000000000e0474000000000002048400000000000'
        '6048400000000000a048400000000000e04840000000000020494000000000006049400000000000'
        'a049400000000000e049400000000000204a400000000000604a400000000000a04a400000000000'
        'e04a400000000000204b400000000000604b400000000000a04b400000000000e04b400000000000'
        '204c400000000000604c400000000000a04c400000000000e04c400000000000204d400000000000'
        '604d400000000000a04d400000000000e04d400000000000204e400000000000604e400000000000'
        'a04e400000000000e04e400000000000204f400000000000604f400000000000a04f400000000000'
        'e04f4000000000001050400000000000305040000000000050504000000000007050400000000000'
        '9050400000000000b050400000000000d050400000000000f0504000000000001051400000000000'
        '3051400000000000505140000000000070514000000000009051400000000000b051400000000000'
        'd051400000000000f051400000000000105240000000000030524000000000005052400000000000'
        '70524000000000009052400000000000b052400000000000d052400000000000f052400000000000'
        '10534000000000003053400000000000505340000000000070534000000000009053400000000000'
        'b053400000000000d053400000000000f05340000000000010544000000000003054400000000000'
        '505440000000000070544000000000009054400000000000b054400000000000d054400000000000'
        'f0544000000000001055400000000000305540000000000050554000000000007055400000000000'
        '9055400000000000b055400000000000d055400000000000f0554000000000001056400000000000'
        '3056400000000000505640000000000070564000000000009056400000000000b056400000000000'
        'd056400000000000f056400000000000105740000082017878787878787878787878787878787878'
        '78787878787878787878787878787878787878787878787878787878787878787878787878787878'
        '78787878787878787878787878787878787878787878787878787878787878787878787878787878'
        '78787878787878787878787878787878787878787878787878787878787878787801000000000000'
        'f03f'),
        (b'{"stamp_ns":7,"Gr\\u00f6\\u00dfe":[-7.25,-6.75,-6.25,-5.75,-5.25,-4.75,-4.25,-3.75'
        b',-3.25,-2.75,-2.25,-1.75,-1.25,-0.75,-0.25,0.25,0.75,1.25,1.75,2.25,2.75,3.25,3.'
        b'75,4.25,4.75,5.25,5.75,6.25,6.75,7.25,7.75,8.25,8.75,9.25,9.75,10.25,10.75,11.25'
        b',11.75,12.25,12.75,13.25,13.75,14.25,14.75,15.25,15.75,16.25,16.75,17.25,17.75,1'
        b'8.25,18.75,19.25,19.75,20.25,20.75,21.25,21.75,22.25,22.75,23.25,23.75,24.25,24.'
        b'75,25.25,25.75,26.25,26.75,27.25,27.75,28.25,28.75,29.25,29.75,30.25,30.75,31.25'
        b',31.75,32.25,32.75,33.25,33.75,34.25,34.75,35.25,35.75,36.25,36.75,37.25,37.75,3'
        b'8.25,38.75,39.25,39.75,40.25,40.75,41.25,41.75,42.25,42.75,43.25,43.75,44.25,44.'
        b'75,45.25,45.75,46.25,46.75,47.25,47.75,48.25,48.75,49.25,49.75,50.25,50.75,51.25'
        b',51.75,52.25,52.75,53.25,53.75,54.25,54.75,55.25,55.75,56.25,56.75,57.25,57.75,5'
        b'8.25,58.75,59.25,59.75,60.25,60.75,61.25,61.75,62.25,62.75,63.25,63.75,64.25,64.'
        b'75,65.25,65.75,66.25,66.75,67.25,67.75,68.25,68.75,69.25,69.75,70.25,70.75,71.25'
        b',71.75,72.25,72.75,73.25,73.75,74.25,74.75,75.25,75.75,76.25,76.75,77.25,77.75,7'
        b'8.25,78.75,79.25,79.75,80.25,80.75,81.25,81.75,82.25,82.75,83.25,83.75,84.25,84.'
        b'75,85.25,85.75,86.25,86.75,87.25,87.75,88.25,88.75,89.25,89.75,90.25,90.75,91.25'
        b',91.75,92.25],"":[],"xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx'
        b'xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx":[1.0]}')),
    'command_ok': (
        ('070000000000000078e02b36fe9c971703000000000000d03f000000000000f0bf00000000000000'
        '00026f6b02000000000000f03f000000000000e03f00002a36fe9c9717'),
        (b'{"seq":7,"stamp_ns":1700000000000123000,"qdot":[0.25,-1.0,0.0],"status":"ok","sc'
        b'ales":[1.0,0.5],"state_stamp_ns":1700000000000000000}')),
    'command_stale': (
        ('00000000000000007b00000000000000070000000000000000000000000000000000000000000000'
        '0000000000000000000000000000000000000000000000000000000000000000000b7374616c655f'
        '7374617465000000000000000000'),
        (b'{"seq":0,"stamp_ns":123,"qdot":[0.0,0.0,0.0,0.0,0.0,0.0,0.0],"status":"stale_sta'
        b'te","scales":[],"state_stamp_ns":0}')),
    'command_long': (
        ('0000000000000040ffffffffffffffffc8010000000000001dc00000000000001bc0000000000000'
        '19c000000000000017c000000000000015c000000000000013c000000000000011c0000000000000'
        '0ec00000000000000ac000000000000006c000000000000002c0000000000000fcbf000000000000'
        'f4bf000000000000e8bf000000000000d0bf000000000000d03f000000000000e83f000000000000'
        'f43f000000000000fc3f000000000000024000000000000006400000000000000a40000000000000'
        '0e400000000000001140000000000000134000000000000015400000000000001740000000000000'
        '19400000000000001b400000000000001d400000000000001f400000000000802040000000000080'
        '21400000000000802240000000000080234000000000008024400000000000802540000000000080'
        '26400000000000802740000000000080284000000000008029400000000000802a40000000000080'
        '2b400000000000802c400000000000802d400000000000802e400000000000802f40000000000040'
        '30400000000000c0304000000000004031400000000000c0314000000000004032400000000000c0'
        '324000000000004033400000000000c0334000000000004034400000000000c03440000000000040'
        '35400000000000c0354000000000004036400000000000c0364000000000004037400000000000c0'
        '374000000000004038400000000000c0384000000000004039400000000000c03940000000000040'
        '3a400000000000c03a400000000000403b400000000000c03b400000000000403c400000000000c0'
        '3c400000000000403d400000000000c03d400000000000403e400000000000c03e40000000000040'
        '3f400000000000c03f40000000000020404000000000006040400000000000a040400000000000e0'
        '4040000000000020414000000000006041400000000000a041400000000000e04140000000000020'
        '424000000000006042400000000000a042400000000000e042400000000000204340000000000060'
        '43400000000000a043400000000000e04340000000000020444000000000006044400000000000a0'
        '44400000000000e04440000000000020454000000000006045400000000000a045400000000000e0'
        '4540000000000020464000000000006046400000000000a046400000000000e04640000000000020'
        '474000000000006047400000000000a047400000000000e047400000000000204840000000000060'
        '48400000000000a048400000000000e04840000000000020494000000000006049400000000000a0'
        '49400000000000e049400000000000204a400000000000604a400000000000a04a400000000000e0'
        '4a400000000000204b400000000000604b400000000000a04b400000000000e04b40000000000020'
        '4c400000000000604c400000000000a04c400000000000e04c400000000000204d40000000000060'
        '4d400000000000a04d400000000000e04d400000000000204e400000000000604e400000000000a0'
        '4e400000000000e04e400000000000204f400000000000604f400000000000a04f400000000000e0'
        '4f400000000000105040000000000030504000000000005050400000000000705040000000000090'
        '50400000000000b050400000000000d050400000000000f050400000000000105140000000000030'
        '51400000000000505140000000000070514000000000009051400000000000b051400000000000d0'
        '51400000000000f05140000000000010524000000000003052400000000000505240000000000070'
        '524000000000009052400000000000b052400000000000d052400000000000f05240000000000010'
        '534000000000003053400000000000505340000000000070534000000000009053400000000000b0'
        '53400000000000d053400000000000f0534000000000001054400000000000305440000000000050'
        '5440000000000070544000000000009054400000000000b054400000000000d054400000000000f0'
        '54400000000000105540000000000030554000000000005055400000000000705540000000000090'
        '55400000000000b055400000000000d055400000000000f055400000000000105640000000000030'
        '56400000000000505640000000000070564000000000009056400000000000b056400000000000d0'
        '56400000000000f0564000000000001057408c01c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9'
        'c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9'
        'c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9'
        'c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9c3a9'
        '030000000000001dc00000000000001bc000000000000019c00000000000000000'),
        (b'{"seq":4611686018427387904,"stamp_ns":-1,"qdot":[-7.25,-6.75,-6.25,-5.75,-5.25,-'
        b'4.75,-4.25,-3.75,-3.25,-2.75,-2.25,-1.75,-1.25,-0.75,-0.25,0.25,0.75,1.25,1.75,2'
        b'.25,2.75,3.25,3.75,4.25,4.75,5.25,5.75,6.25,6.75,7.25,7.75,8.25,8.75,9.25,9.75,1'
        b'0.25,10.75,11.25,11.75,12.25,12.75,13.25,13.75,14.25,14.75,15.25,15.75,16.25,16.'
        b'75,17.25,17.75,18.25,18.75,19.25,19.75,20.25,20.75,21.25,21.75,22.25,22.75,23.25'
        b',23.75,24.25,24.75,25.25,25.75,26.25,26.75,27.25,27.75,28.25,28.75,29.25,29.75,3'
        b'0.25,30.75,31.25,31.75,32.25,32.75,33.25,33.75,34.25,34.75,35.25,35.75,36.25,36.'
        b'75,37.25,37.75,38.25,38.75,39.25,39.75,40.25,40.75,41.25,41.75,42.25,42.75,43.25'
        b',43.75,44.25,44.75,45.25,45.75,46.25,46.75,47.25,47.75,48.25,48.75,49.25,49.75,5'
        b'0.25,50.75,51.25,51.75,52.25,52.75,53.25,53.75,54.25,54.75,55.25,55.75,56.25,56.'
        b'75,57.25,57.75,58.25,58.75,59.25,59.75,60.25,60.75,61.25,61.75,62.25,62.75,63.25'
        b',63.75,64.25,64.75,65.25,65.75,66.25,66.75,67.25,67.75,68.25,68.75,69.25,69.75,7'
        b'0.25,70.75,71.25,71.75,72.25,72.75,73.25,73.75,74.25,74.75,75.25,75.75,76.25,76.'
        b'75,77.25,77.75,78.25,78.75,79.25,79.75,80.25,80.75,81.25,81.75,82.25,82.75,83.25'
        b',83.75,84.25,84.75,85.25,85.75,86.25,86.75,87.25,87.75,88.25,88.75,89.25,89.75,9'
        b'0.25,90.75,91.25,91.75,92.25],"status":"\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00'
        b'e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9'
        b'\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u'
        b'00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00'
        b'e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9'
        b'\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9\\u00e9","scales":[-7.25,-6'
        b'.75,-6.25],"state_stamp_ns":0}')),
    'status_full': (
        ('03000000000000000400000000000000026f6b03687170002d431cebe2361a3f2d431cebe2362a3f'
        'fa7e6abc7493683f00000000003c8f4002000000000000f03f000000000000d03f02000000000000'
        '000095d626e80b2e113e0200000000000000000600000000000000020265650468616e6407066379'
        '636c65730c0000000000000008636f6d6d616e64730c000000000000000e73746174655f72656365'
        '6976656400000000000100000e7461726765745f64726f7070656400000000000000000f64656164'
        '6c696e655f6d6973736573ffffffffffffffff0f73746174655f6d616c666f726d6564ffffffffff'
        'ffff7f077ac3a4686c657200000000000000803f6871703a20696e6665617369626c65207c207461'
        '726765742072656a65637465643a207461736b202768616e6427206669656c642027706f73697469'
        '6f6e27'),
        (b'{"seq":3,"stamp_ns":4,"status":"ok","method":"hqp","fallback":"","solve_time_s":'
        b'0.0001,"cycle_time_s":0.0002,"state_age_s":0.003,"rate_hz":999.5,"scales":[1.0,0'
        b'.25],"residuals":[0.0,1e-09],"saturated":[0,6],"timed_out_targets":["ee","hand"]'
        b',"counters":{"cycles":12,"commands":12,"state_received":1099511627776,"target_dr'
        b'opped":0,"deadline_misses":-1,"state_malformed":9223372036854775807,"z\\u00e4hler'
        b'":-9223372036854775808},"detail":"hqp: infeasible | target rejected: task \'hand\''
        b' field \'position\'"}')),
    'status_empty': (
        ('00000000000000000000000000000000000000000000000000000000000000000000800000000000'
        '00f0bf0000000000000000000000000000'),
        (b'{"seq":0,"stamp_ns":0,"status":"","method":"","fallback":"","solve_time_s":0.0,"'
        b'cycle_time_s":-0.0,"state_age_s":-1.0,"rate_hz":0.0,"scales":[],"residuals":[],"'
        b'saturated":[],"timed_out_targets":[],"counters":{},"detail":""}')),
    'status_long': (
        ('ffffffffffffff7f0000000000000080067363616c656403736e73047a65726f691d554d1075ef3e'
        '46d26ef4311f203f00000000000029400000000000408f40c8010000000000001dc0000000000000'
        '1bc000000000000019c000000000000017c000000000000015c000000000000013c0000000000000'
        '11c00000000000000ec00000000000000ac000000000000006c000000000000002c0000000000000'
        'fcbf000000000000f4bf000000000000e8bf000000000000d0bf000000000000d03f000000000000'
        'e83f000000000000f43f000000000000fc3f00000000000002400000000000000640000000000000'
        '0a400000000000000e40000000000000114000000000000013400000000000001540000000000000'
        '174000000000000019400000000000001b400000000000001d400000000000001f40000000000080'
        '20400000000000802140000000000080224000000000008023400000000000802440000000000080'
        '25400000000000802640000000000080274000000000008028400000000000802940000000000080'
        '2a400000000000802b400000000000802c400000000000802d400000000000802e40000000000080'
        '2f4000000000004030400000000000c0304000000000004031400000000000c03140000000000040'
        '32400000000000c0324000000000004033400000000000c0334000000000004034400000000000c0'
        '344000000000004035400000000000c0354000000000004036400000000000c03640000000000040'
        '37400000000000c0374000000000004038400000000000c0384000000000004039400000000000c0'
        '39400000000000403a400000000000c03a400000000000403b400000000000c03b40000000000040'
        '3c400000000000c03c400000000000403d400000000000c03d400000000000403e400000000000c0'
        '3e400000000000403f400000000000c03f40000000000020404000000000006040400000000000a0'
        '40400000000000e04040000000000020414000000000006041400000000000a041400000000000e0'
        '4140000000000020424000000000006042400000000000a042400000000000e04240000000000020'
        '434000000000006043400000000000a043400000000000e043400000000000204440000000000060'
        '44400000000000a044400000000000e04440000000000020454000000000006045400000000000a0'
        '45400000000000e04540000000000020464000000000006046400000000000a046400000000000e0'
        '4640000000000020474000000000006047400000000000a047400000000000e04740000000000020'
        '484000000000006048400000000000a048400000000000e048400000000000204940000000000060'
        '49400000000000a049400000000000e049400000000000204a400000000000604a400000000000a0'
        '4a400000000000e04a400000000000204b400000000000604b400000000000a04b400000000000e0'
        '4b400000000000204c400000000000604c400000000000a04c400000000000e04c40000000000020'
        '4d400000000000604d400000000000a04d400000000000e04d400000000000204e40000000000060'
        '4e400000000000a04e400000000000e04e400000000000204f400000000000604f400000000000a0'
        '4f400000000000e04f40000000000010504000000000003050400000000000505040000000000070'
        '504000000000009050400000000000b050400000000000d050400000000000f05040000000000010'
        '514000000000003051400000000000505140000000000070514000000000009051400000000000b0'
        '51400000000000d051400000000000f0514000000000001052400000000000305240000000000050'
        '5240000000000070524000000000009052400000000000b052400000000000d052400000000000f0'
        '52400000000000105340000000000030534000000000005053400000000000705340000000000090'
        '53400000000000b053400000000000d053400000000000f053400000000000105440000000000030'
        '54400000000000505440000000000070544000000000009054400000000000b054400000000000d0'
        '54400000000000f05440000000000010554000000000003055400000000000505540000000000070'
        '554000000000009055400000000000b055400000000000d055400000000000f05540000000000010'
        '564000000000003056400000000000505640000000000070564000000000009056400000000000b0'
        '56400000000000d056400000000000f056400000000000105740c801000000000010574000000000'
        '00f056400000000000d056400000000000b056400000000000905640000000000070564000000000'
        '00505640000000000030564000000000001056400000000000f055400000000000d0554000000000'
        '00b05540000000000090554000000000007055400000000000505540000000000030554000000000'
        '001055400000000000f054400000000000d054400000000000b05440000000000090544000000000'
        '007054400000000000505440000000000030544000000000001054400000000000f0534000000000'
        '00d053400000000000b0534000000000009053400000000000705340000000000050534000000000'
        '0030534000000000001053400000000000f052400000000000d052400000000000b0524000000000'
        '00905240000000000070524000000000005052400000000000305240000000000010524000000000'
        '00f051400000000000d051400000000000b051400000000000905140000000000070514000000000'
        '00505140000000000030514000000000001051400000000000f050400000000000d0504000000000'
        '00b05040000000000090504000000000007050400000000000505040000000000030504000000000'
        '001050400000000000e04f400000000000a04f400000000000604f400000000000204f4000000000'
        '00e04e400000000000a04e400000000000604e400000000000204e400000000000e04d4000000000'
        '00a04d400000000000604d400000000000204d400000000000e04c400000000000a04c4000000000'
        '00604c400000000000204c400000000000e04b400000000000a04b400000000000604b4000000000'
        '00204b400000000000e04a400000000000a04a400000000000604a400000000000204a4000000000'
        '00e049400000000000a04940000000000060494000000000002049400000000000e0484000000000'
        '00a04840000000000060484000000000002048400000000000e047400000000000a0474000000000'
        '0060474000000000002047400000000000e046400000000000a04640000000000060464000000000'
        '002046400000000000e045400000000000a045400000000000604540000000000020454000000000'
        '00e044400000000000a04440000000000060444000000000002044400000000000e0434000000000'
        '00a04340000000000060434000000000002043400000000000e042400000000000a0424000000000'
        '0060424000000000002042400000000000e041400000000000a04140000000000060414000000000'
        '002041400000000000e040400000000000a040400000000000604040000000000020404000000000'
        '00c03f400000000000403f400000000000c03e400000000000403e400000000000c03d4000000000'
        '00403d400000000000c03c400000000000403c400000000000c03b400000000000403b4000000000'
        '00c03a400000000000403a400000000000c0394000000000004039400000000000c0384000000000'
        '004038400000000000c0374000000000004037400000000000c03640000000000040364000000000'
        '00c0354000000000004035400000000000c0344000000000004034400000000000c0334000000000'
        '004033400000000000c0324000000000004032400000000000c03140000000000040314000000000'
        '00c0304000000000004030400000000000802f400000000000802e400000000000802d4000000000'
        '00802c400000000000802b400000000000802a400000000000802940000000000080284000000000'
        '00802740000000000080264000000000008025400000000000802440000000000080234000000000'
        '00802240000000000080214000000000008020400000000000001f400000000000001d4000000000'
        '00001b40000000000000194000000000000017400000000000001540000000000000134000000000'
        '000011400000000000000e400000000000000a400000000000000640000000000000024000000000'
        '0000fc3f000000000000f43f000000000000e83f000000000000d03f000000000000d0bf00000000'
        '0000e8bf000000000000f4bf000000000000fcbf00000000000002c000000000000006c000000000'
        '00000ac00000000000000ec000000000000011c000000000000013c000000000000015c000000000'
        '000017c000000000000019c00000000000001bc00000000000001dc0960100000000000000000100'
        '00000000000002000000000000000300000000000000040000000000000005000000000000000600'
        '0000000000000700000000000000080000000000000009000000000000000a000000000000000b00'
        '0000000000000c000000000000000d000000000000000e000000000000000f000000000000001000'
        '00000000000011000000000000001200000000000000130000000000000014000000000000001500'
        '00000000000016000000000000001700000000000000180000000000000019000000000000001a00'
        '0000000000001b000000000000001c000000000000001d000000000000001e000000000000001f00'
        '00000000000020000000000000002100000000000000220000000000000023000000000000002400'
        '00000000000025000000000000002600000000000000270000000000000028000000000000002900'
        '0000000000002a000000000000002b000000000000002c000000000000002d000000000000002e00'
        '0000000000002f000000000000003000000000000000310000000000000032000000000000003300'
        '00000000000034000000000000003500000000000000360000000000000037000000000000003800'
        '00000000000039000000000000003a000000000000003b000000000000003c000000000000003d00'
        '0000000000003e000000000000003f00000000000000400000000000000041000000000000004200'
        '00000000000043000000000000004400000000000000450000000000000046000000000000004700'
        '000000000000480000000000000049000000000000004a000000000000004b000000000000004c00'
        '0000000000004d000000000000004e000000000000004f0000000000000050000000000000005100'
        '00000000000052000000000000005300000000000000540000000000000055000000000000005600'
        '0000000000005700000000000000580000000000000059000000000000005a000000000000005b00'
        '0000000000005c000000000000005d000000000000005e000000000000005f000000000000006000'
        '00000000000061000000000000006200000000000000630000000000000064000000000000006500'
        '00000000000066000000000000006700000000000000680000000000000069000000000000006a00'
        '0000000000006b000000000000006c000000000000006d000000000000006e000000000000006f00'
        '00000000000070000000000000007100000000000000720000000000000073000000000000007400'
        '00000000000075000000000000007600000000000000770000000000000078000000000000007900'
        '0000000000007a000000000000007b000000000000007c000000000000007d000000000000007e00'
        '0000000000007f000000000000008000000000000000810000000000000082000000000000008300'
        '00000000000084000000000000008500000000000000860000000000000087000000000000008800'
        '00000000000089000000000000008a000000000000008b000000000000008c000000000000008d00'
        '0000000000008e000000000000008f00000000000000900000000000000091000000000000009200'
        '0000000000009300000000000000940000000000000095000000000000008201057461736b300574'
        '61736b31057461736b32057461736b33057461736b34057461736b35057461736b36057461736b37'
        '057461736b38057461736b39067461736b3130067461736b3131067461736b3132067461736b3133'
        '067461736b3134067461736b3135067461736b3136067461736b3137067461736b3138067461736b'
        '3139067461736b3230067461736b3231067461736b3232067461736b3233067461736b3234067461'
        '736b3235067461736b3236067461736b3237067461736b3238067461736b3239067461736b333006'
        '7461736b3331067461736b3332067461736b3333067461736b3334067461736b3335067461736b33'
        '36067461736b3337067461736b3338067461736b3339067461736b3430067461736b343106746173'
        '6b3432067461736b3433067461736b3434067461736b3435067461736b3436067461736b34370674'
        '61736b3438067461736b3439067461736b3530067461736b3531067461736b3532067461736b3533'
        '067461736b3534067461736b3535067461736b3536067461736b3537067461736b3538067461736b'
        '3539067461736b3630067461736b3631067461736b3632067461736b3633067461736b3634067461'
        '736b3635067461736b3636067461736b3637067461736b3638067461736b3639067461736b373006'
        '7461736b3731067461736b3732067461736b3733067461736b3734067461736b3735067461736b37'
        '36067461736b3737067461736b3738067461736b3739067461736b3830067461736b383106746173'
        '6b3832067461736b3833067461736b3834067461736b3835067461736b3836067461736b38370674'
        '61736b3838067461736b3839067461736b3930067461736b3931067461736b3932067461736b3933'
        '067461736b3934067461736b3935067461736b3936067461736b3937067461736b3938067461736b'
        '3939077461736b313030077461736b313031077461736b313032077461736b313033077461736b31'
        '3034077461736b313035077461736b313036077461736b313037077461736b313038077461736b31'
        '3039077461736b313130077461736b313131077461736b313132077461736b313133077461736b31'
        '3134077461736b313135077461736b313136077461736b313137077461736b313138077461736b31'
        '3139077461736b313230077461736b313231077461736b313232077461736b313233077461736b31'
        '3234077461736b313235077461736b313236077461736b313237077461736b313238077461736b31'
        '32398c0109636f756e7465725f30000000000000000009636f756e7465725f31e803000000000000'
        '09636f756e7465725f32d00700000000000009636f756e7465725f33b80b00000000000009636f75'
        '6e7465725f34a00f00000000000009636f756e7465725f35881300000000000009636f756e746572'
        '5f36701700000000000009636f756e7465725f37581b00000000000009636f756e7465725f38401f'
        '00000000000009636f756e7465725f3928230000000000000a636f756e7465725f31301027000000'
        '0000000a636f756e7465725f3131f82a0000000000000a636f756e7465725f3132e02e0000000000'
        '000a636f756e7465725f3133c8320000000000000a636f756e7465725f3134b0360000000000000a'
        '636f756e7465725f3135983a0000000000000a636f756e7465725f3136803e0000000000000a636f'
        '756e7465725f313768420000000000000a636f756e7465725f313850460000000000000a636f756e'
        '7465725f3139384a0000000000000a636f756e7465725f3230204e0000000000000a636f756e7465'
        '725f323108520000000000000a636f756e7465725f3232f0550000000000000a636f756e7465725f'
        '3233d8590000000000000a636f756e7465725f3234c05d0000000000000a636f756e7465725f3235'
        'a8610000000000000a636f756e7465725f323690650000000000000a636f756e7465725f32377869'
        '0000000000000a636f756e7465725f3238606d0000000000000a636f756e7465725f323948710000'
        '000000000a636f756e7465725f333030750000000000000a636f756e7465725f3331187900000000'
        '00000a636f756e7465725f3332007d0000000000000a636f756e7465725f3333e880000000000000'
        '0a636f756e7465725f3334d0840000000000000a636f756e7465725f3335b8880000000000000a63'
        '6f756e7465725f3336a08c0000000000000a636f756e7465725f333788900000000000000a636f75'
        '6e7465725f333870940000000000000a636f756e7465725f333958980000000000000a636f756e74'
        '65725f3430409c0000000000000a636f756e7465725f343128a00000000000000a636f756e746572'
        '5f343210a40000000000000a636f756e7465725f3433f8a70000000000000a636f756e7465725f34'
        '34e0ab0000000000000a636f756e7465725f3435c8af0000000000000a636f756e7465725f3436b0'
        'b30000000000000a636f756e7465725f343798b70000000000000a636f756e7465725f343880bb00'
        '00000000000a636f756e7465725f343968bf0000000000000a636f756e7465725f353050c3000000'
        '0000000a636f756e7465725f353138c70000000000000a636f756e7465725f353220cb0000000000'
        '000a636f756e7465725f353308cf0000000000000a636f756e7465725f3534f0d20000000000000a'
        '636f756e7465725f3535d8d60000000000000a636f756e7465725f3536c0da0000000000000a636f'
        '756e7465725f3537a8de0000000000000a636f756e7465725f353890e20000000000000a636f756e'
        '7465725f353978e60000000000000a636f756e7465725f363060ea0000000000000a636f756e7465'
        '725f363148ee0000000000000a636f756e7465725f363230f20000000000000a636f756e7465725f'
        '363318f60000000000000a636f756e7465725f363400fa0000000000000a636f756e7465725f3635'
        'e8fd0000000000000a636f756e7465725f3636d0010100000000000a636f756e7465725f3637b805'
        '0100000000000a636f756e7465725f3638a0090100000000000a636f756e7465725f3639880d0100'
        '000000000a636f756e7465725f373070110100000000000a636f756e7465725f3731581501000000'
        '00000a636f756e7465725f373240190100000000000a636f756e7465725f3733281d010000000000'
        '0a636f756e7465725f373410210100000000000a636f756e7465725f3735f8240100000000000a63'
        '6f756e7465725f3736e0280100000000000a636f756e7465725f3737c82c0100000000000a636f75'
        '6e7465725f3738b0300100000000000a636f756e7465725f373998340100000000000a636f756e74'
        '65725f383080380100000000000a636f756e7465725f3831683c0100000000000a636f756e746572'
        '5f383250400100000000000a636f756e7465725f383338440100000000000a636f756e7465725f38'
        '3420480100000000000a636f756e7465725f3835084c0100000000000a636f756e7465725f3836f0'
        '4f0100000000000a636f756e7465725f3837d8530100000000000a636f756e7465725f3838c05701'
        '00000000000a636f756e7465725f3839a85b0100000000000a636f756e7465725f3930905f010000'
        '0000000a636f756e7465725f393178630100000000000a636f756e7465725f393260670100000000'
        '000a636f756e7465725f3933486b0100000000000a636f756e7465725f3934306f0100000000000a'
        '636f756e7465725f393518730100000000000a636f756e7465725f393600770100000000000a636f'
        '756e7465725f3937e87a0100000000000a636f756e7465725f3938d07e0100000000000a636f756e'
        '7465725f3939b8820100000000000b636f756e7465725f313030a0860100000000000b636f756e74'
        '65725f313031888a0100000000000b636f756e7465725f313032708e0100000000000b636f756e74'
        '65725f31303358920100000000000b636f756e7465725f31303440960100000000000b636f756e74'
        '65725f313035289a0100000000000b636f756e7465725f313036109e0100000000000b636f756e74'
        '65725f313037f8a10100000000000b636f756e7465725f313038e0a50100000000000b636f756e74'
        '65725f313039c8a90100000000000b636f756e7465725f313130b0ad0100000000000b636f756e74'
        '65725f31313198b10100000000000b636f756e7465725f31313280b50100000000000b636f756e74'
        '65725f31313368b90100000000000b636f756e7465725f31313450bd0100000000000b636f756e74'
        '65725f31313538c10100000000000b636f756e7465725f31313620c50100000000000b636f756e74'
        '65725f31313708c90100000000000b636f756e7465725f313138f0cc0100000000000b636f756e74'
        '65725f313139d8d00100000000000b636f756e7465725f313230c0d40100000000000b636f756e74'
        '65725f313231a8d80100000000000b636f756e7465725f31323290dc0100000000000b636f756e74'
        '65725f31323378e00100000000000b636f756e7465725f31323460e40100000000000b636f756e74'
        '65725f31323548e80100000000000b636f756e7465725f31323630ec0100000000000b636f756e74'
        '65725f31323718f00100000000000b636f756e7465725f31323800f40100000000000b636f756e74'
        '65725f313239e8f70100000000000b636f756e7465725f313330d0fb0100000000000b636f756e74'
        '65725f313331b8ff0100000000000b636f756e7465725f313332a0030200000000000b636f756e74'
        '65725f31333388070200000000000b636f756e7465725f313334700b0200000000000b636f756e74'
        '65725f313335580f0200000000000b636f756e7465725f31333640130200000000000b636f756e74'
        '65725f31333728170200000000000b636f756e7465725f313338101b0200000000000b636f756e74'
        '65725f313339f81e020000000000ac02646464646464646464646464646464646464646464646464'
        '64646464646464646464646464646464646464646464646464646464646464646464646464646464'
        '64646464646464646464646464646464646464646464646464646464646464646464646464646464'
        '64646464646464646464646464646464646464646464646464646464646464646464646464646464'
        '64646464646464646464646464646464646464646464646464646464646464646464646464646464'
        '64646464646464646464646464646464646464646464646464646464646464646464646464646464'
        '64646464646464646464646464646464646464646464646464646464646464646464646464646464'
        '646464646464646464646464646464646464646464646464646464646464646464646464'),
        (b'{"seq":9223372036854775807,"stamp_ns":-9223372036854775808,"status":"scaled","me'
        b'thod":"sns","fallback":"zero","solve_time_s":1.5e-05,"cycle_time_s":0.000123,"st'
        b'ate_age_s":12.5,"rate_hz":1000.0,"scales":[-7.25,-6.75,-6.25,-5.75,-5.25,-4.75,-'
        b'4.25,-3.75,-3.25,-2.75,-2.25,-1.75,-1.25,-0.75,-0.25,0.25,0.75,1.25,1.75,2.25,2.'
        b'75,3.25,3.75,4.25,4.75,5.25,5.75,6.25,6.75,7.25,7.75,8.25,8.75,9.25,9.75,10.25,1'
        b'0.75,11.25,11.75,12.25,12.75,13.25,13.75,14.25,14.75,15.25,15.75,16.25,16.75,17.'
        b'25,17.75,18.25,18.75,19.25,19.75,20.25,20.75,21.25,21.75,22.25,22.75,23.25,23.75'
        b',24.25,24.75,25.25,25.75,26.25,26.75,27.25,27.75,28.25,28.75,29.25,29.75,30.25,3'
        b'0.75,31.25,31.75,32.25,32.75,33.25,33.75,34.25,34.75,35.25,35.75,36.25,36.75,37.'
        b'25,37.75,38.25,38.75,39.25,39.75,40.25,40.75,41.25,41.75,42.25,42.75,43.25,43.75'
        b',44.25,44.75,45.25,45.75,46.25,46.75,47.25,47.75,48.25,48.75,49.25,49.75,50.25,5'
        b'0.75,51.25,51.75,52.25,52.75,53.25,53.75,54.25,54.75,55.25,55.75,56.25,56.75,57.'
        b'25,57.75,58.25,58.75,59.25,59.75,60.25,60.75,61.25,61.75,62.25,62.75,63.25,63.75'
        b',64.25,64.75,65.25,65.75,66.25,66.75,67.25,67.75,68.25,68.75,69.25,69.75,70.25,7'
        b'0.75,71.25,71.75,72.25,72.75,73.25,73.75,74.25,74.75,75.25,75.75,76.25,76.75,77.'
        b'25,77.75,78.25,78.75,79.25,79.75,80.25,80.75,81.25,81.75,82.25,82.75,83.25,83.75'
        b',84.25,84.75,85.25,85.75,86.25,86.75,87.25,87.75,88.25,88.75,89.25,89.75,90.25,9'
        b'0.75,91.25,91.75,92.25],"residuals":[92.25,91.75,91.25,90.75,90.25,89.75,89.25,8'
        b'8.75,88.25,87.75,87.25,86.75,86.25,85.75,85.25,84.75,84.25,83.75,83.25,82.75,82.'
        b'25,81.75,81.25,80.75,80.25,79.75,79.25,78.75,78.25,77.75,77.25,76.75,76.25,75.75'
        b',75.25,74.75,74.25,73.75,73.25,72.75,72.25,71.75,71.25,70.75,70.25,69.75,69.25,6'
        b'8.75,68.25,67.75,67.25,66.75,66.25,65.75,65.25,64.75,64.25,63.75,63.25,62.75,62.'
        b'25,61.75,61.25,60.75,60.25,59.75,59.25,58.75,58.25,57.75,57.25,56.75,56.25,55.75'
        b',55.25,54.75,54.25,53.75,53.25,52.75,52.25,51.75,51.25,50.75,50.25,49.75,49.25,4'
        b'8.75,48.25,47.75,47.25,46.75,46.25,45.75,45.25,44.75,44.25,43.75,43.25,42.75,42.'
        b'25,41.75,41.25,40.75,40.25,39.75,39.25,38.75,38.25,37.75,37.25,36.75,36.25,35.75'
        b',35.25,34.75,34.25,33.75,33.25,32.75,32.25,31.75,31.25,30.75,30.25,29.75,29.25,2'
        b'8.75,28.25,27.75,27.25,26.75,26.25,25.75,25.25,24.75,24.25,23.75,23.25,22.75,22.'
        b'25,21.75,21.25,20.75,20.25,19.75,19.25,18.75,18.25,17.75,17.25,16.75,16.25,15.75'
        b',15.25,14.75,14.25,13.75,13.25,12.75,12.25,11.75,11.25,10.75,10.25,9.75,9.25,8.7'
        b'5,8.25,7.75,7.25,6.75,6.25,5.75,5.25,4.75,4.25,3.75,3.25,2.75,2.25,1.75,1.25,0.7'
        b'5,0.25,-0.25,-0.75,-1.25,-1.75,-2.25,-2.75,-3.25,-3.75,-4.25,-4.75,-5.25,-5.75,-'
        b'6.25,-6.75,-7.25],"saturated":[0,1,2,3,4,5,6,7,8,9,10,11,12,13,14,15,16,17,18,19'
        b',20,21,22,23,24,25,26,27,28,29,30,31,32,33,34,35,36,37,38,39,40,41,42,43,44,45,4'
        b'6,47,48,49,50,51,52,53,54,55,56,57,58,59,60,61,62,63,64,65,66,67,68,69,70,71,72,'
        b'73,74,75,76,77,78,79,80,81,82,83,84,85,86,87,88,89,90,91,92,93,94,95,96,97,98,99'
        b',100,101,102,103,104,105,106,107,108,109,110,111,112,113,114,115,116,117,118,119'
        b',120,121,122,123,124,125,126,127,128,129,130,131,132,133,134,135,136,137,138,139'
        b',140,141,142,143,144,145,146,147,148,149],"timed_out_targets":["task0","task1","'
        b'task2","task3","task4","task5","task6","task7","task8","task9","task10","task11"'
        b',"task12","task13","task14","task15","task16","task17","task18","task19","task20'
        b'","task21","task22","task23","task24","task25","task26","task27","task28","task2'
        b'9","task30","task31","task32","task33","task34","task35","task36","task37","task'
        b'38","task39","task40","task41","task42","task43","task44","task45","task46","tas'
        b'k47","task48","task49","task50","task51","task52","task53","task54","task55","ta'
        b'sk56","task57","task58","task59","task60","task61","task62","task63","task64","t'
        b'ask65","task66","task67","task68","task69","task70","task71","task72","task73","'
        b'task74","task75","task76","task77","task78","task79","task80","task81","task82",'
        b'"task83","task84","task85","task86","task87","task88","task89","task90","task91"'
        b',"task92","task93","task94","task95","task96","task97","task98","task99","task10'
        b'0","task101","task102","task103","task104","task105","task106","task107","task10'
        b'8","task109","task110","task111","task112","task113","task114","task115","task11'
        b'6","task117","task118","task119","task120","task121","task122","task123","task12'
        b'4","task125","task126","task127","task128","task129"],"counters":{"counter_0":0,'
        b'"counter_1":1000,"counter_2":2000,"counter_3":3000,"counter_4":4000,"counter_5":'
        b'5000,"counter_6":6000,"counter_7":7000,"counter_8":8000,"counter_9":9000,"counte'
        b'r_10":10000,"counter_11":11000,"counter_12":12000,"counter_13":13000,"counter_14'
        b'":14000,"counter_15":15000,"counter_16":16000,"counter_17":17000,"counter_18":18'
        b'000,"counter_19":19000,"counter_20":20000,"counter_21":21000,"counter_22":22000,'
        b'"counter_23":23000,"counter_24":24000,"counter_25":25000,"counter_26":26000,"cou'
        b'nter_27":27000,"counter_28":28000,"counter_29":29000,"counter_30":30000,"counter'
        b'_31":31000,"counter_32":32000,"counter_33":33000,"counter_34":34000,"counter_35"'
        b':35000,"counter_36":36000,"counter_37":37000,"counter_38":38000,"counter_39":390'
        b'00,"counter_40":40000,"counter_41":41000,"counter_42":42000,"counter_43":43000,"'
        b'counter_44":44000,"counter_45":45000,"counter_46":46000,"counter_47":47000,"coun'
        b'ter_48":48000,"counter_49":49000,"counter_50":50000,"counter_51":51000,"counter_'
        b'52":52000,"counter_53":53000,"counter_54":54000,"counter_55":55000,"counter_56":'
        b'56000,"counter_57":57000,"counter_58":58000,"counter_59":59000,"counter_60":6000'
        b'0,"counter_61":61000,"counter_62":62000,"counter_63":63000,"counter_64":64000,"c'
        b'ounter_65":65000,"counter_66":66000,"counter_67":67000,"counter_68":68000,"count'
        b'er_69":69000,"counter_70":70000,"counter_71":71000,"counter_72":72000,"counter_7'
        b'3":73000,"counter_74":74000,"counter_75":75000,"counter_76":76000,"counter_77":7'
        b'7000,"counter_78":78000,"counter_79":79000,"counter_80":80000,"counter_81":81000'
        b',"counter_82":82000,"counter_83":83000,"counter_84":84000,"counter_85":85000,"co'
        b'unter_86":86000,"counter_87":87000,"counter_88":88000,"counter_89":89000,"counte'
        b'r_90":90000,"counter_91":91000,"counter_92":92000,"counter_93":93000,"counter_94'
        b'":94000,"counter_95":95000,"counter_96":96000,"counter_97":97000,"counter_98":98'
        b'000,"counter_99":99000,"counter_100":100000,"counter_101":101000,"counter_102":1'
        b'02000,"counter_103":103000,"counter_104":104000,"counter_105":105000,"counter_10'
        b'6":106000,"counter_107":107000,"counter_108":108000,"counter_109":109000,"counte'
        b'r_110":110000,"counter_111":111000,"counter_112":112000,"counter_113":113000,"co'
        b'unter_114":114000,"counter_115":115000,"counter_116":116000,"counter_117":117000'
        b',"counter_118":118000,"counter_119":119000,"counter_120":120000,"counter_121":12'
        b'1000,"counter_122":122000,"counter_123":123000,"counter_124":124000,"counter_125'
        b'":125000,"counter_126":126000,"counter_127":127000,"counter_128":128000,"counter'
        b'_129":129000,"counter_130":130000,"counter_131":131000,"counter_132":132000,"cou'
        b'nter_133":133000,"counter_134":134000,"counter_135":135000,"counter_136":136000,'
        b'"counter_137":137000,"counter_138":138000,"counter_139":139000},"detail":"dddddd'
        b'dddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddd'
        b'dddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddd'
        b'dddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddddd'
        b'dddddddddddddddddddddddddddddddddddddddddddddddddddddd"}')),
}
ENCODE_ERRORS: dict[str, tuple[str, str]] = {
    'command_seq_too_big': ('WireError', 'cannot encode 9223372036854775808: outside int64'),
    'command_seq_too_big_json': ('AssertionError', '9223372036854775808 too big for Int64'),
    'status_saturated_too_small': ('WireError', 'cannot encode an i64[]: a value outside int64'),
    'status_counter_too_big': ('WireError', 'cannot encode a map<i64>: a value outside int64'),
    'state_nan_json': ('ValueError', 'Out of range float values are not JSON compliant'),
    'state_inf_json': ('ValueError', 'Out of range float values are not JSON compliant'),
    'command_nan_json': ('ValueError', 'Out of range float values are not JSON compliant'),
    'unknown_wire': ('WireError', "unknown wire format 'cdr'; known: zenoh-ext, json"),
    'state_int64_min_json': ('AssertionError', '-9223372036854775809 too big for Int64'),
    'status_counter_too_big_json': ('AssertionError', '18446744073709551616 too big for Int64'),
}
DECODED: dict[str, tuple[str, str]] = {
    'z_state_ok': ('ok', '050000000000000002000000000000e03f000000000000f0bf00'),
    'z_state_ok_bytearray': ('ok', '050000000000000002000000000000e03f000000000000f0bf00'),
    'z_state_ok_memoryview': ('ok', '050000000000000002000000000000e03f000000000000f0bf00'),
    'z_state_empty': ('malformed', 'a i64 runs past the end of the payload'),
    'z_state_short_stamp': ('malformed', 'a i64 runs past the end of the payload'),
    'z_state_truncated': ('malformed', 'truncated or over-long LEB128 length'),
    'z_state_truncated_vector': ('malformed', 'a f64[] runs past the end of the payload'),
    'z_state_trailing': ('malformed', 'JointState: 1 trailing bytes'),
    'z_state_noncanonical_leb': ('malformed', 'non-canonical LEB128 length'),
    'z_state_overlong_leb': ('malformed', 'truncated or over-long LEB128 length'),
    'z_state_unterminated_leb': ('malformed', 'truncated or over-long LEB128 length'),
    'z_state_huge_count': ('malformed', 'a f64[] runs past the end of the payload'),
    'z_state_oversized': ('oversized', '65537 bytes > 65536'),
    'z_state_max_size_garbage': ('malformed', 'JointState: 65526 trailing bytes'),
    'z_state_wrong_length': ('wrong_length', 'position has 2 values, expected 3'),
    'z_state_wrong_velocity_length': ('wrong_length', 'velocity has 1 values, expected 0 or 2'),
    'z_state_nan': ('non_finite', 'position has NaN or inf'),
    'z_state_inf_velocity': ('non_finite', 'velocity has NaN or inf'),
    'z_state_nan_and_short_velocity': ('wrong_length', 'velocity has 1 values, expected 0 or 2'),
    'z_state_nan_position_inf_velocity': ('non_finite', 'position has NaN or inf'),
    'z_state_zero_stamp': ('bad_stamp', 'stamp_ns 0 <= 0 (0 means no state)'),
    'z_state_negative_stamp': ('bad_stamp', 'stamp_ns -3 <= 0 (0 means no state)'),
    'z_state_nan_and_zero_stamp': ('non_finite', 'position has NaN or inf'),
    'z_state_as_command': ('malformed', 'a f64[] runs past the end of the payload'),
    'z_target_ok': ('ok',
        ('2a000000000000000108706f736974696f6e039a9999999999d93f9a9999999999b93f0000000000'
        '00e03f')),
    'z_target_no_field': ('wrong_length', 'no target field'),
    'z_target_unknown_field': ('unknown_field', "field 'force' not in ['position', 'quaternion', 'twist']"),
    'z_target_wrong_length': ('wrong_length', "field 'twist' has 5 values, expected 6"),
    'z_target_nan': ('non_finite', "field 'position' has NaN or inf"),
    'z_target_nan_then_wrong_length': ('non_finite', "field 'position' has NaN or inf"),
    'z_target_wrong_length_then_unknown': ('wrong_length', "field 'twist' has 1 values, expected 6"),
    'z_target_duplicate_key': ('ok',
        ('2a000000000000000108706f736974696f6e03000000000000f03f000000000000f03f0000000000'
        '00f03f')),
    'z_target_bad_utf8_key': ('malformed', 'a str is not valid UTF-8'),
    'z_target_count_past_end': ('malformed', '5 elements declared, 3 bytes left'),
    'z_target_key_past_end': ('malformed', 'a str runs past the end of the payload'),
    'z_target_truncated_value': ('malformed', 'a f64[] runs past the end of the payload'),
    'z_target_trailing': ('malformed', 'Target: 1 trailing bytes'),
    'z_command_ok': ('ok',
        ('07000000000000007b0000000000000001000000000000d03f026f6b01000000000000f03f090000'
        '0000000000')),
    'z_command_no_state_stamp': ('malformed', 'a i64 runs past the end of the payload'),
    'z_command_bad_utf8': ('malformed', 'a str is not valid UTF-8'),
    'z_status_ok': ('ok',
        ('03000000000000000400000000000000026f6b036871700000000000000000000000000000000000'
        '0000000000000000000000000000000001000000000000f03f010000000000000000010600000000'
        '0000000102656501066379636c6573110000000000000000')),
    'z_status_truncated_counters': ('malformed', 'a str runs past the end of the payload'),
    'z_status_strs_past_end': ('malformed', '127 elements declared, 2 bytes left'),
    'z_status_ints_past_end': ('malformed', 'a i64[] runs past the end of the payload'),
    'z_status_counters_past_end': ('malformed', '9 elements declared, 2 bytes left'),
    'z_status_trailing': ('malformed', 'Status: 1 trailing bytes'),
    'j_state_ok': ('ok', '050000000000000002000000000000e03f000000000000f0bf00'),
    'j_state_ok_velocity': ('ok',
        ('050000000000000002000000000000f03f000000000000f0bf0200000000000000009a9999999999'
        'b93f')),
    'j_state_ok_empty_velocity': ('ok', '050000000000000002000000000000f03f000000000000004000'),
    'j_state_ok_bom': ('ok', '050000000000000002000000000000f03f000000000000004000'),
    'j_state_ok_utf16': ('ok', '050000000000000002000000000000f03f000000000000004000'),
    'j_state_ok_duplicate_key': ('ok', '050000000000000002000000000000f03f000000000000004000'),
    'j_state_not_json': ('malformed', 'not a JSON JointState'),
    'j_state_array': ('malformed', 'JointState: expected a JSON object'),
    'j_state_string': ('malformed', 'JointState: expected a JSON object'),
    'j_state_empty': ('malformed', 'not a JSON JointState'),
    'j_state_missing_stamp': ('malformed', "JointState: missing key 'stamp_ns'"),
    'j_state_missing_position': ('malformed', "JointState: missing key 'position'"),
    'j_state_float_stamp': ('malformed', 'stamp_ns: expected an integer, got float'),
    'j_state_float_stamp_integral': ('malformed', 'stamp_ns: expected an integer, got float'),
    'j_state_bool_stamp': ('malformed', 'stamp_ns: expected an integer, got bool'),
    'j_state_string_stamp': ('malformed', 'stamp_ns: expected an integer, got str'),
    'j_state_big_stamp': ('malformed', 'stamp_ns: integer outside int64'),
    'j_state_small_stamp': ('malformed', 'stamp_ns: integer outside int64'),
    'j_state_bool_value': ('malformed', 'position: expected a number, got bool'),
    'j_state_string_value': ('malformed', 'position: expected a number, got str'),
    'j_state_null_value': ('malformed', 'position: expected a number, got NoneType'),
    'j_state_nested_value': ('malformed', 'position: expected a number, got list'),
    'j_state_scalar_position': ('malformed', 'position: expected an array, got float'),
    'j_state_null_velocity': ('malformed', 'velocity: expected an array, got NoneType'),
    'j_state_unknown_key': ('unknown_field', "JointState: unknown keys ['effort']"),
    'j_state_two_unknown_keys': ('unknown_field', "JointState: unknown keys ['aa', 'zz']"),
    'j_state_unknown_key_and_bad_type': ('malformed', 'stamp_ns: expected an integer, got str'),
    'j_state_huge_int_value': ('non_finite', 'position: integer too large for a float'),
    'j_state_nan_literal': ('non_finite', 'position has NaN or inf'),
    'j_state_infinity_literal': ('non_finite', 'velocity has NaN or inf'),
    'j_state_overflow_float': ('non_finite', 'position has NaN or inf'),
    'j_state_wrong_length': ('wrong_length', 'position has 3 values, expected 2'),
    'j_state_zero_stamp': ('bad_stamp', 'stamp_ns 0 <= 0 (0 means no state)'),
    'j_state_bad_utf8': ('malformed', 'not a JSON JointState'),
    'j_state_bad_utf8_in_string': ('malformed', 'not a JSON JointState'),
    'j_state_deep_nesting': ('malformed', 'not a JSON JointState: more than 256 brackets'),
    'j_state_257_brackets': ('malformed', 'not a JSON JointState: more than 256 brackets'),
    'j_state_256_brackets': ('unknown_field', "JointState: unknown keys ['x']"),
    'j_state_oversized': ('oversized', '65539 bytes > 65536'),
    'j_target_ok': ('ok',
        ('090000000000000001057477697374069a9999999999b93f00000000000000000000000000000000'
        '000000000000000000000000000000000000000000000000')),
    'j_target_ok_two': ('ok',
        ('2a000000000000000208706f736974696f6e039a9999999999d93f9a9999999999b93f0000000000'
        '00e03f0a7175617465726e696f6e04000000000000f03f0000000000000000000000000000000000'
        '00000000000000')),
    'j_target_no_field': ('wrong_length', 'no target field'),
    'j_target_missing_stamp': ('malformed', "Target: missing key 'stamp_ns'"),
    'j_target_bad_stamp': ('malformed', 'stamp_ns: expected an integer, got NoneType'),
    'j_target_scalar_field': ('malformed', 'fields.twist: expected an array, got float'),
    'j_target_object_field': ('malformed', 'fields.twist: expected an array, got dict'),
    'j_target_string_value': ('malformed', 'fields.twist: expected a number, got str'),
    'j_target_huge_int': ('non_finite', 'fields.twist: integer too large for a float'),
    'j_target_unknown_field': ('unknown_field', "field 'force' not in ['position', 'quaternion', 'twist']"),
    'j_target_wrong_length': ('wrong_length', "field 'position' has 2 values, expected 3"),
    'j_target_nan': ('non_finite', "field 'position' has NaN or inf"),
    'j_target_array': ('malformed', 'Target: expected a JSON object'),
    'j_target_fields_key': ('ok',
        ('09000000000000000105747769737406000000000000000000000000000000000000000000000000'
        '000000000000000000000000000000000000000000000000')),
    'j_target_only_fields_key': ('wrong_length', 'no target field'),
    'j_command_ok': ('ok',
        ('0100000000000000020000000000000001000000000000e03f026f6b01000000000000f03f030000'
        '0000000000')),
    'j_command_no_state_stamp': ('malformed', "Command: missing key 'state_stamp_ns'"),
    'j_command_no_scales': ('malformed', "Command: missing key 'scales'"),
    'j_command_number_status': ('malformed', 'status: expected a string, got int'),
    'j_command_unknown_key': ('unknown_field', "Command: unknown keys ['x']"),
    'j_status_ok': ('ok',
        ('03000000000000000400000000000000026f6b03687170002d431cebe2361a3f0000000000000040'
        '000000000000f0bf00000000003c8f4001000000000000f03f010000000000000000020000000000'
        '00000006000000000000000102656501066379636c6573110000000000000000')),
    'j_status_no_detail': ('malformed', "Status: missing key 'detail'"),
    'j_status_counters_list': ('malformed', 'counters: expected an object'),
    'j_status_counter_float': ('malformed', 'counters.cycles: expected an integer, got float'),
    'j_status_saturated_float': ('malformed', 'saturated: expected an integer, got float'),
    'j_status_timed_out_number': ('malformed', 'timed_out_targets: expected a string, got int'),
    'j_status_bool_rate': ('malformed', 'rate_hz: expected a number, got bool'),
}
CHECKER_COUNTS: dict[str, dict[str, int]] = {
    'zenoh-ext': {
        'state_received': 24,
        'state_dropped': 20,
        'state_malformed': 11,
        'state_oversized': 1,
        'state_wrong_length': 2,
        'state_non_finite': 4,
        'state_bad_stamp': 2,
        'target_received': 26,
        'target_dropped': 24,
        'target_unknown_task': 13,
        'target_wrong_length': 3,
        'target_unknown_field': 1,
        'target_non_finite': 2,
        'target_malformed': 5,
    },
    'json': {
        'state_received': 39,
        'state_dropped': 33,
        'state_malformed': 23,
        'state_unknown_field': 3,
        'state_non_finite': 4,
        'state_wrong_length': 1,
        'state_bad_stamp': 1,
        'state_oversized': 1,
        'target_received': 30,
        'target_dropped': 27,
        'target_unknown_task': 15,
        'target_wrong_length': 3,
        'target_malformed': 6,
        'target_non_finite': 2,
        'target_unknown_field': 1,
    },
}

# ---------------------------------------------------------------- tests
def test_every_case_has_an_expected_value():
    assert set(ENCODED) == set(MESSAGES)
    assert set(ENCODE_ERRORS) == set(ENCODE_FAILURES)
    assert set(DECODED) == {case[0] for case in DECODE_CASES}
    assert set(CHECKER_COUNTS) == set(FMT)


@pytest.mark.parametrize("name", sorted(MESSAGES))
def test_encoding_is_byte_identical(name):
    zext_hex, json_bytes = ENCODED[name]
    msg = MESSAGES[name]()
    assert msg.encode("zenoh-ext").hex() == zext_hex
    assert msg.encode("json") == json_bytes
    assert msg.encode() == bytes.fromhex(zext_hex)  # zenoh-ext is the default


@pytest.mark.parametrize("name", sorted(MESSAGES))
@pytest.mark.parametrize("wire", FMT)
def test_golden_bytes_decode_to_the_same_message(name, wire):
    zext_hex, json_bytes = ENCODED[name]
    cls = type(MESSAGES[name]())
    payload = bytes.fromhex(zext_hex) if wire == "zenoh-ext" else json_bytes
    back = cls.decode(payload, wire)
    assert type(back) is cls
    assert back.encode("zenoh-ext").hex() == zext_hex
    assert back.encode("json") == json_bytes


@pytest.mark.parametrize("name", sorted(ENCODE_FAILURES))
def test_unencodable_messages_fail_the_same_way(name):
    factory, wire = ENCODE_FAILURES[name]
    assert _encode_failure(factory, wire) == ENCODE_ERRORS[name]


@pytest.mark.parametrize("case", DECODE_CASES, ids=[case[0] for case in DECODE_CASES])
def test_decoding_accepts_and_refuses_the_same_payloads(case):
    name, cls, wire, payload, fields = case
    assert _decode_outcome(cls, wire, payload, fields) == DECODED[name]


@pytest.mark.parametrize("wire", FMT)
def test_input_checker_counts_the_same_drops(wire):
    assert _checker_counts(wire) == CHECKER_COUNTS[wire]


if __name__ == "__main__":  # pragma: no cover
    regenerate()
    sys.exit(0)
