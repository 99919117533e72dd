"""Executable ``play``: publish bags into the live graph with their original timing.

Messages go out as the recorded CDR bytes (``Publisher.publish(bytes)``), nothing is
re-encoded. Message k is published at wall time t0 + (log_time_k - log_time_0) / rate.
With ``--clock`` the bag's time is published on ``/clock`` (rosgraph_msgs/Clock), so nodes
with ``use_sim_time`` run on the bag's time base: just before a message, its log time (a node
takes the message at the time offline runs it at), unless the last ``/clock`` already said that
time (messages of one log time share one); and between messages whenever ``1 / --clock-rate``
s passed since the last ``/clock`` of either kind, so sim-time timers up to that rate fire every
period while the bag's messages go out at no more than the ``/clock`` rate they need (every
node of the graph pays for each ``/clock`` it receives). Several bags play as one, merged in
log-time order on their shared time base (one ``/clock``), e.g. one session per HMI for the
full graph. Progress (bag time played of total, messages published) goes to stderr: a bar
on a terminal, else a line every ``--progress-period`` s (``srl_bringup.live.progress``).

Each topic is published with the QoS its recorded publishers offered (``offered_qos_profiles``
in the bag, ``srl_common.qos.player_qos``), under its own name or a ``--remap``ped one: a
latched (transient local) topic stays latched, so a node started after the bag's
``/gaze/targets`` went out still receives them. A bag that recorded no QoS for a topic plays
it with the QoS the topic has live in this graph (``srl_common.qos.LIVE_TOPIC_QOS``).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from srl_bringup.cli.ros import run_ros_tool
from srl_bringup.live.progress import Progress
from srl_common.bags import BagError, MergedBags, SessionBag
from srl_common.qos import player_qos

#: ``/clock``: reliable and deep, matches best-effort and reliable subscribers.
CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


#: Pause after the subscribers matched, before the first message (s).
SUBSCRIBER_SETTLE_S = 1.0
#: How long a finished player waits for its reliable subscribers to acknowledge the end (s).
ACKNOWLEDGE_TIMEOUT_S = 5.0

def message_class(msgtype: str) -> type:
    """The rclpy message class of ``pkg/msg/Type``; ``BagError`` if it is not installed."""
    package, _, name = msgtype.split('/')
    try:
        return getattr(importlib.import_module(f'{package}.msg'), name)
    except (ImportError, AttributeError):
        raise BagError(
            f'message type {msgtype} is not installed here: source the workspace '
            '(install/setup.bash) or leave its topic out with --topics'
        ) from None


def parse_remaps(items: Sequence[str]) -> dict[str, str]:
    """``['/a:=/b', ...]`` -> ``{'/a': '/b'}``."""
    remaps = {}
    for item in items:
        source, sep, target = item.partition(':=')
        if not sep or not source or not target:
            raise BagError(f'remap {item!r}: write it as /topic:=/new_topic')
        remaps[source] = target
    return remaps


@dataclass
class PlayResult:
    published: dict[str, int] = field(default_factory=dict)
    clock_messages: int = 0
    loops: int = 0
    max_lateness_s: float = 0.0  # largest delay of a message after its scheduled wall time


class Player:
    """Publishes a bag (or ``MergedBags``) on a node; ``play()`` blocks until done (or ``stop()``)."""

    def __init__(
        self,
        node,
        bag: SessionBag | MergedBags,
        rate: float = 1.0,
        loop: bool = False,
        remaps: dict[str, str] | None = None,
        clock: bool = False,
        clock_rate: float = 100.0,
        progress: Progress | None = None,
    ) -> None:
        self.check_rates(rate, clock_rate)
        self.node, self.bag, self.rate, self.loop = node, bag, rate, loop
        self.remaps = remaps or {}
        self.clock_period = 1.0 / clock_rate
        self.progress = progress
        self.result = PlayResult()
        self.stop_requests: list = []  # stop when non-empty (shared with the SIGINT handler)
        self.publishers = {}
        self.qos: dict[str, QoSProfile] = {}  # the profile each topic is played with
        offered = bag.offered_qos
        for topic in bag.topics:
            # The recorded publishers' QoS, whatever name the topic is published under.
            self.qos[topic.name] = player_qos(offered.get(topic.name, []), topic.name)
            self.publishers[topic.name] = node.create_publisher(
                message_class(topic.msgtype), self.remaps.get(topic.name, topic.name), self.qos[topic.name])
        self.clock_publisher = None
        if clock:
            from rosgraph_msgs.msg import Clock

            self._clock_msg = Clock()
            self.clock_publisher = node.create_publisher(Clock, '/clock', CLOCK_QOS)

    @staticmethod
    def check_rates(rate: float, clock_rate: float) -> None:
        """``BagError`` unless both rates are positive finite numbers."""
        # `not x > 0` also refuses NaN; infinity would schedule every message at once.
        if not (math.isfinite(rate) and rate > 0):
            raise BagError(f'--rate {rate}: the playback rate must be a positive finite number '
                           '(1: real time)')
        if not (math.isfinite(clock_rate) and clock_rate > 0):
            raise BagError(f'--clock-rate {clock_rate}: the /clock rate must be a positive finite '
                           'number [Hz]')

    def stop(self) -> None:
        self.stop_requests.append(True)

    @property
    def published_count(self) -> int:
        """Messages published so far (not counting /clock)."""
        return sum(self.result.published.values())

    def publish_clock(self, bag_ns: int) -> None:
        if self.clock_publisher is None:
            return
        self._clock_msg.clock.sec, self._clock_msg.clock.nanosec = divmod(int(bag_ns), 1_000_000_000)
        self.clock_publisher.publish(self._clock_msg)
        self.result.clock_messages += 1

    def play(self) -> PlayResult:
        while not self.stop_requests:
            self._play_once()
            self.result.loops += 1
            if not self.loop:
                break
        if self.progress:
            if self.result.published and not self.stop_requests:  # played to the end: 100 %
                self.progress.update((self.bag.end_ns - self.bag.start_ns) * 1e-9,
                                     (self.bag.end_ns - self.bag.start_ns) * 1e-9, self.published_count,
                                     force=True)
            self.progress.finish()
        return self.result

    def wait_acknowledged(self, timeout_s: float) -> list[str]:
        """Wait up to ``timeout_s`` for every reliable subscriber to acknowledge what was played;
        the topics still unacknowledged then. A player that exits first takes the messages its
        subscribers have not yet received (the end of the bag) with it."""
        from rclpy.duration import Duration

        deadline = time.monotonic() + timeout_s
        publishers = {**{self.remaps.get(t, t): p for t, p in self.publishers.items()},
                      '/clock': self.clock_publisher}
        late = []
        for topic, publisher in publishers.items():
            remaining = max(deadline - time.monotonic(), 0.0)
            if publisher is not None and not publisher.wait_for_all_acked(Duration(seconds=remaining)):
                late.append(topic)
        return late

    def _play_once(self) -> None:
        start_ns, duration_s = self.bag.start_ns, (self.bag.end_ns - self.bag.start_ns) * 1e-9
        wall0 = time.monotonic()
        last_clock = -1.0  # wall time of the last /clock (either kind)
        last_clock_ns = -1  # the bag time it said
        for connection, time_ns, data in self.bag.raw_messages():
            due = wall0 + (time_ns - start_ns) * 1e-9 / self.rate
            while True:
                now = time.monotonic()
                if self.stop_requests:
                    return
                if now >= due:
                    break
                if self.clock_publisher is not None and now - last_clock >= self.clock_period:
                    last_clock_ns = start_ns + int((now - wall0) * self.rate * 1e9)
                    self.publish_clock(last_clock_ns)
                    last_clock = now
                pause = due - now
                if self.clock_publisher is not None:
                    pause = min(pause, max(last_clock + self.clock_period - now, 0.0))
                time.sleep(min(pause, 0.05))
            self.result.max_lateness_s = max(self.result.max_lateness_s, time.monotonic() - due)
            if self.clock_publisher is not None and time_ns > last_clock_ns:
                # The message's own time (a periodic /clock before it is earlier, not later:
                # it went out while the message was not due yet).
                self.publish_clock(time_ns)
                last_clock, last_clock_ns = time.monotonic(), time_ns
            self.publishers[connection.topic].publish(data)
            self.result.published[connection.topic] = self.result.published.get(connection.topic, 0) + 1
            if self.progress:
                self.progress.update((time_ns - start_ns) * 1e-9, duration_s, self.published_count)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('bags', nargs='+', metavar='bag',
                        help='bag directory (or .mcap / .db3 file); several play merged on one clock')
    parser.add_argument('--rate', type=float, default=1.0, help='playback rate factor (2: twice as fast)')
    parser.add_argument('--loop', action='store_true', help='play again from the start until Ctrl-C')
    parser.add_argument('--topics', nargs='+', default=[], help='play only these topics')
    parser.add_argument(
        '--remap', nargs='+', default=[], metavar='FROM:=TO', help='publish a topic under another name'
    )
    parser.add_argument('--clock', action='store_true', help='publish the bag time on /clock (use_sim_time)')
    parser.add_argument('--clock-rate', type=float, default=100.0, help='/clock rate between messages [Hz]')
    parser.add_argument('--quiet', action='store_true', help='no progress on stderr')
    parser.add_argument('--progress-period', type=float, default=0.25, metavar='S',
                        help='progress every S s: redrawn in place on a terminal, a line (at least 2 s '
                        'apart) into a log or pipe')
    parser.add_argument(
        '--wait-subscribers',
        type=float,
        default=0.0,
        metavar='S',
        help='wait up to S seconds for a subscriber on every played topic first',
    )
    parser.add_argument(
        '--wait-nodes', nargs='+', default=[], metavar='NAME',
        help='with --wait-subscribers: also wait for these nodes and for the subscriber counts to '
        'settle (topics with several subscribers)',
    )


def run(args: argparse.Namespace) -> int:
    """Play as the arguments say; 0 when done, 1 with one error line for an unusable bag."""
    Player.check_rates(args.rate, args.clock_rate)  # before ROS starts and the bags are opened
    return run_ros_tool('play', lambda context, stop: _play(args, context, stop),
                        getattr(args, 'ros_args', None))


def open_bags(
    stack: contextlib.ExitStack, paths: Sequence[str], topics: Sequence[str]
) -> SessionBag | MergedBags:
    """One bag, or several merged; ``topics`` selects topics across them (each must be in one)."""
    if len(paths) == 1:
        return stack.enter_context(SessionBag(paths[0], topics=topics))
    bags = []
    for path in paths:
        with SessionBag(path) as bag:
            present = {t.name for t in bag.topics}
        bags.append(stack.enter_context(SessionBag(path, topics=[t for t in topics if t in present])))
    missing = [t for t in topics if not any(t in {b.name for b in bag.topics} for bag in bags)]
    if missing:
        raise BagError(f'no topic {", ".join(missing)} in any of {", ".join(paths)}')
    return MergedBags(bags)


#: Subscriber counts must stay unchanged this long before playing starts (s).
SUBSCRIBERS_STABLE_S = 1.0


def wait_for_graph(node, player: Player, timeout: float, nodes: Sequence[str], stop: list) -> None:
    """Wait for ``nodes`` to be up, every played topic to have a subscriber and, when nodes are
    named, the subscriber counts to stay unchanged ``SUBSCRIBERS_STABLE_S``; then settle."""
    deadline = time.monotonic() + timeout
    counts, since = None, time.monotonic()
    while time.monotonic() < deadline and not stop:
        present = set(node.get_node_names())
        now_counts = [p.get_subscription_count() for p in player.publishers.values()]
        if now_counts != counts:
            counts, since = now_counts, time.monotonic()
        ready = all(now_counts) and all(name in present for name in nodes)
        if ready and (not nodes or time.monotonic() - since >= SUBSCRIBERS_STABLE_S):
            break
        time.sleep(0.02)
    if timeout > 0 and not stop:
        # Our writer sees the reader before the reader has matched our writer: without a
        # short settle the first messages can be lost to the subscriber (Fast DDS).
        time.sleep(SUBSCRIBER_SETTLE_S)


def _play(args: argparse.Namespace, context, stop: list) -> int:
    remaps = parse_remaps(args.remap)
    with contextlib.ExitStack() as stack:
        bag = open_bags(stack, args.bags, args.topics)
        node = rclpy.create_node('srl_play', context=context)
        player = Player(
            node,
            bag,
            rate=args.rate,
            loop=args.loop,
            remaps=remaps,
            clock=args.clock,
            clock_rate=args.clock_rate,
            progress=None if args.quiet else Progress('play', period=args.progress_period),
        )
        player.stop_requests = stop
        wait_for_graph(node, player, args.wait_subscribers, args.wait_nodes, stop)
        result = player.play()
        late = [] if stop else player.wait_acknowledged(ACKNOWLEDGE_TIMEOUT_S)
    if late:
        print(f'play: not every reliable subscriber of {", ".join(late)} acknowledged the last messages '
              f'within {ACKNOWLEDGE_TIMEOUT_S:.0f} s (a slow or stuck subscriber)', file=sys.stderr)
    total = sum(result.published.values())
    clock = f', {result.clock_messages} /clock' if args.clock else ''
    print(f'play: published {total} messages on {len(result.published)} topics{clock}', file=sys.stderr)
    return 0

