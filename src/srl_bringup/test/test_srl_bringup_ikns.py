"""The IKNS virtual subject: generator, calibrate, the offline ikns core, the node in a graph."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_share_directory

from srl_bringup.__main__ import main as umbrella_main
from srl_bringup.subjects.ikns import (
    DROPOUT_S,
    GAP_S,
    JOINT_TOPIC,
    PHASE_TOPIC,
    RATE,
    SWIVEL_TOPIC,
    generate_ikns_session,
    ikns_session_messages,
)
from srl_common import qos
from srl_common.bags import SessionBag, write_bag
from srl_common.conversions import stamp_to_nanoseconds
from srl_common.offline import run_offline
from srl_interfaces.msg import SrlCommand

IKNS_PARAMS = Path(get_package_share_directory('ikns_node')) / 'config' / 'ikns.yaml'


@pytest.fixture(scope='module')
def calibrated(tmp_path_factory):
    folder = tmp_path_factory.mktemp('ikns')
    generate_ikns_session(folder / 'session')
    code = umbrella_main(['calibrate', 'ikns', str(folder / 'session'), str(folder / 'ikns.npz')])
    assert code == 0
    return folder


def test_the_session_marks_ten_points_and_holds_a_dropout():
    messages = ikns_session_messages(seed=3)
    markers = [m for topic, _, _, m in messages if topic == PHASE_TOPIC]
    assert [(m.index, m.event) for m in markers] == [(i, e) for i in range(10) for e in (0, 1)]
    assert {m.hmi for m in markers} == {'ikns'} and {m.phase for m in markers} == {'point'}
    joints = np.array([t for topic, _, t, _ in messages if topic == JOINT_TOPIC])
    gaps = np.diff(joints) * 1e-9
    # GAP_S after each of the 10 points (the last before the trial), one dropout in the trial,
    # otherwise the sensor period.
    long = np.sort(gaps[gaps > 1.5 / RATE])
    assert np.allclose(long[1:], GAP_S + 1 / RATE) and len(long) == 11
    assert np.isclose(long[0], DROPOUT_S[1] - DROPOUT_S[0] + 1 / RATE, atol=1.5 / RATE)
    assert np.allclose(gaps[gaps <= 1.5 / RATE], 1 / RATE)


def test_the_ikns_generator_is_deterministic_per_seed():
    first, second, other = (ikns_session_messages(seed=s) for s in (1, 1, 2))
    position = [m.position for topic, _, _, m in first if topic == JOINT_TOPIC]
    assert np.array_equal(position, [m.position for topic, _, _, m in second if topic == JOINT_TOPIC])
    assert not np.array_equal(position, [m.position for topic, _, _, m in other if topic == JOINT_TOPIC])


def test_offline_ikns_commands_follow_the_true_swivel(calibrated, tmp_path):
    run_offline(calibrated / 'session', tmp_path / 'out', ['ikns'],
                {'ikns': {'calibration_file': str(calibrated / 'ikns.npz'), 'output_mapping': 'radius'}})
    with SessionBag(tmp_path / 'out', topics=['/srl/command', SWIVEL_TOPIC]) as bag:
        rows = list(bag.messages())
    swivel = np.array([(t, m.data) for topic, t, m in rows if topic == SWIVEL_TOPIC])
    commands = np.array([(stamp_to_nanoseconds(m.header.stamp), m.values[0], m.valid)
                         for topic, _, m in rows if topic == '/srl/command'])
    # Every joint state decoded; the only holds are the stale-input timer's, one per 1 s gap
    # between points (10) and possibly one in the trial's 0.3 s dropout, as the node sends them.
    holds = ~commands[:, 2].astype(bool)
    assert 10 <= holds.sum() <= 11 and (commands[holds, 1] == 0.0).all()
    commands = commands[~holds]
    trial = commands[commands[:, 0] >= swivel[0, 0] - 1]
    assert len(trial) == len(swivel) - round((DROPOUT_S[1] - DROPOUT_S[0]) * RATE)
    truth = np.interp(trial[:, 0], swivel[:, 0], swivel[:, 1])
    # Eq. 2 is linear in q along the calibrated null-space direction: c tracks the swivel.
    assert abs(np.corrcoef(truth, trial[:, 1])[0, 1]) > 0.95
    assert trial[:, 1].max() - trial[:, 1].min() > 0.2


def test_calibrate_refuses_a_corrupt_bag_in_one_line(tmp_path):
    bag = tmp_path / 'bad'
    bag.mkdir()
    (bag / 'metadata.yaml').write_text('not: [a bag')
    result = subprocess.run([sys.executable, '-m', 'srl_bringup', 'calibrate', 'ikns', str(bag),
                             str(tmp_path / 'x.npz')], capture_output=True, text=True, timeout=300)
    assert result.returncode == 1
    assert result.stderr.count('\n') == 1 and result.stderr.startswith('calibrate: ')
    assert 'Traceback' not in result.stderr


@pytest.mark.graph
def test_the_ikns_node_decodes_the_played_trial(calibrated, ros_node, node_process, tmp_path):
    """Smoke test of the executable in a graph (offline == live is tested in-process in
    ikns_node's tests): it starts, decodes the played trial, and exits 0 on SIGINT (teardown)."""
    with SessionBag(calibrated / 'session', topics=[JOINT_TOPIC, SWIVEL_TOPIC]) as bag:
        rows = list(bag.messages())
    trial_begin = next(t for topic, t, _ in rows if topic == SWIVEL_TOPIC)
    joints = [(JOINT_TOPIC, 'sensor_msgs/msg/JointState', t, m) for topic, t, m in rows
              if topic == JOINT_TOPIC and t >= trial_begin][:100]
    write_bag(tmp_path / 'trial', joints)
    live = []
    ros_node.node.create_subscription(SrlCommand, '/srl/command', live.append, qos.COMMAND)
    node_process('ikns_node', 'ikns_node', params_file=str(IKNS_PARAMS),
                 parameters={'calibration_file': str(calibrated / 'ikns.npz'), 'output_mapping': 'radius'},
                 ready=lambda: ros_node.wait_for_subscriber('/human/joint_states', timeout=0.5))
    assert ros_node.spin_until(lambda: ros_node.node.count_publishers('/srl/command') > 0, timeout=60)
    player = subprocess.Popen([sys.executable, '-m', 'srl_bringup', 'play', str(tmp_path / 'trial'),
                               '--rate', '1', '--quiet', '--wait-subscribers', '60'],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert ros_node.spin_until(lambda: player.poll() is not None, timeout=120)
    assert player.returncode == 0, player.communicate()[1]
    assert ros_node.spin_until(lambda: any(m.valid for m in live), timeout=30)
    assert {m.source for m in live} == {'ikns'} and all(0.0 <= m.values[0] <= 1.0 for m in live)

