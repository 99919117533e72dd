"""A device emulator on a pseudo-terminal: the far end of a serial bridge, without hardware.

``PtyDevice`` opens a pty pair (``os.openpty``), puts it in raw mode and points a stable
symlink (``link``) at the slave side, so a bridge configured with ``port:=<link>`` finds the
device again after ``unplug()`` / ``replug()`` (which closes the pty and opens a new one,
like a USB adapter that goes away and comes back). A background thread reads frames,
hands valid commands to a ``DeviceModel`` and writes back one state frame per command.
``responsive = False`` keeps the port open but never answers (a hung firmware).
"""

from __future__ import annotations

import contextlib
import os
import select
import threading
import time
import tty
from pathlib import Path

from srl_devices.device_models import DeviceModel
from srl_devices.messages import decode_message
from srl_devices.protocol import FrameDecoder, FrameError


class PtyDevice:
    """Emulated device ``model`` behind the serial port ``link`` (a symlink to a pty slave)."""

    def __init__(self, model: DeviceModel, link: str | Path) -> None:
        self.model = model
        self.link = Path(link)
        self.decoder = FrameDecoder()
        self.responsive = True
        self.rejected = 0          # valid frames of the wrong type or payload
        self._lock = threading.Lock()
        self._master = self._slave = -1
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.replug()

    # Plugging --------------------------------------------------------------------------
    def replug(self) -> None:
        """Open a fresh pty and point ``link`` at it."""
        with self._lock:
            self._close_fds()
            self._master, self._slave = os.openpty()
            tty.setraw(self._slave)
            os.set_blocking(self._master, False)
            tmp = self.link.with_name(self.link.name + '.new')
            tmp.unlink(missing_ok=True)
            tmp.symlink_to(os.ttyname(self._slave))
            tmp.replace(self.link)
            self.decoder.reset()

    def unplug(self) -> None:
        """Close the pty: the bridge's reads and writes fail as for a pulled cable."""
        with self._lock:
            self._close_fds()

    def inject(self, data: bytes) -> None:
        """Write raw bytes towards the bridge (line noise, damaged frames)."""
        with self._lock:
            os.write(self._master, data)

    def _close_fds(self) -> None:
        for fd in (self._master, self._slave):
            if fd >= 0:
                os.close(fd)
        self._master = self._slave = -1

    # Running ---------------------------------------------------------------------------
    def start(self) -> PtyDevice:
        self._thread = threading.Thread(target=self._run, name=f'emulator {self.link.name}', daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.unplug()
        self.link.unlink(missing_ok=True)

    def __enter__(self) -> PtyDevice:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                master = self._master
            if master < 0:
                time.sleep(0.005)
                continue
            try:
                ready, _, _ = select.select([master], [], [], 0.01)
            except (OSError, ValueError):
                continue
            if ready:
                self.serve_once()

    def serve_once(self) -> int:
        """Read what is there, answer each valid command; the number of commands handled."""
        with self._lock:
            if self._master < 0:
                return 0
            try:
                data = os.read(self._master, 4096)
            except (BlockingIOError, OSError):
                return 0
            handled = 0
            for frame in self.decoder.feed(data):
                try:
                    msg = decode_message(frame)
                except FrameError:
                    self.rejected += 1
                    continue
                if not isinstance(msg, self.model.COMMAND):
                    self.rejected += 1
                    continue
                state = self.model.command(msg, time.monotonic())
                handled += 1
                if self.responsive:
                    with contextlib.suppress(OSError):
                        os.write(self._master, state.frame())
            return handled


def main(argv: list[str] | None = None) -> int:
    """``device_emulator --device extra_finger --link /tmp/extra_finger``: run until Ctrl-C."""
    import argparse
    import logging

    from srl_devices.device_models import MODELS

    parser = argparse.ArgumentParser(description='Emulate an SRL serial device on a pseudo-terminal.')
    parser.add_argument('--device', choices=sorted(MODELS), required=True)
    parser.add_argument('--link', required=True, help='path of the serial port to create (a symlink)')
    parser.add_argument('--command-timeout', type=float, default=0.25,
                        help='device-side watchdog: hold after this long without a command [s]')
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format='%(message)s')
    device = PtyDevice(MODELS[args.device](command_timeout=args.command_timeout), args.link).start()
    logging.getLogger('device_emulator').info('%s emulator on %s', args.device, args.link)
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        device.stop()
    return 0
