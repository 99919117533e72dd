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

import numpy as np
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
from vibrotactile_node.feedback import HapticDisplay, VibrotactileFeedback
from vibrotactile_node.haptic_display import ContactPulses
from vibrotactile_node.output_stage import OutputStage
from vibrotactile_node.range_calibration import RangeCalibrator, load_ranges, save_ranges
from vibrotactile_node.robot_state import JointEfforts, axis_indices, end_effector_position
from vibrotactile_node.vipro import (
    MAX_MOTOR_PAIRS,
    PWM_PERIOD_S,
    SUPPLY_VOLTAGE_V,
    EncodingRanges,
    ViProEncoder,
    pair_motor_ids,
)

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
        self._check_configuration()
        self.ranges = self._initial_ranges()
        self.calibrator: RangeCalibrator | None = None
        self._subscriptions_made: list = []
        self._services_made: list = []
        self._timer = None
        self.diagnostics: DiagnosticsReporter | None = None
        self.add_post_set_parameters_callback(self._on_parameters_set)
        declare_autostart(self)

    # ------------------------------------------------------------------ configuration

    @property
    def quantities(self) -> list[str]:
        p = self.params
        return list(p.kinematic_axes if p.encoding == 'kinematic' else p.dynamic_joints)

    def _check_configuration(self) -> None:
        """Cross-parameter rules; ``ConfigurationError`` names the rule and the fix."""
        p = self.params
        problems = []
        pairs = len(self.quantities)
        if not 1 <= pairs <= MAX_MOTOR_PAIRS:
            problems.append(f'{p.encoding} encoding lists {pairs} quantities; the board drives 1 '
                            f'to {MAX_MOTOR_PAIRS} pairs')
        if len(p.motor_ids) != 2 * pairs:
            problems.append(f'motor_ids has {len(p.motor_ids)} ids; {pairs} pairs need {2 * pairs}')
        if len(set(p.motor_ids)) != len(p.motor_ids):
            problems.append(f'motor_ids {list(p.motor_ids)} are not unique')
        if len(p.motor_locations) != len(p.motor_ids):
            problems.append('motor_locations needs one entry per motor id')
        if p.duty_cycle_min > p.duty_cycle_max:
            problems.append(f'duty_cycle_min {p.duty_cycle_min} > duty_cycle_max {p.duty_cycle_max}')
        if p.tactor_angle_min > p.tactor_angle_max:
            problems.append('tactor_angle_min > tactor_angle_max')
        if len(p.rest_position) != 3:
            problems.append('rest_position needs 3 values (x, y, z)')
        if p.stale_timeout < 1.0 / p.publish_rate:
            problems.append(f'stale_timeout {p.stale_timeout} s is shorter than one publish period')
        try:
            axis_indices(p.kinematic_axes)
        except ValueError as error:
            problems.append(f'kinematic.axes: {error}')
        if problems:
            raise ConfigurationError(f'{NODE_NAME}: ' + '; '.join(problems) +
                                     '. Fix the parameter file (config/vibrotactile.yaml).')

    def _parameter_ranges(self) -> EncodingRanges:
        p = self.params
        prefix = p.encoding
        try:
            return EncodingRanges.from_sequences(
                getattr(p, f'{prefix}_minimum'), getattr(p, f'{prefix}_centre'),
                getattr(p, f'{prefix}_maximum'))
        except ValueError as error:
            raise ConfigurationError(f'{NODE_NAME}: {prefix}.minimum/centre/maximum: {error}. '
                                     'Fix the parameter file.') from None

    def _initial_ranges(self) -> EncodingRanges:
        p = self.params
        if p.range_calibration_file:
            try:
                ranges = load_ranges(p.range_calibration_file, p.encoding, self.quantities)
            except CalibrationFileError as error:
                raise ConfigurationError(str(error)) from None
        else:
            ranges = self._parameter_ranges()
        if ranges.pair_count != len(self.quantities):
            raise ConfigurationError(
                f'{NODE_NAME}: {ranges.pair_count} ranges for {len(self.quantities)} '
                f'{p.encoding} quantities; give one minimum/maximum per quantity')
        return ranges

    def _make_encoder(self, ranges: EncodingRanges) -> ViProEncoder:
        p = self.params
        return ViProEncoder(ranges, p.duty_cycle_min, p.duty_cycle_max, p.dead_band)

    # ------------------------------------------------------------------ lifecycle

    def on_configure(self, state) -> TransitionCallbackReturn:
        p = self.params
        self._origin_ns = self.get_clock().now().nanoseconds
        motors = 2 * len(self.quantities)
        self.feedback = VibrotactileFeedback(
            self._make_encoder(self.ranges),
            OutputStage(motors, 0.0, 1.0, p.duty_cycle_rate_limit, p.stale_timeout,
                        p.stale_ramp_time),
            p.catch_trial_seed, p.catch_trial_frequency, p.catch_trial_amplitude)
        self.display = HapticDisplay(
            p.range_of_motion, None if p.rest_position_from_first_pose else np.array(p.rest_position),
            p.tactor_angle_min, p.tactor_angle_max,
            ContactPulses(p.make_intensity, p.break_intensity, p.pulse_duration),
            OutputStage(1, 0.0, 1.0, p.tactor_rate_limit, p.stale_timeout, p.stale_ramp_time))
        self._axes = axis_indices(p.kinematic_axes)
        self._efforts = JointEfforts(p.dynamic_joints)
        self._last_stamp_ns: dict[str, int] = {}
        self._vibrotactile_msg = VibrotactileCommand(
            motor_ids=list(p.motor_ids), pwm_period=p.pwm_period, supply_voltage=p.supply_voltage)
        self.diagnostics = DiagnosticsReporter(self, hardware_id='vipro')
        self.diagnostics.set_value('encoding', p.encoding)
        self.diagnostics.set_value('quantities', ','.join(self.quantities))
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
            self.feedback.start_catch_trial(self._now())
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

    # ------------------------------------------------------------------ inputs

    def _now(self) -> float:
        return self._seconds(self.get_clock().now().nanoseconds)

    def _seconds(self, nanoseconds: int) -> float:
        """Seconds since the node was configured (float64 keeps nanoseconds exact there)."""
        return (nanoseconds - self._origin_ns) * 1e-9

    def _time_msg(self, seconds: float):
        return Time(nanoseconds=self._origin_ns + round(seconds * 1e9)).to_msg()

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
        if self.params.encoding != 'dynamic' or not self._stamp_ok('joint_states', msg.header.stamp):
            return
        now = self._now()
        try:
            efforts = self._efforts.read(msg)
        except InvalidMessage as error:
            self.diagnostics.problem(f'joint_states.{error.cause}', f'{error}; motors ramp off')
            self.feedback.invalid_input(now)
            return
        self._take_quantities(efforts, now)

    def _on_pose(self, msg: PoseStamped) -> None:
        if not self._stamp_ok('end_effector', msg.header.stamp):
            return
        now = self._now()
        try:
            position = end_effector_position(msg)
        except InvalidMessage as error:
            self.diagnostics.problem(f'end_effector.{error.cause}', f'{error}; motors ramp off')
            self.display.output.input_received(now, valid=False)
            if self.params.encoding == 'kinematic':
                self.feedback.invalid_input(now)
            return
        self.display.set_position(position, now)
        if self.params.encoding == 'kinematic':
            self._take_quantities(position[self._axes], now)

    def _take_quantities(self, quantities: np.ndarray, now: float) -> None:
        self.feedback.set_quantities(quantities, now)
        if self.calibrator is not None:
            self.calibrator.add(quantities)

    def _on_contact(self, msg: ContactEvent) -> None:
        stamp_s = self._seconds(stamp_to_nanoseconds(msg.header.stamp))
        try:
            self.display.pulses.add_event(msg.kind, stamp_s, self._now())
        except ValueError as error:
            self.diagnostics.problem('contacts.kind', f'contact event dropped: {error}')

    def _on_parameters_set(self, parameters: list[Parameter]) -> None:
        for parameter in parameters:
            if parameter.name != 'catch_trial' or self.diagnostics is None:
                continue
            if parameter.value and self.feedback.catch_trial is None:
                index = self.feedback.start_catch_trial(self._now())
                self.get_logger().info(f'catch trial {index} started')
            elif not parameter.value:
                self.feedback.stop_catch_trial()

    # ------------------------------------------------------------------ output

    def _tick(self) -> None:
        now_time = self.get_clock().now()
        now = self._seconds(now_time.nanoseconds)
        stamp = now_time.to_msg()
        duty = self.feedback.update(now)
        msg = self._vibrotactile_msg
        msg.header.stamp = stamp
        msg.duty_cycles = to_float64_sequence(duty)
        msg.catch_trial = self.feedback.catch_trial is not None
        self._vibrotactile_pub.publish(msg)

        angle, left, right = self.display.update(now)
        display = HapticDisplayCommand(tactor_angle=angle, left_intensity=left,
                                       right_intensity=right)
        display.header.stamp = stamp
        display.events = [
            VibrationEvent(motor=pulse.motor, intensity=pulse.intensity, duration=pulse.duration_s,
                           start=self._time_msg(pulse.start_s))
            for pulse in self.display.pulses.take_started()]
        self._display_pub.publish(display)
        self._report(now)

    def _report(self, now: float) -> None:
        stale = self.feedback.output.is_stale(now)
        if stale:
            self.diagnostics.problem('stale_input', 'no valid robot state: motors ramped off', WARN)
        else:
            self.diagnostics.resolve('stale_input')
        self.diagnostics.set_summary(OK, 'calibrating ranges' if self.calibrator else 'running')
        self.diagnostics.set_value('catch_trial', self.feedback.catch_trial is not None)
        self.diagnostics.set_value('catch_trials_played', self.feedback.catch_trial_count)
        self.diagnostics.set_value('late_contact_events', self.display.pulses.late_events)

    # ------------------------------------------------------------------ range calibration

    def _summary(self, ranges: EncodingRanges) -> str:
        return yaml.safe_dump({
            'encoding': self.params.encoding, 'quantities': self.quantities,
            'minimum': ranges.minimum.tolist(), 'centre': ranges.centre.tolist(),
            'maximum': ranges.maximum.tolist()}, sort_keys=False)

    def _use_ranges(self, ranges: EncodingRanges) -> None:
        self.ranges = ranges
        self.feedback.encoder = self._make_encoder(ranges)

    def _start_calibration(self, request, response):
        self.calibrator = RangeCalibrator(len(self.quantities))
        self._calibration_label = request.session_label or f'{NODE_NAME} {self._now():.0f}'
        response.success = True
        response.message = f'collecting the range of {self.quantities}: move over the workspace'
        response.summary = yaml.safe_dump({'encoding': self.params.encoding,
                                           'quantities': self.quantities})
        return response

    def _stop_calibration(self, request, response):
        if self.calibrator is None:
            response.success, response.message = False, 'no range calibration running'
            return response
        self._collected, self.calibrator = self.calibrator, None
        response.success = True
        response.message = f'{self._collected.sample_count} samples collected'
        response.summary = yaml.safe_dump({'samples': self._collected.sample_count})
        return response

    def _compute_calibration(self, request, response):
        collected = self.calibrator or getattr(self, '_collected', None)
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
                        {'source': getattr(self, '_calibration_label', NODE_NAME),
                         'samples': collected.sample_count})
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
