"""One feedback session: settings, robot-state messages in, feedback outputs out (no rclpy).

``FeedbackSession`` holds everything the node runs between configure and cleanup: the ViPro
pipeline, the haptic display and an optional range calibration. The node feeds it live
messages; ``replay`` feeds it recorded ones (rosbags dataclasses) and returns the outputs
as arrays, so a session can be re-run offline exactly.

Settings are any object with the node's parameters as attributes ('.' written as '_'),
e.g. the node's declared parameters or ``settings_from_parameter_file``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import yaml

from srl_common.conversions import stamp_to_nanoseconds
from vibrotactile_node.feedback import HapticDisplay, VibrotactileFeedback
from vibrotactile_node.haptic_display import ContactPulses, Pulse
from vibrotactile_node.output_stage import OutputStage
from vibrotactile_node.range_calibration import RangeCalibrator, load_ranges
from vibrotactile_node.robot_state import JointEfforts, axis_indices, end_effector_position
from vibrotactile_node.vipro import MAX_MOTOR_PAIRS, EncodingRanges, ViProEncoder

#: Message kinds a session consumes (the node's topics without their ``robot/`` prefix).
JOINT_STATES, END_EFFECTOR, CONTACTS = 'joint_states', 'end_effector', 'contacts'


class SettingsError(ValueError):
    """Settings that break a cross-parameter rule; the message names every broken rule."""


def encoded_quantities(settings: Any) -> list[str]:
    """Names of the encoded quantities, one per motor pair (axes or joint names)."""
    if settings.encoding == 'kinematic':
        return list(settings.kinematic_axes)
    return list(settings.dynamic_joints)


def check_settings(settings: Any) -> None:
    """Raise ``SettingsError`` listing every cross-parameter rule ``settings`` breaks."""
    s = settings
    problems = []
    pairs = len(encoded_quantities(s))
    if not 1 <= pairs <= MAX_MOTOR_PAIRS:
        problems.append(f'{s.encoding} encoding lists {pairs} quantities; the board drives 1 to '
                        f'{MAX_MOTOR_PAIRS} pairs')
    if len(s.motor_ids) != 2 * pairs:
        problems.append(f'motor_ids has {len(s.motor_ids)} ids; {pairs} pairs need {2 * pairs}')
    if len(set(s.motor_ids)) != len(s.motor_ids):
        problems.append(f'motor_ids {list(s.motor_ids)} are not unique')
    if len(s.motor_locations) != len(s.motor_ids):
        problems.append('motor_locations needs one entry per motor id')
    if s.duty_cycle_min > s.duty_cycle_max:
        problems.append(f'duty_cycle_min {s.duty_cycle_min} > duty_cycle_max {s.duty_cycle_max}')
    if s.tactor_angle_min > s.tactor_angle_max:
        problems.append('tactor_angle_min > tactor_angle_max')
    if len(s.rest_position) != 3:
        problems.append('rest_position needs 3 values (x, y, z)')
    if s.stale_timeout < 1.0 / s.publish_rate:
        problems.append(f'stale_timeout {s.stale_timeout} s is shorter than one publish period')
    try:
        axis_indices(s.kinematic_axes)
    except ValueError as error:
        problems.append(f'kinematic.axes: {error}')
    if problems:
        raise SettingsError('; '.join(problems))


def ranges_from_settings(settings: Any) -> EncodingRanges:
    """The range calibration file's ranges if one is set, else the parameters' ranges.

    Raises ``SettingsError`` for unusable parameter ranges and ``CalibrationFileError`` for
    a file that does not fit.
    """
    s = settings
    quantities = encoded_quantities(s)
    if s.range_calibration_file:
        return load_ranges(s.range_calibration_file, s.encoding, quantities)
    prefix = s.encoding
    try:
        ranges = EncodingRanges.from_sequences(
            getattr(s, f'{prefix}_minimum'), getattr(s, f'{prefix}_centre'),
            getattr(s, f'{prefix}_maximum'))
    except ValueError as error:
        raise SettingsError(f'{prefix}.minimum/centre/maximum: {error}') from None
    if ranges.pair_count != len(quantities):
        raise SettingsError(f'{ranges.pair_count} ranges for {len(quantities)} {prefix} '
                            'quantities; give one minimum, centre and maximum per quantity')
    return ranges


@dataclass
class FeedbackOutput:
    """What both commands carry at one tick."""

    duty_cycles: np.ndarray   # fraction of T per motor id
    catch_trial: bool
    tactor_angle: float       # rad
    left_intensity: float
    right_intensity: float
    pulses: list[Pulse]       # started since the previous tick


class FeedbackSession:
    """The feedback pipelines of one configured node. Times are in s on one time base."""

    def __init__(self, settings: Any, ranges: EncodingRanges) -> None:
        s = self.settings = settings
        self.quantities = encoded_quantities(s)
        motors = 2 * len(self.quantities)
        self.feedback = VibrotactileFeedback(
            self.make_encoder(ranges),
            OutputStage(motors, 0.0, 1.0, s.duty_cycle_rate_limit, s.stale_timeout,
                        s.stale_ramp_time),
            s.catch_trial_seed, s.catch_trial_frequency, s.catch_trial_amplitude)
        self.display = HapticDisplay(
            s.range_of_motion, None if s.rest_position_from_first_pose else np.array(s.rest_position),
            s.tactor_angle_min, s.tactor_angle_max,
            ContactPulses(s.make_intensity, s.break_intensity, s.pulse_duration),
            OutputStage(1, 0.0, 1.0, s.tactor_rate_limit, s.stale_timeout, s.stale_ramp_time))
        self.kinematic = s.encoding == 'kinematic'
        self._axes = axis_indices(s.kinematic_axes)
        self._efforts = JointEfforts(s.dynamic_joints)
        self.calibrator: RangeCalibrator | None = None

    @property
    def ranges(self) -> EncodingRanges:
        return self.feedback.encoder.ranges

    def make_encoder(self, ranges: EncodingRanges) -> ViProEncoder:
        s = self.settings
        return ViProEncoder(ranges, s.duty_cycle_min, s.duty_cycle_max, s.dead_band)

    def use_ranges(self, ranges: EncodingRanges) -> None:
        self.feedback.encoder = self.make_encoder(ranges)

    def joint_state(self, msg: Any, now_s: float) -> None:
        """Take a ``JointState`` (dynamic encoding only). Raises ``InvalidMessage`` after
        starting the motors' ramp to zero when its efforts are unusable."""
        if self.kinematic:
            return
        try:
            efforts = self._efforts.read(msg)
        except ValueError:
            self.feedback.invalid_input(now_s)
            raise
        self._take(efforts, now_s)

    def end_effector(self, msg: Any, now_s: float) -> None:
        """Take a ``PoseStamped``: the tactor, and the kinematic encoding. Raises
        ``InvalidMessage`` after starting the ramps when its position is not finite."""
        try:
            position = end_effector_position(msg)
        except ValueError:
            self.display.output.input_received(now_s, valid=False)
            if self.kinematic:
                self.feedback.invalid_input(now_s)
            raise
        self.display.set_position(position, now_s)
        if self.kinematic:
            self._take(position[self._axes], now_s)

    def contact(self, kind: int, stamp_s: float, now_s: float) -> Pulse:
        """Take a contact event (``ValueError`` for an unknown kind)."""
        return self.display.pulses.add_event(kind, stamp_s, now_s)

    def _take(self, quantities: np.ndarray, now_s: float) -> None:
        self.feedback.set_quantities(quantities, now_s)
        if self.calibrator is not None:
            self.calibrator.add(quantities)

    def is_stale(self, now_s: float) -> bool:
        return self.feedback.output.is_stale(now_s)

    def tick(self, now_s: float) -> FeedbackOutput:
        duty = self.feedback.update(now_s)
        angle, left, right = self.display.update(now_s)
        return FeedbackOutput(duty, self.feedback.catch_trial is not None, angle, left, right,
                              self.display.pulses.take_started())


def settings_from_parameter_file(path: Path | str, node_name: str = 'vibrotactile_node',
                                 **overrides: Any) -> SimpleNamespace:
    """The ``ros__parameters`` of ``node_name`` in a parameter file, as settings."""
    document = yaml.safe_load(Path(path).read_text())
    parameters = dict(document[node_name]['ros__parameters'])
    parameters.update(overrides)
    return SimpleNamespace(**{name.replace('.', '_'): value for name, value in parameters.items()})


def replay(session: FeedbackSession, messages: Iterable[tuple[int, str, Any]],
           period_s: float) -> dict[str, np.ndarray]:
    """Run ``session`` over recorded ``(time_ns, kind, msg)`` messages, time-ordered.

    ``kind`` is ``JOINT_STATES``, ``END_EFFECTOR`` or ``CONTACTS``; the session ticks every
    ``period_s`` from the first message, as the node's timer would. Times in the result are
    s since the first message; contact stamps are taken on the same time base.
    """
    records: dict[str, list] = {key: [] for key in (
        'time', 'duty_cycles', 'catch_trial', 'tactor_angle', 'left_intensity', 'right_intensity')}
    origin_ns = None
    next_tick = 0.0

    def tick_until(time_s: float) -> None:
        nonlocal next_tick
        while next_tick <= time_s:
            out = session.tick(next_tick)
            for key, value in (('time', next_tick), ('duty_cycles', out.duty_cycles),
                               ('catch_trial', out.catch_trial), ('tactor_angle', out.tactor_angle),
                               ('left_intensity', out.left_intensity),
                               ('right_intensity', out.right_intensity)):
                records[key].append(value)
            next_tick += period_s

    for time_ns, kind, msg in messages:
        origin_ns = time_ns if origin_ns is None else origin_ns
        now = (time_ns - origin_ns) * 1e-9
        tick_until(now - 1e-12)
        try:
            if kind == JOINT_STATES:
                session.joint_state(msg, now)
            elif kind == END_EFFECTOR:
                session.end_effector(msg, now)
            elif kind == CONTACTS:
                stamp_s = (stamp_to_nanoseconds(msg.header.stamp) - origin_ns) * 1e-9
                session.contact(msg.kind, stamp_s, now)
        except ValueError:
            continue  # unusable message: the session already ramps its outputs off
    if origin_ns is not None:
        tick_until(next_tick)
    return {key: np.array(value) for key, value in records.items()}


#: Default topics of a recorded session per message kind (the README topic map's Panda).
BAG_TOPICS = {JOINT_STATES: '/panda/joint_states', END_EFFECTOR: '/panda/end_effector',
              CONTACTS: '/panda/contacts'}


def read_bag(path: Path | str, topics: dict[str, str] | None = None) -> list[tuple[int, str, Any]]:
    """The robot-state messages of a rosbag2 recording as ``(log time ns, kind, msg)``,
    time-ordered, for ``replay``; ``topics`` maps each kind to its topic in the bag."""
    from rosbags.rosbag2 import Reader

    from srl_common.bag_types import srl_typestore

    kinds = {topic: kind for kind, topic in (topics or BAG_TOPICS).items()}
    typestore = srl_typestore()
    messages = []
    with Reader(Path(path)) as reader:
        connections = [c for c in reader.connections if c.topic in kinds]
        for connection, time_ns, data in reader.messages(connections=connections):
            messages.append((time_ns, kinds[connection.topic],
                             typestore.deserialize_cdr(data, connection.msgtype)))
    messages.sort(key=lambda item: item[0])
    return messages
