"""ikns_node with real rclpy messages: calibration from phase markers, decoding, bad input."""

import math
import time

import numpy as np
import pytest
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from ikns_node.core import simulation as sim
from ikns_node.core.arm_model import HUMAN_ARM_JOINTS, HumanArmModel
from ikns_node.core.calibration import calibrate
from ikns_node.core.calibration_io import save_ikns
from ikns_node.ikns_node import EknsNode, IknsNode, decoder_node
from srl_common import qos
from srl_common.calibration_files import save_calibration
from srl_common.conversions import command_arrays, set_stamp, stamp_to_nanoseconds, to_float64_sequence
from srl_common.node_main import ConfigurationError
from srl_interfaces.msg import CalibrationPhase, SrlCommand
from srl_interfaces.srv import ComputeCalibration, LoadCalibration, StartCalibration, StopCalibration

START_NS = 1_000_000_000_000


@pytest.fixture(scope='module')
def arm():
    return HumanArmModel()


@pytest.fixture(scope='module')
def short_calibration(arm):
    """A 1 s-per-point simulated calibration session (10 points, 100 Hz)."""
    return sim.simulate_calibration(arm, duration=1.0, seed=5)


@pytest.fixture(scope='module')
def trial(arm):
    def path(t):
        return sim.BOX_CENTRE + np.array([0.03 * np.sin(0.8 * t), 0.04 * np.sin(0.5 * t), 0.0])

    return sim.simulate_trial(arm, path, lambda t: 0.35 * np.sin(2 * np.pi * 0.5 * t), 2.5)


@pytest.fixture
def calibration_file(tmp_path, arm, short_calibration):
    rec = short_calibration
    calibration = calibrate(rec.positions, rec.velocities, rec.hand_positions, arm.joint_names,
                            arm_parameters=arm.parameters.as_dict(), source='test')
    return str(save_ikns(tmp_path / 'ikns.npz', calibration))


class Harness:
    """The node under test on the test node's executor, plus the test's publishers."""

    def __init__(self, ros_node, **parameters):
        self.ros = ros_node
        overrides = [Parameter('autostart', value=False)] + [
            Parameter(k, value=v) for k, v in parameters.items()]
        node_class = EknsNode if parameters.get('mode') == 'ekns' else IknsNode
        self.node = node_class(context=ros_node.context, parameter_overrides=overrides)
        ros_node.executor.add_node(self.node)
        test = ros_node.node
        topic = 'human/foot_joint_states' if parameters.get('mode') == 'ekns' else 'human/joint_states'
        self.joints = test.create_publisher(JointState, topic, qos.SENSOR_PUBLICATION)
        self.phases = test.create_publisher(CalibrationPhase, 'srl/calibration/phase', qos.CALIBRATION_PHASE)
        self.commands = []
        test.create_subscription(SrlCommand, 'srl/command', self.commands.append, qos.COMMAND)

    def start(self):
        assert self.node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert self.node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        assert self.ros.spin_until(lambda: self.node.count_subscribers('/human/joint_states') > 0
                                   or self.node.count_subscribers('/human/foot_joint_states') > 0)
        assert self.ros.wait_for_subscriber('/srl/command')

    def send(self, stamp_ns, names, positions, velocities=()):
        msg = JointState(name=list(names))
        set_stamp(msg.header.stamp, stamp_ns)
        msg.position = to_float64_sequence(positions)
        msg.velocity = to_float64_sequence(velocities)
        received = self.node.samples_received
        self.joints.publish(msg)
        assert self.ros.spin_until(lambda: self.node.samples_received > received, 20.0)

    def marker(self, stamp_ns, hmi, phase, event, index=0, repetition=0):
        msg = CalibrationPhase(hmi=hmi, phase=phase, event=event, index=index, repetition=repetition)
        set_stamp(msg.header.stamp, stamp_ns)
        self.phases.publish(msg)

    def call(self, srv_type, name, request):
        client = self.ros.node.create_client(srv_type, f'{self.node.get_fully_qualified_name()}/{name}')
        assert client.wait_for_service(timeout_sec=5.0)
        future = client.call_async(request)
        assert self.ros.spin_until(future.done, 10.0)
        return future.result()

    def stop(self):
        self.ros.executor.remove_node(self.node)
        self.node.destroy_node()


def _stamp(index):
    return START_NS + index * 10_000_000


def _replay_calibration(harness, recording):
    for point in range(10):
        rows = np.flatnonzero(recording.point == point)
        harness.marker(_stamp(rows[0]), 'ikns', 'point', CalibrationPhase.EVENT_BEGIN, index=point)
        for row in rows:
            harness.send(_stamp(row), HUMAN_ARM_JOINTS, recording.positions[row], recording.velocities[row])
        harness.marker(_stamp(rows[-1]), 'ikns', 'point', CalibrationPhase.EVENT_END, index=point)
    return len(recording.point)


def _values_by_stamp(commands):
    return {stamp_to_nanoseconds(c.header.stamp): c for c in commands}


def test_calibration_replayed_through_phase_markers_then_decoding_then_deactivate(
        ros_node, tmp_path, short_calibration, trial):
    output = tmp_path / 'computed.npz'
    harness = Harness(ros_node, calibration_file=str(output))
    harness.start()
    end = _replay_calibration(harness, short_calibration)
    assert all(not c.valid for c in harness.commands)  # uncalibrated: hold
    # Decoding trial (joint names shuffled: matched by name). Calibration computes itself
    # on the first sample after the last END marker, then commands become valid.
    order = np.random.default_rng(0).permutation(7)
    names = [HUMAN_ARM_JOINTS[i] for i in order]
    for k, (q, qdot) in enumerate(zip(trial.positions, trial.velocities, strict=True)):
        harness.send(_stamp(end + 100 + k), names, q[order], qdot[order])
    assert harness.ros.spin_until(lambda: _stamp(end + 99 + len(trial.time)) in _values_by_stamp(
        harness.commands))
    assert output.is_file() and harness.node.runner.decoder is not None
    assert harness.node.runner.session.points_recorded() == 10
    by_stamp = _values_by_stamp(harness.commands)
    decoded = [(by_stamp[_stamp(end + 100 + k)], trial.swivel[k]) for k in range(len(trial.time))]
    valid = [(c.values[0], swivel) for c, swivel in decoded if c.valid]
    assert len(valid) >= len(decoded) - 5
    for command, _ in decoded:
        command_arrays(command)  # well-formed, in range
        assert command.source == SrlCommand.SOURCE_IKNS and list(command.dof_names) == ['closure']
    values, swivels = np.array(valid).T
    assert abs(np.corrcoef(values, swivels)[0, 1]) > 0.9
    # Deactivate: one final invalid command, then silence.
    count = len(harness.commands)
    assert harness.node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
    assert harness.ros.spin_until(lambda: len(harness.commands) > count)
    assert not harness.commands[-1].valid
    count = len(harness.commands)
    harness.send(_stamp(end + 1000), HUMAN_ARM_JOINTS, trial.positions[0], trial.velocities[0])
    harness.ros.spin_for(0.2)
    assert len(harness.commands) == count
    harness.stop()


def test_bad_joint_states_leave_the_node_running_and_publishing_nothing_invalid(
        ros_node, calibration_file, trial):
    harness = Harness(ros_node, calibration_file=calibration_file, output_mapping='velocity')
    harness.start()
    q, qdot = trial.positions[0], trial.velocities[0]
    harness.send(_stamp(10), HUMAN_ARM_JOINTS, q, qdot)
    bad = [
        (HUMAN_ARM_JOINTS, np.where(np.arange(7) == 2, np.nan, q), qdot),       # NaN
        (HUMAN_ARM_JOINTS, q[:6], qdot),                                         # wrong length
        (('a', 'b', 'c', 'd', 'e', 'f', 'g'), q, qdot),                          # unknown names
        (HUMAN_ARM_JOINTS, q, np.full(7, np.inf)),                               # bad velocity
    ]
    for k, (names, positions, velocities) in enumerate(bad):
        harness.send(_stamp(20 + k), names, positions, velocities)
    harness.send(_stamp(5), HUMAN_ARM_JOINTS, q, qdot)                           # time backwards
    harness.send(_stamp(40), HUMAN_ARM_JOINTS, q, qdot)
    assert harness.ros.spin_until(lambda: _stamp(40) in _values_by_stamp(harness.commands))
    # One command per message, in order: decoded, five holds (valid = false), decoded.
    assert [c.valid for c in harness.commands] == [True] + [False] * 5 + [True]
    for command in harness.commands:
        _modes, values = command_arrays(command)
        assert np.isfinite(values).all()
        assert command.valid or values[0] == 0.0  # hold = zero velocity
    causes = harness.node.diagnostics.tracker.total
    for cause in ('non_finite', 'length', 'missing_joint', 'velocity_non_finite', 'time_backwards'):
        assert causes.get(cause, 0) >= 1, cause
    assert harness.node.diagnostics.status().level == bytes([1])  # WARN: problems, still decoding
    harness.stop()


def test_kalman_velocities_when_the_source_sends_none(ros_node, tmp_path, arm, short_calibration):
    harness = Harness(ros_node, calibration_file=str(tmp_path / 'kf.npz'), auto_compute=False)
    harness.start()
    response = harness.call(StartCalibration, 'start_calibration',
                            StartCalibration.Request(session_label='kf'))
    assert response.success and 'point' in response.summary
    rec = short_calibration
    for row in range(len(rec.time)):
        # 1 s between points (moving to the next one is not recorded): the filter restarts.
        harness.send(_stamp(row + 100 * rec.point[row]), HUMAN_ARM_JOINTS, rec.positions[row])
    stopped = harness.call(StopCalibration, 'stop_calibration', StopCalibration.Request())
    assert stopped.success and f'samples: {len(rec.time)}' in stopped.summary
    computed = harness.call(ComputeCalibration, 'compute_calibration', ComputeCalibration.Request())
    assert computed.success, computed.message
    assert computed.calibration_path.endswith('kf.npz') and 'explained_variance' in computed.summary
    # Without phase markers every sample counts; the Kalman-filtered velocities still find
    # the null space at every cluster.
    calibration = harness.node.runner.decoder.calibration
    for centroid, direction in zip(calibration.centroids, calibration.null_space_direction, strict=True):
        nearest = int(np.argmin(np.sum((rec.hand_positions - centroid) ** 2, axis=1)))
        assert abs(direction @ arm.null_space_direction(rec.positions[nearest])) > 0.95
    harness.stop()


def test_calibration_services_refuse_with_what_to_do(ros_node, tmp_path, calibration_file):
    harness = Harness(ros_node)
    harness.start()
    computed = harness.call(ComputeCalibration, 'compute_calibration', ComputeCalibration.Request())
    assert not computed.success and 'StartCalibration' in computed.message
    assert computed.calibration_path == ''
    other = save_calibration(tmp_path / 'emg.npz', 'emg', 1, {}, {'W': np.ones(3)})
    loaded = harness.call(LoadCalibration, 'load_calibration', LoadCalibration.Request(path=str(other)))
    assert not loaded.success and "'emg' calibration" in loaded.message
    assert harness.node.runner.decoder is None
    loaded = harness.call(LoadCalibration, 'load_calibration', LoadCalibration.Request(path=calibration_file))
    assert loaded.success and 'clusters: 10' in loaded.summary
    assert harness.node.runner.decoder is not None
    harness.stop()


def test_configure_refuses_a_calibration_of_another_schema(ros_node, tmp_path):
    other = save_calibration(tmp_path / 'emg.npz', 'emg', 1, {}, {'W': np.ones(3)})
    harness = Harness(ros_node, calibration_file=str(other))
    assert harness.node.trigger_configure() == TransitionCallbackReturn.FAILURE
    # The failed configure released what it had made: no subscription or service is left.
    assert harness.node.count_subscribers('/human/joint_states') == 0
    assert harness.node.command_publisher is None and harness.node.diagnostics is None
    harness.stop()


def test_cleanup_releases_every_entity_and_configure_makes_them_again(ros_node, calibration_file, trial):
    harness = Harness(ros_node, calibration_file=calibration_file)
    harness.start()
    assert harness.node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
    assert harness.node.trigger_cleanup() == TransitionCallbackReturn.SUCCESS
    assert ros_node.spin_until(lambda: harness.node.count_subscribers('/human/joint_states') == 0)
    assert not any(name.startswith('/ikns_node/') and 'calibration' in name
                   for name, _ in harness.node.get_service_names_and_types_by_node('ikns_node', '/'))
    harness.start()  # configured and active again: decodes as before
    harness.send(_stamp(0), HUMAN_ARM_JOINTS, trial.positions[0], trial.velocities[0])
    assert ros_node.spin_until(lambda: _stamp(0) in _values_by_stamp(harness.commands))
    assert _values_by_stamp(harness.commands)[_stamp(0)].valid
    harness.stop()


def test_ekns_mode_calibrates_from_ten_repetitions_and_applies_eq4(ros_node, tmp_path):
    harness = Harness(ros_node, mode='ekns', output_mapping='velocity', foot_joint='ankle',
                      calibration_file=str(tmp_path / 'ekns.npz'))
    harness.start()
    peaks = np.linspace(0.30, 0.39, 10)
    index = 0
    for repetition, peak in enumerate(peaks):
        angles = peak * np.sin(np.linspace(0.0, np.pi, 31))  # the peak is sampled
        harness.marker(_stamp(index), 'ekns', 'max_dorsiflexion', CalibrationPhase.EVENT_BEGIN,
                       repetition=repetition)
        for angle in angles:
            harness.send(_stamp(index), ['knee', 'ankle'], [0.1, angle])
            index += 1
        harness.marker(_stamp(index - 1), 'ekns', 'max_dorsiflexion', CalibrationPhase.EVENT_END,
                       repetition=repetition)
        index += 20
    theta_hat = peaks.mean()
    probe = [0.25 * theta_hat, 0.5 * theta_hat, 2.0 * theta_hat]
    calibrated_at = None  # the sample on whose arrival the calibration was computed
    for k in range(60):
        harness.send(_stamp(index + k), ['knee', 'ankle'], [0.1, probe[k % 3]])
        if calibrated_at is None and harness.node.runner.calibration is not None:
            calibrated_at = k
        if calibrated_at is not None and k >= calibrated_at + 3:
            break
    assert harness.node.runner.calibration is not None
    assert harness.node.runner.calibration.mean_maximum == pytest.approx(theta_hat, rel=1e-3)
    last = index + k
    assert harness.ros.spin_until(lambda: _stamp(last) in _values_by_stamp(harness.commands))
    by_stamp = _values_by_stamp(harness.commands)
    expected = {0: 2 * 0.25 - 1, 1: 0.0, 2: 1.0}  # velocity = 2 f - 1
    checked = 0
    for j in range(k - 2, k + 1):
        command = by_stamp[_stamp(index + j)]
        assert command.valid and command.source == SrlCommand.SOURCE_EKNS
        assert math.isclose(command.values[0], expected[j % 3], abs_tol=1e-9)
        checked += 1
    assert checked == 3
    assert (tmp_path / 'ekns.npz').is_file()
    harness.stop()


@pytest.mark.graph
def test_installed_executable_decodes_with_a_calibration_file(ros_node, node_process, calibration_file,
                                                              trial):
    commands = []
    ros_node.node.create_subscription(SrlCommand, '/srl/command', commands.append, qos.COMMAND)
    publisher = ros_node.node.create_publisher(JointState, '/human/joint_states', qos.SENSOR_PUBLICATION)
    from ament_index_python.packages import get_package_share_directory

    config = f"{get_package_share_directory('ikns_node')}/config/ikns.yaml"  # the installed defaults
    node_process('ikns_node', 'ikns_node', params_file=config,
                 parameters={'calibration_file': calibration_file, 'output_mapping': 'orientation'})
    assert ros_node.spin_until(lambda: ros_node.node.count_subscribers('/human/joint_states') > 0, 20.0)
    assert ros_node.wait_for_publisher('/srl/command')

    # Bad messages first: the process must keep running (teardown requires exit code 0).
    for k, (names, positions) in enumerate([(HUMAN_ARM_JOINTS, np.full(7, np.nan)),
                                            (HUMAN_ARM_JOINTS[:3], trial.positions[0][:3]),
                                            (['x'] * 7, trial.positions[0])]):
        msg = JointState(name=list(names))
        set_stamp(msg.header.stamp, _stamp(k))
        msg.position = to_float64_sequence(positions)
        publisher.publish(msg)

    def send_until_valid(timeout_s=60.0):
        """The trial, again and again (stamps rising), until a valid command: a process on a
        loaded machine may take a while to match and decode (a wait, not a bound on speed)."""
        deadline = time.monotonic() + timeout_s
        k = 3
        while time.monotonic() < deadline:
            row = 3 + (k - 3) % (len(trial.time) - 3)
            msg = JointState(name=list(HUMAN_ARM_JOINTS))
            set_stamp(msg.header.stamp, _stamp(k))
            msg.position = to_float64_sequence(trial.positions[row])
            msg.velocity = to_float64_sequence(trial.velocities[row])
            publisher.publish(msg)
            k += 1
            if ros_node.spin_until(lambda: any(c.valid for c in commands), 0.02):
                return True
        return False

    assert send_until_valid()
    command = next(c for c in commands if c.valid)
    assert list(command.dof_names) == ['orientation'] and 0.0 <= command.values[0] <= 1.0
    assert all(np.isfinite(c.values).all() for c in commands)


def test_stale_input_invalidates_the_command_and_diagnostics_report_it(ros_node, calibration_file, trial):
    from diagnostic_msgs.msg import DiagnosticArray

    statuses = []
    ros_node.node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: statuses.extend(m.status),
                                      qos.DIAGNOSTICS)
    harness = Harness(ros_node, calibration_file=calibration_file, input_timeout=0.1)
    harness.start()
    harness.send(_stamp(0), HUMAN_ARM_JOINTS, trial.positions[0], trial.velocities[0])
    assert harness.ros.spin_until(lambda: len(harness.commands) >= 2, 20.0)
    first, held = harness.commands[:2]
    assert first.valid and not held.valid
    assert stamp_to_nanoseconds(held.header.stamp) == _stamp(0)
    assert harness.node.diagnostics.tracker.total.get('stale_input') == 1

    def reported():
        values = [{kv.key: kv.value for kv in s.values} for s in statuses if s.name == '/ikns_node']
        return any(v.get('calibration_loaded') == 'True' and 'clipped_fraction' in v
                   and 'input_rate_hz' in v and v.get('count.stale_input') == '1' for v in values)

    assert harness.ros.spin_until(reported, 20.0)
    harness.stop()


def test_hand_pose_topic_is_required_when_selected(ros_node, calibration_file, arm, trial):
    from geometry_msgs.msg import PoseStamped

    harness = Harness(ros_node, calibration_file=calibration_file, use_hand_pose=True)
    poses = ros_node.node.create_publisher(PoseStamped, 'human/hand_pose', qos.SENSOR_PUBLICATION)
    harness.start()
    q = trial.positions[0]
    harness.send(_stamp(0), HUMAN_ARM_JOINTS, q, trial.velocities[0])
    assert harness.ros.spin_until(lambda: len(harness.commands) == 1)
    assert not harness.commands[0].valid
    assert harness.node.diagnostics.tracker.total.get('hand_pose_stale') == 1
    pose = PoseStamped()
    set_stamp(pose.header.stamp, _stamp(1))
    pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = arm.hand_position(q)
    poses.publish(pose)
    assert harness.ros.spin_until(lambda: harness.node.runner.hand is not None)
    harness.send(_stamp(1), HUMAN_ARM_JOINTS, q, trial.velocities[0])
    assert harness.ros.spin_until(lambda: len(harness.commands) == 2)
    assert harness.commands[1].valid
    harness.stop()


@pytest.mark.graph
@pytest.mark.parametrize(('parameters', 'words'), [
    ({'rho': 5.0}, 'rho'),
    ({'joint_names': ['a', 'b', 'c']}, 'list one name per joint'),
])
def test_executable_refuses_bad_parameters_with_exit_code_2(tmp_path, parameters, words):
    from srl_common.processes import NodeProcess, executable_path, ros_args

    process = NodeProcess([str(executable_path('ikns_node', 'ikns_node')), *ros_args(parameters)],
                          tmp_path)
    assert process.wait(20.0) == 2
    assert words in process.output()


def test_the_executable_picks_the_node_by_mode(ros_context):
    for mode, node_class in (('ikns', IknsNode), ('ekns', EknsNode)):
        node = decoder_node(context=ros_context, parameter_overrides=[Parameter('autostart', value=False),
                                                                      Parameter('mode', value=mode)])
        # The executable's node keeps its name (parameter file section, services) in both modes.
        assert type(node) is node_class and node.get_name() == 'ikns_node'
        node.destroy_node()
    with pytest.raises(ConfigurationError, match="set mode to 'ikns'"):
        IknsNode(context=ros_context, parameter_overrides=[Parameter('mode', value='ekns')])


class RecordingLogger:
    """The node's logger, recording each line (level, text) before passing it on (one call site
    per severity, as rclpy requires)."""

    def __init__(self, logger):
        self.logger, self.lines = logger, []
        self.name = logger.name  # srl_common.node_log.NodeLog logs under the node's logger name

    def error(self, text):
        self.lines.append(('error', text))
        self.logger.error(text)

    def warning(self, text):
        self.lines.append(('warning', text))
        self.logger.warning(text)

    def info(self, text):
        self.lines.append(('info', text))
        self.logger.info(text)


@pytest.mark.parametrize('damage', ['truncated', 'empty', 'text'])
def test_configure_fails_on_a_damaged_calibration_file_saying_so_in_the_log_and_diagnostics(
        ros_node, tmp_path, calibration_file, damage):
    from diagnostic_msgs.msg import DiagnosticArray

    good = open(calibration_file, 'rb').read()
    path = tmp_path / f'{damage}.npz'
    path.write_bytes({'truncated': good[:len(good) // 2], 'empty': b'', 'text': b'W: [1, 2]\n'}[damage])
    statuses = []
    ros_node.node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: statuses.extend(m.status),
                                      qos.DIAGNOSTICS)
    harness = Harness(ros_node, calibration_file=str(path))
    logger = RecordingLogger(harness.node.get_logger())
    harness.node.get_logger = lambda: logger
    assert harness.node.trigger_configure() == TransitionCallbackReturn.FAILURE
    assert harness.node.count_subscribers('/human/joint_states') == 0 and harness.node.diagnostics is None
    ((level, text),) = logger.lines
    assert level == 'error' and text.startswith('cannot configure: ') and str(path) in text
    assert 'is not a valid calibration' in text and 're-run the calibration' in text
    status = harness.node.configure_failure.status()
    assert status.level == bytes([2]) and str(path) in status.message and 'not configured' in status.message
    assert {kv.key: kv.value for kv in status.values}['calibration_file'] == str(path)
    # The same status over DDS (the reporter publishes every second while the node is unconfigured).
    assert ros_node.spin_until(lambda: any(s.name == '/ikns_node' and s.message == status.message
                                           for s in statuses), 10.0)
    assert 'no calibration loaded' not in status.message
    # A good file and configure again: configured, the failure report gone.
    path.write_bytes(good)
    assert harness.node.trigger_configure() == TransitionCallbackReturn.SUCCESS, logger.lines
    assert harness.node.trigger_activate() == TransitionCallbackReturn.SUCCESS
    assert harness.node.configure_failure is None and harness.node.runner.calibrated
    harness.stop()


def test_load_calibration_service_refuses_a_truncated_file_and_the_node_keeps_running(
        ros_node, tmp_path, calibration_file):
    good = open(calibration_file, 'rb').read()
    path = tmp_path / 'cut.npz'
    path.write_bytes(good[:len(good) // 3])
    harness = Harness(ros_node)
    harness.start()
    loaded = harness.call(LoadCalibration, 'load_calibration', LoadCalibration.Request(path=str(path)))
    assert not loaded.success and 'is not a valid calibration' in loaded.message
    loaded = harness.call(LoadCalibration, 'load_calibration', LoadCalibration.Request(path=calibration_file))
    assert loaded.success
    harness.stop()
