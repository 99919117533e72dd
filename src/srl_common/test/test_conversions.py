"""srl_common.conversions on rclpy messages and on rosbags dataclasses alike."""

from array import array

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from srl_common.bag_types import srl_typestore
from srl_common.conversions import (
    MODE_POSITION,
    MODE_VELOCITY,
    InvalidMessage,
    JointNameMap,
    as_float_array,
    command_arrays,
    fill_command,
    fill_sample_block,
    sample_block_to_array,
    set_stamp,
    stamp_to_nanoseconds,
    stamp_to_seconds,
)
from srl_interfaces.msg import SampleBlock, SrlCommand


def block(samples=32, channels=4, rate=2048.0):
    data = np.arange(samples * channels, dtype=float).reshape(samples, channels)
    return fill_sample_block(SampleBlock(), data, rate, sequence=7), data


def test_sample_block_round_trip_is_row_major_samples_by_channels():
    msg, data = block()
    assert isinstance(msg.data, array) and msg.sequence == 7
    out = sample_block_to_array(msg, expected_channels=4, expected_rate=2048.0)
    np.testing.assert_array_equal(out, data)
    assert out[1, 0] == msg.data[4]


def test_sample_block_reads_rosbags_dataclass_too():
    msg, data = block()
    from rclpy.serialization import serialize_message

    store = srl_typestore()
    decoded = store.deserialize_cdr(serialize_message(msg), 'srl_interfaces/msg/SampleBlock')
    np.testing.assert_array_equal(sample_block_to_array(decoded), data)


@pytest.mark.parametrize(('change', 'cause'), [
    (lambda m: setattr(m, 'sample_count', 31), 'shape'),
    (lambda m: setattr(m, 'data', array('d')), 'empty'),
    (lambda m: setattr(m, 'sample_rate', 0.0), 'sample_rate'),
    (lambda m: setattr(m, 'sample_rate', 1000.0), 'sample_rate'),
    (lambda m: m.data.__setitem__(5, float('nan')), 'non_finite'),
])
def test_sample_block_refusals_name_their_cause(change, cause):
    msg, _ = block()
    change(msg)
    with pytest.raises(InvalidMessage) as error:
        sample_block_to_array(msg, expected_rate=2048.0)
    assert error.value.cause == cause


def test_sample_block_wrong_channel_count():
    msg, _ = block(channels=3)
    with pytest.raises(InvalidMessage, match='3 channels, this node expects 4') as error:
        sample_block_to_array(msg, expected_channels=4)
    assert error.value.cause == 'channel_count'


def test_joint_state_is_matched_by_name_not_order():
    joints = JointNameMap(['shoulder', 'elbow', 'wrist'])
    msg = JointState(name=['wrist', 'extra', 'shoulder', 'elbow'],
                     position=[3.0, 9.0, 1.0, 2.0], velocity=[])
    np.testing.assert_array_equal(joints.read(msg), [1.0, 2.0, 3.0])
    assert joints.read(msg, 'velocity', required=False) is None


@pytest.mark.parametrize(('msg', 'cause'), [
    (JointState(name=['shoulder', 'elbow'], position=[1.0, 2.0]), 'missing_joint'),
    (JointState(name=['shoulder', 'elbow', 'wrist'], position=[1.0, 2.0]), 'length'),
    (JointState(name=['shoulder', 'elbow', 'wrist'], position=[1.0, float('nan'), 3.0]), 'non_finite'),
])
def test_joint_state_refusals(msg, cause):
    with pytest.raises(InvalidMessage) as error:
        JointNameMap(['shoulder', 'elbow', 'wrist']).read(msg)
    assert error.value.cause == cause


def test_joint_state_plausibility_limits_refuse_absurd_finite_values():
    joints = JointNameMap(['shoulder', 'elbow'])
    msg = JointState(name=['shoulder', 'elbow'], position=[1e300, 0.0], velocity=[0.0, -12.0])
    np.testing.assert_array_equal(joints.read(msg), [1e300, 0.0])  # no limit: only finiteness
    with pytest.raises(InvalidMessage, match=r'\|position\| up to 1e\+300 .*plausible 12.566') as error:
        joints.read(msg, limit=4 * np.pi)
    assert error.value.cause == 'implausible'
    msg.position = [4 * np.pi, -4 * np.pi]  # at the limit: plausible
    np.testing.assert_array_equal(joints.read(msg, limit=4 * np.pi), [4 * np.pi, -4 * np.pi])
    with pytest.raises(InvalidMessage, match='velocity'):
        joints.read(msg, 'velocity', limit=10.0)
    msg.velocity = []
    assert joints.read(msg, 'velocity', required=False, limit=10.0) is None


def test_the_name_list_cache_is_bounded_and_keeps_the_recent_lists():
    import tracemalloc

    joints = JointNameMap(['a', 'b'])

    def message(k):
        names = [f'extra_{k}_{i}' for i in range(6)] + ['b', 'a']
        return JointState(name=names, position=[float(i) for i in range(8)])

    tracemalloc.start()
    try:
        for k in range(1000):
            joints.read(message(k))
        before = tracemalloc.get_traced_memory()[0]
        for k in range(1000, 5000):
            np.testing.assert_array_equal(joints.read(message(k)), [7.0, 6.0])
        grown = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    # Unbounded, 4000 more name lists keep ~3 MB (a tuple of 8 names and an index array each).
    assert grown < 100_000, grown
    assert len(joints._cache) <= JointNameMap.CACHE_SIZE <= 64
    # Least recently used first out: a list in use stays cached while others come and go.
    hot = message(-1)
    for k in range(5000, 5000 + 3 * JointNameMap.CACHE_SIZE):
        joints.read(hot)
        joints.read(message(k))
    assert tuple(hot.name) in joints._cache


def test_command_arrays_accepts_each_mode_range():
    msg = fill_command(SrlCommand(), source='ikns', dof_names=['closure', 'v'],
                       dof_modes=[MODE_POSITION, MODE_VELOCITY], values=[1.0, -1.0])
    modes, values = command_arrays(msg)
    assert modes.tolist() == [0, 1] and values.tolist() == [1.0, -1.0]


@pytest.mark.parametrize(('names', 'modes', 'values', 'cause'), [
    (['a'], [MODE_POSITION], [-0.1], 'range'),
    (['a'], [MODE_VELOCITY], [1.5], 'range'),
    (['a'], [MODE_VELOCITY], [float('nan')], 'non_finite'),
    (['a', 'b'], [MODE_VELOCITY], [0.0, 0.0], 'length'),
    (['a'], [7], [0.0], 'mode'),
])
def test_command_arrays_refusals(names, modes, values, cause):
    msg = SrlCommand(dof_names=names, dof_modes=array('B', modes),
                     values=values)
    with pytest.raises(InvalidMessage) as error:
        command_arrays(msg)
    assert error.value.cause == cause


def test_stamps_are_exact_in_nanoseconds():
    msg = SrlCommand()
    set_stamp(msg.header.stamp, 1_700_000_000_123_456_789)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1_700_000_000, 123_456_789)
    assert stamp_to_nanoseconds(msg.header.stamp) == 1_700_000_000_123_456_789
    assert stamp_to_seconds(msg.header.stamp) == pytest.approx(1_700_000_000.123456789)


def test_as_float_array_views_without_copy():
    values = array('d', [1.0, 2.0])
    view = as_float_array(values)
    values[0] = 5.0
    assert view[0] == 5.0
    assert as_float_array(np.array([1, 2])).dtype == np.float64
