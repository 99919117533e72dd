"""srl_common.signal_filters: ``process_channels_first`` is ``process`` transposed, bit for bit, on
every path (scipy's kernel called directly, the public sosfilt without it, the one-biquad lfilter
path), and ``channels_first_copy`` is numpy's one-piece transposing copy, for blocks of any size,
memory order and channel count, with the filter state the same afterwards."""

import numpy as np
import pytest

import srl_common.signal_filters as filters
from srl_common.signal_filters import StreamingSosFilter, butterworth_sos, channels_first_copy


@pytest.mark.parametrize('shape', [(1, 1), (64, 192), (65, 192), (128, 192), (300, 40), (1000, 7), (129, 31),
                                   (128, 32), (0, 50)])
def test_channels_first_copy_is_the_transposing_copy(shape):
    rng = np.random.default_rng(shape[0] * 1000 + shape[1])
    for samples in (rng.standard_normal(shape), np.asfortranarray(rng.standard_normal(shape)),
                    rng.standard_normal((2 * shape[0], shape[1]))[::2]):
        copy = channels_first_copy(samples)
        expected = np.array(samples.T, order='C')
        assert copy.flags.c_contiguous and copy.shape == expected.shape and copy.dtype == expected.dtype
        assert copy.tobytes() == expected.tobytes()
        assert not np.shares_memory(copy, samples)


@pytest.mark.parametrize('path', ['kernel', 'public', 'biquad'])
@pytest.mark.parametrize('channels', [3, 40, 192])
def test_process_channels_first_is_process_transposed(path, channels, monkeypatch):
    if path == 'public':
        monkeypatch.setattr(filters, '_sosfilt', None)
    rng = np.random.default_rng(channels)
    sos = (butterworth_sos(2, 25.6, 512.0, 'lowpass') if path == 'biquad'
           else butterworth_sos(4, (20.0, 500.0), 2048.0, 'bandpass'))
    plain, first = StreamingSosFilter(sos, channels), StreamingSosFilter(sos, channels)
    for step in range(20):
        if step == 10:
            plain.reset()
            first.reset()
        count = int(rng.choice([1, 32, 64, 65, 128, 200, 517]))
        chunk = rng.standard_normal((count, channels)) * 10.0 ** rng.uniform(-6, 1)
        if step % 3 == 1:
            chunk = np.asfortranarray(chunk)
        expected = np.ascontiguousarray(plain.process(chunk).T)
        got = first.process_channels_first(chunk)
        assert got.flags.c_contiguous and got.shape == (channels, count)
        assert got.tobytes() == expected.tobytes()
        got[:] = 0.0  # the caller's own array: writing it leaves the filter as it was
    assert first._channel_state.tobytes() == plain._channel_state.tobytes()
    assert first._state.tobytes() == plain._state.tobytes()
    with pytest.raises(ValueError, match='expected'):
        first.process_channels_first(np.zeros((4, channels + 1)))
