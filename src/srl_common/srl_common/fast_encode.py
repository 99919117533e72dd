"""Serialising ``srl_interfaces/msg/SrlCommand`` as rosbags does, faster (no rclpy).

rosbags' generic serialiser walks the message definition per message (~20 us for a command);
an offline run writes one command per joint state. ``serialize_command`` writes the same
little-endian CDR bytes directly: the encapsulation header ``00 01 00 00``, then each field at
its CDR alignment (relative to the payload start) in definition order,

    header (stamp: int32 sec, uint32 nanosec; frame_id: string), source: string,
    dof_names: string[], dof_modes: uint8[], values: float64[], valid: bool,
    confidence: float32, has_target: bool, target_id: string, target: 3 x float64,

a string being uint32 length (with the NUL), its UTF-8 bytes and a NUL, a sequence a uint32
count and its elements (a float64 payload 8-aligned when not empty, as rosbags aligns it). It
takes the messages ``MessageFactory`` builds (numpy sequences of the CDR element types) and
gives None for anything else, which the caller then hands to rosbags
(``test_fast_encode``: byte-equal to ``Typestore.serialize_cdr`` over varied commands).
"""

from __future__ import annotations

import struct
from typing import Any

import numpy as np

SRL_COMMAND = 'srl_interfaces/msg/SrlCommand'
_HEADER = b'\x00\x01\x00\x00'
_STAMP = struct.Struct('<iI')
_UINT32 = struct.Struct('<I')
_FLOAT32 = struct.Struct('<f')
_POINT = struct.Struct('<ddd')
_PAD = b'\x00' * 8


def _string(parts: list[bytes], pos: int, text: str) -> int:
    """Append a CDR string at ``pos`` (payload offset, 4-aligned first); the new offset."""
    pad = -pos & 3
    data = text.encode()
    parts.append(_PAD[:pad] + _UINT32.pack(len(data) + 1) + data + b'\x00')
    return pos + pad + 4 + len(data) + 1


def serialize_command(msg: Any) -> bytes | None:
    """The CDR bytes of an SrlCommand, or None when a field is not of the expected type."""
    modes, values = msg.dof_modes, msg.values
    stamp = msg.header.stamp
    if not (isinstance(modes, np.ndarray) and modes.dtype == np.uint8 and modes.ndim == 1
            and isinstance(values, np.ndarray) and values.dtype == np.float64 and values.ndim == 1
            and isinstance(msg.valid, bool) and isinstance(msg.has_target, bool)
            and isinstance(msg.dof_names, list)):
        return None
    parts = [_HEADER, _STAMP.pack(stamp.sec, stamp.nanosec)]
    pos = _string(parts, 8, msg.header.frame_id)
    pos = _string(parts, pos, msg.source)
    pad = -pos & 3
    parts.append(_PAD[:pad] + _UINT32.pack(len(msg.dof_names)))
    pos += pad + 4
    for name in msg.dof_names:
        pos = _string(parts, pos, name)
    pad = -pos & 3
    parts.append(_PAD[:pad] + _UINT32.pack(modes.size) + modes.tobytes())
    pos += pad + 4 + modes.size
    pad = -pos & 3
    parts.append(_PAD[:pad] + _UINT32.pack(values.size))
    pos += pad + 4
    if values.size:
        pad = -pos & 7
        parts.append(_PAD[:pad] + values.astype('<f8', copy=False).tobytes())
        pos += pad + 8 * values.size
    pad = -(pos + 1) & 3  # valid (1 byte), then confidence 4-aligned
    parts.append(b'\x01' if msg.valid else b'\x00')
    parts.append(_PAD[:pad] + _FLOAT32.pack(msg.confidence))
    pos += 1 + pad + 4
    parts.append(b'\x01' if msg.has_target else b'\x00')
    pos = _string(parts, pos + 1, msg.target_id)
    pad = -pos & 7
    target = msg.target
    parts.append(_PAD[:pad] + _POINT.pack(target.x, target.y, target.z))
    return b''.join(parts)
