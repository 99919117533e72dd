"""Bad-channel detection: robust statistics over each channel's grid neighbours (no rclpy).

Seed 001, section 6.3 removes the channels "flat or orders of magnitude higher than the
surrounding channels" before the NMF. Here, for each channel c and its neighbours N(c) on
its grid (``GridLayout.neighbours``):

- amplitude: r_c = a_c / median(a_n, n in N(c)), with a the median RMS envelope over the
  session. Over all channels the log ratios have a median l0 and a robust SD
  s = 1.4826 MAD; c is an outlier when |log r_c - l0| > ``robust_z`` s and its ratio to the
  typical one, rel_c = exp(log r_c - l0), is beyond ``ratio_limit`` (or below its inverse):
  both, so that neither a very uniform grid nor a grid with many faults flags good channels.
  c is dead when rel_c <= ``dead_ratio`` (or a_c is 0) whatever the spread.
- line noise (needs the session's spectra): the share of c's ``band`` power (Welch PSD as
  ``scipy.signal.welch`` computes it, ``ChannelSpectra``) within +-2 Hz of the mains
  frequency and its harmonics in the band, for 50 Hz and for 60 Hz, the larger kept. c hums
  when that share is above ``line_fraction`` and twice its neighbours' median share (hum on
  one electrode, not on the whole grid: that is a reference or ground problem, reported per
  grid).
- spectrum (needs spectra): the median frequency of c's band power with the line bins left
  out, against its neighbours' median. A loud channel whose spectrum matches its neighbours'
  is a gain fault (the same muscle signal, scaled); one whose median frequency differs by
  more than ``spectrum_ratio`` times carries noise, not muscle signal.

One cause per flagged channel, the first that applies: ``dead``, ``line_noise``, ``noise``
(loud, other spectrum), ``gain`` (loud, same spectrum), ``weak`` (quiet), ``amplitude``
(loud, no spectra to tell gain from noise).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.fft import rfft
from scipy.signal import get_window

from emg_node.core.layout import GridLayout

#: Mains frequencies checked (Europe, Americas).
MAINS_HZ = (50.0, 60.0)
#: Half-width of a line band: the Hann window's main lobe at 1 Hz resolution spans +-2 bins.
LINE_HALF_WIDTH_HZ = 2.0
#: 1.4826 MAD is the SD of normally distributed data.
MAD_TO_SD = 1.4826
#: Below this an amplitude (volts RMS) is no signal at all.
ZERO_VOLTS = 1e-12


@dataclass(frozen=True)
class ChannelLimits:
    """The limits above (defaults: emg_node's parameters)."""

    ratio_limit: float = 2.0
    robust_z: float = 3.5  # the modified z-score limit of Iglewicz and Hoaglin (1993)
    dead_ratio: float = 0.1
    line_fraction: float = 0.3
    spectrum_ratio: float = 1.3


@dataclass(frozen=True)
class ChannelFault:
    """One flagged channel: its cause, amplitude relative to its neighbours, and why, in words."""

    channel: int
    cause: str
    ratio: float
    detail: str

    def as_dict(self, layout: GridLayout) -> dict[str, Any]:
        row, col = (int(v) for v in layout.positions[self.channel])
        return {'channel': int(self.channel), 'grid': int(layout.grid_of_channel[self.channel]),
                'row': row, 'col': col, 'cause': self.cause, 'ratio': round(float(self.ratio), 4),
                'detail': self.detail}


@dataclass
class ChannelAssessment:
    """The flagged channels (ascending), a mask of them, and grid-wide warnings."""

    faults: list[ChannelFault]
    bad: np.ndarray
    grid_warnings: list[str] = field(default_factory=list)


class ChannelSpectra:
    """Welch PSD of every channel over a whole stream, accumulated segment by segment.

    The segments, window and scaling of ``scipy.signal.welch`` over the concatenated stream
    (``segment_s`` Hann segments, half overlap, each segment's mean removed, one-sided
    density, V^2/Hz), each segment's periodogram added as it completes, so the mean over all
    segments equals one ``welch`` call over the whole stream while one segment is kept. The
    periodograms are ``scipy.fft`` FFTs: ``welch`` itself takes ~150 ms per 8 s of 192
    channels here, too long inside a block callback; one segment (every 0.5 s of data) costs
    a few ms (bench/emg_bench.py).
    """

    def __init__(self, channels: int, sample_rate_hz: float, segment_s: float = 1.0) -> None:
        self.channels, self.sample_rate_hz = int(channels), float(sample_rate_hz)
        self.nperseg = max(16, round(segment_s * sample_rate_hz))
        self.step = self.nperseg // 2
        self.window = get_window('hann', self.nperseg)
        scale = np.full(self.nperseg // 2 + 1, 2.0 / (self.sample_rate_hz * np.sum(self.window ** 2)))
        scale[0] /= 2.0
        if self.nperseg % 2 == 0:
            scale[-1] /= 2.0   # DC and Nyquist are not doubled in a one-sided density
        self._scale = scale[:, None]
        self._pending: list[np.ndarray] = []
        self._pending_count = 0
        self._sum = np.zeros((self.nperseg // 2 + 1, self.channels))
        self.frequencies = np.fft.rfftfreq(self.nperseg, 1.0 / self.sample_rate_hz)
        self.segments = 0

    def add(self, block: np.ndarray) -> None:
        """Raw samples (``S x C``, volts)."""
        self._pending.append(np.asarray(block, dtype=float))
        self._pending_count += block.shape[0]
        if self._pending_count >= self.nperseg:
            data = np.vstack(self._pending)
            start = 0
            while start + self.nperseg <= data.shape[0]:
                segment = data[start:start + self.nperseg]
                spectrum = rfft((segment - segment.mean(axis=0)) * self.window[:, None], axis=0)
                self._sum += self._scale * (spectrum.real ** 2 + spectrum.imag ** 2)
                self.segments += 1
                start += self.step
            rest = data[start:]
            self._pending, self._pending_count = [rest], rest.shape[0]

    def psd(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Frequencies (F,) Hz and the mean PSD (F x C, V^2/Hz); None before one segment."""
        if self.segments == 0:
            return None
        return self.frequencies, self._sum / self.segments


def neighbour_median(values: np.ndarray, layout: GridLayout) -> np.ndarray:
    """Median of each channel's neighbours' values (NaN where a channel has none)."""
    padded = np.append(np.asarray(values, dtype=float), np.nan)   # index -1: no neighbour
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)  # a channel without neighbours
        return np.nanmedian(padded[layout.neighbours], axis=1)


def line_bins(frequencies: np.ndarray, band: tuple[float, float], mains_hz: float) -> np.ndarray:
    """Bins within ``LINE_HALF_WIDTH_HZ`` of the mains frequency and its harmonics in the band."""
    harmonics = np.arange(1, int(band[1] // mains_hz) + 1) * mains_hz
    harmonics = harmonics[harmonics >= band[0]]
    if harmonics.size == 0:
        return np.zeros(frequencies.shape, bool)
    return np.abs(frequencies[:, None] - harmonics[None, :]).min(axis=1) <= LINE_HALF_WIDTH_HZ


def line_noise_fraction(frequencies: np.ndarray, psd: np.ndarray,
                        band: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Per channel: the larger share of band power at 50 Hz or 60 Hz lines, and that frequency."""
    in_band = (frequencies >= band[0]) & (frequencies <= band[1])
    total = psd[in_band].sum(axis=0)
    shares = []
    for mains in MAINS_HZ:
        lines = line_bins(frequencies, band, mains) & in_band
        with np.errstate(invalid='ignore', divide='ignore'):
            shares.append(np.where(total > 0, psd[lines].sum(axis=0) / total, 0.0))
    shares = np.array(shares)
    best = np.argmax(shares, axis=0)
    return shares[best, np.arange(psd.shape[1])], np.asarray(MAINS_HZ)[best]


def median_frequency(frequencies: np.ndarray, psd: np.ndarray, band: tuple[float, float]) -> np.ndarray:
    """Per channel: the frequency halving its band power, line bins left out (NaN without power)."""
    keep = (frequencies >= band[0]) & (frequencies <= band[1])
    for mains in MAINS_HZ:
        keep &= ~line_bins(frequencies, band, mains)
    cumulative = np.cumsum(psd[keep], axis=0)
    total = cumulative[-1]
    index = np.argmax(cumulative >= 0.5 * total, axis=0)
    return np.where(total > 0, frequencies[keep][index], np.nan)


def assess_channels(amplitude: np.ndarray, layout: GridLayout, limits: ChannelLimits | None = None,
                    spectra: tuple[np.ndarray, np.ndarray] | None = None,
                    band: tuple[float, float] = (20.0, 500.0)) -> ChannelAssessment:
    """Flag the bad channels of a session (module docstring).

    ``amplitude`` (C,): a robust RMS amplitude per channel, volts (the median envelope);
    ``spectra``: ``ChannelSpectra.psd()`` of the same session, or None (amplitude only).
    """
    limits = limits or ChannelLimits()
    amplitude = np.asarray(amplitude, dtype=float)
    if amplitude.shape != (layout.channels,):
        raise ValueError(f'{amplitude.size} channel amplitudes for {layout.describe()}')
    with np.errstate(divide='ignore', invalid='ignore'):
        ratio = amplitude / neighbour_median(amplitude, layout)
        log_ratio = np.log(ratio)
    judged = np.isfinite(log_ratio)
    centre = float(np.median(log_ratio[judged])) if judged.any() else 0.0
    spread = MAD_TO_SD * float(np.median(np.abs(log_ratio[judged] - centre))) if judged.any() else 0.0
    deviation = np.where(judged, log_ratio - centre, 0.0)
    relative = np.exp(deviation)
    outlier = judged & (np.abs(deviation) > limits.robust_z * spread) & (
        np.abs(deviation) > np.log(limits.ratio_limit))
    dead = (amplitude <= ZERO_VOLTS) | (judged & (relative <= limits.dead_ratio))

    humming = np.zeros(layout.channels, bool)
    mismatch = np.zeros(layout.channels, bool)
    warnings_out: list[str] = []
    if spectra is not None:
        frequencies, psd = spectra
        share, mains = line_noise_fraction(frequencies, psd, band)
        around = neighbour_median(share, layout)
        humming = (share > limits.line_fraction) & ~(share <= 2.0 * around)
        for grid in range(layout.grid_count):
            on_grid = layout.grid_of_channel == grid
            typical = float(np.median(share[on_grid]))
            if typical > limits.line_fraction:
                warnings_out.append(
                    f'grid {grid} ({layout.grids[grid].name or "unnamed"}): {typical:.0%} of the '
                    f'{band[0]:g}-{band[1]:g} Hz power of most channels is {np.median(mains[on_grid]):g} Hz '
                    'line noise: check the reference and ground electrodes and the cables')
        centre_frequency = median_frequency(frequencies, psd, band)
        around_frequency = neighbour_median(centre_frequency, layout)
        with np.errstate(divide='ignore', invalid='ignore'):
            mismatch = np.abs(np.log(centre_frequency / around_frequency)) > np.log(limits.spectrum_ratio)

    faults = []
    for channel in np.flatnonzero(dead | humming | outlier):
        rel = float(relative[channel]) if judged[channel] else float('nan')
        if dead[channel]:
            cause, detail = 'dead', (f'{rel:.3g}x its neighbours\' amplitude: no signal (a dead electrode '
                                     'or no skin contact)')
        elif humming[channel]:
            cause, detail = 'line_noise', (
                f'{share[channel]:.0%} of its {band[0]:g}-{band[1]:g} Hz power is {mains[channel]:g} Hz '
                f'line noise (neighbours {around[channel]:.0%}): poor contact or a broken lead')
        elif deviation[channel] > 0 and spectra is not None:
            words = (f'median frequency {centre_frequency[channel]:.0f} Hz, neighbours '
                     f'{around_frequency[channel]:.0f} Hz')
            if mismatch[channel]:
                cause, detail = 'noise', (f'{rel:.3g}x its neighbours\' amplitude with a spectrum unlike '
                                          f'theirs ({words}): noise, not muscle signal')
            else:
                cause, detail = 'gain', (f'{rel:.3g}x its neighbours\' amplitude with the same spectrum '
                                         f'({words}): a gain fault')
        elif deviation[channel] > 0:
            cause, detail = 'amplitude', f'{rel:.3g}x its neighbours\' amplitude'
        else:
            cause, detail = 'weak', f'{rel:.3g}x its neighbours\' amplitude: weak contact'
        faults.append(ChannelFault(int(channel), cause, rel, detail))
    bad = np.zeros(layout.channels, bool)
    bad[[f.channel for f in faults]] = True
    return ChannelAssessment(faults, bad, warnings_out)


def channel_problems(quality: dict[str, Any], layout: GridLayout) -> list[tuple[str, str]]:
    """(cause, message) per fault cause of a calibration's ``quality``, and per grid warning.

    Causes are ``bad_channel_<cause>`` and ``grid_line_noise``; each message lists its
    channels with where they are and why.
    """
    grouped: dict[str, list[str]] = {}
    for fault in quality.get('bad_channels', []):
        where = layout.channel_label(int(fault['channel']))
        grouped.setdefault(fault['cause'], []).append(f'{where}: {fault["detail"]}')
    out = [(f'bad_channel_{cause}', f'excluded {len(items)} {cause.replace("_", " ")} channel(s): '
            + '; '.join(items)) for cause, items in grouped.items()]
    if quality.get('grid_warnings'):
        out.append(('grid_line_noise', '; '.join(quality['grid_warnings'])))
    return out
