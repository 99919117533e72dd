"""srl_bringup: CPU use of the full demo graph at nominal rates (target: < 30 % of one core, issue 17).

Starts ``graphs/full_system.yaml`` as the demo does (``srl_bringup.live.session``: calibration
files, ``use_sim_time``, every node its own process) and plays the bundled sessions merged on
one ``/clock`` at rate 1 (their nominal rates: joint states 100 Hz, belt and EMG 16 blocks/s,
gaze rays 20 Hz, ...). Over a steady window (``WINDOW_S``, starting ``SETTLE_S`` after the first
``/clock``: every decoder is decoding by then) with the graph alone, it reads utime + stime of
each node process from ``/proc/<pid>/stat`` and prints each node's and the graph's total CPU as % of one core
(the player, not a node of the graph, on its own line). A bare rclpy node on ``use_sim_time``
that does nothing else (``IDLE_NODE``) runs beside them, and one on wall time: the first is the
floor every node of the graph pays as an rclpy process on sim time, their difference what it pays
for the ``/clock`` it receives (``play`` sends one at least every 10 ms and one
before each message of a new log time).

The floor rclpy itself allows: beside the graph, one bare rclpy process per graph node
(``STAND_IN``, its own process, ``use_sim_time``, the EventsExecutor) with that node's
subscriptions (topics, types and reliability read from the running graph) and its timers
(periods from the node's parameters, ``timer_periods``), every callback empty and nothing
published. Their total is what the same topology costs before any of the project's work. They
run in a second window of the same run (started after the first, so the graph's own figure is
not raised by the stand-ins' extra DDS readers and participants), beside the graph that feeds them.
Last, the same graph composed in one process (``srl_bringup.graph.composed``) on the sessions
played again: its CPU over the same window of the sessions.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_PERCENT = 30.0
SETTLE_S = 8.0
WINDOW_S = 20.0
STAND_IN_SETTLE_S = 3.0  # the stand-ins started, discovered and matched
TICKS_PER_S = os.sysconf('SC_CLK_TCK')
IDLE_NODE = """
import rclpy
from rclpy.parameter import Parameter
from rclpy.experimental import EventsExecutor
from srl_common.node_main import spin
rclpy.init()
node = rclpy.create_node('cpu_bench_idle', parameter_overrides=[Parameter('use_sim_time', value=SIM_TIME)])
executor = EventsExecutor()
executor.add_node(node)
try:
    spin(executor)
except KeyboardInterrupt:
    pass
"""

#: A bare stand-in: argv[1] is JSON {name, subscriptions: [[topic, type, reliable]], timers: [s]}.
STAND_IN = """
import importlib, json, sys
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from srl_common.node_main import spin
spec = json.loads(sys.argv[1])
rclpy.init()
node = rclpy.create_node(spec['name'], parameter_overrides=[Parameter('use_sim_time', value=True)])
for topic, type_name, reliable in spec['subscriptions']:
    package, _, name = type_name.split('/')
    kind = getattr(importlib.import_module(package + '.msg'), name)
    reliability = ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT
    node.create_subscription(kind, topic, lambda msg: None, QoSProfile(depth=10, reliability=reliability))
for period in spec['timers']:
    node.create_timer(period, lambda: None)
executor = EventsExecutor()
executor.add_node(node)
try:
    spin(executor)
except KeyboardInterrupt:
    pass
"""
#: The demo's graph composed in one process: argv[1] is JSON {out, calibration: {hmi: file}}.
COMPOSED = """
import json, sys
from pathlib import Path
from srl_bringup.graph.composed import run_composed
from srl_bringup.live.session import LiveRun, live_graph
spec = json.loads(sys.argv[1])
run = LiveRun(Path(spec['out']))
run.calibration = {hmi: Path(path) for hmi, path in spec['calibration'].items()}
sys.exit(run_composed(live_graph(run), ros_args=['composed']))
"""
#: Timers of each executable of the graph: (parameter, period from its value) per timer, and
#: the 1 s diagnostics timer every node has (``srl_common.diagnostics``).
TIMERS = {
    'extra_finger': [('control_rate', lambda v: 1.0 / v)],
    'planar_xra': [('control_rate', lambda v: 1.0 / v)],
    'panda': [('control_rate', lambda v: 1.0 / v)],
    'vibrotactile_node': [('publish_rate', lambda v: 1.0 / v)],
    'gaze_breath_node': [('watchdog_period', lambda v: v)],
    'ikns_node': [('input_timeout', lambda v: v / 2)],
    'ekns_node': [('input_timeout', lambda v: v / 2)],
    'emg_node': [('input_timeout', lambda v: v / 2), (None, lambda v: 1.0)],  # + its statistics
}
DIAGNOSTICS_PERIOD_S = 1.0


def cpu_seconds(pid: int) -> float:
    """utime + stime of ``pid`` (fields 14 and 15 of /proc/<pid>/stat, after the command name)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS_PER_S


class ClockWatch:
    """Counts ``/clock`` messages (own context and node): every node of the graph handles each one."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.experimental import EventsExecutor
        from rosgraph_msgs.msg import Clock

        self.context = rclpy.Context()
        rclpy.init(args=[], context=self.context)
        self.node = rclpy.create_node('cpu_bench_clock', context=self.context)
        self.received: list[float] = []
        self.node.create_subscription(Clock, '/clock', lambda m: self.received.append(time.monotonic()), 100)
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.05, max(end - time.monotonic(), 0.0)))

    def wait_flowing(self, seconds: float, timeout: float) -> bool:
        """Until ``/clock`` has been flowing for ``seconds``."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.received and time.monotonic() - self.received[0] >= seconds:
                break
            self.executor.spin_once(timeout_sec=0.05)
        return bool(self.received)

    def measure(self, processes: dict[str, int], seconds: float) -> tuple[dict[str, float], float]:
        """CPU of each process over ``seconds`` spun here (% of one core), and the /clock rate (Hz)."""
        before = {label: cpu_seconds(pid) for label, pid in processes.items()}
        start, clocks = time.monotonic(), len(self.received)
        self.spin_for(seconds)
        elapsed = time.monotonic() - start
        after = {label: cpu_seconds(pid) for label, pid in processes.items()}
        percent = {label: 100.0 * (after[label] - before[label]) / elapsed for label in processes}
        return percent, (len(self.received) - clocks) / elapsed

    def parameter(self, node: str, name: str) -> float:
        """The value of ``name`` on the running node ``node`` (its parameter service)."""
        from rclpy.parameter import parameter_value_to_python
        from rclpy.parameter_client import AsyncParameterClient

        client = AsyncParameterClient(self.node, node)
        if not client.wait_for_services(timeout_sec=10.0):
            raise RuntimeError(f'no parameter service of {node}')
        future = client.get_parameters([name])
        self.executor.spin_until_future_complete(future, timeout_sec=10.0)
        if not future.done():
            raise RuntimeError(f'{node} did not answer for {name}')
        return float(parameter_value_to_python(future.result().values[0]))

    def stand_in_spec(self, label: str, executable: str) -> dict:
        """What ``STAND_IN`` needs to copy the node ``label``: its subscriptions and timers."""
        from rclpy.qos import ReliabilityPolicy

        subscriptions = []
        for topic, types in self.node.get_subscriber_names_and_types_by_node(label, '/'):
            if topic == '/clock':
                continue  # the stand-in's own use_sim_time subscribes it
            infos = [i for i in self.node.get_subscriptions_info_by_topic(topic) if i.node_name == label]
            reliable = bool(infos) and infos[0].qos_profile.reliability == ReliabilityPolicy.RELIABLE
            subscriptions.append([topic, types[0], reliable])
        timers = [DIAGNOSTICS_PERIOD_S]
        for name, period in TIMERS[executable]:
            timers.append(period(self.parameter(label, name) if name else 0.0))
        return {'name': f'bare_{label}', 'subscriptions': subscriptions, 'timers': timers}

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def measure_composed(session, graph, logs: Path) -> tuple[float, float]:
    """The same graph composed in one process (``srl_bringup.graph.composed``, one
    EventsExecutor) on the same sessions: its CPU over the same window (% of one core), and the
    /clock rate."""
    from srl_bringup.live.session import PAIRS
    from srl_common.processes import NodeProcess, executable_path

    spec = {'out': str(session.out), 'calibration': {k: str(v) for k, v in session.calibration.items()}}
    log = open(logs / 'composed.log', 'w')
    composed = subprocess.Popen([sys.executable, '-c', COMPOSED, json.dumps(spec)], stdout=log,
                                stderr=subprocess.STDOUT)
    player, watch = None, ClockWatch()
    try:
        player = NodeProcess(
            [str(executable_path('srl_bringup', 'play')), *(str(session.played[p.hmi]) for p in PAIRS),
             '--clock', '--rate', '1', '--quiet', '--wait-subscribers', '60', '--wait-nodes',
             *(n.label for n in graph.nodes)], logs)
        if not watch.wait_flowing(SETTLE_S, timeout=120):
            raise RuntimeError(f'no /clock from the player (composed graph); logs in {logs}')
        percent, clock_hz = watch.measure({'composed': composed.pid}, WINDOW_S)
        if composed.poll() is not None:
            raise RuntimeError(f'the composed graph exited: {(logs / "composed.log").read_text()}')
    finally:
        watch.close()
        if player is not None:
            player.stop()
        composed.send_signal(signal.SIGINT)
        composed.wait(20)
        log.close()
    return percent['composed'], clock_hz


def main() -> None:
    from srl_bringup.graph.runner import GraphRunner
    from srl_bringup.live.session import PAIRS, live_graph, prepare
    from srl_common.processes import NodeProcess, executable_path
    from srl_common.testing import claim_domain_id

    os.environ['ROS_DOMAIN_ID'] = str(claim_domain_id())
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder)
        session = prepare(ROOT / 'bags', out, lambda line: None)
        graph = live_graph(session)
        logs = out / 'logs'
        runner = GraphRunner(graph, logs)
        player, idle, idle_wall, watch, stand_ins = None, None, None, ClockWatch(), []
        try:
            runner.start()
            idle = subprocess.Popen([sys.executable, '-c', 'SIM_TIME = True\n' + IDLE_NODE],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            idle_wall = subprocess.Popen([sys.executable, '-c', 'SIM_TIME = False\n' + IDLE_NODE],
                                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            player = NodeProcess(
                [str(executable_path('srl_bringup', 'play')), *(str(session.played[p.hmi]) for p in PAIRS),
                 '--clock', '--rate', '1', '--quiet', '--wait-subscribers', '60', '--wait-nodes',
                 *(n.label for n in graph.nodes)], logs)
            if not watch.wait_flowing(SETTLE_S, timeout=120):
                raise RuntimeError(f'no /clock from the player; logs in {logs}')
            processes = {node.label: process.process.pid for node, process in runner.processes}
            processes['(play)'] = player.process.pid
            processes['(idle sim-time node)'] = idle.pid
            processes['(idle node, wall time)'] = idle_wall.pid
            alone, clock_hz = watch.measure(processes, WINDOW_S)
            # Second window: the stand-ins beside the graph, on the same traffic.
            specs = [watch.stand_in_spec(node.label, node.executable) for node in graph.nodes]
            stand_ins = [subprocess.Popen([sys.executable, '-c', STAND_IN, json.dumps(spec)],
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                         for spec in specs]
            watch.spin_for(STAND_IN_SETTLE_S)
            for spec, process in zip(specs, stand_ins, strict=True):
                processes[spec['name']] = process.pid
            beside, _ = watch.measure(processes, WINDOW_S)
            if not player.running():
                raise RuntimeError('the sessions ended inside the windows: shorten WINDOW_S')
            dead = runner.exited() or [s for s in stand_ins if s.poll() is not None]
            if dead:
                raise RuntimeError(f'{dead} exited during the run; logs in {logs}')
        finally:
            watch.close()
            for process in [idle, idle_wall, *stand_ins]:
                if process is not None:
                    process.send_signal(signal.SIGINT)
                    process.wait(10)
            if player is not None:
                player.stop()
            runner.stop()
        composed_percent, composed_clock_hz = measure_composed(session, graph, logs)
    labels = [node.label for node in graph.nodes]
    print(f'full_system.yaml, {len(labels)} node processes at rate 1, /clock at {clock_hz:.0f} Hz; two '
          f'{WINDOW_S:g} s windows ({SETTLE_S:g} s after the first /clock): the graph alone, then beside '
          f'its bare rclpy stand-ins; % of one core:')
    print(f'  {"node":<20} {"alone":>7} {"beside":>7} {"bare":>7}')
    for label in sorted(labels, key=lambda name: -alone[name]):
        print(f'  {label:<20} {alone[label]:7.1f} {beside[label]:7.1f} {beside["bare_" + label]:7.1f}')
    for label in ('(play)', '(idle sim-time node)', '(idle node, wall time)'):
        print(f'  {label:<20} {alone[label]:7.1f} {beside[label]:7.1f}')
    total = sum(alone[name] for name in labels)
    bare = sum(beside['bare_' + name] for name in labels)
    print(f'  graph total {total:.1f} % of one core alone (target {TARGET_PERCENT:g} %, ratio '
          f'{total / TARGET_PERCENT:.2f}; in the second window, beside the stand-ins, '
          f'{sum(beside[n] for n in labels):.1f} %); '
          f'the player and the idle node are not counted')
    idle_floor = len(labels) * alone['(idle sim-time node)']
    clock_floor = idle_floor - len(labels) * alone['(idle node, wall time)']
    total_beside = sum(beside[n] for n in labels)
    print(f'  the same graph composed in one process (one EventsExecutor, /clock at '
          f'{composed_clock_hz:.0f} Hz), the same window of the sessions: {composed_percent:.1f} % '
          f'(target ratio {composed_percent / TARGET_PERCENT:.2f})')
    print(f'  floors: {len(labels)} idle sim-time nodes {idle_floor:.1f} % (of which /clock '
          f'{clock_floor:.1f} %: over idle nodes on wall time); {len(labels)} bare '
          f'rclpy stand-ins (the nodes\' subscriptions and timers, empty callbacks) {bare:.1f} % in the '
          f'second window: graph / bare {total_beside / bare:.2f} there, target / bare '
          f'{TARGET_PERCENT / bare:.2f}')
