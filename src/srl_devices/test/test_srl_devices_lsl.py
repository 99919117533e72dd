"""LSL inlet: a local outlet with known samples -> inlet node -> ROS messages with the same
samples and monotonic stamps; channel-count mismatch refused clearly; outlet restart
recovered; dropouts counted. Discovery stays on this machine (config/lsl_api.cfg)."""

import uuid

import numpy as np
import pytest
from srl_devices.lsl_config import default_config, ensure_lsl_config

ensure_lsl_config(str(default_config()))
import pylsl  # noqa: E402  (after LSLAPICFG)
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from srl_devices.chunking import Chunker  # noqa: E402
from srl_devices.lsl_inlet_node import LslInletNode  # noqa: E402

from srl_common.conversions import sample_block_to_array, stamp_to_nanoseconds  # noqa: E402
from srl_common.diagnostics import ERROR, OK  # noqa: E402
from srl_interfaces.msg import GazeRay, SampleBlock  # noqa: E402

RELIABLE_DEEP = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def outlet(name, channels, rate, kind='EMG', source_id=None):
    info = pylsl.StreamInfo(name, kind, channels, rate, 'float32', source_id or name)
    return pylsl.StreamOutlet(info)


def unique(prefix):
    return f'{prefix}_{uuid.uuid4().hex[:8]}'


def start_inlet(graph, topic, msg_type=SampleBlock, **params):
    # No stall within 30 s: a test on a loaded machine may take a while between connecting and
    # pushing, and a stall (then 'resumed') would split the block sequence the tests check.
    node = graph.add(LslInletNode, poll_rate=100.0, stream_timeout=30.0, **params)
    received = []
    # Reliable and deep: a pushed chunk arrives as a burst of messages the test must all see.
    graph.probe.create_subscription(msg_type, topic, received.append, RELIABLE_DEEP)
    assert graph.spin_until(lambda: hasattr(node, 'diagnostics'))  # configured by autostart
    return node, received


def push_until(graph, out, data, predicate, timeout=20.0):
    """Push ``data`` once the inlet is connected (an outlet keeps no history for late inlets)."""
    assert graph.spin_until(lambda: out.have_consumers(), timeout=timeout)
    out.push_chunk(data)
    return graph.spin_until(predicate, timeout=timeout)


def test_the_config_keeps_discovery_on_this_machine():
    text = default_config().read_text()
    assert 'ResolveScope = machine' in text and 'KnownPeers = {127.0.0.1}' in text


def test_known_samples_arrive_in_blocks_with_monotonic_stamps(graph):
    name = unique('emg')
    out = outlet(name, 4, 200.0)
    node, blocks = start_inlet(graph, 'emg/raw', stream_name=name, kind='emg', channel_count=4,
                               nominal_rate=200.0, chunk_size=10)
    data = np.arange(100 * 4, dtype=np.float32).reshape(100, 4)
    assert push_until(graph, out, data, lambda: sum(b.sample_count for b in blocks) >= 100)
    samples = np.concatenate([sample_block_to_array(b) for b in blocks])
    np.testing.assert_array_equal(samples, data.astype(np.float64))
    assert all(b.sample_count == 10 and b.channel_count == 4 and b.sample_rate == 200.0 for b in blocks)
    assert [b.sequence for b in blocks] == list(range(len(blocks)))
    stamps = np.array([stamp_to_nanoseconds(b.header.stamp) for b in blocks])
    assert np.all(np.diff(stamps) > 0)
    # Blocks of one pushed chunk are 10 samples apart at 200 Hz (LSL back-dates the chunk).
    np.testing.assert_allclose(np.diff(stamps), 0.05e9, rtol=0.05)
    now = graph.probe.get_clock().now().nanoseconds
    # ROS time, not the LSL clock (seconds since boot, decades away): no later than its arrival
    # (the pull's offset is read after ROS time), within the hour.
    assert stamps[-1] <= now and now - stamps[-1] < 3600e9
    assert node.diagnostics.status().level[0] == OK


def test_channel_count_mismatch_is_refused_clearly(graph):
    name = unique('belt')
    out = outlet(name, 3, 25.0, kind='Respiration')
    node, blocks = start_inlet(graph, 'breath/belt', stream_name=name, kind='belt', channel_count=1,
                               nominal_rate=25.0, chunk_size=5)
    assert graph.spin_until(lambda: node.diagnostics.status().level[0] == ERROR)
    message = node.diagnostics.status().message
    assert f"'{name}'" in message and 'has 3 channels but channel_count is 1' in message
    out.push_chunk(np.zeros((10, 3), dtype=np.float32))
    graph.spin_until(lambda: blocks, timeout=0.3)
    assert not blocks


def test_nominal_rate_mismatch_is_refused(graph):
    name = unique('emg')
    out = outlet(name, 2, 1000.0)  # noqa: F841  (kept alive while resolving)
    node, _ = start_inlet(graph, 'emg/raw', stream_name=name, kind='emg', channel_count=2,
                          nominal_rate=2048.0)
    assert graph.spin_until(lambda: 'nominal rate 1000.0 Hz but nominal_rate is 2048.0' in
                            node.diagnostics.status().message)


def test_outlet_restart_is_picked_up_again(graph):
    name = unique('gaze')
    out = outlet(name, 7, 100.0, kind='Gaze')
    node, rays = start_inlet(graph, 'gaze/ray', GazeRay, stream_name=name, kind='gaze', channel_count=7,
                             nominal_rate=100.0)
    sample = np.array([[0.0, 0.1, 0.2, 1.0, 0.0, 0.0, 0.9]], dtype=np.float32)
    assert push_until(graph, out, sample, lambda: rays)
    assert rays[0].origin.y == pytest.approx(0.1, abs=1e-6) and rays[0].direction.x == 1.0
    assert rays[0].confidence == pytest.approx(0.9, abs=1e-6)
    del out
    assert graph.spin_until(lambda: not node.source.status.connected, timeout=20.0)
    assert 'stream_lost' in node.diagnostics.tracker.problems
    out = outlet(name, 7, 100.0, kind='Gaze')
    count = len(rays)
    sample[0, 0] = 5.0
    assert push_until(graph, out, sample, lambda: len(rays) > count, timeout=20.0)
    assert rays[-1].origin.x == 5.0
    assert node.source.status.connections == 2
    stamps = [stamp_to_nanoseconds(r.header.stamp) for r in rays]
    assert stamps == sorted(stamps)


def test_dropout_is_counted_and_splits_the_block_sequence():
    chunker = Chunker(chunk_size=4, channel_count=1)
    stamps = np.array([0, 10, 20, 30, 40, 50, 100, 110, 120, 130], dtype=np.int64) * 1_000_000
    samples = np.arange(10.0).reshape(10, 1)
    blocks = chunker.add(samples, stamps, np.array([6]))
    assert [(len(b.samples), b.sequence) for b in blocks] == [(4, 0), (2, 1), (4, 3)]
    assert blocks[2].stamp_ns == 100_000_000


def test_dropout_and_rate_drift_are_reported(graph):
    name = unique('belt')
    out = outlet(name, 1, 100.0, kind='Respiration')
    node, blocks = start_inlet(graph, 'breath/belt', stream_name=name, kind='belt', channel_count=1,
                               nominal_rate=100.0, chunk_size=50, rate_tolerance=0.05)
    assert graph.spin_until(lambda: out.have_consumers())
    # 3 s of samples stamped 10% too fast (110 Hz), with 20 samples missing in the middle.
    start = pylsl.local_clock() - 3.0
    stamps = start + np.arange(330) / 110.0
    keep = np.r_[0:150, 170:330]
    out.push_chunk(np.arange(330, dtype=np.float32)[keep].reshape(-1, 1), stamps[keep].tolist())
    # 150 samples, the gap, 160 samples: 6 full blocks of 50 (10 samples wait for the next block).
    assert graph.spin_until(lambda: sum(b.sample_count for b in blocks) >= 300)
    status = node.source.status
    # A step of 21 / 110 s read at the nominal 100 Hz: round(19.1) - 1 = 18 samples lost.
    assert status.dropouts == 1 and status.samples_lost == 18
    assert status.drift == pytest.approx(0.1, abs=0.02)
    problems = node.diagnostics.tracker.problems
    assert 'dropout' in problems and 'rate_drift' in problems
    sequences = [b.sequence for b in blocks]
    assert len(set(np.diff(sequences))) == 2  # the block sequence skips one number at the dropout


def test_motion_capture_joint_states(graph):
    name = unique('mocap')
    out = outlet(name, 3, 120.0, kind='MoCap')
    names = ['shoulder_flexion', 'shoulder_abduction', 'elbow_flexion']
    _, states = start_inlet(graph, 'human/joint_states', JointState, stream_name=name, kind='mocap',
                            channel_count=3, nominal_rate=120.0, joint_names=names)
    data = np.array([[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]], dtype=np.float32)
    assert push_until(graph, out, data, lambda: len(states) >= 2)
    assert [list(s.name) for s in states] == [names, names]
    np.testing.assert_allclose([list(s.position) for s in states], data, rtol=1e-6)
    assert stamp_to_nanoseconds(states[1].header.stamp) > stamp_to_nanoseconds(states[0].header.stamp)
