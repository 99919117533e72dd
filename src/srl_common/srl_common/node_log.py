"""A node's log lines without rclpy's per-call source lookup.

``RcutilsLogger.log`` (rclpy 7.1) identifies its caller with ``inspect.getframeinfo`` two to
five times per call; each reads the caller's source file and walks ``sys.modules`` with
``realpath`` (``inspect.getmodule``): measured here 35-180 ms per log line in a decoder
process that has scipy loaded, on the callback thread, so every "reported once" warning was a
latency spike of that size. ``NodeLog`` hands the same line to the same rcutils call
(``rclpy_logging_rcutils_log``: console, ``/rosout`` and log files as before, with the caller's
function, file and line taken from the frame object, no source read). It keeps no per-call-site
state, so one call site may log at several severities.
"""

from __future__ import annotations

import sys

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.logging import LoggingSeverity

LEVELS = {'error': LoggingSeverity.ERROR, 'warning': LoggingSeverity.WARN, 'info': LoggingSeverity.INFO}


class NodeLog:
    """``info`` / ``warning`` / ``error`` lines under ``node``'s logger name."""

    def __init__(self, node) -> None:
        self.name = node.get_logger().name

    def _log(self, severity: LoggingSeverity, message: str) -> bool:
        if not _rclpy.rclpy_logging_logger_is_enabled_for(self.name, severity):
            return False
        frame = sys._getframe(2)  # the caller of info / warning / error / log
        code = frame.f_code
        _rclpy.rclpy_logging_rcutils_log(severity, self.name, str(message), code.co_name, code.co_filename,
                                         frame.f_lineno)
        return True

    def info(self, message: str) -> bool:
        return self._log(LoggingSeverity.INFO, message)

    def warning(self, message: str) -> bool:
        return self._log(LoggingSeverity.WARN, message)

    def error(self, message: str) -> bool:
        return self._log(LoggingSeverity.ERROR, message)

    def log(self, level: str, message: str) -> bool:
        """``level``: 'info', 'warning' or 'error' (a runner's log line)."""
        return self._log(LEVELS.get(level, LoggingSeverity.INFO), message)
