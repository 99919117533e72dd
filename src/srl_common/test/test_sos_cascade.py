"""srl_common.signal_filters.sos_cascade (the compiled multi-section cascade) is scipy's sosfilt bit
for bit: against the public ``scipy.signal.sosfilt`` (an independent implementation: scipy's own
Cython kernel behind its argument handling) on random blocks and on chained chunks with carried
state, odd sizes, 1-3 and 192 channels, 1-8 sections (pairs and a lone last one), read-only
inputs, NaN and infinities; and
``StreamingSosFilter.process`` against the filter as it stood before (scipy's ``_sosfilt`` called on
a channel-major copy), kept below as the reference."""

import numpy as np
import pytest
from scipy import signal

from srl_common.signal_filters import StreamingSosFilter, butterworth_sos, sos_cascade

try:
    from scipy.signal._sosfilt import _sosfilt
except ImportError:  # a scipy that moved it: the reference below uses the public function
    _sosfilt = None


class ReferenceSosFilter:
    """The multi-section path of ``StreamingSosFilter.process`` as it was (verbatim apart from names)."""

    def __init__(self, sos: np.ndarray, channels: int) -> None:
        self.sos = np.ascontiguousarray(sos, dtype=float)
        self._channel_state = np.zeros((channels, self.sos.shape[0], 2))

    def process(self, chunk: np.ndarray) -> np.ndarray:
        samples = np.asarray(chunk, dtype=float)
        if _sosfilt is None:
            out, state = signal.sosfilt(self.sos, samples, axis=0, zi=np.moveaxis(self._channel_state, 0, -1))
            self._channel_state = np.ascontiguousarray(np.moveaxis(state, -1, 0))
            return out
        channel_major = np.array(samples.T, order='C')
        _sosfilt(self.sos, channel_major, self._channel_state)
        return channel_major.T


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal shapes and bytes (NaN payloads and signed zeros included)."""
    return a.shape == b.shape and np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes()


def designs():
    return [butterworth_sos(4, (20.0, 500.0), 2048.0, 'bandpass'),    # the EMG band-pass: 4 sections
            butterworth_sos(2, (0.1, 1.0), 50.0, 'bandpass'),          # 2 sections, poles near z = 1
            butterworth_sos(8, 100.0, 1000.0, 'highpass'),
            butterworth_sos(3, 10.0, 512.0, 'lowpass'),                # an odd order: a first-order section
            butterworth_sos(3, (5.0, 50.0), 512.0, 'bandpass'),        # 3 sections: a pair, then one
            butterworth_sos(5, (5.0, 50.0), 512.0, 'bandstop')]        # 5 sections


@pytest.mark.parametrize('channels', [1, 2, 3, 192])
@pytest.mark.parametrize('count', [0, 1, 2, 7, 33, 128, 517])
def test_one_block_is_public_sosfilt(channels, count):
    rng = np.random.default_rng(channels * 1000 + count)
    for sos in [*designs(), butterworth_sos(2, 25.6, 512.0, 'lowpass')]:  # (and one section alone)
        samples = rng.standard_normal((count, channels)) * 10.0 ** rng.uniform(-6, 2)
        zi = rng.standard_normal((sos.shape[0], 2, channels)) * 1e-3
        if count:
            expected, expected_state = signal.sosfilt(sos, samples, axis=0, zi=zi)
        else:  # (sosfilt refuses an empty signal: no sample, no output, the state as it was)
            expected, expected_state = samples.copy(), zi.copy()
        out, scratch, state = np.empty_like(samples), np.empty_like(samples), zi.copy()
        sos_cascade(sos, samples, out, scratch, state)
        assert same_bits(out, expected) and same_bits(state, expected_state)
        # From read-only input (message data): the same floats.
        readonly = samples.copy()
        readonly.flags.writeable = False
        out, state = np.empty_like(samples), zi.copy()
        sos_cascade(sos, readonly, out, scratch, state)
        assert same_bits(out, expected) and same_bits(state, expected_state)


@pytest.mark.parametrize('channels', [1, 3, 192])
@pytest.mark.parametrize('seed', range(3))
def test_chained_chunks_are_one_shot_sosfilt(channels, seed):
    """Chunks of random (odd, 1-sample, empty) sizes chained through the carried state equal the
    one-shot public sosfilt of the whole signal, and the final state its final state."""
    rng = np.random.default_rng(seed)
    for sos in designs():
        sizes = [int(n) for n in rng.choice([0, 1, 2, 31, 32, 64, 65, 128, 129, 333], size=25)] + [5]
        whole = rng.standard_normal((sum(sizes), channels)) * 10.0 ** rng.uniform(-6, 1)
        expected, expected_state = signal.sosfilt(sos, whole, axis=0,
                                                  zi=np.zeros((sos.shape[0], 2, channels)))
        stream = StreamingSosFilter(sos, channels)
        pieces, start = [], 0
        for size in sizes:
            pieces.append(stream.process(whole[start:start + size]))
            start += size
        assert same_bits(np.concatenate(pieces), expected)
        assert same_bits(stream._state, expected_state)


def test_nan_and_infinity_propagate_as_in_sosfilt():
    """A NaN or an infinity enters the recursion and stays in its channel's state (never in
    another channel's), exactly as sosfilt propagates it; the chained chunks still match."""
    sos = designs()[0]
    rng = np.random.default_rng(7)
    whole = rng.standard_normal((300, 3))
    whole[40, 0] = np.nan
    whole[100, 1] = np.inf
    whole[101, 1] = -np.inf
    expected, _ = signal.sosfilt(sos, whole, axis=0, zi=np.zeros((sos.shape[0], 2, 3)))
    stream = StreamingSosFilter(sos, 3)
    got = np.concatenate([stream.process(whole[i:i + 37]) for i in range(0, 300, 37)])
    assert np.array_equal(got, expected, equal_nan=True)
    assert np.isnan(got[40:, 0]).all() and np.isfinite(got[:40, 0]).all()
    assert np.isnan(got[101:, 1]).all() and np.isfinite(got[:, 2]).all()
    assert np.isfinite(stream._state[:, :, 2]).all() and np.isnan(stream._state[:, :, 0]).all()


@pytest.mark.parametrize('channels', [1, 3, 40, 192])
def test_process_equals_the_filter_as_it_was(channels):
    """``StreamingSosFilter.process`` against the reference (scipy's kernel on a channel-major copy):
    the same floats, for C-, F-ordered and sliced chunks, across a reset; the reference's
    channel-major state is the new one transposed."""
    rng = np.random.default_rng(channels)
    sos = designs()[0]
    new, old = StreamingSosFilter(sos, channels), ReferenceSosFilter(sos, channels)
    for step in range(24):
        if step == 12:
            new.reset()
            old = ReferenceSosFilter(sos, channels)
        count = int(rng.choice([1, 32, 65, 128, 200, 517]))
        chunk = rng.standard_normal((count, channels)) * 10.0 ** rng.uniform(-6, 1)
        if step % 3 == 1:
            chunk = np.asfortranarray(chunk)
        elif step % 3 == 2:
            chunk = rng.standard_normal((count, 2 * channels))[:, ::2]
        got = new.process(chunk)
        assert got.flags.c_contiguous and not np.shares_memory(got, chunk)
        assert same_bits(got, old.process(chunk))
    assert same_bits(new._state, np.moveaxis(old._channel_state, 0, -1))
