"""The seeds' metrics as pure functions, and the ViPro evaluation of a session bag (no rclpy).

* ``rmse`` (seed 000 exp. 1): RMSE_t = sqrt(1/N sum_i (y_t,i - y_i)^2) over the N samples
  of a trial; ``radius_rmse`` for the IKNS-controlled radius against the target radius,
  ``position_rmse`` for the hand centre against the target centre (Euclidean error per
  sample), both skipping the initial alignment (``skip_s``).
* ``normalised_position_error`` (seed 001 7.3.3): the Cartesian norm between the hand and the
  robot end effector on the plane at the end of the task, divided by the distance between
  the trial's start and target points; the task time likewise divided by that distance.
* ``cohens_d`` (7.3.3: "we evaluated the effect size by computing the Cohen's d"): the
  difference of two means over their pooled standard deviation.

``evaluate_vipro`` scores a ViPro test phase (``srl_bringup.subjects.vipro``'s topics:
``/vipro/trial``, ``/vipro/target``, ``/vipro/hand``, ``/panda/end_effector``, and
``/feedback/vibrotactile`` when the bag has it) per trial and per condition, informative and
catch trials apart, and compares the conditions; it writes ``vipro.json`` and ``vipro.png``.
Per trial (between one ``/vipro/trial`` and the next):

- the robot's start: its first pose; the robot stops where its end effector first reads still
  after it moved (``vibrotactile_node.core.motion`` over the session's poses from the first,
  as the node runs it: the node's own rule, defaults and anchors, where the motors stop);
- the task starts when the motors stopped: the first all-zero ``/feedback/vibrotactile`` from
  then, or without feedback in the bag the still onset (the motors then fall at the node's
  rate limit: they are off within 85 ms);
- the hand's move ends where the hand stays within ``HAND_SETTLE_M`` for ``HAND_SETTLE_S``
  (the same rule, on the hand) after it left its place at the task start by ``HAND_MOVED_M``,
  before the robot heads back; the hand is read there, and the task time ends there. A hand
  that never moved is read at the robot's return and has no task time.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from srl_common.bags import BagError, SessionBag
from srl_common.conversions import stamp_to_nanoseconds
from vibrotactile_node.core.motion import STILL_DISTANCE_M, STILL_TIME_S, still_onsets

TRIAL_TOPIC, TARGET_TOPIC, HAND_TOPIC = '/vipro/trial', '/vipro/target', '/vipro/hand'
ROBOT_TOPIC, FEEDBACK_TOPIC = '/panda/end_effector', '/feedback/vibrotactile'
VIPRO_TOPICS = (TRIAL_TOPIC, TARGET_TOPIC, HAND_TOPIC, ROBOT_TOPIC)
ROBOT_MOVED_M = 0.005  # the robot left its target by this much (heads back)
HAND_MOVED_M, HAND_SETTLE_M, HAND_SETTLE_S = 0.01, 0.001, 0.3
#: The comparisons of seed 001 7.5 (d > 0: the first condition has the smaller values).
COMPARISONS = (('kinematic', 'dynamic'), ('kinematic', 'catch'), ('dynamic', 'catch'))
METRICS = ('normalised_position_error', 'task_time_s', 'normalised_task_time_s_per_m', 'absolute_error_m')


def rmse(actual: np.ndarray, target: np.ndarray) -> float:
    """sqrt(mean((target - actual)^2)) over samples (rows); vector samples use their norm."""
    actual, target = np.asarray(actual, dtype=float), np.asarray(target, dtype=float)
    if actual.shape != target.shape or actual.size == 0:
        raise ValueError(f'actual {actual.shape} and target {target.shape} must be equal and non-empty')
    error = target - actual
    squared = error**2 if error.ndim == 1 else np.sum(error**2, axis=tuple(range(1, error.ndim)))
    return float(np.sqrt(np.mean(squared)))


def _after(times_s: np.ndarray, skip_s: float) -> np.ndarray:
    times_s = np.asarray(times_s, dtype=float)
    return times_s - times_s[0] >= skip_s


def radius_rmse(
    times_s: np.ndarray, radius: np.ndarray, target_radius: np.ndarray, skip_s: float = 0.0
) -> float:
    """Exp. 1 radius RMSE (units of the radius) of one trial, after ``skip_s`` s."""
    keep = _after(times_s, skip_s)
    return rmse(np.asarray(radius)[keep], np.asarray(target_radius)[keep])


def position_rmse(
    times_s: np.ndarray, position: np.ndarray, target_position: np.ndarray, skip_s: float = 0.0
) -> float:
    """Exp. 1 position RMSE (m) of one trial: the centre's Euclidean error, after ``skip_s`` s."""
    keep = _after(times_s, skip_s)
    return rmse(np.asarray(position)[keep], np.asarray(target_position)[keep])


def normalised_position_error(
    hand_final: np.ndarray, robot_final: np.ndarray, start: np.ndarray, target: np.ndarray
) -> np.ndarray:
    """Per trial ||hand_final - robot_final|| / ||target - start`` (rows are trials)."""
    hand_final, robot_final = np.atleast_2d(hand_final), np.atleast_2d(robot_final)
    distance = np.linalg.norm(np.atleast_2d(target) - np.atleast_2d(start), axis=1)
    if np.any(distance <= 0):
        raise ValueError('a trial whose start and target coincide has no normalised error')
    return np.linalg.norm(hand_final - robot_final, axis=1) / distance


def cohens_d(first: np.ndarray, second: np.ndarray) -> float:
    """(mean(second) - mean(first)) / s_pooled, s_pooled^2 = ((n1-1) s1^2 + (n2-1) s2^2) / (n1+n2-2)
    with sample variances: positive when ``first`` has the smaller values."""
    a, b = np.asarray(first, dtype=float), np.asarray(second, dtype=float)
    if a.size < 2 or b.size < 2:
        raise ValueError(f'Cohen\'s d needs two values per group, got {a.size} and {b.size}')
    pooled = np.sqrt(((a.size - 1) * a.var(ddof=1) + (b.size - 1) * b.var(ddof=1)) / (a.size + b.size - 2))
    if pooled == 0:
        raise ValueError('both groups are constant: no pooled standard deviation')
    return float((b.mean() - a.mean()) / pooled)


# ----------------------------------------------------------------------------- reading

def _read(bag_path: Path | str) -> dict[str, list]:
    with SessionBag(bag_path) as bag:
        present = {t.name for t in bag.topics}
    missing = [t for t in VIPRO_TOPICS if t not in present]
    if missing:
        raise BagError(f'{bag_path}: a ViPro session needs {", ".join(missing)} '
                       '(generate one with `generate --session vipro_panda`)')
    topics = [*VIPRO_TOPICS, *([FEEDBACK_TOPIC] if FEEDBACK_TOPIC in present else [])]
    rows: dict[str, list] = {t: [] for t in topics}
    with SessionBag(bag_path, topics=topics) as bag:
        for topic, time_ns, msg in bag.messages():
            rows[topic].append((time_ns, msg))
    return rows


def _points(rows: list, pose: bool = False) -> tuple[np.ndarray, np.ndarray]:
    times = np.array([stamp_to_nanoseconds(m.header.stamp) for _, m in rows], dtype=np.int64)
    points = [m.pose.position if pose else m.point for _, m in rows]
    return times, np.array([(p.x, p.z) for p in points]).reshape(-1, 2)


# ----------------------------------------------------------------------------- per trial

def robot_stops(robot: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Stamps (ns) at which the robot reads still after moving: the node's rule over the whole
    track from its first pose, as the node runs it, so its anchors and onsets are the node's."""
    onsets = still_onsets(robot[0], robot[1], STILL_DISTANCE_M, STILL_TIME_S)
    return np.array([robot[0][i] for _, i in onsets], dtype=np.int64)


def score_trial(begin_ns: int, end_ns: int, target: np.ndarray, robot: tuple[np.ndarray, np.ndarray],
                hand: tuple[np.ndarray, np.ndarray], feedback: tuple[np.ndarray, np.ndarray] | None,
                stops_ns: np.ndarray | None = None) -> dict:
    """One trial's metrics (seed 001 7.3.3); see the module docstring for the rules.
    ``stops_ns``: ``robot_stops`` of the whole session (default: of this trial's poses)."""
    robot_t, robot_xz = (a[(robot[0] >= begin_ns) & (robot[0] < end_ns)] for a in robot)
    hand_t, hand_xz = (a[(hand[0] >= begin_ns) & (hand[0] < end_ns)] for a in hand)
    if robot_t.size < 2 or hand_t.size < 2:
        raise BagError(f'trial at {begin_ns * 1e-9:.1f} s has no {ROBOT_TOPIC} or {HAND_TOPIC} samples')
    start = robot_xz[0]
    stops_ns = robot_stops((robot_t, robot_xz)) if stops_ns is None else stops_ns
    inside = stops_ns[(stops_ns > robot_t[0]) & (stops_ns < end_ns)]
    if not inside.size:
        raise BagError(f'trial at {begin_ns * 1e-9:.1f} s: the robot never moved and stopped')
    still_ns = int(inside[0])
    robot_final = robot_xz[int(np.searchsorted(robot_t, still_ns))]
    task_start_ns = still_ns
    if feedback is not None:
        off = np.flatnonzero((feedback[0] >= still_ns) & (feedback[0] < end_ns) & ~feedback[1].any(axis=1))
        task_start_ns = int(feedback[0][off[0]]) if off.size else still_ns
    heading_back = np.linalg.norm(robot_xz - robot_final, axis=1) > ROBOT_MOVED_M
    away = np.flatnonzero((robot_t > still_ns) & heading_back)
    return_ns = int(robot_t[away[0]]) if away.size else int(end_ns)
    during = (hand_t >= task_start_ns) & (hand_t < return_ns)
    if not during.any():
        raise BagError(f'trial at {begin_ns * 1e-9:.1f} s: no {HAND_TOPIC} between the stop and the return')
    task_t, task_xz = hand_t[during], hand_xz[during]
    left = np.flatnonzero(np.linalg.norm(task_xz - task_xz[0], axis=1) > HAND_MOVED_M)
    settled = still_onsets(task_t[left[0]:], task_xz[left[0]:], HAND_SETTLE_M, HAND_SETTLE_S) \
        if left.size else []
    if settled:
        end = left[0] + settled[0][0]
        hand_final, task_time = task_xz[end], (int(task_t[end]) - task_start_ns) * 1e-9
    else:  # never moved (or never settled before the return): read where it is, no time
        hand_final, task_time = task_xz[-1], None
    distance = float(np.linalg.norm(target - start))
    error = float(normalised_position_error(hand_final, robot_final, start, target)[0])
    return {'start_m': start.tolist(), 'target_m': np.asarray(target).tolist(),
            'robot_final_m': robot_final.tolist(), 'hand_final_m': hand_final.tolist(),
            'robot_still_s': still_ns * 1e-9, 'task_start_s': task_start_ns * 1e-9,
            'hand_end_s': None if task_time is None else task_start_ns * 1e-9 + task_time,
            'absolute_error_m': float(np.linalg.norm(hand_final - robot_final)),
            'normalised_position_error': error, 'task_time_s': task_time,
            'normalised_task_time_s_per_m': None if task_time is None else task_time / distance}


def _stats(values: list) -> dict:
    v = np.array([x for x in values if x is not None], dtype=float)
    return {'n': int(v.size), 'mean': float(v.mean()) if v.size else None,
            'sd': float(v.std(ddof=1)) if v.size > 1 else None}


def summarise(trials: list[dict]) -> dict:
    """Per condition (kinematic, dynamic, catch: both encodings' catch trials, and each
    encoding's catch trials) the metrics' n, mean and sd; the seed's comparisons (Cohen's d)."""
    groups = {'kinematic': [t for t in trials if t['encoding'] == 'kinematic' and not t['catch']],
              'dynamic': [t for t in trials if t['encoding'] == 'dynamic' and not t['catch']],
              'catch': [t for t in trials if t['catch']],
              'kinematic catch': [t for t in trials if t['encoding'] == 'kinematic' and t['catch']],
              'dynamic catch': [t for t in trials if t['encoding'] == 'dynamic' and t['catch']]}
    conditions = {name: {'trials': len(group), **{m: _stats([t[m] for t in group]) for m in METRICS}}
                  for name, group in groups.items() if group}
    comparisons = {}
    for first, second in COMPARISONS:
        if first not in groups or second not in groups:
            continue
        pair = {}
        for metric in METRICS[:3]:
            a = [t[metric] for t in groups[first] if t[metric] is not None]
            b = [t[metric] for t in groups[second] if t[metric] is not None]
            pair[metric] = cohens_d(a, b) if len(a) > 1 and len(b) > 1 else None
        comparisons[f'{first} vs {second}'] = pair
    return {'trials': len(trials), 'conditions': conditions, 'cohens_d': comparisons}


def per_target(trials: list[dict]) -> list[dict]:
    """Mean normalised error per target and encoding, informative trials (seed fig. 7.8)."""
    rows: dict[tuple, dict] = {}
    for t in trials:
        if t['catch']:
            continue
        key = tuple(round(v, 6) for v in t['target_m'])
        rows.setdefault(key, {'target_m': list(key)}).setdefault(t['encoding'], []).append(
            t['normalised_position_error'])
    return [{k: (float(np.mean(v)) if isinstance(v, list) and k != 'target_m' else v) for k, v in row.items()}
            for row in rows.values()]


def evaluate_vipro(bag_path: Path | str, out_dir: Path | str) -> dict:
    """The ViPro test phase of a session: metrics per trial, per condition, their comparison."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = _read(bag_path)
    robot, hand = _points(rows[ROBOT_TOPIC], pose=True), _points(rows[HAND_TOPIC])
    feedback = None
    if rows.get(FEEDBACK_TOPIC):
        feedback = (np.array([stamp_to_nanoseconds(m.header.stamp) for _, m in rows[FEEDBACK_TOPIC]]),
                    np.array([np.asarray(m.duty_cycles, dtype=float) for _, m in rows[FEEDBACK_TOPIC]]))
    starts = [time_ns for time_ns, _ in rows[TRIAL_TOPIC]]
    targets = {time_ns: np.array([m.point.x, m.point.z]) for time_ns, m in rows[TARGET_TOPIC]}
    ends = [*starts[1:], int(max(robot[0][-1], hand[0][-1])) + 1]
    stops_ns = robot_stops(robot)
    trials = []
    for k, ((begin, msg), end) in enumerate(zip(rows[TRIAL_TOPIC], ends, strict=True)):
        encoding, _, catch = msg.data.partition(' ')
        if begin not in targets:
            raise BagError(f'{bag_path}: trial {k} at {begin * 1e-9:.1f} s has no {TARGET_TOPIC} '
                           'at its start')
        trials.append({'trial': k, 'condition': msg.data, 'encoding': encoding, 'catch': catch == 'catch',
                       **score_trial(begin, end, targets[begin], robot, hand, feedback, stops_ns)})
    report = {'task': 'vipro', 'bag': str(bag_path), 'trials': trials, 'summary': summarise(trials),
              'per_target': per_target(trials)}
    (out_dir / 'vipro.json').write_text(json.dumps(report, indent=2))
    plot_vipro(out_dir / 'vipro.png', robot, trials, report['summary'])
    report['files'] = [str(out_dir / 'vipro.json'), str(out_dir / 'vipro.png')]
    return report


def summary_line(summary: dict) -> str:
    """One line: per condition the normalised error and the task time, and the kinematic vs
    dynamic effect sizes."""
    def stats(name: str, metric: str, unit: str = '') -> str | None:
        value = summary['conditions'].get(name, {}).get(metric)
        if not value or value['mean'] is None:
            return None
        return f'{name} {value["mean"]:.2f}' + (f' +- {value["sd"]:.2f}' if value['sd'] else '') + unit

    names = ('kinematic', 'dynamic', 'catch')
    errors = [p for p in (stats(n, 'normalised_position_error') for n in names) if p]
    times = [p for p in (stats(n, 'task_time_s', ' s') for n in names) if p]
    line = f'normalised error {", ".join(errors)}; task time {", ".join(times)}'
    d = summary['cohens_d'].get('kinematic vs dynamic', {})
    if d.get('normalised_position_error') is not None:
        line += f'; d(kinematic, dynamic) error {d["normalised_position_error"]:.2f}'
        if d.get('task_time_s') is not None:
            line += f', time {d["task_time_s"]:.2f}'
    return line


def plot_vipro(path: Path, robot: tuple[np.ndarray, np.ndarray], trials: list[dict], summary: dict) -> None:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    figure, ((plane, bars), (errors, times)) = plt.subplots(2, 2, figsize=(13, 9))
    plane.plot(robot[1][:, 0], robot[1][:, 1], lw=0.5, color='0.6', label='robot end effector')
    colours = {'kinematic': 'tab:blue', 'dynamic': 'tab:orange'}
    targets = np.array(sorted({tuple(t['target_m']) for t in trials})) if trials else np.zeros((0, 2))
    plane.scatter(targets[:, 0], targets[:, 1], marker='x', color='k', label='targets')
    for t in trials:
        hand, goal = np.array(t['hand_final_m']), np.array(t['robot_final_m'])
        colour = 'tab:gray' if t['catch'] else colours.get(t['encoding'], 'k')
        plane.plot([goal[0], hand[0]], [goal[1], hand[1]], color=colour, lw=0.8)
        plane.plot(*hand, 'o', ms=3, color=colour)
    plane.set(xlabel='x [m]', ylabel='z [m]', aspect='equal',
              title='hand (dots) against the robot (blue kinematic, orange dynamic, grey catch)')
    plane.legend(fontsize=8)
    rows = per_target(trials)
    index = np.arange(len(rows))
    for offset, encoding in ((-0.2, 'kinematic'), (0.2, 'dynamic')):
        bars.bar(index + offset, [r.get(encoding, np.nan) for r in rows], 0.4, label=encoding,
                 color=colours[encoding])
    bars.set_xticks(index, [f'{r["target_m"][0]:.2f}\n{r["target_m"][1]:.2f}' for r in rows], fontsize=6)
    bars.set(ylabel='normalised position error', title='per target (x, z in m), fig. 7.8')
    bars.legend(fontsize=8)
    names = [n for n in ('kinematic', 'dynamic', 'catch') if n in summary['conditions']]
    groups = {'kinematic': lambda t: t['encoding'] == 'kinematic' and not t['catch'],
              'dynamic': lambda t: t['encoding'] == 'dynamic' and not t['catch'],
              'catch': lambda t: t['catch']}
    for axes, metric, label in ((errors, 'normalised_position_error', 'normalised position error'),
                                (times, 'normalised_task_time_s_per_m', 'task time / distance [s/m]')):
        data = [[t[metric] for t in trials if groups[n](t) and t[metric] is not None] for n in names]
        axes.boxplot(data, tick_labels=names)
        axes.set(ylabel=label, title=f'{label} per condition (fig. 7.9)')
    figure.tight_layout()
    figure.savefig(path, dpi=90)
    plt.close(figure)
