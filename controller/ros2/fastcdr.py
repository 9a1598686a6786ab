"""Accelerated copies of rosbags' CDR for the messages of every cycle (and /diagnostics).

rosbags (the reference, :class:`~controller.ros2.messages.Ros2Messages`) decodes a 9-joint
``sensor_msgs/msg/JointState`` in ~20 us of pure Python (a generated reader, every name
checked and decoded) and encodes a ``std_msgs/msg/Float64MultiArray`` in ~3.5 us: most of what
``--ros2`` added to a 1 kHz cycle (docs/ros2.md, "Cost per cycle"). These are the only
hand-written CDR paths, each tested equal to rosbags on random messages
(tests/test_ros2_fastcdr.py):

- :class:`JointStateReader` reads a little-endian JointState with the checks of rosbags'
  generated reader (string lengths and terminators, UTF-8, sequence counts against the bytes
  left, at most 3 trailing bytes) and keeps the bytes of the last ``frame_id`` and ``name``:
  when the next message carries the same bytes (a driver sends the same names every time),
  they are not checked and decoded again (same bytes, same values). It *declines* (returns
  None) anything else: big-endian or unknown encapsulation, any check that fails, a type
  store whose JointState differs. The caller then runs rosbags, so bad input is rejected by
  rosbags itself, with its error and the same drop reason.
- :class:`Float64ArrayWriter` writes the CDR of ``Float64MultiArray`` with an empty layout: a
  fixed prefix per length (encapsulation header, no dims, data_offset 0, the count, padding
  to 8) followed by the float64 bytes.
- :class:`DiagnosticsWriter` writes ``/diagnostics`` (10 Hz, ~45 strings: 0.1-0.2 ms through
  rosbags' message objects, one late cycle in a hundred).

CDR here is XCDR1 as ROS 2 writes it: every primitive aligned to its size, relative to the end
of the 4-byte encapsulation header; a string is a uint32 length (terminator included), the
bytes, a zero byte; a sequence is a uint32 count then its elements.
"""

from __future__ import annotations

import struct
from typing import Any, NamedTuple

import numpy as np

#: encapsulation header of little-endian plain CDR (what rmw_zenoh publishes)
CDR_LE = b"\x00\x01"
_STAMP = struct.Struct("<iI")  # header.stamp.sec, header.stamp.nanosec
_U32 = struct.Struct("<I")
_F64 = np.dtype("<f8")
_EMPTY = np.zeros(0, dtype=_F64)
_EMPTY.flags.writeable = False  # shared by every message with an empty sequence
_frombuffer = np.frombuffer
_PADS = (b"", b"\0", b"\0\0", b"\0\0\0")
_new = tuple.__new__  # a NamedTuple without its Python-level __new__ (0.1 us against 0.8 us)


class CdrJointState(NamedTuple):
    """A ``sensor_msgs/msg/JointState`` read by :class:`JointStateReader`.

    Attributes:
        sec: ``header.stamp.sec`` [s since the UNIX epoch].
        nanosec: ``header.stamp.nanosec`` [ns].
        frame_id: ``header.frame_id``.
        name: joint names (a new list each message).
        position: float64 values (read-only views of the payload), as rosbags gives them.
        velocity: float64 values, possibly empty.
        effort: float64 values, possibly empty.
    """

    sec: int
    nanosec: int
    frame_id: str
    name: list[str]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray

    @property
    def stamp_ns(self) -> int:
        """The header's stamp [ns since the UNIX epoch]."""
        return self.sec * 1_000_000_000 + self.nanosec


def _plain(desc: Any) -> Any:
    """A rosbags field description with its enums as names, all the way down."""
    if isinstance(desc, tuple):
        return tuple(_plain(d) for d in desc)
    return getattr(desc, "name", desc)


def _layout_matches(store: Any, expected: dict[str, list[tuple[str, Any]]]) -> bool:
    """Whether ``store`` (a rosbags Typestore) defines each type's fields as ``expected``."""
    try:
        return all([(name, _plain(desc)) for name, desc in store.get_msgdef(t).fields] == fields
                   for t, fields in expected.items())
    except KeyError:
        return False


_STRING = ("BASE", ("string", 0))
_F64_SEQ = ("SEQUENCE", (("BASE", ("float64", 0)), 0))
_HEADER_LAYOUT = {
    "std_msgs/msg/Header": [("stamp", ("NAME", "builtin_interfaces/msg/Time")),
                            ("frame_id", _STRING)],
    "builtin_interfaces/msg/Time": [("sec", ("BASE", ("int32", 0))),
                                    ("nanosec", ("BASE", ("uint32", 0)))],
}
_JOINT_STATE_LAYOUT = {
    "sensor_msgs/msg/JointState": [("header", ("NAME", "std_msgs/msg/Header")),
                                   ("name", ("SEQUENCE", (_STRING, 0))),
                                   ("position", _F64_SEQ), ("velocity", _F64_SEQ),
                                   ("effort", _F64_SEQ)],
    **_HEADER_LAYOUT,
}
_DIAGNOSTICS_LAYOUT = {
    "diagnostic_msgs/msg/DiagnosticArray": [
        ("header", ("NAME", "std_msgs/msg/Header")),
        ("status", ("SEQUENCE", (("NAME", "diagnostic_msgs/msg/DiagnosticStatus"), 0)))],
    "diagnostic_msgs/msg/DiagnosticStatus": [
        ("level", ("BASE", ("byte", 0))), ("name", _STRING), ("message", _STRING),
        ("hardware_id", _STRING),
        ("values", ("SEQUENCE", (("NAME", "diagnostic_msgs/msg/KeyValue"), 0)))],
    "diagnostic_msgs/msg/KeyValue": [("key", _STRING), ("value", _STRING)],
    **_HEADER_LAYOUT,
}


def joint_state_layout_matches(store: Any) -> bool:
    """Whether ``store`` (a rosbags Typestore) defines JointState as the reader reads it."""
    return _layout_matches(store, _JOINT_STATE_LAYOUT)


def diagnostics_layout_matches(store: Any) -> bool:
    """Whether ``store`` defines DiagnosticArray as :class:`DiagnosticsWriter` writes it."""
    return _layout_matches(store, _DIAGNOSTICS_LAYOUT)


class JointStateReader:
    """Reads little-endian CDR ``sensor_msgs/msg/JointState`` fast, or declines (None).

    Args:
        store: the rosbags Typestore the messages belong to (its JointState layout and
            ``max_sequence_length``; a different layout disables the reader).
        max_bytes: payloads longer than this are declined (the caller's size limit applies).
    """

    def __init__(self, store: Any, *, max_bytes: int) -> None:
        self.enabled = joint_state_layout_matches(store)
        self._max_seq = int(store.max_sequence_length)
        self._max_bytes = int(max_bytes)
        # the last message's bytes from header.frame_id to the end of name, and their values
        self._raw: bytes | None = None
        self._frame_id = ""
        self._names: list[str] = []

    def read(self, payload: bytes) -> CdrJointState | None:
        """The message in ``payload`` (bytes), or None when rosbags must decide (the module)."""
        n = len(payload)
        if (not self.enabled or n > self._max_bytes or type(payload) is not bytes
                or payload[:2] != CDR_LE):
            return None
        try:
            return self._read(payload, n)
        except (struct.error, ValueError):  # UnicodeDecodeError is a ValueError
            return None

    def _read(self, b: bytes, n: int) -> CdrJointState | None:
        # positions ``p`` are relative to the end of the encapsulation header (b[4:]), as CDR
        # alignment is; ``n - 4`` is the length rosbags' reader sees
        size = n - 4
        sec, nanosec = _STAMP.unpack_from(b, 4)
        cached = self._raw
        if cached is not None and b.startswith(cached, 12):
            frame_id, names = self._frame_id, list(self._names)
            p = 8 + len(cached)
        else:
            length = _U32.unpack_from(b, 12)[0]
            end = 12 + length
            if length < 1 or end > size or b[end + 3] != 0:
                return None
            frame_id = b[16:end + 3].decode()
            p = (end + 3) & -4
            count = _U32.unpack_from(b, p + 4)[0]
            p += 4
            if p + 5 * count > size or count > self._max_seq:
                return None
            names = []
            for _ in range(count):
                p = (p + 3) & -4
                length = _U32.unpack_from(b, p + 4)[0]
                end = p + 4 + length
                if length < 1 or end > size or b[end + 3] != 0:
                    return None
                names.append(b[p + 8:end + 3].decode())
                p = end
            self._raw, self._frame_id, self._names = b[12:p + 4], frame_id, list(names)
        p = (p + 3) & -4
        arrays = []
        for _ in range(3):  # position, velocity, effort
            count = _U32.unpack_from(b, p + 4)[0]
            p += 4
            if not count:
                arrays.append(_EMPTY)
                continue
            p = (p + 7) & -8
            if p + 8 * count > size or count > self._max_seq:
                return None
            arrays.append(_frombuffer(b, _F64, count, p + 4))  # positional: 3x faster
            p += 8 * count
        if p + 4 + 3 < n:  # rosbags: more than the padding left over
            return None
        return _new(CdrJointState, (sec, nanosec, frame_id, names, *arrays))


class Float64ArrayWriter:
    """CDR of ``std_msgs/msg/Float64MultiArray`` with an empty layout (no dims, offset 0)."""

    def __init__(self) -> None:
        self._prefix: dict[int, bytes] = {}

    def encode(self, data: np.ndarray) -> bytes:
        """The message's bytes (little-endian encapsulation) for the 1-D float64 ``data``."""
        count = int(data.shape[0])
        prefix = self._prefix.get(count)
        if prefix is None:
            # header, layout.dim count 0, layout.data_offset 0, data count: 16 bytes; then
            # (when not empty) 4 zero bytes to align the doubles to 8 (relative to byte 4)
            prefix = CDR_LE + b"\0\0" + struct.pack("<III", 0, 0, count) + (
                b"\0" * 4 if count else b"")
            self._prefix[count] = prefix
        return prefix + np.ascontiguousarray(data, dtype=_F64).tobytes()


class DiagnosticsWriter:
    """CDR of ``diagnostic_msgs/msg/DiagnosticArray`` (about 2x faster than rosbags' objects).

    Args:
        store: the rosbags Typestore (a different DiagnosticArray layout disables the writer:
            :attr:`enabled` False, the caller uses rosbags).
    """

    def __init__(self, store: Any) -> None:
        self.enabled = diagnostics_layout_matches(store)

    def encode(self, sec: int, nanosec: int, frame_id: str,
               statuses: list[tuple[int, str, str, str, list[tuple[str, str]]]]) -> bytes:
        """The message's bytes; ``statuses``: (level, name, message, hardware_id, key-values).

        ``sec`` [s] and ``nanosec`` [ns]: the header stamp; level: 0..255 (OK, WARN, ERROR,
        STALE).
        """
        out = [CDR_LE + b"\0\0" + _STAMP.pack(sec, nanosec)]
        pos = 8  # the CDR offset (after the encapsulation header)
        pack, pads = _U32.pack, _PADS

        def strings(texts: Any) -> None:  # each aligned to 4: length + 1, bytes, a zero
            nonlocal pos
            for text in texts:
                raw = text.encode()
                pad = -pos & 3
                out.append(pads[pad] + pack(len(raw) + 1) + raw + b"\0")
                pos += pad + 5 + len(raw)

        def count(k: int) -> None:  # a sequence's uint32 count, aligned to 4
            nonlocal pos
            pad = -pos & 3
            out.append(pads[pad] + pack(k))
            pos += pad + 4

        strings((frame_id,))
        count(len(statuses))
        for level, name, message, hardware_id, values in statuses:
            out.append(bytes((level,)))
            pos += 1
            strings((name, message, hardware_id))
            count(len(values))
            strings(text for kv in values for text in kv)
        return b"".join(out)
