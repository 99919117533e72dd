"""Seeing the scene: the robots_tf graph (robot_state_publisher per robot, for apt machines) names
the right topics and hands robot_state_publisher exactly the URDF each robot publishes; the
gaze/breath marker relay, live and offline."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from sim_robots.extra_finger_main import ExtraFingerNode
from sim_robots.panda_main import PandaNode
from sim_robots.planar_xra_main import PlanarXraNode
from srl_bringup.graph.runner import GraphError, load_graph, node_ros_args, unknown_package
from srl_bringup.live.gaze_breath_markers import GazeBreathMarkersNode
from srl_common import qos
from srl_common.bags import SessionBag
from srl_common.node_graph import NodeGraph
from srl_common.offline import run_offline
from srl_interfaces.msg import BreathingState, GazeRay, GazeSelection, GazeTarget, GazeTargetArray

PACKAGE = Path(__file__).resolve().parents[1]
GRAPH = PACKAGE / 'graphs' / 'robots_tf.yaml'
BAGS = Path(__file__).resolve().parents[3] / 'bags'
ROBOTS = {'extra_finger': ExtraFingerNode, 'planar_xra': PlanarXraNode, 'panda': PandaNode}
TRANSIENT_LOCAL = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.fixture
def node_graph(ros_context):
    graph = NodeGraph(ros_context)
    yield graph
    graph.close()


def test_the_robots_tf_graph_has_a_state_publisher_on_each_robots_joint_states():
    graph = load_graph(GRAPH)
    publishers = {n.description_of: n for n in graph.nodes if n.executable == 'robot_state_publisher'}
    assert sorted(publishers) == sorted(ROBOTS)
    for robot, node in publishers.items():
        assert node.package == 'robot_state_publisher' and node.name == f'{robot}_state_publisher'
        assert node.remappings['joint_states'] == f'/{robot}/joint_states'
        # Its own copy of the description stays off the robot's topic (one publisher there).
        assert node.remappings['robot_description'] != f'/{robot}/robot_description'
    assert any(n.executable == 'gaze_breath_markers' for n in graph.nodes)


def test_robot_state_publisher_gets_exactly_the_urdf_each_robot_node_publishes(node_graph):
    """Every robot node and a stand-in for each robot_state_publisher are built in-process from
    the graph's own --ros-args: rcl parses the stand-in's robot_description back to the very
    text the robot publishes, and the robot publishes its joint states where the stand-in
    listens."""
    graph = load_graph(GRAPH)
    by_label = {n.label: n for n in graph.nodes}
    received: dict[str, list] = {}
    for robot, factory in ROBOTS.items():
        args = node_ros_args(by_label[robot], GRAPH.parent, graph=graph)
        node = factory(context=node_graph.context, cli_args=args)
        node_graph.executor.add_node(node)
        node_graph.nodes.append(node)
        received[robot] = []
        node_graph.probe.create_subscription(String, f'/{robot}/robot_description', received[robot].append,
                                             TRANSIENT_LOCAL)
    assert node_graph.spin_until(lambda: all(received.values()), timeout=30)
    for robot in ROBOTS:
        publisher = by_label[f'{robot}_state_publisher']
        args = node_ros_args(publisher, GRAPH.parent, graph=graph)
        stand_in = rclpy.create_node('stand_in', context=node_graph.context, cli_args=args)
        try:
            assert stand_in.get_name() == f'{robot}_state_publisher'
            value = stand_in.declare_parameter('robot_description', '').value
            assert value == received[robot][0].data
            # The stand-in's joint_states resolves to the robot's, where the robot publishes.
            topic = stand_in.resolve_topic_name('joint_states')
            assert topic == f'/{robot}/joint_states'
            types = dict(node_graph.probe.get_topic_names_and_types())
            assert types[topic] == ['sensor_msgs/msg/JointState']
        finally:
            stand_in.destroy_node()


def test_on_the_wheels_the_graph_says_robot_state_publisher_comes_from_apt():
    graph = load_graph(GRAPH)
    node = next(n for n in graph.nodes if n.package == 'robot_state_publisher')
    assert 'sudo apt install ros-jazzy-robot-state-publisher' in str(unknown_package(graph, node))


def test_description_of_must_name_a_robot_of_the_graph(tmp_path):
    path = tmp_path / 'g.yaml'
    path.write_text('nodes: [{package: sim_robots, executable: command_mux},\n'
                    '        {package: robot_state_publisher, executable: robot_state_publisher,'
                    ' description_of: command_mux}]')
    with pytest.raises(GraphError, match="description_of 'command_mux' is not a robot of this graph"):
        load_graph(path)


def test_the_relay_draws_the_gaze_ray_targets_selection_and_breathing_state(node_graph):
    relay = node_graph.add(GazeBreathMarkersNode, marker_rate=50.0)
    probe = node_graph.probe
    markers = []
    probe.create_subscription(MarkerArray, '/gaze_breath_markers/markers', markers.append,
                              qos.SENSOR_SUBSCRIPTION)
    targets = GazeTargetArray(targets=[GazeTarget(id='cup', radius=0.05), GazeTarget(id='box', radius=0.05)])
    targets.header.frame_id = 'chest'
    targets.targets[0].position.x, targets.targets[1].position.y = 0.3, 0.2
    probe.create_publisher(GazeTargetArray, '/gaze/targets', qos.LATCHED).publish(targets)
    selection = GazeSelection(selected=True, target_id='box', candidate_id='box')
    probe.create_publisher(GazeSelection, '/gaze/selection', qos.LATCHED).publish(selection)
    ray_publisher = probe.create_publisher(GazeRay, '/gaze/ray', qos.SENSOR_PUBLICATION)
    breath_publisher = probe.create_publisher(BreathingState, '/breath/state', qos.COMMAND)
    ray = GazeRay(confidence=1.0)
    ray.header.frame_id = 'chest'
    ray.origin.z, ray.direction.x = 0.5, 1.0
    breath = BreathingState(filtered_signal=1.0, upper_threshold=1.0, lower_threshold=-1.0, calibrated=True,
                            state=BreathingState.STATE_FORWARD)

    def drawn():
        return {(m.ns, m.id): m for m in markers[-1].markers} if markers else {}

    def complete():
        ray_publisher.publish(ray)
        breath_publisher.publish(breath)
        return {('gaze/ray', 0), ('gaze/targets', 1), ('breath/state', 3)} <= set(drawn())

    assert node_graph.spin_until(complete, timeout=30)
    shown = drawn()
    assert [(p.x, p.y, p.z) for p in shown['gaze/ray', 0].points] == [(0.0, 0.0, 0.5), (1.0, 0.0, 0.5)]
    cup, box = shown['gaze/targets', 0], shown['gaze/targets', 1]
    assert (cup.pose.position.x, box.pose.position.y) == (0.3, 0.2) and cup.scale.x == pytest.approx(0.1)
    assert box.color.g > box.color.b and cup.color.b > cup.color.g   # box selected: green
    assert shown['breath/state', 3].text == 'FORWARD'
    # A ray that cannot be drawn is reported once and the last good one stays.
    ray.direction.x = float('nan')
    count = len(markers)
    ray_publisher.publish(ray)
    assert node_graph.spin_until(lambda: 'ray.non_finite' in relay.diagnostics.tracker.problems
                                 and len(markers) > count + 2)
    assert [(p.x, p.y, p.z) for p in drawn()['gaze/ray', 0].points] == [(0.0, 0.0, 0.5), (1.0, 0.0, 0.5)]


def test_the_offline_relay_draws_the_bundled_gaze_breath_session(tmp_path):
    result = run_offline(BAGS / 'gaze_breath_session', tmp_path / 'out',
                         ['gaze_breath', 'gaze_breath_markers'], {}, copy_inputs=False)
    # 10 Hz over the session.
    count = result.output_counts['/gaze_breath_markers/markers']
    assert count == pytest.approx(result.duration_s * 10, abs=2)
    with SessionBag(BAGS / 'gaze_breath_session', topics=['/gaze/targets']) as bag:
        (_, _, targets), = list(bag.messages())
    with SessionBag(tmp_path / 'out', topics=['/gaze_breath_markers/markers']) as bag:
        arrays = [m for _, _, m in bag.messages()]
    last = {(m.ns, m.id): m for m in arrays[-1].markers}
    for k, target in enumerate(targets.targets):
        sphere = last['gaze/targets', k].pose.position
        assert (sphere.x, sphere.y, sphere.z) == (target.position.x, target.position.y, target.position.z)
    # The decoder's breathing state reaches the gauge: every state name appears over the session.
    names = {m.text for a in arrays for m in a.markers if m.ns == 'breath/state' and m.id == 3}
    assert {'CALIBRATING', 'REST', 'FORWARD'} <= names
    assert np.isfinite([m.pose.position.z for a in arrays for m in a.markers]).all()
