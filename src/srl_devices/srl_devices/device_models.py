"""What each emulated device does with a command (no rclpy, no I/O).

The models follow the firmware rules of PROTOCOL.md: apply a command, answer with one state
frame, hold on ``FLAG_HOLD``, and hold by themselves when no command arrived for
``command_timeout`` seconds (the device-side watchdog, status ``STATUS_WATCHDOG``).
"""

from __future__ import annotations

import abc
import math

from srl_devices.messages import (
    FLAG_HOLD,
    MAX_PAIRS,
    STATUS_HOLDING,
    STATUS_WATCHDOG,
    FingerCommand,
    FingerState,
    HapticCommand,
    HapticState,
    Message,
    ViproCommand,
    ViproState,
    XraCommand,
    XraState,
)

XRA_HALF_RANGE = math.radians(18.0)  # rad, 36 deg centred on the chest's forward axis
XRA_MAX_EXTENSION = 0.40             # m
XRA_ROTATION_SPEED = math.radians(30.0)
XRA_EXTENSION_SPEED = 0.085          # m/s
TACTOR_RANGE = (math.radians(10.0), math.radians(80.0))
TACTOR_SPEED = math.radians(300.0)   # rad/s, a hobby servo


def _approach(value: float, target: float, max_step: float) -> float:
    return value + min(max(target - value, -max_step), max_step)


class DeviceModel(abc.ABC):
    """Base: ``command(msg, now)`` returns the state to send back; ``COMMAND`` is the accepted type."""

    COMMAND: type[Message]

    def __init__(self, command_timeout: float = 0.25) -> None:
        self.command_timeout = command_timeout
        self.last_command_time: float | None = None
        self.last_time: float | None = None
        self.commands: list[Message] = []

    def status(self, now: float, holding: bool) -> int:
        watchdog = self.last_command_time is None or now - self.last_command_time > self.command_timeout
        return (STATUS_HOLDING if holding or watchdog else 0) | (STATUS_WATCHDOG if watchdog else 0)

    def advance(self, now: float) -> float:
        dt = 0.0 if self.last_time is None else max(now - self.last_time, 0.0)
        self.last_time = now
        return dt

    def command(self, msg: Message, now: float) -> Message:
        self.advance_to(now)
        self.commands.append(msg)
        self.last_command_time = now
        self.apply(msg)
        return self.state(now)

    def advance_to(self, now: float) -> None:
        dt = self.advance(now)
        if self.last_command_time is not None and now - self.last_command_time > self.command_timeout:
            self.watchdog_hold()
        self.step(dt)

    @abc.abstractmethod
    def apply(self, msg: Message) -> None:
        ...

    @abc.abstractmethod
    def watchdog_hold(self) -> None:
        ...

    @abc.abstractmethod
    def step(self, dt: float) -> None:
        ...

    @abc.abstractmethod
    def state(self, now: float) -> Message:
        ...


class FingerModel(DeviceModel):
    """Closure follows dc/dt = clip((c_set - c) / tau, -v_max, v_max) (as the simulator)."""

    COMMAND = FingerCommand

    def __init__(self, time_constant: float = 0.05, max_speed: float = 2.0, **kwargs: float) -> None:
        super().__init__(**kwargs)
        self.time_constant, self.max_speed = time_constant, max_speed
        self.closure = self.target = self.velocity = 0.0
        self.holding = True

    def apply(self, msg: FingerCommand) -> None:
        self.holding = bool(msg.flags & FLAG_HOLD)
        self.target = self.closure if self.holding else min(max(msg.closure_target, 0.0), 1.0)

    def watchdog_hold(self) -> None:
        self.target, self.holding = self.closure, True

    def step(self, dt: float) -> None:
        if dt <= 0:
            return
        rate = min(max((self.target - self.closure) / self.time_constant, -self.max_speed), self.max_speed)
        previous = self.closure
        self.closure = _approach(self.closure, self.target, abs(rate) * dt)
        self.velocity = (self.closure - previous) / dt

    def state(self, now: float) -> FingerState:
        return FingerState(self.status(now, self.holding), self.closure, self.velocity, 0.0)


class XraModel(DeviceModel):
    """Rotation and band extension move to their targets at constant speed, clipped to range."""

    COMMAND = XraCommand

    def __init__(self, **kwargs: float) -> None:
        super().__init__(**kwargs)
        self.rotation = self.extension = self.rotation_target = self.extension_target = 0.0
        self.holding = True

    def apply(self, msg: XraCommand) -> None:
        self.holding = bool(msg.flags & FLAG_HOLD)
        if self.holding:
            self.watchdog_hold()
            self.holding = True
            return
        self.rotation_target = min(max(msg.rotation_target, -XRA_HALF_RANGE), XRA_HALF_RANGE)
        self.extension_target = min(max(msg.extension_target, 0.0), XRA_MAX_EXTENSION)

    def watchdog_hold(self) -> None:
        self.rotation_target, self.extension_target, self.holding = self.rotation, self.extension, True

    def step(self, dt: float) -> None:
        self.rotation = _approach(self.rotation, self.rotation_target, XRA_ROTATION_SPEED * dt)
        self.extension = _approach(self.extension, self.extension_target, XRA_EXTENSION_SPEED * dt)

    def state(self, now: float) -> XraState:
        return XraState(self.status(now, self.holding), self.rotation, self.extension)


class ViproModel(DeviceModel):
    """Applies the duty cycles at once; hold or its watchdog switch every motor off."""

    COMMAND = ViproCommand

    def __init__(self, **kwargs: float) -> None:
        super().__init__(**kwargs)
        self.duty_cycles: tuple[int, ...] = (0,) * (2 * MAX_PAIRS)
        self.holding = True

    def apply(self, msg: ViproCommand) -> None:
        self.holding = bool(msg.flags & FLAG_HOLD)
        self.duty_cycles = (0,) * len(msg.duty_cycles) if self.holding else tuple(msg.duty_cycles)

    def watchdog_hold(self) -> None:
        self.duty_cycles, self.holding = (0,) * len(self.duty_cycles), True

    def step(self, dt: float) -> None:
        """Nothing moves: a PWM output follows its duty cycle within one period."""

    def state(self, now: float) -> ViproState:
        return ViproState(self.status(now, self.holding), self.duty_cycles)


class HapticModel(DeviceModel):
    """Tactor servo moves to its angle (10..80 deg); pulses run for their duration after their delay."""

    COMMAND = HapticCommand

    def __init__(self, **kwargs: float) -> None:
        super().__init__(**kwargs)
        self.angle = self.angle_target = TACTOR_RANGE[0]
        self.drive = [0, 0]
        self.pulses: list[tuple[int, float, float]] = []  # motor, start, end (device time, s)
        self.holding = True

    def apply(self, msg: HapticCommand) -> None:
        self.holding = bool(msg.flags & FLAG_HOLD)
        if self.holding:
            self.watchdog_hold()
            self.holding = True
            return
        self.angle_target = min(max(msg.tactor_angle, TACTOR_RANGE[0]), TACTOR_RANGE[1])
        self.drive = [msg.left_intensity, msg.right_intensity]
        now = self.last_time or 0.0
        for pulse in msg.pulses:
            start = now + pulse.delay_ms * 1e-3
            self.pulses.append((pulse.motor, start, start + pulse.duration_ms * 1e-3))

    def watchdog_hold(self) -> None:
        self.angle_target, self.drive, self.pulses, self.holding = self.angle, [0, 0], [], True

    def step(self, dt: float) -> None:
        self.angle = _approach(self.angle, self.angle_target, TACTOR_SPEED * dt)
        now = self.last_time or 0.0
        self.pulses = [p for p in self.pulses if p[2] > now]

    def state(self, now: float) -> HapticState:
        running = 0
        for motor in (0, 1):
            if self.drive[motor] > 0 or any(m == motor and s <= now < e for m, s, e in self.pulses):
                running |= 1 << motor
        return HapticState(self.status(now, self.holding), self.angle, running)


MODELS: dict[str, type[DeviceModel]] = {
    'extra_finger': FingerModel, 'planar_xra': XraModel, 'vipro': ViproModel, 'haptic_display': HapticModel}
