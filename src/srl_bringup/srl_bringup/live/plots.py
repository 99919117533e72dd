"""The picture of one pair's live run next to its offline run: commands over time (live
solid, offline dashed), the IKNS ground truth where the session has it, and the robot's
joint positions, the response a person checks first."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from srl_bringup.evaluation.reports import save_figure
from srl_bringup.live.session import Pair
from srl_common.bags import SessionBag
from srl_common.conversions import stamp_to_nanoseconds


def _series(bag_path: Path, topics: list[str]) -> dict[str, list]:
    with SessionBag(bag_path) as bag:
        present = [t for t in topics if t in {b.name for b in bag.topics}]
    rows: dict[str, list] = {t: [] for t in topics}
    with SessionBag(bag_path, topics=present) as bag:
        for topic, time_ns, msg in bag.messages():
            stamp = stamp_to_nanoseconds(msg.header.stamp) if hasattr(msg, 'header') else time_ns
            rows[topic].append((stamp * 1e-9, msg))
    return rows


#: The robots' joint states in their units (sim_robots.core.descriptions): the finger's
#: flexion is its closure x pi/2 rad, the XRA's rotation rad and its extension m.
JOINT_UNITS = {'extra_finger': 'finger flexion [rad] (= closure x pi/2)',
               'planar_xra': 'xra_rotation [rad], xra_extension [m]', 'panda': 'joint angle [rad]'}


def joint_axis_label(robot: str) -> str:
    """The robot plot's y label, with the unit of its joints (``pouring_panda`` is a Panda)."""
    kind = next((k for k in JOINT_UNITS if robot == k or robot.endswith(f'_{k}')), None)
    return f'{JOINT_UNITS[kind]}' if kind else 'joint position [rad or m]'


def time_span(*series: list) -> tuple[float, float] | None:
    """``(first, last)`` stamp (s) over non-empty ``[(stamp s, msg)]`` series; None if all empty."""
    stamps = [s for rows in series if rows for s in (rows[0][0], rows[-1][0])]
    return (min(stamps), max(stamps)) if stamps else None


def plot_pair(pair: Pair, live_bag: Path, offline_bag: Path, path: Path) -> Path:
    """``path`` (PNG): the pair's commands and robot joints, live against offline."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    joints = pair.renames.get(f'/{pair.robot}/joint_states', f'/{pair.robot}/joint_states')
    topics = ['/srl/command', joints, '/ikns/true_swivel']
    live, offline = _series(live_bag, topics), _series(offline_bag, topics)
    # The time axis spans the commands (the session's data): robots publish their state from
    # the graph's start to its end, long before and after one session's input.
    span = time_span(live['/srl/command'], offline['/srl/command'])
    origin = span[0] if span else 0.0
    figure, (command_axes, robot_axes) = plt.subplots(2, 1, figsize=(12, 7), sharex=True)
    for series, style, side in ((live, '-', 'live'), (offline, '--', 'offline')):
        commands = series['/srl/command']
        if commands:
            t = np.array([s for s, _ in commands]) - origin
            names = list(commands[0][1].dof_names)
            for i, name in enumerate(names):
                values = [m.values[i] if m.valid and len(m.values) > i else np.nan for _, m in commands]
                command_axes.plot(t, values, style, lw=0.8, label=f'{name} ({side})')
        states = series[joints]
        if states:
            t = np.array([s for s, _ in states]) - origin
            positions = np.array([np.asarray(m.position, dtype=float) for _, m in states])
            for i, name in enumerate(states[0][1].name):
                robot_axes.plot(t, positions[:, i], style, lw=0.8, label=f'{name} ({side})')
    truth = offline['/ikns/true_swivel'] or live['/ikns/true_swivel']
    if truth:
        twin = command_axes.twinx()
        twin.plot(np.array([s for s, _ in truth]) - origin, [m.data for _, m in truth], 'k:', lw=0.8)
        twin.set(ylabel='true elbow swivel [rad] (dotted)')
    command_axes.set(ylabel='command [unitless, -1..1 or 0..1]',
                     title=f'{pair.decoder} -> {pair.robot}: commands, '
                     'live (solid) and offline (dashed); invalid commands left out')
    robot_axes.set(xlabel='session time [s] (since the first command)', ylabel=joint_axis_label(pair.robot),
                   title=f'{pair.robot} response')
    if span:
        robot_axes.set_xlim(0.0, max(span[1] - origin, 1e-3))
    for axes in (command_axes, robot_axes):
        axes.legend(fontsize=7, loc='upper right', ncol=2)
    figure.tight_layout()
    save_figure(figure, path)
    plt.close(figure)
    return path
