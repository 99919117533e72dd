"""The command round trip: the smallest real run of the graph's plumbing.

A publisher in this process sends shared commands (``SrlCommand``, a 1-DoF closure
sinusoid at ``rate_hz``) on ``/srl/command``; ``command_echo`` in a separate process sends
them back on ``/srl/command_echo`` over rmw_fastrtps_cpp. Both streams are written to an
MCAP rosbag with rosbags and read back with the srl_interfaces typestore, and every echoed
command is compared field by field with the one sent.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.serialization import deserialize_message, serialize_message

from srl_common import qos
from srl_common.bags import SessionBag, write_bag
from srl_common.conversions import (
    MODE_POSITION,
    as_float_array,
    fill_command,
    set_stamp,
    stamp_to_nanoseconds,
)
from srl_common.processes import NodeProcess, executable_path, ros_args
from srl_interfaces.msg import SrlCommand

COMMAND_TOPIC = '/srl/command'
ECHO_TOPIC = '/srl/command_echo'
MSGTYPE = 'srl_interfaces/msg/SrlCommand'


@dataclass
class RoundTripResult:
    """What the round trip did and measured."""

    sent: int = 0
    received: int = 0
    round_trip_us: np.ndarray = field(default_factory=lambda: np.empty(0))
    bag_path: Path | None = None
    bag_messages: dict[str, int] = field(default_factory=dict)
    bag_mismatches: int = 0
    echo_exit_code: int | None = None
    echo_log: str = ''

    @property
    def ok(self) -> bool:
        return (self.sent > 0 and self.received == self.sent and self.bag_mismatches == 0
                and self.echo_exit_code == 0
                and self.bag_messages.get(COMMAND_TOPIC) == self.sent
                and self.bag_messages.get(ECHO_TOPIC) == self.received)


def closure_command(index: int, rate_hz: float, stamp_ns: int, frame_id: str = 'demo'
                    ) -> SrlCommand:
    """Command ``index``: finger closure 0.5 + 0.5 sin(2 pi 0.5 Hz t)."""
    msg = SrlCommand()
    set_stamp(msg.header.stamp, stamp_ns)
    msg.header.frame_id = frame_id
    closure = 0.5 + 0.5 * math.sin(2.0 * math.pi * 0.5 * index / rate_hz)
    return fill_command(msg, source='demo', dof_names=['closure'], dof_modes=[MODE_POSITION],
                        values=[closure])


def run_round_trip(out_dir: Path, count: int = 500, rate_hz: float = 100.0,
                   timeout: float = 30.0, rclpy_args: list[str] | None = None) -> RoundTripResult:
    """Send ``count`` commands through ``command_echo`` and a bag; see the module docstring.
    ``rclpy_args`` (``--ros-args`` sections, program name first) initialise this process's rclpy."""
    out_dir.mkdir(parents=True, exist_ok=True)
    result = RoundTripResult()
    echo = NodeProcess(
        [str(executable_path('srl_bringup', 'command_echo')),
         *ros_args(remappings={'command_in': COMMAND_TOPIC, 'command_out': ECHO_TOPIC})],
        out_dir / 'logs')
    sent: list[tuple[int, bytes]] = []
    echoed: list[tuple[int, bytes]] = []
    context = rclpy.Context()
    rclpy.init(args=rclpy_args, context=context)
    try:
        node = rclpy.create_node('srl_demo', context=context)
        executor = EventsExecutor(context=context)
        executor.add_node(node)
        publisher = node.create_publisher(SrlCommand, COMMAND_TOPIC, qos.COMMAND)
        node.create_subscription(
            SrlCommand, ECHO_TOPIC, lambda data: echoed.append((time.time_ns(), data)),
            qos.COMMAND, raw=True)

        def spin_until(predicate, seconds: float) -> bool:
            deadline = time.monotonic() + seconds
            while not predicate() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.01)
            return predicate()

        # Graph discovery says the echo exists before DDS has matched its publisher to our
        # subscription; warm up until one echo comes back, so no measured command is lost.
        def warm_up() -> bool:
            publisher.publish(closure_command(0, rate_hz, time.time_ns(), frame_id='warmup'))
            spin_until(lambda: bool(echoed), 0.05)
            return bool(echoed)

        if not spin_until(warm_up, timeout):
            raise RuntimeError(f'command_echo did not answer within {timeout} s:\n{echo.output()}')
        spin_until(lambda: False, 0.2)  # let in-flight warm-up echoes arrive
        echoed.clear()

        def send() -> None:
            if len(sent) >= count:
                return
            stamp_ns = time.time_ns()
            data = serialize_message(closure_command(len(sent), rate_hz, stamp_ns))
            sent.append((stamp_ns, data))
            publisher.publish(data)

        timer = node.create_timer(1.0 / rate_hz, send)
        spin_until(lambda: len(echoed) >= count, count / rate_hz + timeout)
        node.destroy_timer(timer)
        node.destroy_node()
    finally:
        result.echo_exit_code = echo.stop()
        result.echo_log = echo.output()
        rclpy.try_shutdown(context=context)

    result.sent, result.received = len(sent), len(echoed)
    result.round_trip_us = np.array(
        [(t - stamp_to_nanoseconds(deserialize_message(d, SrlCommand).header.stamp)) / 1e3
         for t, d in echoed])
    result.bag_path = out_dir / 'roundtrip_bag'
    write_roundtrip_bag(result.bag_path, sent, echoed)
    result.bag_messages, result.bag_mismatches = check_bag(result.bag_path, sent)
    return result


def write_roundtrip_bag(path: Path, sent: list[tuple[int, bytes]], echoed: list[tuple[int, bytes]]) -> None:
    """Both streams into a new MCAP bag, timestamped at send and at receipt."""
    write_bag(path, [(topic, MSGTYPE, timestamp, data)
                     for topic, stream in ((COMMAND_TOPIC, sent), (ECHO_TOPIC, echoed))
                     for timestamp, data in stream], overwrite=True)


def check_bag(path: Path, sent: list[tuple[int, bytes]]) -> tuple[dict[str, int], int]:
    """Count the bag's messages per topic and the echoes that differ from what was sent."""
    by_stamp = {stamp: deserialize_message(data, SrlCommand) for stamp, data in sent}
    counts: dict[str, int] = {}
    mismatches = 0
    with SessionBag(path) as bag:
        for topic, _, msg in bag.messages():
            counts[topic] = counts.get(topic, 0) + 1
            original = by_stamp.get(stamp_to_nanoseconds(msg.header.stamp))
            if original is None or not (
                    msg.source == original.source
                    and list(msg.dof_names) == list(original.dof_names)
                    and bytes(msg.dof_modes) == bytes(original.dof_modes)
                    and np.array_equal(as_float_array(msg.values),
                                       as_float_array(original.values))
                    and msg.valid == original.valid):
                mismatches += 1
    return counts, mismatches
