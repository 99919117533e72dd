"""Belt signal quality: clipping, saturation, a flat belt (no rclpy).

Per raw sample (before the filter):

- **clipped**: part of a run of at least ``clip_run`` identical samples at the running maximum
  or minimum of everything seen, that extreme having stood for ``RAIL_S`` (an ADC rail: the
  signal sits at the same code again and again);
- **saturated**: at or beyond the configured ADC range ``limits`` (``(low, high)``; None: not
  checked);
- **flat**: the belt's peak-to-peak over the last ``flat_window_s`` is at most ``flat_level``
  (belt units; the decoder sets it from the baseline's tidal amplitude, until then only an
  exactly constant signal is flat): belt off, loose or disconnected.

Clipping and saturation become flags when their share of the last ``window_s`` exceeds
``max_fraction``. Chunks may have any size: run lengths, extremes and the windows carry.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

#: Quality bits (mirror srl_interfaces/msg/BreathingState.msg).
QUALITY_CLIPPED = 1
QUALITY_SATURATED = 2
QUALITY_FLAT = 4
QUALITY_ARTIFACT = 8
#: An extreme counts as an ADC rail once it has stood this long (s).
RAIL_S = 1.0
QUALITY_NAMES = {QUALITY_CLIPPED: 'clipped', QUALITY_SATURATED: 'saturated', QUALITY_FLAT: 'flat',
                 QUALITY_ARTIFACT: 'artifact'}


def quality_names(flags: int) -> list[str]:
    return [name for bit, name in QUALITY_NAMES.items() if flags & bit]


@dataclass(frozen=True)
class QualityConfig:
    sample_rate_hz: float = 512.0
    window_s: float = 10.0
    max_fraction: float = 0.02
    clip_run: int = 4
    flat_window_s: float = 5.0
    limits: tuple[float, float] | None = None


class _WindowShare:
    """Share of flagged samples over the last ``length`` samples, kept per chunk."""

    def __init__(self, length: int) -> None:
        self.length = length
        self._chunks: deque[tuple[int, int]] = deque()
        self._samples = self._flagged = 0

    def push(self, size: int, flagged: int) -> float:
        self._chunks.append((size, flagged))
        self._samples += size
        self._flagged += flagged
        while len(self._chunks) > 1 and self._samples - self._chunks[0][0] >= self.length:
            old_size, old_flagged = self._chunks.popleft()
            self._samples -= old_size
            self._flagged -= old_flagged
        return self._flagged / self._samples


class BeltQuality:
    """Streams raw belt chunks; ``process`` returns the chunk's flags (an int of QUALITY_*)."""

    def __init__(self, config: QualityConfig) -> None:
        self.config = config
        fs = config.sample_rate_hz
        self.flat_level = 0.0
        self._clipped = _WindowShare(round(config.window_s * fs))
        self._saturated = _WindowShare(round(config.window_s * fs))
        self._flat_blocks: deque[tuple[int, int]] = deque()  # (chunk index, size)
        self._highs: deque[tuple[int, float]] = deque()
        self._lows: deque[tuple[int, float]] = deque()
        self._chunks_seen = 0
        self._flat_samples = 0
        self._flat_length = round(config.flat_window_s * fs)
        self._maximum = -np.inf
        self._minimum = np.inf
        self._since = [0, 0]  # sample index at which the maximum / minimum last moved
        self._samples = 0
        self._rail_n = round(RAIL_S * fs)
        self._run_value = np.nan
        self._run_length = 0
        self.clipped_share = self.saturated_share = 0.0
        self.clipped_samples = 0
        self.last_clipped = np.zeros(0, dtype=bool)
        self.flags = 0

    def clipped_mask(self, raw: np.ndarray, extremes: tuple[float, float] | None = None) -> np.ndarray:
        """Samples of ``raw`` that are at least the ``clip_run``-th of a run of equal values at
        the running maximum or minimum, once that extreme has stood for ``RAIL_S`` (a rail is hit
        again and again at the same code; a quantised breath that sets a new extreme is not).
        Extremes, their ages and the open run carry across chunks: any chunking, one mask."""
        low, high = (float(raw.min()), float(raw.max())) if extremes is None else extremes
        if self._minimum < low and high < self._maximum:
            # Strictly inside the extremes seen: nothing here is at a rail, nor can it become one
            # (the extremes only widen), so the open run does not matter either.
            self._run_value, self._run_length = float(raw[-1]), 1
            return np.zeros(raw.size, dtype=bool)
        index = self._samples + np.arange(raw.size)
        self._samples += raw.size
        at_rail = np.zeros(raw.size, dtype=bool)
        for side, accumulate in ((0, np.maximum.accumulate), (1, np.minimum.accumulate)):
            previous = (self._maximum, self._minimum)[side]
            running = accumulate(np.concatenate(([previous], raw)))
            moved = running[1:] != running[:-1]
            since = np.maximum.accumulate(np.where(moved, index, self._since[side]))
            self._since[side] = int(since[-1])
            at_rail |= (raw == running[1:]) & (index - since >= self._rail_n)
            if side == 0:
                self._maximum = float(running[-1])
            else:
                self._minimum = float(running[-1])
        change = np.empty(raw.size, dtype=bool)
        change[0] = raw[0] != self._run_value
        change[1:] = raw[1:] != raw[:-1]
        positions = np.arange(raw.size)
        run_start = np.maximum.accumulate(np.where(change, positions, 0))
        # Position in the run; the run open at the chunk's start continues the carried one.
        position = positions - run_start + np.where(change[run_start], 0, self._run_length)
        self._run_value, self._run_length = float(raw[-1]), int(position[-1] + 1)
        return at_rail & (position + 1 >= self.config.clip_run) & (self._maximum > self._minimum)

    def process(self, raw: np.ndarray) -> int:
        c = self.config
        extremes = float(raw.min()), float(raw.max())  # once for the clipping and the flat tests
        clipped = self.last_clipped = self.clipped_mask(raw, extremes)
        self.clipped_samples += int(np.count_nonzero(clipped))
        self.clipped_share = self._clipped.push(raw.size, int(np.count_nonzero(clipped)))
        flags = QUALITY_CLIPPED if self.clipped_share > c.max_fraction else 0
        if c.limits is not None:
            beyond = int(np.count_nonzero((raw <= c.limits[0]) | (raw >= c.limits[1])))
            self.saturated_share = self._saturated.push(raw.size, beyond)
            flags |= QUALITY_SATURATED if self.saturated_share > c.max_fraction else 0
        if self._is_flat(raw.size, *extremes):
            flags |= QUALITY_FLAT
        self.flags = flags
        return flags

    def _is_flat(self, size: int, low: float, high: float) -> bool:
        """Peak-to-peak over the last ``flat_window_s`` (whole chunks) at most ``flat_level``;
        sliding maximum and minimum of the chunks' extremes (this chunk: ``size`` samples between
        ``low`` and ``high``) kept in monotonic deques."""
        index = self._chunks_seen
        self._chunks_seen += 1
        self._flat_blocks.append((index, size))
        self._flat_samples += size
        blocks = self._flat_blocks
        while len(blocks) > 1 and self._flat_samples - blocks[0][1] >= self._flat_length:
            self._flat_samples -= self._flat_blocks.popleft()[1]
        oldest = self._flat_blocks[0][0]
        highs, lows = self._highs, self._lows
        while highs and not highs[-1][1] > high:
            highs.pop()
        highs.append((index, high))
        while highs[0][0] < oldest:
            highs.popleft()
        while lows and not lows[-1][1] < low:
            lows.pop()
        lows.append((index, low))
        while lows[0][0] < oldest:
            lows.popleft()
        if self._flat_samples < self._flat_length:
            return False
        return self._highs[0][1] - self._lows[0][1] <= self.flat_level
