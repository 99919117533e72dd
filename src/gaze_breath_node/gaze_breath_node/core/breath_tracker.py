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

The per-sample cut runs compiled (``cut_breaths``): numpy's tests element by element, the chunk
extremes as numpy's max / min give them (NaN propagated; of equal zeros of both signs it may keep
the other one, which no output can tell: extremes only enter comparisons and peak - trough of a
crossing breath), the running peak and trough as the builtin max / min keep them; equal to the
numpy code it replaces (kept in ``test/test_gaze_breath_fast_paths.py``).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from srl_common.compiled import kernel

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
        self._carried = np.zeros(4)  # peak, trough, armed, clean: the kernel's carried state
        self.samples_seen = 0
        self.breaths = 0
        warm_up()  # compiled (or loaded) here, at configure, not in a callback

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
        size = filtered.size
        centres = (np.ascontiguousarray(centre, dtype=float) if isinstance(centre, np.ndarray)
                   else np.full(size, centre))
        crossings, extremes = np.empty(size, dtype=np.int64), np.empty((size, 2))
        cleans = np.empty(size, dtype=np.bool_)
        carried = self._carried
        carried[:] = self._peak, self._trough, self._armed, self._clean
        count = cut_breaths(np.ascontiguousarray(filtered), centres,
                            np.ascontiguousarray(frozen, dtype=np.bool_), self.hysteresis, carried, crossings,
                            extremes, cleans)
        # Each breath start with the peak, trough and cleanliness of the breath it ends (rare: one
        # every few seconds), then the breath under way.
        for index, (peak, trough), clean in zip(crossings[:count].tolist(), extremes[:count].tolist(),
                                                cleans[:count].tolist(), strict=True):
            self._peak, self._trough, self._clean = peak, trough, clean
            self._cross(self.samples_seen + index)
        peak, trough, armed, clean = carried.tolist()
        self._peak, self._trough, self._armed, self._clean = peak, trough, bool(armed), bool(clean)
        self.samples_seen += size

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


@kernel
def _extreme(values, begin, end, largest):
    """``values[begin:end].max()`` (``largest``) or ``.min()`` as numpy gives it: NaN if any is."""
    best = values[begin]
    for j in range(begin, end):
        value = values[j]
        if value != value:
            return value
        if (value > best) if largest else (value < best):
            best = value
    return best


@kernel
def _account(filtered, frozen, begin, end, carried):
    """``BreathTracker._account`` of ``filtered[begin:end]``: the builtin max / min of the running
    peak / trough and numpy's max / min of the chunk (a NaN chunk extreme leaves it unchanged)."""
    if end > begin:
        high = _extreme(filtered, begin, end, True)
        low = _extreme(filtered, begin, end, False)
        if high > carried[0]:
            carried[0] = high
        if low < carried[1]:
            carried[1] = low
        for j in range(begin, end):
            if frozen[j]:
                carried[3] = 0.0
                break


@kernel
def cut_breaths(filtered, centre, frozen, hysteresis, carried, crossings, extremes, cleans):
    """The breath starts of a chunk (upward crossings of ``centre + h`` after the signal was below
    ``centre - h``, the state carried in ``carried``: peak, trough, armed, clean), each with the
    extremes and cleanliness of the breath it ends; returns how many. The tests are numpy's
    ``offset < -h`` and ``offset > h`` of ``offset = filtered - centre``, element by element."""
    count = 0
    begin = 0
    previous = carried[2] == 0.0  # a sample above counts once one below came first (armed)
    for i in range(filtered.size):
        offset = filtered[i] - centre[i]
        high = offset > hysteresis
        if offset < -hysteresis or high:
            if high and not previous:
                _account(filtered, frozen, begin, i, carried)
                crossings[count] = i
                extremes[count, 0] = carried[0]
                extremes[count, 1] = carried[1]
                cleans[count] = carried[3] != 0.0
                count += 1
                begin = i
                carried[0] = -np.inf
                carried[1] = np.inf
                carried[3] = 1.0
            previous = high
    carried[2] = 0.0 if previous else 1.0
    _account(filtered, frozen, begin, filtered.size, carried)
    return count


def warm_up() -> None:
    """Compile (or load from the cache) the kernel for its one signature, outside any callback."""
    n = 2
    cut_breaths(np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.bool_), 1.0, np.zeros(4),
                np.zeros(n, dtype=np.int64), np.zeros((n, 2)), np.zeros(n, dtype=np.bool_))
