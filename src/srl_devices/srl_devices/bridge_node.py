"""The lifecycle node shared by the serial bridges: link, safety layer, keep-alive, diagnostics.

Each bridge polls its ``SerialLink`` every ``1 / poll_rate`` s, publishes each state frame
the device returns and sends a command frame whenever its input changes and at least every
``1 / command_rate`` s (the keep-alive the firmware's own watchdog expects). The command is
computed by the subclass, or a hold frame when the shared ``SafetyLayer`` of sim_robots says
hold (no input, ``valid = false``, watchdog, e-stop). A device that sends no state for
``device_timeout`` is reported as ERROR on /diagnostics; when it answers again the bridge
keeps holding until an input received after the reconnection.
"""

from __future__ import annotations

import abc
from typing import Any

from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn

from sim_robots.core.safety import SafetyLayer, SafetyState
from srl_common.diagnostics import ERROR, OK, WARN, DiagnosticsReporter
from srl_common.lifecycle import declare_autostart
from srl_common.node_main import ConfigurationError
from srl_common.parameters import ParameterSpec, declare_parameters, read_only_except
from srl_devices.messages import STATUS_HOLDING, STATUS_WATCHDOG, Message
from srl_devices.polled_node import PolledNode
from srl_devices.serial_link import LinkSettings, LinkState, SerialLink


def link_specs(default_port: str) -> list[ParameterSpec]:
    return [
        ParameterSpec('port', default_port, 'serial device (e.g. /dev/ttyUSB0 or a udev symlink)'),
        ParameterSpec('baud', 115200, 'baud rate', 'bit/s', 1200, 4000000),
        ParameterSpec('write_timeout', 0.05, 'a frame write blocking longer fails the link', 's', 0.001, 5.0),
        ParameterSpec('device_timeout', 0.5, 'no state frame for this long: device dead (ERROR)',
                      's', 0.01, 60.0),
        ParameterSpec('reconnect_period', 0.5, 'time between attempts to reopen the port', 's', 0.01, 60.0),
        ParameterSpec('poll_rate', 200.0, 'rate at which the port is read', 'Hz', 1.0, 2000.0),
        ParameterSpec('command_rate', 50.0, 'minimum rate of command frames (device keep-alive)',
                      'Hz', 1.0, 1000.0),
        ParameterSpec('input_timeout', 0.2, 'hold when no valid input arrived for this long '
                      '(node clock)', 's', 0.001, 60.0),
    ]


class BridgeNode(PolledNode, abc.ABC):
    """Base of the bridges; a subclass sets ``STATE`` and implements the hooks."""

    STATE: type[Message]
    DEFAULT_PORT = '/dev/ttyUSB0'

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        # Read-only: the link and the device io are set up from them at configure.
        self.params = declare_parameters(
            self, read_only_except(link_specs(self.DEFAULT_PORT) + self.bridge_specs()))
        if self.params.command_rate > self.params.poll_rate:
            raise ConfigurationError(f'{name}: command_rate {self.params.command_rate} Hz must not exceed '
                                     f'poll_rate {self.params.poll_rate} Hz')
        declare_autostart(self)

    # Hooks ------------------------------------------------------------------------------
    def bridge_specs(self) -> list[ParameterSpec]:
        return []

    @abc.abstractmethod
    def configure_io(self) -> None:
        """Create the subscriptions and publishers of this bridge."""
        ...

    @abc.abstractmethod
    def command_frame(self, hold: bool, now: float) -> Message:
        """The command to send now (``hold``: the hold frame)."""
        ...

    @abc.abstractmethod
    def publish_state(self, msg: Message) -> None:
        ...

    # Lifecycle --------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        p = self.params
        self.link = SerialLink(LinkSettings(p.port, p.baud, p.write_timeout, p.device_timeout,
                                            p.reconnect_period))
        self.safety = SafetyLayer(p.input_timeout)
        self.diagnostics = self.own(DiagnosticsReporter(self, hardware_id=p.port))
        self.diagnostics.set_summary(WARN, f'connecting to {p.port}')
        self.configure_io()
        self._last_sent: float | None = None
        self._last_alive: float | None = None
        self._started = self.now_seconds()
        self._connections = 0
        self._dead = False
        self._lost = False
        self.states_received = 0
        self.create_poll_timer(p.poll_rate, self._on_timer)
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._forget_input(self.now_seconds())  # act only on input received while active
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.link.send(self.command_frame(True, self.now_seconds()), self.now_seconds())
        return super().on_deactivate(state)

    def release(self) -> None:
        link = getattr(self, 'link', None)
        if link is not None:
            link.close()
        super().release()

    # Inputs -----------------------------------------------------------------------------
    def now_seconds(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def input_received(self, valid: bool) -> None:
        """A subclass got a well-formed input: send it now (not at the next poll, which would
        add up to one poll period to the latency)."""
        now = self.now_seconds()
        self.safety.command_received(now, valid)
        self._send(now)

    def _send(self, now: float) -> None:
        if not self.active or self.link.port is None:
            return
        if self.link.send(self.command_frame(self.holding(now), now), now):
            self._last_sent = now

    def holding(self, now: float) -> bool:
        return self.safety.state(now) is not SafetyState.ACTIVE

    # The loop ---------------------------------------------------------------------------
    def _on_timer(self) -> None:
        now = self.now_seconds()
        for msg in self.link.poll(now):
            if isinstance(msg, self.STATE):
                self.states_received += 1
                self._last_alive = now
                self.diagnostics.set_value('device_holding', bool(msg.status & STATUS_HOLDING))
                self.diagnostics.set_value('device_watchdog', bool(msg.status & STATUS_WATCHDOG))
                self.publish_state(msg)
            else:
                self.diagnostics.problem('unexpected_type', f'{self.get_name()} got a {type(msg).__name__} '
                                         f'frame, expected {self.STATE.__name__}: check the port', WARN)
        if self.link.port is None:
            self._lost = True  # whatever was commanded is not fresh once the device comes back
        if self.link.connections != self._connections:
            self._connections = self.link.connections
            if self._connections > 1:
                self.get_logger().info(f'{self.params.port}: device answers again; holding until new input')
        self._report(now)
        if self._lost and self.link.port is not None:
            self._lost = False
            self._forget_input(now)
        if self._last_sent is None or now - self._last_sent >= 1.0 / self.params.command_rate:
            self._send(now)  # keep-alive, and the hold frames once the safety layer says hold

    def _forget_input(self, now: float) -> None:
        """Hold until an input received after now (the e-stop state is kept)."""
        estop = self.safety.estop_active
        self.safety = SafetyLayer(self.params.input_timeout)
        if estop:
            self.safety.estop(now, True)

    def _report(self, now: float) -> None:
        d = self.diagnostics
        counters = self.link.decoder.counters
        d.set_value('link_state', self.link.state.value)
        d.set_value('frames_received', counters.frames)
        d.set_value('crc_errors', counters.crc_errors)
        d.set_value('malformed_frames', counters.malformed + self.link.errors.get('bad_payload', 0))
        d.set_value('garbage_bytes', counters.garbage_bytes)
        d.set_value('reconnections', max(self.link.connections - 1, 0))
        d.set_value('safety_state', self.safety.state(now).value)
        since = self._started if self._last_alive is None else self._last_alive
        dead = self.link.state is not LinkState.CONNECTED and now - since > self.params.device_timeout
        if dead:
            d.set_summary(ERROR, f'device on {self.params.port} not answering for {now - since:.1f} s '
                          f'({self.link.state.value}: {self.link.last_error or "no state frames"}); holding')
            if not self._dead:
                self.get_logger().error(f'device on {self.params.port} is dead: {self.link.last_error}')
                self._forget_input(now)
        elif self.link.state is LinkState.CONNECTED:
            d.set_summary(OK, f'connected to {self.params.port}')
        self._dead = dead

    @property
    def device_dead(self) -> bool:
        return self._dead
