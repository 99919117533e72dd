"""Live decoders on a played bag (/clock, ``use_sim_time``): smoke tests of the gaze/breath and
HD-EMG nodes as processes (their exact offline == live tests run in one process, in their
packages)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_share_directory
from rclpy.qos import QoSProfile, ReliabilityPolicy

from srl_bringup.__main__ import main as umbrella_main
from srl_common.bags import SessionBag, write_bag
from srl_common.conversions import command_arrays, stamp_to_nanoseconds
from srl_interfaces.msg import BreathingState, SrlCommand

BAGS = Path(__file__).resolve().parents[3] / 'bags'
GAZE_BREATH_TOPICS = ['/breath/belt', '/gaze/ray', '/gaze/targets', '/srl/calibration/phase']


def share(package: str, name: str) -> str:
    return str(Path(get_package_share_directory(package)) / 'config' / name)


def slice_bag(source: Path, target: Path, topics: list[str], end_s: float, begin_s: float = 0.0) -> None:
    """``topics`` of ``source`` from ``begin_s`` to ``end_s`` after its start, CDR bytes unchanged."""
    with SessionBag(source, topics=topics) as bag:
        begin, end = (bag.start_ns + round(s * 1e9) for s in (begin_s, end_s))
        write_bag(target, [(c.topic, c.msgtype, t, raw) for c, t, raw in bag.raw_messages()
                           if begin <= t <= end])


def play(ros_node, bag: Path, rate: float) -> None:
    player = subprocess.Popen(
        [sys.executable, '-m', 'srl_bringup', 'play', str(bag), '--clock', '--rate', str(rate), '--quiet',
         '--wait-subscribers', '60'],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert ros_node.spin_until(lambda: player.poll() is not None, timeout=120)
    assert player.returncode == 0, player.communicate()[1]


#: Deep and reliable, so that the test itself loses nothing the node published.
RECORDER = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)


def record(ros_node, msg_type, topic: str) -> dict[int, object]:
    """Messages on ``topic`` by header stamp (a later one of the same stamp replaces it)."""
    received: dict[int, object] = {}
    ros_node.node.create_subscription(
        msg_type, topic, lambda m: received.__setitem__(stamp_to_nanoseconds(m.header.stamp), m), RECORDER)
    return received


def offline_messages(bag: Path, topic: str) -> dict[int, object]:
    with SessionBag(bag, topics=[topic]) as reader:
        return {stamp_to_nanoseconds(m.header.stamp): m for _, _, m in reader.messages()}


@pytest.mark.graph
def test_live_gaze_breath_node_and_xra_run_on_the_played_session(ros_node, node_process, tmp_path):
    """A smoke test: the nodes start, the played session flows through them (states and
    well-formed commands), and they exit 0 on SIGINT (the fixture). offline == live is tested in
    process, message for message (gaze_breath_node's test_gaze_breath_offline_live)."""
    live_commands = record(ros_node, SrlCommand, '/srl/command')
    live_states = record(ros_node, BreathingState, '/breath/state')
    node_process('sim_robots', 'planar_xra', params_file=share('sim_robots', 'planar_xra.yaml'),
                 parameters={'use_sim_time': True})
    node_process('gaze_breath_node', 'gaze_breath_node',
                 params_file=share('gaze_breath_node', 'gaze_breath.yaml'), parameters={'use_sim_time': True},
                 remappings={'robot/end_effector': '/planar_xra/end_effector'})
    # Baseline (0.5..24.5 s) and the first UR trial (25..35 s).
    slice_bag(BAGS / 'gaze_breath_session', tmp_path / 'session', GAZE_BREATH_TOPICS, 35.0)
    node = ros_node.node
    assert ros_node.spin_until(lambda: node.count_subscribers('/breath/belt') > 0
                               and node.count_publishers('/srl/command') > 0
                               and node.count_publishers('/breath/state') > 0, timeout=60)
    play(ros_node, tmp_path / 'session', rate=4)
    assert ros_node.spin_until(lambda: len(live_states) > 100 and len(live_commands) > 100, timeout=30.0)
    for command in live_commands.values():
        command_arrays(command)  # well-formed, finite, in range
        assert command.source == SrlCommand.SOURCE_GAZE_BREATH


@pytest.mark.graph
def test_live_emg_node_decodes_the_played_reaching_segment(ros_node, node_process, tmp_path):
    """A smoke test: the node (use_sim_time) answers a played bag with valid commands stamped
    from the bag. offline == live for the EMG decoder is exact and in one process:
    emg_node/test/test_emg_offline_live.py."""
    assert umbrella_main(['generate', str(tmp_path / 'emg'), '--session', 'emg', '--short']) == 0
    assert umbrella_main(['calibrate', 'emg', str(tmp_path / 'emg'), str(tmp_path / 'emg.npz')]) == 0
    live = record(ros_node, SrlCommand, '/srl/command')
    node_process('emg_node', 'emg_node', params_file=share('emg_node', 'emg.yaml'),
                 parameters={'use_sim_time': True, 'calibration_file': str(tmp_path / 'emg.npz')})
    with SessionBag(tmp_path / 'emg', topics=['/emg/reach/target']) as bag:
        reach_s = (next(t for _, t, _ in bag.raw_messages()) - bag.start_ns) * 1e-9
    slice_bag(tmp_path / 'emg', tmp_path / 'reach', ['/emg/raw'], reach_s + 2.0, reach_s)
    with SessionBag(tmp_path / 'reach') as bag:
        stamps = {stamp_to_nanoseconds(m.header.stamp) for _, _, m in bag.messages()}
    node = ros_node.node
    assert ros_node.spin_until(lambda: node.count_subscribers('/emg/raw') > 0
                               and node.count_publishers('/srl/command') > 0, timeout=60)
    play(ros_node, tmp_path / 'reach', rate=1)
    assert ros_node.spin_until(lambda: any(c.valid for c in live.values()), timeout=30)
    valid = [c for c in live.values() if c.valid]
    assert all(list(c.dof_names) == ['dof1', 'dof2'] and np.all(np.abs(c.values) <= 1.0) for c in valid)
    # A command carries the stamp of its block's newest sample: inside the played span.
    assert min(live) >= min(stamps) and max(live) <= max(stamps) + 10**9
