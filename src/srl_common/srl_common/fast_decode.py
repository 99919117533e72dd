"""Deserialising a stream of ``sensor_msgs/JointState`` records as rosbags does, faster.

A recorded joint-state stream repeats its frame id and joint names in every message, and
decoding them (a length check and a UTF-8 decode per string) is most of what rosbags'
deserialiser does per message. ``JointStateDecoder`` decodes the first message of a stream
with rosbags (``Typestore.deserialize_cdr``) and remembers the bytes of its frame id and
names; a later message whose bytes there are the same gets the remembered strings (a new
list of the same names) and has only its stamp and float64 sequences read, the way rosbags'
generated little-endian deserialiser reads them (CDR alignment, the sequence-length check,
``numpy.frombuffer`` on the payload, the trailing-size check). Anything else (another
encapsulation, other names, a length that does not fit) goes to rosbags, which decodes it or
raises its own error: the result is rosbags' message, field for field, or rosbags' error.
"""

from __future__ import annotations

import struct
from typing import Any

import numpy as np
from rosbags.typesys.store import Typestore

JOINT_STATE = 'sensor_msgs/msg/JointState'
_STAMP = struct.Struct('<iI')
_UINT32 = struct.Struct('<I')


def names_end(data: bytes) -> int:
    """Where the ``name`` sequence of a JointState payload (after the encapsulation) ends:
    after the stamp (8 bytes), the frame id (length, bytes with NUL) and the names, each name
    aligned to 4 bytes. The payload must have decoded (the lengths are in range)."""
    pos = 8
    pos += 4 + _UINT32.unpack_from(data, pos)[0]
    pos = (pos + 3) & -4
    count = _UINT32.unpack_from(data, pos)[0]
    pos += 4
    for _ in range(count):
        pos = (pos + 3) & -4
        pos += 4 + _UINT32.unpack_from(data, pos)[0]
    return pos


class JointStateDecoder:
    """``decode(rawdata)`` equals ``typestore.deserialize_cdr(rawdata, JOINT_STATE)`` (one
    decoder per stream: it remembers the stream's last frame id and names)."""

    def __init__(self, typestore: Typestore) -> None:
        self.typestore = typestore
        t = typestore.types
        self._time, self._header = t['builtin_interfaces/msg/Time'], t['std_msgs/msg/Header']
        self._joint_state = t[JOINT_STATE]
        self._max_sequence = typestore.max_sequence_length
        self._known: tuple[bytes, str, list[str]] | None = None  # (frame id + names bytes, frame, names)
        self.fast = 0  # messages decoded without rosbags (for tests and benchmarks)

    def decode(self, rawdata: bytes) -> Any:
        known = self._known
        if known is not None and rawdata[:2] == b'\x00\x01':
            data = rawdata[4:]
            prefix = known[0]
            end = 8 + len(prefix)
            if data[8:end] == prefix:
                msg = self._decode_known(rawdata, data, end, known)
                if msg is not None:
                    self.fast += 1
                    return msg
        msg = self.typestore.deserialize_cdr(rawdata, JOINT_STATE)  # rosbags' result, or its error
        if rawdata[:2] == b'\x00\x01':
            data = rawdata[4:]
            self._known = (data[8:names_end(data)], msg.header.frame_id, list(msg.name))
        return msg

    def _decode_known(self, rawdata: bytes, data: bytes, pos: int, known: tuple[bytes, str, list[str]]
                      ) -> Any | None:
        """The message when the rest of the payload reads as rosbags reads it; None otherwise
        (rosbags then decodes it, or says what is wrong)."""
        size_all = len(data)
        arrays = []
        for _ in range(3):  # position, velocity, effort: float64[]
            pos = (pos + 3) & -4
            if pos + 4 > size_all:
                return None
            size = _UINT32.unpack_from(data, pos)[0]
            pos += 4
            if pos + size * 8 > size_all or size > self._max_sequence:  # rosbags' check_sequence
                return None
            if size:
                pos = (pos + 7) & -8
                if pos + size * 8 > size_all:
                    return None
            arrays.append(np.frombuffer(data, dtype=np.float64, count=size, offset=pos))
            pos += size * 8
        if pos + 4 + 3 < len(rawdata):  # rosbags: CDR message size mismatch
            return None
        sec, nanosec = _STAMP.unpack_from(data, 0)
        header = self._header(self._time(sec, nanosec), known[1])
        return self._joint_state(header, list(known[2]), *arrays)
