"""srl_common.message_compare: floats within the stated tolerance, everything else exactly."""

import numpy as np
import pytest

from srl_common.bag_types import srl_typestore
from srl_common.bags import MessageFactory
from srl_common.message_compare import (
    FLOAT64_ATOL,
    assert_built_alike,
    assert_messages_match,
    differences,
    map_floats,
    ulps_away,
)

TYPES = srl_typestore().types
MAKE = MessageFactory(srl_typestore())


def joint_state(position, stamp_ns=1_000, names=('a', 'b')):
    return TYPES['sensor_msgs/msg/JointState'](
        header=MAKE.header(stamp_ns, 'shoulder'), name=list(names), position=np.array(position, float),
        velocity=np.empty(0), effort=np.empty(0))


def block(data, sequence=3, rate=512.0):
    return TYPES['srl_interfaces/msg/SampleBlock'](
        header=MAKE.header(5_000), sample_rate=rate, channel_count=1, sample_count=len(data),
        sequence=sequence, channel_names=['belt'], data=np.array(data, float))


def test_floats_match_within_the_tolerance_and_not_beyond():
    a = joint_state([0.1, 1.5])
    assert differences(a, joint_state([0.1 + 0.5 * FLOAT64_ATOL, 1.5])) == []
    assert differences(a, map_floats(a, lambda v: ulps_away(v, 4))) == []
    assert differences(a, map_floats(a, lambda v: v * (1 + 1e-12))) == []
    # 1e-8 rad is beyond 1e-9: a real change.
    assert differences(a, joint_state([0.1 + 1e-8, 1.5])) == [
        'msg.position[0]: 0.1 != 0.10000001 (1 elements beyond atol 1e-09 + rtol 1e-09)']


def test_contract_fields_match_exactly():
    a = joint_state([0.1, 1.5])
    later = joint_state([0.1, 1.5], stamp_ns=1_001)
    assert differences(a, later) == ['msg.header.stamp.nanosec: 1000 != 1001']
    assert differences(a, joint_state([0.1, 1.5], names=('a', 'c'))) == ["msg.name[1]: 'b' != 'c'"]
    assert differences(a, joint_state([0.1, 1.5, 2.0])) == ['msg.position: shape (2,) != (3,)']
    assert differences(block([1.0, 2.0]), block([1.0, 2.0], sequence=4)) == ['msg.sequence: 3 != 4']
    assert differences(block([1.0]), block([1.0], rate=512.0 + 1e-6)) != []
    assert differences(block([1.0]), joint_state([1.0]))[0].startswith('msg: type')


def test_float32_fields_allow_a_few_float32_ulps():
    ray = TYPES['srl_interfaces/msg/GazeRay']
    point, vector = TYPES['geometry_msgs/msg/Point'], TYPES['geometry_msgs/msg/Vector3']

    def gaze(confidence):
        return ray(header=MAKE.header(0), origin=point(x=0.0, y=0.0, z=0.45),
                   direction=vector(x=1.0, y=0.0, z=0.0), confidence=np.float32(confidence))

    nudged = np.nextafter(np.float32(0.95), np.float32(1.0))
    assert differences(gaze(0.95), gaze(nudged)) == []
    assert differences(gaze(0.95), gaze(0.951)) != []


def test_built_alike_also_compares_types_and_dtypes():
    """For a rewrite checked against the code it replaced: a float where the reference built a
    float, the same dtypes; the last bits of a float may differ (another summation order)."""
    a = joint_state([0.1, 1.5])
    assert_built_alike(a, map_floats(a, lambda v: ulps_away(v, 4)))
    assert_built_alike([0.25, (1, 'x')], [0.25 + 1e-17, (1, 'x')])
    widened = joint_state([0.1, 1.5])
    widened.position = widened.position.astype(np.float32)
    assert differences(a, widened) == []  # the contract alone takes the float32 array
    with pytest.raises(AssertionError, match='ndarray float64 != ndarray float32'):
        assert_built_alike(a, widened)
    with pytest.raises(AssertionError, match=r'msg\[0\]: float  != float64'):
        assert_built_alike([0.5], [np.float64(0.5)])
    with pytest.raises(AssertionError, match=r'1\.5 != 1\.5001'):
        assert_built_alike(a, joint_state([0.1, 1.5001]))


def test_rows_compare_topics_log_times_and_counts():
    rows = [('/a', 10, joint_state([0.1, 0.2])), ('/b', 20, block([1.0]))]
    assert_messages_match(rows, [(t, n, map_floats(m, ulps_away)) for t, n, m in rows])
    with pytest.raises(AssertionError, match='2 messages expected, 1 given'):
        assert_messages_match(rows, rows[:1])
    with pytest.raises(AssertionError, match=r"\(topic, log time\) \('/b', 20\) != \('/b', 21\)"):
        assert_messages_match(rows, [rows[0], ('/b', 21, rows[1][2])])
