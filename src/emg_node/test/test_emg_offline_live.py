"""offline == live, in one process: the same emg/raw blocks through the real EmgNode (on an
EventsExecutor, its sim-time clock driven by the test) and through the offline core
(``srl_common.offline.run_cores``) give identical messages, field by field, on a synthetic
session and on a stream with every kind of refused block."""

import sys
from pathlib import Path

import numpy as np
import pytest
from rclpy.clock_type import ClockType
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from rclpy.time import Time

from emg_node.core.calibration_io import save_emg_calibration
from emg_node.core.synergies import CalibrationSettings, calibrate
from emg_node.core.synthetic import SyntheticEmg, synthetic_synergies
from emg_node.emg_node import EmgNode
from emg_node.offline import COMMAND_TOPIC, ENVELOPE_TOPIC, RAW_TOPIC, EmgCore
from srl_common import qos
from srl_common.bag_types import srl_typestore
from srl_common.bags import MessageFactory
from srl_common.offline import run_cores
from srl_interfaces.msg import SampleBlock, SrlCommand

sys.path.insert(0, str(Path(__file__).resolve().parent))
from emg_fixtures import FS, LAYOUT, PREPROCESSING, envelope_frames

BLOCK = 128  # 62.5 ms
BASE_NS = 3_000_000_000
#: Ticks every 125.5 ms never meet a block time (62.5 ms apart) within these few seconds, so
#: the order of a tick and a message at one instant never has to be decided.
INPUT_TIMEOUT = 0.251
TYPES = {COMMAND_TOPIC: SrlCommand, ENVELOPE_TOPIC: SampleBlock}
#: 2038-01-01 as a sample index of the stream (a source clock glitch).
Y2038_SAMPLE = round((2_145_916_800 * 10**9 - BASE_NS) * FS / 1e9)


@pytest.fixture(scope='module')
def world(tmp_path_factory):
    synergies = synthetic_synergies(LAYOUT, 2, seed=4)
    frames, phases, indices = envelope_frames(synergies)
    calibration = calibrate(frames, phases, indices, LAYOUT, PREPROCESSING, CalibrationSettings(nmf_layers=5))
    path = save_emg_calibration(tmp_path_factory.mktemp('emg') / 'calibration.npz', calibration)
    return SyntheticEmg(LAYOUT, synergies, seed=4, flat_channels=(7,)), str(path)


class Blocks:
    """rosbags SampleBlocks stamped with their first sample, logged when complete."""

    def __init__(self) -> None:
        self.store = srl_typestore()
        self.make = MessageFactory(self.store)
        self.messages: list[tuple[str, int, object]] = []

    def add(self, samples, sequence, first_sample, log_offset_ns=0, rate=FS, channels=None,
            stamp_sample=None):
        """Block of samples ``first_sample``...; ``stamp_sample`` stamps it elsewhere (a clock jump)."""
        stamp = BASE_NS + round((first_sample if stamp_sample is None else stamp_sample) * 1e9 / FS)
        msg = self.store.types['srl_interfaces/msg/SampleBlock'](
            header=self.make.header(stamp, 'emg_grids'), sample_rate=rate,
            channel_count=samples.shape[1] if channels is None else channels, sample_count=samples.shape[0],
            sequence=sequence, channel_names=[], data=np.ascontiguousarray(samples).reshape(-1))
        end = BASE_NS + round((first_sample + BLOCK) * 1e9 / FS)
        self.messages.append((RAW_TOPIC, end + log_offset_ns, msg))


def holds(seconds_per_hold=1.0):
    """dof1 positive, dof2 negative, then rest (activations S x 4)."""
    n = round(seconds_per_hold * FS)
    activations = np.zeros((3 * n, 4))
    activations[:n, 0] = 1.0
    activations[n:2 * n, 3] = 0.8
    return activations


def to_rclpy(store, msg, msg_type):
    """A rosbags message as the rclpy message of the same CDR bytes."""
    return deserialize_message(bytes(store.serialize_cdr(msg, type(msg).__msgtype__)), msg_type)


class LiveEmg:
    """The real EmgNode on the test's EventsExecutor, its clock set by the test (use_sim_time).

    Replays ``run_cores``' schedule: before each message, every tick of the node's timer due
    before it (the clock set to the tick's time; the timer fires); then the clock at the
    message's log time, the block published in-process, and every output awaited.
    """

    def __init__(self, ros_node, parameters: dict, start_ns: int) -> None:
        overrides = [Parameter('use_sim_time', value=True), Parameter('autostart', value=False)]
        overrides += [Parameter(name, value=value) for name, value in parameters.items()]
        self.ros = ros_node
        self.node = EmgNode(context=ros_node.context, parameter_overrides=overrides)
        self.ticks: list[int] = []
        tick = self.node._on_tick

        def counted() -> None:  # the timer binds self._on_tick at configure
            tick()
            self.ticks.append(self.node.get_clock().now().nanoseconds)

        self.node._on_tick = counted
        self.set_clock(start_ns)  # the timer counts its periods from here, as run_cores from the first input
        ros_node.executor.add_node(self.node)
        assert self.node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert self.node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        peer = ros_node.node
        self.publisher = peer.create_publisher(SampleBlock, 'emg/raw', qos.SENSOR_PUBLICATION)
        self.received = {COMMAND_TOPIC: [], ENVELOPE_TOPIC: []}
        peer.create_subscription(SrlCommand, 'srl/command', self.received[COMMAND_TOPIC].append, qos.COMMAND)
        peer.create_subscription(SampleBlock, 'emg/envelope', self.received[ENVELOPE_TOPIC].append,
                                 qos.SENSOR_SUBSCRIPTION)
        assert ros_node.spin_until(lambda: self.publisher.get_subscription_count() > 0
                                   and peer.count_publishers('srl/command') > 0
                                   and peer.count_publishers('emg/envelope') > 0)

    def set_clock(self, time_ns: int) -> None:
        self.node.get_clock().set_ros_time_override(Time(nanoseconds=time_ns, clock_type=ClockType.ROS_TIME))

    def settle(self) -> None:
        """Every output published so far received, and the executor's queue drained (the
        timers manager re-arms after each dispatch: a pending re-arm would fire a second time)."""
        node, got = self.node, self.received
        assert self.ros.spin_until(lambda: len(got[COMMAND_TOPIC]) == node.commands_published
                                   and len(got[ENVELOPE_TOPIC]) == node.envelopes_published)
        for _ in range(3):
            self.ros.executor.spin_once(timeout_sec=0.002)

    def tick(self, time_ns: int) -> None:
        self.set_clock(time_ns)
        assert self.ros.spin_until(lambda: self.ticks and self.ticks[-1] == time_ns), time_ns
        self.settle()

    def run(self, messages, store, period_ns: int) -> dict[str, list]:
        first, last = messages[0][1], messages[-1][1]
        due = first + period_ns  # run_cores' tick at the first input's time finds nothing stale
        for _, time_ns, msg in messages:
            while due < time_ns:
                self.tick(due)
                due += period_ns
            self.set_clock(time_ns)
            self.settle()
            before = self.node.runner.blocks_received
            self.publisher.publish(to_rclpy(store, msg, SampleBlock))
            assert self.ros.spin_until(lambda b=before: self.node.runner.blocks_received > b), 'block lost'
            self.settle()
        while due <= last:
            self.tick(due)
            due += period_ns
        grid = list(range(first + period_ns, last + 1, period_ns))
        assert self.ticks == grid, 'the timer fired off its schedule'
        return self.received

    def close(self) -> None:
        self.ros.executor.remove_node(self.node)
        self.node.destroy_node()


def offline_outputs(blocks: Blocks, parameters: dict) -> tuple[dict[str, list], EmgCore]:
    core = EmgCore(blocks.store, **parameters)
    result = run_cores(blocks.messages, [core], blocks.store, copy_inputs=False)
    outputs = {COMMAND_TOPIC: [], ENVELOPE_TOPIC: []}
    for topic, _, _, msg in result.messages:
        outputs[topic].append(to_rclpy(blocks.store, msg, TYPES[topic]))
    return outputs, core


def describe(msg) -> str:
    stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    if isinstance(msg, SrlCommand):
        return f'command {stamp} valid={msg.valid} values={list(msg.values)}'
    return f'envelope {stamp} sequence={msg.sequence} {msg.sample_count}x{msg.channel_count}'


def assert_identical(live: dict[str, list], offline: dict[str, list]) -> None:
    for topic in (COMMAND_TOPIC, ENVELOPE_TOPIC):
        a, b = live[topic], offline[topic]
        assert len(a) == len(b), f'{topic}: live {len(a)} messages, offline {len(b)}'
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            assert x == y, f'{topic}[{k}]: live {describe(x)} != offline {describe(y)}'


def compare(ros_node, blocks: Blocks, calibration_file: str) -> tuple[dict[str, list], EmgCore]:
    parameters = {'calibration_file': calibration_file, 'input_timeout': INPUT_TIMEOUT}
    offline, core = offline_outputs(blocks, parameters)
    times = [t for _, t, _ in blocks.messages]
    ticks = set(range(times[0] + core.period_ns, times[-1] + 1, core.period_ns))
    assert not ticks & set(times), 'a tick at a message time: choose another INPUT_TIMEOUT'
    live = LiveEmg(ros_node, parameters, times[0])
    try:
        assert_identical(live.run(blocks.messages, blocks.store, core.period_ns), offline)
    finally:
        live.close()
    return offline, core


def test_a_session_decodes_identically_live_and_offline(ros_node, world):
    generator, calibration_file = world
    raw = generator.generate(holds())
    blocks = Blocks()
    for sequence, start in enumerate(range(0, raw.shape[0] - BLOCK + 1, BLOCK)):
        if sequence != 30:  # one block lost on the way: a sequence gap, no restart
            blocks.add(raw[start:start + BLOCK], sequence, start, log_offset_ns=1_500_000)
    offline, core = compare(ros_node, blocks, calibration_file)
    commands = offline[COMMAND_TOPIC]
    assert len(commands) == len(blocks.messages) - 1  # the first block completes no frame
    assert all(c.valid for c in commands) and core.runner.dropped_blocks == 1
    values = np.array([c.values for c in commands])
    assert values[8:14, 0].min() > 0.5 and values[24:30, 1].max() < -0.3  # the holds move both DoFs
    assert len(offline[ENVELOPE_TOPIC]) == len(commands) and offline[ENVELOPE_TOPIC][0].channel_count == 192


def test_every_refusal_gives_identical_outputs_live_and_offline(ros_node, world):
    generator, calibration_file = world
    raw = generator.generate(holds(0.7))
    good = raw[:BLOCK]
    nan = good.copy()
    nan[5, 11] = np.nan
    blocks = Blocks()
    block = iter(range(0, raw.shape[0] - BLOCK + 1, BLOCK))
    sequence = 0

    def next_good(**kwargs):
        nonlocal sequence
        start = next(block)
        blocks.add(raw[start:start + BLOCK], sequence, start, **kwargs)
        sequence += 1
        return start

    for _ in range(6):
        next_good()
    start = next_good()
    blocks.add(nan, sequence, start + BLOCK, log_offset_ns=10_000_000)                  # non_finite
    blocks.add(good[:, :128], sequence, start + BLOCK, 20_000_000, channels=128)        # channel_count
    blocks.add(good, sequence, start + BLOCK, 30_000_000, rate=1000.0)                  # sample_rate
    blocks.add(good[:0], sequence, start + BLOCK, 40_000_000)                           # empty
    blocks.add(good, sequence, start + BLOCK, 50_000_000, channels=100)                 # shape
    blocks.add(np.full_like(good, 1e300), sequence, start + BLOCK, 51_000_000)         # implausible
    for k in range(5):                                                                  # time_future
        blocks.add(good, sequence, start + BLOCK, 52_000_000 + k, stamp_sample=Y2038_SAMPLE + k)
    for _ in range(3):
        next_good(log_offset_ns=55_000_000)
    sequence -= 2                                                                       # sequence back
    for _ in range(5):
        next_good(log_offset_ns=55_000_000)
    start = next(block)                                                                 # time back 0.5 s
    blocks.add(raw[start:start + BLOCK], sequence, start, 55_000_000, stamp_sample=start - round(0.5 * FS))
    sequence += 1
    for _ in range(7):                                                                  # 0.5 s: stale
        start = next(block)
        blocks.add(nan, sequence, start, log_offset_ns=56_000_000)
        sequence += 1
    for _ in range(6):
        next_good(log_offset_ns=57_000_000)
    blocks.messages.sort(key=lambda m: m[1])
    offline, core = compare(ros_node, blocks, calibration_file)
    assert core.rejected == {'non_finite': 8, 'channel_count': 1, 'sample_rate': 1, 'empty': 1, 'shape': 1,
                             'implausible': 1, 'time_future': 5}
    assert core.runner.dropped_blocks == 7  # the sequence numbers of the refused blocks
    invalid = [stamp_ns(c) for c in offline[COMMAND_TOPIC] if not c.valid]
    refused = [stamp_ns(m) for _, _, m in blocks.messages
               if (m.channel_count, m.sample_rate, m.data.size) != (192, FS, BLOCK * 192)
               or not np.isfinite(m.data).all() or np.abs(m.data).max() > 10.0]
    # Stamped in 2038: the invalid command carries the node's clock (the log time), not 2038.
    future = [t for _, t, m in blocks.messages if stamp_ns(m) > t + 10**9]
    assert len(future) == 5 and set(future) <= set(invalid) and max(invalid) < future[0] + 10**9
    stale = sorted(set(invalid) - set(refused) - set(future))
    assert len(refused) == 13 and len(invalid) == 13 + 5 + 1 and len(stale) == 1  # and one stale tick
    assert (stale[0] - blocks.messages[0][1]) % core.period_ns == 0  # stamped with the tick's time
    assert sum(c.valid for c in offline[COMMAND_TOPIC]) > 10


def stamp_ns(msg):
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
