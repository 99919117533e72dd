"""Output stage of the feedback: clamped, rate-limited, and ramped to zero on stale input (no rclpy).

``OutputStage.step`` takes the wanted outputs (duty cycles, or the tactor's normalised
distance), the time and whether the input is usable, and returns values that

* stay within [``lower``, ``upper``] (clamping),
* change by at most ``rate_limit`` per second in either direction (rate limiting), and
* while the input is unusable (stale or invalid: ``ramp_start_ns`` given, see
  ``runner.InputFreshness``), follow a linear ramp from the output at the ramp's start to
  ``lower`` that reaches it exactly ``ramp_time_s`` after ``ramp_start_ns``, instead of
  holding the motors on.

When usable input returns, the outputs rise again from where the ramp left them, at the rate
limit. Times are integer nanoseconds of the node's clock: every duration is a difference of
integers, so the result does not depend on where the clock's zero is (live == offline). A
step back in time counts as no time passing (outputs held).
"""

from __future__ import annotations

import numpy as np

#: A ramp start long before any time a clock gives: the ramp is over (outputs at ``lower``).
LONG_AGO_NS = -(2**62)


class OutputStage:
    """Clamp, rate limit and stale ramp for a fixed-size output vector."""

    def __init__(self, size: int, lower: float, upper: float, rate_limit: float,
                 ramp_time_s: float) -> None:
        if not (lower <= upper and rate_limit > 0.0 and ramp_time_s > 0.0):
            raise ValueError('output stage needs lower <= upper and positive rate limit and ramp time')
        self.lower, self.upper = float(lower), float(upper)
        self.rate_limit = float(rate_limit)
        self.ramp_time_ns = round(ramp_time_s * 1e9)
        self.output = np.full(size, self.lower)
        self._values = self.output.tolist()  # ``output`` as Python floats (kept equal to it)
        self._time_ns: int | None = None
        self._ramp_start_ns: int | None = None
        self._ramp_from = self.output.copy()

    def step(self, wanted: np.ndarray, now_ns: int, ramp_start_ns: int | None) -> np.ndarray:
        """The outputs at ``now_ns``: towards ``wanted`` while ``ramp_start_ns`` is None,
        else ramping off since ``ramp_start_ns`` (``wanted`` ignored)."""
        return self.step_values(np.asarray(wanted, dtype=np.float64).tolist(), now_ns, ramp_start_ns)

    def step_values(self, wanted: list[float], now_ns: int, ramp_start_ns: int | None) -> np.ndarray:
        """``step`` of ``wanted`` given as Python floats (the feedback's own float path)."""
        return np.array(self.step_floats(wanted, now_ns, ramp_start_ns))

    def step_floats(self, wanted: list[float], now_ns: int, ramp_start_ns: int | None) -> list[float]:
        """``step_values`` with the outputs as a new list of Python floats (no array built: the
        tactor's one value is read as a float)."""
        dt = 0.0 if self._time_ns is None or now_ns < self._time_ns else (now_ns - self._time_ns) * 1e-9
        self._time_ns = now_ns
        if ramp_start_ns is not None:
            if ramp_start_ns != self._ramp_start_ns:  # a new episode ramps from the current output
                self._ramp_start_ns = ramp_start_ns
                self._ramp_from = self.output.copy()
            # Compare integer times, not the ratio, so the ramp ends exactly at start + ramp time.
            elapsed = now_ns - ramp_start_ns
            fraction = 1.0 if elapsed >= self.ramp_time_ns else max(elapsed / self.ramp_time_ns, 0.0)
            np.copyto(self.output, self._ramp_from + (self.lower - self._ramp_from) * fraction)
            self._values = self.output.tolist()
            return list(self._values)
        self._ramp_start_ns = None
        step = self.rate_limit * dt
        # On floats, element by element as np.clip does (a handful of outputs: numpy's per-call
        # cost would be most of the work); the array ``output`` is written once from the list.
        # min(max(min(max(w, lower), upper), o - step), o + step), each max / min written out as
        # the builtin decides it (max(a, b) is b only if b > a; min(a, b) is b only if b < a):
        # the same comparisons in the same order, NaN included, without four calls an element.
        lower, upper = self.lower, self.upper
        limited = []
        for w, o in zip(wanted, self._values, strict=True):
            value = lower if lower > w else w
            value = upper if upper < value else value
            low, high = o - step, o + step
            value = low if low > value else value
            limited.append(high if high < value else value)
        self._values = limited
        self.output[:] = limited
        return list(limited)
