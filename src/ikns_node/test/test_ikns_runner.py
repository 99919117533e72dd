"""The ROS-free runners (ikns_node.core.runner): commands, holds, refusals, stale ticks and the
calibration workflow, with hand-computed expectations."""

from types import SimpleNamespace

import numpy as np
import pytest

from ikns_node.core import simulation as sim
from ikns_node.core.arm_model import HUMAN_ARM_JOINTS, ArmParameters, HumanArmModel
from ikns_node.core.calibration import calibrate
from ikns_node.core.calibration_io import load_ekns, save_ikns
from ikns_node.core.ekns import EknsCalibration
from ikns_node.core.runner import EknsRunner, IknsRunner
from ikns_node.parameters import parameter_specs
from srl_common.calibration_files import CalibrationFileError
from srl_common.conversions import MODE_VELOCITY
from srl_common.parameters import resolve_parameters

S = 1_000_000_000


def params(mode, **overrides):
    return resolve_parameters(parameter_specs(mode), f'{mode}_node', (), overrides)


def stamp(ns):
    return SimpleNamespace(sec=ns // S, nanosec=ns % S)


def joint_state(stamp_ns, names, positions, velocities=()):
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp(stamp_ns)), name=list(names),
                           position=np.asarray(positions, float), velocity=np.asarray(velocities, float))


def foot(stamp_ns, angle, name='ankle_dorsiflexion'):
    return joint_state(stamp_ns, ['knee', name], [0.2, angle])


def marker(stamp_ns, hmi, event, repetition=0, index=0, phase='max_dorsiflexion'):
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp(stamp_ns)), hmi=hmi, phase=phase, event=event,
                           index=index, repetition=repetition)


def pose(stamp_ns, position):
    x, y, z = position
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp(stamp_ns)),
                           pose=SimpleNamespace(position=SimpleNamespace(x=x, y=y, z=z)))


def only(step):
    (command,) = step.commands
    return command


def test_ekns_applies_eq_4_through_the_mapping_and_holds_on_refused_input():
    runner = EknsRunner(params('ekns', output_mapping='velocity'))
    uncalibrated = only(runner.joint_state(foot(5 * S, 0.1), 5 * S))
    assert not uncalibrated.valid and uncalibrated.values.tolist() == [0.0] and uncalibrated.confidence == 0.0
    runner.calibration = EknsCalibration(0.3, np.full(10, 0.3), 'ankle_dorsiflexion')
    # f = theta / 0.3 capped to [0, 1], velocity = 2 f - 1.
    values = [only(runner.joint_state(foot(t * S, a), t * S)) for t, a in ((10, 0.15), (11, 0.6), (12, -0.1))]
    assert [c.values[0] for c in values] == pytest.approx([0.0, 1.0, -1.0])
    assert all(c.valid and c.source == 'ekns' and c.dof_names == ('velocity',) for c in values)
    assert values[0].dof_modes == (MODE_VELOCITY,) and values[0].stamp_ns == 10 * S
    refused = ((foot(11 * S, 0.1), 'time_backwards'), (foot(13 * S, 0.1, 'ankle'), 'missing_joint'),
               (foot(13 * S, np.nan), 'non_finite'))
    for message, cause in refused:
        step = runner.joint_state(message, 13 * S)
        assert [e.cause for e in step.refused] == [cause] and str(step.refused[0])
        hold = only(step)
        assert not hold.valid and hold.stamp_ns == 12 * S and hold.values[0] == 0.0  # the last accepted stamp
    assert runner.clipped == 2 and runner.decoded == 3


def test_stale_input_holds_once_per_episode_at_the_timer():
    runner = EknsRunner(params('ekns', input_timeout=0.2))
    assert runner.tick_period_ns == S // 10
    assert runner.tick(10 * S).commands == []  # nothing received yet: not stale
    runner.joint_state(foot(7 * S, 0.1), 10 * S)  # node time 10 s, stamp 7 s
    assert runner.tick(10 * S + S // 5).commands == []  # exactly the timeout: not yet
    step = runner.tick(10 * S + S // 5 + 1)
    assert only(step).stamp_ns == 7 * S and not only(step).valid
    assert [p.cause for p in step.problems] == ['stale_input']
    assert runner.tick(11 * S).commands == [] and runner.status()['stale_input']
    assert runner.joint_state(foot(8 * S, 0.1), 12 * S).resolved == ['stale_input']


def test_ekns_auto_compute_after_the_last_repetition(tmp_path):
    path = tmp_path / 'ekns.npz'
    runner = EknsRunner(params('ekns', ekns_repetitions=2, calibration_file=str(path)))
    assert runner.phase(marker(S, 'ikns', 0, phase='point')).logs == []  # another HMI's marker
    assert runner.phase(marker(S, 'ekns', 0)).logs and runner.collecting
    for k, angle in enumerate((0.1, 0.3, 0.2)):
        runner.joint_state(foot(S + k, angle), S + k)
    runner.phase(marker(S + 2, 'ekns', 1))
    runner.phase(marker(2 * S, 'ekns', 0, repetition=1))
    runner.joint_state(foot(2 * S, 0.5), 2 * S)
    runner.phase(marker(2 * S, 'ekns', 1, repetition=1))
    step = runner.joint_state(foot(2 * S, 0.1), 2 * S)  # not after the END: may still be in flight
    assert step.calibration is None
    step = runner.joint_state(foot(2 * S + 1, 0.1), 2 * S + 1)
    assert not only(step).valid  # this sample was decoded before the calibration was computed
    assert step.calibration.ok and step.calibration.path == str(path) and not runner.collecting
    assert runner.calibration.mean_maximum == pytest.approx((0.3 + 0.5) / 2)
    assert load_ekns(path).mean_maximum == pytest.approx(0.4)
    assert only(runner.joint_state(foot(3 * S, 0.2), 3 * S)).values[0] == pytest.approx(0.5)


def test_a_refused_calibration_is_a_problem_and_nothing_is_saved(tmp_path):
    runner = EknsRunner(params('ekns', calibration_file=str(tmp_path / 'x.npz')), save_calibrations=False)
    runner.start_calibration('label')
    step = runner.compute_calibration()
    assert not step.calibration.ok and 'max_dorsiflexion' in step.calibration.message
    assert [p.cause for p in step.problems] == ['calibration_refused'] and not runner.calibrated
    with pytest.raises(ValueError, match='calibration_file is empty'):
        EknsRunner(params('ekns')).load_calibration()
    later = EknsRunner(params('ekns', calibration_file=str(tmp_path / 'later.npz')))
    assert later.load_configured().logs[0][0] == 'warning' and not later.calibrated


@pytest.fixture(scope='module')
def arm():
    return HumanArmModel()


@pytest.fixture(scope='module')
def calibration(arm):
    rec = sim.simulate_calibration(arm, duration=1.0, seed=5)
    return calibrate(rec.positions, rec.velocities, rec.hand_positions, arm.joint_names,
                     arm_parameters=arm.parameters.as_dict(), source='test')


def test_ikns_hand_pose_freshness_and_refusals(arm, calibration):
    runner = IknsRunner(params('ikns', use_hand_pose=True, hand_pose_timeout=0.05))
    runner.calibration = calibration
    q = sim.NOMINAL_POSTURE
    step = runner.joint_state(joint_state(S, HUMAN_ARM_JOINTS, q, np.zeros(7)), S)
    # Refused after the stamp was accepted: the hold carries this joint state's stamp.
    assert [e.cause for e in step.refused] == ['hand_pose_stale'] and only(step).stamp_ns == S
    assert [e.cause for e in runner.hand_pose(pose(S, [np.nan, 0, 0])).refused] == ['hand_pose_non_finite']
    hand = arm.hand_position(q) + np.array([0.01, 0.0, 0.0])  # not the model's: the measured one is used
    assert runner.hand_pose(pose(S + S // 100, hand)).commands == []
    step = runner.joint_state(joint_state(S + S // 20, HUMAN_ARM_JOINTS, q, np.zeros(7)), S)  # 40 ms later
    assert only(step).valid and step.resolved == ['hand_pose_stale']
    assert only(step).values[0] == runner.decoder.decode(q, hand).control
    late = runner.joint_state(joint_state(S + S // 10, HUMAN_ARM_JOINTS, q, np.zeros(7)), S)  # 90 ms
    assert [e.cause for e in late.refused] == ['hand_pose_stale']


def test_ikns_refuses_a_calibration_of_other_segments_unless_the_hand_pose_is_measured(tmp_path, calibration):
    path = str(save_ikns(tmp_path / 'ikns.npz', calibration))
    runner = IknsRunner(params('ikns', upper_arm_length=0.32))
    with pytest.raises(CalibrationFileError, match='arm segments'):
        runner.load_calibration(path)
    assert not runner.calibrated
    measured = IknsRunner(params('ikns', upper_arm_length=0.32, use_hand_pose=True))
    assert 'clusters' in measured.load_calibration(path)[1]
    assert ArmParameters().as_dict() == calibration.arm_parameters


def test_ikns_joint_names_and_mapping_changes():
    with pytest.raises(ValueError, match='one name per joint'):
        IknsRunner(params('ikns', joint_names=['a', 'b']))
    runner = IknsRunner(params('ikns'))
    step = runner.joint_state(joint_state(S, HUMAN_ARM_JOINTS, np.zeros(7)), S)
    assert only(step).dof_names == ('closure',) and not only(step).valid
    runner.params.output_mapping = 'radius'
    runner.parameters_changed()
    assert runner.hold().dof_names == ('radius',) and runner.status()['outside_hull_fraction'] == 0.0


Y2038 = 2_145_916_800 * S  # 2038-01-01, 68 years ahead of the tests' clock


def causes(step):
    return [e.cause for e in step.refused]


def test_five_joint_states_stamped_2038_never_lock_the_ikns_decoder(calibration):
    runner = IknsRunner(params('ikns', velocity_source='kalman'))
    runner.calibration = calibration
    q = sim.NOMINAL_POSTURE
    assert only(runner.joint_state(joint_state(10 * S, HUMAN_ARM_JOINTS, q), 10 * S)).valid
    for k in range(5):  # the source's clock glitches: refused, holding at the last good stamp
        step = runner.joint_state(joint_state(Y2038 + k, HUMAN_ARM_JOINTS, q), 10 * S + k * S // 100)
        assert causes(step) == ['time_future'] and 'ahead of the node clock' in str(step.refused[0])
        assert not only(step).valid and only(step).stamp_ns == 10 * S
    for k in range(5, 10):  # the next good joint states decode again at once
        t = 10 * S + k * S // 100
        step = runner.joint_state(joint_state(t, HUMAN_ARM_JOINTS, q), t)
        assert step.refused == [] and only(step).valid and only(step).stamp_ns == t
    # 1 s ahead of the node clock is within time_jump_tolerance: accepted.
    ahead = runner.joint_state(joint_state(11 * S + S // 10, HUMAN_ARM_JOINTS, q), 10 * S + S // 10)
    assert only(ahead).valid


def test_a_far_jump_back_restarts_the_stream_a_small_step_back_is_refused(calibration):
    runner = IknsRunner(params('ikns', velocity_source='kalman', time_jump_tolerance=0.5))
    runner.calibration = calibration
    q = sim.NOMINAL_POSTURE
    for k in range(3):
        runner.joint_state(joint_state(100 * S + k * S // 100, HUMAN_ARM_JOINTS, q + 0.01 * k), 100 * S)
    filter_before = runner.estimator
    # 0.4 s back (within the tolerance): an out-of-order joint state, refused.
    small = runner.joint_state(joint_state(100 * S - 38 * S // 100, HUMAN_ARM_JOINTS, q), 100 * S)
    assert causes(small) == ['time_backwards'] and not only(small).valid
    assert runner.estimator is filter_before
    # 70 s back (a restarted bag or source): a new stream, used at once, warned once.
    jump = runner.joint_state(joint_state(30 * S, HUMAN_ARM_JOINTS, q), 100 * S)
    assert jump.refused == [] and only(jump).valid and only(jump).stamp_ns == 30 * S
    assert [p.cause for p in jump.problems] == ['time_jump'] and '70.020 s' in jump.problems[0].message
    assert runner.estimator is not filter_before  # the velocity filter restarted with the stream
    after = runner.joint_state(joint_state(30 * S + S // 100, HUMAN_ARM_JOINTS, q), 100 * S)
    assert after.problems == [] and only(after).valid


def test_ekns_foot_stamped_2038_then_good_again():
    runner = EknsRunner(params('ekns', output_mapping='velocity'))
    runner.calibration = EknsCalibration(0.3, np.full(10, 0.3), 'ankle_dorsiflexion')
    assert only(runner.joint_state(foot(10 * S, 0.15), 10 * S)).valid
    for k in range(5):
        assert causes(runner.joint_state(foot(Y2038 + k, 0.3), 10 * S)) == ['time_future']
    step = runner.joint_state(foot(10 * S + S // 10, 0.3), 10 * S + S // 10)
    assert step.refused == [] and only(step).valid and only(step).values[0] == pytest.approx(1.0)
    jump = runner.joint_state(foot(2 * S, 0.0), 10 * S + S // 5)
    assert [p.cause for p in jump.problems] == ['time_jump'] and only(jump).values[0] == pytest.approx(-1.0)


def test_implausible_joint_angles_and_velocities_are_refused(calibration):
    runner = IknsRunner(params('ikns'))
    runner.calibration = calibration
    q = sim.NOMINAL_POSTURE
    bad = {'implausible': (np.where(np.arange(7) == 3, 1e300, q), np.zeros(7)),
           'velocity_implausible': (q, np.where(np.arange(7) == 1, -101.0, 0.0))}
    for k, (cause, (positions, velocities)) in enumerate(bad.items()):
        step = runner.joint_state(joint_state(S + k, HUMAN_ARM_JOINTS, positions, velocities), S)
        assert causes(step) == [cause] and not only(step).valid, cause
    at_limits = np.clip(q, -4 * np.pi, 4 * np.pi)
    at_limits[0] = -4 * np.pi  # the limits themselves are plausible (|q| <= 4 pi rad, |q-dot| <= 100 rad/s)
    step = runner.joint_state(joint_state(2 * S, HUMAN_ARM_JOINTS, at_limits, np.full(7, 100.0)), 2 * S)
    assert step.refused == [] and only(step).valid
    foot_runner = EknsRunner(params('ekns'))
    assert causes(foot_runner.joint_state(foot(S, 1e300), S)) == ['implausible']


def test_ikns_calibration_with_a_zero_range_cluster_is_refused_at_load(tmp_path, calibration):
    import dataclasses

    flat = dataclasses.replace(calibration, maximum=calibration.maximum.copy())
    flat.maximum[4] = flat.minimum[4]  # m_4 == M_4: eq. 2 divides by zero
    path = str(save_ikns(tmp_path / 'flat.npz', flat))
    with pytest.raises(CalibrationFileError, match=r'cluster 4 .*zero or negative range.*re-run the'):
        IknsRunner(params('ikns')).load_calibration(path)
    upside_down = dataclasses.replace(calibration, minimum=calibration.maximum, maximum=calibration.minimum)
    with pytest.raises(CalibrationFileError, match=r'cluster 0 .*zero or negative range'):
        IknsRunner(params('ikns')).load_calibration(str(save_ikns(tmp_path / 'swapped.npz', upside_down)))


def test_ekns_calibration_with_nan_maxima_is_refused_at_load(tmp_path):
    from ikns_node.core.calibration_io import save_ekns

    calibration = EknsCalibration(0.3, np.array([0.3, np.nan]), 'ankle_dorsiflexion')
    path = save_ekns(tmp_path / 'ekns.npz', calibration)
    with pytest.raises(CalibrationFileError, match="non-finite values in 'maxima'"):
        EknsRunner(params('ekns')).load_calibration(str(path))
