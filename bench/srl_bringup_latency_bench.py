"""srl_bringup: live sensor -> command latency of each decoder process against a bare rclpy stand-in.

Three HMI pairs of ``graphs/full_system.yaml``. For each, in the same run and alternated
(``ORDER``: a drift of the machine's load falls on both sides alike), a
probe node in this process publishes the pair's sensor messages at their nominal rate and
takes the time (monotonic clock, at the probe's callback) from publishing a message to
receiving the command it caused, matched by stamp (a decoder stamps its command with the
newest sample it decoded, the stand-in with the input's stamp: the input is the one whose span
holds that stamp):

- project: the decoder's entry of the full-system graph alone, run by
  ``python -m srl_bringup graph FILE`` as its own process;
- bare: ``bench/bare_standin.py``, the same topics, message types and QoS in a bare rclpy
  node that reads the input as a buffer and publishes one ``SrlCommand`` stamped with the
  input's stamp (no lifecycle, parameters, diagnostics or decoding).

Pairs, at their sources' nominal rates (the stamps follow the send times: a block's first
sample is one block span before it is sent, as a live device stamps it):

- IKNS: ``/human/joint_states`` (the bundled IKNS trial, 100 Hz, stamped now) -> ``ikns_node``
  (calibrated from ``bags/ikns_session``) -> ``/srl/command/ikns``;
- gaze/breath: ``/breath/belt`` (32-sample blocks of the bundled session, 512 Hz: 16 blocks/s)
  -> ``gaze_breath_node`` -> ``/srl/command/gaze_breath``;
- HD-EMG: ``/emg/raw`` (192 channels x 128 samples, 196 kB a block, 2048 Hz: 16 blocks/s, from a
  generated short session) -> ``emg_node`` (calibrated on it) -> ``/srl/command/emg``.

Printed per pair and side: p50 and p99, commands expected vs matched (every input causes one
command in both), and the project / bare ratios of p50 and p99 (target: p99 ratio <= 1.5,
issue 17). The machine is shared: compare figures of one run only.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
import yaml
from stats import summary

ROOT = Path(__file__).resolve().parents[1]
FULL_GRAPH = ROOT / 'src' / 'srl_bringup' / 'graphs' / 'full_system.yaml'
STANDIN = Path(__file__).resolve().parent / 'bare_standin.py'
TARGET_P99_RATIO = 1.5
WARMUP = 10
#: Each side runs three times per pair, alternated so that a drift of the load falls on both.
ORDER = ('bare', 'project', 'project', 'bare', 'bare', 'project')


class Case(NamedTuple):
    name: str
    decoder: str
    input_topic: str
    input_type: type
    input_kind: str  # bare_standin's kind: joint_state | sample_block
    messages: list  # rclpy messages, restamped per send by ``stamp``
    span_ns: int  # the time a message covers (0: a joint state, stamped now)
    rate_hz: float
    count: int  # messages per round after the warm-up
    parameters: dict

    @property
    def command_topic(self) -> str:
        return f'/srl/command/{self.name}'


def bag_messages(path: Path, topic: str, msg_type: type, start: int = 0, count: int = 400) -> list:
    from rclpy.serialization import deserialize_message

    from srl_common.bags import SessionBag

    with SessionBag(path, topics=[topic]) as bag:
        raw = [data for _, _, data in bag.raw_messages()]
    return [deserialize_message(data, msg_type) for data in raw[start:start + count]]


def make_cases(work: Path) -> list[Case]:
    from sensor_msgs.msg import JointState

    from srl_bringup.__main__ import main as umbrella_main
    from srl_interfaces.msg import SampleBlock

    quiet = open(os.devnull, 'w')
    stdout, sys.stdout = sys.stdout, quiet
    try:
        ikns_bag = ROOT / 'bags' / 'ikns_session'
        assert umbrella_main(['calibrate', 'ikns', str(ikns_bag), str(work / 'ikns.npz')]) == 0
        assert umbrella_main(['generate', str(work / 'emg'), '--session', 'emg', '--short']) == 0
        assert umbrella_main(['calibrate', 'emg', str(work / 'emg'), str(work / 'emg.npz')]) == 0
    finally:
        sys.stdout = stdout
        quiet.close()
    joints = bag_messages(ROOT / 'bags' / 'ikns_session', '/human/joint_states', JointState, start=2600)
    belt = bag_messages(ROOT / 'bags' / 'gaze_breath_session', '/breath/belt', SampleBlock, start=400)
    emg = bag_messages(work / 'emg', '/emg/raw', SampleBlock, start=200, count=140)
    return [
        Case('ikns', 'ikns_node', '/human/joint_states', JointState, 'joint_state', joints, 0, 100.0, 300,
             {'calibration_file': str(work / 'ikns.npz')}),
        Case('gaze_breath', 'gaze_breath_node', '/breath/belt', SampleBlock, 'sample_block', belt,
             round(32 / 512 * 1e9), 16.0, 150, {}),
        Case('emg', 'emg_node', '/emg/raw', SampleBlock, 'sample_block', emg, round(128 / 2048 * 1e9), 16.0,
             150, {'calibration_file': str(work / 'emg.npz')}),
    ]


def write_case_graph(case: Case, path: Path) -> Path:
    """The decoder's entry of the full-system graph, with the case's parameters."""
    nodes = {n['name']: n for n in yaml.safe_load(FULL_GRAPH.read_text())['nodes']}
    decoder = dict(nodes[case.decoder])
    decoder['parameters'] = {**decoder.get('parameters', {}), **case.parameters}
    decoder['params_files'] = [p if p.startswith('pkg://') else str(FULL_GRAPH.parent / p)
                               for p in decoder.get('params_files', [])]
    path.write_text(yaml.safe_dump({'description': f'latency bench: {case.name}', 'nodes': [decoder]}))
    return path


class Probe:
    """Publishes a case's inputs and stamps the commands that come back (own context, EventsExecutor)."""

    def __init__(self, context, case: Case, label: str) -> None:
        import rclpy
        from rclpy.experimental import EventsExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        from srl_common import qos
        from srl_common.conversions import stamp_to_nanoseconds
        from srl_interfaces.msg import SrlCommand

        self.case = case
        self.node = rclpy.create_node(f'latency_probe_{case.name}_{label}', context=context)
        self.executor = EventsExecutor(context=context)
        self.executor.add_node(self.node)
        self.publisher = self.node.create_publisher(case.input_type, case.input_topic, qos.SENSOR_PUBLICATION)
        deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.commands: list[tuple[int, int]] = []  # (receipt ns, command stamp ns)
        self.node.create_subscription(
            SrlCommand, case.command_topic,
            lambda m: self.commands.append((time.monotonic_ns(), stamp_to_nanoseconds(m.header.stamp))), deep)

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not predicate() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)
        return predicate()

    def ready(self) -> bool:
        return (self.publisher.get_subscription_count() > 0
                and self.node.count_publishers(self.case.command_topic) > 0)

    def run(self) -> tuple[np.ndarray, int]:
        """Send ``WARMUP`` + ``count`` messages at the nominal rate; latencies (s) of the matched
        commands after the warm-up, and how many of those inputs were sent."""
        from srl_common.conversions import set_stamp

        case = self.case
        period_ns = round(1e9 / case.rate_hz)
        total = WARMUP + case.count
        sent_stamp, sent_time = np.zeros(total, dtype=np.int64), np.zeros(total, dtype=np.int64)
        clock = self.node.get_clock()
        # Blocks: evenly spaced stamps (the decoders check a stream's continuity), the first
        # sample one span before the send; joint states: stamped at the send.
        base_ns = clock.now().nanoseconds - case.span_ns + period_ns
        start = time.monotonic_ns() + period_ns
        for index in range(total):
            due = start + index * period_ns
            while (remaining := due - time.monotonic_ns()) > 0:
                self.executor.spin_once(timeout_sec=min(remaining * 1e-9, 0.002))
            msg = case.messages[index % len(case.messages)]
            if case.span_ns:
                stamp = base_ns + index * case.span_ns
                msg.sequence = index + 1
            else:
                stamp = clock.now().nanoseconds
            set_stamp(msg.header.stamp, stamp)
            sent_stamp[index] = stamp
            sent_time[index] = time.monotonic_ns()
            self.publisher.publish(msg)
        self.spin_until(lambda: False, 0.5)
        return self.latencies(sent_stamp, sent_time), case.count

    def latencies(self, sent_stamp: np.ndarray, sent_time: np.ndarray) -> np.ndarray:
        latency, seen = [], set()
        for receipt, stamp in self.commands:
            index = int(np.searchsorted(sent_stamp, stamp, side='right')) - 1
            if index < WARMUP or index in seen:
                continue  # warm-up, a hold before the first input, or a second command per input
            seen.add(index)
            latency.append(receipt - sent_time[index])
        return np.array(latency) * 1e-9

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def side_command(case: Case, side: str, graph: Path, logs: Path) -> list[str]:
    if side == 'bare':
        return [sys.executable, str(STANDIN), case.input_kind, case.input_topic, case.command_topic,
                case.name]
    return [sys.executable, '-m', 'srl_bringup', 'graph', str(graph), '--logs', str(logs)]


def run_round(context, case: Case, side: str, graph: Path, logs: Path, index: int) -> tuple[np.ndarray, int]:
    process = subprocess.Popen(side_command(case, side, graph, logs), stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True, cwd=logs.parent)
    probe = Probe(context, case, f'{side}_{index}')
    try:
        if not probe.spin_until(probe.ready, timeout=60):
            raise RuntimeError(f'{case.name} ({side}): did not come up ({process.poll()})')
        probe.spin_until(lambda: False, 1.0)  # the decoder activates and discovery settles
        probe.commands.clear()
        return probe.run()
    finally:
        probe.close()
        process.send_signal(signal.SIGINT)
        try:
            process.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.communicate()


def main() -> None:
    import rclpy

    from srl_common.testing import claim_domain_id

    # An isolated domain (the test harness's lock), inherited by the processes.
    os.environ['ROS_DOMAIN_ID'] = str(claim_domain_id())
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    context = rclpy.Context()
    rclpy.init(args=[], context=context)
    try:
        with tempfile.TemporaryDirectory() as folder:
            work = Path(folder)
            (work / 'logs').mkdir()
            ratios = []
            for case in make_cases(work):
                graph = write_case_graph(case, work / f'{case.name}.yaml')
                latencies = {'bare': [], 'project': []}
                sent = {'bare': 0, 'project': 0}
                for index, side in enumerate(ORDER):
                    latency, expected = run_round(context, case, side, graph, work / 'logs', index)
                    latencies[side].append(latency)
                    sent[side] += expected
                print(f'{case.name}: {case.input_topic} -> {case.command_topic} at {case.rate_hz:g} Hz')
                p = {}
                for side in ('bare', 'project'):
                    values = np.concatenate(latencies[side])
                    p[side] = (np.median(values), np.percentile(values, 99)) if values.size else (np.nan,) * 2
                    print(summary(f'  {side}: {values.size} of {sent[side]} commands matched, '
                                  f'{sent[side] - values.size} lost', values))
                ratio = (p['project'][0] / p['bare'][0], p['project'][1] / p['bare'][1])
                ratios.append((case.name, *ratio))
                print(f'  project / bare: p50 ratio {ratio[0]:.2f}, p99 ratio {ratio[1]:.2f} '
                      f'(target p99 ratio <= {TARGET_P99_RATIO:g})')
            print('summary: ' + '; '.join(f'{n} p50 {a:.2f} p99 {b:.2f}' for n, a, b in ratios))
    finally:
        rclpy.try_shutdown(context=context)


if __name__ == '__main__':
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    main()
