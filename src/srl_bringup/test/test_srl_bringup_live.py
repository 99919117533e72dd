"""play, record and graph files against the live graph (separate processes, real DDS)."""

import ast
import itertools
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from srl_bringup.graph.runner import GraphError, load_graph, node_command
from srl_common import qos
from srl_common.bag_types import srl_typestore
from srl_common.bags import MessageFactory, SessionBag, write_bag
from srl_common.conversions import MODE_POSITION, fill_command, set_stamp
from srl_common.recording import read_intact
from srl_interfaces.msg import SrlCommand

PACKAGE = Path(__file__).resolve().parents[1]
COMMAND = 'srl_interfaces/msg/SrlCommand'


def command_bag(path, count, period_ns, start_ns=5_000_000_000):
    typestore = srl_typestore()
    make, t = MessageFactory(typestore), typestore.types
    messages = []
    for i in range(count):
        stamp = start_ns + i * period_ns
        messages.append(
            (
                '/bag/command',
                COMMAND,
                stamp,
                t[COMMAND](
                    header=make.header(stamp),
                    source='ikns',
                    dof_names=['closure'],
                    dof_modes=np.array([MODE_POSITION], dtype=np.uint8),
                    values=np.array([i / count]),
                    valid=True,
                    confidence=np.float32(1.0),
                    has_target=False,
                    target_id='',
                    target=t['geometry_msgs/msg/Point'](x=0.0, y=0.0, z=0.0),
                ),
            )
        )
    write_bag(path, messages, typestore)


@pytest.mark.graph
def test_play_keeps_the_original_timing_at_a_rate_factor_and_publishes_clock(ros_node, tmp_path):
    command_bag(tmp_path / 'bag', count=40, period_ns=50_000_000)  # 20 Hz over 1.95 s
    received, clocks = [], []
    node = ros_node.node
    node.create_subscription(
        SrlCommand, '/played', lambda m: received.append((time.monotonic(), m)), qos.COMMAND
    )
    # Reliable and deep like the player's /clock: none dropped when this process is slow to take them.
    node.create_subscription(Clock, '/clock', clocks.append, QoSProfile(
        depth=1000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST))
    last_clock_ns = 5_000_000_000 + 39 * 50_000_000
    player = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'srl_bringup',
            'play',
            str(tmp_path / 'bag'),
            '--rate',
            '2',
            '--remap',
            '/bag/command:=/played',
            '--clock',
            '--wait-subscribers',
            '30',
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert ros_node.spin_until(lambda: len(received) == 40 or player.poll() is not None, timeout=60)
    _, err = player.communicate(timeout=60)
    assert player.returncode == 0, err
    # Sent before the player exited: taken by this process, however slowly.
    assert ros_node.spin_until(lambda: len(received) == 40 and clocks and (
        clocks[-1].clock.sec * 1_000_000_000 + clocks[-1].clock.nanosec == last_clock_ns), timeout=20)
    assert len(received) == 40
    # The schedule itself is checked on a stepped clock (below): wall times here depend on the load.
    assert [m.values[0] for _, m in received] == pytest.approx([i / 40 for i in range(40)])
    clock_ns = np.array([c.clock.sec * 1_000_000_000 + c.clock.nanosec for c in clocks])
    assert clock_ns.size >= 40 and (np.diff(clock_ns) >= 0).all()
    assert clock_ns[0] >= 5_000_000_000 and clock_ns[-1] == last_clock_ns
    assert 'play [' in err  # the progress indicator


class SteppedTime:
    """``time.monotonic`` and ``time.sleep`` of the player on a clock that moves only when it sleeps."""

    def __init__(self) -> None:
        self.now = 100.0

    def monotonic(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        assert seconds >= 0.0
        self.now += seconds


class RecordingNode:
    """What the player needs of a node: publishers that note the (stepped) time of each message."""

    def __init__(self, clock: SteppedTime) -> None:
        self.clock, self.published = clock, []

    def create_publisher(self, msg_type, topic, qos_profile):
        node = self

        class Publisher:
            def publish(self, data) -> None:
                node.published.append((topic, node.clock.now, data))

        return Publisher()


@pytest.mark.parametrize('rate', [0.5, 1.0, 2.0])
def test_play_publishes_each_message_at_t0_plus_its_bag_offset_over_the_rate(tmp_path, monkeypatch, rate):
    from srl_bringup.live import play

    command_bag(tmp_path / 'bag', count=40, period_ns=50_000_000)
    clock = SteppedTime()
    monkeypatch.setattr(play, 'time', clock)
    node = RecordingNode(clock)
    with SessionBag(tmp_path / 'bag') as bag:
        result = play.Player(node, bag, rate=rate, remaps={'/bag/command': '/played'}, clock=True,
                             clock_rate=100.0).play()
    commands = [(t, data) for topic, t, data in node.published if topic == '/played']
    clocks = [(t, data) for topic, t, data in node.published if topic == '/clock']
    assert len(commands) == 40 and result.published == {'/bag/command': 40}
    # Never early, never late on a clock that is not loaded: message k at t0 + k x 50 ms / rate.
    offsets = np.array([t for t, _ in commands]) - 100.0
    np.testing.assert_allclose(offsets, np.arange(40) * 0.05 / rate, rtol=0, atol=1e-9)
    assert result.max_lateness_s == pytest.approx(0.0, abs=1e-9)
    # /clock between messages at about --clock-rate.
    between = [t for t, _ in clocks if t < 100.0 + 39 * 0.05 / rate]
    assert len(between) >= 0.9 * 100.0 * (39 * 0.05 / rate)
    assert result.clock_messages == len(clocks)


#: A reliable subscriber of /played in its own process (so that it can be frozen with SIGSTOP).
RELIABLE_SUBSCRIBER = """
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from srl_interfaces.msg import SrlCommand
rclpy.init()
node = rclpy.create_node('slow_subscriber')
node.create_subscription(SrlCommand, '/played', lambda m: None,
                         QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
"""


@pytest.mark.graph
def test_play_waits_for_its_reliable_subscribers_to_acknowledge_the_end_of_the_bag(ros_node, tmp_path):
    """A player exiting right after its last publish takes what its subscribers have not yet
    received with it: it waits for their acknowledgement, and names the topic it did not get."""
    from srl_bringup.live.play import Player

    command_bag(tmp_path / 'bag', count=20, period_ns=10_000_000)
    subscriber = subprocess.Popen([sys.executable, '-c', RELIABLE_SUBSCRIBER])
    try:
        with SessionBag(tmp_path / 'bag') as bag:
            player = Player(ros_node.node, bag, rate=10.0, remaps={'/bag/command': '/played'})
            publisher = player.publishers['/bag/command']
            assert ros_node.spin_until(lambda: publisher.get_subscription_count() == 1, timeout=30)
            subscriber.send_signal(signal.SIGSTOP)  # its DDS threads too: nothing is acknowledged
            assert player.play().published == {'/bag/command': 20}
            assert player.wait_acknowledged(1.0) == ['/played']
            subscriber.send_signal(signal.SIGCONT)
            assert player.wait_acknowledged(30.0) == []
    finally:
        subscriber.send_signal(signal.SIGCONT)
        subscriber.send_signal(signal.SIGINT)
        subscriber.wait(20)


class ClockRecordingNode(RecordingNode):
    """``RecordingNode`` that keeps the value of each ``/clock`` (the player reuses one message)."""

    def create_publisher(self, msg_type, topic, qos_profile):
        if topic != '/clock':
            return super().create_publisher(msg_type, topic, qos_profile)
        node = self

        class Publisher:
            def publish(self, msg) -> None:
                value = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
                node.published.append(('/clock', node.clock.now, value))

        return Publisher()


def test_play_sends_each_message_after_a_clock_at_its_time_and_no_more_clocks_than_needed(tmp_path,
                                                                                          monkeypatch):
    """Every message follows a /clock saying its log time (messages of one time share it), and
    /clock goes out at least every 1 / --clock-rate s, counting the message clocks: 100 Hz for
    a 20 Hz bag merged with a 10 Hz one on the same times, not 100 Hz plus one per message."""
    from srl_bringup.live import play
    from srl_common.bags import MergedBags

    command_bag(tmp_path / 'a', count=40, period_ns=50_000_000)
    command_bag(tmp_path / 'b', count=20, period_ns=100_000_000)  # every other time of bag a
    clock = SteppedTime()
    monkeypatch.setattr(play, 'time', clock)
    node = ClockRecordingNode(clock)
    with SessionBag(tmp_path / 'a') as a, SessionBag(tmp_path / 'b') as b:
        result = play.Player(node, MergedBags([a, b]), clock=True, clock_rate=100.0).play()
    assert result.published == {'/bag/command': 60}
    last_clock, clock_at_message = None, []
    for topic, _, data in node.published:
        if topic == '/clock':
            last_clock = data
        else:
            clock_at_message.append(last_clock)
    log_times = sorted([5_000_000_000 + i * 50_000_000 for i in range(40)]
                       + [5_000_000_000 + i * 100_000_000 for i in range(20)])
    assert clock_at_message == log_times
    values = [data for topic, _, data in node.published if topic == '/clock']
    walls = [t for topic, t, _ in node.published if topic == '/clock']
    assert all(b > a for a, b in itertools.pairwise(values))  # no /clock said twice
    assert max(np.diff(walls)) <= 0.01 + 1e-9  # sim-time timers of 100 Hz fire every period
    duration_s = 39 * 0.05
    assert result.clock_messages == len(values) <= 1.05 * 100.0 * duration_s + 1


@pytest.mark.graph
def test_record_closes_the_bag_on_sigint_with_every_message(ros_node, tmp_path):
    output = tmp_path / 'recorded'
    recorder = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'srl_bringup',
            'record',
            str(output),
            '/to_record',
            '--types',
            f'/to_record:={COMMAND}',
            # Reliable (the recorder starts before the publisher, so it cannot mirror it): the
            # acknowledgements below then mean the recorder's reader holds every message.
            '--reliable',
            '--flush-interval',
            '0.2',
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    node = ros_node.node
    # Reliable and deep enough to keep the burst until the recorder has acknowledged it.
    publisher = node.create_publisher(
        SrlCommand,
        '/to_record',
        QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE),
    )
    assert ros_node.wait_for_subscriber('/to_record', timeout=60)
    # Matched by this publisher (not only seen in the graph): nothing volatile is sent before.
    assert ros_node.spin_until(lambda: publisher.get_subscription_count() > 0, timeout=60)
    for i in range(200):
        msg = SrlCommand()
        fill_command(msg, source='emg', dof_names=['dof1'], dof_modes=[MODE_POSITION], values=[i / 200])
        set_stamp(msg.header.stamp, i)
        publisher.publish(msg)
    assert publisher.wait_for_all_acked(Duration(seconds=60.0))
    # Taken and written through (the periodic flush) before the SIGINT: what the close must keep,
    # however long the recorder takes to write it (the deadline below bounds a broken recorder).
    mcap = output / 'recorded.mcap'
    deadline = time.monotonic() + 60.0
    while (len(read_intact(mcap)[0]) if mcap.is_file() else 0) < 200 and time.monotonic() < deadline:
        time.sleep(0.05)
    recorder.send_signal(signal.SIGINT)
    _, err = recorder.communicate(timeout=60)
    assert recorder.returncode == 0, err
    with SessionBag(output) as bag:
        stamps = [m.header.stamp.nanosec for _, _, m in bag.messages()]
    assert stamps == list(range(200))


def write_graph(path, robot_command_topic):
    share = 'pkg://sim_robots/config/extra_finger.yaml'
    path.write_text(
        yaml.safe_dump(
            {
                'description': 'finger driven by one of two sources',
                'nodes': [
                    {
                        'package': 'sim_robots',
                        'executable': 'extra_finger',
                        'name': 'finger',
                        'params_files': [share],
                        'parameters': {'input_timeout': 1.0},
                        'remappings': {'srl/command': robot_command_topic},
                    }
                ],
            }
        )
    )
    return load_graph(path)


@pytest.mark.graph
@pytest.mark.parametrize(('source', 'closure'), [('/source_a/command', 0.8), ('/source_b/command', 0.2)])
def test_a_remap_in_the_graph_file_swaps_the_source_driving_the_robot(ros_node, tmp_path, source, closure):
    from srl_bringup.graph.runner import GraphRunner

    node = ros_node.node
    states = []
    node.create_subscription(JointState, '/finger/joint_states', states.append, qos.SENSOR_SUBSCRIPTION)
    sources = {'/source_a/command': 0.8, '/source_b/command': 0.2}
    publishers = {t: node.create_publisher(SrlCommand, t, qos.COMMAND) for t in sources}
    graph = write_graph(tmp_path / 'graph.yaml', source)
    with GraphRunner(graph, tmp_path / 'logs') as runner:
        assert ros_node.spin_until(lambda: bool(states), timeout=60), runner.processes[0][1].output()
        deadline = time.monotonic() + 60.0   # a deadline for a broken process, not a bound on speed
        # The finger's joint is its flexion, closure x pi/2 rad.
        while time.monotonic() < deadline and not (
                states and abs(states[-1].position[0] / (math.pi / 2) - closure) < 0.01):
            for topic, value in sources.items():
                msg = SrlCommand()
                fill_command(
                    msg, source='ikns', dof_names=['closure'], dof_modes=[MODE_POSITION], values=[value]
                )
                set_stamp(msg.header.stamp, node.get_clock().now().nanoseconds)
                publishers[topic].publish(msg)
            ros_node.spin_for(0.05)
        assert abs(states[-1].position[0] / (math.pi / 2) - closure) < 0.01
        codes = runner.stop()
    assert codes == {'finger': 0}


#: Packages a graph may name that come from apt only (robots_tf.yaml): not installed on the wheels.
APT_ONLY = {'robot_state_publisher'}


def test_graph_files_load_and_resolve_their_params_files():
    for path in sorted((PACKAGE / 'graphs').glob('*.yaml')):
        graph = load_graph(path)
        for graph_node in graph.nodes:
            if graph_node.package in APT_ONLY:
                assert graph_node.description_of and not graph_node.params_files
                continue
            command = node_command(graph_node, path.parent, graph=graph)
            assert Path(command[0]).exists(), command[0]
            files = [command[i + 1] for i, a in enumerate(command) if a == '--params-file']
            assert all(Path(f).exists() for f in files)
            # A relay with defaults; nodes named other than their package config's key take their
            # parameters inline (the config files are keyed by node name).
            without_files = graph_node.executable == 'gaze_breath_markers' or (
                graph_node.name in ('chest_display', 'ekns_node', 'pouring_panda'))
            assert files or without_files


@pytest.mark.parametrize(
    ('text', 'words'),
    [
        ('nodes: []', 'non-empty list'),
        ('nodes: [{package: sim_robots}]', 'package and executable are required'),
        ('nodes: [{package: a, executable: b, remap: {}}]', 'unknown keys'),
        ('nodes: [{package: a, executable: b}, {package: c, executable: b}]', 'appear twice'),
        ('nodes: [', 'not valid YAML'),
    ],
)
def test_bad_graph_files_are_refused_with_a_clear_error(tmp_path, text, words):
    (tmp_path / 'g.yaml').write_text(text)
    with pytest.raises(GraphError, match=words):
        load_graph(tmp_path / 'g.yaml')


def test_launch_file_is_valid_python():
    ast.parse((PACKAGE / 'launch' / 'graph.launch.py').read_text())


@pytest.mark.graph
def test_graph_command_runs_until_its_duration_and_stops_every_node_cleanly(tmp_path):
    (tmp_path / 'echo.yaml').write_text(
        yaml.safe_dump(
            {
                'nodes': [
                    {'package': 'srl_bringup', 'executable': 'command_echo', 'name': 'echo_a'},
                    {
                        'package': 'srl_bringup',
                        'executable': 'command_echo',
                        'name': 'echo_b',
                        'remappings': {'command_in': '/b/in'},
                    },
                ]
            }
        )
    )
    result = subprocess.run(
        [
            sys.executable,
            '-m',
            'srl_bringup',
            'graph',
            str(tmp_path / 'echo.yaml'),
            '--duration',
            '1.5',
            '--logs',
            str(tmp_path / 'logs'),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert 'started 2 nodes (echo_a, echo_b)' in result.stderr
    assert 'every node exited with 0' in result.stderr


def test_graph_runner_counts_a_node_stopped_while_starting_as_stopped_cleanly(tmp_path):
    """A SIGINT that lands while a node is still importing ends it with -SIGINT: a clean stop,
    named; any other exit code still fails the graph."""
    from srl_bringup.graph.runner import Graph, GraphNode, GraphRunner
    from srl_common.processes import NodeProcess

    logs = tmp_path / 'logs'
    runner = GraphRunner(Graph(tmp_path / 'two.yaml', '', ()), logs)  # its processes set below
    script = 'import signal, sys, time\nsignal.signal(signal.SIGINT, lambda *_: sys.exit(3))\n' \
             'from srl_common.processes import announce_sigint_handled\nannounce_sigint_handled()\n' \
             'time.sleep(60)'
    failing = NodeProcess([sys.executable, '-c', script], logs)
    # No handler, nothing announced: whether the SIGINT lands in Python's start-up (exit code 1)
    # or later (-SIGINT), the node was stopped before it could handle it.
    starting = NodeProcess([sys.executable, '-c', 'import time; time.sleep(60)'], logs)
    runner.processes = [(GraphNode('srl_bringup', 'starting'), starting),
                        (GraphNode('srl_bringup', 'failing'), failing)]
    deadline = time.monotonic() + 30
    while not failing.handles_sigint:
        assert time.monotonic() < deadline and failing.running(), failing.output()
        time.sleep(0.02)
    assert runner.stop(20) == {'failing': 3, 'starting': 0}
    assert runner.unstarted == ['starting']


def test_graph_with_an_unknown_executable_is_refused(tmp_path):
    (tmp_path / 'bad.yaml').write_text('nodes: [{package: srl_bringup, executable: no_such_tool}]')
    result = subprocess.run(
        [
            sys.executable,
            '-m',
            'srl_bringup',
            'graph',
            str(tmp_path / 'bad.yaml'),
            '--logs',
            str(tmp_path / 'logs'),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 1
    assert 'Traceback' not in result.stderr and 'no executable' in result.stderr


@pytest.mark.graph
def test_play_loops_until_stopped(ros_node, tmp_path):
    import threading

    from srl_bringup.live.play import Player

    command_bag(tmp_path / 'bag', count=5, period_ns=20_000_000)
    received = []
    # Deep: none replaced while this thread is slow to take them (the player runs on another).
    ros_node.node.create_subscription(SrlCommand, '/looped', received.append, QoSProfile(
        depth=1000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST))
    with SessionBag(tmp_path / 'bag') as bag:
        player = Player(ros_node.node, bag, loop=True, remaps={'/bag/command': '/looped'})
        assert ros_node.wait_for_subscriber('/looped', timeout=30)
        thread = threading.Thread(target=player.play)
        thread.start()
        try:
            assert ros_node.spin_until(lambda: len(received) >= 12, timeout=30)
        finally:
            player.stop()
            thread.join(timeout=30)
    assert player.result.loops >= 2
    assert [m.values[0] for m in received[:10]] == pytest.approx([i / 5 for i in range(5)] * 2)
