"""The attachment rmw_zenoh puts on every published sample (pure).

rmw_zenoh writes it with zenoh's ``ext`` serializer: ``int64`` sequence number (from 1), ``int64`` source
timestamp (UNIX-epoch ns of the publishing clock), then the publisher's gid as a ``std::array<uint8_t, 16>``,
which that serializer writes as a sequence: its length as a LEB128 varint (one byte, 16) and the 16 bytes.
Little-endian throughout: 33 bytes in all.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from doanet.services.ros2.rmw import GID_SIZE

_HEAD = struct.Struct("<qqB")
SIZE = _HEAD.size + GID_SIZE


@dataclass(frozen=True)
class Attachment:
    sequence_number: int
    source_timestamp_ns: int
    source_gid: bytes


def encode_attachment(att: Attachment) -> bytes:
    if len(att.source_gid) != GID_SIZE:
        raise ValueError(f"a gid has {GID_SIZE} bytes, not {len(att.source_gid)}")
    return _HEAD.pack(att.sequence_number, att.source_timestamp_ns, GID_SIZE) + att.source_gid


def decode_attachment(data: bytes) -> Attachment:
    """``ValueError`` unless ``data`` is exactly one rmw_zenoh attachment."""
    if len(data) != SIZE:
        raise ValueError(f"an rmw_zenoh attachment has {SIZE} bytes, got {len(data)}")
    seq, stamp, n = _HEAD.unpack_from(data)
    if n != GID_SIZE:
        raise ValueError(f"gid length {n}, expected {GID_SIZE}")
    return Attachment(seq, stamp, bytes(data[_HEAD.size:]))
