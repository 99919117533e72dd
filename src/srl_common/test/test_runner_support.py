"""srl_common's runner support: InputMonitor, CommandOutput into rclpy and rosbags messages."""

import numpy as np
import pytest

from srl_common.bag_types import srl_typestore
from srl_common.bags import MessageFactory
from srl_common.commands import CommandOutput, fill_command_message
from srl_common.conversions import InvalidMessage
from srl_common.input_monitor import InputMonitor, check_stamp

MS = 1_000_000


def test_input_monitor_reports_stale_once_per_episode_and_the_recovery():
    monitor = InputMonitor(0.2)
    assert not monitor.check(10_000 * MS)  # nothing received yet: not stale
    assert not monitor.received(0, 0)
    assert not monitor.received(10 * MS, 10 * MS)
    assert abs(monitor.rate_hz - 100.0) < 1e-9
    assert not monitor.check(210 * MS)  # 200 ms old: still fresh
    assert monitor.check(211 * MS) and monitor.stale
    assert not monitor.check(500 * MS)  # reported once
    assert monitor.received(600 * MS, 600 * MS) and not monitor.stale


S = 1000 * MS
Y2038 = 2_145_916_800 * S  # 2038-01-01


def refused(*args):
    with pytest.raises(InvalidMessage) as error:
        check_stamp(*args)
    return error.value.cause, str(error.value)


def test_the_time_jump_rule_refuses_the_future_resets_on_far_jumps_back_and_never_locks():
    tolerance = S  # 1 s
    assert check_stamp(5 * S, None, 10 * S, tolerance, 'joint state') is False  # the first message
    assert check_stamp(11 * S, 5 * S, 10 * S, tolerance, 'joint state') is False  # exactly 1 s ahead
    cause, text = refused(11 * S + 1, 5 * S, 10 * S, tolerance, 'joint state')
    assert cause == 'time_future' and 'joint state' in text and 'ahead of the node clock' in text
    cause, text = refused(Y2038, 5 * S, 10 * S, tolerance, 'joint state')
    assert cause == 'time_future' and '2038-01-01' in text and 'time_jump_tolerance' in text
    # A clock that does not run yet (use_sim_time before the first /clock) reads 0: no future check.
    assert check_stamp(Y2038, 5 * S, 0, tolerance, 'joint state') is False
    assert check_stamp(5 * S, 5 * S, 10 * S, tolerance, 'joint state') is False  # the same stamp again
    # Back by at most the tolerance: an out-of-order message, refused (for at most 1 s of stamps).
    cause, text = refused(4 * S, 5 * S, 10 * S, tolerance, 'joint state')
    assert cause == 'time_backwards' and '1.000 s older' in text
    # Back by more: the source's clock jumped (a bag restarted, a source restarted): a new stream.
    assert check_stamp(4 * S - 1, 5 * S, 10 * S, tolerance, 'joint state') is True
    assert check_stamp(2 * S, Y2038, 10 * S, tolerance, 'joint state') is True  # after 2038 got in


def test_a_command_output_fills_rclpy_and_rosbags_messages_alike():
    from srl_interfaces.msg import SrlCommand

    command = CommandOutput.make(1_700_000_000_123_456_789, 'gaze_breath', ['rotation', 'extension'], [0, 1],
                                 [0.25, -0.5], True, frame_id='chest', target_id='t1',
                                 target=np.array([0.1, 0.2, 0.0]))
    live = fill_command_message(SrlCommand(), command)
    offline = MessageFactory(srl_typestore()).command(command)
    for msg in (live, offline):
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1_700_000_000, 123_456_789)
        assert msg.header.frame_id == 'chest' and msg.source == 'gaze_breath'
        assert list(msg.dof_names) == ['rotation', 'extension'] and list(msg.dof_modes) == [0, 1]
        assert list(msg.values) == [0.25, -0.5] and msg.valid and msg.confidence == 1.0
        assert msg.has_target and msg.target_id == 't1' and (msg.target.x, msg.target.y) == (0.1, 0.2)
    hold = CommandOutput.make(5, 'ikns', ['closure'], [0], [0.0], False)
    assert hold.confidence == 0.0 and not MessageFactory(srl_typestore()).command(hold).has_target


def test_a_reused_command_message_equals_a_fresh_one_each_time():
    """Nodes fill one SrlCommand per command: no field of the previous command may survive."""
    from rclpy.serialization import serialize_message

    from srl_interfaces.msg import SrlCommand

    with_target = CommandOutput.make(7 * S + 3, 'gaze_breath', ['rotation', 'extension'], [0, 1],
                                     [0.25, -0.5], True, frame_id='chest', target_id='t1',
                                     target=np.array([0.1, 0.2, 0.3]))
    hold = CommandOutput.make(9 * S, 'ikns', ['closure'], [0], [0.0], False)
    reused = SrlCommand()
    for command in (with_target, hold, with_target, hold):
        assert (serialize_message(fill_command_message(reused, command))
                == serialize_message(fill_command_message(SrlCommand(), command)))
    assert (reused.target.x, reused.target.y, reused.target.z) == (0.0, 0.0, 0.0) and not reused.has_target
