"""offline == live: the generated session's commands through the offline Panda core and
through the live ``panda`` node (bag played with /clock, use_sim_time) give the same motion."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_share_directory
from geometry_msgs.msg import PoseStamped

from srl_bringup.subjects.vipro import PANDA_OPTIONS, generate_vipro_session, virtual_session
from srl_common import qos
from srl_common.bags import SessionBag
from srl_common.conversions import stamp_to_nanoseconds

PARAMS = Path(get_package_share_directory('sim_robots')) / 'config' / 'panda.yaml'


@pytest.mark.graph
def test_live_panda_on_the_played_session_matches_the_offline_core(ros_node, node_process, tmp_path):
    bag = tmp_path / 'session'
    generate_vipro_session(bag, seed=2, trials=1)
    with SessionBag(bag, topics=['/panda/end_effector']) as offline_bag:
        offline = np.array([(t, m.pose.position.x, m.pose.position.z) for _, t, m in offline_bag.messages()])
    centre = [float(v) for v in virtual_session(seed=2, trials=1).centre_joints]
    live = []
    ros_node.node.create_subscription(
        PoseStamped,
        '/panda/end_effector',
        lambda m: live.append((stamp_to_nanoseconds(m.header.stamp), m.pose.position.x, m.pose.position.z)),
        qos.SENSOR_SUBSCRIPTION,
    )
    node_process(
        'sim_robots',
        'panda',
        params_file=str(PARAMS),
        parameters={
            'use_sim_time': True,
            **PANDA_OPTIONS,  # the generator's Panda core: planar, 25 Hz, 100 Hz integration
            'command_scales': [1.0, 1.0],
            'command_signs': [1.0, 1.0],
            'initial_positions': centre,
        },
        ready=lambda: ros_node.wait_for_subscriber('/srl/command', timeout=0.5),
    )
    # Rate 2: the two-trial session (about 25 s) in half that wall time; the node runs on the
    # bag's /clock.
    player = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'srl_bringup',
            'play',
            str(bag),
            '--topics',
            '/srl/command',
            '--clock',
            '--rate',
            '2',
            '--quiet',
            '--wait-subscribers',
            '10',
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert ros_node.spin_until(lambda: player.poll() is not None, timeout=90)
    assert player.returncode == 0, player.communicate()[1]
    ros_node.spin_for(0.3)
    live_array = np.array([s for s in live if s[0] >= offline[0, 0]])
    assert len(live_array) > 100, len(live)
    inside = live_array[live_array[:, 0] <= offline[-1, 0]]
    for axis in (1, 2):
        reference = np.interp(inside[:, 0], offline[:, 0], offline[:, axis])
        # Tolerance: a command reaches the live node up to one /clock step (20 ms of bag time at
        # rate 2) later than offline; at the move's peak speed (< 0.2 m/s) that is < 4 mm.
        assert np.abs(inside[:, axis] - reference).max() < 0.008
    # Where the robot rests (target reached, centre again), both agree to 0.5 mm.
    end = inside[-1]
    assert abs(end[1] - offline[-1, 1]) < 5e-4 and abs(end[2] - offline[-1, 2]) < 5e-4
