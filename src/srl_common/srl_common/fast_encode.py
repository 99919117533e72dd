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


class CommandSerializer:
    """``serialize_command`` with the bytes around the stamp, the values and the target kept per
    layout: a run's commands repeat their frame, source, names, modes, flags and target id, so
    the bytes between the stamp and the values' payload, and from there to the target, are the
    same for all of them (their alignment depends only on those fields). At most ``LAYOUTS``
    layouts are kept (then forgotten), so a stream of ever new names cannot grow it."""

    LAYOUTS = 64

    def __init__(self) -> None:
        self._layouts: dict[tuple, tuple[bytes, bytes]] = {}

    def __call__(self, msg: Any) -> bytes | None:
        modes, values = msg.dof_modes, msg.values
        if not (isinstance(modes, np.ndarray) and modes.dtype == np.uint8 and modes.ndim == 1
                and isinstance(values, np.ndarray) and values.dtype == np.float64 and values.ndim == 1
                and isinstance(msg.valid, bool) and isinstance(msg.has_target, bool)
                and isinstance(msg.dof_names, list)):
            return None
        key = (msg.header.frame_id, msg.source, tuple(msg.dof_names), modes.tobytes(), values.size, msg.valid,
               float(msg.confidence), msg.has_target, msg.target_id)
        layout = self._layouts.get(key)
        if layout is None:
            layout = self._layout(msg)
            if len(self._layouts) >= self.LAYOUTS:
                self._layouts.clear()
            self._layouts[key] = layout
        stamp, target = msg.header.stamp, msg.target
        return b''.join((_HEADER, _STAMP.pack(stamp.sec, stamp.nanosec), layout[0],
                         values.astype('<f8', copy=False).tobytes(), layout[1],
                         _POINT.pack(target.x, target.y, target.z)))

    @staticmethod
    def _layout(msg: Any) -> tuple[bytes, bytes]:
        """The bytes between the stamp and the values' payload, and between it and the target,
        cut out of ``serialize_command``'s bytes for this message."""
        data = serialize_command(msg)
        values = msg.values.size
        start = len(data) - 24 - _tail_length(msg, values)
        payload = start - 8 * values
        return data[12:payload], data[start:len(data) - 24]


def _tail_length(msg: Any, values: int) -> int:
    """Bytes from the end of the values' payload to the target (valid, confidence, has_target,
    target_id and the paddings), recomputed from the field lengths as ``serialize_command``
    lays them out."""
    pos = 8
    for text in (msg.header.frame_id, msg.source):
        pos += (-pos & 3) + 4 + len(text.encode()) + 1
    pos += (-pos & 3) + 4
    for name in msg.dof_names:
        pos += (-pos & 3) + 4 + len(name.encode()) + 1
    pos += (-pos & 3) + 4 + msg.dof_modes.size
    pos += (-pos & 3) + 4
    if values:
        pos += (-pos & 7) + 8 * values
    end_of_values = pos
    pos += 1
    pos += (-pos & 3) + 4 + 1
    pos += (-pos & 3) + 4 + len(msg.target_id.encode()) + 1
    pos += -pos & 7
    return pos - end_of_values
