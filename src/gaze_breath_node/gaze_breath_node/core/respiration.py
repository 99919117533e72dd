"""Diaphragmatic-respiration decoder: belt signal -> FORWARD / REST / BACKWARD (seed 002).

Seed 002, "Gaze-diaphragmatic respiration HMI": the belt is sampled at 512 Hz and filtered
with a second-order Butterworth; an adaptive two-level threshold, updated every 100 ms,
splits the signal into three classes::

    upper = mean + 0.5 (max - mean)      above: FORWARD  (voluntary expansion)
    lower = mean - 0.5 (mean - min)      below: BACKWARD (voluntary contraction)
                                         between: REST   (normal breathing, hold)

with mean, max and min taken over a sliding window of the filtered signal. The seed says
"high-pass at 25.6 Hz", which would remove the breathing band (< 1 Hz); DESIGN.md defaults
to a low-pass at 25.6 Hz and keeps type and cutoff as parameters.

Two criteria (``criterion``; the package README argues the choice):

- ``voluntary`` (default, ``core.voluntary``): thresholds about a robust rest level that does
  not learn from the user's manoeuvres, and an excursion counts only as a held step (no tug,
  a plateau within the settle time: no sigh, no speech inhalation).
- ``seed``: the formula below, kept for comparison and measured beside it in the benchmark.

Both take their margins from a baseline measured breath by breath (``core.baseline``: one
sigh cannot wreck it; ``baseline_statistics: range`` restores the first build's max / min).
Every chunk also gives quality flags (``core.belt_quality``: clipped, saturated, flat, and
the criterion's artefacts), the breathing rate and the tidal amplitude
(``core.breath_tracker``).

Choices of the seed criterion where the seed is silent:

- Window statistics alone put every normal inhale peak above ``upper`` while the window
  holds no voluntary excursion. A baseline phase of normal breathing measures the tidal
  excursions ``max_b - mean_b`` and ``mean_b - min_b``; the thresholds are kept at least
  ``baseline_margin`` times those excursions away from the window mean::

      upper = mean + max(0.5 (max - mean), baseline_margin (max_b - mean_b))
      lower = mean - max(0.5 (mean - min), baseline_margin (mean_b - min_b))

  ``baseline_margin = 0`` gives the seed formula unchanged.
- The update period is a whole number of samples (51 at 512 Hz, 99.6 ms).
- Optional hysteresis (a state is left only once the signal is back ``hysteresis`` times
  the threshold-to-mean distance inside the band) and minimum state duration (a new
  state is reported only after it has lasted that long) are off by default.
- The first ``settle_s`` seconds of filter output (the start-up transient of a filter
  starting from rest) are used neither for the window statistics nor for the baseline.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gaze_breath_node.core.baseline import BaselineError, BaselineRules, BaselineStats, robust_baseline
from gaze_breath_node.core.belt_quality import QUALITY_ARTIFACT, BeltQuality, QualityConfig
from gaze_breath_node.core.breath_tracker import BreathTracker
from gaze_breath_node.core.voluntary import VoluntaryConfig, VoluntaryCriterion
from srl_common.signal_filters import FILTER_TYPES, StreamingSosFilter, butterworth_sos

__all__ = ['BaselineError', 'BaselineStats']

#: Breathing states (mirror srl_interfaces/msg/BreathingState.msg).
STATE_REST = 0
STATE_FORWARD = 1
STATE_BACKWARD = 2
STATE_NAMES = {STATE_REST: 'REST', STATE_FORWARD: 'FORWARD', STATE_BACKWARD: 'BACKWARD'}

#: Marks samples in the hysteresis zone whose state is the previous sample's.
_KEEP = 255
CRITERIA = ('voluntary', 'seed')
BASELINE_STATISTICS = ('robust', 'range')


@dataclass(frozen=True)
class RespirationConfig:
    """Tunables of the decoder; defaults from seed 002 and DESIGN.md."""

    sample_rate_hz: float = 512.0
    filter_type: str = 'lowpass'
    cutoff_hz: tuple[float, ...] = (25.6,)
    filter_order: int = 2
    window_s: float = 20.0
    update_period_s: float = 0.1
    hysteresis: float = 0.0
    min_state_duration_s: float = 0.0
    baseline_margin: float = 1.5
    baseline_min_duration_s: float = 5.0
    require_baseline: bool = True
    settle_s: float = 0.2
    criterion: str = 'voluntary'
    baseline_statistics: str = 'robust'
    baseline_min_breaths: int = 3
    voluntary: VoluntaryConfig = field(default_factory=VoluntaryConfig)  # the held-step criterion
    quality_window_s: float = 10.0
    clip_fraction: float = 0.02
    clip_run: int = 4
    flat_window_s: float = 5.0
    flat_level: float = 0.05
    belt_limits: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.criterion not in CRITERIA:
            raise ValueError(f'criterion {self.criterion!r} is not one of {CRITERIA}')
        if self.baseline_statistics not in BASELINE_STATISTICS:
            raise ValueError(f'baseline statistics {self.baseline_statistics!r} are not one of '
                             f'{BASELINE_STATISTICS}')
        if self.belt_limits is not None and not self.belt_limits[0] < self.belt_limits[1]:
            raise ValueError(f'belt limits {self.belt_limits} must be (low, high) with low < high')
        if self.filter_type not in FILTER_TYPES:
            raise ValueError(f'filter type {self.filter_type!r} is not one of {FILTER_TYPES}')
        if self.update_period_s * self.sample_rate_hz < 1.0:
            raise ValueError(f'threshold update period {self.update_period_s} s is shorter than one '
                             f'sample at {self.sample_rate_hz} Hz')
        if self.window_s < self.update_period_s:
            raise ValueError(f'threshold window {self.window_s} s must be at least the update '
                             f'period {self.update_period_s} s')
        if not 0.0 <= self.hysteresis < 1.0:
            raise ValueError(f'hysteresis {self.hysteresis} must lie in [0, 1)')
        if self.min_state_duration_s < 0.0 or self.baseline_margin < 0.0:
            raise ValueError('min_state_duration_s and baseline_margin must not be negative')

    @property
    def update_samples(self) -> int:
        return max(1, round(self.update_period_s * self.sample_rate_hz))

    @property
    def window_samples(self) -> int:
        return max(1, round(self.window_s * self.sample_rate_hz))

    def quality(self) -> QualityConfig:
        return QualityConfig(self.sample_rate_hz, self.quality_window_s, self.clip_fraction, self.clip_run,
                             self.flat_window_s, self.belt_limits)

    def baseline_rules(self) -> BaselineRules:
        return BaselineRules(self.baseline_min_duration_s, self.baseline_min_breaths,
                             max_clipped=self.clip_fraction)

    def sos(self) -> np.ndarray:
        cutoff = self.cutoff_hz[0] if len(self.cutoff_hz) == 1 else self.cutoff_hz
        return butterworth_sos(self.filter_order, cutoff, self.sample_rate_hz, self.filter_type)


def seed_thresholds(window: np.ndarray) -> tuple[float, float, float]:
    """``(mean, upper, lower)`` of a window: upper = mean + 0.5 (max - mean),
    lower = mean - 0.5 (mean - min) (seed 002)."""
    mean = float(window.mean())
    return mean, mean + 0.5 * (float(window.max()) - mean), mean - 0.5 * (mean - float(window.min()))


class SlidingWindow:
    """The last ``length`` samples, kept contiguous (each sample is stored twice)."""

    def __init__(self, length: int) -> None:
        self.length = int(length)
        self._buffer = np.zeros(2 * self.length)
        self._head = 0
        self.count = 0

    def push(self, values: np.ndarray) -> None:
        values = values[-self.length:]
        n = values.size
        if n == 0:
            return
        first = min(n, self.length - self._head)
        for offset in (0, self.length):
            self._buffer[offset + self._head:offset + self._head + first] = values[:first]
            self._buffer[offset:offset + n - first] = values[first:]
        self._head = (self._head + n) % self.length
        self.count = min(self.count + n, self.length)

    def view(self) -> np.ndarray:
        start = (self._head - self.count) % self.length
        return self._buffer[start:start + self.count]


@dataclass(frozen=True)
class BreathingOutput:
    """Per-sample output for one chunk (arrays of the chunk's length) and the chunk's summary:
    quality flags (QUALITY_* bits), breathing rate (breaths/min) and tidal amplitude (belt
    units), both 0 while unknown."""

    filtered: np.ndarray
    upper: np.ndarray
    lower: np.ndarray
    states: np.ndarray
    quality: int = 0
    breathing_rate: float = 0.0
    tidal_amplitude: float = 0.0

    @property
    def state(self) -> int:
        return int(self.states[-1])


class RespirationDecoder:
    """Streaming belt decoder; ``process`` takes consecutive chunks of one channel."""

    def __init__(self, config: RespirationConfig | None = None) -> None:
        c = self.config = config or RespirationConfig()
        self._filter = StreamingSosFilter(c.sos(), 1)
        self._window = SlidingWindow(c.window_samples)
        self._update_samples = c.update_samples
        self._settle_samples = round(c.settle_s * c.sample_rate_hz)
        self._min_state_samples = round(c.min_state_duration_s * c.sample_rate_hz)
        self.voluntary = (VoluntaryCriterion(c.sample_rate_hz, max(1, round(c.window_s / c.update_period_s)),
                                             c.voluntary, self_scale=not c.require_baseline)
                          if c.criterion == 'voluntary' else None)
        self.quality = BeltQuality(c.quality())
        self.tracker = BreathTracker(c.sample_rate_hz)
        self.samples_seen = 0
        self.mean = self.upper = self.lower = float('nan')
        self.baseline: BaselineStats | None = None
        self._baseline_samples: list[np.ndarray] = []
        self._baseline_raw = self._baseline_clipped = 0
        self._reported = STATE_REST
        self._run_state = STATE_REST
        self._run_length = 0

    @property
    def calibrated(self) -> bool:
        return self.baseline is not None or not self.config.require_baseline

    @property
    def thresholds_ready(self) -> bool:
        return math.isfinite(self.upper)

    @property
    def rest_level(self) -> float:
        """The level the thresholds are set about: the window's median (voluntary) or mean (seed)."""
        return self.voluntary.centre if self.voluntary is not None else self.mean

    # -- baseline ----------------------------------------------------------------------

    def start_baseline(self) -> None:
        """Forget the samples of an earlier, unfinished baseline recording."""
        self._baseline_samples = []
        self._baseline_raw = self._baseline_clipped = 0

    def finish_baseline(self) -> BaselineStats:
        """Baseline statistics from the samples marked since ``start_baseline``
        (``core.baseline.robust_baseline``).

        Raises ``BaselineError`` (saying why and what to do) when the recording is too short,
        flat, irregular or clipped; the previous baseline (if any) is kept.
        """
        samples = np.concatenate(self._baseline_samples) if self._baseline_samples else np.empty(0)
        clipped = self._baseline_clipped / self._baseline_raw if self._baseline_raw else 0.0
        self.start_baseline()
        baseline = robust_baseline(samples, self.config.sample_rate_hz, self.config.baseline_rules(),
                                   clipped, robust=self.config.baseline_statistics == 'robust')
        self.set_baseline(baseline)
        return baseline

    def set_baseline(self, baseline: BaselineStats | None) -> None:
        self.baseline = baseline
        if baseline is None:
            return
        tidal = baseline.tidal_amplitude if np.isfinite(baseline.tidal_amplitude) else baseline.expansion
        self.tracker.hysteresis = 0.3 * tidal
        self.tracker.seed_breaths(baseline.recent_troughs, tidal)
        self.quality.flat_level = self.config.flat_level * tidal
        if self.voluntary is not None:
            self.voluntary.scale = (tidal, baseline.midline)
            self._update_thresholds(push=False)  # the thresholds at once, not at the next update

    def reset_stream(self) -> None:
        """The belt's time base jumped: forget the excursion under way and the short-term
        memories (plateau and slew windows, the breath being cut, the debounce); the filter,
        the rest-level window and the baseline stay."""
        if self.voluntary is not None:
            self.voluntary.reset_excursion()
        self.tracker.reset_breath()
        self._reported = self._run_state = STATE_REST
        self._run_length = 0

    # -- streaming ---------------------------------------------------------------------

    def process(self, chunk: np.ndarray, baseline_mask: np.ndarray | None = None) -> BreathingOutput:
        """Filter one chunk (``S`` samples), update thresholds, classify each sample.

        ``baseline_mask`` (``S`` booleans) marks samples recorded during the baseline phase.
        """
        raw = np.asarray(chunk, dtype=float).reshape(-1)
        quality = self.quality.process(raw)
        filtered = self._filter.process(raw[:, None])[:, 0]
        size = filtered.size
        if baseline_mask is not None:
            marked = np.asarray(baseline_mask, dtype=bool)
            if marked.any():
                settled = np.arange(self.samples_seen, self.samples_seen + size) >= self._settle_samples
                self._baseline_samples.append(filtered[marked & settled])
                self._baseline_raw += int(np.count_nonzero(marked))
                self._baseline_clipped += int(np.count_nonzero(marked & self.quality.last_clipped))
        # Thresholds are constant between updates: one segment per update period.
        levels = np.empty((3, size))
        states = np.zeros(size, dtype=np.uint8)
        frozen = np.zeros(size, dtype=bool)
        artifact = False
        smooth = self.voluntary.smooth(filtered) if self.voluntary is not None else None
        position = 0
        while position < size:
            segment = min(size - position, self._update_samples - self.samples_seen % self._update_samples)
            end = position + segment
            levels[0, position:end] = self.rest_level
            levels[1, position:end] = self.upper
            levels[2, position:end] = self.lower
            usable = max(position, self._settle_samples - self.samples_seen + position)
            if self.voluntary is not None:
                states[position:end], frozen[position:end] = self.voluntary.classify(
                    filtered[position:end], smooth[position:end])
                artifact |= self.voluntary.artifact_seen
                if usable < end:
                    self.voluntary.push(filtered[usable:end], frozen[usable:end])
                self.tracker.process(filtered[position:end], self.voluntary.reference, frozen[position:end])
            elif usable < end:
                self._window.push(filtered[usable:end])
            self.samples_seen += segment
            position = end
            if self.samples_seen % self._update_samples == 0:
                self._update_thresholds()
        centre, upper, lower = levels
        if self.voluntary is None:
            states = self._classify(filtered, centre, upper, lower)
            self.tracker.process(filtered, centre, states != STATE_REST)
        else:
            if not self.calibrated:
                states[:] = STATE_REST
            states = self._debounce(states)
            if artifact:
                quality |= QUALITY_ARTIFACT
        return BreathingOutput(filtered, upper, lower, states, quality, self.tracker.rate_per_min,
                               self.tracker.tidal_amplitude)

    def _update_thresholds(self, push: bool = True) -> None:
        if self.voluntary is not None:
            midline = depth = float('nan')
            if self.baseline is not None and math.isfinite(self.baseline.half_span):
                depth = self.tracker.recent_depth
                scale = depth / self.baseline.tidal_amplitude if math.isfinite(depth) else 1.0
                midline = self.tracker.end_expiratory_level + self.baseline.half_span * scale
            self.voluntary.update(midline, depth, push)
            v = self.voluntary
            self.mean, self.upper, self.lower = v.centre, v.upper, v.lower
            return
        if not self._window.count:
            return
        mean, upper, lower = seed_thresholds(self._window.view())
        if self.baseline is not None:
            upper = max(upper, mean + self.config.baseline_margin * self.baseline.expansion)
            lower = min(lower, mean - self.config.baseline_margin * self.baseline.contraction)
        self.mean, self.upper, self.lower = mean, upper, lower

    def _classify(self, filtered: np.ndarray, mean: np.ndarray, upper: np.ndarray,
                  lower: np.ndarray) -> np.ndarray:
        raw = np.zeros(filtered.size, dtype=np.uint8)  # STATE_REST
        raw[filtered > upper] = STATE_FORWARD
        raw[filtered < lower] = STATE_BACKWARD
        hysteresis = self.config.hysteresis
        if hysteresis > 0.0:
            upper_release = upper - hysteresis * (upper - mean)
            lower_release = lower + hysteresis * (mean - lower)
            upper_zone = (filtered >= upper_release) & (filtered <= upper)
            lower_zone = (filtered <= lower_release) & (filtered >= lower)
            raw[upper_zone | lower_zone] = _KEEP
            raw = self._hold_previous(raw)
            # Inside the upper zone a BACKWARD state cannot persist, nor FORWARD in the lower.
            raw[upper_zone & (raw == STATE_BACKWARD)] = STATE_REST
            raw[lower_zone & (raw == STATE_FORWARD)] = STATE_REST
        if not self.calibrated:
            raw[:] = STATE_REST
        # Before the first update the thresholds are NaN and every comparison is false: REST.
        return self._debounce(raw)

    def _hold_previous(self, raw: np.ndarray) -> np.ndarray:
        """Replace ``_KEEP`` entries by the last decided state (carried across chunks)."""
        decided = raw != _KEEP
        index = np.where(decided, np.arange(raw.size), -1)
        np.maximum.accumulate(index, out=index)
        previous = self._run_state
        return np.where(index >= 0, raw[np.maximum(index, 0)], previous).astype(np.uint8)

    def _debounce(self, raw: np.ndarray) -> np.ndarray:
        """Report a new state only once it has lasted ``min_state_duration_s``."""
        required = self._min_state_samples
        if required <= 1:
            if raw.size:
                self._reported = self._run_state = int(raw[-1])
            return raw
        out = np.empty_like(raw)
        starts = np.concatenate(([0], np.flatnonzero(np.diff(raw)) + 1))
        ends = np.concatenate((starts[1:], [raw.size]))
        for start, end in zip(starts, ends, strict=True):
            value = int(raw[start])
            previous_length = self._run_length if value == self._run_state else 0
            self._run_state, self._run_length = value, previous_length + end - start
            switch = start + max(0, required - previous_length - 1)
            if value != self._reported and switch < end:
                out[start:switch] = self._reported
                out[switch:end] = value
                self._reported = value
            else:
                out[start:end] = self._reported
        return out
