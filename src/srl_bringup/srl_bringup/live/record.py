"""Executable ``record``: record chosen topics of the live graph into a new MCAP bag.

Subscriptions are raw (the CDR bytes are written as received, nothing is decoded). Each
topic's type comes from the graph (``--types`` names it for a topic not published yet);
its QoS follows its publishers (reliable when they all are, transient local when they all
are), so a reliable stream loses nothing. The log time of a message is its receipt time
(node clock: ``/clock`` with ``use_sim_time``). Each topic's connection stores the QoS
profiles its publishers offer (``get_publishers_info_by_topic``, as ``ros2 bag record``
does), so ``play`` offers them again; a topic with no publisher yet gets them at its first
message. On SIGINT (Ctrl-C) the recorder takes every message already delivered, then closes
the bag, so the file is complete and indexed.

Crash-safe: the bag is written by ``srl_common.recording.RecordingWriter``, which writes a
chunk through to the disk at least every ``--flush-interval`` seconds (and whenever it holds
``--chunk-size`` bytes). A recorder killed outright (SIGKILL, power loss) leaves no
``metadata.yaml``; ``srl recover BAG`` then writes a complete bag of everything but the last,
unflushed chunk.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from srl_bringup.cli.ros import run_ros_tool
from srl_bringup.live.play import message_class
from srl_common.bag_types import srl_typestore
from srl_common.bags import BagError
from srl_common.qos import bag_qos
from srl_common.recording import FLUSH_INTERVAL_S, ROSBAGS_CHUNK_BYTES, RecordingWriter


def subscription_qos(publishers: list, reliable_default: bool = False) -> QoSProfile:
    """The QoS that matches every publisher of a topic and loses nothing they keep; for a
    topic with no publisher yet, reliable when ``reliable_default`` (else best effort)."""
    reliable = reliable_default if not publishers else all(
        p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers
    )
    latched = bool(publishers) and all(
        p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers
    )
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1000,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


class Recorder:
    """Subscribes topics on ``node`` and writes what arrives into the bag at ``path``."""

    def __init__(
        self, node, path: Path, topics: list[str], types: dict[str, str], discovery_timeout: float = 5.0,
        reliable: bool = False, flush_interval_s: float = FLUSH_INTERVAL_S,
        chunk_size: int = ROSBAGS_CHUNK_BYTES,
    ) -> None:
        self.node, self.path = node, Path(path)
        RecordingWriter.check_bounds(flush_interval_s, chunk_size)  # before waiting for discovery
        if self.path.exists():
            raise BagError(f'{self.path} exists: choose another output or remove it')
        self.typestore = srl_typestore()
        self.counts = dict.fromkeys(topics, 0)
        resolved = self._resolve_types(topics, types, discovery_timeout)
        for topic, msgtype in resolved.items():
            if msgtype not in self.typestore.fielddefs:
                raise BagError(f'{topic}: type {msgtype} is not known to the bag typestore')
            message_class(msgtype)
        self.writer = RecordingWriter(self.path, flush_interval_s, chunk_size)
        self.types = resolved
        self.connections: dict[str, object] = {}
        self.subscriptions = []
        for topic, msgtype in resolved.items():
            publishers = node.get_publishers_info_by_topic(topic)
            if publishers:  # else at its first message, when its publishers are known
                self._add_connection(topic, publishers)
            qos = subscription_qos(publishers, reliable)
            self.subscriptions.append(
                node.create_subscription(
                    message_class(msgtype),
                    topic,
                    lambda data, t=topic: self._write(t, data),
                    qos,
                    raw=True,
                )
            )

    def _add_connection(self, topic: str, publishers: list) -> object:
        """The topic's connection, holding the QoS its publishers offer (as rosbag2 records)."""
        offered = [bag_qos(info.qos_profile) for info in publishers]
        connection = self.writer.add_connection(topic, self.types[topic], typestore=self.typestore,
                                                offered_qos_profiles=offered)
        self.connections[topic] = connection
        return connection

    def _resolve_types(self, topics: list[str], types: dict[str, str], timeout: float) -> dict[str, str]:
        resolved = {t: types[t] for t in topics if t in types}
        deadline = time.monotonic() + timeout
        while len(resolved) < len(topics):
            graph = dict(self.node.get_topic_names_and_types())
            for topic in topics:
                if topic not in resolved and graph.get(topic):
                    resolved[topic] = graph[topic][0]
            if len(resolved) == len(topics) or time.monotonic() > deadline:
                break
            time.sleep(0.05)
        missing = [t for t in topics if t not in resolved]
        if missing:
            raise BagError(
                f'no publisher of {", ".join(missing)} within {timeout:g} s: start it first '
                'or name its type with --types TOPIC:=pkg/msg/Type'
            )
        return {t: resolved[t] for t in topics}

    def _write(self, topic: str, data: bytes) -> None:
        connection = self.connections.get(topic)
        if connection is None:
            connection = self._add_connection(topic, self.node.get_publishers_info_by_topic(topic))
        self.writer.write(connection, self.node.get_clock().now().nanoseconds, data)
        self.counts[topic] += 1

    def poll(self) -> None:
        """Write an old chunk through to the disk when no message came to do it (the spin loop)."""
        self.writer.poll()

    def close(self) -> None:
        for subscription in self.subscriptions:
            self.node.destroy_subscription(subscription)
        self.subscriptions = []
        for topic in self.types:  # a topic that sent nothing is in the bag too, with 0 messages
            if topic not in self.connections:
                self._add_connection(topic, self.node.get_publishers_info_by_topic(topic))
        self.writer.close()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('output', help='new bag directory (MCAP)')
    parser.add_argument('topics', nargs='+', help='topics to record (absolute names)')
    parser.add_argument(
        '--types',
        nargs='+',
        default=[],
        metavar='TOPIC:=TYPE',
        help='type of a topic not published yet, e.g. /srl/command:=srl_interfaces/msg/SrlCommand',
    )
    parser.add_argument('--discovery-timeout', type=float, default=5.0, help='seconds to wait for publishers')
    parser.add_argument(
        '--reliable', action='store_true',
        help='subscribe reliably to topics with no publisher yet (every publisher of this graph is '
        'reliable; a best-effort publisher would not match)',
    )
    parser.add_argument(
        '--duration', type=float, default=0.0, help='stop after this many seconds (0: Ctrl-C)'
    )
    parser.add_argument(
        '--flush-interval', type=float, default=FLUSH_INTERVAL_S, metavar='S',
        help='write the open chunk through to the disk at least this often: a crash loses at most '
        'this much (default: %(default)s s)',
    )
    parser.add_argument(
        '--chunk-size', type=int, default=ROSBAGS_CHUNK_BYTES, metavar='BYTES',
        help='close a chunk at this size (at most 1 MiB, rosbags\' own limit; default: %(default)s)',
    )


def run(args: argparse.Namespace) -> int:
    return run_ros_tool('record', lambda context, stop: _record(args, context, stop),
                        getattr(args, 'ros_args', None))


def _record(args: argparse.Namespace, context, stop: list) -> int:
    types = {}
    for item in args.types:
        topic, sep, msgtype = item.partition(':=')
        if not sep:
            raise BagError(f'--types {item!r}: write it as /topic:=pkg/msg/Type')
        types[topic] = msgtype
    node = rclpy.create_node('srl_record', context=context)
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    recorder = Recorder(node, Path(args.output), list(args.topics), types, args.discovery_timeout,
                        args.reliable, args.flush_interval, args.chunk_size)
    print(
        f'record: recording {", ".join(args.topics)} into {args.output} (Ctrl-C stops)',
        file=sys.stderr,
        flush=True,
    )
    end = time.monotonic() + args.duration if args.duration > 0 else float('inf')
    while not stop and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
        recorder.poll()
    # Take what DDS has already delivered before closing: nothing received is lost.
    drain_until = time.monotonic() + 0.2
    while time.monotonic() < drain_until:
        executor.spin_once(timeout_sec=0.02)
    recorder.close()
    counts = ', '.join(f'{t} {n}' for t, n in recorder.counts.items())
    print(f'record: closed {args.output}: {counts}', file=sys.stderr)
    return 0

