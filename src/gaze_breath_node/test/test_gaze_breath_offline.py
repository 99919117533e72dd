"""Offline decoding of a recorded session (MCAP bag via rosbags) equals the live stream."""

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader

from gaze_breath_node.core.belt_stream import BeltStream, decode_recording
from gaze_breath_node.core.respiration import (
    STATE_BACKWARD,
    STATE_FORWARD,
    BaselineError,
    BaselineStats,
    RespirationConfig,
)
from srl_common.bag_types import open_bag_writer, srl_typestore
from srl_common.conversions import InvalidMessage, fill_sample_block, set_stamp
from srl_interfaces.msg import CalibrationPhase, SampleBlock

FS = 512.0
CHUNK = 128
T0_NS = 5_000_000_000


def session():
    """Live-order messages: 10 s baseline (END sent before the last blocks), then holds."""
    t = np.arange(int(30 * FS)) / FS
    belt = 5.0 + np.sin(2 * np.pi * 0.25 * t)
    belt[(t > 15) & (t < 17)] = 8.0
    belt[(t > 21) & (t < 23)] = 2.0
    messages = []
    begin = CalibrationPhase(hmi='gaze_breath', phase='baseline', event=CalibrationPhase.EVENT_BEGIN)
    set_stamp(begin.header.stamp, T0_NS)
    end = CalibrationPhase(hmi='gaze_breath', phase='baseline', event=CalibrationPhase.EVENT_END)
    set_stamp(end.header.stamp, T0_NS + 10_000_000_000)
    other = CalibrationPhase(hmi='emg', phase='rest', event=CalibrationPhase.EVENT_BEGIN)
    messages.append(('phase', begin))
    messages.append(('phase', other))
    for sequence, start in enumerate(range(0, belt.size, CHUNK)):
        if start == int(9 * FS):  # the END marker overtakes the last second of baseline data
            messages.append(('phase', end))
        msg = SampleBlock()
        set_stamp(msg.header.stamp, T0_NS + int(start * 1e9 / FS))
        fill_sample_block(msg, belt[start:start + CHUNK, None], FS, sequence)
        messages.append(('belt', msg))
    return messages


def live(messages):
    stream = BeltStream(RespirationConfig())
    states, baselines = [], []
    for kind, msg in messages:
        if kind == 'phase':
            stream.add_marker(msg)
            continue
        stream.note_sequence(msg.sequence)
        result = stream.process(msg)
        states.append(result.output.states)
        baselines += result.baselines
    return np.concatenate(states), baselines


def test_bag_replay_reproduces_the_live_run(tmp_path):
    messages = session()
    live_states, live_baselines = live(messages)
    typestore = srl_typestore()
    bag = tmp_path / 'session'
    types = {'belt': 'srl_interfaces/msg/SampleBlock', 'phase': 'srl_interfaces/msg/CalibrationPhase'}
    with open_bag_writer(bag) as writer:
        connections = {kind: writer.add_connection(f'/{kind}', msgtype, typestore=typestore)
                       for kind, msgtype in types.items()}
        for index, (kind, msg) in enumerate(messages):
            data = typestore.serialize_cdr(typestore.deserialize_cdr(serialize_message(msg), types[kind]),
                                           types[kind])
            writer.write(connections[kind], T0_NS + index, data)
    blocks, markers = [], []
    with Reader(bag) as reader:
        for connection, _, data in reader.messages():
            decoded = typestore.deserialize_cdr(data, connection.msgtype)
            (blocks if connection.topic == '/belt' else markers).append(decoded)
    offline = decode_recording(blocks, markers)
    np.testing.assert_array_equal(offline.states, live_states)
    assert len(offline.baselines) == len(live_baselines) == 1
    baseline = offline.baselines[0]
    assert isinstance(baseline, BaselineStats)
    assert baseline.duration_s == pytest.approx(10.0 - 0.2, abs=2 / FS)  # all 10 s minus settling
    assert baseline == live_baselines[0]
    t = (offline.times_ns - T0_NS) * 1e-9
    assert np.all(offline.states[(t > 15.5) & (t < 16.9)] == STATE_FORWARD)
    assert np.all(offline.states[(t > 21.5) & (t < 22.9)] == STATE_BACKWARD)
    assert offline.refused == {}


def test_stream_refuses_bad_blocks_and_reports_short_baselines():
    messages = session()
    stream = BeltStream(RespirationConfig(baseline_min_duration_s=20.0))
    first = messages[2][1]
    stream.add_marker(messages[0][1])
    stream.process(first)
    with pytest.raises(InvalidMessage) as error:
        stream.process(first)  # same stamp again: time went backwards
    assert error.value.cause == 'time_backwards'
    assert stream.note_sequence(0) == 0
    assert stream.note_sequence(5) == 4 and stream.lost_blocks == 4
    results = decode_recording([m for k, m in messages if k == 'belt'] + [first],
                               [m for k, m in messages if k == 'phase'],
                               RespirationConfig(baseline_min_duration_s=20.0))
    assert results.refused == {'time_backwards': 1}
    assert len(results.baselines) == 1 and isinstance(results.baselines[0], BaselineError)
