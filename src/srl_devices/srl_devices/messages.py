"""The message types of protocol version 1: one command and one state per device (no rclpy).

Each class packs to and from a frame payload (little-endian, see PROTOCOL.md). Commands go
from the host to the device, states from the device back (one state per command received).
Normalised quantities travel as unsigned integers over their full range (``u8``: /255,
``u16``: /65535); angles in rad and lengths in m as float32.
"""

from __future__ import annotations

import abc
import struct
from dataclasses import dataclass
from typing import ClassVar

from srl_devices.protocol import Frame, FrameError, encode_frame

FLAG_HOLD = 0x01          # command: hold where you are, ignore the targets
STATUS_HOLDING = 0x01     # state: the device is holding
STATUS_WATCHDOG = 0x02    # state: the device's own command timeout fired
MAX_PAIRS = 8             # ViPro: motor pairs
MAX_EVENTS = 8            # haptic display: vibration events per command


def to_u16(fraction: float) -> int:
    return round(min(max(fraction, 0.0), 1.0) * 65535)


def to_u8(fraction: float) -> int:
    return round(min(max(fraction, 0.0), 1.0) * 255)


class Message:
    """Base: ``TYPE`` byte, ``payload()`` and ``from_payload``; ``frame()`` is the encoded frame."""

    TYPE: ClassVar[int]
    FORMAT: ClassVar[struct.Struct]

    def payload(self) -> bytes:
        return self.FORMAT.pack(*self.__dict__.values())

    @classmethod
    def from_payload(cls, payload: bytes) -> Message:
        if len(payload) != cls.FORMAT.size:
            raise FrameError(f'{cls.__name__} payload has {len(payload)} bytes, expected {cls.FORMAT.size}')
        return cls(*cls.FORMAT.unpack(payload))

    def frame(self) -> bytes:
        return encode_frame(self.TYPE, self.payload())


@dataclass
class FingerCommand(Message):
    """0x01: closure target in [0, 1] (0 open, 1 closed)."""

    TYPE: ClassVar[int] = 0x01
    FORMAT: ClassVar[struct.Struct] = struct.Struct('<Bf')
    flags: int
    closure_target: float


@dataclass
class FingerState(Message):
    """0x81: closure [0, 1], closure velocity [1/s], grip force [N]."""

    TYPE: ClassVar[int] = 0x81
    FORMAT: ClassVar[struct.Struct] = struct.Struct('<Bfff')
    status: int
    closure: float
    velocity: float
    grip_force: float


@dataclass
class XraCommand(Message):
    """0x02: base rotation target [rad], band extension target [m]."""

    TYPE: ClassVar[int] = 0x02
    FORMAT: ClassVar[struct.Struct] = struct.Struct('<Bff')
    flags: int
    rotation_target: float
    extension_target: float


@dataclass
class XraState(Message):
    """0x82: base rotation [rad], band extension [m]."""

    TYPE: ClassVar[int] = 0x82
    FORMAT: ClassVar[struct.Struct] = struct.Struct('<Bff')
    status: int
    rotation: float
    extension: float


class _DutyMessage(Message, abc.ABC):
    """Shared layout of the ViPro frames: a header, then u16 duty cycles A, B per pair."""

    HEADER: ClassVar[struct.Struct]
    duty_cycles: tuple[int, ...]

    @abc.abstractmethod
    def header(self) -> tuple[int, ...]:
        ...

    def payload(self) -> bytes:
        if len(self.duty_cycles) % 2 or len(self.duty_cycles) > 2 * MAX_PAIRS:
            raise FrameError(f'{len(self.duty_cycles)} duty cycles: need A and B for up to {MAX_PAIRS} pairs')
        pairs = len(self.duty_cycles) // 2
        return self.HEADER.pack(*self.header(), pairs) + struct.pack(f'<{2 * pairs}H', *self.duty_cycles)

    @classmethod
    def from_payload(cls, payload: bytes) -> Message:
        size = cls.HEADER.size
        if len(payload) < size:
            raise FrameError(f'{cls.__name__} payload of {len(payload)} bytes is shorter than its header')
        *head, pairs = cls.HEADER.unpack(payload[:size])
        if pairs > MAX_PAIRS or len(payload) != size + 4 * pairs:
            raise FrameError(f'{cls.__name__} payload of {len(payload)} bytes does not hold {pairs} pairs')
        return cls(*head, struct.unpack(f'<{2 * pairs}H', payload[size:]))


@dataclass
class ViproCommand(_DutyMessage):
    """0x03: PWM period [us], then duty cycles (u16, /65535) of motors 1A, 1B, 2A, 2B, ..."""

    TYPE: ClassVar[int] = 0x03
    HEADER: ClassVar[struct.Struct] = struct.Struct('<BHB')
    flags: int
    pwm_period_us: int
    duty_cycles: tuple[int, ...]

    def header(self) -> tuple[int, ...]:
        return self.flags, self.pwm_period_us


@dataclass
class ViproState(_DutyMessage):
    """0x83: the duty cycles the board applies now (same order as the command)."""

    TYPE: ClassVar[int] = 0x83
    HEADER: ClassVar[struct.Struct] = struct.Struct('<BB')
    status: int
    duty_cycles: tuple[int, ...]

    def header(self) -> tuple[int, ...]:
        return (self.status,)


@dataclass(frozen=True)
class Pulse:
    """A coin-motor pulse: motor 0 left / 1 right, intensity u8, delay and duration in ms."""

    motor: int
    intensity: int
    delay_ms: int
    duration_ms: int


_PULSE = struct.Struct('<BBHH')


@dataclass
class HapticCommand(Message):
    """0x04: tactor angle [rad], coin-motor drives (u8), then up to 8 pulses to start."""

    TYPE: ClassVar[int] = 0x04
    HEADER: ClassVar[struct.Struct] = struct.Struct('<BfBBB')
    flags: int
    tactor_angle: float
    left_intensity: int
    right_intensity: int
    pulses: tuple[Pulse, ...]

    def payload(self) -> bytes:
        if len(self.pulses) > MAX_EVENTS:
            raise FrameError(f'{len(self.pulses)} pulses exceed {MAX_EVENTS} per command')
        head = self.HEADER.pack(self.flags, self.tactor_angle, self.left_intensity, self.right_intensity,
                                len(self.pulses))
        return head + b''.join(_PULSE.pack(p.motor, p.intensity, p.delay_ms, p.duration_ms)
                               for p in self.pulses)

    @classmethod
    def from_payload(cls, payload: bytes) -> Message:
        size = cls.HEADER.size
        if len(payload) < size:
            raise FrameError(f'HapticCommand payload of {len(payload)} bytes is shorter than its header')
        *head, count = cls.HEADER.unpack(payload[:size])
        if count > MAX_EVENTS or len(payload) != size + _PULSE.size * count:
            raise FrameError(f'HapticCommand payload of {len(payload)} bytes does not hold {count} pulses')
        pulses = tuple(Pulse(*_PULSE.unpack_from(payload, size + i * _PULSE.size)) for i in range(count))
        return cls(*head, pulses)


@dataclass
class HapticState(Message):
    """0x84: measured tactor angle [rad], coin motors running now (bit 0 left, bit 1 right)."""

    TYPE: ClassVar[int] = 0x84
    FORMAT: ClassVar[struct.Struct] = struct.Struct('<BfB')
    status: int
    tactor_angle: float
    motors_running: int


MESSAGE_TYPES: dict[int, type[Message]] = {
    cls.TYPE: cls for cls in (FingerCommand, FingerState, XraCommand, XraState, ViproCommand, ViproState,
                              HapticCommand, HapticState)}


def decode_message(frame: Frame) -> Message:
    """The message in ``frame``; ``FrameError`` for an unknown type or a payload of the wrong size."""
    cls = MESSAGE_TYPES.get(frame.type)
    if cls is None:
        raise FrameError(f'unknown message type 0x{frame.type:02x}')
    return cls.from_payload(frame.payload)
