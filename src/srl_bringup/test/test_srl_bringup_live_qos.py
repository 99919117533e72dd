"""QoS across record and play: the recorder stores what its publishers offer (as ``ros2 bag
record`` does), and ``play`` offers it again, so a latched topic stays latched under any name."""

import signal
import subprocess
import sys
from pathlib import Path

import pytest
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Int64

from srl_bringup.live.play import Player
from srl_bringup.live.record import Recorder
from srl_common import qos
from srl_common.bag_types import srl_typestore
from srl_common.bags import SessionBag, write_bag
from srl_interfaces.msg import GazeTargetArray

INT64 = 'std_msgs/msg/Int64'
STORE = srl_typestore()
BAGS = Path(__file__).resolve().parents[3] / 'bags'
BEST_EFFORT = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
LATE_LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)


def discovered(profile):
    return qos.bag_qos(qos.discovered_qos(profile))


def durability_in_graph(ros_node, topic):
    assert ros_node.spin_until(lambda: ros_node.node.get_publishers_info_by_topic(topic), 10)
    return [info.qos_profile.durability for info in ros_node.node.get_publishers_info_by_topic(topic)]


@pytest.mark.graph
def test_the_recorder_stores_the_qos_its_publishers_offer(ros_node, tmp_path):
    source = rclpy.create_node('qos_sources', context=ros_node.context)
    try:
        publishers = {
            '/gaze/targets': [source.create_publisher(Int64, '/gaze/targets', qos.LATCHED)],
            '/breath/belt': [source.create_publisher(Int64, '/breath/belt', qos.SENSOR_PUBLICATION)],
            '/two': [source.create_publisher(Int64, '/two', qos.COMMAND),
                     source.create_publisher(Int64, '/two', BEST_EFFORT)],
        }
        graph = ros_node.node
        assert ros_node.spin_until(lambda: all(
            len(graph.get_publishers_info_by_topic(t)) == len(p) for t, p in publishers.items()), 30)
        recorder = Recorder(graph, tmp_path / 'bag', [*publishers, '/later'], {'/later': INT64},
                            discovery_timeout=5.0, reliable=True)
        # A publisher that appears after the recorder subscribed: its QoS at its first message.
        publishers['/later'] = [source.create_publisher(Int64, '/later', qos.LATCHED)]
        assert ros_node.spin_until(lambda: all(
            graph.get_subscriptions_info_by_topic(t) and p[0].get_subscription_count() for t, p in
            publishers.items()), 30)
        ros_node.spin_for(0.3)
        for topic_publishers in publishers.values():
            for publisher in topic_publishers:
                publisher.publish(Int64(data=7))
        assert ros_node.spin_until(lambda: all(recorder.counts[t] >= 1 for t in publishers), 30)
        recorder.close()
    finally:
        source.destroy_node()
    with SessionBag(tmp_path / 'bag') as bag:
        offered = bag.offered_qos
    # A recording of the live publishers holds what the generators write for these topics.
    assert offered['/gaze/targets'] == qos.live_offered_qos('/gaze/targets') == [discovered(qos.LATCHED)]
    assert offered['/breath/belt'] == qos.live_offered_qos('/breath/belt')
    both = [discovered(qos.COMMAND), discovered(BEST_EFFORT)]
    assert sorted(offered['/two'], key=repr) == sorted(both, key=repr)
    assert offered['/later'] == [discovered(qos.LATCHED)]


def latched_and_stream_bag(path, offered_qos=None):
    int64 = STORE.types[INT64]
    messages = [('/gaze/targets', INT64, 1_000_000 * k, int64(data=k)) for k in range(3)]
    messages += [('/breath/belt', INT64, 1_000_000 * k + 1, int64(data=10 + k)) for k in range(3)]
    write_bag(path, messages, STORE, offered_qos=offered_qos)


@pytest.mark.graph
def test_play_keeps_a_latched_topic_latched_under_a_remap(ros_node, tmp_path):
    latched_and_stream_bag(tmp_path / 'bag')
    with SessionBag(tmp_path / 'bag') as bag:
        player = Player(ros_node.node, bag, remaps={'/gaze/targets': '/elsewhere/targets',
                                                   '/breath/belt': '/elsewhere/belt'})
        assert durability_in_graph(ros_node, '/elsewhere/targets') == [DurabilityPolicy.TRANSIENT_LOCAL]
        assert durability_in_graph(ros_node, '/elsewhere/belt') == [DurabilityPolicy.VOLATILE]
        player.play()  # nobody listening yet
    assert player.result.published == {'/gaze/targets': 3, '/breath/belt': 3}
    # A node that starts after the bag played still gets the last targets (depth 1: only those).
    late = []
    ros_node.node.create_subscription(Int64, '/elsewhere/targets', late.append, LATE_LATCHED)
    assert ros_node.spin_until(lambda: late, 30)
    ros_node.spin_for(0.2)
    assert [m.data for m in late] == [2]


@pytest.mark.graph
def test_play_offers_what_the_bag_recorded_not_a_list_of_topics(ros_node, tmp_path):
    # The same topics recorded from other publishers: /gaze/targets volatile and best effort.
    recorded = [discovered(BEST_EFFORT)]
    latched_and_stream_bag(tmp_path / 'bag', offered_qos=lambda topic: recorded)
    with SessionBag(tmp_path / 'bag') as bag:
        player = Player(ros_node.node, bag)
        assert player.qos['/gaze/targets'].reliability == ReliabilityPolicy.BEST_EFFORT
        assert durability_in_graph(ros_node, '/gaze/targets') == [DurabilityPolicy.VOLATILE]


@pytest.mark.graph
def test_the_play_command_plays_the_bundled_targets_latched_under_a_remap(ros_node):
    player = subprocess.Popen(
        [sys.executable, '-m', 'srl_bringup', 'play', str(BAGS / 'gaze_breath_session'), '--topics',
         '/gaze/targets', '--remap', '/gaze/targets:=/remapped/targets', '--loop', '--quiet'],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert durability_in_graph(ros_node, '/remapped/targets') == [DurabilityPolicy.TRANSIENT_LOCAL]
        late = []
        ros_node.node.create_subscription(GazeTargetArray, '/remapped/targets', late.append, LATE_LATCHED)
        assert ros_node.spin_until(lambda: late, 60)
    finally:
        player.send_signal(signal.SIGINT)
        _, err = player.communicate(timeout=60)
    assert player.returncode == 0, err
