"""What fits a bag: the ``--task`` values ``evaluate`` can score on it and the ``--cores``
chains ``offline`` can run over it, inferred from its topics (no rclpy, no core is built).

``evaluate`` and ``offline`` ask here before working when the chosen task's topics or the chosen
cores' inputs are not in the bag, so the error names the values that fit instead of only
"missing topics". A task's topics are its evaluation's own (``REQUIRED_TOPICS`` of
``srl_bringup.evaluation.ikns``, ``UR_REQUIRED``/``EMG_TOPICS`` of ``evaluation.tasks``,
``VIPRO_TOPICS``); a core's inputs and outputs with its default topics are ``CORE_TOPICS``
(test_srl_bringup_cli_hints checks them against the built cores).
"""

from __future__ import annotations

from pathlib import Path

#: core -> (inputs, outputs) with the core's default topics.
CORE_TOPICS: dict[str, tuple[frozenset[str], frozenset[str]]] = {
    'ikns': (frozenset({'/human/joint_states', '/srl/calibration/phase'}), frozenset({'/srl/command'})),
    'ekns': (frozenset({'/human/foot_joint_states', '/srl/calibration/phase'}), frozenset({'/srl/command'})),
    'emg': (frozenset({'/emg/raw'}), frozenset({'/srl/command', '/emg/envelope'})),
    'gaze_breath': (frozenset({'/breath/belt', '/gaze/ray', '/gaze/targets', '/planar_xra/end_effector',
                               '/srl/calibration/phase'}),
                    frozenset({'/breath/state', '/gaze/selection', '/srl/command'})),
    **{robot: (frozenset({'/srl/command'}),
               frozenset(f'/{robot}/{t}' for t in ('contacts', 'end_effector', 'joint_states', 'markers',
                                                   'robot_description')))
       for robot in ('extra_finger', 'planar_xra', 'panda')},
    'feedback': (frozenset({'/feedback/catch_trial', '/panda/contacts', '/panda/end_effector',
                            '/panda/joint_states'}),
                 frozenset({'/feedback/haptic_display', '/feedback/vibrotactile'})),
}
DECODERS = ('ikns', 'ekns', 'emg', 'gaze_breath')
ROBOTS = ('extra_finger', 'planar_xra', 'panda')
#: Inputs that alone do not make a decoder fit a bag (every session has phase markers).
NOT_A_SIGNAL = frozenset({'/srl/calibration/phase', '/srl/command', '/planar_xra/end_effector'})


def task_topics() -> dict[str, tuple[str, ...]]:
    """``--task`` -> the topics its evaluation needs."""
    from srl_bringup.evaluation.ikns import REQUIRED_TOPICS
    from srl_bringup.evaluation.tasks import EMG_TOPICS, UR_REQUIRED
    from srl_bringup.evaluation.vipro import VIPRO_TOPICS

    return {'vipro': tuple(VIPRO_TOPICS), 'ur': UR_REQUIRED, 'emg': EMG_TOPICS, **REQUIRED_TOPICS}


def bag_topics(bag: Path | str) -> set[str]:
    """The bag's topic names; ``BagError`` for a bag that does not open."""
    from srl_common.bags import SessionBag

    with SessionBag(bag) as opened:
        return {t.name for t in opened.topics}


def fitting_tasks(topics: set[str]) -> list[str]:
    return [task for task, needed in task_topics().items() if set(needed) <= topics]


def fitting_chains(topics: set[str]) -> list[tuple[tuple[str, ...], list[str]]]:
    """``(cores, tasks)``: a decoder whose signal is in the bag followed by each robot, and the
    tasks its output bag could be scored on; chains a task fits come first."""
    chains = []

    def add(cores: tuple[str, ...], robot: str, produced: set[str]) -> None:
        tasks = fitting_tasks(produced)
        # Tasks scored on what this robot does (its joints, contacts) are this chain's own.
        own = [t for t in tasks if set(task_topics()[t]) & CORE_TOPICS[robot][1]]
        chains.append((cores, own or tasks, bool(own)))

    for decoder in DECODERS:
        inputs, outputs = CORE_TOPICS[decoder]
        if not (inputs - NOT_A_SIGNAL) & topics:
            continue
        for robot in ROBOTS:
            add((decoder, robot), robot, topics | outputs | CORE_TOPICS[robot][1])
    if '/srl/command' in topics:  # an output bag: robots (and the Panda's feedback) replay it
        for robot in ROBOTS:
            add((robot, 'feedback') if robot == 'panda' else (robot,), robot, topics | CORE_TOPICS[robot][1])
    chains.sort(key=lambda chain: (not chain[2], not chain[1]))
    return [(cores, tasks) for cores, tasks, _ in chains]


def _chains_text(bag: Path | str, chains: list[tuple[tuple[str, ...], list[str]]]) -> str:
    with_tasks = [(c, t) for c, t in chains if t]
    shown = with_tasks or chains
    return '; '.join(f'`srl offline {bag} OUT --cores {" ".join(cores)}`'
                     + (f' then `srl evaluate OUT --task {"|".join(tasks)}`' if tasks else '')
                     for cores, tasks in shown[:4])


def evaluate_hint(bag: Path | str, task: str, topics: set[str]) -> str | None:
    """None when ``task``'s topics are in the bag; else what is missing and what fits."""
    needed = task_topics()[task]
    missing = [t for t in needed if t not in topics]
    if not missing:
        return None
    text = f'{bag}: --task {task} needs {", ".join(missing)}, not in this bag'
    tasks = fitting_tasks(topics)
    if tasks:
        return text + f': its topics fit --task {" or --task ".join(tasks)}'
    chains = fitting_chains(topics)
    if chains:
        return text + (': it is an input session (no task output): run the cores over it first, e.g. '
                       + _chains_text(bag, chains))
    return text + f' (its topics: {", ".join(sorted(topics))}); no --task fits it'


def offline_hint(bag: Path | str, cores: list[str], topics: set[str]) -> str | None:
    """None when a chosen core consumes a topic of the bag; else the ``--cores`` that fit."""
    needed = set().union(*(CORE_TOPICS[c][0] for c in cores if c in CORE_TOPICS))
    if any(c not in CORE_TOPICS for c in cores) or needed & topics:
        return None
    text = (f'{bag}: none of the topics --cores {" ".join(cores)} consume ({", ".join(sorted(needed))}) '
            'is in this bag')
    chains = fitting_chains(topics)
    if chains:
        return text + f'; its topics fit: {_chains_text(bag, chains)}'
    return text + f' (its topics: {", ".join(sorted(topics))}); no built-in core consumes them'
