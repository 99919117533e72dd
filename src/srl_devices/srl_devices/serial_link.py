"""One serial connection to a device speaking the frame protocol (pyserial, no rclpy).

``SerialLink.poll(now)`` is called periodically: it opens the port when it is closed (at
most every ``reconnect_period``), reads what arrived without blocking, decodes it, and
declares the device dead when no valid state frame arrived for ``device_timeout`` while
frames were being sent; a dead or failed port is closed and reopened, which recovers a
device that went away and came back (same path, e.g. a udev symlink).
"""

from __future__ import annotations

import contextlib
import enum
from dataclasses import dataclass

import serial

from srl_devices.messages import Message, decode_message
from srl_devices.protocol import FrameDecoder, FrameError


class LinkState(enum.Enum):
    CLOSED = 'closed'          # port not open (missing, unplugged, refused)
    WAITING = 'waiting'        # open, no state received yet since opening
    CONNECTED = 'connected'    # states arrive
    DEAD = 'dead'              # open, but no state for device_timeout


@dataclass(frozen=True)
class LinkSettings:
    port: str
    baud: int = 115200
    write_timeout: float = 0.05   # s, a write that blocks longer fails the link
    device_timeout: float = 0.5   # s without a state frame -> the device is dead
    reconnect_period: float = 0.5  # s between attempts to (re)open the port


class SerialLink:
    """Owns the pyserial port; counts what goes wrong in ``errors`` (cause -> count)."""

    def __init__(self, settings: LinkSettings) -> None:
        self.settings = settings
        self.decoder = FrameDecoder()
        self.port: serial.Serial | None = None
        self.state = LinkState.CLOSED
        self.last_error = ''
        self.errors: dict[str, int] = {}
        self.connections = 0
        self._opened_at = 0.0
        self._last_attempt: float | None = None
        self._last_state_at: float | None = None
        self._reopen_after_timeout = False

    def _count(self, cause: str, detail: str) -> None:
        self.errors[cause] = self.errors.get(cause, 0) + 1
        self.last_error = detail

    def _open(self, now: float) -> None:
        if self._last_attempt is not None and now - self._last_attempt < self.settings.reconnect_period:
            return
        self._last_attempt = now
        try:
            self.port = serial.Serial(self.settings.port, self.settings.baud, timeout=0,
                                      write_timeout=self.settings.write_timeout)
        except (serial.SerialException, OSError, ValueError) as error:
            self._count('open_failed', f'cannot open {self.settings.port}: {error}')
            return
        self.port.reset_input_buffer()
        self.decoder.reset()
        self.state = LinkState.WAITING
        self._opened_at = now
        self._last_state_at = None

    def close(self) -> None:
        if self.port is not None:
            with contextlib.suppress(serial.SerialException, OSError):
                self.port.close()
        self.port = None
        self.state = LinkState.CLOSED

    def _fail(self, cause: str, detail: str, now: float) -> None:
        self._count(cause, detail)
        self.close()
        self._last_attempt = now  # wait one reconnect period before reopening

    def poll(self, now: float) -> list[Message]:
        """Open if needed, read and decode; the valid messages received since the last poll."""
        if self.port is None:
            self._open(now)
            if self.port is None:
                return []
        try:
            data = self.port.read(4096)
        except (serial.SerialException, OSError) as error:
            self._fail('read_failed', f'{self.settings.port}: {error}', now)
            return []
        messages = []
        for frame in self.decoder.feed(data):
            try:
                messages.append(decode_message(frame))
            except FrameError as error:
                self._count('bad_payload', str(error))
        if messages:
            self._last_state_at = now
            if self.state is not LinkState.CONNECTED:
                self.connections += 1
            self.state = LinkState.CONNECTED
        else:
            since = self._opened_at if self._last_state_at is None else self._last_state_at
            if now - since > self.settings.device_timeout:
                if self.state is LinkState.DEAD and now - since > self.settings.device_timeout + \
                        self.settings.reconnect_period:
                    # A silent device: reopen the port (a replugged adapter may be a new device file).
                    self._fail('silent', f'{self.settings.port}: no state for {now - since:.2f} s', now)
                    self.state = LinkState.CLOSED
                    return messages
                self.state = LinkState.DEAD
        return messages

    def send(self, message: Message, now: float) -> bool:
        """Write one frame; False (and the link closed) if the port is gone."""
        if self.port is None:
            return False
        try:
            self.port.write(message.frame())
        except (serial.SerialException, OSError) as error:
            self._fail('write_failed', f'{self.settings.port}: {error}', now)
            return False
        return True

    @property
    def alive(self) -> bool:
        return self.state is LinkState.CONNECTED
