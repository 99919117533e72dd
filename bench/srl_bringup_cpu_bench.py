"""srl_bringup: CPU use of the full demo graph at nominal rates (target: < 30 % of one core, issue 17).

Starts ``graphs/full_system.yaml`` as the demo does (``srl_bringup.live.session``: calibration
files, ``use_sim_time``, every node its own process) and plays the bundled sessions merged on
one ``/clock`` at rate 1 (their nominal rates: joint states 100 Hz, belt and EMG 16 blocks/s,
gaze rays 20 Hz, ...). Over a steady window (``WINDOW_S``, starting ``SETTLE_S`` after the first
``/clock``: every decoder is decoding by then) it reads utime + stime of each node process
from ``/proc/<pid>/stat`` and prints each node's and the graph's total CPU as % of one core
(the player, not a node of the graph, on its own line). A bare rclpy node on ``use_sim_time``
that does nothing else (``IDLE_NODE``) runs beside them: its CPU is the floor every node of the
graph pays for the ``/clock`` it receives (the player sends one at 100 Hz and one before every
message).
"""

from __future__ import annotations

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
WINDOW_S = 30.0
TICKS_PER_S = os.sysconf('SC_CLK_TCK')
IDLE_NODE = """
import rclpy
from rclpy.parameter import Parameter
from rclpy.experimental import EventsExecutor
from srl_common.node_main import spin
rclpy.init()
node = rclpy.create_node('cpu_bench_idle', parameter_overrides=[Parameter('use_sim_time', value=True)])
executor = EventsExecutor()
executor.add_node(node)
try:
    spin(executor)
except KeyboardInterrupt:
    pass
"""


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

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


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
        player, idle, watch = None, None, ClockWatch()
        try:
            runner.start()
            idle = subprocess.Popen([sys.executable, '-c', IDLE_NODE], stdout=subprocess.DEVNULL,
                                    stderr=subprocess.DEVNULL)
            player = NodeProcess(
                [str(executable_path('srl_bringup', 'play')), *(str(session.played[p.hmi]) for p in PAIRS),
                 '--clock', '--rate', '1', '--quiet', '--wait-subscribers', '60', '--wait-nodes',
                 *(n.label for n in graph.nodes)], logs)
            if not watch.wait_flowing(SETTLE_S, timeout=120):
                raise RuntimeError(f'no /clock from the player; logs in {logs}')
            processes = {node.label: process.process.pid for node, process in runner.processes}
            processes['(play)'] = player.process.pid
            processes['(idle sim-time node)'] = idle.pid
            before = {label: cpu_seconds(pid) for label, pid in processes.items()}
            start = time.monotonic()
            clocks = len(watch.received)
            watch.spin_for(WINDOW_S)
            elapsed = time.monotonic() - start
            clock_hz = (len(watch.received) - clocks) / elapsed
            after = {label: cpu_seconds(pid) for label, pid in processes.items()}
            if not player.running():
                raise RuntimeError('the sessions ended inside the window: shorten WINDOW_S')
            dead = runner.exited()
            if dead:
                raise RuntimeError(f'{[n.label for n, _ in dead]} exited during the run; logs in {logs}')
        finally:
            watch.close()
            if idle is not None:
                idle.send_signal(signal.SIGINT)
                idle.wait(10)
            if player is not None:
                player.stop()
            runner.stop()
    percent = {label: 100.0 * (after[label] - before[label]) / elapsed for label in processes}
    print(f'full_system.yaml, {len(graph.nodes)} node processes, {elapsed:.1f} s window at rate 1 '
          f'({SETTLE_S:g} s after the first /clock; /clock at {clock_hz:.0f} Hz), % of one core:')
    for label, value in sorted(percent.items(), key=lambda item: -item[1]):
        print(f'  {label:<24} {value:6.1f} %')
    total = sum(v for k, v in percent.items() if not k.startswith('('))
    floor = len(graph.nodes) * percent['(idle sim-time node)']
    print(f'  graph total {total:.1f} % of one core (target {TARGET_PERCENT:g} %, ratio '
          f'{total / TARGET_PERCENT:.2f}); the player and the idle node are not counted; '
          f'/clock floor of {len(graph.nodes)} nodes: {floor:.1f} %')
