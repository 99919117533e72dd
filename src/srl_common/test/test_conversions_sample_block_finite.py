"""srl_common.conversions.sample_block_to_array(finite=False): every other check still refuses, and
the samples come back as they are (the caller checks finiteness in its own pass: emg_node)."""

from types import SimpleNamespace

import numpy as np
import pytest

from srl_common.conversions import InvalidMessage, sample_block_to_array


def block(samples, rate=100.0, channels=None):
    samples = np.atleast_2d(samples)
    return SimpleNamespace(sample_rate=rate, sample_count=samples.shape[0],
                           channel_count=samples.shape[1] if channels is None else channels,
                           data=samples.reshape(-1))


def test_finite_false_returns_non_finite_samples_and_the_default_refuses_them():
    samples = np.arange(12.0).reshape(4, 3)
    samples[2, 1], samples[0, 0], samples[3, 2] = np.nan, np.inf, -np.inf
    out = sample_block_to_array(block(samples), finite=False)
    assert out.shape == (4, 3) and out.tobytes() == samples.tobytes()
    with pytest.raises(InvalidMessage) as error:
        sample_block_to_array(block(samples))
    assert error.value.cause == 'non_finite'


@pytest.mark.parametrize(('msg', 'options', 'cause'), [
    (block(np.empty((0, 3))), {}, 'empty'),
    (block(np.ones((4, 3)), channels=5), {}, 'shape'),
    (block(np.ones((4, 3))), {'expected_channels': 2}, 'channel_count'),
    (block(np.ones((4, 3)), rate=0.0), {}, 'sample_rate'),
    (block(np.ones((4, 3)), rate=90.0), {'expected_rate': 100.0}, 'sample_rate'),
])
def test_finite_false_keeps_every_other_check(msg, options, cause):
    with pytest.raises(InvalidMessage) as error:
        sample_block_to_array(msg, finite=False, **options)
    assert error.value.cause == cause
