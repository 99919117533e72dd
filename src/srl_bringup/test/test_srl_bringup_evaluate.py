"""Metrics on constructed outputs with known values, and the ViPro evaluation of a bag."""

import json

import numpy as np
import pytest
from scipy import stats

from srl_bringup.evaluation.vipro import (
    cohens_d,
    evaluate_vipro,
    normalised_position_error,
    position_rmse,
    radius_rmse,
    rmse,
)
from srl_common.bag_types import srl_typestore
from srl_common.bags import MessageFactory, write_bag


def test_rmse_of_a_constant_offset_is_the_offset():
    assert rmse(np.full(10, 0.3), np.full(10, 0.5)) == pytest.approx(0.2)


def test_radius_rmse_skips_the_initial_alignment():
    times = np.arange(0.0, 10.0, 0.5)  # 20 samples; the first 10 within 5 s
    target = np.full(20, 0.40)
    radius = np.where(times < 5.0, 0.90, 0.40 + np.where(np.arange(20) % 2, 0.03, -0.03))
    assert radius_rmse(times, radius, target, skip_s=5.0) == pytest.approx(0.03)
    assert radius_rmse(times, radius, target) == pytest.approx(np.sqrt((10 * 0.25 + 10 * 0.03**2) / 20))


def test_position_rmse_uses_the_euclidean_error_per_sample():
    times = np.arange(4.0)
    target = np.zeros((4, 3))
    position = np.array([[0.03, 0.04, 0.0], [0.0, 0.0, 0.05], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    assert position_rmse(times, position, target) == pytest.approx(np.sqrt(2 * 0.05**2 / 4))


def test_normalised_position_error_divides_by_start_target_distance():
    errors = normalised_position_error(
        hand_final=[[0.53, 0.44], [0.0, 0.1]],
        robot_final=[[0.5, 0.4], [0.0, 0.0]],
        start=[[0.5, 0.0], [0.0, 0.0]],
        target=[[0.5, 0.4], [0.2, 0.0]],
    )
    np.testing.assert_allclose(errors, [0.05 / 0.4, 0.1 / 0.2])
    with pytest.raises(ValueError, match='coincide'):
        normalised_position_error([0, 0], [0, 0], [1, 1], [1, 1])


def test_cohens_d_is_the_pooled_sd_effect_size_of_scipys_t_test():
    rng = np.random.default_rng(2)
    for n1, n2 in ((20, 20), (20, 10), (5, 7)):
        a, b = rng.normal(0.5, 0.1, n1), rng.normal(1.2, 0.7, n2)
        t = stats.ttest_ind(b, a, equal_var=True).statistic  # Student's t, pooled variance
        assert cohens_d(a, b) == pytest.approx(t * np.sqrt(1 / n1 + 1 / n2), rel=1e-12)
    assert cohens_d([1.0, 2.0], [3.0, 4.0]) == pytest.approx(2 / np.sqrt(0.5))
    with pytest.raises(ValueError, match='two values'):
        cohens_d([1.0], [1.0, 2.0])


S = 1_000_000_000
MS = 1_000_000
CENTRE = np.array([0.5, 0.4])
#: (condition, target, hand final, hand's reaction after the robot's stop (s), hand move (s))
TRIALS = [('kinematic', (0.6125, 0.5), (0.62, 0.52), 1.5, 1.0),
          ('dynamic', (0.3875, 0.3), (0.42, 0.36), 2.0, 1.2),
          ('kinematic catch', (0.4625, 0.2), (0.55, 0.55), 1.0, 1.5),
          ('kinematic', (0.5375, 0.6), (0.53, 0.58), 1.6, 1.1),
          ('dynamic', (0.6125, 0.2), (0.58, 0.29), 2.4, 0.9),
          ('dynamic catch', (0.3875, 0.6), (0.6, 0.35), 1.2, 1.3)]


def constructed_session(feedback=False):
    """Each trial (12 s): the robot moves at constant speed over 2 s from the centre to the
    target, 25 Hz poses, holds, heads back at 9 s; the hand (10 Hz) leaves the centre at the
    reaction after the robot's still onset, moves linearly, holds, returns at 9 s. With
    ``feedback``: 100 Hz duty cycles, on while moving, off 60 ms after the still onset."""
    typestore = srl_typestore()
    make, t = MessageFactory(typestore), typestore.types

    def point(time_ns, xz):
        return t['geometry_msgs/msg/PointStamped'](
            header=make.header(time_ns), point=t['geometry_msgs/msg/Point'](x=xz[0], y=0.0, z=xz[1]))

    def pose(time_ns, xz):
        return t['geometry_msgs/msg/PoseStamped'](
            header=make.header(time_ns), pose=t['geometry_msgs/msg/Pose'](
                position=t['geometry_msgs/msg/Point'](x=xz[0], y=0.0, z=xz[1]),
                orientation=t['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)))

    def duty(time_ns, on):
        return t['srl_interfaces/msg/VibrotactileCommand'](
            header=make.header(time_ns), motor_ids=['1A', '1B', '2A', '2B'],
            duty_cycles=np.array([0.5, 0.0, 0.0, 0.3]) if on else np.zeros(4), pwm_period=1e-3,
            supply_voltage=3.6, catch_trial=False)

    messages, truth = [], []
    for k, (condition, target, final, reaction, move) in enumerate(TRIALS):
        begin = (k * 12 + 1) * S
        target, final = np.array(target), np.array(final)
        messages.append(('/vipro/trial', 'std_msgs/msg/String', begin,
                         t['std_msgs/msg/String'](data=condition)))
        messages.append(('/vipro/target', 'geometry_msgs/msg/PointStamped', begin, point(begin, target)))
        still = begin + 2200 * MS  # arrival at 2 s (the last moving pose), + still_time 0.2 s
        hand_start, hand_end = still + round(reaction * S), still + round((reaction + move) * S)
        for i in range(300):  # 12 s of poses
            now = begin + i * 40 * MS
            back = (now - begin - 9 * S) / (2 * S)
            f = min(i * 0.04 / 2.0, 1.0) if back < 0 else max(1 - back, 0)
            messages.append(('/panda/end_effector', 'geometry_msgs/msg/PoseStamped', now,
                             pose(now, CENTRE + f * (target - CENTRE))))
        for i in range(120):  # 10 Hz hand, stamped 3 ms after the poses' grid
            now = begin + i * 100 * MS + 3 * MS
            back = (now - begin - 9 * S) / S
            g = np.clip((now - hand_start) / (hand_end - hand_start), 0, 1) if back < 0 else max(1 - back, 0)
            messages.append(('/vipro/hand', 'geometry_msgs/msg/PointStamped', now,
                             point(now, CENTRE + g * (final - CENTRE))))
        if feedback:
            for i in range(1200):
                now = begin + i * 10 * MS
                messages.append(('/feedback/vibrotactile', 'srl_interfaces/msg/VibrotactileCommand', now,
                                 duty(now, begin + 40 * MS <= now < still + 60 * MS)))
        first_hand_end = begin + 3 * MS + -(-(hand_end - begin - 3 * MS) // (100 * MS)) * 100 * MS
        truth.append({'still': still, 'motors_off': still + 60 * MS, 'hand_end': first_hand_end,
                      'target': target, 'final': final})
    return sorted(messages, key=lambda m: m[2]), truth


@pytest.mark.parametrize('feedback', [False, True])
def test_vipro_evaluation_of_a_constructed_session(tmp_path, feedback):
    messages, truth = constructed_session(feedback)
    write_bag(tmp_path / 'vipro', messages, srl_typestore())
    report = evaluate_vipro(tmp_path / 'vipro', tmp_path / 'out')
    assert len(report['trials']) == len(TRIALS)
    for trial, expected, (condition, *_) in zip(report['trials'], truth, TRIALS, strict=True):
        distance = np.linalg.norm(expected['target'] - CENTRE)
        start = (expected['motors_off'] if feedback else expected['still']) * 1e-9
        assert trial['condition'] == condition and trial['catch'] == condition.endswith('catch')
        assert trial['robot_still_s'] == pytest.approx(expected['still'] * 1e-9, abs=1e-9)
        assert trial['task_start_s'] == pytest.approx(start, abs=1e-9)
        # The hand is read where its move ends (its first sample at the final point), not before.
        np.testing.assert_allclose(trial['hand_final_m'], expected['final'], atol=1e-12)
        assert trial['hand_end_s'] == pytest.approx(expected['hand_end'] * 1e-9, abs=1e-9)
        error = np.linalg.norm(expected['final'] - expected['target'])
        assert trial['absolute_error_m'] == pytest.approx(error, abs=1e-12)
        assert trial['normalised_position_error'] == pytest.approx(error / distance, rel=1e-9)
        task_time = (expected['hand_end'] * 1e-9 - start)
        assert trial['task_time_s'] == pytest.approx(task_time, abs=1e-9)
        assert trial['normalised_task_time_s_per_m'] == pytest.approx(task_time / distance, rel=1e-9)
    summary = report['summary']
    errors = {c: [t['normalised_position_error'] for t in report['trials'] if t['condition'] in c.split('|')]
              for c in ('kinematic', 'dynamic', 'kinematic catch|dynamic catch')}
    conditions = summary['conditions']
    assert conditions['kinematic']['trials'] == 2 and conditions['catch']['trials'] == 2
    assert conditions['kinematic catch']['trials'] == conditions['dynamic catch']['trials'] == 1
    assert conditions['dynamic']['normalised_position_error']['mean'] == pytest.approx(
        np.mean(errors['dynamic']))
    assert conditions['catch']['normalised_position_error']['sd'] == pytest.approx(
        np.std(errors['kinematic catch|dynamic catch'], ddof=1))
    d = summary['cohens_d']
    assert d['kinematic vs dynamic']['normalised_position_error'] == pytest.approx(
        cohens_d(errors['kinematic'], errors['dynamic']))
    assert d['kinematic vs catch']['normalised_position_error'] > 0  # catch trials err more
    saved = json.loads((tmp_path / 'out' / 'vipro.json').read_text())
    assert saved['summary'] == json.loads(json.dumps(summary))
    assert len(saved['per_target']) == 4  # the informative trials' targets
    assert (tmp_path / 'out' / 'vipro.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
