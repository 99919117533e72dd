"""vibrotactile_node with real rclpy messages: in-process (lifecycle, encodings, bad input,
contacts, catch trials, range calibration, configure refusals) and as its installed executable.
Exact equality with the offline core: test_vibrotactile_offline_live.py."""

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_share_directory
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from srl_common import qos
from srl_common.conversions import stamp_to_nanoseconds, stamp_to_seconds
from srl_common.node_main import ConfigurationError
from srl_interfaces.msg import ContactEvent, HapticDisplayCommand, VibrationEvent, VibrotactileCommand
from srl_interfaces.srv import ComputeCalibration, LoadCalibration, StartCalibration, StopCalibration
from vibrotactile_node.core.range_calibration import load_ranges, save_ranges
from vibrotactile_node.core.vipro import EncodingRanges
from vibrotactile_node.vibrotactile_node import VibrotactileNode

PANDA_JOINTS = [f'panda_joint{i}' for i in range(1, 8)]


class Harness:
    """The node under test in the test node's context, plus publishers and recorders."""

    def __init__(self, ros_node, **overrides):
        self.ros = ros_node
        self.node = VibrotactileNode(context=ros_node.context, parameter_overrides=[
            Parameter(name, value=value) for name, value in overrides.items()])
        ros_node.executor.add_node(self.node)
        test = ros_node.node
        self.vibrotactile, self.display, self.diagnostics = [], [], []
        test.create_subscription(VibrotactileCommand, 'feedback/vibrotactile',
                                 self.vibrotactile.append, qos.COMMAND)
        test.create_subscription(HapticDisplayCommand, 'feedback/haptic_display',
                                 self.display.append, qos.COMMAND)
        test.create_subscription(DiagnosticArray, '/diagnostics', lambda m: self.diagnostics.extend(
            s for s in m.status if s.name == '/vibrotactile_node'), qos.DIAGNOSTICS)
        self.pose_pub = test.create_publisher(PoseStamped, 'robot/end_effector', qos.SENSOR_PUBLICATION)
        self.joint_pub = test.create_publisher(JointState, 'robot/joint_states', qos.SENSOR_PUBLICATION)
        self.contact_pub = test.create_publisher(ContactEvent, 'robot/contacts', qos.COMMAND)
        self.pose = None
        self.joint_state = None
        test.create_timer(0.02, self._publish_state)
        vipro = overrides.get('publish_vipro', True)
        assert ros_node.spin_until(lambda: self.display and (self.vibrotactile or not vipro)), \
            'node not publishing'

    def _publish_state(self):
        stamp = self.ros.node.get_clock().now().to_msg()
        if self.pose is not None:
            self.pose.header.stamp = stamp
            self.pose_pub.publish(self.pose)
        if self.joint_state is not None:
            self.joint_state.header.stamp = stamp
            self.joint_pub.publish(self.joint_state)

    def set_pose(self, x, y, z=0.3):
        pose = PoseStamped()
        pose.header.frame_id = 'panda_link0'
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = x, y, z
        self.pose = pose

    def duty_becomes(self, expected, timeout=20.0):
        def match():
            return self.vibrotactile and np.allclose(self.vibrotactile[-1].duty_cycles, expected,
                                                     atol=1e-9)
        return self.ros.spin_until(match, timeout)

    def diagnosed(self, cause):
        return self.ros.spin_until(lambda: self.diagnostics and any(
            v.key == f'count.{cause}' for v in self.diagnostics[-1].values), 20.0)

    def close(self):
        self.ros.executor.remove_node(self.node)
        self.node.destroy_node()


@pytest.fixture
def harness(ros_node):
    made = []

    def make(**overrides):
        made.append(Harness(ros_node, **overrides))
        return made[-1]

    yield make
    for h in made:
        h.close()


def test_kinematic_encoding_and_tactor_from_end_effector_pose(harness):
    h = harness()
    first = h.vibrotactile[-1]
    assert list(first.motor_ids) == ['1A', '1B', '2A', '2B']
    assert (first.pwm_period, first.supply_voltage, first.catch_trial) == (1e-3, 3.6, False)
    np.testing.assert_array_equal(first.duty_cycles, np.zeros(4))  # no robot state yet
    h.set_pose(0.65, -0.25)  # workspace corner: 1A and 2B saturated
    assert h.duty_becomes([0.85, 0.0, 0.0, 0.85])
    distance = math.hypot(0.15, 0.25) / 0.4
    assert h.ros.spin_until(lambda: h.display[-1].tactor_angle == pytest.approx(
        math.radians(10 + 70 * distance)))
    h.set_pose(0.5, 0.0)
    assert h.duty_becomes(np.zeros(4))
    assert h.ros.spin_until(lambda: h.display[-1].tactor_angle == pytest.approx(math.radians(10)))


def test_nan_pose_turns_motors_and_tactor_off_and_node_keeps_running(harness):
    h = harness(stale_ramp_time=0.2)
    h.set_pose(0.35, 0.25)
    assert h.duty_becomes([0.0, 0.85, 0.85, 0.0])
    h.set_pose(math.nan, 0.25)
    assert h.duty_becomes(np.zeros(4))
    assert h.ros.spin_until(lambda: h.display[-1].tactor_angle == pytest.approx(math.radians(10)))
    assert h.diagnosed('end_effector.non_finite_pose')
    h.set_pose(0.35, 0.25)  # valid again: feedback resumes
    assert h.duty_becomes([0.0, 0.85, 0.85, 0.0])


def test_dynamic_encoding_reads_j2_j4_efforts_by_name_and_survives_bad_efforts(harness):
    h = harness(encoding='dynamic', stale_ramp_time=0.2)
    efforts = dict.fromkeys(PANDA_JOINTS, 0.0)
    efforts.update(panda_joint2=-5.0, panda_joint4=10.0)  # J2 at its maximum, J4 at its centre
    names = list(reversed(PANDA_JOINTS))
    h.joint_state = JointState(name=names, position=[0.0] * 7, effort=[efforts[n] for n in names])
    assert h.duty_becomes([0.85, 0.0, 0.0, 0.0])
    h.joint_state = JointState(name=names, position=[0.0] * 7,
                               effort=[math.nan if n == 'panda_joint4' else 1.0 for n in names])
    assert h.duty_becomes(np.zeros(4))
    assert h.diagnosed('joint_states.non_finite')
    h.joint_state = JointState(name=names, position=[0.0] * 7)  # no efforts at all
    assert h.diagnosed('joint_states.missing_effort')
    assert h.duty_becomes(np.zeros(4))
    count = len(h.vibrotactile)
    assert h.ros.spin_until(lambda: len(h.vibrotactile) > count + 10)  # still running
    assert all(np.isfinite(m.duty_cycles).all() for m in h.vibrotactile)


def test_stale_robot_state_ramps_motors_to_zero(harness):
    # A 1 s ramp (the node's ticks inside it, even on a loaded machine), a 0.5 s timeout (poses
    # every 20 ms keep it fresh until they stop).
    h = harness(input_timeout=0.5, stale_ramp_time=1.0)
    h.set_pose(0.65, 0.0)
    assert h.duty_becomes([0.85, 0.0, 0.0, 0.0])
    count = len(h.vibrotactile)
    h.pose = None  # the robot stops publishing
    assert h.duty_becomes(np.zeros(4))
    ramp = [m.duty_cycles[0] for m in h.vibrotactile[count:]]
    assert any(0.0 < d < 0.85 for d in ramp)  # ramped, not cut
    assert all(b <= a + 1e-12 for a, b in itertools.pairwise(ramp))  # down only
    assert h.diagnosed('stale_input.end_effector')


def test_contact_events_pulse_left_on_make_and_right_on_break(harness):
    h = harness()
    assert h.ros.spin_until(lambda: h.contact_pub.get_subscription_count() > 0)
    event = ContactEvent(kind=ContactEvent.KIND_MAKE, object_type=ContactEvent.OBJECT_TARGET)
    event.header.stamp = h.ros.node.get_clock().now().to_msg()
    h.contact_pub.publish(event)
    assert h.ros.spin_until(lambda: h.display[-1].left_intensity == 1.0)
    pulses = [e for m in h.display for e in m.events]
    assert len(pulses) == 1 and pulses[0].motor == VibrationEvent.MOTOR_LEFT
    assert pulses[0].duration == 0.25 and pulses[0].start == event.header.stamp
    assert h.ros.spin_until(lambda: h.display[-1].left_intensity == 0.0, 2.0)
    on = [stamp_to_seconds(m.header.stamp) for m in h.display if m.left_intensity > 0]
    assert max(on) - stamp_to_seconds(event.header.stamp) < 0.25
    event = ContactEvent(kind=ContactEvent.KIND_BREAK, object_type=ContactEvent.OBJECT_NATURAL_ARM)
    event.header.stamp = h.ros.node.get_clock().now().to_msg()
    h.contact_pub.publish(event)
    assert h.ros.spin_until(lambda: h.display[-1].right_intensity == 0.4)
    assert h.display[-1].left_intensity == 0.0


def test_catch_trial_parameter_plays_a_flagged_pattern(harness):
    h = harness(catch_trial_frequency=2.0)
    h.set_pose(0.5, 0.0)  # the encoding alone would keep every motor off
    assert h.duty_becomes(np.zeros(4))
    assert h.node.set_parameters([Parameter('catch_trial', value=True)])[0].successful
    assert h.ros.spin_until(lambda: h.vibrotactile[-1].catch_trial
                            and max(h.vibrotactile[-1].duty_cycles) > 0.25)
    assert h.node.set_parameters([Parameter('catch_trial', value=False)])[0].successful
    assert h.ros.spin_until(lambda: not h.vibrotactile[-1].catch_trial)
    assert h.duty_becomes(np.zeros(4))


def test_catch_trial_topic_starts_and_ends_catch_trials_as_a_session_marks_them(harness):
    h = harness(catch_trial_frequency=2.0)
    h.set_pose(0.5, 0.0)
    assert h.duty_becomes(np.zeros(4))
    publisher = h.ros.node.create_publisher(Bool, 'feedback/catch_trial', qos.COMMAND)
    assert h.ros.spin_until(lambda: publisher.get_subscription_count() > 0)
    publisher.publish(Bool(data=True))
    assert h.ros.spin_until(lambda: h.vibrotactile[-1].catch_trial
                            and max(h.vibrotactile[-1].duty_cycles) > 0.25)
    publisher.publish(Bool(data=False))
    assert h.ros.spin_until(lambda: not h.vibrotactile[-1].catch_trial)
    assert h.duty_becomes(np.zeros(4))
    assert h.node.runner.feedback.catch_trial_count == 1


def test_a_display_only_node_drives_the_tactor_from_a_joint_and_publishes_no_vipro(ros_node, harness):
    h = harness(publish_vipro=False, tactor_joint='xra_extension', range_of_motion=0.4)
    h.joint_state = JointState(name=['xra_rotation', 'xra_extension'], position=[0.3, 0.1])
    h.set_pose(3.0, 3.0)  # far from rest_position: the tactor ignores it
    assert h.ros.spin_until(lambda: h.display[-1].tactor_angle == pytest.approx(math.radians(10 + 70 * 0.25)))
    assert ros_node.node.count_publishers('feedback/vibrotactile') == 0
    assert ros_node.node.count_publishers('feedback/haptic_display') == 1


def call(ros_node, node, srv_type, name, **fields):
    client = ros_node.node.create_client(srv_type, f'/vibrotactile_node/{name}')
    assert ros_node.spin_until(client.service_is_ready)
    future = client.call_async(srv_type.Request(**fields))
    assert ros_node.spin_until(future.done)
    return future.result()


def test_range_calibration_run_learns_saves_and_uses_the_ranges(harness, tmp_path):
    h = harness()
    assert call(h.ros, h.node, StartCalibration, 'start_calibration').success
    for x, y in [(0.4, -0.1), (0.6, 0.2), (0.45, 0.0)]:
        h.set_pose(x, y)
        count = len(h.vibrotactile)
        assert h.ros.spin_until(lambda c=count: len(h.vibrotactile) > c + 10)
    assert call(h.ros, h.node, StopCalibration, 'stop_calibration').success
    path = tmp_path / 'ranges.npz'
    result = call(h.ros, h.node, ComputeCalibration, 'compute_calibration', output_path=str(path))
    assert result.success, result.message
    ranges = load_ranges(path, 'kinematic', ['x', 'y'])
    np.testing.assert_allclose(ranges.minimum, [0.4, -0.1])
    np.testing.assert_allclose(ranges.maximum, [0.6, 0.2])
    h.set_pose(0.6, -0.1)  # the learned extremes now saturate 1A and 2B
    assert h.duty_becomes([0.85, 0.0, 0.0, 0.85])


def test_bad_configuration_is_refused_at_start(ros_node):
    with pytest.raises(ConfigurationError, match='motor_ids'):
        VibrotactileNode(context=ros_node.context, parameter_overrides=[
            Parameter('motor_ids', value=['1A', '1B', '2A'])])
    with pytest.raises(ConfigurationError, match='minimum < centre < maximum'):
        VibrotactileNode(context=ros_node.context, parameter_overrides=[
            Parameter('encoding', value='dynamic'), Parameter('dynamic.centre', value=[0.0, 30.0])])


def test_a_range_file_that_cannot_be_loaded_fails_configure_with_a_message(ros_node, tmp_path, caplog):
    wrong = tmp_path / 'dynamic.npz'
    save_ranges(wrong, EncodingRanges.from_sequences([-1, -1], None, [1, 1]), 'dynamic',
                ['panda_joint2', 'panda_joint4'])
    for path, says in [(tmp_path / 'missing.npz', 'does not exist'), (wrong, 'calibrate again')]:
        node = VibrotactileNode(context=ros_node.context, parameter_overrides=[
            Parameter('autostart', value=False), Parameter('range_calibration_file', value=str(path))])
        logged = []
        node.get_logger().error = logged.append  # what the node logs on the failure
        try:
            assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
            assert len(logged) == 1 and says in logged[0] and 'range_calibration_file' in logged[0]
            assert node.runner is None and ros_node.node.count_publishers('feedback/vibrotactile') == 0
        finally:
            node.destroy_node()


def test_a_damaged_range_file_fails_configure_naming_the_file_in_the_log_and_diagnostics(ros_node, tmp_path):
    ranges = EncodingRanges.from_sequences([0.35, -0.25], None, [0.65, 0.25])
    good = save_ranges(tmp_path / 'good.npz', ranges, 'kinematic', ['x', 'y']).read_bytes()
    statuses = []
    ros_node.node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: statuses.extend(m.status),
                                      qos.DIAGNOSTICS)
    for name, data in {'truncated': good[:len(good) // 2], 'empty': b'', 'text': b'ranges: [1, 2]'}.items():
        path = tmp_path / f'{name}.npz'
        path.write_bytes(data)
        node = VibrotactileNode(context=ros_node.context, parameter_overrides=[
            Parameter('autostart', value=False), Parameter('range_calibration_file', value=str(path))])
        ros_node.executor.add_node(node)
        logged = []
        node.get_logger().error = logged.append
        try:
            assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
            assert len(logged) == 1 and str(path) in logged[0] and 'is not a valid calibration' in logged[0]
            assert 're-run the calibration' in logged[0]
            status = node.configure_failure.status()
            assert status.level == bytes([2]) and str(path) in status.message
            assert {kv.key: kv.value for kv in status.values}['range_calibration_file'] == str(path)
            assert ros_node.spin_until(lambda text=status.message: any(
                s.name == '/vibrotactile_node' and s.message == text for s in statuses), 10.0)
            path.write_bytes(good)  # repaired: configure again
            assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
            assert node.configure_failure is None
        finally:
            ros_node.executor.remove_node(node)
            node.destroy_node()


def test_load_calibration_service_uses_a_file_and_refuses_one_that_does_not_fit(harness, tmp_path):
    h = harness()
    good, wrong = tmp_path / 'good.npz', tmp_path / 'wrong.npz'
    save_ranges(good, EncodingRanges.from_sequences([0.6, -0.3], None, [0.7, -0.1]), 'kinematic', ['x', 'y'])
    save_ranges(wrong, EncodingRanges.from_sequences([-1, -1], None, [1, 1]), 'dynamic',
                ['panda_joint2', 'panda_joint4'])
    refused = call(h.ros, h.node, LoadCalibration, 'load_calibration', path=str(wrong))
    assert not refused.success and 'calibrate again' in refused.message
    loaded = call(h.ros, h.node, LoadCalibration, 'load_calibration', path=str(good))
    assert loaded.success and 'minimum' in loaded.summary
    h.set_pose(0.7, -0.3)  # the file's maximum x and minimum y: 1A and 2B saturate
    assert h.duty_becomes([0.85, 0.0, 0.0, 0.85])


@pytest.mark.graph
def test_executable_with_config_file_and_remapped_robot_topics(ros_node, node_process):
    config = Path(get_package_share_directory('vibrotactile_node')) / 'config' / 'vibrotactile.yaml'
    node_process('vibrotactile_node', 'vibrotactile_node', params_file=str(config),
                 remappings={'robot/end_effector': '/panda/end_effector',
                             'robot/joint_states': '/panda/joint_states',
                             'robot/contacts': '/panda/contacts'},
                 ready=lambda: ros_node.wait_for_node('/vibrotactile_node', timeout=0.5))
    received = []
    ros_node.node.create_subscription(VibrotactileCommand, '/feedback/vibrotactile',
                                      received.append, qos.COMMAND)
    publisher = ros_node.node.create_publisher(PoseStamped, '/panda/end_effector',
                                               qos.SENSOR_PUBLICATION)
    pose = PoseStamped()
    moving, count = [True], [0]

    def publish():
        # The task plane x-z: beyond the area's low x and high z (1B and 2A saturate), moving
        # 1 cm at every pose while ``moving`` (the config stops the motors when the robot stops).
        pose.header.stamp = ros_node.node.get_clock().now().to_msg()
        count[0] += 1
        step = 0.01 * (count[0] % 2) if moving[0] else 0.0
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = 0.34 - step, 0.0, 0.66 + step
        publisher.publish(pose)

    ros_node.node.create_timer(0.02, publish)
    assert ros_node.spin_until(lambda: received and np.allclose(
        received[-1].duty_cycles, [0.0, 0.85, 0.85, 0.0]), timeout=15)
    moving[0] = False
    assert ros_node.spin_until(lambda: np.allclose(received[-1].duty_cycles, 0.0), timeout=15)


def test_lifecycle_transitions_start_and_stop_publishing(ros_node):
    node = VibrotactileNode(context=ros_node.context,
                            parameter_overrides=[Parameter('autostart', value=False)])
    ros_node.executor.add_node(node)
    received = []
    ros_node.node.create_subscription(VibrotactileCommand, 'feedback/vibrotactile', received.append,
                                      qos.COMMAND)
    try:
        ros_node.spin_for(0.3)
        assert received == [] and ros_node.node.count_publishers('feedback/vibrotactile') == 0
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        ros_node.spin_for(0.2)
        assert received == []  # configured, inactive: nothing published
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        assert ros_node.spin_until(lambda: len(received) > 5)
        assert node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
        deactivated_ns = node.get_clock().now().nanoseconds
        ros_node.spin_for(0.3)
        # Commands still in flight may arrive; none was published after the deactivation.
        assert all(stamp_to_nanoseconds(m.header.stamp) <= deactivated_ns for m in received)
        count = len(received)
        assert node.trigger_cleanup() == TransitionCallbackReturn.SUCCESS
        assert ros_node.spin_until(lambda: ros_node.node.count_publishers('feedback/vibrotactile') == 0)
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        assert ros_node.spin_until(lambda: len(received) > count + 5)
    finally:
        ros_node.executor.remove_node(node)
        node.destroy_node()


def test_stamps_follow_sim_time(harness, ros_node):
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock

    clock_pub = ros_node.node.create_publisher(Clock, '/clock', 10)
    sim = {'ns': 1000 * 10**9}

    def tick():
        sim['ns'] += 10_000_000
        clock_pub.publish(Clock(clock=Time(sec=sim['ns'] // 10**9, nanosec=sim['ns'] % 10**9)))

    ros_node.node.create_timer(0.01, tick)
    h = harness(use_sim_time=True)
    assert ros_node.spin_until(lambda: stamp_to_seconds(h.vibrotactile[-1].header.stamp) > 1000.0)
    assert abs(stamp_to_seconds(h.vibrotactile[-1].header.stamp) - sim['ns'] * 1e-9) < 1.0
