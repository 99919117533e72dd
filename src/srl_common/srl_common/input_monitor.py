"""Stale-input and rate tracking of one input stream, and the time-jump rule, for every runner
(no rclpy).

A runner notes each accepted message (``received``) and asks at its timer (``check``)
whether the stream has gone stale: ``check`` says so once per stale episode, so the node
reports it once, and ``received`` says when a stale stream came back. Times are integer
nanoseconds of the node's clock (the ROS clock live, bag time offline), so a paused replay
with ``use_sim_time`` is not stale input and an offline run equals the live one.

``check_stamp`` is the rule for stamps that jump, so that time never locks a stream: one
message stamped far in the future must not make every later message look "older".
"""

from __future__ import annotations

import datetime as dt

from srl_common.conversions import InvalidMessage

#: Default ``time_jump_tolerance`` (s) of the decoders: how far a stamp may lead the node clock
#: (hosts whose clocks agree within it) and how far back a stamp may be and still be an
#: out-of-order message rather than a restarted source.
TIME_JUMP_TOLERANCE_S = 1.0


def _date(stamp_ns: int) -> str:
    try:
        return dt.datetime.fromtimestamp(stamp_ns * 1e-9, dt.UTC).isoformat(timespec='seconds')
    except (OverflowError, OSError, ValueError):
        return f'{stamp_ns} ns'


def check_stamp(stamp_ns: int, last_ns: int | None, now_ns: int, tolerance_ns: int, what: str) -> bool:
    """The time-jump rule for one message of a stream; True when the stream must restart.

    With t the stamp, t_last the last accepted stamp (None: none yet), now the node clock and
    tol the tolerance:

    - t > now + tol: stamped in the future (a source clock glitch): refused,
      ``InvalidMessage('time_future')``; the stream is untouched, so the next good message is
      used at once. Skipped while the node clock reads 0 (``use_sim_time`` before ``/clock``).
    - t_last - tol <= t < t_last: an out-of-order or repeated message: refused,
      ``InvalidMessage('time_backwards')`` (for at most tol of the source's time).
    - t < t_last - tol: the source's clock jumped back (a bag restarted or looped, a restarted
      source, a reset clock): returns True; the caller restarts the stream (filters, stamps)
      from this message, uses it, and warns (cause ``time_jump``).
    """
    if now_ns > 0 and stamp_ns > now_ns + tolerance_ns:
        raise InvalidMessage(
            'time_future', f'{what} stamped {_date(stamp_ns)} is {(stamp_ns - now_ns) * 1e-9:.3f} s ahead of '
            f'the node clock, more than time_jump_tolerance = {tolerance_ns * 1e-9:g} s: dropped; the '
            'next message in time is used (check the source\'s clock, or synchronise the hosts\' clocks)')
    if last_ns is None or stamp_ns >= last_ns:
        return False
    if last_ns - stamp_ns > tolerance_ns:
        return True
    raise InvalidMessage(
        'time_backwards', f'{what} stamp is {(last_ns - stamp_ns) * 1e-9:.3f} s older than the previous '
        f'one (within time_jump_tolerance = {tolerance_ns * 1e-9:g} s: out of order): dropped')


def time_jump_message(what: str, stamp_ns: int, last_ns: int, tolerance_ns: int, restarted: str) -> str:
    """The warning for a stream that restarted on a jump back (``check_stamp`` returned True)."""
    return (f'{what} stamps jumped back by {(last_ns - stamp_ns) * 1e-9:.3f} s, more than '
            f'time_jump_tolerance = {tolerance_ns * 1e-9:g} s (a restarted bag or source, or a reset clock): '
            f'the stream restarted from {_date(stamp_ns)} ({restarted})')


class InputMonitor:
    """One stream's freshness (``timeout_s``) and its message rate (an EMA of stamp intervals)."""

    def __init__(self, timeout_s: float, smoothing: float = 0.05) -> None:
        self.timeout_ns = round(timeout_s * 1e9)
        self.smoothing = smoothing
        self.reset()

    def reset(self) -> None:
        self.last_ns: int | None = None  # node time of the last accepted message
        self.last_stamp_ns: int | None = None
        self.stale = False
        self.rate_hz = 0.0

    def received(self, now_ns: int, stamp_ns: int | None = None) -> bool:
        """Note an accepted message; True when it ends a stale episode."""
        stamp = now_ns if stamp_ns is None else stamp_ns
        if self.last_stamp_ns is not None and stamp > self.last_stamp_ns:
            rate = 1e9 / (stamp - self.last_stamp_ns)
            self.rate_hz = rate if self.rate_hz == 0.0 else (
                (1 - self.smoothing) * self.rate_hz + self.smoothing * rate)
        self.last_stamp_ns = stamp
        self.last_ns = now_ns
        recovered, self.stale = self.stale, False
        return recovered

    def age_s(self, now_ns: int) -> float | None:
        return None if self.last_ns is None else (now_ns - self.last_ns) * 1e-9

    def check(self, now_ns: int) -> bool:
        """True once, when no message came for longer than the timeout (none yet: not stale)."""
        if self.stale or self.last_ns is None or now_ns - self.last_ns <= self.timeout_ns:
            return False
        self.stale = True
        return True
