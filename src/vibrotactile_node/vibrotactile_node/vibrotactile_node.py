"""Executable ``vibrotactile_node``: robot state to ViPro duty cycles and the chest display.

A lifecycle node (starts itself unless ``autostart:=false``). Subscribes ``robot/joint_states``
(efforts, for the dynamic encoding), ``robot/end_effector`` (pose, for the kinematic
encoding and the tactor) and ``robot/contacts`` (contact events, for the coin motors);
publishes ``feedback/vibrotactile`` and ``feedback/haptic_display`` at ``publish_rate``.
Range calibration: ``~/start_calibration``, ``~/stop_calibration``,
``~/compute_calibration`` (learn, save and use the ranges) and ``~/load_calibration``.
Catch trials: setting ``catch_trial`` true starts the next catch trial, false ends it.
"""

from __future__ import annotations

import math

import yaml
from geometry_msgs.msg import PoseStamped
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.time import Time
from sensor_msgs.msg import JointState

from srl_common import qos
from srl_common.calibration_files import CalibrationFileError
from srl_common.conversions import InvalidMessage, stamp_to_nanoseconds, to_float64_sequence
from srl_common.diagnostics import OK, WARN, DiagnosticsReporter
from srl_common.lifecycle import declare_autostart
from srl_common.node_main import ConfigurationError, main_for
from srl_common.parameters import ParameterSpec, declare_parameters
from srl_interfaces.msg import ContactEvent, HapticDisplayCommand, VibrationEvent, VibrotactileCommand
from srl_interfaces.srv import ComputeCalibration, LoadCalibration, StartCalibration, StopCalibration
from vibrotactile_node.range_calibration import RangeCalibrator, load_ranges, save_ranges
from vibrotactile_node.session import (
    END_EFFECTOR,
    JOINT_STATES,
    FeedbackSession,
    SettingsError,
    check_settings,
    encoded_quantities,
    ranges_from_settings,
)
from vibrotactile_node.vipro import PWM_PERIOD_S, SUPPLY_VOLTAGE_V, EncodingRanges, pair_motor_ids

NODE_NAME = 'vibrotactile_node'

SPECS = [
    ParameterSpec('publish_rate', 100.0, 'rate of both feedback commands', 'Hz', 1.0, 1000.0,
                  read_only=True),
    ParameterSpec('encoding', 'kinematic', 'robot state encoded by the ViPro pairs (seed 001 7.2.2)',
                  choices=('kinematic', 'dynamic'), read_only=True),
    ParameterSpec('motor_ids', ['1A', '1B', '2A', '2B'],
                  'motor ids, A then B of each pair (A: positive, B: negative values)', read_only=True),
    ParameterSpec('motor_locations', ['vastus lateralis', 'biceps femoris', 'gastrocnemius lateralis',
                                      'gastrocnemius medialis'],
                  'skin site of each motor id (seed 001 fig. 7.3)', read_only=True),
    ParameterSpec('kinematic.axes', ['x', 'y'], 'end-effector axis encoded by each pair (x, y, z)',
                  read_only=True),
    ParameterSpec('kinematic.minimum', [0.35, -0.25], 'lower end of each axis range', 'm',
                  read_only=True),
    ParameterSpec('kinematic.centre', [0.5, 0.0], 'centre of each axis range, both motors off',
                  'm', read_only=True),
    ParameterSpec('kinematic.maximum', [0.65, 0.25], 'upper end of each axis range', 'm',
                  read_only=True),
    ParameterSpec('dynamic.joints', ['panda_joint2', 'panda_joint4'],
                  'joint whose effort each pair encodes (matched by name)', read_only=True),
    ParameterSpec('dynamic.minimum', [-55.0, -5.0], 'lower end of each joint torque range', 'N m',
                  read_only=True),
    ParameterSpec('dynamic.centre', [-30.0, 10.0], 'centre of each torque range, both motors off',
                  'N m', read_only=True),
    ParameterSpec('dynamic.maximum', [-5.0, 25.0], 'upper end of each joint torque range', 'N m',
                  read_only=True),
    ParameterSpec('range_calibration_file', '',
                  'range calibration to load at start and write by compute_calibration (empty: '
                  'ranges from the parameters)', read_only=True),
    ParameterSpec('duty_cycle_min', 0.25, 'duty cycle just off the centre (fraction of T)',
                  minimum=0.0, maximum=1.0, read_only=True),
    ParameterSpec('duty_cycle_max', 0.85, 'duty cycle at the range ends (fraction of T)',
                  minimum=0.0, maximum=1.0, read_only=True),
    ParameterSpec('dead_band', 0.0, 'fraction of each half-range around the centre with both '
                  'motors off', minimum=0.0, maximum=0.99, read_only=True),
    ParameterSpec('pwm_period', PWM_PERIOD_S, 'PWM period T of the board (eq. 7.1)', 's',
                  1e-6, 1.0, read_only=True),
    ParameterSpec('supply_voltage', SUPPLY_VOLTAGE_V, 'maximal motor supply voltage V_A (eq. 7.1)',
                  'V', 0.1, 24.0, read_only=True),
    ParameterSpec('duty_cycle_rate_limit', 10.0, 'largest change of a duty cycle per second',
                  '1/s', 0.01, 1e4, read_only=True),
    ParameterSpec('stale_timeout', 0.2, 'robot state older than this is stale', 's', 0.001, 60.0,
                  read_only=True),
    ParameterSpec('stale_ramp_time', 0.5, 'time to ramp the motors to zero on stale or invalid '
                  'input', 's', 0.001, 60.0, read_only=True),
    ParameterSpec('catch_trial', False, 'true plays the next catch trial (non-informative '
                  'sinusoid with random phase), false returns to the encoding'),
    ParameterSpec('catch_trial_seed', 0, 'seed of the catch-trial phases', minimum=0,
                  maximum=2**31 - 1, read_only=True),
    ParameterSpec('catch_trial_frequency', 0.5, 'frequency of the catch-trial sinusoid', 'Hz',
                  0.01, 50.0, read_only=True),
    ParameterSpec('catch_trial_amplitude', 1.0, 'catch-trial amplitude as a fraction of the range',
                  minimum=0.01, maximum=1.0, read_only=True),
    ParameterSpec('tactor_angle_min', math.radians(10.0), 'tactor angle at rest (seed 002: 10 deg)',
                  'rad', 0.0, math.pi, read_only=True),
    ParameterSpec('tactor_angle_max', math.radians(80.0),
                  'tactor angle at full range of motion (seed 002: 80 deg)', 'rad', 0.0, math.pi,
                  read_only=True),
    ParameterSpec('range_of_motion', 0.4, 'end-effector distance from rest that maps to '
                  'tactor_angle_max', 'm', 1e-3, 10.0, read_only=True),
    ParameterSpec('rest_position', [0.5, 0.0, 0.3], 'end-effector rest position x, y, z', 'm',
                  read_only=True),
    ParameterSpec('rest_position_from_first_pose', False, 'use the first end-effector pose '
                  'received as the rest position instead of rest_position', read_only=True),
    ParameterSpec('tactor_rate_limit', 5.0, 'largest change of the normalised distance per second',
                  '1/s', 0.01, 1e4, read_only=True),
    ParameterSpec('make_intensity', 1.0, 'left coin motor intensity on making contact',
                  minimum=0.0, maximum=1.0, read_only=True),
    ParameterSpec('break_intensity', 0.4, 'right coin motor intensity on breaking contact',
                  minimum=0.0, maximum=1.0, read_only=True),
    ParameterSpec('pulse_duration', 0.25, 'vibration per contact event (seed 002: 250 ms)', 's',
                  0.001, 10.0, read_only=True),
]


class VibrotactileNode(LifecycleNode):
    """Robot state to ``VibrotactileCommand`` and ``HapticDisplayCommand`` at a fixed rate."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = declare_parameters(self, SPECS)
        try:
            check_settings(self.params)
            self.ranges = ranges_from_settings(self.params)
        except (SettingsError, CalibrationFileError) as error:
            raise ConfigurationError(f'{NODE_NAME}: {error}. Fix the parameter file '
                                     '(config/vibrotactile.yaml) or the calibration.') from None
        self.quantities = encoded_quantities(self.params)
        self.session: FeedbackSession | None = None
        self.diagnostics: DiagnosticsReporter | None = None
        self._subscriptions_made: list = []
        self._services_made: list = []
        self._timer = None
        self._collected: RangeCalibrator | None = None
        self._calibration_label = NODE_NAME
        self.add_post_set_parameters_callback(self._on_parameters_set)
        declare_autostart(self)

    # ------------------------------------------------------------------ lifecycle

    def on_configure(self, state) -> TransitionCallbackReturn:
        p = self.params
        self._origin_ns = self.get_clock().now().nanoseconds
        self.session = FeedbackSession(p, self.ranges)
        self._last_stamp_ns: dict[str, int] = {}
        self._stale = False
        self._vibrotactile_msg = VibrotactileCommand(
            motor_ids=list(p.motor_ids), pwm_period=p.pwm_period, supply_voltage=p.supply_voltage)
        self.diagnostics = DiagnosticsReporter(self, hardware_id='vipro')
        self.diagnostics.set_value('encoding', p.encoding)
        self.diagnostics.set_value('motors', ', '.join(
            f'{a}/{b}: {q}' for (a, b), q in zip(pair_motor_ids(p.motor_ids), self.quantities,
                                                strict=True)))
        self._vibrotactile_pub = self.create_lifecycle_publisher(
            VibrotactileCommand, 'feedback/vibrotactile', qos.COMMAND)
        self._display_pub = self.create_lifecycle_publisher(
            HapticDisplayCommand, 'feedback/haptic_display', qos.COMMAND)
        self._subscriptions_made = [
            self.create_subscription(JointState, 'robot/joint_states', self._on_joint_state,
                                     qos.SENSOR_SUBSCRIPTION),
            self.create_subscription(PoseStamped, 'robot/end_effector', self._on_pose,
                                     qos.SENSOR_SUBSCRIPTION),
            self.create_subscription(ContactEvent, 'robot/contacts', self._on_contact, qos.COMMAND),
        ]
        self._services_made = [
            self.create_service(StartCalibration, '~/start_calibration', self._start_calibration),
            self.create_service(StopCalibration, '~/stop_calibration', self._stop_calibration),
            self.create_service(ComputeCalibration, '~/compute_calibration',
                                self._compute_calibration),
            self.create_service(LoadCalibration, '~/load_calibration', self._load_calibration),
        ]
        if self.get_parameter('catch_trial').value:
            self.session.feedback.start_catch_trial(self._now())
        self.get_logger().info(
            f'{p.encoding} encoding of {self.quantities} on motors {list(p.motor_ids)} at '
            f'{p.publish_rate} Hz')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        self._timer = self.create_timer(1.0 / self.params.publish_rate, self._tick)
        return super().on_activate(state)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self._destroy_timer()
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self._destroy_entities()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self._destroy_entities()
        return TransitionCallbackReturn.SUCCESS

    def _destroy_timer(self) -> None:
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None

    def _destroy_entities(self) -> None:
        self._destroy_timer()
        for subscription in self._subscriptions_made:
            self.destroy_subscription(subscription)
        for service in self._services_made:
            self.destroy_service(service)
        self._subscriptions_made, self._services_made = [], []
        if self.diagnostics is not None:
            self.diagnostics.destroy()
            self.diagnostics = None
            self.destroy_lifecycle_publisher(self._vibrotactile_pub)
            self.destroy_lifecycle_publisher(self._display_pub)
        self.session = None

    # ------------------------------------------------------------------ time

    def _now(self) -> float:
        return self._seconds(self.get_clock().now().nanoseconds)

    def _seconds(self, nanoseconds: int) -> float:
        """Seconds since the node was configured (float64 keeps nanoseconds exact there)."""
        return (nanoseconds - self._origin_ns) * 1e-9

    def _time_msg(self, seconds: float):
        return Time(nanoseconds=self._origin_ns + round(seconds * 1e9)).to_msg()

    # ------------------------------------------------------------------ inputs

    def _stamp_ok(self, topic: str, stamp) -> bool:
        """False (reported once) when ``topic``'s stamps go backwards."""
        stamp_ns = stamp_to_nanoseconds(stamp)
        previous = self._last_stamp_ns.get(topic)
        if previous is not None and stamp_ns < previous:
            self.diagnostics.problem(f'time_backwards.{topic}',
                                     f'{topic} stamps went backwards; message dropped')
            return False
        self._last_stamp_ns[topic] = stamp_ns
        return True

    def _on_joint_state(self, msg: JointState) -> None:
        if not self.session.kinematic and self._stamp_ok(JOINT_STATES, msg.header.stamp):
            self._take(JOINT_STATES, self.session.joint_state, msg)

    def _on_pose(self, msg: PoseStamped) -> None:
        if self._stamp_ok(END_EFFECTOR, msg.header.stamp):
            self._take(END_EFFECTOR, self.session.end_effector, msg)

    def _take(self, topic: str, method, msg) -> None:
        try:
            method(msg, self._now())
        except InvalidMessage as error:
            self.diagnostics.problem(f'{topic}.{error.cause}', f'{error}; motors ramp off')

    def _on_contact(self, msg: ContactEvent) -> None:
        stamp_s = self._seconds(stamp_to_nanoseconds(msg.header.stamp))
        try:
            self.session.contact(msg.kind, stamp_s, self._now())
        except ValueError as error:
            self.diagnostics.problem('contacts.kind', f'contact event dropped: {error}')

    def _on_parameters_set(self, parameters: list[Parameter]) -> None:
        for parameter in parameters:
            if parameter.name != 'catch_trial' or self.session is None:
                continue
            feedback = self.session.feedback
            if parameter.value and feedback.catch_trial is None:
                index = feedback.start_catch_trial(self._now())
                self.get_logger().info(f'catch trial {index} started')
            elif not parameter.value:
                feedback.stop_catch_trial()

    # ------------------------------------------------------------------ output

    def _tick(self) -> None:
        now_time = self.get_clock().now()
        now = self._seconds(now_time.nanoseconds)
        stamp = now_time.to_msg()
        out = self.session.tick(now)
        msg = self._vibrotactile_msg
        msg.header.stamp = stamp
        msg.duty_cycles = to_float64_sequence(out.duty_cycles)
        msg.catch_trial = out.catch_trial
        self._vibrotactile_pub.publish(msg)
        display = HapticDisplayCommand(tactor_angle=out.tactor_angle,
                                       left_intensity=out.left_intensity,
                                       right_intensity=out.right_intensity)
        display.header.stamp = stamp
        display.events = [
            VibrationEvent(motor=pulse.motor, intensity=pulse.intensity, duration=pulse.duration_s,
                           start=self._time_msg(pulse.start_s)) for pulse in out.pulses]
        self._display_pub.publish(display)
        self._report(now)

    def _report(self, now: float) -> None:
        stale = self.session.is_stale(now)
        if stale != self._stale:  # counted once per stale episode, not once per tick
            self._stale = stale
            if stale:
                self.diagnostics.problem('stale_input', 'no valid robot state: motors ramped off',
                                         WARN)
            else:
                self.diagnostics.resolve('stale_input')
        calibrating = self.session.calibrator is not None
        self.diagnostics.set_summary(OK, 'calibrating ranges' if calibrating else 'running')
        feedback = self.session.feedback
        self.diagnostics.set_value('catch_trial', feedback.catch_trial is not None)
        self.diagnostics.set_value('catch_trials_played', feedback.catch_trial_count)
        self.diagnostics.set_value('late_contact_events', self.session.display.pulses.late_events)

    # ------------------------------------------------------------------ range calibration

    def _summary(self, ranges: EncodingRanges) -> str:
        return yaml.safe_dump({
            'encoding': self.params.encoding, 'quantities': self.quantities,
            'minimum': ranges.minimum.tolist(), 'centre': ranges.centre.tolist(),
            'maximum': ranges.maximum.tolist()}, sort_keys=False)

    def _use_ranges(self, ranges: EncodingRanges) -> None:
        self.ranges = ranges
        self.session.use_ranges(ranges)

    def _start_calibration(self, request, response):
        self.session.calibrator = RangeCalibrator(len(self.quantities))
        self._calibration_label = request.session_label or f'{NODE_NAME} {self._now():.0f}'
        response.success = True
        response.message = f'collecting the range of {self.quantities}: move over the workspace'
        response.summary = yaml.safe_dump({'encoding': self.params.encoding,
                                           'quantities': self.quantities})
        return response

    def _stop_calibration(self, request, response):
        if self.session.calibrator is None:
            response.success, response.message = False, 'no range calibration running'
            return response
        self._collected, self.session.calibrator = self.session.calibrator, None
        response.success = True
        response.message = f'{self._collected.sample_count} samples collected'
        response.summary = yaml.safe_dump({'samples': self._collected.sample_count})
        return response

    def _compute_calibration(self, request, response):
        collected = self.session.calibrator or self._collected
        if collected is None:
            response.success = False
            response.message = 'no samples: call start_calibration, move the robot, stop_calibration'
            return response
        try:
            ranges = collected.ranges()
        except ValueError as error:
            response.success, response.message = False, str(error)
            return response
        path = request.output_path or self.params.range_calibration_file
        if path:
            save_ranges(path, ranges, self.params.encoding, self.quantities,
                        {'source': self._calibration_label, 'samples': collected.sample_count})
        self._use_ranges(ranges)
        response.success = True
        response.calibration_path = str(path)
        response.message = 'ranges in use' + (f' and saved to {path}' if path else
                                               ' (not saved: no output_path or range_calibration_file)')
        response.summary = self._summary(ranges)
        return response

    def _load_calibration(self, request, response):
        path = request.path or self.params.range_calibration_file
        try:
            if not path:
                raise CalibrationFileError('no path given and range_calibration_file is empty')
            ranges = load_ranges(path, self.params.encoding, self.quantities)
        except CalibrationFileError as error:
            response.success, response.message = False, str(error)
            return response
        self._use_ranges(ranges)
        response.success, response.message = True, f'ranges loaded from {path}'
        response.summary = self._summary(ranges)
        return response


main = main_for(VibrotactileNode)
