"""srl_devices: bridge round trip over a pty, frame decoding, LSL -> ROS latency.

* Bridge round trip: ``SerialLink`` writes a FINGER_COMMAND to the pty emulator, which
  answers with a FINGER_STATE; time until the host has decoded it (target 2 ms, a fifth of
  a 100 Hz control period; the issue sets none).
* ROS round trip through the bridge node: SrlCommand published -> the frame with its target
  reaches the emulated finger -> the state it answers is published as JointState (default
  poll_rate 200 Hz; target 10 ms, one 100 Hz control period).
* Decoding: ``FrameDecoder.feed`` of one 70-byte frame; the frame CRC (``binascii.crc_hqx``)
  against the table-driven pure-Python CRC-16 it replaced, on a 68-byte body.
* LSL -> ROS: an outlet pushes 2048 Hz x 192 channel EMG in 64-sample chunks at real rate;
  the ``lsl_inlet`` node (poll 500 Hz) publishes SampleBlocks; latency = ROS time at receipt
  minus the newest sample's time (target 10 ms, a third of one 31 ms block).
"""

from __future__ import annotations

import select
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
from srl_devices.device_models import FingerModel
from srl_devices.emulator import PtyDevice
from srl_devices.lsl_config import default_config, ensure_lsl_config
from srl_devices.messages import FingerCommand, ViproCommand
from srl_devices.protocol import FrameDecoder, crc16
from srl_devices.serial_link import LinkSettings, SerialLink
from stats import summary, time_calls


def bridge_round_trip(repeats: int = 500) -> np.ndarray:
    with tempfile.TemporaryDirectory() as tmp:
        device = PtyDevice(FingerModel(), Path(tmp) / 'finger').start()
        link = SerialLink(LinkSettings(str(device.link)))
        link.poll(time.monotonic())
        times = np.empty(repeats)
        try:
            for i in range(repeats + 10):
                start = time.perf_counter()
                link.send(FingerCommand(0, (i % 100) / 100.0), time.monotonic())
                while not link.poll(time.monotonic()):
                    select.select([link.port.fileno()], [], [], 0.01)
                if i >= 10:
                    times[i - 10] = time.perf_counter() - start
        finally:
            link.close()
            device.stop()
    return times


def bridge_node_round_trip(repeats: int = 200) -> np.ndarray:
    import rclpy
    from sensor_msgs.msg import JointState
    from srl_devices.robot_bridges import ExtraFingerBridge

    from srl_common import qos
    from srl_common.conversions import MODE_POSITION, fill_command, set_stamp
    from srl_common.node_graph import NodeGraph
    from srl_interfaces.msg import SrlCommand

    context = rclpy.Context()
    rclpy.init(context=context)
    graph = NodeGraph(context)
    times = np.empty(repeats)
    with tempfile.TemporaryDirectory() as tmp:
        device = PtyDevice(FingerModel(), Path(tmp) / 'finger').start()
        try:
            graph.add(ExtraFingerBridge, port=str(device.link))
            states: list[JointState] = []
            graph.probe.create_subscription(JointState, '/extra_finger_bridge/joint_states', states.append,
                                            qos.SENSOR_SUBSCRIPTION)
            pub = graph.probe.create_publisher(SrlCommand, 'srl/command', qos.COMMAND)
            graph.spin_until(lambda: states and pub.get_subscription_count() > 0, timeout=10.0)
            for i in range(repeats):
                target = 0.2 + 0.6 * (i % 2)
                msg = fill_command(SrlCommand(), source='bench', dof_names=['closure'],
                                   dof_modes=[MODE_POSITION], values=[target])
                set_stamp(msg.header.stamp, graph.probe.get_clock().now().nanoseconds)
                start = time.perf_counter()
                pub.publish(msg)
                graph.spin_until(lambda t=target: abs(device.model.target - t) < 1e-6, timeout=1.0)
                count = len(states)
                graph.spin_until(lambda c=count: len(states) > c, timeout=1.0)
                times[i] = time.perf_counter() - start
        finally:
            graph.close()
            device.stop()
            rclpy.try_shutdown(context=context)
    return times


def lsl_latency(seconds: float = 3.0) -> np.ndarray:
    ensure_lsl_config(str(default_config()))
    import pylsl
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from srl_devices.lsl_inlet_node import LslInletNode

    from srl_interfaces.msg import SampleBlock

    rate, channels, chunk = 2048.0, 192, 64
    name = f'bench_emg_{time.monotonic_ns()}'
    outlet = pylsl.StreamOutlet(pylsl.StreamInfo(name, 'EMG', channels, rate, 'float32', name), chunk)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = LslInletNode(context=context, parameter_overrides=[
        Parameter('stream_name', value=name), Parameter('chunk_size', value=chunk),
        Parameter('channel_count', value=channels), Parameter('nominal_rate', value=rate),
        Parameter('poll_rate', value=500.0)])
    probe = rclpy.create_node('bench_probe', context=context)
    latencies: list[float] = []

    def received(msg: SampleBlock) -> None:
        newest = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec + (msg.sample_count - 1) / rate * 1e9
        latencies.append((probe.get_clock().now().nanoseconds - newest) * 1e-9)

    probe.create_subscription(SampleBlock, 'emg/raw', received,
                              QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    executor.add_node(probe)
    stop = threading.Event()

    def produce() -> None:
        data = np.random.default_rng(0).normal(size=(chunk, channels)).astype(np.float32)
        next_push = time.monotonic()
        while not stop.is_set():
            next_push += chunk / rate
            time.sleep(max(next_push - time.monotonic(), 0.0))
            if outlet.have_consumers():
                outlet.push_chunk(data)

    producer = threading.Thread(target=produce, daemon=True)
    producer.start()
    deadline = time.monotonic() + seconds + 2.0
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    stop.set()
    producer.join()
    executor.shutdown()
    node.destroy_node()
    probe.destroy_node()
    rclpy.try_shutdown(context=context)
    return np.asarray(latencies[len(latencies) // 4:])  # without the connection start


def _table_crc16():
    """The pure-Python table-driven CRC-16/CCITT-FALSE that ``crc16`` replaced (the baseline)."""
    table = []
    for index in range(256):
        crc = index << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
        table.append(crc)

    def crc16_table(data: bytes) -> int:
        crc = 0xFFFF
        for byte in data:
            crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ byte]
        return crc
    return crc16_table


def main() -> None:
    print(summary('bridge round trip over pty (command -> state)', bridge_round_trip(), 2e-3))
    print(summary('ROS round trip via extra_finger_bridge (command -> state)', bridge_node_round_trip(),
                  10e-3))
    frame = ViproCommand(0, 1000, tuple(range(16))).frame() + b'\x00' * 34
    decoder = FrameDecoder()
    print(summary('FrameDecoder.feed, one ViPro frame', time_calls(lambda: decoder.feed(frame), 5000)))
    body, crc16_table = bytes(frame[1:69]), _table_crc16()
    assert crc16_table(body) == crc16(body)
    stdlib, table = time_calls(lambda: crc16(body), 20000), time_calls(lambda: crc16_table(body), 20000)
    print(summary('crc16 of a 68-byte body (binascii.crc_hqx)', stdlib))
    print(summary('  the pure-Python table CRC it replaced', table)
          + f'   table/stdlib {np.median(table) / np.median(stdlib):.0f}x')
    latency = lsl_latency()
    print(summary(f'LSL -> ROS 2048 Hz x 192 ch, 64-sample blocks (n={len(latency)})', latency, 10e-3))
