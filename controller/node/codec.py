"""The payload codec: wire kinds, their zenoh-ext and JSON forms, and the Message base.

One schema per message, derived once. Each field of a message dataclass says how it goes on
the wire with :func:`wire` (``dataclasses.field`` metadata): its *kind*, and for a float
vector the size it must have (the number of joints ``n``, or a task's target field lengths).
The :func:`message` decorator reads those fields once, at import, into the class's tables:
the zenoh-ext encoders and readers, the JSON converters, the JSON keys, and the sized fields
that :meth:`Message.check_sizes` checks. Neither codec has a per-message field list of its
own; the messages themselves are in :mod:`controller.node.wire`.

Kinds, their zenoh-ext form (``zenoh.ext.z_serialize`` of a tuple of the fields, in field
order, little-endian, see ``docs/node.md``) and their JSON form (one object, the field names
as keys):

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

Units are the fields' own (stamps [ns since the UNIX epoch], positions [rad or m], times
[s], ...); the codec moves values, it never scales them.

Both directions of zenoh-ext are done here with ``struct`` and numpy, byte for byte what
``z_serialize`` / ``z_deserialize`` produce and accept (tests/test_wire.py compares them), at a
fraction of the per-message cost. Decoding is strict: field by field, every declared length
must fit in the bytes received (checked before anything is allocated), canonical LEB128,
valid UTF-8, no trailing bytes; a JSON payload must be an object with exactly the
known keys and the right types. Every failure raises :class:`PayloadError` with a short
``reason`` used by the node's drop counters. Lengths and finiteness of the sized vectors are
checked once, at the receiving boundary, by :meth:`Message.check_sizes` (from
``JointState.validate`` and ``Target.validate`` in the node's input checks, directly by the
simulator for a command); nothing downstream checks them again.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import struct
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, ClassVar, NamedTuple, TypeVar

import numpy as np
import zenoh.ext as zext

from controller.errors import WireError
from controller.node import WIRE_FORMATS

if TYPE_CHECKING:
    from typing_extensions import Self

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


# ---------------------------------------------------------------- z_serialize objects
def _z_i64(value: Any) -> Any:
    return zext.Int64(int(value))


def _z_f64s(value: Any) -> list[float]:
    return np.asarray(value, dtype=float).reshape(-1).tolist()


def _z_i64s(value: Any) -> list[Any]:
    return [zext.Int64(int(v)) for v in value]


def _z_strs(value: Any) -> list[str]:
    return [str(v) for v in value]


def _z_i64_map(value: Any) -> dict[str, Any]:
    return {str(k): zext.Int64(int(v)) for k, v in value.items()}


def _z_f64s_map(value: Any) -> dict[str, list[float]]:
    return {str(k): np.asarray(v, dtype=float).reshape(-1).tolist() for k, v in value.items()}


# ---------------------------------------------------------------- zenoh-ext encoding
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
    """The Struct and argument list that pack a ``map<i64>`` with these keys in one call.

    The Struct packs the count and the ``(key bytes, value)`` pairs; the argument list has the
    key bytes in place and 0 in the value slots (``args[2::2]``, where the values go).
    """
    key_bytes = [_leb128_bytes(len(keys))] + [_str_bytes(str(k)) for k in keys]
    fmt = "<" + f"{len(key_bytes[0])}s" + "".join(f"{len(kb)}sq" for kb in key_bytes[1:])
    args: list[Any] = [key_bytes[0]]
    for kb in key_bytes[1:]:
        args += [kb, 0]
    return struct.Struct(fmt), args


def _i64_map_bytes(value: Any) -> bytes:
    """``map<i64>``: count, then (str key, i64 value) pairs.

    One ``struct`` call for key sets seen before (counters keep their keys from cycle to cycle).
    """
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


# ---------------------------------------------------------------- zenoh-ext decoding
# Every reader takes (payload, position) and returns (plain Python / numpy value, next
# position). Every declared length is checked against the bytes actually left before anything
# is read or allocated (zenoh 1.10's ``z_deserialize`` trusts them: a string declaring 2**63
# bytes aborts the process on allocation), LEB128 counts must be canonical, strings valid
# UTF-8; any failure is MALFORMED. The result equals ``z_deserialize`` of the same bytes
# (tests/test_wire.py checks it), without building Python lists of floats first.
def _leb128(data: bytes, pos: int) -> tuple[int, int]:
    """(value, next position) of the canonical unsigned LEB128 at ``data[pos:]``."""
    if pos < len(data) and data[pos] < 0x80:  # one byte: almost every count on the wire
        return data[pos], pos + 1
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


def _read_i64(data: bytes, pos: int) -> tuple[int, int]:
    if pos + 8 > len(data):
        raise PayloadError(MALFORMED, "a i64 runs past the end of the payload")
    return _UNPACK_I64(data, pos)[0], pos + 8


def _read_f64(data: bytes, pos: int) -> tuple[float, int]:
    if pos + 8 > len(data):
        raise PayloadError(MALFORMED, "a f64 runs past the end of the payload")
    return _UNPACK_F64(data, pos)[0], pos + 8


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


def _read_i64s(data: bytes, pos: int) -> tuple[list[int], int]:
    count, pos = _leb128(data, pos)
    end = _need(data, pos, 8 * count, "i64[]")
    return list(struct.unpack_from(f"<{count}q", data, pos)), end


def _element_count(data: bytes, pos: int) -> tuple[int, int]:
    """The LEB128 count of a ``str[]`` or map at ``pos`` (each element takes >= 1 byte)."""
    count, pos = _leb128(data, pos)
    if count > len(data) - pos:
        raise PayloadError(MALFORMED, f"{count} elements declared, {len(data) - pos} bytes left")
    return count, pos


def _read_strs(data: bytes, pos: int) -> tuple[list[str], int]:
    count, pos = _element_count(data, pos)
    items = []
    for _ in range(count):
        item, pos = _read_str(data, pos)
        items.append(item)
    return items, pos


def _map_reader(read_value: Callable[[bytes, int], tuple[Any, int]]) -> Callable[..., Any]:
    """The reader of a ``map<...>`` whose values ``read_value`` reads."""
    def read(data: bytes, pos: int) -> tuple[dict[str, Any], int]:
        count, pos = _element_count(data, pos)
        out: dict[str, Any] = {}
        for _ in range(count):
            key, pos = _read_str(data, pos)
            out[key], pos = read_value(data, pos)
        return out, pos
    return read


# ---------------------------------------------------------------- JSON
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


def _json_f64s(value: Any, where: str) -> np.ndarray:
    return np.array([_json_number(v, where) for v in _json_list(value, where)], dtype=float)


def _json_i64s(value: Any, where: str) -> list[int]:
    return [_json_int(v, where) for v in _json_list(value, where)]


def _json_strs(value: Any, where: str) -> list[str]:
    return [_json_str(v, where) for v in _json_list(value, where)]


def _json_map(from_json: Callable[[Any, str], Any]) -> Callable[[Any, str], dict[str, Any]]:
    """The JSON reader of a ``map<...>`` whose values ``from_json`` reads."""
    def read(value: Any, where: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise PayloadError(MALFORMED, f"{where}: expected an object")
        return {k: from_json(v, f"{where}.{k}") for k, v in value.items()}
    return read


# ---------------------------------------------------------------- the kinds
class Kind(NamedTuple):
    """One wire kind: the functions that write and read it in both formats.

    Attributes:
        name: ``"i64"``, ``"f64[]"``, ... (the tables above, docs/node.md).
        to_bytes: value -> zenoh-ext bytes (WireError when an integer is outside int64).
        read: (payload, position) -> (value, next position); PayloadError on bad bytes.
        to_z: value -> the object ``zenoh.ext.z_serialize`` encodes as this kind; also the
            JSON-ready value (``zenoh.ext.Int64`` is an ``int``).
        from_json: (JSON value, where) -> value; PayloadError on a wrong type.
    """

    name: str
    to_bytes: Callable[[Any], bytes]
    read: Callable[[bytes, int], tuple[Any, int]]
    to_z: Callable[[Any], Any]
    from_json: Callable[[Any, str], Any]


#: every wire kind by name
KINDS: dict[str, Kind] = {kind.name: kind for kind in (
    Kind("i64", _i64_bytes, _read_i64, _z_i64, _json_int),
    Kind("f64", _f64_bytes, _read_f64, float, _json_number),
    Kind("str", _str_value_bytes, _read_str, str, _json_str),
    Kind("f64[]", _f64s_bytes, _read_f64s, _z_f64s, _json_f64s),
    Kind("i64[]", _i64s_bytes, _read_i64s, _z_i64s, _json_i64s),
    Kind("str[]", _strs_bytes, _read_strs, _z_strs, _json_strs),
    Kind("map<i64>", _i64_map_bytes, _map_reader(_read_i64), _z_i64_map, _json_map(_json_int)),
    Kind("map<f64[]>", _f64s_map_bytes, _map_reader(_read_f64s), _z_f64s_map,
         _json_map(_json_f64s)),
)}


def _to_z(kind: str, value: Any) -> Any:
    """Python value -> the object ``z_serialize`` encodes as ``kind``.

    ``z_serialize`` is the reference codec of tests/test_wire.py.
    """
    return KINDS[kind].to_z(value)


# ---------------------------------------------------------------- the schema
#: the key of a field's :class:`Wire` in its ``dataclasses.field`` metadata
WIRE = "wire"


class Wire(NamedTuple):
    """How one message field goes on the wire (in its ``dataclasses.field`` metadata).

    Attributes:
        kind: its wire kind (a key of :data:`KINDS`).
        size: for an ``f64[]``: the name of the size it must have, an ``int`` given to
            :meth:`Message.check_sizes` (e.g. ``"n"``, the number of joints); for a
            ``map<f64[]>``: the name of a mapping entry name -> size given there (e.g. a
            task's ``target_fields``). None: any length, finiteness not checked either.
        or_empty: a sized ``f64[]`` may also be empty (e.g. a velocity not measured).
        optional: a JSON sender may leave the key out (it decodes as an empty ``f64[]``).
        flat: a ``map<...>`` whose entries sit at the top level of the JSON object (its
            other keys are the message's other fields).
    """

    kind: str
    size: str | None = None
    or_empty: bool = False
    optional: bool = False
    flat: bool = False


def wire(kind: str, *, size: str | None = None, or_empty: bool = False, optional: bool = False,
         flat: bool = False) -> dict[str, Wire]:
    """The ``dataclasses.field`` metadata of a message field: ``{WIRE: Wire(...)}``.

    Use as ``stamp_ns: int = field(metadata=wire("i64"))``.

    Args:
        kind: the wire kind (``"i64"``, ``"f64[]"``, ...).
        size: the name of the size an ``f64[]`` must have, or of the entry name -> size
            mapping of a ``map<f64[]>`` (see :class:`Wire`); None: any length, finiteness not
            checked either.
        or_empty: a sized ``f64[]`` may also be empty.
        optional: a JSON sender may leave the key out (it decodes as an empty ``f64[]``).
        flat: a ``map<...>`` whose entries sit at the top level of the JSON object.
    """
    if kind not in KINDS:
        raise KeyError(f"unknown wire kind {kind!r}; known: {', '.join(KINDS)}")
    return {WIRE: Wire(kind, size, or_empty, optional, flat)}


def _require_finite(arr: np.ndarray, what: str) -> None:
    """NON_FINITE unless every value of the 1-D ``arr`` is finite.

    A NaN or inf makes the (Python float) sum non-finite; only then the exact check runs (a
    finite sum that overflows passes it). 0.3 us instead of 1.7 us for ``np.isfinite`` on a
    7-vector; it runs after the length check, so ``arr`` is never long.
    """
    if not math.isfinite(sum(arr.tolist())) and not np.isfinite(arr).all():
        raise PayloadError(NON_FINITE, f"{what} has NaN or inf")


_FLOAT = np.dtype(float)


def _float_vector(value: Any) -> np.ndarray:
    """``value`` as a 1-D float64 array (itself when it is one already)."""
    if type(value) is np.ndarray and value.dtype is _FLOAT and value.ndim == 1:
        return value
    return np.asarray(value, dtype=float).reshape(-1)


M = TypeVar("M", bound="Message")


class Message:
    """Base of every wire message: a dataclass whose fields carry their :class:`Wire`.

    Subclasses are built with ``@message`` over ``@dataclass(eq=False)`` and declare every
    field as ``field(metadata=wire(kind, ...))``; the field order is the wire order.
    ``SCHEMA`` (``(name, kind)`` pairs in wire order) and the codec tables are derived from
    the fields by :func:`message`.
    On construction every ``f64[]`` value (also inside a ``map<f64[]>``) becomes a 1-D float64
    array; decoding builds the message from values already in that form.
    """

    SCHEMA: ClassVar[tuple[tuple[str, str], ...]] = ()
    #: (field name, zenoh-ext encoder), in wire order
    _ZEXT_ENCODERS: ClassVar[tuple[tuple[str, Callable[[Any], bytes]], ...]] = ()
    #: (field name, zenoh-ext reader), in wire order
    _ZEXT_READERS: ClassVar[tuple[tuple[str, Callable[..., Any]], ...]] = ()
    #: (field name, kind, its Wire), in wire order
    _FIELDS: ClassVar[tuple[tuple[str, Kind, Wire], ...]] = ()
    _NAMES: ClassVar[frozenset[str]] = frozenset()
    _FLAT: ClassVar[str | None] = None
    #: field names of the ``f64[]`` (not in a map) and ``map<f64[]>`` values
    _VECTORS: ClassVar[tuple[str, ...]] = ()
    _VECTOR_MAPS: ClassVar[tuple[str, ...]] = ()
    #: sized fields: (field name, size name, or_empty, is a map), in wire order
    _SIZED: ClassVar[tuple[tuple[str, str, bool, bool], ...]] = ()
    #: the sized ``f64[]`` fields (checked for finiteness after every length)
    _SIZED_VECTORS: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        values = self.__dict__
        for name in self._VECTORS:
            values[name] = _float_vector(values[name])
        for name in self._VECTOR_MAPS:
            values[name] = {k: _float_vector(v) for k, v in values[name].items()}

    # ------------------------------------------------------------------ checks
    def check_sizes(self, **sizes: Any) -> Self:
        """Check the sized fields (:attr:`Wire.size`) against ``sizes``, once, at the boundary.

        First the length of every sized ``f64[]``, then their finiteness, in field order; a
        ``map<f64[]>`` entry by entry: its name must be a key of the mapping, its length the
        mapping's value, its values finite. Raises :class:`PayloadError` (``wrong_length``,
        ``unknown_field``, ``non_finite``) at the first failure.

        Args:
            sizes: each size the fields name: an ``int`` (number of values) or a mapping
                entry name -> number of values.

        Returns:
            self.
        """
        for name, size_name, or_empty, is_map in self._SIZED:
            value = getattr(self, name)
            size = sizes[size_name]
            if is_map:
                for key, entry in value.items():
                    if key not in size:
                        raise PayloadError(UNKNOWN_FIELD, f"field {key!r} not in {sorted(size)}")
                    if entry.shape != (size[key],):
                        raise PayloadError(WRONG_LENGTH, f"field {key!r} has {entry.size} "
                                           f"values, expected {size[key]}")
                    _require_finite(entry, f"field {key!r}")
            elif or_empty:
                if value.size not in (0, size):
                    raise PayloadError(WRONG_LENGTH, f"{name} has {value.size} values, "
                                       f"expected 0 or {size}")
            elif value.shape != (size,):
                raise PayloadError(WRONG_LENGTH, f"{name} has {value.size} values, expected {size}")
        for name in self._SIZED_VECTORS:
            _require_finite(getattr(self, name), name)
        return self

    # ------------------------------------------------------------------ encoding
    def encode(self, wire: str = "zenoh-ext") -> bytes:
        """The payload bytes of this message in ``wire`` format."""
        if wire == "zenoh-ext":
            return b"".join([encode(getattr(self, name)) for name, encode in self._ZEXT_ENCODERS])
        if wire == "json":
            obj: dict[str, Any] = {}
            for name, kind, spec in self._FIELDS:
                value = kind.to_z(getattr(self, name))
                if spec.flat:
                    obj.update(value)
                elif spec.optional and len(value) == 0:
                    continue
                else:
                    obj[name] = value
            return json.dumps(obj, allow_nan=False, separators=(",", ":")).encode()
        raise WireError(f"unknown wire format {wire!r}; known: {', '.join(WIRE_FORMATS)}")

    # ------------------------------------------------------------------ decoding
    @classmethod
    def decode(cls, data: bytes | bytearray | memoryview, wire: str = "zenoh-ext") -> Self:
        """Decode ``data`` (``wire`` format) into a message; :class:`PayloadError` on failure."""
        if len(data) > MAX_PAYLOAD_BYTES:
            raise PayloadError(OVERSIZED, f"{len(data)} bytes > {MAX_PAYLOAD_BYTES}")
        if wire == "zenoh-ext":
            values = cls._decode_zext(bytes(data))
        elif wire == "json":
            values = cls._decode_json(bytes(data))
        else:
            raise WireError(f"unknown wire format {wire!r}; known: {', '.join(WIRE_FORMATS)}")
        # the decoded values are already in their constructed form (1-D float64 arrays, ints,
        # lists, dicts): filled in without __init__ / __post_init__ converting them again
        msg = cls.__new__(cls)
        msg.__dict__.update(values)
        return msg

    @classmethod
    def _decode_zext(cls, data: bytes) -> dict[str, Any]:
        pos, values = 0, {}
        for name, read in cls._ZEXT_READERS:
            values[name], pos = read(data, pos)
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
        names = cls._NAMES
        for name, kind, spec in cls._FIELDS:
            if spec.flat:
                rest = {k: v for k, v in obj.items() if k not in names}
                values[name] = kind.from_json(rest, name)
            elif name in obj:
                values[name] = kind.from_json(obj[name], name)
            elif spec.optional:
                values[name] = np.zeros(0)
            else:
                raise PayloadError(MALFORMED, f"{cls.__name__}: missing key {name!r}")
        if cls._FLAT is None:
            extra = sorted(set(obj) - names)
            if extra:
                raise PayloadError(UNKNOWN_FIELD, f"{cls.__name__}: unknown keys {extra}")
        return values


def message(cls: type[M]) -> type[M]:
    """Derive the wire schema of a message dataclass from its fields' :class:`Wire`, once.

    Use over ``@dataclass(eq=False)``. Fills ``SCHEMA`` and the codec tables of ``cls``
    (see :class:`Message`); a field without a :func:`wire` kind is an error.
    """
    if not (dataclasses.is_dataclass(cls) and issubclass(cls, Message)):
        raise TypeError(f"{cls.__name__}: @message goes over @dataclass on a Message subclass")
    specs: list[tuple[str, Wire]] = []
    for f in dataclasses.fields(cls):
        spec = f.metadata.get(WIRE)
        if not isinstance(spec, Wire):
            raise TypeError(f"{cls.__name__}.{f.name}: no wire kind "
                            "(declare it as field(metadata=wire(...)))")
        specs.append((f.name, spec))
    flat = [name for name, spec in specs if spec.flat]
    if len(flat) > 1 or any(not spec.kind.startswith("map<") for _, spec in specs if spec.flat):
        raise TypeError(f"{cls.__name__}: at most one flat field, and it must be a map")
    for name, spec in specs:
        if spec.size is not None and spec.kind not in ("f64[]", "map<f64[]>"):
            raise TypeError(f"{cls.__name__}.{name}: only f64[] and map<f64[]> have a size")
    cls.SCHEMA = tuple((name, spec.kind) for name, spec in specs)
    cls._ZEXT_ENCODERS = tuple((name, KINDS[spec.kind].to_bytes) for name, spec in specs)
    cls._ZEXT_READERS = tuple((name, KINDS[spec.kind].read) for name, spec in specs)
    cls._FIELDS = tuple((name, KINDS[spec.kind], spec) for name, spec in specs)
    cls._NAMES = frozenset(name for name, _ in specs)
    cls._FLAT = flat[0] if flat else None
    cls._VECTORS = tuple(name for name, spec in specs if spec.kind == "f64[]")
    cls._VECTOR_MAPS = tuple(name for name, spec in specs if spec.kind == "map<f64[]>")
    cls._SIZED = tuple((name, spec.size, spec.or_empty, spec.kind == "map<f64[]>")
                       for name, spec in specs if spec.size is not None)
    cls._SIZED_VECTORS = tuple(name for name, spec in specs
                               if spec.size is not None and spec.kind == "f64[]")
    return cls
