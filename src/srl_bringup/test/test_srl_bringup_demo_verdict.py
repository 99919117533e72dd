"""The demo reports what happened (issue 16, item 7): the live-vs-offline verdict on constructed
metrics, play's progress lines and the demo's relay of them, the plots' units and time span."""

import io
import math

import numpy as np
import pytest

from srl_bringup.live.plots import joint_axis_label, time_span
from srl_bringup.live.progress import Progress
from srl_bringup.live.session import progress_lines
from srl_bringup.live.verdict import (
    DIFFERING_COMMANDS_TOLERANCE,
    LOST_INPUTS_TOLERANCE,
    TOLERANCES,
    Check,
    pair_checks,
    verdict,
)


def agreement(identical=1000, differing=0, offline_only=0, difference=0.0, first=None, last=None):
    offline = identical + differing + offline_only
    return {'live': identical + differing, 'offline': offline, 'identical': identical,
            'differing': differing, 'live_only': 0, 'offline_only': offline_only, 'max_shift_s': 0.0,
            'max_abs_difference': difference,
            'first_difference_s': first, 'last_difference_s': last,
            'first_lost_s': 31.1 if offline_only else None, 'last_lost_s': 34.8 if offline_only else None}


def ur(successes, outcomes, pulses=8):
    return {'trials': 4, 'breakdown': {'success': successes, 'NE': 0, 'TE': 0, 'WE': 4 - successes},
            'outcomes': outcomes,
            'display': {'pulses_at_their_contact': pulses, 'pulses': {'left': 4, 'right': 4},
                        'tactor_max_deviation_deg': 0.0}}


def pairs(**changes):
    """Four pairs whose live metrics equal offline's, with ``changes`` per HMI applied."""
    ok_ur = ['success'] * 4
    result = {
        'ikns': {'pair': 'ikns_node -> extra_finger', 'agreement': agreement(),
                 'live': {'swivel_correlation': -0.999}, 'offline': {'swivel_correlation': -0.9999}},
        'gaze_breath': {'pair': 'gaze_breath_node -> planar_xra', 'agreement': agreement(),
                        'live': ur(4, ok_ur), 'offline': ur(4, ok_ur)},
        'emg': {'pair': 'emg_node -> panda', 'agreement': agreement(),
                'live': {'score': 4, 'normalised_trial_time': 1.25, 'trial_times_s': [1.0, 2.0, 1.5]},
                'offline': {'score': 4, 'normalised_trial_time': 1.25, 'trial_times_s': [1.0, 2.0, 1.5]}},
        'ekns': {'pair': 'ekns_node -> pouring_panda', 'agreement': agreement(),
                 'live': {'trials': 2, 'error_mean_g': 5.3, 'errors_g': [4.0, 6.6]},
                 'offline': {'trials': 2, 'error_mean_g': 5.3, 'errors_g': [4.0, 6.6]}},
    }
    for hmi, change in changes.items():
        change(result[hmi])
    return result


def test_live_as_offline_is_ok_and_says_so_per_pair():
    ok, lines = verdict(pairs())
    assert ok
    assert 'ikns_node -> extra_finger: live as offline' in lines
    assert not any('DIFFERS' in line for line in lines)


def test_the_issues_run_is_not_ok_a_lost_trial_and_differing_commands_are_named():
    # Issue 16: live gaze/breath 3/4 (one WE) against 4/4 offline, 145 of 1039 commands differing
    # by up to 2.0.
    def lost_trial(pair):
        pair['live'] = ur(3, ['success', 'success', 'WE', 'success'], pulses=6)
        pair['agreement'] = agreement(identical=894, differing=145, difference=2.0, first=31.2, last=58.0)

    ok, lines = verdict(pairs(gaze_breath=lost_trial))
    assert not ok
    text = '\n'.join(lines)
    assert 'gaze_breath_node -> planar_xra: live differs from offline in 2 of 4 checks' in text
    assert ('DIFFERS UR successes: live 3, offline 4 (live worse by 1, tolerance 0); '
            'trial 2: live WE, offline success') in text
    assert 'DIFFERS contact pulses at their contact: live 6, offline 8 (live worse by 2, tolerance 0)' in text
    # The closed loop's commands are reported with where and by how much, not judged.
    assert ('info    share of commands differing: live 0.1396, offline 0 (live worse by 0.1396, not judged); '
            '145 of 1039 differ by up to 2, between 31.2 and 58.0 s of session time') in text
    assert 'emg_node -> panda: live as offline' in text


@pytest.mark.parametrize('hmi,change,metric', [
    ('ikns', lambda p: p['live'].update(swivel_correlation=0.98), '|r(command, true swivel)|'),
    ('emg', lambda p: p['live'].update(score=3, trial_times_s=[1.0, 2.0, 1.5]), 'targets reached'),
    ('emg', lambda p: p['live'].update(normalised_trial_time=1.31), 'eq. 6.9 normalised trial time'),
    ('ekns', lambda p: p['live'].update(error_mean_g=27.5, errors_g=[40.0, 15.0]), 'mean pour error [g]'),
    ('ekns', lambda p: p['live'].update(trials=1), 'pours'),
])
def test_a_metric_worse_live_beyond_its_tolerance_fails_the_verdict(hmi, change, metric):
    ok, lines = verdict(pairs(**{hmi: change}))
    assert not ok
    assert next(line for line in lines if 'DIFFERS' in line).strip().startswith(f'DIFFERS {metric}:')


def test_within_tolerance_or_better_live_is_ok():
    def slightly_worse(pair):
        # The measured run: every EKNS command identical, the pours 1.4 g worse (the robot's
        # control on /clock integrates real timing): within 2.6 g.
        pair['live'].update(error_mean_g=6.662, errors_g=[8.14, 5.18])

    def better(pair):
        pair['live'].update(normalised_trial_time=1.0)

    ok, lines = verdict(pairs(ekns=slightly_worse, emg=better))
    assert ok
    assert ('ok      mean pour error [g]: live 6.662, offline 5.3 (live worse by 1.362, within 2.6); '
            'pour 0: live 8.14 g, offline 4 g, pour 1: live 5.18 g, offline 6.6 g') in '\n'.join(lines)


def test_the_pour_errors_say_which_pour_differs():
    checks = pair_checks('ekns', pairs(ekns=lambda p: p['live'].update(error_mean_g=27.5,
                                                                        errors_g=[4.0, 51.0]))['ekns'])
    error = next(c for c in checks if c.metric == 'mean pour error [g]')
    assert not error.ok and error.shortfall == pytest.approx(22.2)
    assert error.where == 'pour 1: live 51 g, offline 6.6 g'


def test_lost_inputs_beyond_two_percent_fail_with_their_time_span():
    def lossy(pair):
        pair['agreement'] = agreement(identical=3093, offline_only=392)

    ok, lines = verdict(pairs(ikns=lossy))
    assert not ok
    line = next(line for line in lines if 'inputs lost' in line)
    assert line.strip() == ('DIFFERS share of inputs lost live: live 0.1125, offline 0 (live worse by '
                            '0.1125, tolerance 0.02); 392 of 3485 inputs, between 31.1 and 34.8 s of '
                            'session time')
    # The measured 37 of 3485 (1.1 %, |r| held) is within; 71 (2.04 %) is not.
    def lost(count):
        return pairs(ikns=lambda p: p.update(agreement=agreement(identical=3485 - count, offline_only=count)))

    assert verdict(lost(37))[0] and not verdict(lost(71))[0]


def test_open_loop_commands_differing_beyond_one_percent_fail():
    ok, _ = verdict(pairs(emg=lambda p: p.update(agreement=agreement(identical=320, differing=14,
                                                                      difference=0.3))))
    assert not ok


def test_a_missing_live_value_is_worse_than_any_tolerance():
    check = Check('emg', 'eq. 6.9 normalised trial time', None, 1.25, 0.05, False)
    assert check.shortfall == math.inf and not check.ok and 'no live value' in check.line()
    assert Check('emg', 'x', None, None, 0.0, False).ok  # neither side has one: nothing to compare


def test_tolerances_are_stated_for_every_pair_and_the_count_metrics_allow_nothing():
    assert {hmi for hmi, _ in TOLERANCES} == {'ikns', 'gaze_breath', 'emg', 'ekns'}
    for metric in ('UR successes', 'targets reached', 'pours', 'contact pulses at their contact'):
        assert all(v == 0.0 for (_, m), v in TOLERANCES.items() if m == metric)
    assert LOST_INPUTS_TOLERANCE == 0.02
    assert set(DIFFERING_COMMANDS_TOLERANCE) == {'ikns', 'gaze_breath', 'emg', 'ekns'}


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_into_a_log_is_a_line_with_bag_time_and_messages(monkeypatch):
    clock = iter([0.0, 1.0, 2.5, 3.0, 10.0])
    monkeypatch.setattr('srl_bringup.live.progress.time.monotonic', lambda: next(clock))
    stream = io.StringIO()
    progress = Progress('play', stream=stream, period=0.25)  # not a terminal: >= 2 s apart
    for done, messages in ((0.0, 1), (1.0, 90), (2.5, 250), (3.0, 300), (10.0, 999)):
        progress.update(done, 10.0, messages)
    lines = stream.getvalue().splitlines()
    assert lines == ['play [..............................]     0.0 / 10.0 s   0 %, 1 messages',
                     'play [########......................]     2.5 / 10.0 s  25 %, 250 messages',
                     'play [##############################]    10.0 / 10.0 s 100 %, 999 messages']
    assert progress_lines('\n'.join(['[INFO] x', *lines, 'play: published 999 messages'])) == lines


def test_progress_on_a_terminal_redraws_in_place(monkeypatch):
    clock = iter([0.0, 0.3])
    monkeypatch.setattr('srl_bringup.live.progress.time.monotonic', lambda: next(clock))
    stream = Terminal()
    progress = Progress('play', stream=stream, period=0.25)
    progress.update(1.0, 4.0, 10)
    progress.update(2.0, 4.0, 20)
    progress.finish()
    assert stream.getvalue().count('\r') == 2 and stream.getvalue().endswith('20 messages\n')


def test_the_robot_plots_name_their_joint_units():
    # sim_robots: the finger's flexion is closure x pi/2 rad; the XRA's rotation rad, extension m.
    assert joint_axis_label('extra_finger') == 'finger flexion [rad] (= closure x pi/2)'
    assert joint_axis_label('planar_xra') == 'xra_rotation [rad], xra_extension [m]'
    assert joint_axis_label('pouring_panda') == joint_axis_label('panda') == 'joint angle [rad]'


def test_the_time_axis_spans_the_commands_not_the_robots_whole_run():
    live = [(t, None) for t in np.arange(100.0, 121.0)]  # 21 s of commands
    offline = [(t, None) for t in np.arange(100.0, 120.0)]
    assert time_span(live, offline) == (100.0, 120.0) and time_span([], []) is None
