"""Streaming IIR filters with carried state (no rclpy).

Sensor data arrive in chunks; filtering each chunk independently would restart the filter
at every chunk boundary. ``StreamingSosFilter`` keeps the second-order-sections state
between calls, so filtering a signal chunk by chunk gives exactly the one-shot
``scipy.signal.sosfilt`` result. Vectorised over channels.

Each section is a direct-form-II-transposed biquad (a0 = 1), per sample x and state z0, z1:

    y = b0 x + z0;   z0 <- (b1 x - a1 y) + z1;   z1 <- b2 x - a2 y

A cascade of several sections runs in ``sos_cascade`` (a compiled kernel: each operation the one
scipy's ``sosfilt`` does, in its order, so the same floats), one biquad in lfilter's C routine.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import signal

from srl_common.compiled import kernel

try:
    # lfilter's own C routine: scipy.signal.lfilter (1.15+) spends ~3x the filtering itself in
    # array-API bookkeeping on a 32-sample chunk; with a denominator of more than one
    # coefficient lfilter calls exactly this, so the output is the same bit for bit.
    from scipy.signal._sigtools import _linear_filter
except ImportError:  # a scipy without it: the public function (same result, slower)
    _linear_filter = None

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


@kernel
def _biquad(section: np.ndarray, samples: np.ndarray, out: np.ndarray, z0: np.ndarray,
            z1: np.ndarray) -> None:
    """One DF-II-T section (a row ``b0 b1 b2 1 a1 a2``) over an ``S x C`` block into ``out`` (not
    ``samples``: numba's vectorised loop runs only where they do not overlap): scipy's ``_sosfilt``
    recursion written as it is, sample by sample, the independent channels innermost."""
    b0, b1, b2, a1, a2 = section[0], section[1], section[2], section[4], section[5]
    count, channels = samples.shape
    for n in range(count):
        for c in range(channels):
            x = samples[n, c]
            y = b0 * x + z0[c]
            z0[c] = b1 * x - a1 * y + z1[c]
            z1[c] = b2 * x - a2 * y
            out[n, c] = y


@kernel
def _biquad_pair(first: np.ndarray, second: np.ndarray, samples: np.ndarray, out: np.ndarray, u0: np.ndarray,
                 u1: np.ndarray, v0: np.ndarray, v1: np.ndarray) -> None:
    """Two sections in one pass (state ``u`` then ``v``): ``_biquad`` twice, the first's output fed
    to the second sample by sample, as sosfilt does; half the passes over the block."""
    b0, b1, b2, a1, a2 = first[0], first[1], first[2], first[4], first[5]
    d0, d1, d2, e1, e2 = second[0], second[1], second[2], second[4], second[5]
    count, channels = samples.shape
    for n in range(count):
        for c in range(channels):
            x = samples[n, c]
            y = b0 * x + u0[c]
            u0[c] = b1 * x - a1 * y + u1[c]
            u1[c] = b2 * x - a2 * y
            w = d0 * y + v0[c]
            v0[c] = d1 * y - e1 * w + v1[c]
            v1[c] = d2 * y - e2 * w
            out[n, c] = w


@kernel
def sos_cascade(sos: np.ndarray, samples: np.ndarray, out: np.ndarray, scratch: np.ndarray,
                state: np.ndarray) -> None:
    """``out`` (``S x C``) = the ``sos`` cascade (``K x 6``, a0 = 1, K >= 1) of ``samples``
    (``S x C``), from and updating ``state`` (``K x 2 x C``: z0, z1 per section and channel);
    ``scratch`` (``S x C``, distinct from both) holds the passes between.

    Two sections per pass over the block, the passes alternating between ``out`` and ``scratch``
    so that the last lands in ``out``. Section k at sample n depends only on its own state and on
    section k - 1 at sample n, so running the sections pass by pass over the whole block instead
    of sosfilt's per-sample loop over sections changes no float."""
    sections = sos.shape[0]
    passes = (sections + 1) // 2
    target, other = (out, scratch) if passes % 2 == 1 else (scratch, out)
    source = samples
    for k in range(0, sections, 2):
        if k + 1 < sections:
            _biquad_pair(sos[k], sos[k + 1], source, target, state[k, 0], state[k, 1], state[k + 1, 0],
                         state[k + 1, 1])
        else:
            _biquad(sos[k], source, target, state[k, 0], state[k, 1])
        source = target
        target, other = other, target


class StreamingSosFilter:
    """An SOS filter over ``channels`` channels whose state carries across chunks.

    ``process`` takes an ``S x C`` chunk (samples by channels) and returns the filtered
    ``S x C`` chunk (C-ordered, the caller's own). The initial state is zero (as ``sosfilt``
    without ``zi``), so the concatenation of chunk outputs equals ``sosfilt(sos, whole_signal,
    axis=0)``, bit for bit.
    """

    def __init__(self, sos: np.ndarray, channels: int) -> None:
        self.sos = np.ascontiguousarray(sos, dtype=float)
        if self.sos.ndim != 2 or self.sos.shape[1] != 6 or not (self.sos[:, 3] == 1.0).all():
            raise ValueError(f'sos of shape {self.sos.shape} is not second-order sections with a0 = 1')
        self.channels = int(channels)
        # z0, z1 per section and channel (section 0's is lfilter's zi of a single biquad).
        self._state = np.zeros((self.sos.shape[0], 2, self.channels))
        self._b, self._a = self.sos[0, :3].copy(), self.sos[0, 3:].copy()
        self._scratch = np.empty((0, self.channels))  # sos_cascade's between-passes block, reused
        if self.sos.shape[0] > 1:
            # Compiled (or loaded from numba's cache) here, where a node is configured, not in its
            # first callback: one specialisation per input kind (writable, read-only message data).
            empty = np.zeros((0, self.channels))
            sos_cascade(self.sos, empty, np.empty_like(empty), self._scratch, self._state)
            empty.flags.writeable = False
            sos_cascade(self.sos, empty, np.empty_like(empty), self._scratch, self._state)

    def reset(self) -> None:
        self._state[:] = 0.0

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
        # C order: the one array layout the kernel is compiled for (no copy of a C-ordered block).
        samples = np.ascontiguousarray(samples)
        out = np.empty(samples.shape)
        if self._scratch.shape != samples.shape:  # blocks mostly repeat one size
            self._scratch = np.empty(samples.shape)
        sos_cascade(self.sos, samples, out, self._scratch, self._state)
        return out
