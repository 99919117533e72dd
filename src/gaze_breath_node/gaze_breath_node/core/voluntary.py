"""The voluntary-manoeuvre criterion: held expansions and contractions, not sighs, talking or
tugs (no rclpy; the decision is argued in the package README).

Rest level and thresholds, updated every update period from a window of rest breathing::

    centre = end-expiratory level + half span of a breath (baseline shape, recent depth)
    upper  = centre + margin * A,      lower = centre - margin * A

with ``A`` the tidal amplitude of the last 5 rest breaths within ``DEPTH_RANGE`` times the
baseline's (breathing deepens and settles over a session; a shallow spell makes the thresholds
only a little touchier) and the end-expiratory level
the median trough of the same breaths (``core.breath_tracker``, which cuts breaths about the median of a
window of per-period means): the lungs return to about the same volume after every breath
whatever its depth, a median over breaths ignores a sigh, and unlike the median of the
samples it does not depend on how long breaths pause at the top or bottom. Until two breaths
are known the centre is the window's median plus the baseline's midline offset. The window learns
only from rest breathing: periods and breaths with samples inside a manoeuvre, an excursion
rejected as a sigh, speech or a tug, or the ``refractory_s`` after a manoeuvre are left out
(**adaptation freeze**), so a held deep breath
cannot raise the lower threshold into ordinary exhales; an excursion longer than
``max_hold_s`` is taken as a new belt level and learnt.

An excursion beyond a threshold becomes FORWARD (BACKWARD) only if it is a *held step*:

1. it moved away from the centre, on its side of the centre, at ``step_speed`` tidal
   amplitudes per second or faster (over 50 ms) from ``QUICK_WINDOW_S`` before it crossed
   until its plateau: a deliberate step, not a deep normal breath, a drift or the deeper
   exhale after a released expansion;
   It must also not begin within ``REBOUND_S`` of the end of a manoeuvre the other way;
2. no sample of it, nor of the ``ARTIFACT_HOLDOFF_S`` before it, moved faster than
   ``slew_limit`` tidal amplitudes per second (over 10 ms): a tug on the belt, not a chest;
3. it reaches a **plateau**, the smoothed signal (8 Hz low-pass) staying within
   ``plateau_band`` tidal amplitudes for ``plateau_window_s``, within ``settle_time_s`` of the
   crossing: a deliberate expansion is a quick step that is then held; a sigh is a breath that
   keeps rising for 0.6 s or more after it crosses (its inspiration lasts 1.5-3 s) and a speech
   inhalation turns into a steady exhalation without a plateau.

It lasts until the signal is back inside ``release`` of the threshold-to-centre distance or
moves back towards the centre at ``step_speed`` (released); it ends at once if in its first
``CONFIRM_S`` it falls back more than ``HOLD_DROP`` tidal amplitudes from where it began or
faster than ``HOLD_SPEED`` per second (not held after all). A rejected excursion stays REST
until it is back inside the same level (or, paused, a new step starts from it). Samples before
the thresholds exist are REST and frozen nowhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gaze_breath_node.core import voluntary_kernel
from srl_common.signal_filters import StreamingSosFilter, butterworth_sos

#: Breathing states (mirror srl_interfaces/msg/BreathingState.msg).
STATE_REST, STATE_FORWARD, STATE_BACKWARD = 0, 1, 2
#: Phases of an excursion.
IDLE, CANDIDATE, ACTIVE, REJECTED = 0, 1, 2, 3
#: Low-pass of the signal the plateau and level tests see (Hz): breathing passes, noise not.
SMOOTH_HZ = 8.0
#: The window's median (the breath cutter's reference) is taken every this many updates.
REFERENCE_UPDATES = 10
#: Lag of the slew-rate test (s).
SLEW_LAG_S = 0.01
#: The step-speed test: speed over this lag (s), its maximum over this window before the crossing (s).
STEP_LAG_S = 0.05
QUICK_WINDOW_S = 0.25
#: In its first CONFIRM_S an activation that falls back by more than HOLD_DROP tidal
#: amplitudes from where it began, or falls faster than HOLD_SPEED tidal amplitudes per second,
#: was not held (the top of a speech inhalation or of a deep breath).
CONFIRM_S = 0.3
HOLD_DROP = 0.07
HOLD_SPEED = 0.6
#: A new step on a rejected (slow) excursion, after it stopped, needs this share of the step
#: speed: beyond the threshold already, a breath that has paused does not rise again.
REARM = 0.7
#: An excursion the other way within this long of the end of a manoeuvre (s) is its rebound
#: (the deeper exhale after a released expansion), not a manoeuvre.
REBOUND_S = 0.8
#: The scale follows the recent breaths' depth within these factors of the baseline's.
DEPTH_RANGE = (0.75, 2.0)
#: After a sample faster than the slew limit no excursion counts for this long (s): the belt
#: springs back from a tug.
ARTIFACT_HOLDOFF_S = 0.5


@dataclass(frozen=True)
class VoluntaryConfig:
    """Tunables of the held-step criterion (tidal amplitudes, seconds)."""

    margin: float = 1.25
    step_speed: float = 3.0
    plateau_window_s: float = 0.13
    plateau_band: float = 0.03
    settle_time_s: float = 0.6
    release: float = 0.5
    slew_limit: float = 40.0
    refractory_s: float = 3.0
    max_hold_s: float = 15.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.release < 1.0:
            raise ValueError(f'voluntary.release {self.release} must lie in [0, 1)')
        if min(self.step_speed, self.plateau_window_s, self.plateau_band, self.settle_time_s, self.slew_limit,
               self.max_hold_s) <= 0.0 or self.refractory_s < 0.0:
            raise ValueError('voluntary plateau window and band, settle time, slew limit and maximum hold '
                             'must be positive, the refractory period not negative')


class VoluntaryCriterion:
    """Streams filtered belt samples segment by segment (one update period at most)."""

    def __init__(self, sample_rate_hz: float, window_entries: int, config: VoluntaryConfig,
                 self_scale: bool = False) -> None:
        """``self_scale``: without a baseline, take the scale from the window's spread (else no
        thresholds until ``scale`` is set from a baseline)."""
        self.config = config
        self.self_scale = self_scale
        fs = self.fs = float(sample_rate_hz)
        self._smoother = StreamingSosFilter(butterworth_sos(2, min(SMOOTH_HZ, 0.4 * fs), fs, 'lowpass'), 1)
        self._plateau_n = max(2, round(config.plateau_window_s * fs))
        self._slew_lag = max(1, round(SLEW_LAG_S * fs))
        self._step_lag = max(1, round(STEP_LAG_S * fs))
        self._quick_n = max(1, round(QUICK_WINDOW_S * fs))
        self._holdoff_n = round(ARTIFACT_HOLDOFF_S * fs)
        self._rebound_n = round(REBOUND_S * fs)
        self._confirm_n = round(CONFIRM_S * fs)
        self._activated, self._activation_level = 0, 0.0
        self._ended = (0, -(10**12))  # direction and sample of the last excursion's end
        self._last_fast = -(10**12)
        self._settle_n = round(config.settle_time_s * fs)
        self._refractory_n = round(config.refractory_s * fs)
        self._max_hold_n = round(config.max_hold_s * fs)
        self._smooth_tail = np.full(max(self._plateau_n, self._step_lag + self._quick_n), np.nan)
        self._filtered_tail = np.full(self._slew_lag, np.nan)
        self.window = _Window(window_entries)
        self._parts: list[np.ndarray] = []
        self._seen = 0
        self.phase, self.direction = IDLE, 0
        self._excursion = self._crossing = 0
        self._learn = False  # the excursion under way teaches the window (a slow one)
        self._calm = False  # a rejected excursion stopped rising (a new step may follow)
        self._fastest = 0.0  # the candidate's fastest way out (belt units per second)
        self._was_active = False  # the excursion under way was a manoeuvre
        self._refractory_until = 0
        self.artifact = self.artifact_seen = False
        self.samples_seen = 0
        self.centre = self.upper = self.lower = float('nan')
        #: Median of the window: the breath cutter's reference.
        self.reference = float('nan')
        self._updates = 0
        #: Tidal amplitude and midline offset (belt units) from the baseline; None: from the window.
        self.scale: tuple[float, float] | None = None
        self.tidal_amplitude = float('nan')
        self.activations = self.artifacts = 0
        #: Rejected excursions per reason (slow, no plateau, artifact, held too long).
        self.rejections: dict[str, int] = {}
        #: Set to a list to record ``(sample, event)`` of every excursion (tests, tuning).
        self.trace: list[tuple[int, str]] | None = None
        self._k = 0
        self._int_state = np.zeros(voluntary_kernel.INT_SIZE, dtype=np.int64)
        self._float_state = np.zeros(voluntary_kernel.FLOAT_SIZE)
        voluntary_kernel.warm_up()  # compiled (or loaded) here, at configure, not in a callback

    @property
    def ready(self) -> bool:
        return math.isfinite(self.upper)

    # -- thresholds --------------------------------------------------------------------

    def push(self, filtered: np.ndarray, frozen: np.ndarray) -> None:
        """Account a segment's settled samples; ``frozen`` ones do not teach the window."""
        self._seen += filtered.size
        # Kept, not summed, until the period ends: one sum whatever the chunking (bit-exact).
        self._parts.append(filtered[~frozen])

    def update(self, midline: float = float('nan'), depth: float = float('nan'),
               push: bool = True) -> None:
        """End of an update period: the period's mean joins the window if at least half of it
        was rest breathing; new rest level and thresholds. ``midline``: the rest level from
        the recent breaths (see the module docstring), NaN until it is known; ``depth``: their
        tidal amplitude, the scale of every test (within ``DEPTH_RANGE`` times the
        baseline's; NaN: the baseline's). ``push`` false: only recompute (a new baseline)."""
        if push:
            used = np.concatenate(self._parts) if self._parts else np.empty(0)
            if self._seen and 2 * used.size >= self._seen:
                self.window.push(float(used.mean()))
            self._parts, self._seen = [], 0
        if not self.window.count:
            return
        values = self.window.view()
        # The breath cutter's reference moves slowly: its median once every REFERENCE_UPDATES.
        self._updates += 1
        if self._updates % REFERENCE_UPDATES == 1 or not math.isfinite(self.reference) or not push:
            self.reference = float(np.median(values))
        if self.scale is not None:
            tidal, offset = self.scale
            if math.isfinite(depth):
                tidal = float(np.clip(depth, tidal * DEPTH_RANGE[0], tidal * DEPTH_RANGE[1]))
        elif not self.self_scale:
            return
        else:
            # No baseline (allowed by baseline.required false): the window's robust spread; for
            # a sine, MAD = A / sqrt(2).
            tidal, offset = float(np.sqrt(2.0) * np.median(np.abs(values - self.reference))), 0.0
            if values.size < 20 or not tidal > 0.0:
                return
        self.tidal_amplitude = tidal
        self.centre = midline if math.isfinite(midline) else self.reference + offset
        self.upper = self.centre + self.config.margin * tidal
        self.lower = self.centre - self.config.margin * tidal

    def reset_excursion(self) -> None:
        self.phase, self.direction, self.artifact, self._learn = IDLE, 0, False, False
        self._refractory_until = 0
        self._last_fast = -(10**12)
        self._ended = (0, -(10**12))
        self._smooth_tail[:] = np.nan
        self._filtered_tail[:] = np.nan

    # -- classification ----------------------------------------------------------------

    def smooth(self, filtered: np.ndarray) -> np.ndarray:
        """The 8 Hz low-pass of a chunk of filtered samples (its state carries on)."""
        return self._smoother.process(filtered[:, None])[:, 0]

    def classify(self, filtered: np.ndarray, smooth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States and frozen mask of one segment (filtered samples and their ``smooth``), with
        the thresholds of its start."""
        size = filtered.size
        extended = np.concatenate((self._smooth_tail, smooth))
        lagged = np.concatenate((self._filtered_tail, filtered))
        self._smooth_tail = extended[-self._smooth_tail.size:]
        self._filtered_tail = lagged[-self._slew_lag:]
        states = np.zeros(size, dtype=np.uint8)
        frozen = np.zeros(size, dtype=bool)
        self.artifact_seen = self.artifact
        start = self.samples_seen
        self.samples_seen += size
        if not self.ready:
            return states, frozen
        tidal, c = self.tidal_amplitude, self.config
        upper, lower, centre = self.upper, self.lower, self.centre
        # The per-sample tests and the excursion state machine, compiled (``core.voluntary_kernel``:
        # numpy's expressions element by element and the loop's operations in the loop's order).
        # Each constant is the product or sum the Python code formed; its events become the
        # counters and the trace.
        vk = voluntary_kernel
        step = c.step_speed * tidal
        constants = np.array((
            upper, lower, step, tidal, centre + c.release * (upper - centre),
            centre - c.release * (centre - lower), REARM, HOLD_DROP, HOLD_SPEED, self.fs / self._slew_lag,
            c.slew_limit * tidal, self.fs / self._step_lag, centre, c.plateau_band * tidal))
        limits = np.array((
            start, self._rebound_n, self._settle_n, self._confirm_n, self._max_hold_n, self._refractory_n,
            self._holdoff_n, self._plateau_n, self._step_lag, self._quick_n), dtype=np.int64)
        ints = self._int_state
        ints[:] = (
            self.phase, self.direction, self._excursion, self._was_active, self._crossing, self._learn,
            self._calm, self._activated, self.activations, self._ended[0], self._ended[1],
            self._refractory_until, self.artifact, self.artifact_seen, self.artifacts, self._k,
            self._last_fast)
        floats = self._float_state
        floats[:] = (self._fastest, self._activation_level)
        events = np.empty((vk.EVENTS_PER_SAMPLE * size, 3), dtype=np.int64)
        count = vk.classify_segment(filtered, lagged, extended, constants, limits, ints, floats, states,
                                    frozen, events)
        (phase, direction, self._excursion, was_active, self._crossing, learn, calm, self._activated,
         self.activations, ended_direction, ended_sample, self._refractory_until, artifact, artifact_seen,
         self.artifacts, self._k, self._last_fast) = ints.tolist()
        self.phase, self.direction = phase, direction
        self._was_active, self._learn, self._calm = bool(was_active), bool(learn), bool(calm)
        self.artifact, self.artifact_seen = bool(artifact), bool(artifact_seen)
        self._ended = (ended_direction, ended_sample)
        self._fastest, self._activation_level = floats.tolist()
        for k, code, sign in events[:count].tolist():
            name = vk.EVENTS[code]
            if code >= vk.FIRST_REASON:
                self.rejections[name] = self.rejections.get(name, 0) + 1
            if self.trace is not None:
                self.trace.append((k, f'{"+" if sign > 0 else "-"} {name}'))
        return states, frozen


class _Window:
    """The last ``length`` values, contiguous (each stored twice)."""

    def __init__(self, length: int) -> None:
        self.length = max(1, int(length))
        self._buffer = np.zeros(2 * self.length)
        self._head = 0
        self.count = 0

    def push(self, value: float) -> None:
        self._buffer[self._head] = self._buffer[self._head + self.length] = value
        self._head = (self._head + 1) % self.length
        self.count = min(self.count + 1, self.length)

    def view(self) -> np.ndarray:
        start = (self._head - self.count) % self.length
        return self._buffer[start:start + self.count]
