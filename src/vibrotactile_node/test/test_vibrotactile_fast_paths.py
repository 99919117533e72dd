"""The feedback's float paths (``VibrotactileFeedback`` wanted duty cycles and update,
``ViProEncoder.encode_values`` / ``duty_values``, ``OutputStage.step_values`` / ``step_floats``, the
tactor's step, the runner's end-effector path on floats and its tick) against the array code they
replace, kept verbatim below: the feedback core's every
message over the bundled ViPro session (its first 20 s), in the kinematic and the dynamic
encoding, with catch trials, ``stop_when_still``, a dead band, stale gaps and NaN poses, equal
field by field (values, dtypes, stamps) and in CDR bytes; the public array methods equal the
reference on random values, NaN and the range ends included."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from srl_common.bag_types import srl_typestore
from srl_common.bags import SessionBag
from srl_common.conversions import InvalidMessage
from srl_common.message_compare import assert_built_alike
from srl_common.offline import run_cores
from vibrotactile_node.core.feedback import HapticDisplay, VibrotactileFeedback
from vibrotactile_node.core.haptic_display import normalised_distance
from vibrotactile_node.core.output_stage import OutputStage
from vibrotactile_node.core.robot_state import PLAUSIBLE_POSITION_M, end_effector_position
from vibrotactile_node.core.runner import (
    END_EFFECTOR,
    FeedbackRunner,
    FeedbackTick,
    HapticDisplayOutput,
    VibrotactileOutput,
)
from vibrotactile_node.core.vipro import EncodingRanges, ViProEncoder
from vibrotactile_node.offline import FeedbackCore

BAG = Path(__file__).resolve().parents[3] / 'bags' / 'vipro_panda_session'
STORE = srl_typestore()


# -- the reference, verbatim -------------------------------------------------------------

def reference_step(self, wanted, now_ns, ramp_start_ns):
    dt = 0.0 if self._time_ns is None or now_ns < self._time_ns else (now_ns - self._time_ns) * 1e-9
    self._time_ns = now_ns
    if ramp_start_ns is not None:
        if ramp_start_ns != self._ramp_start_ns:  # a new episode ramps from the current output
            self._ramp_start_ns = ramp_start_ns
            self._ramp_from = self.output.copy()
        elapsed = now_ns - ramp_start_ns
        fraction = 1.0 if elapsed >= self.ramp_time_ns else max(elapsed / self.ramp_time_ns, 0.0)
        np.copyto(self.output, self._ramp_from + (self.lower - self._ramp_from) * fraction)
        return self.output.copy()
    self._ramp_start_ns = None
    step = self.rate_limit * dt
    lower, upper = self.lower, self.upper
    limited = [min(max(min(max(w, lower), upper), o - step), o + step)
               for w, o in zip(np.asarray(wanted, dtype=np.float64).tolist(), self.output.tolist(),
                               strict=True)]
    self.output[:] = limited
    return np.array(limited)


def reference_duty_cycles_from_normalised(self, normalised):
    low, width, dead_band = self.duty_cycle_min, self.duty_cycle_max - self.duty_cycle_min, self.dead_band
    out = []
    for value in np.asarray(normalised, dtype=np.float64).tolist():
        magnitude = abs(value)
        duty = low + width * magnitude if magnitude > dead_band else 0.0
        out += (duty if value > 0.0 else 0.0, duty if value < 0.0 else 0.0)
    return np.array(out) if out else self._out.copy()


def reference_normalised_values(self, quantities):
    out = []
    for value, centre, upper, lower in zip(np.asarray(quantities, dtype=np.float64).tolist(),
                                           self._centre, self._upper_values, self._lower_values,
                                           strict=True):
        offset = value - centre
        out.append(min(max(offset / (upper if offset >= 0.0 else lower), -1.0), 1.0))
    return out


def reference_encode(self, quantities):
    return reference_duty_cycles_from_normalised(self, reference_normalised_values(self, quantities))


def reference_set_quantities(self, quantities):
    values = np.asarray(quantities, dtype=np.float64)
    valid = values.shape == self._quantities.shape and bool(np.isfinite(values).all())
    if valid:
        np.copyto(self._quantities, values)
    return valid


def reference_wanted(self, now_ns):
    if self.catch_trial is not None:
        return reference_duty_cycles_from_normalised(self.encoder, self.catch_trial.normalised(now_ns))
    if not np.isfinite(self._quantities).all():
        return np.zeros(2 * self.encoder.pair_count)
    return reference_encode(self.encoder, self._quantities)


def reference_update(self, now_ns, ramp_start_ns, robot_still=False):
    wanted = np.zeros(2 * self.encoder.pair_count) if robot_still else reference_wanted(self, now_ns)
    return reference_step(self.output, wanted, now_ns, ramp_start_ns)


def reference_display_update(self, now_ns, ramp_start_ns):
    from vibrotactile_node.core.haptic_display import tactor_angle

    distance = float(reference_step(self.output, np.array([self._distance]), now_ns, ramp_start_ns)[0])
    left, right = self.pulses.intensities(now_ns)
    return tactor_angle(distance, self.angle_min_rad, self.angle_max_rad), left, right


def reference_end_effector_position(pose_stamped):
    point = pose_stamped.pose.position
    position = np.array([point.x, point.y, point.z], dtype=np.float64)
    if not np.isfinite(position).all():
        raise InvalidMessage('non_finite_pose', 'end-effector pose contains NaN or infinity')
    if float(np.abs(position).max()) > PLAUSIBLE_POSITION_M:
        raise InvalidMessage('implausible', f'end-effector position {position.tolist()} m is beyond the '
                             f'plausible {PLAUSIBLE_POSITION_M:g} m from its frame\'s origin: dropped')
    return position


def reference_set_position(self, position_m):
    position = np.asarray(position_m, dtype=np.float64)
    valid = position.shape == (3,) and bool(np.isfinite(position).all())
    if valid:
        if self.rest_position_m is None:
            self.rest_position_m = position.copy()
        self._distance = normalised_distance(position, self.rest_position_m,
                                             self.range_of_motion_m)
    return valid


def reference_runner_end_effector(self, msg, now_ns):
    self.received[END_EFFECTOR] += 1
    stamp_ns, warnings = self._check_stamp(END_EFFECTOR, msg, now_ns)
    try:
        position = reference_end_effector_position(msg)
    except InvalidMessage:
        self.streams[END_EFFECTOR].refused(now_ns)
        raise
    if self._tactor_joint is None:
        reference_set_position(self.display, position)
    if self.motion is not None:
        self.motion.update(position, stamp_ns)
    if self.kinematic:
        self._take(END_EFFECTOR, position[self._axes], now_ns, stamp_ns)
    elif self.streams[END_EFFECTOR].accepted(now_ns, stamp_ns):
        self._recovered.append(END_EFFECTOR)
    return warnings


def reference_take(self, stream, quantities, now_ns, stamp_ns):
    self.feedback.set_quantities(quantities)
    if self.streams[stream].accepted(now_ns, stamp_ns):
        self._recovered.append(stream)
    if self.calibrator is not None:
        self.calibrator.add(quantities)


def reference_tick(self, now_ns):
    p = self.params
    if self._catch_pending:
        self._catch_pending = False
        self.feedback.start_catch_trial(now_ns)
    went_stale = tuple(name for name, stream in self.streams.items() if stream.monitor.check(now_ns))
    recovered, self._recovered = tuple(self._recovered), []
    duty = self.feedback.update(now_ns, self._encoded.ramp_start(now_ns), self.robot_still)
    angle, left, right = self.display.update(now_ns, self._displayed.ramp_start(now_ns))
    return FeedbackTick(
        VibrotactileOutput(now_ns, tuple(p.motor_ids), duty, float(p.pwm_period), float(p.supply_voltage),
                           self.feedback.catch_trial is not None),
        HapticDisplayOutput(now_ns, angle, left, right, tuple(self.display.pulses.take_started())),
        went_stale, recovered)


@pytest.fixture
def reference(monkeypatch):
    """Within the fixture's scope the classes run the reference code."""

    def install():
        monkeypatch.setattr(OutputStage, 'step', reference_step)
        monkeypatch.setattr(ViProEncoder, 'duty_cycles_from_normalised',
                            reference_duty_cycles_from_normalised)
        monkeypatch.setattr(ViProEncoder, 'encode', reference_encode)
        monkeypatch.setattr(VibrotactileFeedback, 'set_quantities', reference_set_quantities)
        monkeypatch.setattr(VibrotactileFeedback, 'wanted', reference_wanted)
        monkeypatch.setattr(VibrotactileFeedback, 'update', reference_update)
        monkeypatch.setattr(HapticDisplay, 'update', reference_display_update)
        monkeypatch.setattr(HapticDisplay, 'set_position', reference_set_position)
        monkeypatch.setattr(FeedbackRunner, 'end_effector', reference_runner_end_effector)
        monkeypatch.setattr(FeedbackRunner, '_take', reference_take)
        monkeypatch.setattr(FeedbackRunner, 'tick', reference_tick)
    return install


def session(gaps=True, nan_poses=True):
    """20 s of the ViPro session's Panda state; gaps of 0.6 s (stale) and NaN poses added."""
    topics = ['/panda/joint_states', '/panda/end_effector']
    with SessionBag(BAG, topics=topics) as reader:
        messages = list(reader.messages())
    start = messages[0][1]
    messages = [m for m in messages if m[1] - start <= 20e9]
    if gaps:
        messages = [m for m in messages if not (5e9 < m[1] - start < 5.6e9 or 12e9 < m[1] - start < 12.3e9)]
    if nan_poses:
        for k in range(300, len(messages), 400):
            topic, time_ns, msg = messages[k]
            if topic == '/panda/end_effector':
                position = dataclasses.replace(msg.pose.position, x=float('nan'))
                msg = dataclasses.replace(msg, pose=dataclasses.replace(msg.pose, position=position))
                messages[k] = (topic, time_ns, msg)
    # A catch trial asked for mid-run and stopped again.
    flag = STORE.types['std_msgs/msg/Bool']
    messages += [('/feedback/catch_trial', start + 8 * 10**9 + 3, flag(data=True)),
                 ('/feedback/catch_trial', start + 10 * 10**9 + 3, flag(data=False))]
    return sorted(messages, key=lambda m: m[1])


KINEMATIC = {'kinematic.axes': ['x', 'z'], 'kinematic.minimum': [0.35, 0.15],
             'kinematic.centre': [0.5, 0.4], 'kinematic.maximum': [0.65, 0.65]}
OPTIONS = [
    KINEMATIC,
    {**KINEMATIC, 'stop_when_still': True, 'dead_band': 0.1, 'rest_position_from_first_pose': True},
    {**KINEMATIC, 'catch_trial': True, 'duty_cycle_rate_limit': 2.0, 'tactor_rate_limit': 0.5},
    {'encoding': 'dynamic'},
    {'encoding': 'dynamic', 'tactor_joint': 'panda_joint4', 'publish_vipro': True, 'catch_trial_seed': 3},
]


def run(options, messages):
    core = FeedbackCore(STORE, **options)
    return run_cores(messages, [core], STORE, copy_inputs=False), core.refused


@pytest.mark.parametrize('options', OPTIONS)
def test_feedback_core_equals_the_reference(options, reference):
    messages = session()
    new, new_refused = run(options, messages)
    reference()
    old, old_refused = run(options, messages)
    assert new.output_counts == old.output_counts and new_refused == old_refused
    assert len(new.messages) == len(old.messages) > 3000
    duty = set()
    for (topic, msgtype, time_ns, msg), (o_topic, o_msgtype, o_time, o_msg) in zip(
            new.messages, old.messages, strict=True):
        assert (topic, msgtype, time_ns) == (o_topic, o_msgtype, o_time)
        assert_built_alike(msg, o_msg, f'{topic} at {time_ns}')
        assert len(STORE.serialize_cdr(msg, msgtype)) == len(STORE.serialize_cdr(o_msg, o_msgtype))
        if topic.endswith('vibrotactile'):
            duty.add(tuple(msg.duty_cycles.tolist()))
    assert len(duty) > 100  # the encoding moved (not a run of zeros)


def test_array_methods_equal_the_reference():
    rng = np.random.default_rng(0)
    ranges = EncodingRanges(np.array([0.35, -5.0]), np.array([0.5, 10.0]), np.array([0.65, 25.0]))
    for dead_band in (0.0, 0.2):
        encoder = ViProEncoder(ranges, 0.25, 0.85, dead_band)
        for _ in range(500):
            q = rng.choice([rng.uniform(-1, 30), 0.35, 0.5, 0.65, -5.0, 10.0, 25.0, np.nan], size=2)
            normalised = rng.choice([rng.uniform(-1.5, 1.5), 0.0, -0.0, 1.0, -1.0, dead_band], size=2)
            assert_built_alike(encoder.encode(q), reference_encode(encoder, q))
            assert_built_alike(encoder.duty_cycles_from_normalised(normalised),
                               reference_duty_cycles_from_normalised(encoder, normalised))
    new, old = OutputStage(4, 0.0, 1.0, 10.0, 0.5), OutputStage(4, 0.0, 1.0, 10.0, 0.5)
    now = 0
    for _ in range(2000):
        now += int(rng.choice([10e6, 10e6, 0, -5e6, 300e6]))
        wanted = rng.choice([rng.uniform(-0.5, 1.5), 0.0, 1.0, -0.0, np.nan], size=4)
        ramp = None if rng.random() < 0.8 else int(now - rng.integers(0, 1e9))
        assert_built_alike(new.step(wanted, now, ramp), reference_step(old, wanted, now, ramp))
        assert_built_alike(new.output, old.output)


def test_pose_checks_equal_the_reference():
    """``end_effector_position`` (floats inside) against the array checks: the same values, the
    same refusals with the same texts."""
    rng = np.random.default_rng(1)
    point, pose = STORE.types['geometry_msgs/msg/Point'], STORE.types['geometry_msgs/msg/Pose']
    stamped, header = STORE.types['geometry_msgs/msg/PoseStamped'], STORE.types['std_msgs/msg/Header']
    time = STORE.types['builtin_interfaces/msg/Time']
    specials = [np.nan, np.inf, -np.inf, 1000.0, -1000.0, 1000.0000000000001, 0.0, -0.0, 1e300]
    for _ in range(2000):
        xyz = [float(rng.choice(specials)) if rng.random() < 0.2 else float(rng.uniform(-2, 2))
               for _ in range(3)]
        msg = stamped(header=header(stamp=time(sec=0, nanosec=0), frame_id=''),
                      pose=pose(position=point(x=xyz[0], y=xyz[1], z=xyz[2]),
                                orientation=STORE.types['geometry_msgs/msg/Quaternion'](x=0, y=0, z=0, w=1)))
        try:
            expected = reference_end_effector_position(msg)
        except InvalidMessage as error:
            with pytest.raises(InvalidMessage) as raised:
                end_effector_position(msg)
            assert (raised.value.cause, str(raised.value)) == (error.cause, str(error))
        else:
            assert_built_alike(end_effector_position(msg), expected)
    display = HapticDisplay(0.4, None, 0.1, 1.4, None, OutputStage(1, 0.0, 1.0, 5.0, 0.5))
    old = HapticDisplay(0.4, None, 0.1, 1.4, None, OutputStage(1, 0.0, 1.0, 5.0, 0.5))
    for _ in range(2000):
        xyz = rng.uniform(-1.0, 1.0, 3) * rng.choice([1e-3, 0.1, 1.0])
        display.set_position_values(xyz.tolist())
        reference_set_position(old, xyz)
        assert display._distance == old._distance
        assert_built_alike(display.rest_position_m, old.rest_position_m)
