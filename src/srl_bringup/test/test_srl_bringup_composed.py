"""A graph file composed in one process: the nodes come from their entry points with their
names, parameters and remappings; the full system runs, pairs and stops like the processes."""

import signal
import subprocess
import sys
import time
from array import array
from pathlib import Path

import numpy as np
import pytest
import yaml
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from srl_bringup.__main__ import main as umbrella_main
from srl_bringup.graph.composed import ComposedGraph, entry_point_factory
from srl_bringup.graph.runner import GraphError, load_graph
from srl_common import qos
from srl_common.bags import SessionBag
from srl_common.conversions import set_stamp, stamp_to_nanoseconds
from srl_interfaces.msg import SampleBlock, SrlCommand

FULL = Path(__file__).resolve().parents[1] / 'graphs' / 'full_system.yaml'
BAGS = Path(__file__).resolve().parents[3] / 'bags'
FULL_NODES = ('ikns_node', 'extra_finger', 'gaze_breath_node', 'planar_xra', 'chest_display', 'emg_node',
              'panda', 'vibrotactile_node', 'ekns_node', 'pouring_panda')


def ikns_trial_joint_states() -> list[JointState]:
    """The bundled IKNS session's decoding trial (after its calibration points), 4 s of it."""
    with SessionBag(BAGS / 'ikns_session', topics=['/human/joint_states', '/ikns/true_swivel']) as bag:
        rows = list(bag.raw_messages())
    begin = next(t for c, t, _ in rows if c.topic == '/ikns/true_swivel')
    return [deserialize_message(raw, JointState) for c, t, raw in rows
            if c.topic == '/human/joint_states' and t >= begin][:200]


def write_graph(path: Path, nodes: list[dict]) -> Path:
    path.write_text(yaml.safe_dump({'description': 'test', 'nodes': nodes}))
    return path


def spin_composed(composed: ComposedGraph, predicate, timeout: float = 20.0) -> bool:
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline:
        composed.spin_once(0.02)
    return predicate()


def test_a_composed_node_gets_its_name_params_files_parameters_and_remappings(ros_context, tmp_path):
    (tmp_path / 'rate.yaml').write_text('/**:\n  ros__parameters:\n    control_rate: 37.0\n')
    graph = load_graph(write_graph(tmp_path / 'g.yaml', [{
        'package': 'sim_robots', 'executable': 'panda', 'name': 'left_arm',
        'params_files': ['pkg://sim_robots/config/panda.yaml', 'rate.yaml'],
        'parameters': {'use_sim_time': True, 'mode': 'planar', 'command_dofs': ['dof1', 'dof2']},
        'remappings': {'srl/command': '/srl/robots/command'}}]))
    with ComposedGraph(graph, ros_context) as composed:
        (node,) = composed.nodes
        assert node.get_fully_qualified_name() == '/left_arm'
        assert node.get_parameter('use_sim_time').value is True
        assert node.get_parameter('mode').value == 'planar'
        assert list(node.get_parameter('command_dofs').value) == ['dof1', 'dof2']
        # The second params file (relative to the graph file) applies to any node name.
        assert node.get_parameter('control_rate').value == 37.0
        # Autostart: the robot subscribes its (remapped) command topic once active.
        assert spin_composed(composed, lambda: node.count_subscribers('/srl/robots/command') > 0)


def test_autostart_false_leaves_a_composed_lifecycle_node_unconfigured(ros_context, tmp_path):
    graph = load_graph(write_graph(tmp_path / 'g.yaml', [{
        'package': 'sim_robots', 'executable': 'extra_finger', 'parameters': {'autostart': False}}]))
    with ComposedGraph(graph, ros_context) as composed:
        composed.spin_once(0.2)
        composed.spin_once(0.2)
        assert composed.nodes[0].count_subscribers('/srl/command') == 0


def test_an_executable_without_node_options_is_refused_in_one_line(tmp_path):
    graph = load_graph(write_graph(tmp_path / 'g.yaml', [
        {'package': 'srl_bringup', 'executable': 'command_echo'}]))
    with pytest.raises(GraphError, match=r'command_echo: .*takes no node options.*without --composed'):
        entry_point_factory(graph, graph.nodes[0])
    graph = load_graph(write_graph(tmp_path / 'h.yaml', [
        {'package': 'sim_robots', 'executable': 'no_such_robot'}]))
    with pytest.raises(GraphError, match="has no executable 'no_such_robot'"):
        entry_point_factory(graph, graph.nodes[0])


@pytest.mark.parametrize('composed', [True, False], ids=['composed', 'processes'])
def test_an_unknown_package_gives_a_one_line_error(tmp_path, composed):
    bad = write_graph(tmp_path / 'bad.yaml', [
        {'package': 'sim_robots', 'executable': 'panda'},
        {'package': 'no_such_package', 'executable': 'node', 'name': 'ghost'}])
    result = subprocess.run(
        [sys.executable, '-m', 'srl_bringup', 'graph', str(bad), '--duration', '1', '--logs',
         str(tmp_path / 'logs'), *(['--composed'] if composed else [])],
        capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in result.stderr, result.stderr
    assert lines[0].startswith('graph: ') and "node ghost: no package 'no_such_package'" in lines[0]


@pytest.mark.graph
def test_the_full_graph_composed_runs_its_ten_nodes_pairs_them_and_stops_on_sigint(ros_node, tmp_path):
    # The graph's IKNS calibration file (relative to the working directory), from the bundled session.
    assert umbrella_main(['calibrate', 'ikns', str(BAGS / 'ikns_session'),
                          str(tmp_path / 'out' / 'demo' / 'calibration' / 'ikns.npz')]) == 0
    process = subprocess.Popen(
        [sys.executable, '-m', 'srl_bringup', 'graph', str(FULL), '--composed'],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        for name in FULL_NODES:
            assert ros_node.wait_for_node(f'/{name}', timeout=60), f'{name} not in the ROS graph'
        node = ros_node.node
        commands, fingers = [], []
        node.create_subscription(SrlCommand, '/srl/command/gaze_breath', commands.append, qos.COMMAND)
        node.create_subscription(JointState, '/extra_finger/joint_states', fingers.append,
                                 qos.SENSOR_SUBSCRIPTION)
        belt = node.create_publisher(SampleBlock, '/breath/belt', qos.SENSOR_PUBLICATION)
        finger_command = node.create_publisher(SrlCommand, '/srl/command/ikns', qos.COMMAND)
        assert ros_node.spin_until(lambda: belt.get_subscription_count() > 0
                                   and finger_command.get_subscription_count() > 0, timeout=30)
        # A decoder input reaches its command topic: belt blocks (repeated until the readers have
        # matched), each answered by a command stamped with the block's newest sample (a hold:
        # uncalibrated) on /srl/command/gaze_breath.
        newest: set[int] = set()

        def send_block() -> None:
            block = SampleBlock(channel_count=1, sample_count=32, sample_rate=512.0,
                                sequence=len(newest) + 1, data=array('d', [0.0] * 32))
            set_stamp(block.header.stamp, node.get_clock().now().nanoseconds)
            block.header.frame_id = 'chest'
            newest.add(stamp_to_nanoseconds(block.header.stamp) + round(31 / 512 * 1e9))
            belt.publish(block)

        timer = node.create_timer(0.0625, send_block)
        assert ros_node.spin_until(
            lambda: any(abs(stamp_to_nanoseconds(c.header.stamp) - n) < 1000
                        for c in commands for n in newest), 30)
        node.destroy_timer(timer)
        # A sensor input reaches the paired robot's output: the IKNS trial's joint states (stamped
        # now) through the calibrated ikns_node (closure mapping) move the extra finger.
        trial = ikns_trial_joint_states()
        closures: list[float] = []
        node.create_subscription(SrlCommand, '/srl/command/ikns',
                                 lambda m: m.valid and closures.append(m.values[0]), qos.COMMAND)
        joints = node.create_publisher(JointState, '/human/joint_states', qos.SENSOR_PUBLICATION)
        assert ros_node.spin_until(lambda: bool(fingers), timeout=30)
        initial = fingers[-1].position[0]
        sent = [0]

        def send_joints() -> None:
            msg = trial[sent[0] % len(trial)]
            sent[0] += 1
            set_stamp(msg.header.stamp, node.get_clock().now().nanoseconds)
            joints.publish(msg)

        timer = node.create_timer(0.02, send_joints)
        assert ros_node.spin_until(lambda: len(closures) > 25 and np.ptp(closures) > 0.05, timeout=30)
        assert ros_node.spin_until(lambda: abs(fingers[-1].position[0] - initial) > 0.05, timeout=30)
        node.destroy_timer(timer)
    finally:
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=60)
    assert process.returncode == 0, stderr
    assert 'composed 10 nodes in one process' in stderr and 'every composed node destroyed' in stderr
