"""Task metrics of the decoders' sessions from output bags, as JSON and PNG.

- ``evaluate_ur`` (seed 002, UR task): each ``/ur/target`` (PointStamped) starts a trial;
  the XRA's ``/planar_xra/end_effector`` over the trial's time-out is scored by
  ``gaze_breath_node.core.trial_scoring.score_ur_trial`` (SUCCESS / NE / TE / WE) with one
  fixed rest position, the session's first end-effector sample (the XRA before any command);
  summary: success rate, the breakdown, mean execution time. With the subject's ground truth
  (``/subject/manoeuvre`` BEGIN / END markers, as the generated sessions carry) and
  ``/breath/state``: false activations per minute (and the farthest one could move the XRA),
  detection rate and median latency per manoeuvre (``trial_scoring.score_manoeuvres``, scored
  from the first calibrated state). Plot: belt signal with thresholds and states, the
  extension command, and the end effector's distance to each trial's target over time.
- ``evaluate_emg_reaching`` (seed 001, section 6.2.4): the cursor integrates the
  ``/srl/command`` velocities (dof1, dof2; ``emg_node.core.scoring.integrate_cursor``);
  ``/emg/reach/target`` gives the targets in order; ``score_reaching`` gives the score
  (targets reached within ``t_max``) and eq. 6.9's normalised trial time.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from emg_node.core.scoring import integrate_cursor, score_reaching
from gaze_breath_node.core.trial_scoring import (
    TIMEOUT_XRA_S,
    TrialOutcome,
    UrTrialSpec,
    score_manoeuvres,
    score_ur_trial,
)
from srl_common.bags import BagError, SessionBag
from srl_common.conversions import stamp_to_nanoseconds

UR_TOPICS = ('/ur/target', '/planar_xra/end_effector', '/breath/state', '/srl/command', '/subject/manoeuvre')
EMG_TOPICS = ('/emg/reach/target', '/srl/command')
#: What the UR evaluation needs (the rest of UR_TOPICS it uses when present).
UR_REQUIRED = ('/ur/target', '/planar_xra/end_effector')


def _point(msg) -> np.ndarray:
    p = msg.pose.position if hasattr(msg, 'pose') else msg.point
    return np.array([p.x, p.y, p.z])


def _read(bag_path: Path | str, topics: tuple[str, ...], required: tuple[str, ...]) -> dict[str, list]:
    series: dict[str, list] = {t: [] for t in topics}
    with SessionBag(bag_path) as bag:
        present = {t.name for t in bag.topics}
        missing = [t for t in required if t not in present]
        if missing:
            raise BagError(f'{bag_path} lacks {", ".join(missing)}: evaluate an output bag of this task')
        wanted = [t for t in topics if t in present]
    with SessionBag(bag_path, topics=wanted) as bag:
        for topic, _, msg in bag.messages():
            series[topic].append((stamp_to_nanoseconds(msg.header.stamp) * 1e-9, msg))
    return series


def score_ur_trials(target_times_s: np.ndarray, targets: np.ndarray, times_s: np.ndarray,
                    positions: np.ndarray, timeout_s: float = TIMEOUT_XRA_S,
                    rest_position: np.ndarray | None = None) -> list[dict]:
    """One ``score_ur_trial`` per trial start; the trial runs to its time-out (or the next start).
    ``rest_position``: the fixed rest (default: the first end-effector sample)."""
    rest = positions[0] if rest_position is None and len(positions) else rest_position
    trials = []
    ends = np.append(target_times_s[1:], np.inf)
    for k, (begin, end, target) in enumerate(zip(target_times_s, ends, targets, strict=True)):
        inside = (times_s >= begin) & (times_s < min(end, begin + timeout_s + 1e-9))
        if np.count_nonzero(inside) < 2:
            trials.append({'trial': k, 'outcome': TrialOutcome.NE.value, 'execution_time_s': None,
                           'reason': 'no end-effector samples in the trial'})
            continue
        score = score_ur_trial(times_s[inside], positions[inside],
                               UrTrialSpec(target, timeout_s=timeout_s, rest_position=rest))
        trials.append({'trial': k, 'target_m': target.tolist(), 'outcome': score.outcome.value,
                       'execution_time_s': score.execution_time_s, 'reason': score.reason})
    return trials


def ur_summary(trials: list[dict]) -> dict:
    outcomes = [t['outcome'] for t in trials]
    times = [t['execution_time_s'] for t in trials if t['execution_time_s'] is not None]
    return {
        'trials': len(trials),
        'success_rate': outcomes.count(TrialOutcome.SUCCESS.value) / len(trials) if trials else None,
        'breakdown': {o.value: outcomes.count(o.value) for o in TrialOutcome},
        'execution_time_mean_s': float(np.mean(times)) if times else None,
    }


def manoeuvre_segments(markers: list) -> list[tuple[str, float, float]]:
    """``(phase, begin s, end s)`` from ``(stamp s, CalibrationPhase)`` BEGIN / END pairs."""
    segments, open_at = [], {}
    for stamp, msg in markers:
        key = (msg.phase, int(msg.index))
        if int(msg.event) == 0:
            open_at[key] = stamp
        elif key in open_at:
            segments.append((msg.phase, open_at.pop(key), stamp))
    return segments


def manoeuvre_summary(series: dict) -> dict | None:
    """False activations and detection per manoeuvre against ``/subject/manoeuvre`` (None
    without it or without calibrated states)."""
    states = [(t, m) for t, m in series['/breath/state'] if m.calibrated]
    if not series['/subject/manoeuvre'] or len(states) < 2:
        return None
    times = np.array([t for t, _ in states])
    score = score_manoeuvres(times, np.array([m.state for _, m in states]),
                             manoeuvre_segments(series['/subject/manoeuvre']))
    return score.as_dict()


def evaluate_ur(bag_path: Path | str, out_dir: Path | str, timeout_s: float = TIMEOUT_XRA_S) -> dict:
    """UR success rate and NE/TE/WE breakdown of a gaze/breath -> planar XRA output bag."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    series = _read(bag_path, UR_TOPICS, UR_REQUIRED)
    target_t = np.array([t for t, _ in series['/ur/target']])
    targets = np.array([_point(m) for _, m in series['/ur/target']])
    ee_t = np.array([t for t, _ in series['/planar_xra/end_effector']])
    ee = np.array([_point(m) for _, m in series['/planar_xra/end_effector']])
    trials = score_ur_trials(target_t, targets, ee_t, ee, timeout_s)
    summary = ur_summary(trials)
    breathing = manoeuvre_summary(series)
    if breathing is not None:
        summary['breathing'] = breathing
    report = {'task': 'ur', 'bag': str(bag_path), 'trials': trials, 'summary': summary}
    (out_dir / 'ur.json').write_text(json.dumps(report, indent=2))
    plot_ur(out_dir / 'ur.png', series, target_t, targets, ee_t, ee)
    report['files'] = [str(out_dir / 'ur.json'), str(out_dir / 'ur.png')]
    return report


def plot_ur(path: Path, series: dict, target_t, targets, ee_t, ee) -> None:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    origin = target_t[0] if target_t.size else 0.0
    figure, (signal, command, distance) = plt.subplots(3, 1, figsize=(12, 8), sharex=True)
    states = series['/breath/state']
    if states:
        t = np.array([s for s, _ in states]) - origin
        signal.plot(t, [m.filtered_signal for _, m in states], lw=0.7, label='belt (filtered)')
        signal.plot(t, [m.upper_threshold for _, m in states], 'r--', lw=0.7, label='upper threshold')
        signal.plot(t, [m.lower_threshold for _, m in states], 'b--', lw=0.7, label='lower threshold')
        twin = signal.twinx()
        twin.step(t, [m.state for _, m in states], 'k', lw=0.5, where='post')
        twin.set(ylabel='state (0 rest, 1 fwd, 2 back)', yticks=[0, 1, 2])
        signal.legend(fontsize=8, loc='upper left')
    signal.set(ylabel='belt stretch [belt units, a.u.]', title='respiration: signal, thresholds, states')
    commands = series['/srl/command']
    if commands:
        t = np.array([s for s, _ in commands]) - origin
        for i, name in enumerate(commands[0][1].dof_names):
            command.plot(t, [m.values[i] if len(m.values) > i else np.nan for _, m in commands], lw=0.8,
                         label=name)
        command.legend(fontsize=8)
    command.set(ylabel='command [unitless, -1..1]', title='commands')
    ends = np.append(target_t[1:], ee_t[-1] if ee_t.size else origin)
    for begin, end, target in zip(target_t, ends, targets, strict=True):
        inside = (ee_t >= begin) & (ee_t < end)
        distance.plot(ee_t[inside] - origin, np.linalg.norm(ee[inside] - target, axis=1), lw=0.8)
    distance.axhline(0.05, color='g', ls=':', label='target radius')
    distance.set(xlabel='time since the first trial [s]', ylabel='distance to target [m]',
                 title='robot response')
    distance.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=80)
    plt.close(figure)


def evaluate_emg_reaching(bag_path: Path | str, out_dir: Path | str, speed: float = 0.5,
                          half_width: float = 1.0, radius: float = 0.1, t_max_s: float = 2.0) -> dict:
    """EMG reaching score and eq. 6.9 normalised time; the cursor moves at ``speed`` units/s
    per unit velocity command in a square of ``half_width``, starting at the centre."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    series = _read(bag_path, EMG_TOPICS, EMG_TOPICS)
    targets = np.array([_point(m)[:2] for _, m in series['/emg/reach/target']])
    first = series['/emg/reach/target'][0][0]
    commands = [(t, m) for t, m in series['/srl/command'] if t >= first]
    if len(commands) < 2:
        raise BagError(f'{bag_path} has no /srl/command after the first target')
    times = np.array([t for t, _ in commands])
    velocities = np.array([m.values[:2] if m.valid else np.zeros(2) for _, m in commands])
    dt = float(np.median(np.diff(times)))
    cursor = integrate_cursor(velocities, dt, speed, np.zeros(2), half_width)
    result = score_reaching(times, cursor, targets, radius, t_max_s)
    report = {'task': 'emg_reaching', 'bag': str(bag_path), 'summary': {
        'targets': len(targets), 'score': result.score,
        'mean_trial_time_s': None if np.isnan(result.mean_trial_time_s) else result.mean_trial_time_s,
        'normalised_trial_time': None if np.isnan(result.normalised_time) else result.normalised_time},
        'trial_times_s': result.trial_times_s.tolist()}
    (out_dir / 'emg_reaching.json').write_text(json.dumps(report, indent=2))
    plot_emg(out_dir / 'emg_reaching.png', times - first, velocities, cursor, targets, radius)
    report['files'] = [str(out_dir / 'emg_reaching.json'), str(out_dir / 'emg_reaching.png')]
    return report


def plot_emg(path: Path, times, velocities, cursor, targets, radius) -> None:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    figure, (plane, over_time) = plt.subplots(1, 2, figsize=(12, 4.5))
    plane.plot(cursor[:, 0], cursor[:, 1], lw=0.8, label='cursor')
    for k, target in enumerate(targets):
        plane.add_patch(plt.Circle(target, radius, fill=False, color='k'))
        plane.annotate(str(k), target)
    plane.set(xlabel='dof1', ylabel='dof2', title='cursor and targets', aspect='equal')
    over_time.plot(times, velocities[:, 0], label='velocity dof1')
    over_time.plot(times, velocities[:, 1], label='velocity dof2')
    over_time.set(xlabel='time since the first target [s]', ylabel='velocity command [unitless, -1..1]',
                  title='decoded velocity commands')
    over_time.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=80)
    plt.close(figure)
