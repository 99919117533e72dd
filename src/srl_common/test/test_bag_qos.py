"""QoS in bags (``srl_common.qos``): what a bag records as its publishers' offered profiles,
checked against what DDS discovery reports for a live publisher, and what ``play`` offers."""

import time

import pytest
import yaml
from mcap.reader import make_reader
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSCompatibility,
    QoSProfile,
    ReliabilityPolicy,
    qos_check_compatible,
)
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from std_msgs.msg import Int64 as RosInt64

from srl_common import qos
from srl_common.bag_types import srl_typestore
from srl_common.bags import SessionBag, write_bag
from srl_common.recording import RecordingWriter, read_intact_recording, recover_bag

STORE = srl_typestore()
INT64 = 'std_msgs/msg/Int64'
INFINITE = QosTime(9223372036, 854775807)
FOREVER = {'sec': 9223372036, 'nsec': 854775807}  # rmw's infinite duration, as YAML
TRANSIENT_LOCAL, BEST_EFFORT = QosDurability.TRANSIENT_LOCAL, QosReliability.BEST_EFFORT
PROFILES = ['SENSOR_PUBLICATION', 'SENSOR_SUBSCRIPTION', 'COMMAND', 'LATCHED', 'CALIBRATION_PHASE',
            'DIAGNOSTICS']


def offered(reliability=QosReliability.RELIABLE, durability=QosDurability.VOLATILE, depth=0,
            history=QosHistory.UNKNOWN, deadline=INFINITE):
    return Qos(history, depth, reliability, durability, deadline, INFINITE, QosLiveliness.AUTOMATIC,
               INFINITE, False)


def test_discovered_qos_is_what_discovery_reports_of_a_live_publisher(ros_context):
    # A live publisher per profile of the graph; a subscriber-side node reads them back from
    # the graph as ``ros2 bag record`` does: history and depth are not announced.
    import rclpy

    publisher_node = rclpy.create_node('qos_publisher', context=ros_context)
    reader = rclpy.create_node('qos_reader', context=ros_context)
    try:
        for name in PROFILES:
            publisher_node.create_publisher(RosInt64, f'/qos_test/{name.lower()}', getattr(qos, name))
        seen = {}
        deadline = time.monotonic() + 30.0   # a wait for discovery, not a bound on its speed
        while len(seen) < len(PROFILES) and time.monotonic() < deadline:
            for name in PROFILES:
                infos = reader.get_publishers_info_by_topic(f'/qos_test/{name.lower()}')
                if infos:
                    seen[name] = infos[0].qos_profile
            time.sleep(0.02)
        assert sorted(seen) == sorted(PROFILES)
        for name in PROFILES:
            assert qos.bag_qos(seen[name]) == qos.bag_qos(qos.discovered_qos(getattr(qos, name))), name
    finally:
        publisher_node.destroy_node()
        reader.destroy_node()


def test_the_graphs_topics_have_their_live_profiles():
    latched = qos.live_offered_qos('/gaze/targets')
    assert latched == [offered(durability=QosDurability.TRANSIENT_LOCAL)]
    assert qos.live_offered_qos('/breath/belt') == [offered()]
    assert qos.live_qos('/panda/joint_states') is qos.SENSOR_PUBLICATION    # ~/joint_states of a robot
    assert qos.live_qos('/extra_finger/contacts') is qos.COMMAND
    assert qos.live_qos('/srl/command/emg') is qos.COMMAND                  # one HMI's, remapped
    assert qos.live_qos('/srl/estop') is qos.ESTOP
    assert qos.live_qos('/ikns/task/trial') is qos.COMMAND
    assert qos.live_qos('/somebody/else') is None
    assert qos.live_offered_qos('/somebody/else') == []


def test_write_bag_stores_the_offered_qos_as_rosbag2_does(tmp_path):
    messages = [('/gaze/targets', INT64, 1, STORE.types[INT64](data=1)),
                ('/somebody/else', INT64, 2, STORE.types[INT64](data=2)),
                ('/custom', INT64, 3, STORE.types[INT64](data=3))]
    custom = [offered(reliability=QosReliability.BEST_EFFORT), offered(depth=7, history=QosHistory.KEEP_LAST)]
    live = qos.live_offered_qos
    write_bag(tmp_path / 'bag', messages, STORE,
              offered_qos=lambda topic: custom if topic == '/custom' else live(topic))
    write_bag(tmp_path / 'default', messages[:1], STORE)
    # metadata.yaml in rosbag2 format 9: a YAML list of profiles with named policies.
    metadata = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    topics = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles']
              for t in metadata['topics_with_message_count']}
    assert topics['/somebody/else'] == []
    assert topics['/gaze/targets'] == [{
        'history': 'unknown', 'depth': 0, 'reliability': 'reliable', 'durability': 'transient_local',
        'deadline': FOREVER, 'lifespan': FOREVER, 'liveliness': 'automatic',
        'liveliness_lease_duration': FOREVER, 'avoid_ros_namespace_conventions': False}]
    assert [p['reliability'] for p in topics['/custom']] == ['best_effort', 'reliable']
    # The MCAP channel carries them too (the mcap library's reader, not rosbags).
    with open(next((tmp_path / 'bag').glob('*.mcap')), 'rb') as stream:
        channels = {c.topic: c.metadata for c in make_reader(stream).get_summary().channels.values()}
    channel_qos = yaml.safe_load(channels['/gaze/targets']['offered_qos_profiles'])
    assert channel_qos[0]['durability'] == 'transient_local'
    with SessionBag(tmp_path / 'bag') as bag:
        assert bag.offered_qos == {'/gaze/targets': live('/gaze/targets'), '/somebody/else': [],
                                   '/custom': custom}
    with SessionBag(tmp_path / 'default') as bag:
        assert bag.offered_qos == {'/gaze/targets': live('/gaze/targets')}  # the live table by default


def test_a_recovered_recording_keeps_its_channels_qos(tmp_path):
    writer = RecordingWriter(tmp_path / 'bag', flush_interval_s=1e-9)
    profiles = [offered(durability=TRANSIENT_LOCAL), offered(reliability=BEST_EFFORT)]
    counter = writer.add_connection('/counter', INT64, STORE, offered_qos_profiles=profiles)
    for k in range(3):
        writer.write(counter, k, STORE.serialize_cdr(STORE.types[INT64](data=k), INT64))
    # A killed recorder: the file as it is on the disk now (no summary, no metadata.yaml).
    killed = tmp_path / 'killed'
    killed.mkdir()
    (killed / 'bag.mcap').write_bytes(next((tmp_path / 'bag').glob('*.mcap')).read_bytes())
    writer.close()
    assert read_intact_recording(killed / 'bag.mcap')[3] == {'/counter': profiles}
    recover_bag(killed, tmp_path / 'recovered')
    with SessionBag(tmp_path / 'recovered') as bag:
        assert bag.offered_qos == {'/counter': profiles}


def test_player_offers_the_recorded_profile():
    latched = qos.player_qos([offered(durability=QosDurability.TRANSIENT_LOCAL)])
    assert (latched.reliability, latched.durability, latched.history, latched.depth) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, HistoryPolicy.KEEP_LAST, 1)
    stream = qos.player_qos([offered(reliability=QosReliability.BEST_EFFORT)])
    assert (stream.reliability, stream.durability, stream.depth) == (
        ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE, qos.PLAYER_DEPTH)
    deep = qos.player_qos([offered(depth=5, history=QosHistory.KEEP_LAST, durability=TRANSIENT_LOCAL)])
    assert deep.depth == 5  # a known depth of a latched topic: its last 5 for a late joiner
    assert qos.player_qos([offered(deadline=QosTime(0, 50_000_000))]).deadline.nanoseconds == 50_000_000
    assert qos.player_qos([offered()]).deadline.nanoseconds == 0  # infinite: left unset


def test_player_of_publishers_that_differed_matches_every_subscriber_they_matched():
    mixed = qos.player_qos([offered(reliability=BEST_EFFORT), offered(durability=TRANSIENT_LOCAL)])
    assert (mixed.reliability, mixed.durability) == (ReliabilityPolicy.RELIABLE,
                                                     DurabilityPolicy.TRANSIENT_LOCAL)
    # A reliable, transient local subscriber matched the second; a best-effort one the first
    # (rcl's own check; a WARNING only says both left liveliness to the system default).
    latched_subscriber = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
    for requested in (latched_subscriber, QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)):
        assert qos_check_compatible(mixed, requested)[0] != QoSCompatibility.ERROR
    volatile = qos.player_qos([offered(reliability=QosReliability.BEST_EFFORT)])
    assert qos_check_compatible(volatile, latched_subscriber)[0] == QoSCompatibility.ERROR


@pytest.mark.parametrize(('topic', 'durability'), [('/gaze/targets', DurabilityPolicy.TRANSIENT_LOCAL),
                                                  ('/breath/belt', DurabilityPolicy.VOLATILE),
                                                  ('/somebody/else', DurabilityPolicy.VOLATILE)])
def test_player_of_a_bag_without_qos_uses_the_topics_live_profile(topic, durability):
    profile = qos.player_qos([], topic)
    assert (profile.reliability, profile.durability) == (ReliabilityPolicy.RELIABLE, durability)
