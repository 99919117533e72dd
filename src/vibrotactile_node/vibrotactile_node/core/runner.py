"""The per-message glue of ``vibrotactile_node``, ROS-free: robot state in, feedback out.

The live node (``vibrotactile_node.vibrotactile_node``) and the offline core
(``vibrotactile_node.offline``) are thin adapters over one ``FeedbackRunner``, so they
publish the same commands for the same messages at the same clock times:

- ``joint_state(msg, now_ns)``: a ``sensor_msgs/JointState``; in the dynamic encoding the
  efforts of ``dynamic.joints`` (matched by name) are the encoded torques (seed 001 7.2.2);
  with ``tactor_joint`` set, that joint's distance from ``tactor_joint_rest`` drives the tactor.
- ``end_effector(msg, now_ns)``: a ``geometry_msgs/PoseStamped``; the tactor's distance from
  rest (seed 002) unless ``tactor_joint`` is set, in the kinematic encoding the encoded axes,
  and with ``stop_when_still`` whether the robot moves (``core.motion``: the motors stop
  while it stands still, seed 001 7.3.2).
- ``contact(msg, now_ns)``: an ``srl_interfaces/ContactEvent``; a coin-motor pulse (seed 002).
- ``tick(now_ns)``: the node's timer at ``publish_rate``: the ``VibrotactileCommand`` (duty
  cycles of eq. 7.1's delta / T per motor) and ``HapticDisplayCommand`` contents, and which
  inputs went stale or came back.

A message that must not be used raises ``srl_common.conversions.InvalidMessage`` (``.cause``:
``non_finite_pose``, ``missing_effort``, ``missing_joint``, ``length``, ``non_finite``,
``implausible``, ``time_future``, ``time_backwards``, ``contact_kind``); a NaN pose or bad
efforts also start the motors' ramp to zero at once. Stamps follow the time-jump rule
(``srl_common.input_monitor.check_stamp``, tolerance ``time_jump_tolerance``): a stamp ahead of
the node clock or a little before the previous one is refused, one far before it restarts the
stream from that message, which ``joint_state`` / ``end_effector`` use and return as a warning
(``(cause, text)``, cause ``time_jump``), so no stamp locks a stream.
Staleness is ``srl_common.input_monitor.InputMonitor``'s, on the node clock.
Messages are read by field name, so rclpy messages and rosbags dataclasses work alike.
Times are integer nanoseconds of the node's clock (bag time offline).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from srl_common.calibration_files import CalibrationFileError
from srl_common.conversions import InvalidMessage, JointNameMap, stamp_to_nanoseconds
from srl_common.input_monitor import InputMonitor, check_stamp, time_jump_message
from vibrotactile_node.core.feedback import HapticDisplay, VibrotactileFeedback
from vibrotactile_node.core.haptic_display import ContactPulses, Pulse
from vibrotactile_node.core.motion import StillDetector
from vibrotactile_node.core.output_stage import LONG_AGO_NS, OutputStage
from vibrotactile_node.core.range_calibration import RangeCalibrator, load_ranges, save_ranges
from vibrotactile_node.core.robot_state import JointEfforts, axis_indices, end_effector_values
from vibrotactile_node.core.settings import check_settings, encoded_quantities, parameter_ranges
from vibrotactile_node.core.vipro import EncodingRanges, ViProEncoder

#: The inputs (the node's topics without their ``robot/`` prefix).
JOINT_STATES, END_EFFECTOR, CONTACTS = 'joint_states', 'end_effector', 'contacts'


@dataclass(frozen=True)
class VibrotactileOutput:
    """One ``VibrotactileCommand``."""

    stamp_ns: int
    motor_ids: tuple[str, ...]
    duty_cycles: np.ndarray  # fraction of T per motor id
    pwm_period: float
    supply_voltage: float
    catch_trial: bool


@dataclass(frozen=True)
class HapticDisplayOutput:
    """One ``HapticDisplayCommand``; ``events``: the pulses started since the previous one."""

    stamp_ns: int
    tactor_angle: float  # rad
    left_intensity: float
    right_intensity: float
    events: tuple[Pulse, ...]


@dataclass(frozen=True)
class FeedbackTick:
    """What the node's timer publishes and reports at one tick."""

    vibrotactile: VibrotactileOutput
    display: HapticDisplayOutput
    went_stale: tuple[str, ...] = ()  # inputs that just went stale (reported once per episode)
    recovered: tuple[str, ...] = ()  # inputs fresh again since the previous tick


class InputFreshness:
    """Whether one robot-state stream may drive the outputs, and since when it may not.

    Stale: no accepted message for ``input_timeout`` (the ``InputMonitor``); invalid: the
    latest message was refused. Either way the outputs ramp off from ``ramp_start``.
    """

    def __init__(self, timeout_s: float) -> None:
        self.monitor = InputMonitor(timeout_s)
        self._invalid_since_ns: int | None = None

    def accepted(self, now_ns: int, stamp_ns: int) -> bool:
        """Note a usable message; True when it ends a stale episode."""
        self._invalid_since_ns = None
        return self.monitor.received(now_ns, stamp_ns)

    def refused(self, now_ns: int) -> None:
        """The latest message was unusable: ramp off now, or keep a ramp already running."""
        if self._invalid_since_ns is None:
            running = self.ramp_start(now_ns)
            self._invalid_since_ns = now_ns if running is None else running

    def ramp_start(self, now_ns: int) -> int | None:
        """None while the stream is usable, else when the outputs began ramping off."""
        if self._invalid_since_ns is not None:
            return self._invalid_since_ns
        last, timeout = self.monitor.last_ns, self.monitor.timeout_ns
        if last is None:
            return LONG_AGO_NS  # nothing received yet: the outputs stay off
        return last + timeout if now_ns - last > timeout else None


class FeedbackRunner:
    """The feedback pipelines of one configured node; ``params`` as ``parameters.SPECS``.

    Raises ``SettingsError`` for settings that break a cross-parameter rule. The ranges
    come from the parameters; ``load_calibration`` replaces them with a range file's.
    """

    def __init__(self, params: Any) -> None:
        check_settings(params)
        p = self.params = params
        self.quantities = encoded_quantities(p)
        self.kinematic = p.encoding == 'kinematic'
        self.feedback = VibrotactileFeedback(
            self._encoder(parameter_ranges(p)),
            OutputStage(2 * len(self.quantities), 0.0, 1.0, p.duty_cycle_rate_limit, p.stale_ramp_time),
            p.catch_trial_seed, p.catch_trial_frequency, p.catch_trial_amplitude)
        self.display = HapticDisplay(
            p.range_of_motion, None if p.rest_position_from_first_pose else np.array(p.rest_position),
            p.tactor_angle_min, p.tactor_angle_max,
            ContactPulses(p.make_intensity, p.break_intensity, p.pulse_duration),
            OutputStage(1, 0.0, 1.0, p.tactor_rate_limit, p.stale_ramp_time))
        self._axes = axis_indices(p.kinematic_axes)
        self._axis_list = self._axes.tolist()
        self._efforts = JointEfforts(p.dynamic_joints)
        self._tactor_joint = JointNameMap([p.tactor_joint]) if p.tactor_joint else None
        self.motion = StillDetector(p.still_distance, p.still_time) if p.stop_when_still else None
        self.streams = {END_EFFECTOR: InputFreshness(p.input_timeout)}
        if not self.kinematic or self._tactor_joint is not None:
            self.streams[JOINT_STATES] = InputFreshness(p.input_timeout)
        self._encoded = self.streams[END_EFFECTOR if self.kinematic else JOINT_STATES]
        self._displayed = self.streams[END_EFFECTOR if self._tactor_joint is None else JOINT_STATES]
        self._monitors = [(name, stream.monitor) for name, stream in self.streams.items()]
        # Read-only parameters, as the command carries them (once, not per tick).
        self._command_fields = (tuple(p.motor_ids), float(p.pwm_period), float(p.supply_voltage))
        self._last_stamp_ns: dict[str, int] = {}
        self._recovered: list[str] = []
        self._catch_pending = bool(p.catch_trial)
        self.received = dict.fromkeys((JOINT_STATES, END_EFFECTOR, CONTACTS), 0)
        self.calibrator: RangeCalibrator | None = None
        self._collected: RangeCalibrator | None = None
        self._calibration_label = ''

    # Ranges -----------------------------------------------------------------------------
    def _encoder(self, ranges: EncodingRanges) -> ViProEncoder:
        return ViProEncoder(ranges, self.params.duty_cycle_min, self.params.duty_cycle_max,
                            self.params.dead_band)

    @property
    def ranges(self) -> EncodingRanges:
        return self.feedback.encoder.ranges

    def use_ranges(self, ranges: EncodingRanges) -> None:
        self.feedback.encoder = self._encoder(ranges)

    # Inputs -----------------------------------------------------------------------------
    def joint_state(self, msg: Any, now_ns: int) -> list[tuple[str, str]]:
        """Take a ``JointState`` (used by the dynamic encoding and a ``tactor_joint``); returns the
        warnings."""
        self.received[JOINT_STATES] += 1
        if JOINT_STATES not in self.streams:
            return []
        stamp_ns, warnings = self._check_stamp(JOINT_STATES, msg, now_ns)
        try:
            efforts = None if self.kinematic else self._efforts.read(msg)
            tactor = None if self._tactor_joint is None else self._tactor_joint.read(msg, 'position')[0]
        except InvalidMessage:
            self.streams[JOINT_STATES].refused(now_ns)
            raise
        if tactor is not None:
            self.display.set_joint_offset(tactor - self.params.tactor_joint_rest)
        if efforts is not None:
            self._take(JOINT_STATES, efforts, now_ns, stamp_ns)
        elif self.streams[JOINT_STATES].accepted(now_ns, stamp_ns):
            self._recovered.append(JOINT_STATES)
        return warnings

    def end_effector(self, msg: Any, now_ns: int) -> list[tuple[str, str]]:
        """Take a ``PoseStamped``: the tactor, and the kinematic encoding's axes; returns the
        warnings."""
        self.received[END_EFFECTOR] += 1
        stamp_ns, warnings = self._check_stamp(END_EFFECTOR, msg, now_ns)
        try:
            values = end_effector_values(msg)  # three checked floats (the rest works on them)
        except InvalidMessage:
            self.streams[END_EFFECTOR].refused(now_ns)
            raise
        if self._tactor_joint is None:
            self.display.set_position_values(values)
        if self.motion is not None:
            self.motion.update(np.array(values), stamp_ns)
        if self.kinematic:
            self._take_values(END_EFFECTOR, [values[i] for i in self._axis_list], now_ns, stamp_ns)
        elif self.streams[END_EFFECTOR].accepted(now_ns, stamp_ns):
            self._recovered.append(END_EFFECTOR)
        return warnings

    def contact(self, msg: Any, now_ns: int) -> Pulse:
        """Take a ``ContactEvent``: its pulse starts at its stamp (``ContactPulses``)."""
        self.received[CONTACTS] += 1
        try:
            return self.display.pulses.add_event(int(msg.kind), stamp_to_nanoseconds(msg.header.stamp),
                                                 now_ns)
        except ValueError as error:
            raise InvalidMessage('contact_kind', f'contact event dropped: {error}') from None

    def _check_stamp(self, topic: str, msg: Any, now_ns: int) -> tuple[int, list[tuple[str, str]]]:
        """The message's stamp under the time-jump rule (raises ``InvalidMessage``), and the
        warning of a stream restarted from it (a bag loop, a restarted robot)."""
        stamp_ns = stamp_to_nanoseconds(msg.header.stamp)
        previous = self._last_stamp_ns.get(topic)
        tolerance_ns = round(self.params.time_jump_tolerance * 1e9)
        jumped = check_stamp(stamp_ns, previous, now_ns, tolerance_ns, topic)
        self._last_stamp_ns[topic] = stamp_ns
        if not jumped:
            return stamp_ns, []
        # Nothing else here integrates over stamps: the stream goes on from this message.
        return stamp_ns, [('time_jump', time_jump_message(topic, stamp_ns, previous, tolerance_ns,
                                                          'this message used'))]

    def _take(self, stream: str, quantities: np.ndarray, now_ns: int, stamp_ns: int) -> None:
        self.feedback.set_quantities(quantities)
        if self.streams[stream].accepted(now_ns, stamp_ns):
            self._recovered.append(stream)
        if self.calibrator is not None:
            self.calibrator.add(quantities)

    def _take_values(self, stream: str, quantities: list[float], now_ns: int, stamp_ns: int) -> None:
        """``_take`` of Python floats."""
        self.feedback.set_quantity_values(quantities)
        if self.streams[stream].accepted(now_ns, stamp_ns):
            self._recovered.append(stream)
        if self.calibrator is not None:
            self.calibrator.add(np.array(quantities))

    def request_catch_trial(self, on: bool) -> int | None:
        """``catch_trial`` set: True plays the next catch trial from the next tick (returns
        its index; None if one is already playing), False returns to the encoding."""
        if not on:
            self._catch_pending = False
            self.feedback.stop_catch_trial()
            return None
        if self.feedback.catch_trial is not None or self._catch_pending:
            return None
        self._catch_pending = True
        return self.feedback.catch_trial_count

    @property
    def robot_still(self) -> bool:
        """True while ``stop_when_still`` holds the motors off (the robot stands still)."""
        return self.motion is not None and self.motion.still

    # Timer ------------------------------------------------------------------------------
    def tick(self, now_ns: int) -> FeedbackTick:
        """Both commands at ``now_ns`` (stamped ``now_ns``)."""
        if self._catch_pending:
            self._catch_pending = False
            self.feedback.start_catch_trial(now_ns)
        went_stale = tuple([name for name, monitor in self._monitors if monitor.check(now_ns)])
        recovered, self._recovered = tuple(self._recovered), []
        duty = self.feedback.update(now_ns, self._encoded.ramp_start(now_ns), self.robot_still)
        angle, left, right = self.display.update(now_ns, self._displayed.ramp_start(now_ns))
        motor_ids, pwm_period, supply_voltage = self._command_fields
        return FeedbackTick(
            VibrotactileOutput(now_ns, motor_ids, duty, pwm_period, supply_voltage,
                               self.feedback.catch_trial is not None),
            HapticDisplayOutput(now_ns, angle, left, right, tuple(self.display.pulses.take_started())),
            went_stale, recovered)

    # Range calibration (srl_common.calibration_service.CalibrationHandler) ---------------
    def summary(self, ranges: EncodingRanges | None = None) -> dict[str, Any]:
        ranges = self.ranges if ranges is None else ranges
        return {'encoding': self.params.encoding, 'quantities': self.quantities,
                'minimum': ranges.minimum.tolist(), 'centre': ranges.centre.tolist(),
                'maximum': ranges.maximum.tolist()}

    def start_calibration(self, session_label: str) -> tuple[str, dict[str, Any]]:
        self.calibrator = RangeCalibrator(len(self.quantities))
        self._calibration_label = session_label or 'vibrotactile_node range calibration'
        return (f'collecting the range of {self.quantities}: move over the workspace',
                {'encoding': self.params.encoding, 'quantities': self.quantities})

    def stop_calibration(self) -> tuple[str, dict[str, Any]]:
        if self.calibrator is None:
            return 'no range calibration running', {}
        self._collected, self.calibrator = self.calibrator, None
        count = self._collected.sample_count
        return f'{count} samples collected', {'samples': count}

    def compute_calibration(self, output_path: str) -> tuple[str, dict[str, Any], str]:
        """Learn the ranges, use them and save them (``output_path`` or
        ``range_calibration_file``); ``ValueError`` without usable samples."""
        collected = self.calibrator if self.calibrator is not None else self._collected
        if collected is None:
            raise ValueError('no samples: call start_calibration, move the robot, stop_calibration')
        ranges = collected.ranges()
        path = output_path or self.params.range_calibration_file
        if path:
            save_ranges(path, ranges, self.params.encoding, self.quantities,
                        {'source': self._calibration_label, 'samples': collected.sample_count})
        self.use_ranges(ranges)
        message = 'ranges in use' + (f' and saved to {path}' if path else
                                     ' (not saved: no output_path or range_calibration_file)')
        return message, self.summary(ranges), str(path)

    def load_calibration(self, path: str) -> tuple[str, dict[str, Any]]:
        """Use a range file's ranges (``path`` or ``range_calibration_file``);
        ``CalibrationFileError`` (a ``ValueError``) saying what to do when it does not fit."""
        path = path or self.params.range_calibration_file
        if not path:
            raise CalibrationFileError('no path given and range_calibration_file is empty')
        ranges = load_ranges(path, self.params.encoding, self.quantities)
        self.use_ranges(ranges)
        return f'ranges loaded from {path}', self.summary(ranges)
