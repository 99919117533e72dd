"""srl_bringup: CPU use of the full demo graph at nominal rates (target: < 30 % of one core, issue 17).

Starts ``graphs/full_system.yaml`` as the demo does (``srl_bringup.live.session``: calibration
files, ``use_sim_time``, every node its own process) and plays the bundled sessions merged on
one ``/clock`` at rate 1 (their nominal rates: joint states 100 Hz, belt and EMG 16 blocks/s,
gaze rays 20 Hz, ...). Over a steady window (``WINDOW_S``, starting ``SETTLE_S`` after the first
``/clock``: every decoder is decoding by then) it reads utime + stime of each node process
from ``/proc/<pid>/stat`` and prints each node's and the graph's total CPU as % of one core
(the player, not a node of the graph, on its own line).
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_PERCENT = 30.0
SETTLE_S = 8.0
WINDOW_S = 30.0
TICKS_PER_S = os.sysconf('SC_CLK_TCK')


def cpu_seconds(pid: int) -> float:
    """utime + stime of ``pid`` (fields 14 and 15 of /proc/<pid>/stat, after the command name)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS_PER_S


def wait_for_clock(seconds: float, timeout: float) -> bool:
    """Block until ``/clock`` has been flowing for ``seconds`` (own context and node)."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rosgraph_msgs.msg import Clock

    context = rclpy.Context()
    rclpy.init(args=[], context=context)
    node = rclpy.create_node('cpu_bench_clock', context=context)
    first = []
    node.create_subscription(Clock, '/clock', lambda m: first or first.append(time.monotonic()), 10)
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline and not (first and time.monotonic() - first[0] >= seconds):
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return bool(first)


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
        player = None
        try:
            runner.start()
            player = NodeProcess(
                [str(executable_path('srl_bringup', 'play')), *(str(session.played[p.hmi]) for p in PAIRS),
                 '--clock', '--rate', '1', '--quiet', '--wait-subscribers', '60', '--wait-nodes',
                 *(n.label for n in graph.nodes)], logs)
            if not wait_for_clock(SETTLE_S, timeout=120):
                raise RuntimeError(f'no /clock from the player; logs in {logs}')
            processes = {node.label: process.process.pid for node, process in runner.processes}
            processes['(play)'] = player.process.pid
            before = {label: cpu_seconds(pid) for label, pid in processes.items()}
            start = time.monotonic()
            time.sleep(WINDOW_S)
            elapsed = time.monotonic() - start
            after = {label: cpu_seconds(pid) for label, pid in processes.items()}
            if not player.running():
                raise RuntimeError('the sessions ended inside the window: shorten WINDOW_S')
            dead = runner.exited()
            if dead:
                raise RuntimeError(f'{[n.label for n, _ in dead]} exited during the run; logs in {logs}')
        finally:
            if player is not None:
                player.stop()
            runner.stop()
    percent = {label: 100.0 * (after[label] - before[label]) / elapsed for label in processes}
    print(f'full_system.yaml, {len(graph.nodes)} node processes, {elapsed:.1f} s window at rate 1 '
          f'({SETTLE_S:g} s after the first /clock), % of one core:')
    for label, value in sorted(percent.items(), key=lambda item: -item[1]):
        print(f'  {label:<24} {value:6.1f} %')
    total = sum(v for k, v in percent.items() if k != '(play)')
    print(f'  graph total {total:.1f} % of one core (target {TARGET_PERCENT:g} %, ratio '
          f'{total / TARGET_PERCENT:.2f}); the player is not counted')
