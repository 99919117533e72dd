"""Streaming HD-EMG preprocessing (seed 001, section 6.3; no rclpy).

Raw samples of the layout's electrodes (``emg_node.core.layout.GridLayout``, re-exported
here) arrive in ``S x C`` chunks. Each chunk is band-passed (4th-order Butterworth,
20-500 Hz, state carried across chunks) and turned into an RMS envelope over a
``window``-sample window, one envelope frame every ``hop`` samples. Frames are aligned to
the absolute sample count, so any chunking gives the same frames. Every step is vectorised
over channels; the band-pass and the squared hop sums are compiled loops over the ``S x C``
block as it comes (``srl_common.signal_filters.sos_cascade``, ``hop_square_sums``).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from emg_node.core.layout import GridLayout
from srl_common.compiled import kernel
from srl_common.signal_filters import StreamingSosFilter, butterworth_sos

__all__ = ['EmgPreprocessor', 'GridLayout', 'PreprocessingSettings', 'RmsEnvelope', 'envelope_step',
           'hop_square_sums', 'window_frames']

#: numpy's pairwise summation (``pairwise_sum`` in its add loop): 8 running sums of every 8th
#: element up to this many elements, split in two halves (at a multiple of 8) beyond.
PAIRWISE_BLOCK = 128


@dataclass(frozen=True)
class PreprocessingSettings:
    """Band-pass and envelope settings; samples counts at ``sample_rate_hz``."""

    sample_rate_hz: float = 2048.0
    filter_order: int = 4
    band_low_hz: float = 20.0
    band_high_hz: float = 500.0
    rms_window: int = 256   # 125 ms at 2048 Hz (seed)
    rms_hop: int = 32       # 15.625 ms: one frame per 32-sample block

    def __post_init__(self) -> None:
        if self.rms_window < 1 or self.rms_hop < 1 or self.rms_window % self.rms_hop:
            raise ValueError(f'RMS window ({self.rms_window} samples) must be a positive multiple '
                             f'of the hop ({self.rms_hop} samples)')

    def as_dict(self) -> dict[str, float | int]:
        return {'sample_rate_hz': self.sample_rate_hz, 'filter_order': self.filter_order,
                'band_low_hz': self.band_low_hz, 'band_high_hz': self.band_high_hz,
                'rms_window': self.rms_window, 'rms_hop': self.rms_hop}


@kernel
def pairwise_square_sum(samples: np.ndarray, first: int, n: int, out: np.ndarray) -> None:
    """``out[c]`` = sum of ``samples[first + i, c] ** 2`` for ``i < n``, added in numpy's pairwise
    order over a contiguous run (what ``np.square(x).sum(axis=0)`` does when each channel's samples
    are contiguous): below 8 elements in turn from -0; up to ``PAIRWISE_BLOCK``, 8 running sums
    r_j of elements j, j + 8, ..., combined as ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7)),
    then the last n % 8 in turn; beyond, the two halves' sums added. The channels innermost."""
    channels = samples.shape[1]
    if n < 8:
        for c in range(channels):
            out[c] = -0.0
        for i in range(first, first + n):
            for c in range(channels):
                value = samples[i, c]
                out[c] += value * value
    elif n <= PAIRWISE_BLOCK:
        r = np.empty((8, channels))
        for j in range(8):
            for c in range(channels):
                value = samples[first + j, c]
                r[j, c] = value * value
        i = 8
        while i < n - n % 8:
            for j in range(8):
                for c in range(channels):
                    value = samples[first + i + j, c]
                    r[j, c] += value * value
            i += 8
        for c in range(channels):
            out[c] = ((r[0, c] + r[1, c]) + (r[2, c] + r[3, c])) + ((r[4, c] + r[5, c]) + (r[6, c] + r[7, c]))
        while i < n:
            for c in range(channels):
                value = samples[first + i, c]
                out[c] += value * value
            i += 1
    else:
        half = n // 2
        half -= half % 8
        right = np.empty(channels)
        pairwise_square_sum(samples, first, half, out)
        pairwise_square_sum(samples, first + half, n - half, right)
        for c in range(channels):
            out[c] += right[c]


@kernel
def hop_square_sums(samples: np.ndarray, starts: np.ndarray, sums: np.ndarray) -> None:
    """``sums`` (``len(starts) x C``) = ``np.add.reduceat(squares, starts, axis=0)`` of the squares of
    ``samples`` (``S x C``) laid out channel by channel (as the envelope has always summed them):
    per segment [start, next start or S), the first square plus the pairwise sum of the others."""
    count, channels = samples.shape
    rest = np.empty(channels)
    for k in range(starts.size):
        start = starts[k]
        end = starts[k + 1] if k + 1 < starts.size else count
        for c in range(channels):
            value = samples[start, c]
            sums[k, c] = value * value
        if end - start > 1:
            pairwise_square_sum(samples, start + 1, end - start - 1, rest)
            for c in range(channels):
                sums[k, c] += rest[c]


@kernel
def window_frames(history: np.ndarray, hop_sums: np.ndarray, skip: int, window: int, frames: np.ndarray,
                  new_history: np.ndarray) -> None:
    """RMS frames of the hop sums ``e`` = ``history`` (the last H - 1, oldest first) then ``hop_sums``
    (``n x C``): ``frames[j - skip] = sqrt((((e[j] + e[j + 1]) + e[j + 2]) + ... + e[j + H - 1]) /
    window)`` for ``skip <= j < n`` (the sum in this order for any chunking: exact repeats), and
    ``new_history`` the last H - 1 of ``e``."""
    before = history.shape[0]
    count, channels = hop_sums.shape
    for j in range(skip, count):
        row = frames[j - skip]
        for offset in range(before + 1):
            index = j + offset
            hop = history[index] if index < before else hop_sums[index - before]
            if offset == 0:
                for c in range(channels):
                    row[c] = hop[c]
            else:
                for c in range(channels):
                    row[c] += hop[c]
        for c in range(channels):
            row[c] = np.sqrt(row[c] / window)
    for i in range(before):
        index = count + i
        source = history[index] if index < before else hop_sums[index - before]
        for c in range(channels):
            new_history[i, c] = source[c]


@kernel
def envelope_step(samples: np.ndarray, starts: np.ndarray, new_hops: int, partial: np.ndarray,
                  add_partial: bool, history: np.ndarray, skip: int, window: int, frames: np.ndarray,
                  new_history: np.ndarray, new_partial: np.ndarray) -> None:
    """One chunk of ``RmsEnvelope.process`` that completes ``new_hops`` hops: the segment sums
    (``hop_square_sums``), the carried partial hop added to the first (``add_partial``), the frames
    and the history (``window_frames``), and a remaining partial hop's sum into ``new_partial``
    (when ``starts`` has a segment after the hops): one compiled call per chunk."""
    sums = np.empty((starts.size, samples.shape[1]))
    hop_square_sums(samples, starts, sums)
    if add_partial:
        for c in range(sums.shape[1]):
            sums[0, c] += partial[c]
    window_frames(history, sums[:new_hops], skip, window, frames, new_history)
    if starts.size > new_hops:
        new_partial[:] = sums[new_hops]


class RmsEnvelope:
    """Streaming RMS over ``window`` samples, one frame every ``hop`` samples.

    Squared samples are summed per hop (``hop_square_sums``: numpy's ``reduceat`` order); a frame
    is the root of the mean of the last ``window / hop`` hop sums. The first frame ends at sample
    ``window``; frame ``k`` ends (exclusive) at sample ``window + k * hop`` of the stream.
    """

    def __init__(self, channels: int, window: int, hop: int) -> None:
        if window % hop:
            raise ValueError(f'window {window} must be a multiple of hop {hop}')
        self.channels, self.window, self.hop = int(channels), int(window), int(hop)
        self._hops_per_window = self.window // self.hop
        # Shared by every reset partial sum, never written (writable all the same: envelope_step is
        # compiled for writable arrays, and a read-only one would be a second specialisation).
        self._zeros = np.zeros(self.channels)
        self._indices: dict[tuple[int, int], tuple[np.ndarray, int, bool]] = {}
        self.reset()
        # The kernels compiled (or loaded from numba's cache) here, not at the first block.
        empty = np.zeros((0, self.channels))
        envelope_step(empty, np.zeros(0, dtype=np.int64), 0, self._zeros, False, self._history, 0,
                      self.window, empty, self._history.copy(), self._zeros.copy())
        pairwise_square_sum(empty, 0, 0, self._zeros.copy())

    def reset(self) -> None:
        self._partial = self._zeros
        self._partial_count = 0
        # The last hops_per_window - 1 complete hop sums, oldest first.
        self._history = np.zeros((self._hops_per_window - 1, self.channels))
        self._hops_done = 0

    @property
    def samples_seen(self) -> int:
        return self._hops_done * self.hop + self._partial_count

    def process(self, chunk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Frames completed by ``chunk`` (``S x C``) as ``F x C`` and their end sample indices (``F``)."""
        samples = np.ascontiguousarray(chunk, dtype=np.float64)  # the layout the kernels are compiled for
        count = samples.shape[0]
        need = self.hop - self._partial_count
        if count < need:
            if count:
                part = np.empty(self.channels)
                pairwise_square_sum(samples, 0, count, part)  # = np.square(x).sum(axis=0), from +0
                self._partial = self._partial + (0.0 + part)
                self._partial_count += count
            return np.empty((0, self.channels)), np.empty(0, dtype=np.int64)
        indices, new_hops, remainder = self._hop_indices(need, count)
        first_hop = self._hops_done
        # Frames need a full window: skip those of the first hops_per_window - 1 hops.
        skip = min(max(self._hops_per_window - 1 - first_hop, 0), new_hops)
        frames = np.empty((new_hops - skip, self.channels))
        history = np.empty_like(self._history)
        partial = np.empty(self.channels)
        # (With no partial hop the partial sum is +0.0, and adding it to the non-negative sums
        # changes no bit: skipped.)
        envelope_step(samples, indices, new_hops, self._partial, self._partial_count > 0, self._history, skip,
                      self.window, frames, history, partial)
        self._partial = partial if remainder else self._zeros
        self._partial_count = count - (need + (new_hops - 1) * self.hop) if remainder else 0
        self._history = history
        self._hops_done += new_hops
        # (first_hop + 1 + j) * hop for skip <= j < new_hops, in one call.
        frame_ends = np.arange((first_hop + 1 + skip) * self.hop, (first_hop + 1 + new_hops) * self.hop,
                               self.hop, dtype=np.int64)
        return frames, frame_ends

    def _hop_indices(self, need: int, count: int) -> tuple[np.ndarray, int, bool]:
        """``reduceat`` indices of a chunk of ``count`` samples whose first hop needs ``need`` more,
        the hops it completes and whether samples remain; cached (blocks repeat one size)."""
        key = (need, count)
        cached = self._indices.get(key)
        if cached is None:
            ends = np.arange(need, count + 1, self.hop)
            starts = ends - self.hop
            starts[0] = 0
            remainder = bool(ends[-1] < count)
            cached = (np.append(starts, ends[-1]) if remainder else starts, int(ends.size), remainder)
            if len(self._indices) < 64:  # bounded: a source of ever new sizes recomputes
                self._indices[key] = cached
        return cached


@functools.lru_cache(maxsize=16)
def _band_pass_design(order: int, low_hz: float, high_hz: float, sample_rate_hz: float) -> np.ndarray:
    return butterworth_sos(order, (low_hz, high_hz), sample_rate_hz, 'bandpass')


def band_pass_sos(order: int, low_hz: float, high_hz: float, sample_rate_hz: float) -> np.ndarray:
    """The 20-500 Hz band-pass (Butterworth SOS), designed once per setting (a copy each call:
    the design costs ~1 ms, a third of building a decoder)."""
    return _band_pass_design(int(order), float(low_hz), float(high_hz), float(sample_rate_hz)).copy()


class EmgPreprocessor:
    """Band-pass then RMS envelope, streaming over ``S x C`` chunks of raw EMG (volts)."""

    def __init__(self, layout: GridLayout, settings: PreprocessingSettings) -> None:
        self.layout, self.settings = layout, settings
        sos = band_pass_sos(settings.filter_order, settings.band_low_hz, settings.band_high_hz,
                            settings.sample_rate_hz)
        self.band_pass = StreamingSosFilter(sos, layout.channels)
        self.envelope = RmsEnvelope(layout.channels, settings.rms_window, settings.rms_hop)

    def reset(self) -> None:
        self.band_pass.reset()
        self.envelope.reset()

    def process(self, chunk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Envelope frames (``F x C``, volts RMS) completed by ``chunk`` and their end samples."""
        return self.envelope.process(self.band_pass.process(chunk))

    def process_all(self, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One-shot preprocessing of a whole recording from a reset state."""
        self.reset()
        return self.process(samples)

