"""HMI swap as the mission promises (issue 16 item 5): a shipped graph for each cross pairing of
decoder x robot, each run here on a generated session through the nodes' own runners.

Each graph's decoder and robot are built as their offline cores (``srl_common.offline``: the
ROS-free runner each node drives, so offline == live by construction) from the graph entry's
params files and parameters, chained by the offline engine (the decoder's commands feed the
robot, the robot's end-effector pose feeds gaze/breath) over the virtual subject's session
(calibration phases, then trials): the decoder calibrates from the phases and must publish
valid commands that the robot accepts and follows. The gaze/breath x extra finger graph also
runs live in one process (the frame of the finger's pose is the case the issue found broken).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sim_robots.offline import ROBOT_CORES
from srl_bringup.graph.runner import load_graph, resolve_params_file
from srl_bringup.subjects.emg import emg_session_messages
from srl_bringup.subjects.gaze_breath import gaze_breath_session_messages
from srl_bringup.subjects.ikns import ikns_session_messages
from srl_common.bag_types import srl_typestore
from srl_common.offline import make_core, run_cores

GRAPHS = Path(__file__).resolve().parents[1] / 'graphs'
#: The cross pairings full_system.yaml does not ship (it has IKNS -> finger, gaze/breath -> XRA,
#: EMG -> Panda and EKNS -> Panda): graph file -> (decoder executable, robot executable).
PAIRINGS = {
    'ikns_planar_xra.yaml': ('ikns_node', 'planar_xra'),
    'ikns_panda.yaml': ('ikns_node', 'panda'),
    'emg_extra_finger.yaml': ('emg_node', 'extra_finger'),
    'emg_planar_xra.yaml': ('emg_node', 'planar_xra'),
    'gaze_breath_extra_finger.yaml': ('gaze_breath_node', 'extra_finger'),
    'gaze_breath_panda.yaml': ('gaze_breath_node', 'panda'),
}
CORE_OF = {'ikns_node': 'ikns', 'emg_node': 'emg', 'gaze_breath_node': 'gaze_breath'}


def session(decoder: str) -> list[tuple[str, int, object]]:
    """The decoder's generated session (seed 0): calibration, then trials; (topic, ns, msg)."""
    if decoder == 'ikns_node':
        items = ikns_session_messages(seed=0)
    elif decoder == 'emg_node':
        items = emg_session_messages(seed=0, short=True)
    else:
        items = gaze_breath_session_messages(seed=0, trials=2)
    return [(topic, time_ns, msg) for topic, _, time_ns, msg in items]


def test_every_cross_pairing_is_shipped_and_wired_by_the_rule():
    """Remap the command topic (decoder and robot share it, nobody else) and bind the DoFs with
    command_dofs; gaze/breath also takes the robot's pose in the robot's frame."""
    shipped = {p.name for p in GRAPHS.glob('*.yaml')}
    assert set(PAIRINGS) <= shipped
    for name, (decoder, robot) in PAIRINGS.items():
        nodes = {n.executable: n for n in load_graph(GRAPHS / name).nodes}
        assert set(nodes) == {decoder, robot}, name
        topic = nodes[decoder].remappings['srl/command']
        assert topic == nodes[robot].remappings['srl/command'] and topic != 'srl/command'
        assert 'command_dofs' in nodes[robot].parameters, name
        if decoder == 'gaze_breath_node':
            assert nodes[decoder].remappings['robot/end_effector'] == f'/{robot}/end_effector'
            frame = ROBOT_CORES[robot].resolve([str(resolve_params_file(f, GRAPHS)) for f in
                                                nodes[robot].params_files], nodes[robot].parameters).frame_id
            assert nodes[decoder].parameters['end_effector.frame'] == frame


def emg_calibration(messages, params_files, parameters, path: Path) -> str:
    """What ``emg_calibrate`` writes for this session (``emg_node.offline.calibrate_bag``'s
    steps, on the messages in memory: the EMG core decodes from a calibration file)."""
    from emg_node.core.calibration_io import save_emg_calibration
    from emg_node.core.runner import EmgRunner
    from emg_node.offline import PHASE_TOPIC, RAW_TOPIC
    from emg_node.parameters import resolve

    runner = EmgRunner(resolve(params_files, parameters))
    runner.start_calibration('emg_session')
    for topic, time_ns, msg in messages:
        if topic == PHASE_TOPIC:
            runner.phase(msg, time_ns)
        elif topic == RAW_TOPIC:
            runner.block(msg, time_ns)
    return str(save_emg_calibration(path, runner.compute()))


def cores(name: str, typestore, messages, tmp_path: Path):
    decoder, robot = PAIRINGS[name]
    nodes = {n.executable: n for n in load_graph(GRAPHS / name).nodes}

    def files(node):
        return [str(resolve_params_file(f, GRAPHS)) for f in node.params_files]

    # The calibration comes from the session's phases: computed live by the IKNS core (kept in
    # memory), computed first for the EMG core (it decodes from a file), gaze/breath's baseline.
    decoder_parameters = {**nodes[decoder].parameters}
    decoder_parameters.pop('calibration_file', None)
    if decoder == 'emg_node':
        decoder_parameters['calibration_file'] = emg_calibration(
            messages, files(nodes[decoder]), decoder_parameters, tmp_path / 'emg.npz')
    options = {'end_effector_topic': f'/{robot}/end_effector'} if decoder == 'gaze_breath_node' else {}
    decoder_core = make_core(CORE_OF[decoder], typestore, params_files=files(nodes[decoder]), **options,
                             **decoder_parameters)
    robot_core = make_core(robot, typestore, params_files=files(nodes[robot]), **nodes[robot].parameters)
    return decoder_core, robot_core


@pytest.mark.parametrize('name', sorted(PAIRINGS))
def test_the_robot_follows_valid_commands_of_the_swapped_decoder(name, tmp_path):
    typestore = srl_typestore()
    messages = session(PAIRINGS[name][0])
    decoder, robot = cores(name, typestore, messages, tmp_path)
    result = run_cores(messages, [decoder, robot], typestore, copy_inputs=False)
    commands = [m for t, _, _, m in result.messages if t == '/srl/command']
    valid = [m for m in commands if m.valid]
    assert len(valid) >= 10, f'{name}: {len(valid)} valid of {len(commands)} commands'
    assert robot.rejected == {}, robot.rejected  # every command was accepted (stamps, sizes, values)
    # The decoder's DoFs reach an axis (bound by command_dofs), and the axis moved.
    assert robot.runner.command_map.pairs(list(valid[0].dof_names)), name
    positions = np.array([m.position for t, _, _, m in result.messages if t == robot.joint_topic])
    travel = positions.max(axis=0) - positions.min(axis=0)
    assert travel.max() > 1e-3, f'{name}: the robot did not move (travel {travel})'
    if PAIRINGS[name][0] == 'gaze_breath_node':
        assert not any(k.startswith('end_effector') for k in decoder.rejected), decoder.rejected


def test_gaze_breath_takes_the_live_fingertip_pose_through_the_graph(ros_context):
    """The shipped graph composed in one process: the decoder accepts the finger's pose (frame
    extra_finger_base, once refused as not chest) and holds it in chest, moved by the graph's
    end_effector.transform, equal to the finger's own tool position plus that offset."""
    import time

    from srl_bringup.graph.composed import ComposedGraph

    graph = load_graph(GRAPHS / 'gaze_breath_extra_finger.yaml')
    with ComposedGraph(graph, ros_context) as composed:
        nodes = {n.get_name(): n for n in composed.nodes}
        decoder, finger = nodes['gaze_breath_node'], nodes['extra_finger']
        deadline = time.monotonic() + 30.0   # a wait, not a bound on speed
        while getattr(getattr(decoder, 'runner', None), 'end_effector_position', None) is None and (
                time.monotonic() < deadline):
            composed.spin_once(0.02)
        position = decoder.runner.end_effector_position
        assert position is not None, 'no fingertip pose accepted'
        tip, _ = finger.runner.tool()  # the finger holds still (no command): the same pose
        offset = graph.nodes[0].parameters['end_effector.transform'][:3]
        assert position == pytest.approx(np.asarray(tip) + offset, abs=1e-12)
        assert 'end_effector.frame' not in decoder.diagnostics.tracker.problems
