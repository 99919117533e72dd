"""What leaves the node: clamped, rate-limited, and ramped to zero on stale input (no rclpy).

``OutputStage.step`` takes the wanted outputs (duty cycles, or the tactor's normalised
distance) and the time, and returns values that

* stay within [``lower``, ``upper``] (clamping),
* change by at most ``rate_limit`` per second in either direction (rate limiting), and
* while the input is stale (no valid robot state for ``stale_timeout_s``, or the latest
  state was invalid), follow a linear ramp from the last output to ``lower`` that reaches it
  exactly ``ramp_time_s`` after the input went stale, instead of holding the motors on.

When fresh input returns, the outputs rise again from where the ramp left them, at the rate
limit. Times are in s; a step back in time counts as no time passing (outputs held).
"""

from __future__ import annotations

import math

import numpy as np


class OutputStage:
    """Clamp, rate limit and stale ramp for a fixed-size output vector."""

    def __init__(self, size: int, lower: float, upper: float, rate_limit: float,
                 stale_timeout_s: float, ramp_time_s: float) -> None:
        if not (lower <= upper and rate_limit > 0.0 and stale_timeout_s > 0.0 and ramp_time_s > 0.0):
            raise ValueError('output stage needs lower <= upper and positive rate limit, stale '
                             'timeout and ramp time')
        self.lower, self.upper = float(lower), float(upper)
        self.rate_limit = float(rate_limit)
        self.stale_timeout_s = float(stale_timeout_s)
        self.ramp_time_s = float(ramp_time_s)
        self.output = np.full(size, self.lower)
        self._time_s: float | None = None
        self._last_input_s = -math.inf
        self._input_invalid = True
        self._stale_since_s: float | None = None
        self._ramp_from = self.output.copy()

    def input_received(self, time_s: float, valid: bool = True) -> None:
        """Note a robot state at ``time_s``; an invalid one starts the ramp at once."""
        self._input_invalid = not valid
        if valid:
            self._last_input_s = time_s
        elif self._stale_since_s is None:
            self._begin_ramp(time_s)

    def is_stale(self, time_s: float) -> bool:
        return self._input_invalid or time_s - self._last_input_s > self.stale_timeout_s

    def _begin_ramp(self, time_s: float) -> None:
        self._stale_since_s = time_s
        self._ramp_from = self.output.copy()

    def step(self, wanted: np.ndarray, time_s: float) -> np.ndarray:
        """The outputs at ``time_s`` for the ``wanted`` values (ignored while stale)."""
        dt = 0.0 if self._time_s is None or time_s < self._time_s else time_s - self._time_s
        self._time_s = time_s
        if self.is_stale(time_s):
            if self._stale_since_s is None:
                self._begin_ramp(min(time_s, self._last_input_s + self.stale_timeout_s))
            # Compare times, not the ratio, so the ramp ends exactly at stale + ramp time.
            if time_s >= self._stale_since_s + self.ramp_time_s:
                fraction = 1.0
            else:
                fraction = max((time_s - self._stale_since_s) / self.ramp_time_s, 0.0)
            np.copyto(self.output, self._ramp_from + (self.lower - self._ramp_from) * fraction)
            return self.output.copy()
        self._stale_since_s = None
        step = self.rate_limit * dt
        target = np.clip(np.asarray(wanted, dtype=np.float64), self.lower, self.upper)
        np.copyto(self.output, np.clip(target, self.output - step, self.output + step))
        return self.output.copy()
