"""A progress indicator on stderr, throttled so it costs nothing next to the work (no rclpy)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """``label [#####.....]  12.3 / 60.0 s  20 %, 4521 messages``, redrawn at most every
    ``period`` s (elapsed and total bag time, and the messages published so far).

    On a terminal the line is redrawn in place; otherwise (a log file, a pipe) a line is
    written every ``period`` s, at least ``LOG_PERIOD_S`` apart.
    """

    #: Least time between two lines when the stream is not a terminal (s).
    LOG_PERIOD_S = 2.0

    def __init__(
        self, label: str, stream: TextIO | None = None, period: float = 0.25, width: int = 30
    ) -> None:
        self.label, self.stream, self.period, self.width = label, stream or sys.stderr, period, width
        self._last = -float('inf')
        self._tty = hasattr(self.stream, 'isatty') and self.stream.isatty()
        if not self._tty:
            self.period = max(period, self.LOG_PERIOD_S)
        self._line = ''

    def update(self, done: float, total: float, messages: int | None = None, force: bool = False) -> None:
        now = time.monotonic()
        if now - self._last < self.period and not force:
            return
        self._last = now
        fraction = min(max(done / total, 0.0), 1.0) if total > 0 else 1.0
        filled = round(fraction * self.width)
        self._line = (
            f'{self.label} [{"#" * filled}{"." * (self.width - filled)}] '
            f'{done:7.1f} / {total:.1f} s {100 * fraction:3.0f} %'
            + (f', {messages} messages' if messages is not None else '')
        )
        self.stream.write(('\r' + self._line) if self._tty else self._line + '\n')
        self.stream.flush()

    def finish(self) -> None:
        if self._tty and self._line:
            self.stream.write('\n')
            self.stream.flush()
