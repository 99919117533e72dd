"""The full system live over DDS on the bundled sessions: README's main job.

Every step is a tool a user can run by hand; this module strings them together:

1. ``calibrate``: IKNS from ``bags/ikns_session``'s phase markers, EKNS from
   ``bags/ekns_pouring_session``'s; HD-EMG from a short session generated on demand
   (``generate --session emg --short``: raw HD-EMG is too large to bundle).
2. ``graph``: ``graphs/full_system.yaml`` as separate processes, every node on
   ``use_sim_time`` and the calibration files of step 1 (IKNS -> extra finger,
   gaze/breath -> planar XRA with the chest display, HD-EMG -> Panda with ViPro feedback,
   EKNS foot -> the pouring Panda's last joint).
3. ``record``: commands, robot states, feedback and the task topics, into one MCAP bag.
4. ``play``: the four sessions merged on one ``/clock``, with their original timing (of the
   EKNS session only the foot and its phase markers: its arm is ``/human/joint_states`` too,
   which the IKNS decoder would take).
5. Per pair: the recording split into an output bag like ``offline`` writes (the pair's
   command topic as ``/srl/command``, its renamed topics, the session's task inputs that are
   not played), evaluated by ``srl_bringup.live.report``, and the same input through the
   offline cores for the offline == live comparison.

This module has no rclpy import: the live parts run as processes.
"""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from srl_bringup.graph.runner import Graph, GraphRunner, load_graph, share_directory
from srl_common.bags import BagError
from srl_common.processes import NodeProcess, executable_path


def full_system_graph() -> Path:
    """The installed ``graphs/full_system.yaml`` of srl_bringup."""
    return share_directory('srl_bringup') / 'graphs' / 'full_system.yaml'


@dataclass(frozen=True)
class Pair:
    """One HMI driving one robot in the full graph, and how its session is scored."""

    hmi: str
    session: str  # input bag name under the bags folder (or generated under the output)
    decoder: str  # node names in the graph file
    robot: str
    task_topics: tuple[str, ...]  # session topics the evaluation needs, recorded live
    robot_topics: tuple[str, ...]
    offline_cores: tuple[str, ...]
    extra_topics: tuple[str, ...] = ()  # further outputs recorded for this pair
    core_nodes: dict[str, str] = field(default_factory=dict)  # core -> its node where not the default
    core_options: dict[str, dict[str, str]] = field(default_factory=dict)  # offline topics of a core
    played_topics: tuple[str, ...] = ()  # only these session topics play live (default: all)
    session_topics: tuple[str, ...] = ()  # task inputs copied from the session into the live bag
    renames: dict[str, str] = field(default_factory=dict)  # recorded topic -> topic in the output bag

    @property
    def command_topic(self) -> str:
        return f'/srl/command/{self.hmi}'


PAIRS = (
    Pair('ikns', 'ikns_session', 'ikns_node', 'extra_finger', ('/ikns/true_swivel',),
         ('/extra_finger/joint_states', '/extra_finger/end_effector'), ('ikns', 'extra_finger')),
    Pair('gaze_breath', 'gaze_breath_session', 'gaze_breath_node', 'planar_xra',
         ('/ur/target', '/gaze/targets'), ('/planar_xra/joint_states', '/planar_xra/end_effector'),
         ('gaze_breath', 'planar_xra', 'feedback'),
         ('/breath/state', '/planar_xra/contacts', '/chest_display/haptic_display'),
         core_nodes={'feedback': 'chest_display'},
         core_options={'feedback': {'robot_topic': '/planar_xra', 'feedback_topic': '/chest_display'}}),
    Pair('emg', 'emg_session', 'emg_node', 'panda', ('/emg/reach/target',),
         ('/panda/joint_states', '/panda/end_effector'), ('emg', 'panda', 'feedback'),
         ('/feedback/vibrotactile', '/feedback/haptic_display')),
    Pair('ekns', 'ekns_pouring_session', 'ekns_node', 'pouring_panda', (),
         ('/pouring_panda/joint_states', '/pouring_panda/end_effector'), ('ekns', 'panda'),
         core_nodes={'panda': 'pouring_panda'},
         played_topics=('/human/foot_joint_states', '/srl/calibration/phase'),
         session_topics=('/human/joint_states', '/ikns/task/trial', '/ikns/task/target',
                         '/ikns/task/target_value'),
         renames={'/pouring_panda/joint_states': '/panda/joint_states',
                  '/pouring_panda/end_effector': '/panda/end_effector'}),
)
#: Decoders that would recompute (and overwrite) their calibration from the session's phase
#: markers live: they keep the one calibration the offline run uses too.
NO_AUTO_COMPUTE = ('ikns', 'ekns')

#: Types of the recorded topics (the recorder subscribes before every publisher is up).
RECORDED_TYPES = {
    '/srl/command/ikns': 'srl_interfaces/msg/SrlCommand',
    '/srl/command/gaze_breath': 'srl_interfaces/msg/SrlCommand',
    '/srl/command/emg': 'srl_interfaces/msg/SrlCommand',
    '/srl/command/ekns': 'srl_interfaces/msg/SrlCommand',
    '/ikns/true_swivel': 'std_msgs/msg/Float64',
    '/ur/target': 'geometry_msgs/msg/PointStamped',
    '/gaze/targets': 'srl_interfaces/msg/GazeTargetArray',
    '/emg/reach/target': 'geometry_msgs/msg/PointStamped',
    '/breath/state': 'srl_interfaces/msg/BreathingState',
    '/extra_finger/joint_states': 'sensor_msgs/msg/JointState',
    '/extra_finger/end_effector': 'geometry_msgs/msg/PoseStamped',
    '/planar_xra/joint_states': 'sensor_msgs/msg/JointState',
    '/planar_xra/end_effector': 'geometry_msgs/msg/PoseStamped',
    '/panda/joint_states': 'sensor_msgs/msg/JointState',
    '/panda/end_effector': 'geometry_msgs/msg/PoseStamped',
    '/feedback/vibrotactile': 'srl_interfaces/msg/VibrotactileCommand',
    '/feedback/haptic_display': 'srl_interfaces/msg/HapticDisplayCommand',
    '/planar_xra/contacts': 'srl_interfaces/msg/ContactEvent',
    '/chest_display/haptic_display': 'srl_interfaces/msg/HapticDisplayCommand',
    '/pouring_panda/joint_states': 'sensor_msgs/msg/JointState',
    '/pouring_panda/end_effector': 'geometry_msgs/msg/PoseStamped',
}


@dataclass
class LiveRun:
    """Where a live run put its files, and what its processes did."""

    out: Path
    sessions: dict[str, Path] = field(default_factory=dict)  # hmi -> input bag
    played: dict[str, Path] = field(default_factory=dict)  # hmi -> what plays live (its topics)
    calibration: dict[str, Path] = field(default_factory=dict)  # hmi -> calibration file
    recording: Path | None = None
    play_seconds: float = 0.0
    exit_codes: dict[str, int] = field(default_factory=dict)
    logs: Path | None = None

    @property
    def clean_exit(self) -> bool:
        return bool(self.exit_codes) and all(code == 0 for code in self.exit_codes.values())


def _tool(*args: str, timeout: float = 300) -> str:
    """Run ``python -m srl_bringup ARGS``; its output, or ``BagError`` with it on failure."""
    done = subprocess.run([sys.executable, '-m', 'srl_bringup', *args], capture_output=True, text=True,
                          timeout=timeout)
    if done.returncode != 0:
        raise BagError(f'srl_bringup {" ".join(args)} failed ({done.returncode}):\n'
                       f'{done.stdout}{done.stderr}')
    return done.stdout + done.stderr


def graph_calibration_files(graph: Graph | None = None) -> dict[str, Path]:
    """``hmi -> calibration file`` the full graph's decoders load (their ``calibration_file``
    parameters): the one definition of where the full graph's calibration lives. The demo
    writes them there (its default ``--out`` is the folder above, ``default_out``), so
    ``srl graph full_system`` after ``make demo`` starts calibrated."""
    graph = graph or load_graph(full_system_graph())
    files = {}
    for pair in PAIRS:
        node = next((n for n in graph.nodes if n.label == pair.decoder), None)
        if node is not None and node.parameters.get('calibration_file'):
            files[pair.hmi] = Path(str(node.parameters['calibration_file']))
    folders = {path.parent for path in files.values()}
    if len(folders) != 1:
        raise BagError(f'{graph.path}: the decoders\' calibration_file parameters must share one folder '
                       f'(they name {sorted(map(str, folders))})')
    return files


def default_out(graph: Graph | None = None) -> Path:
    """The demo's default output folder: the one holding the full graph's calibration folder."""
    return next(iter(graph_calibration_files(graph).values())).parent.parent


def prepare(bags: Path, out: Path, report: Callable[[str], None],
            calibration_files: dict[str, Path] | None = None) -> LiveRun:
    """Step 1: the input sessions and calibration files (EMG session generated once). The
    calibration files go to ``out/<the graph's calibration folder>/`` under the graph's file
    names (``graph_calibration_files``): with the default ``out``, exactly where the graph reads them."""
    run = LiveRun(out)
    files = calibration_files or graph_calibration_files()
    folder = out / next(iter(files.values())).parent.name
    folder.mkdir(parents=True, exist_ok=True)
    for pair in PAIRS:
        run.sessions[pair.hmi] = run.played[pair.hmi] = bags / pair.session
    emg = run.sessions['emg'] = run.played['emg'] = out / 'emg_session'
    if not (emg / 'metadata.yaml').is_file():
        report(f'generating the HD-EMG session (short protocol, seed 0) into {emg} ...')
        _tool('generate', str(emg), '--session', 'emg', '--short', '--overwrite')
    for pair in PAIRS:
        if pair.played_topics:
            run.played[pair.hmi] = played_copy(run.sessions[pair.hmi], pair.played_topics,
                                               out / f'{pair.hmi}_played')
    for hmi in ('ikns', 'emg', 'ekns'):
        path = run.calibration[hmi] = folder / files[hmi].name
        _tool('calibrate', hmi, str(run.sessions[hmi]), str(path))
    report('calibrated IKNS (bags/ikns_session), EKNS (bags/ekns_pouring_session) and HD-EMG '
           f'(generated session) into {folder}')
    return run


def played_copy(session: Path, topics: tuple[str, ...], output: Path) -> Path:
    """``session`` with only ``topics`` (what one pair plays live), as a new bag."""
    from srl_common.bag_types import srl_typestore
    from srl_common.bags import SessionBag, write_bag

    typestore = srl_typestore()
    with SessionBag(session, topics=list(topics), typestore=typestore) as bag:
        write_bag(output, [(c.topic, c.msgtype, t, data) for c, t, data in bag.raw_messages()], typestore,
                  overwrite=True)
    return output


def live_graph(run: LiveRun, graph_file: Path | None = None) -> Graph:
    """The full-system graph on sim time with this run's calibration files."""
    graph = load_graph(graph_file or full_system_graph())
    nodes = []
    for node in graph.nodes:
        parameters = {**node.parameters, 'use_sim_time': True}
        hmi = next((p.hmi for p in PAIRS if p.decoder == node.label), None)
        if hmi in run.calibration:
            parameters['calibration_file'] = str(run.calibration[hmi].resolve())
        if hmi in NO_AUTO_COMPUTE:
            parameters['auto_compute'] = False
        nodes.append(dataclasses.replace(node, parameters=parameters))
    return dataclasses.replace(graph, nodes=tuple(nodes))


def recorded_topics() -> list[str]:
    topics = []
    for pair in PAIRS:
        topics += [pair.command_topic, *pair.task_topics, *pair.robot_topics, *pair.extra_topics]
    return topics


#: The player's progress lines (``srl_bringup.live.progress``) relayed every this many s.
PROGRESS_PERIOD_S = 10.0


def progress_lines(log: str) -> list[str]:
    """The player's progress lines in its log (``play [###...] 12.3 / 113.0 s ...``)."""
    return [line.strip() for line in log.splitlines() if line.startswith('play [')]


def run_live(run: LiveRun, graph: Graph, rate: float, report: Callable[[str], None],
             timeout_s: float = 600.0, ros_args: list[str] | tuple[str, ...] = ()) -> LiveRun:
    """Steps 2-4: graph up, recorder up, the sessions played merged on ``/clock``, all stopped.
    The player's progress is reported every ``PROGRESS_PERIOD_S``; ``ros_args`` (``--ros-args``
    sections) end every graph node's command line."""
    run.logs = run.out / 'logs'
    run.recording = run.out / 'live'
    if run.recording.exists():
        shutil.rmtree(run.recording)
    runner = GraphRunner(graph, run.logs, ros_args)
    recorder = player = None
    try:
        runner.start()
        topics = recorded_topics()
        recorder = NodeProcess(
            [str(executable_path('srl_bringup', 'record')), str(run.recording), *topics, '--types',
             *(f'{t}:={RECORDED_TYPES[t]}' for t in topics), '--discovery-timeout', '0', '--reliable',
             '--ros-args', '-p', 'use_sim_time:=true'], run.logs)
        report(f'graph: {len(graph.nodes)} nodes as processes ({", ".join(n.label for n in graph.nodes)}), '
               f'recorder on {len(topics)} topics; logs in {run.logs}')
        sessions = [str(run.played[p.hmi]) for p in PAIRS]
        player = NodeProcess(
            [str(executable_path('srl_bringup', 'play')), *sessions, '--clock', '--rate', f'{rate:g}',
             '--progress-period', f'{PROGRESS_PERIOD_S:g}', '--wait-subscribers', '60', '--wait-nodes',
             'srl_record',
             *(n.label for n in graph.nodes)], run.logs)
        report(f'play: {len(sessions)} sessions merged on one /clock at rate {rate:g} ...')
        started = time.monotonic()
        deadline = started + timeout_s
        relayed = 0
        while player.running() and time.monotonic() < deadline:
            lines = progress_lines(player.output())
            for line in lines[relayed:]:
                report(line)
            relayed = len(lines)
            dead = runner.exited()
            if dead or not recorder.running():
                names = [n.label for n, _ in dead] + ([] if recorder.running() else ['record'])
                raise BagError(f'{", ".join(names)} exited during the run; see the logs in {run.logs}')
            time.sleep(0.1)
        run.play_seconds = time.monotonic() - started
        run.exit_codes['play'] = player.stop()
        for line in progress_lines(player.output())[relayed:]:
            report(line)
        time.sleep(0.5)  # the last robot states and feedback reach the recorder
        run.exit_codes['record'] = recorder.stop(timeout=20)
        recorder = None
        run.exit_codes.update(runner.stop())
    finally:
        for process in (player, recorder):
            if process is not None:
                process.stop()
        runner.stop()
    return run
