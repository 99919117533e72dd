"""Seed 000's task metrics (experiments 1-4) from output bags, as JSON and PNG (no rclpy).

The hand is the arm model's hand point of ``/human/joint_states`` (``HumanArmModel``, as
``ikns_node`` with ``use_hand_pose: false``); commands are matched to it by stamp (the
decoder stamps each command with its joint state's). Trials start at ``/ikns/task/trial``
(see ``generate_ikns_tasks``). What an output bag must hold, per task:

- ``radius`` (exp. 1, section 6.2): ``/ikns/task/trial``, ``/ikns/task/target_value`` (target
  radius, m), ``/srl/command`` (the ``ikns`` core, ``output_mapping:=radius``: 1 = 100 cm),
  ``/human/joint_states``; ``/ikns/task/target`` (sphere centre) in dual-task trials.
  Radius RMSE and (dual task) position RMSE of the hand to the centre, RMSE_t =
  sqrt(1/N sum (y_t,i - y_i)^2) (section 6.2), both after the initial 5 s phase. With
  ``/ikns/true_swivel`` (the generator's ground truth) also the decoder's tracking of it.
- ``reaching`` (exp. 2, section 7.2): ``/ikns/task/trial``, ``/ikns/task/target`` (position,
  orientation about x), ``/ikns/task/rest``, ``/srl/command`` (``output_mapping:=orientation``:
  0..1 = -100..100 deg), ``/human/joint_states``. Per target (active 10 s): reached
  (position within t_p = 0.03 r_t and orientation within t_o = 3.6 deg at once), held (matched
  for >= 1 s without a break), holding time (longest matched stretch within the 10 s),
  angular error (mean |cursor - target| orientation while the position is within t_p), the
  movement time MT_R (to the first match) and the throughput ID_S / MT_R with
  ID_S = log2(r_t / (2 t_p) + 1) + log2(theta / (2 t_o) + 1) (the seed's ID_xyz without its
  fitted azimuth terms).
- ``pick_place`` (exp. 3, section 8.2): ``/ikns/task/target`` (the four corners, in the
  clockwise order, the cube starting on the first), ``/ikns/task/trial``,
  ``/extra_finger/contacts`` (the ``extra_finger`` core with ``object_width:=0.06``),
  ``/human/joint_states``. A target position counts when the cube, grasped at its corner,
  is released within 4 cm (horizontally) of the next corner and the hand then rises by
  >= 8 cm ("around 10 cm") before the next grasp, within the time limit (3 min).
- ``pouring`` (exp. 4, section 9.2): ``/ikns/task/trial``, ``/ikns/task/target_value`` (g),
  ``/panda/joint_states`` (the ``panda`` core, joint 7 driven by the ``velocity`` mapping),
  ``/human/joint_states``; ``/srl/command`` is plotted when present. Error
  epsilon = |poured - target| g (poured by ``srl_bringup.subjects.pouring``'s tilt model) and the
  completion time tau from the glass leaving its start (hand > 2 cm from where it was at
  the trial start) to its return (back within 1 cm).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ikns_node.core.arm_model import HUMAN_ARM_JOINTS, HumanArmModel
from srl_bringup.evaluation.reports import save_figure, write_json
from srl_bringup.evaluation.vipro import position_rmse, radius_rmse, rmse
from srl_bringup.subjects.ikns_subject import SWIVEL_TOPIC
from srl_bringup.subjects.ikns_tasks import (
    REST_TOPIC,
    TARGET_TOPIC,
    TARGET_VALUE_TOPIC,
    TRIAL_TOPIC,
    wrap_orientation_deg,
)
from srl_bringup.subjects.pouring import POUR_THRESHOLD_RAD, poured_mass
from srl_common.bags import BagError, SessionBag
from srl_common.conversions import JointNameMap, stamp_to_nanoseconds

COMMAND_TOPIC = '/srl/command'
JOINT_TOPIC = '/human/joint_states'
CONTACT_TOPIC = '/extra_finger/contacts'
PANDA_TOPIC = '/panda/joint_states'
#: The topics each task's evaluation needs (an output bag of the task: session + cores).
REQUIRED_TOPICS = {
    'radius': (TRIAL_TOPIC, TARGET_VALUE_TOPIC, COMMAND_TOPIC, JOINT_TOPIC),
    'reaching': (TRIAL_TOPIC, TARGET_TOPIC, REST_TOPIC, COMMAND_TOPIC, JOINT_TOPIC),
    'pick_place': (TARGET_TOPIC, TRIAL_TOPIC, CONTACT_TOPIC, JOINT_TOPIC),
    'pouring': (TRIAL_TOPIC, TARGET_VALUE_TOPIC, PANDA_TOPIC, JOINT_TOPIC),
}

INITIAL_PHASE_S = 5.0  # exp. 1: alignment phase, excluded
RADIUS_PHASE_S = 5.0  # exp. 1: each target radius lasts 5 s
RADIUS_FULL_SCALE_M = 1.0  # radius mapping: command 1 stands for 100 cm
TARGET_ACTIVE_S = 10.0  # exp. 2
HOLD_MIN_S = 1.0  # exp. 2: holding success threshold
POSITION_TOLERANCE_FRACTION = 0.03  # exp. 2: t_p = 0.03 r_t (max target distance)
ORIENTATION_TOLERANCE_DEG = 3.6  # exp. 2: t_o, 4 % of the 90 deg maximum orientation
ORIENTATION_RANGE_DEG = 100.0  # orientation mapping: 0..1 = -100..100 deg
TIME_LIMIT_S = 180.0  # exp. 3: 3 min
PLACE_TOLERANCE_M, RAISE_M = 0.04, 0.08  # exp. 3
LIFT_M, PLACED_M = 0.02, 0.01  # exp. 4
POUR_JOINT = 'panda_joint7'


# ----------------------------------------------------------------------------- reading

def read_topics(bag_path: Path | str, required: tuple[str, ...], optional: tuple[str, ...] = ()) -> dict:
    """``topic -> [(time s, msg)]``: header stamps, else log times. Missing required: BagError."""
    with SessionBag(bag_path) as bag:
        present = {t.name for t in bag.topics}
    missing = [t for t in required if t not in present]
    if missing:
        raise BagError(f'{bag_path} lacks {", ".join(missing)}: evaluate an output bag of this task '
                       '(see srl_bringup.evaluation.ikns for what each task needs)')
    wanted = [t for t in (*required, *optional) if t in present]
    series: dict[str, list] = {t: [] for t in (*required, *optional)}
    with SessionBag(bag_path, topics=wanted) as bag:
        for topic, time_ns, msg in bag.messages():
            stamp = stamp_to_nanoseconds(msg.header.stamp) if hasattr(msg, 'header') else time_ns
            series[topic].append((stamp * 1e-9, msg))
    return series


def hand_track(joint_states: list) -> tuple[np.ndarray, np.ndarray]:
    """(times s, hand positions (S, 3) m) of ``/human/joint_states`` by the arm model."""
    arm, names = HumanArmModel(), JointNameMap(list(HUMAN_ARM_JOINTS))
    times = np.array([t for t, _ in joint_states])
    hand = np.array([arm.hand_position(names.read(m, 'position')) for _, m in joint_states]).reshape(-1, 3)
    return times, hand


def _position(msg) -> np.ndarray:
    p = msg.pose.position if hasattr(msg, 'pose') else msg.point
    return np.array([p.x, p.y, p.z])


def _trial_windows(series: dict, end_s: float) -> list[tuple[float, float, str]]:
    starts = [(t, m.data) for t, m in series[TRIAL_TOPIC]]
    if not starts:
        raise BagError(f'no {TRIAL_TOPIC} message: the bag holds no trial')
    ends = [t for t, _ in starts[1:]] + [end_s]
    return [(t, end, condition) for (t, condition), end in zip(starts, ends, strict=True)]


def _commands(series: dict) -> tuple[np.ndarray, np.ndarray]:
    valid = [(t, m.values[0]) for t, m in series[COMMAND_TOPIC] if m.valid and len(m.values)]
    rows = np.array(valid).reshape(-1, 2)
    return rows[:, 0], rows[:, 1]


def _write(out_dir: Path | str, name: str, report: dict, plot) -> dict:
    """``<name>.json`` and ``<name>.png`` (``plot(pyplot)`` returns the figure), atomically."""
    out_dir = Path(out_dir)
    write_json(out_dir / f'{name}.json', report)
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    figure = plot(plt)
    figure.tight_layout()
    figure.set_dpi(80)
    save_figure(figure, out_dir / f'{name}.png')
    plt.close(figure)
    report['files'] = [str(out_dir / f'{name}.json'), str(out_dir / f'{name}.png')]
    return report


def _mean(values: list) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


# ----------------------------------------------------------------------------- exp. 1

def target_at(times_s: np.ndarray, change_times_s: np.ndarray, values: np.ndarray) -> np.ndarray:
    """The piecewise-constant target (the last change at or before each time)."""
    index = np.searchsorted(change_times_s, times_s, side='right') - 1
    return np.asarray(values, float)[np.clip(index, 0, None)]


def swivel_tracking(times_s: np.ndarray, radius_m: np.ndarray, truth_times_s: np.ndarray,
                    swivel_rad: np.ndarray) -> dict:
    """How closely the decoded radius follows the ground-truth swivel (not a seed metric):
    the correlation, and the RMSE (cm) to the least-squares affine map of the swivel (the
    decoder's own error, apart from the subject's). Each command takes the truth nearest in
    time (the generator writes it 1 ns after the joint state)."""
    last = len(truth_times_s) - 1
    right = np.clip(np.searchsorted(truth_times_s, times_s), 0, last)
    left = np.clip(right - 1, 0, last)
    closer_left = np.abs(truth_times_s[left] - times_s) <= np.abs(truth_times_s[right] - times_s)
    index = np.where(closer_left, left, right)
    swivel, radius = swivel_rad[index], radius_m
    design = np.column_stack([swivel, np.ones_like(swivel)])
    fit, *_ = np.linalg.lstsq(design, radius, rcond=None)
    return {'samples': int(radius.size), 'correlation': float(np.corrcoef(swivel, radius)[0, 1]),
            'affine_fit_rmse_cm': 100 * rmse(radius, design @ fit),
            'radius_per_swivel_m_rad': float(fit[0])}


def evaluate_radius(bag_path: Path | str, out_dir: Path | str) -> dict:
    """Exp. 1 radius RMSE (cm) per trial and, in dual-task trials, position RMSE (cm)."""
    series = read_topics(bag_path, REQUIRED_TOPICS['radius'], (TARGET_TOPIC, SWIVEL_TOPIC))
    cmd_t, value = _commands(series)
    radius = value * RADIUS_FULL_SCALE_M
    change_t = np.array([t for t, _ in series[TARGET_VALUE_TOPIC]])
    change_v = np.array([m.data for _, m in series[TARGET_VALUE_TOPIC]])
    hand_t, hand = hand_track(series[JOINT_TOPIC])
    centres = series[TARGET_TOPIC]
    trials, curves = [], []
    for k, (begin, next_begin, condition) in enumerate(_trial_windows(series, np.inf)):
        changes = change_t[(change_t >= begin) & (change_t < next_begin)]
        end = min(next_begin, changes[-1] + RADIUS_PHASE_S) if changes.size else next_begin
        inside = (cmd_t >= begin) & (cmd_t < end)
        target = target_at(cmd_t[inside], change_t, change_v)
        keep = cmd_t[inside] - begin >= INITIAL_PHASE_S
        if not keep.any():
            raise BagError(f'{bag_path}: trial {k} has no valid /srl/command after its initial phase')
        trial = {'trial': k, 'condition': condition,
                 'radius_rmse_cm': 100 * radius_rmse(cmd_t[inside] - begin, radius[inside], target,
                                                     INITIAL_PHASE_S)}
        centre = next((_position(m) for t, m in centres if begin <= t < end), None)
        position_error = None
        if centre is not None:
            at = (hand_t >= begin) & (hand_t < end)
            trial['position_rmse_cm'] = 100 * position_rmse(hand_t[at] - begin, hand[at],
                                                            np.tile(centre, (at.sum(), 1)), INITIAL_PHASE_S)
            position_error = (hand_t[at] - begin, np.linalg.norm(hand[at] - centre, axis=1))
        trials.append(trial)
        curves.append((cmd_t[inside] - begin, radius[inside], target, position_error))
    summary = {'trials': len(trials)}
    for condition in sorted({t['condition'] for t in trials}):
        summary[f'radius_rmse_cm_{condition}'] = _mean([t['radius_rmse_cm'] for t in trials
                                                        if t['condition'] == condition])
    summary['position_rmse_cm'] = _mean([t.get('position_rmse_cm') for t in trials])
    if series[SWIVEL_TOPIC]:
        truth_t = np.array([t for t, _ in series[SWIVEL_TOPIC]])
        truth = np.array([m.data for _, m in series[SWIVEL_TOPIC]])
        summary['decoder_vs_true_swivel'] = swivel_tracking(cmd_t, radius, truth_t, truth)
    report = {'task': 'radius', 'bag': str(bag_path), 'trials': trials, 'summary': summary}

    def plot(plt):
        figure, axes = plt.subplots(2, len(curves), figsize=(6 * len(curves), 6), squeeze=False)
        for k, (t, actual, target, error) in enumerate(curves):
            top, bottom = axes[0, k], axes[1, k]
            top.axvspan(INITIAL_PHASE_S, t[-1] if t.size else INITIAL_PHASE_S, color='g', alpha=0.08)
            top.step(t, 100 * target, where='post', label='target radius')
            top.plot(t, 100 * actual, lw=0.8, label='IKNS radius')
            top.set(title=f'trial {k} ({trials[k]["condition"]}): RMSE {trials[k]["radius_rmse_cm"]:.1f} cm',
                    ylabel='radius [cm]')
            top.legend(fontsize=8)
            if error is not None:
                bottom.plot(error[0], 100 * error[1], lw=0.8)
                bottom.axvspan(INITIAL_PHASE_S, error[0][-1], color='g', alpha=0.08)
            bottom.set(xlabel='time in trial [s]', ylabel='hand-centre distance [cm]',
                       title='primary task (dual task only)')
        return figure

    return _write(out_dir, 'radius', report, plot)


# ----------------------------------------------------------------------------- exp. 2

def matched_runs(times_s: np.ndarray, matched: np.ndarray, end_s: float) -> list[tuple[float, float]]:
    """(start, duration) of each matched stretch: from its first matched sample to the next
    unmatched sample (or ``end_s``)."""
    runs, start = [], None
    for t, m in zip(times_s, matched, strict=True):
        if m and start is None:
            start = t
        elif not m and start is not None:
            runs.append((start, t - start))
            start = None
    if start is not None:
        runs.append((start, end_s - start))
    return runs


def spatial_index_of_difficulty(distance_m: float, tolerance_m: float, angle_deg: float,
                                angle_tolerance_deg: float) -> float:
    """ID_S = ID_xyz + ID_theta = log2(r_t / (2 t_p) + 1) + log2(theta / (2 t_o) + 1), bits."""
    id_xyz = np.log2(distance_m / (2 * tolerance_m) + 1)
    return float(id_xyz + np.log2(abs(angle_deg) / (2 * angle_tolerance_deg) + 1))


def reaching_trial(times_s: np.ndarray, positions: np.ndarray, orientations_deg: np.ndarray,
                   target: np.ndarray, target_deg: float, position_tolerance_m: float,
                   orientation_tolerance_deg: float = ORIENTATION_TOLERANCE_DEG,
                   active_s: float = TARGET_ACTIVE_S, hold_min_s: float = HOLD_MIN_S) -> dict:
    """Exp. 2 metrics of one target (times from its appearance, s): section 7.2 (i)-(iv)."""
    inside = (times_s >= 0) & (times_s < active_s)
    times_s, positions, orientations_deg = times_s[inside], positions[inside], orientations_deg[inside]
    near = np.linalg.norm(positions - target, axis=1) <= position_tolerance_m
    angular = np.abs(wrap_orientation_deg(orientations_deg - target_deg))
    matched = near & (angular <= orientation_tolerance_deg)
    runs = matched_runs(times_s, matched, active_s)
    holding = max((d for _, d in runs), default=0.0)
    return {'reached': bool(runs), 'held': bool(holding >= hold_min_s), 'holding_time_s': float(holding),
            'angular_error_deg': float(np.mean(angular[near])) if near.any() else None,
            'movement_time_s': float(runs[0][0]) if runs else None}


def evaluate_reaching(bag_path: Path | str, out_dir: Path | str) -> dict:
    """Exp. 2 reaching/holding success rates, holding time, angular error and throughput."""
    series = read_topics(bag_path, REQUIRED_TOPICS['reaching'])
    # Both stamps are the same integer nanoseconds times 1e-9, so equal floats.
    hand_by_stamp = dict(zip(*hand_track(series[JOINT_TOPIC]), strict=True))
    rows = [(t, v, hand_by_stamp[t]) for t, v in zip(*_commands(series), strict=True) if t in hand_by_stamp]
    if not rows:
        raise BagError(f'{bag_path}: no /srl/command matches a /human/joint_states stamp')
    cmd_t = np.array([r[0] for r in rows])
    orientation = -ORIENTATION_RANGE_DEG + 2 * ORIENTATION_RANGE_DEG * np.array([r[1] for r in rows])
    cursor = np.array([r[2] for r in rows])
    rest = _position(series[REST_TOPIC][0][1])
    targets = [(t, _position(m), np.rad2deg(2 * np.arctan2(m.pose.orientation.x, m.pose.orientation.w)))
               for t, m in series[TARGET_TOPIC]]
    r_t = max(np.linalg.norm(p - rest) for _, p, _ in targets)
    t_p = POSITION_TOLERANCE_FRACTION * r_t
    trials = []
    for k, (begin, _, _) in enumerate(_trial_windows(series, np.inf)):
        _, position, angle = min(targets, key=lambda target: abs(target[0] - begin))
        angle = float(wrap_orientation_deg(angle))
        result = reaching_trial(cmd_t - begin, cursor, orientation, position, angle, t_p)
        index = spatial_index_of_difficulty(np.linalg.norm(position - rest), t_p, angle,
                                            ORIENTATION_TOLERANCE_DEG)
        mt = result['movement_time_s']
        trials.append({'trial': k, 'target_m': position.tolist(), 'target_orientation_deg': angle, **result,
                       'id_s_bits': index, 'throughput_bit_s': index / mt if mt else None})
    n = len(trials)
    summary = {'targets': n, 'position_tolerance_m': t_p,
               'orientation_tolerance_deg': ORIENTATION_TOLERANCE_DEG,
               'reaching_success_rate': sum(t['reached'] for t in trials) / n,
               'holding_success_rate': sum(t['held'] for t in trials) / n,
               'holding_time_mean_s': float(np.mean([t['holding_time_s'] for t in trials])),
               'angular_error_mean_deg': _mean([t['angular_error_deg'] for t in trials]),
               'throughput_mean_bit_s': _mean([t['throughput_bit_s'] for t in trials])}
    report = {'task': 'reaching', 'bag': str(bag_path), 'trials': trials, 'summary': summary}

    def plot(plt):
        figure, (distance, angular, bars) = plt.subplots(3, 1, figsize=(12, 9))
        for (begin, _, _), trial in zip(_trial_windows(series, np.inf), trials, strict=True):
            inside = (cmd_t >= begin) & (cmd_t < begin + TARGET_ACTIVE_S)
            target = np.array(trial['target_m'])
            distance.plot(cmd_t[inside] - begin, np.linalg.norm(cursor[inside] - target, axis=1) / r_t,
                          lw=0.7)
            angular.plot(cmd_t[inside] - begin,
                         wrap_orientation_deg(orientation[inside] - trial['target_orientation_deg']), lw=0.7)
        distance.axhline(POSITION_TOLERANCE_FRACTION, color='k', ls='--', lw=0.8, label='t_p')
        distance.set(ylabel='cursor-target distance / r_t', ylim=(0, 1.2),
                     title='reaching (one line per target)')
        distance.legend(fontsize=8)
        for sign in (-1, 1):
            angular.axhline(sign * ORIENTATION_TOLERANCE_DEG, color='k', ls='--', lw=0.8)
        angular.set(xlabel='time since the target appeared [s]', ylabel='angular error [deg]', ylim=(-30, 30))
        bars.bar(np.arange(n), [t['holding_time_s'] for t in trials],
                 color=['g' if t['held'] else ('orange' if t['reached'] else 'r') for t in trials])
        bars.axhline(HOLD_MIN_S, color='k', ls='--', lw=0.8)
        bars.set(xlabel='target', ylabel='holding time [s]',
                 title=f'reached {summary["reaching_success_rate"]:.0%}, '
                       f'held {summary["holding_success_rate"]:.0%}')
        return figure

    return _write(out_dir, 'reaching', report, plot)


# ----------------------------------------------------------------------------- exp. 3

def count_placements(events: list[tuple[float, bool]], hand_t: np.ndarray, hand: np.ndarray,
                     corners: np.ndarray, end_s: float = np.inf) -> list[dict]:
    """Exp. 3's successfully reached target positions, clockwise from ``corners[0]``.

    ``events``: (time s, grasp made) of the finger. A placement counts when the cube, grasped
    within ``PLACE_TOLERANCE_M`` (horizontally) of where it lies, is released that close to
    the next corner and the hand then rises ``RAISE_M`` above the release height before the
    next grasp. A cube placed on the next corner without the raise is not counted, but the
    perimeter goes on from there; one put down elsewhere is picked up from where it lies.
    """
    def hand_at(t: float) -> np.ndarray:
        return hand[max(int(np.searchsorted(hand_t, t, side='right')) - 1, 0)]

    def horizontal(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.linalg.norm(a[:2] - b[:2]))

    placements, cube, expected, holding = [], corners[0], 1, False
    events = sorted(e for e in events if e[0] < end_s)
    for i, (t, made) in enumerate(events):
        position = hand_at(t)
        if made:
            holding = horizontal(position, cube) <= PLACE_TOLERANCE_M
            continue
        if not holding:
            continue
        holding = False
        if horizontal(position, corners[expected]) > PLACE_TOLERANCE_M:
            cube = position  # put down off the target: picked up again from there
            continue
        until = min(events[i + 1][0] if i + 1 < len(events) else np.inf, end_s)
        after = (hand_t >= t) & (hand_t < until)
        if after.any() and hand[after, 2].max() - position[2] >= RAISE_M:
            placements.append({'corner': int(expected), 'release_s': float(t)})
        cube, expected = corners[expected], (expected + 1) % len(corners)
    return placements


def evaluate_pick_place(bag_path: Path | str, out_dir: Path | str,
                        time_limit_s: float = TIME_LIMIT_S) -> dict:
    """Exp. 3: the number of successfully reached target positions within the time limit."""
    series = read_topics(bag_path, REQUIRED_TOPICS['pick_place'])
    corners = np.array([_position(m) for _, m in series[TARGET_TOPIC]])
    begin = series[TRIAL_TOPIC][0][0]
    hand_t, hand = hand_track(series[JOINT_TOPIC])
    events = [(t, m.kind == 0) for t, m in series[CONTACT_TOPIC] if t >= begin]
    placements = count_placements(events, hand_t, hand, corners, begin + time_limit_s)
    duration = min(hand_t[-1] - begin, time_limit_s)
    summary = {'successful_placements': len(placements), 'session_s': float(duration),
               'grasps': sum(made for _, made in events), 'time_limit_s': time_limit_s}
    report = {'task': 'pick_place', 'bag': str(bag_path), 'placements': placements, 'summary': summary}

    def plot(plt):
        figure, (top, height) = plt.subplots(1, 2, figsize=(13, 4.5), gridspec_kw={'width_ratios': [1, 2]})
        top.plot(hand[:, 1], hand[:, 0], lw=0.6, label='hand')
        top.scatter(corners[:, 1], corners[:, 0], marker='s', s=80, color='k', label='corners')
        for k, c in enumerate(corners):
            top.annotate(str(k), (c[1], c[0]))
        top.set(xlabel='y [m]', ylabel='x [m]', title='table (top view)', aspect='equal')
        top.legend(fontsize=8)
        height.plot(hand_t - begin, hand[:, 2], lw=0.8, label='hand height')
        for t, made in events:
            height.axvline(t - begin, color='g' if made else 'r', lw=0.6)
        for p in placements:
            row = max(int(np.searchsorted(hand_t, p['release_s'], side='right')) - 1, 0)
            height.plot(p['release_s'] - begin, hand[row, 2], 'k*', ms=10)
        height.set(xlabel='time [s]', ylabel='z [m]',
                   title=f'{len(placements)} placements (green grasp, red release, * counted)')
        height.legend(fontsize=8)
        return figure

    return _write(out_dir, 'pick_place', report, plot)


# ----------------------------------------------------------------------------- exp. 4

def pouring_trial(times_s: np.ndarray, joint_rad: np.ndarray, hand_t: np.ndarray, hand: np.ndarray,
                  target_g: float) -> dict:
    """Exp. 4 error epsilon = |poured - target| (g) and completion time tau (s) of one trial."""
    tilt = joint_rad - joint_rad[0]
    poured = poured_mass(times_s, tilt)
    distance = np.linalg.norm(hand - hand[0], axis=1)
    lifted = np.flatnonzero(distance > LIFT_M)
    completion = None
    if lifted.size:
        farthest = int(np.argmax(distance))
        back = np.flatnonzero(distance[farthest:] < PLACED_M)
        if back.size:
            completion = float(hand_t[farthest + back[0]] - hand_t[lifted[0]])
    return {'poured_g': poured, 'error_g': abs(poured - target_g), 'completion_time_s': completion,
            'max_tilt_rad': float(tilt.max())}


def evaluate_pouring(bag_path: Path | str, out_dir: Path | str) -> dict:
    """Exp. 4 pouring error and completion time per trial (IKNS or EKNS output bag)."""
    series = read_topics(bag_path, REQUIRED_TOPICS['pouring'], (COMMAND_TOPIC,))
    names = JointNameMap([POUR_JOINT])
    joint_t = np.array([t for t, _ in series[PANDA_TOPIC]])
    joint = np.array([names.read(m, 'position')[0] for _, m in series[PANDA_TOPIC]])
    hand_t, hand = hand_track(series[JOINT_TOPIC])
    values = series[TARGET_VALUE_TOPIC]
    trials, curves = [], []
    for k, (begin, end, _) in enumerate(_trial_windows(series, max(joint_t[-1], hand_t[-1]) + 1.0)):
        at, arm = (joint_t >= begin) & (joint_t < end), (hand_t >= begin) & (hand_t < end)
        if at.sum() < 2 or arm.sum() < 2:
            raise BagError(f'{bag_path}: trial {k} has no {PANDA_TOPIC} or {JOINT_TOPIC} samples')
        target = next((m.data for t, m in values if begin <= t < end), values[-1][1].data)
        trials.append({'trial': k, 'target_g': target,
                       **pouring_trial(joint_t[at], joint[at], hand_t[arm], hand[arm], target)})
        curves.append((joint_t[at] - begin, joint[at] - joint[at][0]))
    summary = {'trials': len(trials), 'error_mean_g': _mean([t['error_g'] for t in trials]),
               'error_sd_g': (float(np.std([t['error_g'] for t in trials], ddof=1))
                              if len(trials) > 1 else None),
               'completion_time_mean_s': _mean([t['completion_time_s'] for t in trials])}
    report = {'task': 'pouring', 'bag': str(bag_path), 'trials': trials, 'summary': summary}

    def plot(plt):
        figure, (tilt_axes, command) = plt.subplots(2, 1, figsize=(12, 7))
        for (t, tilt), trial in zip(curves, trials, strict=True):
            tilt_axes.plot(t, np.rad2deg(tilt), lw=0.8,
                           label=f'trial {trial["trial"]}: {trial["poured_g"]:.1f} g, '
                                 f'tau {trial["completion_time_s"] or float("nan"):.1f} s')
        tilt_axes.axhline(np.rad2deg(POUR_THRESHOLD_RAD), color='b', ls='--', lw=0.8,
                          label='pouring threshold')
        tilt_axes.set(xlabel='time in trial [s]', ylabel='bottle tilt (joint 7) [deg]',
                      title=f'pouring: mean error {summary["error_mean_g"]:.1f} g')
        tilt_axes.legend(fontsize=8)
        commands = series[COMMAND_TOPIC]
        if commands:
            start = series[TRIAL_TOPIC][0][0]
            command.plot([t - start for t, _ in commands], [m.values[0] for _, m in commands], lw=0.6)
        command.set(xlabel='time since the first trial [s]', ylabel='velocity command [-1, 1]',
                    title='decoded last-joint velocity')
        return figure

    return _write(out_dir, 'pouring', report, plot)


IKNS_EVALUATIONS = {'radius': evaluate_radius, 'reaching': evaluate_reaching,
                    'pick_place': evaluate_pick_place, 'pouring': evaluate_pouring}
