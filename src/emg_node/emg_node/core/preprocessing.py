"""Streaming HD-EMG preprocessing (seed 001, section 6.3; no rclpy).

Raw samples of the layout's electrodes (``emg_node.core.layout.GridLayout``, re-exported
here) arrive in ``S x C`` chunks. Each chunk is band-passed (4th-order Butterworth,
20-500 Hz, state carried across chunks) and turned into an RMS envelope over a
``window``-sample window, one envelope frame every ``hop`` samples. Frames are aligned to
the absolute sample count, so any chunking gives the same frames. Every step is vectorised
over channels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from emg_node.core.layout import GridLayout
from srl_common.signal_filters import StreamingSosFilter, butterworth_sos

__all__ = ['EmgPreprocessor', 'GridLayout', 'PreprocessingSettings', 'RmsEnvelope']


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


class RmsEnvelope:
    """Streaming RMS over ``window`` samples, one frame every ``hop`` samples.

    Squared samples are summed per hop (``np.add.reduceat``); a frame is the root of the mean
    of the last ``window / hop`` hop sums. The first frame ends at sample ``window``; frame
    ``k`` ends (exclusive) at sample ``window + k * hop`` of the stream.
    """

    def __init__(self, channels: int, window: int, hop: int) -> None:
        if window % hop:
            raise ValueError(f'window {window} must be a multiple of hop {hop}')
        self.channels, self.window, self.hop = int(channels), int(window), int(hop)
        self._hops_per_window = self.window // self.hop
        self.reset()

    def reset(self) -> None:
        self._partial = np.zeros(self.channels)
        self._partial_count = 0
        # The last hops_per_window - 1 complete hop sums, oldest first.
        self._history = np.zeros((self._hops_per_window - 1, self.channels))
        self._hops_done = 0

    @property
    def samples_seen(self) -> int:
        return self._hops_done * self.hop + self._partial_count

    def process(self, chunk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Frames completed by ``chunk`` (``F x C``) and their end sample indices (``F``)."""
        squared = np.square(chunk)
        count = squared.shape[0]
        need = self.hop - self._partial_count
        if count < need:
            self._partial += squared.sum(axis=0)
            self._partial_count += count
            return np.empty((0, self.channels)), np.empty(0, dtype=np.int64)
        ends = np.arange(need, count + 1, self.hop)
        starts = ends - self.hop
        starts[0] = 0
        remainder = ends[-1] < count
        sums = np.add.reduceat(squared, np.append(starts, ends[-1]) if remainder else starts, axis=0)
        new_hops = ends.size
        hop_sums = sums[:new_hops]
        hop_sums[0] += self._partial
        if remainder:
            self._partial = sums[-1].copy()
            self._partial_count = count - ends[-1]
        else:
            self._partial = np.zeros(self.channels)
            self._partial_count = 0
        extended = np.concatenate([self._history, hop_sums])
        # Window sums, added slice by slice in the same order for any chunking (exact repeats).
        windows = extended[:new_hops].copy()
        for offset in range(1, self._hops_per_window):
            windows += extended[offset:offset + new_hops]
        first_hop = self._hops_done
        self._hops_done += new_hops
        self._history = extended[extended.shape[0] - (self._hops_per_window - 1):]
        # Frames need a full window: skip those of the first hops_per_window - 1 hops.
        skip = min(max(self._hops_per_window - 1 - first_hop, 0), new_hops)
        frame_ends = (first_hop + 1 + np.arange(skip, new_hops)) * self.hop
        return np.sqrt(windows[skip:] / self.window), frame_ends


class EmgPreprocessor:
    """Band-pass then RMS envelope, streaming over ``S x C`` chunks of raw EMG (volts)."""

    def __init__(self, layout: GridLayout, settings: PreprocessingSettings) -> None:
        self.layout, self.settings = layout, settings
        sos = butterworth_sos(settings.filter_order, (settings.band_low_hz, settings.band_high_hz),
                              settings.sample_rate_hz, 'bandpass')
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

