"""The ViPro task as in seed 001 ch. 7: the node's configuration fits the Panda task, the
virtual subject decodes what it felt, and the evaluation of a generated session reads the
generator's ground truth (when the motors stopped, where and when the hand's move ended)."""

import numpy as np
import pytest

from srl_bringup.evaluation.vipro import evaluate_vipro
from srl_bringup.subjects.vipro import (
    AREA_X,
    AREA_Z,
    CENTRE,
    PlanarIk,
    feedback_settings,
    grid_targets,
    run_session,
    virtual_session,
)
from srl_bringup.subjects.vipro_subject import ViProSubject, signed_duty
from srl_common.bag_types import srl_typestore
from srl_common.bags import write_bag
from vibrotactile_node.core.settings import parameter_ranges


def test_the_node_configuration_encodes_the_task_plane_and_the_tasks_torques():
    kinematic, dynamic = feedback_settings('kinematic'), feedback_settings('dynamic')
    assert kinematic.kinematic_axes == ['x', 'z'] and kinematic.stop_when_still
    ranges = parameter_ranges(kinematic)
    np.testing.assert_allclose(ranges.minimum, [AREA_X[0], AREA_Z[0]])
    np.testing.assert_allclose(ranges.maximum, [AREA_X[1], AREA_Z[1]])
    np.testing.assert_allclose(ranges.centre, CENTRE)  # motors off at the robot's start
    # The J2/J4 gravity torques over the whole area, 1 cm grid (Pinocchio's generalised gravity).
    ik = PlanarIk()
    centre = virtual_session(0, 1).centre_joints  # the task's arm configuration (elbow up)
    torques = [ik.gravity_torques(ik.solve(np.array([x, z]), centre))
               for x in np.linspace(*AREA_X, 31) for z in np.linspace(*AREA_Z, 51)]
    torques = np.array(torques)
    ranges = parameter_ranges(dynamic)
    assert dynamic.dynamic_joints == ['panda_joint2', 'panda_joint4']
    assert (ranges.minimum <= torques.min(axis=0)).all() and (ranges.maximum >= torques.max(axis=0)).all()
    np.testing.assert_allclose(ranges.minimum, torques.min(axis=0), atol=0.1)  # rounded out to 0.1 N m
    np.testing.assert_allclose(ranges.maximum, torques.max(axis=0), atol=0.1)
    np.testing.assert_allclose(ranges.centre, (ranges.minimum + ranges.maximum) / 2)


def test_both_motors_of_each_pair_fire_over_the_targets_in_both_encodings():
    learned = virtual_session(0, 1).learned
    for encoding, signed in learned.items():
        assert signed.shape == (20, 2)
        for pair in (0, 1):
            assert (signed[:, pair] > 0).any() and (signed[:, pair] < 0).any(), (encoding, pair)
    # Kinematic: the centre row (z = 0.4) and no column sit on the centre: only the z pair is off.
    targets = grid_targets()
    np.testing.assert_array_equal(learned['kinematic'][:, 1] == 0, np.isclose(targets[:, 1], 0.4))
    assert (learned['kinematic'][:, 0] != 0).all()


def test_the_subject_decodes_a_learned_vibration_and_takes_longer_when_it_is_ambiguous():
    targets = grid_targets()
    learned = virtual_session(0, 1).learned['kinematic']
    subject = ViProSubject(targets, learned, CENTRE)
    for k in (0, 7, 19):
        posterior = subject.posterior(learned[k])  # felt exactly as learned
        assert posterior.argmax() == k and posterior[k] > 0.5
    k = 5  # (0.4625, 0.2): 1A off, 1B and 2B on
    duty = np.zeros(4)
    duty[0::2], duty[1::2] = np.maximum(learned[k], 0), np.maximum(-learned[k], 0)
    np.testing.assert_allclose(signed_duty(duty), learned[k])
    decisions = [subject.decide(duty, np.random.default_rng(s)) for s in range(200)]
    mean_aim = np.array([d.aim_m for d in decisions]).mean(axis=0)
    assert np.linalg.norm(targets - mean_aim, axis=1).argmin() == k  # on average nearest its target
    # Halfway between two targets' vibrations: a wider posterior, a longer decision (Hick-Hyman;
    # the same draws otherwise).
    halfway = (learned[k] + learned[k + 1]) / 2
    ambiguous = np.zeros(4)
    ambiguous[0::2], ambiguous[1::2] = np.maximum(halfway, 0), np.maximum(-halfway, 0)
    clear, unclear = (subject.decide(d, np.random.default_rng(0)) for d in (duty, ambiguous))
    assert 0 <= clear.entropy_bits < unclear.entropy_bits <= np.log2(20)
    assert unclear.decision_s > clear.decision_s > 0


@pytest.fixture(scope='module')
def generated(tmp_path_factory):
    typestore = srl_typestore()
    run, result = run_session(seed=1, trials=5, typestore=typestore)
    path = tmp_path_factory.mktemp('vipro') / 'session'
    write_bag(path, result.messages, typestore)
    return run, path, result


def test_the_session_marks_catch_trials_and_the_motors_stop_with_the_robot(generated):
    run, _, result = generated
    topics = [topic for topic, *_ in result.messages]
    assert topics.count('/vipro/trial') == topics.count('/vipro/target') == 10
    catch = [(m.data, t) for topic, _, t, m in result.messages if topic == '/feedback/catch_trial']
    assert [on for on, _ in catch] == [True, False, True, False]  # one catch trial per block
    for record in run.records:
        # The motors went off once the robot had arrived (4 s move) and before the hand moved.
        assert 3.5 < (record.motors_off_ns - record.begin_ns) * 1e-9 < 4.6
        assert record.move_start_ns > record.motors_off_ns
    assert '/feedback/vibrotactile' not in topics  # felt, not recorded: replay it offline


def test_the_evaluation_of_a_generated_session_reads_the_generators_truth(generated, tmp_path):
    run, path, _ = generated
    report = evaluate_vipro(path, tmp_path)
    assert len(report['trials']) == len(run.records) == 10
    for trial, record in zip(report['trials'], run.records, strict=True):
        assert trial['condition'] == record.trial.condition
        # The task starts at the robot's still onset: the motors stop within their rate-limited
        # fall after it (10 /s: <= 85 ms for duty cycles <= 0.85).
        off = record.motors_off_ns * 1e-9
        assert off - 0.09 <= trial['task_start_s'] <= off
        # The hand's move ends when it stays within 1 mm: in the last 0.25 s of its minimum-jerk
        # move, read within 1 mm of where it ends.
        assert record.move_end_ns * 1e-9 - 0.25 <= trial['hand_end_s'] <= record.move_end_ns * 1e-9 + 0.1
        assert np.linalg.norm(np.array(trial['hand_final_m']) - record.decision.final_m) < 1e-3
        distance = np.linalg.norm(record.trial.target - CENTRE)
        truth = np.linalg.norm(record.decision.final_m - record.trial.target) / distance
        assert trial['normalised_position_error'] == pytest.approx(truth, abs=1.5e-3 / distance)
    conditions = report['summary']['conditions']
    assert conditions['kinematic']['trials'] == conditions['dynamic']['trials'] == 4
    assert conditions['catch']['trials'] == 2
