"""srl_common.signal_filters: chunked filtering equals one-shot filtering."""

import numpy as np
import pytest
from scipy import signal

from srl_common.signal_filters import StreamingSosFilter, butterworth_sos


@pytest.mark.parametrize('chunk', [1, 7, 32, 1000])
@pytest.mark.parametrize(('order', 'cutoff', 'btype'), [
    (4, (20.0, 500.0), 'bandpass'),   # four sections: sosfilt
    (2, 25.6, 'lowpass'),             # one section: the lfilter path
])
def test_chunked_equals_one_shot(chunk, order, cutoff, btype):
    rng = np.random.default_rng(0)
    x = rng.standard_normal((2048, 5))
    sos = butterworth_sos(order, cutoff, 2048.0, btype)
    stream = StreamingSosFilter(sos, 5)
    out = np.vstack([stream.process(x[i:i + chunk]) for i in range(0, len(x), chunk)])
    np.testing.assert_allclose(out, signal.sosfilt(sos, x, axis=0), rtol=1e-12, atol=1e-12)


def test_lowpass_passes_breathing_and_attenuates_100_hz():
    sos = butterworth_sos(2, 25.6, 512.0, 'lowpass')
    _, response = signal.sosfreqz(sos, worN=[0.3, 1.0, 100.0], fs=512.0)
    gain = np.abs(response)
    assert gain[0] > 0.999 and gain[1] > 0.999 and gain[2] < 0.1


@pytest.mark.parametrize(('cutoff', 'btype', 'words'), [
    (300.0, 'lowpass', 'must lie in'),
    ((100.0, 50.0), 'bandpass', 'increasing'),
    (20.0, 'bandpass', 'needs 2 cutoff'),
    (20.0, 'notch', 'is not one of'),
])
def test_bad_designs_are_refused(cutoff, btype, words):
    with pytest.raises(ValueError, match=words):
        butterworth_sos(2, cutoff, 512.0, btype)


def test_wrong_channel_count_and_reset():
    stream = StreamingSosFilter(butterworth_sos(2, 10.0, 100.0, 'lowpass'), 2)
    with pytest.raises(ValueError, match=r'expected \(samples, 2\)'):
        stream.process(np.zeros((4, 3)))
    first = stream.process(np.ones((10, 2)))
    stream.reset()
    np.testing.assert_array_equal(stream.process(np.ones((10, 2))), first)


@pytest.mark.parametrize('fallback', [False, True])
@pytest.mark.parametrize('channels', [1, 3])
@pytest.mark.parametrize('chunk', [1, 5, 32, 517])
def test_single_biquad_is_exactly_scipy_lfilter(monkeypatch, fallback, channels, chunk):
    # The one-section path calls lfilter's C routine directly (or lfilter itself, without it):
    # bit for bit the chunked scipy.signal.lfilter with carried state.
    import srl_common.signal_filters as filters

    if fallback:
        monkeypatch.setattr(filters, '_linear_filter', None)
    rng = np.random.default_rng(chunk + channels)
    x = rng.standard_normal((1500, channels)) * rng.uniform(0.01, 100.0) + rng.uniform(-50.0, 50.0)
    for order, cutoff, btype, fs in [(2, 25.6, 'lowpass', 512.0), (2, 8.0, 'lowpass', 512.0),
                                     (1, 30.0, 'highpass', 2048.0)]:
        sos = butterworth_sos(order, cutoff, fs, btype)
        stream = StreamingSosFilter(sos, channels)
        zi = np.zeros((2, channels))
        for i in range(0, len(x), chunk):
            expected, zi = signal.lfilter(sos[0, :3], sos[0, 3:], x[i:i + chunk], axis=0, zi=zi)
            assert np.array_equal(stream.process(x[i:i + chunk]), expected)
@pytest.mark.parametrize('seed', range(4))
def test_multi_section_path_equals_public_sosfilt_bit_for_bit(seed):
    """The compiled cascade against ``sosfilt(axis=0, zi=...)`` chunk by chunk: the same floats,
    outputs and state, for any chunking, orders 2-8, Fortran-ordered and sliced inputs, across a
    reset."""
    rng = np.random.default_rng(seed)
    channels = int(rng.integers(1, 40))
    order = int(rng.integers(2, 9))
    sos = butterworth_sos(order, (20.0, 500.0), 2048.0, 'bandpass')
    stream = StreamingSosFilter(sos, channels)
    reference = np.zeros((sos.shape[0], 2, channels))
    for step in range(30):
        if step == 15:
            stream.reset()
            reference = np.zeros_like(reference)
        count = int(rng.integers(1, 300))
        chunk = rng.standard_normal((count, channels)) * 10.0 ** rng.uniform(-6, 1)
        if step % 3 == 1:
            chunk = np.asfortranarray(chunk)
        elif step % 3 == 2:
            chunk = rng.standard_normal((2 * count, channels))[::2]
        expected, reference = signal.sosfilt(sos, chunk, axis=0, zi=reference)
        out = stream.process(chunk)
        assert out.shape == expected.shape and out.flags.c_contiguous
        assert out.tobytes() == np.ascontiguousarray(expected).tobytes()
    assert stream._state.tobytes() == np.ascontiguousarray(reference).tobytes()


def test_sections_without_unit_a0_are_refused():
    sos = butterworth_sos(4, (20.0, 500.0), 2048.0, 'bandpass')
    sos[1, 3] = 2.0
    with pytest.raises(ValueError, match='a0 = 1'):
        StreamingSosFilter(sos, 3)
