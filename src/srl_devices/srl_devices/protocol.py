"""The SRL serial frame protocol, version 1 (no rclpy; specification in PROTOCOL.md).

A frame is::

    0xA5 | length | version | type | payload (length bytes) | crc16 (little-endian)

``length`` counts the payload bytes only (0..MAX_PAYLOAD). The CRC is CRC-16/CCITT-FALSE
(polynomial 0x1021, initial value 0xFFFF, no reflection, no final xor) over ``length``,
``version``, ``type`` and the payload. Multi-byte payload fields are little-endian.
``FrameDecoder`` takes any byte stream (split anywhere, with garbage between frames) and
returns the valid frames; a frame with a bad CRC, version or length is counted and dropped,
and the decoder resynchronises on the next start byte after the bad frame's start byte.
"""

from __future__ import annotations

import binascii
from dataclasses import dataclass, field

START = 0xA5
VERSION = 1
MAX_PAYLOAD = 64
HEADER_SIZE = 4  # start, length, version, type
CRC_SIZE = 2


def crc16(data: bytes | bytearray | memoryview) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (check value of b'123456789' is 0x29B1).

    ``binascii.crc_hqx`` is this CRC (polynomial 0x1021, MSB first, no final xor) with the
    initial value as its argument; the standard library's C loop is what runs here.
    """
    return binascii.crc_hqx(data, 0xFFFF)


class FrameError(ValueError):
    """A frame or payload that cannot be encoded or decoded."""


@dataclass(frozen=True)
class Frame:
    """One decoded frame: its message type and raw payload."""

    type: int
    payload: bytes


def encode_frame(message_type: int, payload: bytes, version: int = VERSION) -> bytes:
    """The bytes of one frame carrying ``payload`` as ``message_type``."""
    if not 0 <= message_type <= 0xFF:
        raise FrameError(f'message type {message_type} is not a byte')
    if len(payload) > MAX_PAYLOAD:
        raise FrameError(f'payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}')
    body = bytes([len(payload), version, message_type]) + payload
    return bytes([START]) + body + crc16(body).to_bytes(2, 'little')


@dataclass
class DecoderCounters:
    """What the decoder met so far."""

    frames: int = 0
    crc_errors: int = 0
    malformed: int = 0        # bad length or version
    garbage_bytes: int = 0    # bytes skipped while looking for a start byte


@dataclass
class FrameDecoder:
    """Streaming decoder: ``feed(data)`` returns the complete valid frames in ``data``.

    Bytes of an incomplete frame are kept for the next call. Frames of an unknown type are
    returned too (the caller decides); frames with a wrong CRC, version or length never are.
    """

    counters: DecoderCounters = field(default_factory=DecoderCounters)
    _buffer: bytearray = field(default_factory=bytearray)

    def feed(self, data: bytes) -> list[Frame]:
        buffer = self._buffer
        buffer += data
        frames: list[Frame] = []
        counters = self.counters
        position = 0
        size = len(buffer)
        while position < size:
            if buffer[position] != START:
                start = buffer.find(START, position)
                skipped = (size if start < 0 else start) - position
                counters.garbage_bytes += skipped
                position += skipped
                continue
            if size - position < HEADER_SIZE:
                break
            length, version = buffer[position + 1], buffer[position + 2]
            if length > MAX_PAYLOAD or version != VERSION:
                counters.malformed += 1
                position += 1  # resynchronise on the next start byte
                continue
            end = position + HEADER_SIZE + length + CRC_SIZE
            if end > size:
                break
            body = buffer[position + 1:end - CRC_SIZE]
            if crc16(body) != int.from_bytes(buffer[end - CRC_SIZE:end], 'little'):
                counters.crc_errors += 1
                position += 1
                continue
            frames.append(Frame(body[2], bytes(body[3:])))
            counters.frames += 1
            position = end
        del buffer[:position]
        return frames

    def reset(self) -> None:
        """Forget a partial frame (after a reconnect)."""
        self._buffer.clear()
