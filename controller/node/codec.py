"""The payload codec: field kinds, their zenoh-ext and JSON forms, and the Message base.

A message is a fixed, ordered list of fields, each of one *kind* (its ``SCHEMA``). The same
table drives the zenoh-ext encoding (``zenoh.ext.z_serialize`` of a tuple, little-endian, see
``docs/node.md``) and the JSON encoding (one object, field names as keys). The messages
themselves are in :mod:`controller.node.wire`.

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

Both directions of zenoh-ext are done here with ``struct`` and numpy, byte for byte what
``z_serialize`` / ``z_deserialize`` produce and accept (tests/test_wire.py compares them), at a
fraction of the per-message cost. Decoding is strict: field by field, every declared length
must fit in the bytes received (checked before anything is allocated), canonical LEB128,
valid UTF-8, no trailing bytes; a JSON payload must be an object with exactly the
known keys and the right types. Every failure raises :class:`PayloadError` with a short
``reason`` used by the node's drop counters.
"""

from __future__ import annotations

import functools
import json
import struct
from typing import Any, ClassVar

import numpy as np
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
#: a joint state outside the joint limits (or too fast) by more than the plausibility ranges
OUT_OF_RANGE = "out_of_range"
#: a joint state stamped at or before the epoch (stamps are > 0; 0 means "no state")
BAD_STAMP = "bad_stamp"
#: a joint state stamped before the last accepted one
OUT_OF_ORDER = "out_of_order"
#: most ``[`` and ``{`` a JSON payload may hold (strings included; a Status has about 10)
MAX_JSON_BRACKETS = 256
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


_PACK_I64 = struct.Struct("<q").pack
_PACK_F64 = struct.Struct("<d").pack
#: LEB128 of the counts below 128 (one byte each): almost every count on the wire
_SMALL_LEB = tuple(bytes((i,)) for i in range(128))


def _leb128_bytes(value: int) -> bytes:
    """Canonical unsigned LEB128 of ``value`` (>= 0)."""
    if value < 128:
        return _SMALL_LEB[value]
    out = bytearray()
    while True:
        byte = value & 0x7F
        value >>= 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


@functools.lru_cache(maxsize=1024)
def _str_bytes(text: str) -> bytes:
    """zenoh-ext ``str``: LEB128 byte count + UTF-8 (cached: keys and statuses repeat)."""
    raw = text.encode("utf-8")
    return _leb128_bytes(len(raw)) + raw


def _i64_bytes(value: Any) -> bytes:
    try:
        return _PACK_I64(int(value))
    except struct.error:
        raise WireError(f"cannot encode {value}: outside int64") from None


def _f64s_bytes(value: Any) -> bytes:
    arr = np.asarray(value, dtype="<f8").reshape(-1)
    return _leb128_bytes(arr.size) + arr.tobytes()


def _f64_bytes(value: Any) -> bytes:
    return _PACK_F64(float(value))


def _str_value_bytes(value: Any) -> bytes:
    return _str_bytes(str(value))


def _i64s_bytes(value: Any) -> bytes:
    ints = [int(v) for v in value]
    try:
        return _leb128_bytes(len(ints)) + struct.pack(f"<{len(ints)}q", *ints)
    except struct.error:
        raise WireError("cannot encode an i64[]: a value outside int64") from None


def _strs_bytes(value: Any) -> bytes:
    items = [_str_bytes(str(v)) for v in value]
    return _leb128_bytes(len(items)) + b"".join(items)


@functools.lru_cache(maxsize=64)
def _i64_map_layout(keys: tuple[Any, ...]) -> tuple[struct.Struct, list[Any]]:
    """A Struct packing ``(key bytes, value)`` pairs of these keys in one call, and the
    argument list with the key bytes in place (the values go to the odd slots)."""
    key_bytes = [_leb128_bytes(len(keys))] + [_str_bytes(str(k)) for k in keys]
    fmt = "<" + f"{len(key_bytes[0])}s" + "".join(f"{len(kb)}sq" for kb in key_bytes[1:])
    args: list[Any] = [key_bytes[0]]
    for kb in key_bytes[1:]:
        args += [kb, 0]
    return struct.Struct(fmt), args


def _i64_map_bytes(value: Any) -> bytes:
    """``map<i64>``: count, then (str key, i64 value) pairs; one ``struct`` call for key sets
    seen before (counters keep their keys from cycle to cycle)."""
    packer, template = _i64_map_layout(tuple(value))
    args = template.copy()
    args[2::2] = [int(v) for v in value.values()]
    try:
        return packer.pack(*args)
    except struct.error:
        raise WireError("cannot encode a map<i64>: a value outside int64") from None


def _f64s_map_bytes(value: Any) -> bytes:
    parts = [_leb128_bytes(len(value))]
    for k, v in value.items():
        parts.append(_str_bytes(str(k)))
        parts.append(_f64s_bytes(v))
    return b"".join(parts)


#: the zenoh-ext encoder of each kind
_ENCODERS: dict[str, Any] = {
    "i64": _i64_bytes, "f64": _f64_bytes, "str": _str_value_bytes, "f64[]": _f64s_bytes,
    "i64[]": _i64s_bytes, "str[]": _strs_bytes, "map<i64>": _i64_map_bytes,
    "map<f64[]>": _f64s_map_bytes,
}


def _zext_bytes(kind: str, value: Any) -> bytes:
    """The zenoh-ext bytes of ``value`` as ``kind``: identical to ``z_serialize(_to_z(...))``
    (tests/test_wire.py checks it), built with ``struct`` and numpy instead of converting to
    Python lists and ``zenoh.ext.Int64`` objects first (5-10x cheaper per message)."""
    return _ENCODERS[kind](value)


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


_UNPACK_I64 = struct.Struct("<q").unpack_from
_UNPACK_F64 = struct.Struct("<d").unpack_from


def _need(data: bytes, pos: int, size: int, kind: str) -> int:
    """The position after ``size`` bytes at ``pos``; MALFORMED when they are not all there."""
    end = pos + size
    if end > len(data):
        raise PayloadError(MALFORMED, f"a {kind} runs past the end of the payload")
    return end


def _read_str(data: bytes, pos: int) -> tuple[str, int]:
    size, pos = _leb128(data, pos)
    end = _need(data, pos, size, "str")
    try:
        return data[pos:end].decode("utf-8"), end
    except UnicodeDecodeError:
        raise PayloadError(MALFORMED, "a str is not valid UTF-8") from None


def _read_f64s(data: bytes, pos: int) -> tuple[np.ndarray, int]:
    count, pos = _leb128(data, pos)
    end = _need(data, pos, 8 * count, "f64[]")
    return np.frombuffer(data, dtype="<f8", count=count, offset=pos).astype(float), end


def _read(kind: str, data: bytes, pos: int) -> tuple[Any, int]:
    """Decode one ``kind`` value at ``data[pos:]``: (plain Python / numpy value, next position).

    Every declared length is checked against the bytes actually left before anything is
    read or allocated (zenoh 1.10's ``z_deserialize`` trusts them: a string declaring 2**63
    bytes aborts the process on allocation), LEB128 counts must be canonical, strings valid
    UTF-8; any failure is MALFORMED. The result equals ``z_deserialize`` of the same bytes
    (tests/test_wire.py checks it), without building Python lists of floats first.
    """
    if kind == "i64":
        _need(data, pos, 8, kind)
        return _UNPACK_I64(data, pos)[0], pos + 8
    if kind == "f64":
        _need(data, pos, 8, kind)
        return _UNPACK_F64(data, pos)[0], pos + 8
    if kind == "str":
        return _read_str(data, pos)
    if kind == "f64[]":
        return _read_f64s(data, pos)
    count, pos = _leb128(data, pos)
    if kind == "i64[]":
        end = _need(data, pos, 8 * count, kind)
        return list(struct.unpack_from(f"<{count}q", data, pos)), end
    if count > len(data) - pos:  # every element takes at least one byte
        raise PayloadError(MALFORMED, f"{count} elements declared, {len(data) - pos} bytes left")
    if kind == "str[]":
        items = []
        for _ in range(count):
            item, pos = _read_str(data, pos)
            items.append(item)
        return items, pos
    if kind in ("map<i64>", "map<f64[]>"):
        read_value = _read_f64s if kind == "map<f64[]>" else (lambda d, p: _read("i64", d, p))
        out: dict[str, Any] = {}
        for _ in range(count):
            key, pos = _read_str(data, pos)
            out[key], pos = read_value(data, pos)
        return out, pos
    raise KeyError(kind)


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
    def _encoders(cls) -> list[tuple[str, Any]]:
        """``(field name, zenoh-ext encoder)`` in wire order (built once per class)."""
        table = cls.__dict__.get("_ENCODER_TABLE")
        if table is None:
            table = [(name, _ENCODERS[kind]) for name, kind in cls.SCHEMA]
            cls._ENCODER_TABLE = table
        return table

    def encode(self, wire: str = "zenoh-ext") -> bytes:
        """The payload bytes of this message in ``wire`` format."""
        if wire == "zenoh-ext":
            return b"".join([encode(getattr(self, name)) for name, encode in self._encoders()])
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
        pos, values = 0, {}
        for name, kind in cls.SCHEMA:
            values[name], pos = _read(kind, data, pos)
        if pos != len(data):  # z_deserialize would ignore them: refused here
            raise PayloadError(MALFORMED, f"{cls.__name__}: {len(data) - pos} trailing bytes")
        return values

    @classmethod
    def _decode_json(cls, data: bytes) -> dict[str, Any]:
        # no message nests deeper than an object of arrays: a payload with more opening
        # brackets than MAX_JSON_BRACKETS is refused before the parser recurses into it (a
        # deep nesting exhausts the recursion limit, and a garbage collection callback run at
        # that depth is a fatal error of the interpreter, seen in a thread of the node)
        if data.count(b"[") + data.count(b"{") > MAX_JSON_BRACKETS:
            raise PayloadError(MALFORMED, f"not a JSON {cls.__name__}: more than "
                               f"{MAX_JSON_BRACKETS} brackets")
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
