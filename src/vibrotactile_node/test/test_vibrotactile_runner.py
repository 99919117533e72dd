"""FeedbackRunner (vibrotactile_node.core.runner), without ROS: what the node publishes per
message and per tick, the refusals, staleness, catch trials and range calibration, with
hand-computed expectations."""

import math
from array import array
from types import SimpleNamespace

import numpy as np
import pytest

from srl_common.calibration_files import CalibrationFileError
from srl_common.conversions import InvalidMessage
from srl_common.parameters import resolve_parameters
from vibrotactile_node.core.catch_trials import catch_trial_phases
from vibrotactile_node.core.haptic_display import MOTOR_LEFT, MOTOR_RIGHT
from vibrotactile_node.core.range_calibration import load_ranges, save_ranges
from vibrotactile_node.core.runner import END_EFFECTOR, JOINT_STATES, FeedbackRunner
from vibrotactile_node.core.settings import SettingsError
from vibrotactile_node.core.vipro import EncodingRanges
from vibrotactile_node.parameters import NODE_NAME, SPECS

S = 1_000_000_000
MS = 1_000_000
PANDA_JOINTS = [f'panda_joint{i}' for i in range(1, 8)]


def runner(**overrides):
    return FeedbackRunner(resolve_parameters(SPECS, NODE_NAME, overrides=overrides))


def stamp(time_ns):
    sec, nanosec = divmod(time_ns, S)
    return SimpleNamespace(sec=sec, nanosec=nanosec)


def pose(time_ns, x, y, z=0.3):
    """A PoseStamped as rclpy gives it (fields by name)."""
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp(time_ns), frame_id='panda_link0'),
                           pose=SimpleNamespace(position=SimpleNamespace(x=x, y=y, z=z)))


def joints(time_ns, efforts, names=None):
    names = list(reversed(PANDA_JOINTS)) if names is None else names
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp(time_ns)), name=names,
                           position=array('d', [0.0] * len(names)), velocity=array('d'),
                           effort=array('d', efforts))


def contact(time_ns, kind):
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp(time_ns)), kind=kind)


def cause(call, *args):
    with pytest.raises(InvalidMessage) as error:
        call(*args)
    return error.value.cause


def test_kinematic_encoding_rises_at_the_rate_limit_and_the_tactor_follows_the_distance():
    r = runner()
    tick = r.tick(0)
    assert tick.vibrotactile.motor_ids == ('1A', '1B', '2A', '2B')
    assert (tick.vibrotactile.pwm_period, tick.vibrotactile.supply_voltage) == (1e-3, 3.6)
    np.testing.assert_array_equal(tick.vibrotactile.duty_cycles, np.zeros(4))  # no robot state yet
    assert tick.display.tactor_angle == math.radians(10) and tick.display.events == ()
    duty = []
    for k in range(1, 21):  # the workspace corner: 1A (x max) and 2B (y min) saturate
        r.end_effector(pose(k * 10 * MS, 0.65, -0.25), k * 10 * MS)
        tick = r.tick(k * 10 * MS)
        duty.append(tick.vibrotactile.duty_cycles)
        assert tick.vibrotactile.stamp_ns == tick.display.stamp_ns == k * 10 * MS
    # 10 /s over 10 ms ticks: 0.1 per tick up to duty_cycle_max 0.85 (eq. 7.1's delta / T).
    np.testing.assert_allclose(np.array(duty)[:3], [[0.1, 0, 0, 0.1], [0.2, 0, 0, 0.2], [0.3, 0, 0, 0.3]])
    np.testing.assert_allclose(duty[-1], [0.85, 0.0, 0.0, 0.85])
    distance = math.hypot(0.15, 0.25) / 0.4  # from the rest position (0.5, 0, 0.3)
    assert tick.display.tactor_angle == pytest.approx(math.radians(10 + 70 * distance))


def test_stale_pose_ramps_off_from_the_timeout_and_is_reported_once():
    r = runner(duty_cycle_rate_limit=1e4, input_timeout=0.2, stale_ramp_time=0.5)
    for k in range(51):  # poses up to 0.5 s
        r.end_effector(pose(k * 10 * MS, 0.65, 0.0), k * 10 * MS)
        r.tick(k * 10 * MS)
    ticks = {k: r.tick(k * 10 * MS) for k in range(51, 131)}
    assert ticks[70].vibrotactile.duty_cycles[0] == 0.85  # 0.2 s after the last pose: still fresh
    assert [k for k, t in ticks.items() if t.went_stale] == [71]
    assert ticks[71].went_stale == (END_EFFECTOR,)
    # The ramp starts at last pose + timeout = 0.7 s: half-way at 0.95 s, off at 1.2 s.
    assert ticks[95].vibrotactile.duty_cycles[0] == pytest.approx(0.425)
    assert ticks[119].vibrotactile.duty_cycles[0] > 0.0
    assert ticks[120].vibrotactile.duty_cycles[0] == 0.0
    r.end_effector(pose(1305 * MS, 0.65, 0.0), 1305 * MS)
    back = r.tick(1310 * MS)
    assert back.recovered == (END_EFFECTOR,) and back.vibrotactile.duty_cycles[0] == 0.85


def test_nan_pose_is_refused_and_ramps_off_at_once():
    r = runner(duty_cycle_rate_limit=1e4, stale_ramp_time=0.5)
    r.end_effector(pose(0, 0.35, 0.25), 0)
    r.tick(0)
    np.testing.assert_allclose(r.tick(10 * MS).vibrotactile.duty_cycles, [0.0, 0.85, 0.85, 0.0])
    assert cause(r.end_effector, pose(20 * MS, math.nan, 0.25), 20 * MS) == 'non_finite_pose'
    half = r.tick(270 * MS)  # 250 ms of the 500 ms ramp
    np.testing.assert_allclose(half.vibrotactile.duty_cycles, [0.0, 0.425, 0.425, 0.0])
    # The tactor (5 /s) had reached 0.05 of its range at 10 ms; half of that is left at 270 ms.
    assert half.display.tactor_angle == pytest.approx(math.radians(10 + 70 * 0.025))
    np.testing.assert_array_equal(r.tick(520 * MS).vibrotactile.duty_cycles, np.zeros(4))
    assert r.tick(520 * MS).display.tactor_angle == math.radians(10)
    r.end_effector(pose(530 * MS, 0.35, 0.25), 530 * MS)  # usable again: the encoding resumes
    np.testing.assert_allclose(r.tick(540 * MS).vibrotactile.duty_cycles, [0.0, 0.85, 0.85, 0.0])
    assert r.received == {'joint_states': 0, 'end_effector': 3, 'contacts': 0}


def test_dynamic_encoding_reads_efforts_by_name_and_refuses_each_bad_joint_state():
    r = runner(encoding='dynamic', duty_cycle_rate_limit=1e4)
    by_name = dict.fromkeys(PANDA_JOINTS, 0.0) | {'panda_joint2': -5.0, 'panda_joint4': 10.0}
    efforts = [by_name[n] for n in reversed(PANDA_JOINTS)]  # J2 at its maximum, J4 at its centre
    r.joint_state(joints(0, efforts), 0)
    r.tick(0)
    np.testing.assert_allclose(r.tick(10 * MS).vibrotactile.duty_cycles, [0.85, 0.0, 0.0, 0.0])
    assert cause(r.joint_state, joints(20 * MS, []), 20 * MS) == 'missing_effort'
    assert cause(r.joint_state, joints(30 * MS, efforts[:6]), 30 * MS) == 'length'
    assert cause(r.joint_state, joints(40 * MS, [math.nan] * 7), 40 * MS) == 'non_finite'
    assert cause(r.joint_state, joints(50 * MS, efforts[:3], PANDA_JOINTS[:3]), 50 * MS) == 'missing_joint'
    assert cause(r.joint_state, joints(5 * MS, efforts), 60 * MS) == 'time_backwards'
    # The first refusal (20 ms) started the ramp: half of 0.85 at 270 ms.
    assert r.tick(270 * MS).vibrotactile.duty_cycles[0] == pytest.approx(0.425)
    r.joint_state(joints(51 * MS, efforts), 280 * MS)  # the stream goes on after its last stamp
    np.testing.assert_allclose(r.tick(290 * MS).vibrotactile.duty_cycles, [0.85, 0.0, 0.0, 0.0])


def test_kinematic_encoding_ignores_joint_states_and_dynamic_needs_both_streams():
    r = runner()
    r.joint_state(joints(0, [math.nan]), 0)  # not used: no refusal
    assert r.received[JOINT_STATES] == 1 and list(r.streams) == [END_EFFECTOR]
    d = runner(encoding='dynamic')
    assert sorted(d.streams) == [END_EFFECTOR, JOINT_STATES]
    d.end_effector(pose(0, 0.5, 0.0), 0)
    d.joint_state(joints(0, [0.0] * 7), 0)
    d.tick(0)
    stale = d.tick(300 * MS)
    assert sorted(stale.went_stale) == [END_EFFECTOR, JOINT_STATES]


Y2038 = 2_145_916_800 * S  # 2038-01-01


def test_time_going_back_a_little_refuses_the_pose_far_back_restarts_the_stream_with_a_warning():
    r = runner(duty_cycle_rate_limit=1e4)
    assert r.end_effector(pose(10 * S, 0.65, 0.0), 10 * S) == []
    # 0.5 s back (within time_jump_tolerance, 1 s): an out-of-order pose, refused, unused.
    assert cause(r.end_effector, pose(10 * S - S // 2, 0.35, 0.0), 10 * S + 10 * MS) == 'time_backwards'
    r.tick(10 * S + 10 * MS)
    assert r.tick(10 * S + 20 * MS).vibrotactile.duty_cycles[0] == 0.85  # the refused pose unused
    # 8 s back (a restarted bag or robot): the stream restarts from it, used at once, one warning.
    ((key, text),) = r.end_effector(pose(2 * S, 0.35, 0.0), 10 * S + 30 * MS)
    assert key == 'time_jump' and '8.000 s' in text and 'restarted' in text
    np.testing.assert_allclose(r.tick(10 * S + 40 * MS).vibrotactile.duty_cycles, [0.0, 0.85, 0.0, 0.0])
    assert r.end_effector(pose(2 * S + 10 * MS, 0.35, 0.0), 10 * S + 50 * MS) == []


@pytest.mark.parametrize('encoding', ['kinematic', 'dynamic'])
def test_five_messages_stamped_2038_are_refused_and_never_lock_the_feedback(encoding):
    r = runner(encoding=encoding, duty_cycle_rate_limit=1e4)
    before = [0.0, 0.0, 0.0, 10.0, 0.0, -5.0, 0.0]  # reversed order: J2 at its maximum, J4 at its centre
    after = [0.0, 0.0, 0.0, 25.0, 0.0, -55.0, 0.0]  # J2 at its minimum, J4 at its maximum
    r.end_effector(pose(10 * S, 0.65, 0.0), 10 * S)
    r.joint_state(joints(10 * S, before), 10 * S)
    r.tick(10 * S)
    np.testing.assert_allclose(r.tick(10 * S + 10 * MS).vibrotactile.duty_cycles, [0.85, 0.0, 0.0, 0.0])
    for k in range(5):  # a clock glitch on both inputs: refused, the outputs unchanged
        now = 10 * S + (20 + k) * MS
        assert cause(r.end_effector, pose(Y2038 + k, 0.35, 0.25), now) == 'time_future'
        if encoding == 'dynamic':
            assert cause(r.joint_state, joints(Y2038 + k, after), now) == 'time_future'
    np.testing.assert_allclose(r.tick(10 * S + 30 * MS).vibrotactile.duty_cycles, [0.85, 0.0, 0.0, 0.0])
    # The next good messages are used at once (no refusal, no warning).
    assert r.end_effector(pose(10 * S + 40 * MS, 0.35, 0.25), 10 * S + 40 * MS) == []
    assert r.joint_state(joints(10 * S + 40 * MS, after), 10 * S + 40 * MS) == []
    np.testing.assert_allclose(r.tick(10 * S + 50 * MS).vibrotactile.duty_cycles, [0.0, 0.85, 0.85, 0.0])


def test_implausible_robot_state_is_refused():
    r = runner(encoding='dynamic')
    assert cause(r.end_effector, pose(S, 1e300, 0.0), S) == 'implausible'
    assert cause(r.joint_state, joints(S, [0.0] * 5 + [1e300, 0.0]), S) == 'implausible'  # panda_joint2
    msg = joints(2 * S, [0.0] * 7)
    msg.position = array('d', [0.0, 0.0, 1e300, 0.0, 0.0, 0.0, 0.0])  # panda_joint5: not encoded
    assert r.joint_state(msg, 2 * S) == []
    msg = joints(3 * S, [0.0] * 7)
    msg.position = array('d', [0.0, 0.0, 0.0, 0.0, 0.0, 13.0, 0.0])  # panda_joint2 beyond 4 pi rad
    assert cause(r.joint_state, msg, 3 * S) == 'implausible'
    msg = joints(4 * S, [0.0] * 7)
    msg.velocity = array('d', [0.0, 0.0, 0.0, -101.0, 0.0, 0.0, 0.0])  # panda_joint4 beyond 100 rad/s
    assert cause(r.joint_state, msg, 4 * S) == 'implausible'
    assert r.joint_state(joints(5 * S, [87.0] * 7), 5 * S) == []  # the Panda's largest torque


def test_contact_events_pulse_from_their_stamp_and_unknown_kinds_are_refused():
    r = runner()
    pulse = r.contact(contact(1000 * MS, 0), 1005 * MS)
    assert (pulse.motor, pulse.intensity, pulse.duration_s) == (MOTOR_LEFT, 1.0, 0.25)
    assert pulse.start_ns == 1000 * MS  # the event's stamp
    tick = r.tick(1010 * MS)
    assert tick.display.events == (pulse,)
    assert (tick.display.left_intensity, tick.display.right_intensity) == (1.0, 0.0)
    assert r.tick(1240 * MS).display.left_intensity == 1.0
    assert r.tick(1250 * MS).display.left_intensity == 0.0  # 250 ms after the stamp
    r.contact(contact(1300 * MS, 1), 1300 * MS)
    right = r.tick(1300 * MS).display
    assert (right.right_intensity, right.events[0].motor) == (0.4, MOTOR_RIGHT)
    assert cause(r.contact, contact(1400 * MS, 5), 1400 * MS) == 'contact_kind'
    assert r.tick(1410 * MS).display.events == ()


def test_catch_trial_starts_at_the_next_tick_and_plays_the_seeded_sinusoid():
    r = runner(duty_cycle_rate_limit=1e4, catch_trial_seed=4, catch_trial_frequency=0.5)
    for k in range(3):
        r.end_effector(pose(k * 10 * MS, 0.5, 0.0), k * 10 * MS)  # the centre: encoding off
        r.tick(k * 10 * MS)
    assert r.request_catch_trial(True) == 0
    assert r.request_catch_trial(True) is None  # already requested
    r.end_effector(pose(30 * MS, 0.5, 0.0), 30 * MS)
    start = r.tick(30 * MS)
    assert start.vibrotactile.catch_trial
    r.end_effector(pose(530 * MS, 0.5, 0.0), 530 * MS)
    later = r.tick(530 * MS)
    normalised = np.sin(2 * np.pi * 0.5 * 0.5 + catch_trial_phases(4, 0, 2))  # 0.5 s into the trial
    magnitude = 0.25 + 0.6 * np.abs(normalised)
    expected = np.zeros(4)
    expected[0::2] = np.where(normalised > 0, magnitude, 0.0)
    expected[1::2] = np.where(normalised < 0, magnitude, 0.0)
    np.testing.assert_allclose(later.vibrotactile.duty_cycles, expected)
    r.request_catch_trial(False)
    r.end_effector(pose(540 * MS, 0.5, 0.0), 540 * MS)
    off = r.tick(540 * MS).vibrotactile
    assert not off.catch_trial and r.feedback.catch_trial_count == 1
    np.testing.assert_array_equal(off.duty_cycles, np.zeros(4))
    assert runner(catch_trial=True).tick(0).vibrotactile.catch_trial  # set at start: from the first tick


def test_the_clock_origin_does_not_change_the_output():
    def run(origin):
        r = runner(catch_trial=True, catch_trial_frequency=0.7)
        out = []
        for k in range(60):
            t = origin + k * 7 * MS
            if k % 3 == 0 and k < 30:
                r.end_effector(pose(t, 0.5 + 0.004 * k, -0.003 * k), t)
            if k == 10:
                r.contact(contact(t - 3 * MS, 0), t)
            tick = r.tick(t)
            out.append((tick.vibrotactile.duty_cycles.tolist(), tick.display.tactor_angle,
                        tick.display.left_intensity, [e.start_ns - origin for e in tick.display.events]))
        return out

    assert run(0) == run(1_734_000_000_123_456_789) == run(987_654_321)


def test_range_calibration_learns_saves_uses_and_refuses(tmp_path):
    r = runner(duty_cycle_rate_limit=1e4)
    with pytest.raises(ValueError, match='no samples'):
        r.compute_calibration('')
    message, summary = r.start_calibration('lab 3')
    assert 'move over the workspace' in message and summary['quantities'] == ['x', 'y']
    for k, (x, y) in enumerate([(0.4, -0.1), (0.6, 0.2), (0.45, 0.0)]):
        r.end_effector(pose(k * MS, x, y), k * MS)
    assert cause(r.end_effector, pose(4 * MS, math.nan, 0.0), 4 * MS) == 'non_finite_pose'  # not a sample
    assert r.stop_calibration() == ('3 samples collected', {'samples': 3})
    assert r.stop_calibration()[0] == 'no range calibration running'
    path = tmp_path / 'ranges.npz'
    message, summary, written = r.compute_calibration(str(path))
    assert written == str(path) and summary['minimum'] == [0.4, -0.1] and summary['maximum'] == [0.6, 0.2]
    np.testing.assert_allclose(load_ranges(path, 'kinematic', ['x', 'y']).centre, [0.5, 0.05])
    r.end_effector(pose(10 * MS, 0.6, -0.1), 10 * MS)  # the learned extremes saturate 1A and 2B
    r.tick(10 * MS)
    np.testing.assert_allclose(r.tick(20 * MS).vibrotactile.duty_cycles, [0.85, 0.0, 0.0, 0.85])
    assert r.load_calibration(str(path))[0] == f'ranges loaded from {path}'
    other = tmp_path / 'dynamic.npz'
    save_ranges(other, EncodingRanges.from_sequences([-1, -1], None, [1, 1]), 'dynamic',
                ['panda_joint2', 'panda_joint4'])
    with pytest.raises(CalibrationFileError, match='calibrate again'):
        r.load_calibration(str(other))
    with pytest.raises(CalibrationFileError, match='range_calibration_file is empty'):
        r.load_calibration('')
    flat = runner()
    flat.start_calibration('')
    flat.end_effector(pose(0, 0.5, 0.0), 0)
    with pytest.raises(ValueError, match='did not vary'):
        flat.compute_calibration('')


def test_settings_that_break_a_rule_are_refused():
    with pytest.raises(SettingsError, match='motor_ids has 3 ids'):
        runner(motor_ids=['1A', '1B', '2A'])
    with pytest.raises(SettingsError, match='minimum < centre < maximum'):
        runner(encoding='dynamic', **{'dynamic.centre': [0.0, 30.0]})


def test_the_core_imports_without_rclpy_or_rosbags():
    import subprocess
    import sys

    code = ('import sys\n'
            'class Block:\n'
            '    def find_spec(self, name, path=None, target=None):\n'
            "        if name.split('.')[0] in ('rclpy', 'rosbags'):\n"
            "            raise ImportError('blocked ' + name)\n"
            'sys.meta_path.insert(0, Block())\n'
            'import vibrotactile_node.core.runner, vibrotactile_node.core.messages\n')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
