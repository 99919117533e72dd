"""Honest parameters on a running gaze_breath_node (issue 16 item 3), and the end-effector pose
taken in another frame through end_effector.frame / end_effector.transform (item 5)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped

from gaze_breath_node.core.runner import GazeBreathRunner, static_transform
from gaze_breath_node.gaze_breath_node import GazeBreathNode
from gaze_breath_node.parameters import SPECS
from srl_common.conversions import set_stamp
from srl_common.node_graph import NodeGraph
from srl_common.parameters import ParameterError, resolve_parameters
from srl_common.testing import check_parameters_honest


@pytest.fixture
def graph(ros_context):
    g = NodeGraph(ros_context)
    yield g
    g.close()


def test_every_gaze_breath_parameter_takes_effect_or_is_refused(graph):
    node = graph.add(GazeBreathNode)
    assert graph.spin_until(lambda: node._state_machine.current_state[1] == 'active'), (
        node._state_machine.current_state)
    r = node.runner
    effects = {
        'belt.rate_tolerance': (0.05, lambda: r.stream.rate_tolerance),
        'gaze.dwell_time': (0.8, lambda: r.selector.dwell_time_s),
        'gaze.tolerance': (0.02, lambda: r.selector.tolerance_m),
        'gaze.min_confidence': (0.7, lambda: r.selector.min_confidence),
        'gaze.lock_while_moving': (False, lambda: r.params.gaze_lock_while_moving),  # read per ray
        'command.speed': (0.5, lambda: r.params.command_speed),  # read per command
        'command.arrival_tolerance': (0.004, lambda: r.params.command_arrival_tolerance),
        'command.approach_distance': (0.02, lambda: r.params.command_approach_distance),
        'input_timeout': (0.3, lambda: r.belt_monitor.timeout_ns * 1e-9),
        'time_jump_tolerance': (5.0, lambda: r.params.time_jump_tolerance),  # read per message
    }
    reasons = check_parameters_honest(node, effects)
    assert r.end_effector_monitor.timeout_ns == round(0.3e9)  # input_timeout acts on both monitors
    assert {'filter.cutoff', 'end_effector.frame', 'thresholds.window'} <= set(reasons)


def params(**overrides):
    return resolve_parameters(SPECS, 'gaze_breath_node', (), overrides)


def pose(frame, xyz):
    msg = PoseStamped()
    msg.header.frame_id = frame
    set_stamp(msg.header.stamp, 10**9)
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = xyz
    return msg


def test_static_transform_matches_a_hand_computed_rotation():
    # 90 deg about z (qz = qw = sqrt(1/2)), then a shift: x -> y.
    h = math.sqrt(0.5)
    rotation, translation = static_transform([0.1, 0.2, 0.3, 0.0, 0.0, h, h])
    assert rotation @ np.array([1.0, 0.0, 0.0]) + translation == pytest.approx([0.1, 1.2, 0.3], abs=1e-12)
    with pytest.raises(ValueError, match='7 values'):
        static_transform([0.0] * 6)
    with pytest.raises(ValueError, match='unit quaternion'):
        static_transform([0.0] * 7)


def test_an_end_effector_pose_in_the_robots_frame_is_moved_into_the_working_frame():
    runner = GazeBreathRunner(params(**{'end_effector.frame': 'extra_finger_base',
                                        'end_effector.transform': [0.2, -0.1, 0.0, 0.0, 0.0, 0.0, 1.0]}))
    out = runner.end_effector(pose('extra_finger_base', (0.05, 0.0, 0.01)), 10**9)
    assert not out.problems
    assert runner.end_effector_position == pytest.approx([0.25, -0.1, 0.01], abs=1e-12)
    runner.end_effector(pose('chest', (0.3, 0.0, 0.0)), 10**9)  # the working frame itself is accepted
    assert runner.end_effector_position == pytest.approx([0.3, 0.0, 0.0])
    out = runner.end_effector(pose('panda_link0', (0.0, 0.0, 0.0)), 10**9)
    assert [p.cause for p in out.problems] == ['end_effector.frame']
    assert 'end_effector.frame' in out.problems[0].message


def test_a_bad_transform_is_refused_at_start():
    with pytest.raises(ValueError, match='7 values'):
        GazeBreathRunner(params(**{'end_effector.transform': [0.0, 0.0, 0.0]}))
    with pytest.raises(ParameterError):
        params(**{'end_effector.transform': [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 11.0]})
    assert isinstance(params(), SimpleNamespace)
