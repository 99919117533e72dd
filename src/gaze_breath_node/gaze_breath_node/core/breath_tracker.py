"""Breath-by-breath rate and depth of the belt signal, online (no rclpy).

The same cut as the baseline (``core.baseline.breath_cycles``), streamed: a breath starts at
an upward crossing of ``centre + h`` after the signal was below ``centre - h`` (``h`` = 0.3
baseline tidal amplitudes, ``centre`` the decoder's rest level). Each finished breath gives a
period and a half peak-to-trough; breaths that overlap a voluntary manoeuvre (the decoder's
frozen samples) are skipped. Reported:

    rate = 60 / median(last ``BREATHS`` periods)           breaths/min
    tidal amplitude = median(last ``BREATHS`` half peak-to-troughs)   belt units

both 0 (unknown) until a breath has been measured, or after ``STALE_S`` without one; and

    end-expiratory level = median(last ``LEVEL_BREATHS`` troughs)      belt units
    recent depth = median(last ``LEVEL_BREATHS`` half peak-to-troughs)   belt units

which the voluntary criterion's rest level is set from (NaN until two breaths): the lungs
return to about the same volume at the end of each breath whatever its depth, and unlike the
median of the samples it does not depend on how long breaths pause at the top or bottom.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

#: Breaths the rate and depth are the median of.
BREATHS = 3
#: Breaths the end-expiratory level is the median of.
LEVEL_BREATHS = 5
#: Without a whole breath for this long (s), rate and depth are unknown again.
STALE_S = 30.0
#: Periods outside this range (s) are not breaths (a glitch, or a pause in breathing).
PERIOD_RANGE_S = (1.0, 20.0)


class BreathTracker:
    """``process`` takes filtered samples with their rest level and frozen mask."""

    def __init__(self, sample_rate_hz: float) -> None:
        self.fs = float(sample_rate_hz)
        self.hysteresis = float('nan')  # belt units; set from the baseline
        self._periods: deque[float] = deque(maxlen=BREATHS)
        self._amplitudes: deque[float] = deque(maxlen=BREATHS)
        self._troughs: deque[float] = deque(maxlen=LEVEL_BREATHS)
        self._depths: deque[float] = deque(maxlen=LEVEL_BREATHS)
        self._armed = False
        self._start: int | None = None
        self._peak, self._trough = -np.inf, np.inf
        self._clean = True
        self._last_breath: int | None = None
        self._cache: tuple[float, float, float, float] | None = None
        self.samples_seen = 0
        self.breaths = 0

    def seed_breaths(self, troughs: tuple[float, ...], tidal_amplitude: float) -> None:
        """Start the end-expiratory level and the depth from the baseline's last breaths."""
        self._troughs.clear()
        self._troughs.extend(troughs)
        self._depths.clear()
        self._depths.extend([tidal_amplitude] * len(troughs))
        self._cache = None

    def reset_breath(self) -> None:
        """Forget the breath being cut (the time base jumped); the measured ones stay."""
        self._armed, self._start, self._clean = False, None, True
        self._peak, self._trough = -np.inf, np.inf

    def process(self, filtered: np.ndarray, centre: np.ndarray | float, frozen: np.ndarray) -> None:
        if not math.isfinite(self.hysteresis):
            self.samples_seen += filtered.size
            return
        offset = filtered - centre
        low, high = offset < -self.hysteresis, offset > self.hysteresis
        events = np.flatnonzero(low | high)
        begin = 0
        if events.size:
            above = high[events]
            # A breath starts at the first sample above after one below (carried across chunks).
            previous = np.concatenate(([not self._armed], above[:-1]))
            for index in events[above & ~previous]:
                self._account(filtered[begin:index], frozen[begin:index])
                begin = int(index)
                self._cross(self.samples_seen + begin)
            self._armed = not bool(above[-1])
        self._account(filtered[begin:], frozen[begin:])
        self.samples_seen += filtered.size

    def _account(self, filtered: np.ndarray, frozen: np.ndarray) -> None:
        if filtered.size:
            self._peak = max(self._peak, float(filtered.max()))
            self._trough = min(self._trough, float(filtered.min()))
            self._clean &= not bool(frozen.any())

    def _cross(self, sample: int) -> None:
        if self._start is not None and self._clean:
            period = (sample - self._start) / self.fs
            if PERIOD_RANGE_S[0] <= period <= PERIOD_RANGE_S[1]:
                self._periods.append(period)
                self._amplitudes.append((self._peak - self._trough) / 2.0)
                self._troughs.append(self._trough)
                self._depths.append((self._peak - self._trough) / 2.0)
                self._cache = None
                self._last_breath = sample
                self.breaths += 1
        self._start, self._clean = sample, True
        self._peak, self._trough = -np.inf, np.inf

    def _fresh(self) -> bool:
        return (self._last_breath is not None and self._periods
                and (self.samples_seen - self._last_breath) / self.fs <= STALE_S)

    def _medians(self) -> tuple[float, float, float, float]:
        """Rate, tidal amplitude, recent depth, end-expiratory level; recomputed per breath."""
        if self._cache is None:
            def median(values: deque[float], least: int) -> float:
                return float(np.median(values)) if len(values) >= least else float('nan')
            self._cache = (60.0 / median(self._periods, 1), median(self._amplitudes, 1),
                           median(self._depths, 2), median(self._troughs, 2))
        return self._cache

    @property
    def rate_per_min(self) -> float:
        return self._medians()[0] if self._fresh() else 0.0

    @property
    def recent_depth(self) -> float:
        """Median half peak-to-trough of the last ``LEVEL_BREATHS`` rest breaths (NaN: fewer than 2)."""
        return self._medians()[2]

    @property
    def end_expiratory_level(self) -> float:
        return self._medians()[3]

    @property
    def tidal_amplitude(self) -> float:
        return self._medians()[1] if self._fresh() else 0.0
