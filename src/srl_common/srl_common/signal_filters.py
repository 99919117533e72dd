"""Streaming IIR filters with carried state (no rclpy).

Sensor data arrive in chunks; filtering each chunk independently would restart the filter
at every chunk boundary. ``StreamingSosFilter`` keeps the second-order-sections state
between calls, so filtering a signal chunk by chunk gives exactly the one-shot
``scipy.signal.sosfilt`` result. Vectorised over channels (one ``sosfilt`` call per chunk).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import signal

try:
    # lfilter's own C routine: scipy.signal.lfilter (1.15+) spends ~3x the filtering itself in
    # array-API bookkeeping on a 32-sample chunk; with a denominator of more than one
    # coefficient lfilter calls exactly this, so the output is the same bit for bit.
    from scipy.signal._sigtools import _linear_filter
except ImportError:  # a scipy without it: the public function (same result, slower)
    _linear_filter = None
try:  # scipy's C kernel behind sosfilt: in place on (signals, samples) with (signals, sections, 2) state
    from scipy.signal._sosfilt import _sosfilt
except ImportError:  # a scipy that moved it: the public sosfilt (the same recursion, slower per call)
    _sosfilt = None

FILTER_TYPES = ('lowpass', 'highpass', 'bandpass', 'bandstop')


def butterworth_sos(order: int, cutoff_hz: float | Sequence[float], sample_rate_hz: float,
                    btype: str) -> np.ndarray:
    """Digital Butterworth filter as second-order sections.

    ``cutoff_hz`` is one frequency for low/high-pass and ``(low, high)`` for band filters;
    every cutoff must lie strictly between 0 and the Nyquist frequency.
    """
    if btype not in FILTER_TYPES:
        raise ValueError(f'filter type {btype!r} is not one of {FILTER_TYPES}')
    cutoffs = np.atleast_1d(np.asarray(cutoff_hz, dtype=float))
    expected = 2 if btype in ('bandpass', 'bandstop') else 1
    if cutoffs.size != expected:
        raise ValueError(f'a {btype} filter needs {expected} cutoff frequencies, got {cutoffs.tolist()}')
    nyquist = sample_rate_hz / 2.0
    if not ((cutoffs > 0).all() and (cutoffs < nyquist).all()):
        raise ValueError(f'cutoffs {cutoffs.tolist()} Hz must lie in (0, {nyquist}) Hz '
                         f'for a sample rate of {sample_rate_hz} Hz')
    if expected == 2 and not cutoffs[0] < cutoffs[1]:
        raise ValueError(f'band edges {cutoffs.tolist()} Hz must be increasing')
    wn = cutoffs if expected == 2 else float(cutoffs[0])
    return signal.butter(order, wn, btype=btype, fs=sample_rate_hz, output='sos')


class StreamingSosFilter:
    """An SOS filter over ``channels`` channels whose state carries across chunks.

    ``process`` takes an ``S x C`` chunk (samples by channels) and returns the filtered
    ``S x C`` chunk. The initial state is zero (as ``sosfilt`` without ``zi``), so the
    concatenation of chunk outputs equals ``sosfilt(sos, whole_signal, axis=0)``.
    """

    def __init__(self, sos: np.ndarray, channels: int) -> None:
        self.sos = np.ascontiguousarray(sos, dtype=float)
        if self.sos.ndim != 2 or self.sos.shape[1] != 6 or not (self.sos[:, 3] == 1.0).all():
            raise ValueError(f'sos of shape {self.sos.shape} is not second-order sections with a0 = 1')
        self.channels = int(channels)
        self._state = np.zeros((self.sos.shape[0], 2, self.channels))
        self._b, self._a = self.sos[0, :3].copy(), self.sos[0, 3:].copy()
        # The multi-section state channel-major, as scipy's kernel keeps it (sosfilt's own layout).
        self._channel_state = np.zeros((self.channels, self.sos.shape[0], 2))

    def reset(self) -> None:
        self._state[:] = 0.0
        self._channel_state[:] = 0.0

    def process(self, chunk: np.ndarray) -> np.ndarray:
        samples = np.asarray(chunk, dtype=float)
        if samples.ndim != 2 or samples.shape[1] != self.channels:
            raise ValueError(f'chunk of shape {samples.shape}, expected (samples, {self.channels})')
        if self.sos.shape[0] == 1:
            # One biquad (e.g. the 2nd-order belt filter): lfilter has ~5x less per-call
            # overhead than sosfilt and keeps the same direct-form-II-transposed state.
            if _linear_filter is None:
                out, self._state[0] = signal.lfilter(self._b, self._a, samples, axis=0, zi=self._state[0])
            else:
                out, self._state[0] = _linear_filter(self._b, self._a, samples, 0, self._state[0])
            return out
        if _sosfilt is None:
            out, state = signal.sosfilt(self.sos, samples, axis=0, zi=np.moveaxis(self._channel_state, 0, -1))
            self._channel_state = np.ascontiguousarray(np.moveaxis(state, -1, 0))
            return out
        # What sosfilt(axis=0) does after its checks (done once above): a channel-major copy that
        # the kernel filters in place along its contiguous rows, the state updated in place. The
        # same recursion, so the same floats, without ~60 us of per-call array-API overhead.
        channel_major = np.array(samples.T, order='C')
        _sosfilt(self.sos, channel_major, self._channel_state)
        return channel_major.T

    def process_channels_first(self, chunk: np.ndarray) -> np.ndarray:
        """``process`` for an ``S x C`` chunk, returned channels first: a ``C x S`` C-ordered array
        of the caller's own (the same floats, transposed). With scipy's kernel that is the layout
        it filters in: no transposing back, and row-wise work on the result runs on contiguous rows."""
        if self.sos.shape[0] == 1 or _sosfilt is None:
            return np.ascontiguousarray(self.process(chunk).T)
        samples = np.asarray(chunk, dtype=float)
        if samples.ndim != 2 or samples.shape[1] != self.channels:
            raise ValueError(f'chunk of shape {samples.shape}, expected (samples, {self.channels})')
        channel_major = channels_first_copy(samples)  # as in process: the kernel's own recursion
        _sosfilt(self.sos, channel_major, self._channel_state)
        return channel_major


#: Samples per piece of ``channels_first_copy`` (its measured best on 64-192 channels).
TRANSPOSE_PIECE = 64


def channels_first_copy(samples: np.ndarray) -> np.ndarray:
    """``np.array(samples.T, order='C')`` of an ``S x C`` array, the same values, in pieces of 64
    samples when there are more and at least 32 channels: numpy's one-piece transposing copy of a
    128 x 192 block strides through the whole block for every channel (~32 us, from L2), pieces
    stay in L1 (~16 us); with a few channels the one piece is faster."""
    count, channels = samples.shape
    if count <= TRANSPOSE_PIECE or channels < 32:
        return np.array(samples.T, order='C')
    out = np.empty((channels, count), dtype=samples.dtype)
    for start in range(0, count, TRANSPOSE_PIECE):
        out[:, start:start + TRANSPOSE_PIECE] = samples[start:start + TRANSPOSE_PIECE].T
    return out
