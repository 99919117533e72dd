"""gaze_breath_node with real rclpy messages: belt + gaze -> selection -> command; bad input."""

import math
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter

from gaze_breath_node.gaze_breath_node import GazeBreathNode
from srl_common import qos
from srl_common.conversions import command_arrays, fill_sample_block, set_stamp
from srl_common.node_main import ConfigurationError
from srl_common.parameters import ParameterError
from srl_interfaces.msg import (
    BreathingState,
    CalibrationPhase,
    GazeRay,
    GazeSelection,
    GazeTarget,
    GazeTargetArray,
    SampleBlock,
    SrlCommand,
)

FS = 512.0
CHUNK = 256
T0_NS = 1_000_000_000_000
BASE = (0.10, 0.0, 0.0)  # the default xra.base_position
TARGET = (BASE[0] + 0.2 * math.cos(math.radians(9.0)), 0.2 * math.sin(math.radians(9.0)), 0.0)


class Graph:
    """The node under test and a test node with publishers and recorders on one context."""

    def __init__(self, ros_node, **parameters):
        self.ros = ros_node
        overrides = [Parameter('autostart', value=False), Parameter('baseline.min_duration', value=2.0)]
        overrides += [Parameter(k, value=v) for k, v in parameters.items()]
        self.node = GazeBreathNode(context=ros_node.context, parameter_overrides=overrides)
        ros_node.executor.add_node(self.node)
        test = ros_node.node
        self.belt = test.create_publisher(SampleBlock, 'breath/belt', qos.SENSOR_PUBLICATION)
        self.gaze = test.create_publisher(GazeRay, 'gaze/ray', qos.SENSOR_PUBLICATION)
        self.targets = test.create_publisher(GazeTargetArray, 'gaze/targets', qos.LATCHED)
        self.phase = test.create_publisher(CalibrationPhase, 'srl/calibration/phase', qos.CALIBRATION_PHASE)
        self.pose = test.create_publisher(PoseStamped, 'robot/end_effector', qos.SENSOR_PUBLICATION)
        self.commands, self.states, self.selections = [], [], []
        test.create_subscription(SrlCommand, 'srl/command', self.commands.append, qos.COMMAND)
        test.create_subscription(BreathingState, 'breath/state', self.states.append, qos.COMMAND)
        test.create_subscription(GazeSelection, 'gaze/selection', self.selections.append, qos.LATCHED)
        self.node.trigger_configure()
        self.node.trigger_activate()
        gaze_subscribers = 0 if parameters.get('auto_target') else 1
        assert ros_node.spin_until(lambda: self.node.count_subscribers('srl/command') > 0
                                   and self.belt.get_subscription_count() > 0
                                   and self.gaze.get_subscription_count() >= gaze_subscribers, 10)
        self.sequence = 0
        self.sample = 0

    def send_belt(self, values, rate=FS, stamp_ns=None):
        msg = SampleBlock()
        msg.header.frame_id = 'belt'
        set_stamp(msg.header.stamp, T0_NS + int(self.sample * 1e9 / FS) if stamp_ns is None else stamp_ns)
        fill_sample_block(msg, np.asarray(values, dtype=float).reshape(-1, 1), rate, self.sequence)
        before, processed = self.handled('breath/belt'), self.node.runner.blocks_processed
        self.belt.publish(msg)
        self.sequence += 1
        self.sample += len(values)
        if len(values):
            self.last = float(np.asarray(values)[-1])
        assert self.ros.spin_until(lambda: self.handled('breath/belt') > before, 20.0)
        return self.node.runner.blocks_processed > processed

    def send_phase(self, event, stamp_ns):
        msg = CalibrationPhase(hmi='gaze_breath', phase='baseline', event=event)
        set_stamp(msg.header.stamp, stamp_ns)
        before = self.handled('srl/calibration/phase')
        self.phase.publish(msg)
        # Taken before the next belt block is sent (a marker taken after it would misplace the phase).
        assert self.ros.spin_until(lambda: self.handled('srl/calibration/phase') > before, 20.0)

    def send_targets(self):
        msg = GazeTargetArray()
        msg.header.frame_id = 'chest'
        msg.targets = [GazeTarget(id='t1', radius=0.05), GazeTarget(id='t2', radius=0.05)]
        msg.targets[0].position.x, msg.targets[0].position.y = TARGET[0], TARGET[1]
        msg.targets[1].position.x, msg.targets[1].position.y = 0.2, -0.1
        self.targets.publish(msg)
        assert self.ros.spin_until(lambda: len(self.node.runner.selector.targets) == 2, 20)

    def send_pose(self, x=0.15, y=0.0):
        msg = PoseStamped()
        msg.header.frame_id = 'chest'
        msg.pose.position.x, msg.pose.position.y = x, y
        self.pose.publish(msg)
        assert self.ros.spin_until(lambda: self.node.runner.end_effector_position is not None, 20)

    def send_gaze(self, stamp_ns, direction, origin=(0.0, 0.0, 0.4), frame='chest'):
        msg = GazeRay(confidence=1.0)
        msg.header.frame_id = frame
        set_stamp(msg.header.stamp, stamp_ns)
        msg.origin.x, msg.origin.y, msg.origin.z = origin
        msg.direction.x, msg.direction.y, msg.direction.z = direction
        before = self.handled('gaze/ray')
        self.gaze.publish(msg)
        assert self.ros.spin_until(lambda: self.handled('gaze/ray') > before, 20.0)

    def handled(self, topic):
        """Messages the node took from ``topic``, used or refused."""
        return self.node.handled.get(topic, 0)

    def close(self):
        self.ros.executor.remove_node(self.node)
        self.node.destroy_node()


def tidal(seconds, start_sample, offset=5.0):
    t = (start_sample + np.arange(int(seconds * FS))) / FS
    return offset + np.sin(2 * np.pi * 0.25 * t)


def held(graph, level, seconds=CHUNK / FS, edge=0.4):
    """A held manoeuvre: from the last value sent to ``level`` within ``edge`` s (raised cosine),
    a 0.005 ripple on it (a held chest, not an ADC rail)."""
    n = np.arange(round(seconds * FS))
    ripple = 0.005 * np.sin(2 * np.pi * 3.0 * (graph.sample + n) / FS)
    start = graph.last - 0.005 * np.sin(2 * np.pi * 3.0 * graph.sample / FS)
    return start + (level - start) * 0.5 * (1 - np.cos(np.pi * np.clip(n / FS / edge, 0.0, 1.0))) + ripple


@pytest.fixture
def graph(ros_node):
    graph = Graph(ros_node)
    yield graph
    graph.close()


def calibrate(graph, seconds=18.0):
    graph.send_phase(CalibrationPhase.EVENT_BEGIN, T0_NS)
    signal = tidal(seconds + 0.5, 0)
    for start in range(0, int(seconds * FS), CHUNK):
        assert graph.send_belt(signal[start:start + CHUNK])
    graph.send_phase(CalibrationPhase.EVENT_END, T0_NS + int(seconds * 1e9) - 1)
    assert graph.send_belt(tidal(CHUNK / FS, graph.sample))
    assert graph.node.runner.decoder.baseline is not None


def select_by_gaze(graph, target=TARGET):
    eye = np.array([0.0, 0.0, 0.4])
    start = T0_NS + int(graph.sample * 1e9 / FS)
    for k in range(31):  # 0.6 s at 50 Hz
        graph.send_gaze(start + k * 20_000_000, np.asarray(target) - eye)
    assert graph.ros.spin_until(lambda: graph.selections and graph.selections[-1].selected, 20)


def test_end_to_end_belt_and_gaze_to_command(graph):
    calibrate(graph)
    graph.send_targets()
    graph.send_pose()
    assert graph.commands and not graph.commands[-1].valid  # calibrated but no target: hold
    select_by_gaze(graph)
    assert graph.selections[-1].target_id == 't1'
    # Voluntary expansion: the belt rises 3 units above normal breathing within 0.4 s, held.
    before = len(graph.commands)
    assert graph.send_belt(held(graph, 8.0))
    assert graph.send_belt(held(graph, 8.0))
    assert graph.ros.spin_until(lambda: len(graph.commands) >= before + 2, 20)
    command = graph.commands[-1]
    modes, values = command_arrays(command)
    assert command.valid and command.source == SrlCommand.SOURCE_GAZE_BREATH
    assert list(command.dof_names) == ['rotation', 'extension']
    assert list(modes) == [SrlCommand.MODE_POSITION, SrlCommand.MODE_VELOCITY]
    assert values[0] == pytest.approx(0.75)  # 9 deg left of centre over a 36 deg span
    assert values[1] == 1.0
    assert command.has_target and command.target_id == 't1'
    assert command.target.x == pytest.approx(TARGET[0])
    assert graph.states[-1].state == BreathingState.STATE_FORWARD and graph.states[-1].calibrated
    # Released, a pause, then a voluntary contraction: backward.
    for _ in range(3):
        assert graph.send_belt(held(graph, 5.0))
    assert graph.send_belt(held(graph, 2.0))
    assert graph.send_belt(held(graph, 2.0))
    assert graph.ros.spin_until(lambda: command_arrays(graph.commands[-1])[1][1] == -1.0, 20)
    assert graph.states[-1].state == BreathingState.STATE_BACKWARD


def test_auto_target_mode_selects_the_trial_target(ros_node):
    graph = Graph(ros_node, auto_target=True, **{'command.require_end_effector': False})
    try:
        calibrate(graph)
        graph.send_targets()
        assert graph.node.runner.selector.selected.id == 't1'
        assert graph.send_belt(held(graph, 8.0))
        assert graph.send_belt(held(graph, 8.0))
        assert graph.ros.spin_until(lambda: graph.commands and graph.commands[-1].valid
                                    and command_arrays(graph.commands[-1])[1][1] == 1.0, 20)
    finally:
        graph.close()


def test_bad_input_is_reported_once_and_never_commanded(graph):
    calibrate(graph)
    graph.send_targets()
    graph.send_pose()
    processed = graph.node.runner.blocks_processed
    nan_block = tidal(CHUNK / FS, graph.sample)
    nan_block[3] = np.nan
    for _ in range(2):
        graph.send_belt(nan_block)  # NaN samples
    graph.send_belt(np.empty(0))  # empty chunk
    graph.send_belt(tidal(CHUNK / FS, graph.sample), rate=500.0)  # wrong rate field
    # Time going backwards by 0.25 s (within time_jump_tolerance: out of order, dropped).
    last_accepted_ns = T0_NS + int((graph.sample - 3 * CHUNK) * 1e9 / FS)  # before the three bad blocks
    graph.send_belt(tidal(CHUNK / FS, graph.sample), stamp_ns=last_accepted_ns - 250_000_000)
    graph.ros.spin_for(0.2)
    assert graph.node.runner.blocks_processed == processed  # every bad block dropped
    eye_to_target = np.asarray(TARGET) - np.array([0.0, 0.0, 0.4])
    stamp = T0_NS + int(graph.sample * 1e9 / FS)
    graph.send_gaze(stamp, (0.0, 0.0, 0.0))  # zero-length direction
    graph.send_gaze(stamp + 10, eye_to_target)
    graph.send_gaze(stamp, eye_to_target)  # gaze time going backwards
    graph.send_gaze(stamp + 20, eye_to_target, frame='world')  # wrong frame
    problems = graph.node.diagnostics.tracker
    for cause in ('belt.non_finite', 'belt.empty', 'belt.sample_rate', 'belt.time_backwards',
                  'gaze.zero_direction', 'gaze.time_backwards', 'gaze.frame'):
        assert cause in problems.problems, f'{cause} not reported: {sorted(problems.problems)}'
    assert problems.total['belt.non_finite'] == 2
    # The node keeps running: a good block is processed; no target selected -> hold only.
    assert graph.send_belt(tidal(CHUNK / FS, graph.sample))
    assert graph.ros.spin_until(lambda: graph.commands, 20)
    for command in graph.commands:
        command_arrays(command)  # well-formed, values finite and in range
        assert not command.valid


def test_lost_blocks_are_counted_from_sequence_gaps(graph):
    assert graph.send_belt(tidal(CHUNK / FS, graph.sample))
    graph.sequence += 3  # three blocks lost on the way
    assert graph.send_belt(tidal(CHUNK / FS, graph.sample))
    assert graph.node.runner.stream.lost_blocks == 3
    assert 'belt.dropped' in graph.node.diagnostics.tracker.problems


def test_lifecycle_cleanup_and_reconfigure(graph):
    node = graph.node
    calibrate(graph)
    # Every processed block has produced its command before the node is deactivated.
    assert graph.ros.spin_until(lambda: len(graph.commands) >= node.runner.blocks_processed, 20)
    assert node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
    count = len(graph.commands)
    assert graph.send_belt(tidal(CHUNK / FS, graph.sample))  # processed, not published
    graph.ros.spin_for(0.1)
    assert len(graph.commands) == count
    assert node.trigger_cleanup() == TransitionCallbackReturn.SUCCESS
    assert graph.ros.spin_until(lambda: node.count_publishers('srl/command') == 0, 20)
    assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
    assert node.runner.decoder.baseline is None  # a new configuration starts uncalibrated
    graph.sequence = 0
    assert graph.ros.spin_until(lambda: node.count_publishers('srl/command') == 1, 20)
    assert graph.ros.spin_until(lambda: graph.belt.get_subscription_count() > 0, 20)
    assert graph.send_belt(tidal(CHUNK / FS, graph.sample))
    assert graph.ros.spin_until(lambda: len(graph.commands) > count, 20)


def test_stale_belt_publishes_hold(graph):
    calibrate(graph)
    graph.send_targets()
    graph.send_pose()
    graph.node.runner.selector.select('t1')
    count = len(graph.commands)
    # No belt block for longer than input_timeout (0.5 s): the watchdog holds.
    assert graph.ros.spin_until(lambda: 'belt.stale' in graph.node.diagnostics.tracker.problems, 20)
    assert graph.ros.spin_until(lambda: len(graph.commands) > count, 20)
    assert not graph.commands[-1].valid


def test_run_time_parameter_changes_take_effect_and_bad_ones_are_refused(graph):
    results = graph.node.set_parameters([Parameter('gaze.dwell_time', value=0.2),
                                         Parameter('command.speed', value=0.5)])
    assert all(r.successful for r in results)
    assert graph.node.runner.selector.dwell_time_s == 0.2 and graph.node.params.command_speed == 0.5
    refused = graph.node.set_parameters([Parameter('gaze.tolerance', value=-0.1)])
    assert not refused[0].successful
    assert graph.node.runner.selector.tolerance_m == 0.0


def test_parameter_errors_are_refused_at_start(ros_node):
    with pytest.raises(ParameterError, match=r'gaze\.dwell_time'):
        GazeBreathNode(context=ros_node.context,
                       parameter_overrides=[Parameter('gaze.dwell_time', value=-1.0)])
    with pytest.raises(ConfigurationError, match=r'targets\.positions'):
        GazeBreathNode(context=ros_node.context, parameter_overrides=[
            Parameter('targets.ids', value=['a']), Parameter('targets.positions', value=[0.1, 0.2]),
            Parameter('targets.radii', value=[0.05])])
    with pytest.raises(ConfigurationError, match='window'):
        GazeBreathNode(context=ros_node.context, parameter_overrides=[
            Parameter('thresholds.window', value=0.1), Parameter('thresholds.update_period', value=0.5)])


def test_targets_from_parameters(ros_node):
    graph = Graph(ros_node, **{'targets.ids': ['a', 'b'], 'targets.radii': [0.05, 0.03],
                               'targets.positions': [0.2, 0.0, 0.0, 0.2, 0.05, 0.0]})
    try:
        assert [t.id for t in graph.node.runner.selector.targets] == ['a', 'b']
        assert graph.node.runner.selector.targets[1].radius == 0.03
    finally:
        graph.close()


@pytest.mark.graph
def test_executable_with_config_file_holds_without_calibration(ros_node, node_process):
    """The installed executable starts from config/gaze_breath.yaml and publishes holds only."""
    params_file = str(Path(__file__).resolve().parents[1] / 'config' / 'gaze_breath.yaml')
    commands, statuses = [], []
    ros_node.node.create_subscription(SrlCommand, 'srl/command', commands.append, qos.COMMAND)
    ros_node.node.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda msg: statuses.extend(s for s in msg.status if s.name == '/gaze_breath_node'), qos.DIAGNOSTICS)
    belt = ros_node.node.create_publisher(SampleBlock, 'breath/belt', qos.SENSOR_PUBLICATION)
    node_process('gaze_breath_node', 'gaze_breath_node', params_file=params_file,
                 ready=lambda: ros_node.wait_for_node('/gaze_breath_node', timeout=0.5))
    assert ros_node.spin_until(lambda: belt.get_subscription_count() > 0, 20)
    def from_belt():
        return [c for c in commands if c.header.stamp.sec * 10**9 + c.header.stamp.nanosec >= T0_NS]

    # Discovery may still be completing: send blocks until the node has decoded some.
    for sequence in range(200):
        msg = SampleBlock()
        msg.header.frame_id = 'belt'
        set_stamp(msg.header.stamp, T0_NS + sequence * 500_000_000)
        fill_sample_block(msg, tidal(CHUNK / FS, sequence * CHUNK).reshape(-1, 1), FS, sequence)
        belt.publish(msg)
        if ros_node.spin_until(lambda: len(from_belt()) >= 3, 0.2):
            break
    assert len(from_belt()) >= 3
    for command in commands:
        command_arrays(command)
        assert command.source == SrlCommand.SOURCE_GAZE_BREATH and not command.valid
    assert ros_node.spin_until(lambda: any(
        {v.key for v in s.values} >= {'state', 'calibrated', 'command'} for s in statuses), 20)
    values = {v.key: v.value for v in statuses[-1].values}
    assert values['calibrated'] == 'False' and values['command'].startswith('hold')


def test_a_clock_jump_to_2038_and_back_does_not_lock_the_belt(graph):
    """Issue 18 item 9 with real messages: five blocks stamped 2038, then the right clock."""
    calibrate(graph)
    in_2038 = 2_145_916_800 * 10**9
    for k in range(5):
        graph.send_belt(tidal(CHUNK / FS, graph.sample), stamp_ns=in_2038 + k * round(CHUNK * 1e9 / FS))
    decoded = [graph.send_belt(tidal(CHUNK / FS, graph.sample)) for _ in range(4)]
    assert decoded == [True, True, True, True]  # the glitch was dropped: the stream never moved
    tracker = graph.node.diagnostics.tracker
    assert tracker.total['belt.time_future'] == 5 and 'belt.time_reset' not in tracker.total
    assert graph.ros.spin_until(lambda: graph.states and graph.states[-1].calibrated, 20)


def test_belt_quality_rate_and_depth_reach_breathing_state_and_diagnostics(graph):
    calibrate(graph)
    for _ in range(14):  # two whole breaths after the baseline
        assert graph.send_belt(tidal(CHUNK / FS, graph.sample))
    assert graph.ros.spin_until(lambda: graph.states and graph.states[-1].breathing_rate > 0, 20)
    state = graph.states[-1]
    assert state.breathing_rate == pytest.approx(15.0, abs=0.05)
    assert state.tidal_amplitude == pytest.approx(1.0, abs=0.01) and state.quality == 0
    for _ in range(24):  # deeper breathing against the ADC rails
        assert graph.send_belt(np.clip(5.0 + 2.5 * (tidal(CHUNK / FS, graph.sample) - 5.0), 3.5, 6.5))
    assert graph.ros.spin_until(lambda: graph.states[-1].quality & BreathingState.QUALITY_CLIPPED, 20)
    diagnostics = graph.node.diagnostics
    assert 'belt.clipped' in diagnostics.tracker.problems
    values = {v.key: v.value for v in diagnostics.status().values}
    assert values['quality'] == 'clipped' and values['breathing_rate_per_min'] != ''
    assert values['criterion'] == 'voluntary' and values['baseline'].startswith('baseline of')
