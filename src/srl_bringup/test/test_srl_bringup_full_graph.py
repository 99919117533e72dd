"""The full-system graph file: each HMI drives its own robot; the graph starts and stops cleanly."""

import subprocess
import sys
from pathlib import Path

import pytest

from srl_bringup.graph.runner import load_graph

FULL = Path(__file__).resolve().parents[1] / 'graphs' / 'full_system.yaml'
PAIRS = {'ikns_node': 'extra_finger', 'gaze_breath_node': 'planar_xra', 'emg_node': 'panda',
         'ekns_node': 'pouring_panda'}


def test_each_decoder_shares_its_command_topic_with_its_robot_only():
    nodes = {n.name: n for n in load_graph(FULL).nodes}
    topics = {name: node.remappings.get('srl/command') for name, node in nodes.items()}
    for decoder, robot in PAIRS.items():
        assert topics[decoder] and topics[decoder] == topics[robot]
        sharing = [name for name, topic in topics.items() if topic == topics[decoder]]
        assert sorted(sharing) == sorted([decoder, robot])
    assert nodes['gaze_breath_node'].remappings['robot/end_effector'] == '/planar_xra/end_effector'
    assert nodes['vibrotactile_node'].remappings['robot/end_effector'] == '/panda/end_effector'
    # The chest display shows the planar XRA: its joints (the tactor from the extension) and its
    # contacts, on its own display topic, without ViPro motors.
    display = nodes['chest_display']
    assert (display.package, display.executable) == ('vibrotactile_node', 'vibrotactile_node')
    assert {display.remappings[f'robot/{t}'] for t in ('joint_states', 'contacts')} == {
        '/planar_xra/joint_states', '/planar_xra/contacts'}
    assert display.parameters['tactor_joint'] == 'xra_extension'
    assert display.parameters['publish_vipro'] is False
    assert display.remappings['feedback/haptic_display'] == '/chest_display/haptic_display'
    # EKNS: the foot decoder (ikns_node's ekns_node) with the velocity mapping, on the second Panda.
    assert nodes['ekns_node'].executable == 'ekns_node'
    assert nodes['ekns_node'].parameters['output_mapping'] == 'velocity'
    assert nodes['pouring_panda'].executable == 'panda' and not nodes['pouring_panda'].params_files


@pytest.mark.graph
def test_the_full_graph_starts_its_ten_nodes_and_stops_them_cleanly(tmp_path):
    # SIGINT after 8 s: whether a node is still starting or already spinning then, it exits 0
    # (a Ctrl-C during start-up is handled too: srl_common.entry, test_entry.py).
    result = subprocess.run(
        [sys.executable, '-m', 'srl_bringup', 'graph', str(FULL), '--duration', '8', '--logs',
         str(tmp_path / 'logs')],
        capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert 'started 10 nodes' in result.stderr
    assert 'every node exited with 0' in result.stderr
