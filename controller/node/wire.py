"""Payloads of the streaming node: one schema per message, two encodings.

Every message is a fixed, ordered list of fields, each of one *kind*. The same table drives
the zenoh-ext encoding (``zenoh.ext.z_serialize`` of a tuple, little-endian, see
``docs/node.md``) and the JSON encoding (one object, field names as keys).

Kinds and their zenoh-ext form:

=============  ==========================================  =========================
kind           zenoh-ext bytes                             JSON
=============  ==========================================  =========================
``i64``        int64 LE (8 bytes)                          integer
``f64``        float64 LE (8 bytes)                        number
``str``        LEB128 byte length + UTF-8 bytes            string
``f64[]``      LEB128 count + count x float64 LE           array of numbers
``i64[]``      LEB128 count + count x int64 LE             array of integers
``str[]``      LEB128 count + count x ``str``              array of strings
``map<i64>``   LEB128 count + count x (``str``, ``i64``)    object of integers
``map<f64[]>`` LEB128 count + count x (``str``, ``f64[]``)  object of number arrays
=============  ==========================================  =========================

Decoding is strict: a zenoh-ext payload is first walked field by field (every declared
length must fit in the bytes received, canonical LEB128, no trailing bytes) and only then
handed to ``z_deserialize``; a JSON payload must be an object with exactly the
known keys and the right types. Every failure raises :class:`PayloadError` with a short
``reason`` used by the node's drop counters.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import zenoh
import zenoh.ext as zext

from controller.errors import WireError
from controller.node import WIRE_FORMATS

#: payloads larger than this are dropped before any decoding [bytes]
MAX_PAYLOAD_BYTES = 64 * 1024
#: zenoh encodings attached to published samples (informative; decoding never relies on them)
ENCODINGS: dict[str, str] = {"zenoh-ext": "zenoh/serialized", "json": "application/json"}

_INT64_MIN, _INT64_MAX = -(2**63), 2**63 - 1

# reasons a payload is dropped (keys of the node's drop counters)
OVERSIZED = "oversized"
MALFORMED = "malformed"
WRONG_LENGTH = "wrong_length"
NON_FINITE = "non_finite"
UNKNOWN_FIELD = "unknown_field"
UNKNOWN_TASK = "unknown_task"
REJECTED = "rejected"
DROP_REASONS: tuple[str, ...] = (
    OVERSIZED, MALFORMED, WRONG_LENGTH, NON_FINITE, UNKNOWN_FIELD, UNKNOWN_TASK, REJECTED,
)


class PayloadError(WireError):
    """A payload could not be decoded or validated.

    Attributes:
        reason: one of :data:`DROP_REASONS`.
        detail: human-readable detail.
    """

    def __init__(self, reason: str, detail: str) -> None:
        self.reason = reason
        self.detail = detail
        super().__init__(f"{reason}: {detail}")


_ZTYPES: dict[str, Any] = {
    "i64": zext.Int64,
    "f64": float,
    "str": str,
    "f64[]": list[float],
    "i64[]": list[zext.Int64],
    "str[]": list[str],
    "map<i64>": dict[str, zext.Int64],
    "map<f64[]>": dict[str, list[float]],
}


def _to_z(kind: str, value: Any) -> Any:
    """Python value -> the object ``z_serialize`` encodes as ``kind``."""
    if kind == "i64":
        return zext.Int64(int(value))
    if kind == "f64":
        return float(value)
    if kind == "str":
        return str(value)
    if kind == "f64[]":
        return np.asarray(value, dtype=float).reshape(-1).tolist()
    if kind == "i64[]":
        return [zext.Int64(int(v)) for v in value]
    if kind == "str[]":
        return [str(v) for v in value]
    if kind == "map<i64>":
        return {str(k): zext.Int64(int(v)) for k, v in value.items()}
    if kind == "map<f64[]>":
        return {str(k): np.asarray(v, dtype=float).reshape(-1).tolist() for k, v in value.items()}
    raise KeyError(kind)


def _leb128(data: bytes, pos: int) -> tuple[int, int]:
    """(value, next position) of the canonical unsigned LEB128 at ``data[pos:]``."""
    value = shift = 0
    for i in range(pos, min(pos + 10, len(data))):
        byte = data[i]
        value |= (byte & 0x7F) << shift
        if not byte & 0x80:
            if byte == 0 and i > pos:
                raise PayloadError(MALFORMED, "non-canonical LEB128 length")
            return value, i + 1
        shift += 7
    raise PayloadError(MALFORMED, "truncated or over-long LEB128 length")


def _walk(kind: str, data: bytes, pos: int) -> int:
    """Check that a ``kind`` value fits in ``data[pos:]``; returns the position after it.

    Run before ``z_deserialize``, which trusts the declared lengths: a string declaring 2**63
    bytes makes it abort the whole process on allocation (zenoh 1.10), a huge sequence count
    raises a PanicException. Every count is checked against the bytes actually left here.
    """
    end = len(data)
    if kind in ("i64", "f64"):
        pos += 8
    elif kind == "str":
        size, pos = _leb128(data, pos)
        pos += size
    elif kind in ("f64[]", "i64[]"):
        count, pos = _leb128(data, pos)
        pos += 8 * count
    else:
        count, pos = _leb128(data, pos)
        if count > end - pos:  # every element takes at least one byte
            raise PayloadError(MALFORMED, f"{count} elements declared, {end - pos} bytes left")
        for _ in range(count):
            if kind == "str[]":
                pos = _walk("str", data, pos)
            else:
                pos = _walk("i64" if kind == "map<i64>" else "f64[]", data, _walk("str", data, pos))
            if pos > end:
                break
    if pos > end:
        raise PayloadError(MALFORMED, f"a {kind} runs past the end of the payload")
    return pos


def _from_z(kind: str, value: Any) -> Any:
    """Deserialized zenoh-ext object -> plain Python / numpy value."""
    if kind == "i64":
        return int(value)
    if kind == "f64[]":
        return np.array(value, dtype=float)
    if kind == "i64[]":
        return [int(v) for v in value]
    if kind == "map<i64>":
        return {k: int(v) for k, v in value.items()}
    if kind == "map<f64[]>":
        return {k: np.array(v, dtype=float) for k, v in value.items()}
    return value


def _json_number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise PayloadError(MALFORMED, f"{where}: expected a number, got {type(value).__name__}")
    try:
        return float(value)
    except OverflowError:
        raise PayloadError(NON_FINITE, f"{where}: integer too large for a float") from None


def _json_int(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise PayloadError(MALFORMED, f"{where}: expected an integer, got {type(value).__name__}")
    if not _INT64_MIN <= value <= _INT64_MAX:
        raise PayloadError(MALFORMED, f"{where}: integer outside int64")
    return value


def _json_list(value: Any, where: str) -> list:
    if not isinstance(value, list):
        raise PayloadError(MALFORMED, f"{where}: expected an array, got {type(value).__name__}")
    return value


def _json_str(value: Any, where: str) -> str:
    if not isinstance(value, str):
        raise PayloadError(MALFORMED, f"{where}: expected a string, got {type(value).__name__}")
    return value


def _from_json(kind: str, value: Any, where: str) -> Any:
    """A JSON value -> plain Python / numpy value of ``kind`` (type-checked)."""
    if kind == "i64":
        return _json_int(value, where)
    if kind == "f64":
        return _json_number(value, where)
    if kind == "str":
        return _json_str(value, where)
    if kind == "f64[]":
        items = _json_list(value, where)
        return np.array([_json_number(v, where) for v in items], dtype=float)
    if kind == "i64[]":
        return [_json_int(v, where) for v in _json_list(value, where)]
    if kind == "str[]":
        return [_json_str(v, where) for v in _json_list(value, where)]
    if kind in ("map<i64>", "map<f64[]>"):
        if not isinstance(value, dict):
            raise PayloadError(MALFORMED, f"{where}: expected an object")
        inner = "i64" if kind == "map<i64>" else "f64[]"
        return {k: _from_json(inner, v, f"{where}.{k}") for k, v in value.items()}
    raise KeyError(kind)


def _to_json(kind: str, value: Any) -> Any:
    """Python value -> JSON-ready value of ``kind`` (``zenoh.ext.Int64`` is an ``int``)."""
    return _to_z(kind, value)


@functools.cache
def _tuple_type(schema: tuple[tuple[str, str], ...]) -> Any:
    """The ``z_deserialize`` target type of a schema: ``tuple[<type of each field>]``."""
    return tuple[tuple(_ZTYPES[kind] for _, kind in schema)]  # type: ignore[misc]


class Message:
    """Base of every wire message: a dataclass plus its ordered ``SCHEMA``.

    ``SCHEMA`` lists ``(field name, kind)`` in wire order; ``OPTIONAL`` names the ``f64[]``
    fields a JSON sender may leave out (they decode as empty arrays); ``FLAT`` names a
    ``map<f64[]>`` field whose entries sit at the top level of the JSON object.
    """

    SCHEMA: ClassVar[tuple[tuple[str, str], ...]] = ()
    OPTIONAL: ClassVar[frozenset[str]] = frozenset()
    FLAT: ClassVar[str | None] = None

    @classmethod
    def _ztype(cls) -> Any:
        return _tuple_type(cls.SCHEMA)

    def encode(self, wire: str = "zenoh-ext") -> bytes:
        """The payload bytes of this message in ``wire`` format."""
        if wire == "zenoh-ext":
            values = tuple(_to_z(kind, getattr(self, name)) for name, kind in self.SCHEMA)
            return zext.z_serialize(values).to_bytes()
        if wire == "json":
            obj: dict[str, Any] = {}
            for name, kind in self.SCHEMA:
                value = _to_json(kind, getattr(self, name))
                if name == self.FLAT:
                    obj.update(value)
                elif name in self.OPTIONAL and len(value) == 0:
                    continue
                else:
                    obj[name] = value
            return json.dumps(obj, allow_nan=False, separators=(",", ":")).encode()
        raise WireError(f"unknown wire format {wire!r}; known: {', '.join(WIRE_FORMATS)}")

    @classmethod
    def decode(cls, data: bytes | bytearray | memoryview, wire: str = "zenoh-ext") -> Any:
        """Decode ``data`` (``wire`` format) into a message; :class:`PayloadError` on failure."""
        if len(data) > MAX_PAYLOAD_BYTES:
            raise PayloadError(OVERSIZED, f"{len(data)} bytes > {MAX_PAYLOAD_BYTES}")
        if wire == "zenoh-ext":
            values = cls._decode_zext(bytes(data))
        elif wire == "json":
            values = cls._decode_json(bytes(data))
        else:
            raise WireError(f"unknown wire format {wire!r}; known: {', '.join(WIRE_FORMATS)}")
        return cls(**values)

    @classmethod
    def _decode_zext(cls, data: bytes) -> dict[str, Any]:
        # structure first (z_deserialize trusts declared lengths and ignores trailing bytes)
        pos = 0
        for _, kind in cls.SCHEMA:
            pos = _walk(kind, data, pos)
        if pos != len(data):
            raise PayloadError(MALFORMED, f"{cls.__name__}: {len(data) - pos} trailing bytes")
        try:
            raw = zext.z_deserialize(cls._ztype(), zenoh.ZBytes(data))
        except zext.ZDeserializeError:
            raise PayloadError(MALFORMED, f"not a zenoh-ext {cls.__name__}") from None
        return {name: _from_z(kind, v) for (name, kind), v in zip(cls.SCHEMA, raw)}

    @classmethod
    def _decode_json(cls, data: bytes) -> dict[str, Any]:
        try:
            obj = json.loads(data)
        except (UnicodeDecodeError, ValueError, RecursionError):
            raise PayloadError(MALFORMED, f"not a JSON {cls.__name__}") from None
        if not isinstance(obj, dict):
            raise PayloadError(MALFORMED, f"{cls.__name__}: expected a JSON object")
        values: dict[str, Any] = {}
        names = {name for name, _ in cls.SCHEMA}
        for name, kind in cls.SCHEMA:
            if name == cls.FLAT:
                rest = {k: v for k, v in obj.items() if k not in names}
                values[name] = _from_json(kind, rest, name)
            elif name in obj:
                values[name] = _from_json(kind, obj[name], name)
            elif name in cls.OPTIONAL:
                values[name] = np.zeros(0)
            else:
                raise PayloadError(MALFORMED, f"{cls.__name__}: missing key {name!r}")
        if cls.FLAT is None:
            extra = sorted(set(obj) - names)
            if extra:
                raise PayloadError(UNKNOWN_FIELD, f"{cls.__name__}: unknown keys {extra}")
        return values


def _require_finite(arr: np.ndarray, what: str) -> None:
    if not np.all(np.isfinite(arr)):
        raise PayloadError(NON_FINITE, f"{what} has NaN or inf")


@dataclass(eq=False)
class JointState(Message):
    """Measured joint state, ``<ns>/state/joints``.

    Attributes:
        stamp_ns: sender clock at measurement [ns since the UNIX epoch].
        position: (n,) joint positions [rad or m].
        velocity: (n,) joint velocities [rad/s or m/s], or empty when not measured.
    """

    SCHEMA: ClassVar = (("stamp_ns", "i64"), ("position", "f64[]"), ("velocity", "f64[]"))
    OPTIONAL: ClassVar = frozenset({"velocity"})

    stamp_ns: int
    position: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        self.position = np.asarray(self.position, dtype=float).reshape(-1)
        self.velocity = np.asarray(self.velocity, dtype=float).reshape(-1)

    def validate(self, n: int) -> JointState:
        """Check lengths against ``n`` joints and finiteness; returns self."""
        if self.position.shape != (n,):
            raise PayloadError(WRONG_LENGTH, f"position has {self.position.size} values, expected {n}")
        if self.velocity.size not in (0, n):
            raise PayloadError(WRONG_LENGTH, f"velocity has {self.velocity.size} values, expected 0 or {n}")
        _require_finite(self.position, "position")
        _require_finite(self.velocity, "velocity")
        return self


@dataclass(eq=False)
class Target(Message):
    """Run-time reference of one task, ``<ns>/target/<task name>``.

    Attributes:
        stamp_ns: sender clock [ns since the UNIX epoch].
        fields: task target field name -> values (``Task.target_fields`` gives names and
            lengths; quaternions in x, y, z, w order; a subset of the fields may be sent).
    """

    SCHEMA: ClassVar = (("stamp_ns", "i64"), ("fields", "map<f64[]>"))
    FLAT: ClassVar = "fields"

    stamp_ns: int
    fields: dict[str, np.ndarray]

    def validate(self, target_fields: Mapping[str, int]) -> Target:
        """Check names, lengths and finiteness against a task's ``target_fields``; returns self."""
        if not self.fields:
            raise PayloadError(WRONG_LENGTH, "no target field")
        for key, value in self.fields.items():
            if key not in target_fields:
                raise PayloadError(UNKNOWN_FIELD, f"field {key!r} not in {sorted(target_fields)}")
            if value.shape != (target_fields[key],):
                raise PayloadError(WRONG_LENGTH,
                                   f"field {key!r} has {value.size} values, expected {target_fields[key]}")
            _require_finite(value, f"field {key!r}")
        return self


@dataclass(eq=False)
class Command(Message):
    """Joint velocity command, ``<ns>/cmd/joint_velocity``.

    Attributes:
        seq: command counter, +1 per control cycle from 0.
        stamp_ns: node clock when the command was computed [ns since the UNIX epoch].
        qdot: (n,) joint velocities [rad/s or m/s], finite and inside the cycle's box.
        status: solution status (``ok``, ``scaled``, ...) or a node status (``stale_state``,
            ``guard_rejected``, ``step_error``).
        scales: one task scale factor per priority level (empty when no solve ran).
        state_stamp_ns: ``stamp_ns`` of the joint state the command was computed from (0 when
            none: watchdog ramp).
    """

    SCHEMA: ClassVar = (("seq", "i64"), ("stamp_ns", "i64"), ("qdot", "f64[]"), ("status", "str"),
                        ("scales", "f64[]"), ("state_stamp_ns", "i64"))

    seq: int
    stamp_ns: int
    qdot: np.ndarray
    status: str
    scales: np.ndarray
    state_stamp_ns: int = 0

    def __post_init__(self) -> None:
        self.qdot = np.asarray(self.qdot, dtype=float).reshape(-1)
        self.scales = np.asarray(self.scales, dtype=float).reshape(-1)


@dataclass(eq=False)
class Status(Message):
    """Node status, ``<ns>/status`` (every cycle, or every N cycles).

    Attributes:
        seq: ``seq`` of the last command published.
        stamp_ns: node clock [ns since the UNIX epoch].
        status: status of that command.
        method: method that produced it (the configured one or a fallback; ``""`` when none ran).
        fallback: name of the fallback used this cycle, ``""`` when the configured method succeeded.
        solve_time_s: method solve time [s].
        cycle_time_s: whole cycle compute time: inputs, solve, guard, encode [s].
        state_age_s: age of the joint state used [s] (since its arrival), -1.0 when none received.
        rate_hz: achieved loop rate over the last second [Hz].
        scales: per-level scale factors.
        residuals: per-level residual norms (task units).
        saturated: indices of joints at a bound of the box.
        timed_out_targets: tasks whose streamed target timed out (reset to zero feedforward).
        counters: cumulative counters (received inputs, dropped inputs by reason, deadline
            misses, fallbacks, ...); see docs/node.md.
        detail: why this cycle fell back or stopped (the rejected methods' reasons, the step
            error), ``""`` otherwise.
    """

    SCHEMA: ClassVar = (
        ("seq", "i64"), ("stamp_ns", "i64"), ("status", "str"), ("method", "str"),
        ("fallback", "str"), ("solve_time_s", "f64"), ("cycle_time_s", "f64"),
        ("state_age_s", "f64"), ("rate_hz", "f64"), ("scales", "f64[]"), ("residuals", "f64[]"),
        ("saturated", "i64[]"), ("timed_out_targets", "str[]"), ("counters", "map<i64>"),
        ("detail", "str"),
    )

    seq: int
    stamp_ns: int
    status: str
    method: str
    fallback: str
    solve_time_s: float
    cycle_time_s: float
    state_age_s: float
    rate_hz: float
    scales: np.ndarray
    residuals: np.ndarray
    saturated: list[int]
    timed_out_targets: list[str]
    counters: dict[str, int]
    detail: str = ""


def finite_or(value: float, default: float) -> float:
    """``value`` when finite, else ``default`` (status floats must stay JSON-encodable)."""
    return value if math.isfinite(value) else default
