"""What the robot nodes publish for viewers, in-process: ``~/robot_description`` (latched, so a
viewer started later gets it) and ``~/markers`` at ``marker_rate``."""

from __future__ import annotations

import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from sim_robots.extra_finger_main import ExtraFingerNode
from sim_robots.offline import robot_description
from sim_robots.panda_main import PandaNode
from sim_robots.planar_xra_main import PlanarXraNode
from srl_common import qos
from srl_common.conversions import stamp_to_nanoseconds

#: What RViz's RobotModel and robot_state_publisher's subscribers use for robot_description.
TRANSIENT_LOCAL = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
NODES = {'extra_finger': ExtraFingerNode, 'planar_xra': PlanarXraNode, 'panda': PandaNode}


def watch(graph, topic, msg_type, profile=qos.SENSOR_SUBSCRIPTION):
    received = []
    graph.probe.create_subscription(msg_type, topic, received.append, profile)
    return received


@pytest.mark.parametrize('robot', sorted(NODES))
def test_a_late_subscriber_gets_the_robot_description_the_robot_was_built_with(graph, robot):
    parameters = {'finger_length': 0.07} if robot == 'extra_finger' else {}
    graph.add(NODES[robot], **parameters)
    poses = watch(graph, f'/{robot}/end_effector', PoseStamped)
    assert graph.spin_until(lambda: len(poses) > 3)   # active and ticking: the description went out
    descriptions = watch(graph, f'/{robot}/robot_description', String, TRANSIENT_LOCAL)
    assert graph.spin_until(lambda: descriptions)
    assert descriptions[0].data == robot_description(robot, **parameters)
    assert descriptions[0].data.count('<robot ') == 1


def test_the_xra_markers_show_its_targets_and_its_end_effector_where_the_pose_says(graph):
    graph.add(PlanarXraNode, marker_rate=50.0, target_ids=['cup'], target_positions=[0.3, 0.05, 0.0],
              target_radii=[0.04])
    poses = watch(graph, '/planar_xra/end_effector', PoseStamped)
    markers = watch(graph, '/planar_xra/markers', MarkerArray)
    assert graph.spin_until(lambda: len(markers) > 2)
    last = markers[-1]
    drawn = {(m.ns, m.id): m for m in last.markers}
    cup = drawn['targets', 0]
    assert (cup.pose.position.x, cup.pose.position.y, cup.pose.position.z) == (0.3, 0.05, 0.0)
    assert cup.scale.x == pytest.approx(0.08) and cup.header.frame_id == 'chest'
    assert drawn['targets/labels', 0].text == 'cup'
    # The end-effector sphere is at the pose published with the same stamp.
    stamp = stamp_to_nanoseconds(last.markers[0].header.stamp)
    assert graph.spin_until(lambda: any(stamp_to_nanoseconds(p.header.stamp) == stamp for p in poses))
    pose = next(p for p in poses if stamp_to_nanoseconds(p.header.stamp) == stamp)
    tip = drawn['planar_xra', 2].pose.position
    assert (tip.x, tip.y, tip.z) == (pose.pose.position.x, pose.pose.position.y, pose.pose.position.z)


def test_marker_rate_zero_publishes_no_markers(graph):
    graph.add(ExtraFingerNode, marker_rate=0.0)
    poses = watch(graph, '/extra_finger/end_effector', PoseStamped)
    markers = watch(graph, '/extra_finger/markers', MarkerArray)
    assert graph.spin_until(lambda: len(poses) > 20)
    assert markers == []


def test_markers_are_built_only_while_a_viewer_subscribes(graph):
    node = graph.add(ExtraFingerNode, marker_rate=50.0)
    poses = watch(graph, '/extra_finger/end_effector', PoseStamped)
    assert graph.spin_until(lambda: len(poses) > 20)  # 0.2 s of ticks: 10 marker ticks due
    built = []
    markers_of = node.runner.markers

    def counted():
        built.append(1)
        return markers_of()

    node.runner.markers = counted
    assert graph.spin_until(lambda: len(poses) > 40)
    assert built == []  # nobody listens on ~/markers
    markers = watch(graph, '/extra_finger/markers', MarkerArray)
    assert graph.spin_until(lambda: len(markers) > 2)
    assert len(built) >= len(markers) and markers[-1].markers
