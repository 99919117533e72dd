"""What a live run of the full graph did: per pair an output bag, the same input offline, the
offline == live comparison of the commands, and the seeds' metrics (no rclpy).

The recording holds every pair's topics; ``split_pair`` writes one pair's output bag with
its command topic as ``/srl/command`` (and the pair's renamed robot topics), the layout
``offline`` writes, plus the session's task inputs that did not play live, so ``evaluate`` and
the comparison read live and offline outputs alike.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from srl_bringup.graph.runner import Graph, resolve_params_file
from srl_bringup.live.session import Pair
from srl_common.bag_types import srl_typestore
from srl_common.bags import BagError, SessionBag, write_bag
from srl_common.conversions import stamp_to_nanoseconds

#: The offline core of each graph node that is not named like its core.
OFFLINE_CORE_OF_NODE = {'ikns_node': 'ikns', 'gaze_breath_node': 'gaze_breath', 'emg_node': 'emg',
                        'vibrotactile_node': 'feedback', 'ekns_node': 'ekns'}
#: Node parameters that are not core options.
NODE_ONLY_PARAMETERS = {'use_sim_time', 'autostart'}


def split_pair(recording: Path, pair: Pair, output: Path, session: Path | None = None) -> dict[str, int]:
    """The pair's recorded topics as an output bag: ``pair.command_topic`` -> ``/srl/command``,
    ``pair.renames`` applied; ``pair.session_topics`` copied from ``session``."""
    topics = [pair.command_topic, *pair.task_topics, *pair.robot_topics, *pair.extra_topics]
    renames = {pair.command_topic: '/srl/command', **pair.renames}
    typestore = srl_typestore()
    with SessionBag(recording, typestore=typestore) as bag:
        present = {t.name for t in bag.topics}
        wanted = [t for t in topics if t in present]
        if pair.command_topic not in present:
            raise BagError(f'{recording}: no {pair.command_topic} recorded: did {pair.decoder} run?')
        with SessionBag(recording, topics=wanted, typestore=typestore) as selected:
            messages = [(renames.get(c.topic, c.topic), c.msgtype, t, data)
                        for c, t, data in selected.raw_messages()]
    if pair.session_topics and session is not None:
        with SessionBag(session, typestore=typestore) as bag:
            inputs = [t for t in pair.session_topics if t in {c.name for c in bag.topics}]
        if inputs:
            with SessionBag(session, topics=inputs, typestore=typestore) as selected:
                messages += [(c.topic, c.msgtype, t, data) for c, t, data in selected.raw_messages()]
            messages.sort(key=lambda m: m[2])
    return write_bag(output, messages, typestore, overwrite=True)


def offline_options(graph: Graph, pair: Pair) -> tuple[list[str], dict[str, dict[str, Any]]]:
    """The pair's offline cores with the options of their nodes in ``graph`` (one source)."""
    nodes = {OFFLINE_CORE_OF_NODE.get(n.label, n.label): n for n in graph.nodes}
    by_name = {n.label: n for n in graph.nodes}
    options = {}
    for core in pair.offline_cores:
        node = by_name.get(pair.core_nodes[core]) if core in pair.core_nodes else nodes.get(core)
        if node is None:
            raise BagError(f'{graph.path}: no node for the offline core {core}')
        # The node's params files and its parameters, as on its command line (later wins), and
        # the core's topics where the node's are remapped.
        files = [str(resolve_params_file(entry, graph.path.parent)) for entry in node.params_files]
        options[core] = {'params_files': files, **pair.core_options.get(core, {}),
                         **{k: v for k, v in node.parameters.items() if k not in NODE_ONLY_PARAMETERS}}
    return list(pair.offline_cores), options


@dataclass
class CommandAgreement:
    """Live commands against offline ones over the offline output's span.

    The decoders stamp a command with its input's stamp, so the same input gives the same
    stamp live and offline: commands are matched by stamp (the first live command of a stamp;
    a stale/hold timer may re-send one). A matched pair differs only where live timers (e.g.
    threshold updates on the node clock) fire between other inputs than offline: such a
    command then equals an offline command ``shift_s`` away. Live-only commands are the
    timers' hold/stale commands, which offline (no time passes between inputs) has not.
    """

    live: int  # live commands inside the offline span
    offline: int
    identical: int  # same validity and values at the same stamp
    differing: int  # matched by stamp, not identical
    live_only: int
    offline_only: int  # offline commands with no live command of their stamp (input lost live)
    max_shift_s: float  # largest distance of a differing command to an identical offline one
    max_abs_difference: float  # largest value difference of matched commands valid in both
    first_difference_s: float | None = None  # session time (since the first offline command) of
    last_difference_s: float | None = None  # the first and last differing command
    first_lost_s: float | None = None  # session time of the first and last offline command
    last_lost_s: float | None = None  # with no live command of its stamp

    @property
    def identical_fraction(self) -> float:
        return self.identical / max(self.identical + self.differing, 1)

    def as_dict(self) -> dict[str, Any]:
        return {**dataclasses.asdict(self), 'identical_fraction': self.identical_fraction}


def read_commands(bag_path: Path) -> list[tuple[int, bool, np.ndarray]]:
    """``(stamp ns, valid, values)`` of every ``/srl/command`` in log order."""
    with SessionBag(bag_path, topics=['/srl/command']) as bag:
        return [(stamp_to_nanoseconds(m.header.stamp), bool(m.valid), np.asarray(m.values, dtype=float))
                for _, _, m in bag.messages()]


def compare_commands(live_bag: Path, offline_bag: Path, tolerance: float = 1e-9) -> CommandAgreement:
    offline = read_commands(offline_bag)
    if not offline:
        raise BagError(f'{offline_bag}: no /srl/command: the offline run produced no command')
    by_stamp = {}
    for stamp, valid, values in offline:
        by_stamp.setdefault(stamp, (valid, values))
    first, last = offline[0][0], offline[-1][0]
    live = {}
    for stamp, valid, values in read_commands(live_bag):
        if first <= stamp <= last:
            live.setdefault(stamp, (valid, values))

    def same(a, b) -> bool:
        return a[0] == b[0] and a[1].shape == b[1].shape and bool(np.all(np.abs(a[1] - b[1]) <= tolerance))

    stamps = np.array(sorted(by_stamp))
    identical = differing = live_only = 0
    shift = difference = 0.0
    differences: list[float] = []
    for stamp, command in live.items():
        reference = by_stamp.get(stamp)
        if reference is None:
            live_only += 1
            continue
        if command[0] and reference[0]:
            difference = max(difference, float(np.abs(command[1] - reference[1]).max()))
        if same(command, reference):
            identical += 1
            continue
        differing += 1
        differences.append((stamp - first) * 1e-9)
        order = np.argsort(np.abs(stamps - stamp))
        nearest = next((s for s in stamps[order] if same(command, by_stamp[int(s)])), None)
        shift = float('inf') if nearest is None else max(shift, abs(int(nearest) - stamp) * 1e-9)
    lost = [(stamp - first) * 1e-9 for stamp in by_stamp if stamp not in live]
    return CommandAgreement(len(live), len(by_stamp), identical, differing, live_only, len(lost), shift,
                            difference, min(differences, default=None), max(differences, default=None),
                            min(lost, default=None), max(lost, default=None))


def ikns_tracking(bag_path: Path) -> dict[str, Any]:
    """How the IKNS command follows the trial's true elbow swivel (seed 000 sec. 4): Pearson r
    over the valid commands inside the ``/ikns/true_swivel`` span (eq. 2 is linear in q along
    the null-space direction), and the extra finger's closure range over the session."""
    with SessionBag(bag_path) as bag:
        finger = [t.name for t in bag.topics if t.name == '/extra_finger/joint_states']
    with SessionBag(bag_path, topics=['/srl/command', '/ikns/true_swivel', *finger]) as bag:
        rows = list(bag.messages())
    swivel = np.array([(t, m.data) for topic, t, m in rows if topic == '/ikns/true_swivel'])
    commands = np.array([(stamp_to_nanoseconds(m.header.stamp), m.values[0]) for topic, _, m in rows
                         if topic == '/srl/command' and m.valid and len(m.values)])
    closure = np.array([m.position[0] for topic, _, m in rows if topic == '/extra_finger/joint_states'])
    if len(swivel) < 2 or len(commands) < 2:
        raise BagError(f'{bag_path}: needs /ikns/true_swivel and valid /srl/command to score the trial')
    inside = commands[(commands[:, 0] >= swivel[0, 0]) & (commands[:, 0] <= swivel[-1, 0])]
    truth = np.interp(inside[:, 0], swivel[:, 0], swivel[:, 1])
    correlation = float(np.corrcoef(truth, inside[:, 1])[0, 1])
    return {'trial_commands': len(inside), 'swivel_correlation': correlation,
            'command_range': [float(inside[:, 1].min()), float(inside[:, 1].max())],
            'finger_closure_range_rad': ([float(closure.min()), float(closure.max())]
                                         if closure.size else None)}


def feedback_summary(bag_path: Path) -> dict[str, Any]:
    """The vibrotactile duty cycles the Panda's motion produced (seed 001 ch. 7, eq. 7.1)."""
    with SessionBag(bag_path, topics=['/feedback/vibrotactile']) as bag:
        duty = np.array([np.asarray(m.duty_cycles, dtype=float) for _, _, m in bag.messages()])
    if duty.size == 0:
        raise BagError(f'{bag_path}: no /feedback/vibrotactile recorded: did vibrotactile_node run?')
    return {'messages': len(duty), 'duty_cycle_max': float(duty.max()),
            'motors_driven': int(np.count_nonzero(duty.max(axis=0) > 0))}


def evaluate_pair(pair: Pair, live_bag: Path, offline_bag: Path, out_dir: Path) -> dict[str, Any]:
    """The pair's task metrics, live and offline, and the offline == live agreement."""
    from srl_bringup.evaluation.display import evaluate_display
    from srl_bringup.evaluation.ikns import evaluate_pouring
    from srl_bringup.evaluation.tasks import evaluate_emg_reaching, evaluate_ur
    from srl_bringup.live.plots import plot_pair

    plot = plot_pair(pair, live_bag, offline_bag, out_dir / 'live_vs_offline.png')
    report: dict[str, Any] = {'pair': f'{pair.decoder} -> {pair.robot}', 'plot': str(plot),
                              'agreement': compare_commands(live_bag, offline_bag).as_dict()}
    for side, bag in (('live', live_bag), ('offline', offline_bag)):
        # The summary, and per trial what the verdict (srl_bringup.live.verdict) names where
        # live and offline differ.
        if pair.hmi == 'ikns':
            report[side] = ikns_tracking(bag)
        elif pair.hmi == 'gaze_breath':
            ur = evaluate_ur(bag, out_dir / f'{side}_evaluation')
            report[side] = {**ur['summary'], 'outcomes': [t['outcome'] for t in ur['trials']],
                            'display': evaluate_display(bag)}
        elif pair.hmi == 'ekns':
            pouring = evaluate_pouring(bag, out_dir / f'{side}_evaluation')
            report[side] = {**pouring['summary'], 'errors_g': [t['error_g'] for t in pouring['trials']]}
        else:
            reaching = evaluate_emg_reaching(bag, out_dir / f'{side}_evaluation')
            report[side] = {**reaching['summary'], 'trial_times_s': reaching['trial_times_s'],
                            'feedback': feedback_summary(bag)}
    return report


def metric_line(hmi: str, result: dict[str, Any]) -> str:
    """One table cell: the pair's headline metric."""
    if hmi == 'ikns':
        # The sign of eq. 2's direction is the calibration's choice: how well, not which way.
        return f"|r(command, true swivel)| {abs(result['swivel_correlation']):.3f}"
    if hmi == 'gaze_breath':
        b, display = result['breakdown'], result['display']
        pulses = display['pulses']['left'] + display['pulses']['right']
        return (f"UR {b['success']}/{result['trials']} (NE {b['NE']}, TE {b['TE']}, WE {b['WE']}), "
                f"{pulses} pulses, tactor +-{display['tactor_max_deviation_deg']:.2f} deg")
    if hmi == 'ekns':
        time = result['completion_time_mean_s']
        return (f"pour error {result['error_mean_g']:.1f} g over {result['trials']} trials"
                + (f", tau {time:.1f} s" if time is not None else ''))
    time = result['normalised_trial_time']
    return (f"reach score {result['score']}/{result['targets']}"
            + (f", eq. 6.9 time {time:.2f}" if time is not None else '')
            + f", duty max {result['feedback']['duty_cycle_max']:.2f}")


def agreement_line(agreement: dict[str, Any]) -> str:
    text = f"{agreement['identical']}/{agreement['identical'] + agreement['differing']} identical"
    shift = agreement['max_shift_s']
    if agreement['differing'] and shift is not None and np.isfinite(shift):
        text += f", rest within {shift * 1e3:.0f} ms"
    elif agreement['differing']:  # no offline command equals them (a closed loop, a lost input)
        text += f", {agreement['differing']} differ by <= {agreement['max_abs_difference']:.2f}"
    text += f", {agreement['live_only']} timer-only"
    return text + (f", {agreement['offline_only']} not live" if agreement['offline_only'] else '')
