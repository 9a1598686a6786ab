"""The attachment every rmw_zenoh sample carries: sequence number, source time, publisher GID.

Layouts (docs/ros2.md; ``rmw_zenoh_cpp/src/detail/attachment_helpers.cpp``), all zenoh-ext
serialization (integers little-endian, a sequence or string prefixed by its LEB128 length):

- ``positional`` (rmw_zenoh PR #601: jazzy 0.2.4+, rolling 0.6.0+, kilted): ``int64``
  sequence number, ``int64`` source timestamp [ns since the UNIX epoch], the 16-byte GID as
  a ``std::array<uint8_t, 16>`` (zenoh-cpp writes the length first: ``0x10``), 33 bytes.
- ``keyed`` (jazzy 0.2.0 - 0.2.3): the string ``"sequence_number"`` then the int64, the
  string ``"source_timestamp"`` then the int64, the string ``"source_gid"`` then the 16 bytes
  as a length-prefixed buffer.

The keyed layout is built and read with ``zenoh.ext`` (the zenoh-ext serializer). The
positional one is a fixed 33-byte record, packed with :mod:`struct` (one call: 0.2 us against
1.7 us to build it with ``zenoh.ext``, 1.5 us against 3.6 us to read it, on every sample of
the loop); tests/test_ros2_wire.py checks it byte for byte against ``zenoh.ext``'s output.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from zenoh import ZBytes
from zenoh.ext import Int64, ZDeserializeError, z_deserialize, z_serialize

#: bytes of a GID (rmw's ``RMW_GID_STORAGE_SIZE``)
GID_SIZE = 16
_KEYS = ("sequence_number", "source_timestamp", "source_gid")
#: the positional layout: int64 LE, int64 LE, LEB128 length (one byte: 16), 16 bytes
_POSITIONAL = struct.Struct("<qqB16s")


class AttachmentError(ValueError):
    """An attachment that is absent or does not follow the layout."""


@dataclass(frozen=True)
class Attachment:
    """One sample's attachment.

    Attributes:
        sequence_number: the publisher's counter (rmw_zenoh starts at 1).
        source_timestamp_ns: publisher clock at publication [ns since the UNIX epoch].
        gid: the publisher's 16-byte GID.
    """

    sequence_number: int
    source_timestamp_ns: int
    gid: bytes


def encode_positional(sequence_number: int, source_timestamp_ns: int, gid: bytes) -> bytes:
    """The ``positional`` attachment's bytes, without building an :class:`Attachment`.

    For the loop (0.6 us against 2.7 us through :func:`encode`); ``gid`` must be 16 bytes.
    """
    return _POSITIONAL.pack(sequence_number, source_timestamp_ns, GID_SIZE, gid)


def encode(att: Attachment, layout: str = "positional") -> bytes:
    """The attachment's bytes in ``layout`` (``positional`` or ``keyed``)."""
    if len(att.gid) != GID_SIZE:
        raise AttachmentError(f"gid of {len(att.gid)} bytes, expected {GID_SIZE}")
    if layout == "positional":
        return encode_positional(att.sequence_number, att.source_timestamp_ns, att.gid)
    seq, stamp = Int64(att.sequence_number), Int64(att.source_timestamp_ns)
    if layout == "keyed":
        payload = z_serialize((_KEYS[0], seq, _KEYS[1], stamp, _KEYS[2], bytes(att.gid)))
    else:
        raise AttachmentError(f"unknown attachment layout {layout!r}")
    return payload.to_bytes()


def check(data: bytes | None, layout: str = "positional") -> None:
    """:func:`decode`'s checks alone (what a subscriber that needs no value does).

    A ``positional`` attachment that :func:`decode` accepts passes at once (0.4 us against
    2.7 us); anything else goes to :func:`decode`, which raises its :class:`AttachmentError`.
    """
    if (layout == "positional" and data is not None and len(data) >= _POSITIONAL.size
            and data[16] == GID_SIZE):
        return
    decode(data, layout)


def decode(data: bytes | None, layout: str = "positional") -> Attachment:
    """The attachment read from ``data``; :class:`AttachmentError` when it is not one."""
    if data is None:
        raise AttachmentError("no attachment (rmw_zenoh drops such samples)")
    if layout == "positional":
        # zenoh-cpp's deserializer reads the three values and ignores what follows
        if len(data) < _POSITIONAL.size:
            raise AttachmentError(f"{len(data)} bytes, expected {_POSITIONAL.size}")
        seq, stamp, size, gid = _POSITIONAL.unpack_from(data)
        if size != GID_SIZE:
            raise AttachmentError(f"gid length {size}, expected {GID_SIZE}")
        return Attachment(seq, stamp, gid)
    try:
        if layout == "keyed":
            k0, seq, k1, stamp, k2, gid = z_deserialize(
                tuple[str, Int64, str, Int64, str, bytes], ZBytes(data))
            if (k0, k1, k2) != _KEYS:
                raise AttachmentError(f"keys {(k0, k1, k2)}, expected {_KEYS}")
        else:
            raise AttachmentError(f"unknown attachment layout {layout!r}")
    except (ZDeserializeError, TypeError, ValueError) as exc:
        if isinstance(exc, AttachmentError):
            raise
        raise AttachmentError(f"not a {layout} attachment: {exc}") from None
    if len(gid) != GID_SIZE:
        raise AttachmentError(f"gid of {len(gid)} bytes, expected {GID_SIZE}")
    return Attachment(int(seq), int(stamp), bytes(gid))
