"""The live ``panda`` node (a process, ``use_sim_time``) on a played ViPro session (/clock):
a smoke test. The node starts, the session's commands move it the way the offline Panda core
moved it, its messages are well formed and stamped from the bag, and it exits 0 on SIGINT
(the fixture). offline == live for the Panda is exact and in one process, message for
message: sim_robots/test/test_sim_robots_offline_live.py (a comparison of paths here would
depend on how late the process gets each /clock step, i.e. on the machine's load)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_share_directory
from geometry_msgs.msg import PoseStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from srl_bringup.subjects.vipro import PANDA_OPTIONS, generate_vipro_session, virtual_session
from srl_common.bags import SessionBag
from srl_common.conversions import stamp_to_nanoseconds

PARAMS = Path(get_package_share_directory('sim_robots')) / 'config' / 'panda.yaml'
#: Deep and reliable, so that the test itself loses nothing the node published.
RECORDER = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)


@pytest.mark.graph
def test_live_panda_moves_on_the_played_session_as_the_offline_core_did(ros_node, node_process, tmp_path):
    bag = tmp_path / 'session'
    generate_vipro_session(bag, seed=2, trials=1)
    with SessionBag(bag, topics=['/panda/end_effector']) as offline_bag:
        offline = np.array([(m.pose.position.x, m.pose.position.y, m.pose.position.z)
                            for _, _, m in offline_bag.messages()])
        span = offline_bag.start_ns, offline_bag.end_ns
    centre = [float(v) for v in virtual_session(seed=2, trials=1).centre_joints]
    poses, joints = [], []
    ros_node.node.create_subscription(PoseStamped, '/panda/end_effector', poses.append, RECORDER)
    ros_node.node.create_subscription(JointState, '/panda/joint_states', joints.append, RECORDER)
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
        [sys.executable, '-m', 'srl_bringup', 'play', str(bag), '--topics', '/srl/command', '--clock',
         '--rate', '2', '--quiet', '--wait-subscribers', '10'],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert ros_node.spin_until(lambda: player.poll() is not None, timeout=90)
    assert player.returncode == 0, player.communicate()[1]
    ros_node.spin_for(0.3)
    assert len(poses) > 100 and len(joints) > 100, (len(poses), len(joints))
    # Stamped from the node clock, i.e. from the /clock the player published: inside the bag's
    # span whenever the node processed each step.
    stamps = [stamp_to_nanoseconds(m.header.stamp) for m in poses + joints]
    assert span[0] <= min(stamps) and max(stamps) <= span[1]
    # Well formed: the arm's joints, finite, a unit quaternion in the robot's frame.
    for m in joints:
        assert list(m.name) == [f'panda_joint{i}' for i in range(1, 8)]
        assert len(m.position) == len(m.velocity) == len(m.effort) == 7
        assert np.all(np.isfinite(np.concatenate([m.position, m.velocity, m.effort])))
    for m in poses:
        o = m.pose.orientation
        assert m.header.frame_id == 'panda_link0'
        assert abs(np.linalg.norm([o.x, o.y, o.z, o.w]) - 1.0) < 1e-9
    live = np.array([(m.pose.position.x, m.pose.position.y, m.pose.position.z) for m in poses])
    assert np.all(np.isfinite(live))
    # It moved the way offline moved. The commands are absolute targets, each held for seconds
    # of bag time and delivered reliably: a command processed late moves the robot later, not
    # elsewhere (only a lag past max_command_age, 0.5 s of bag time, would refuse it), so the
    # live robot goes to the offline robot's farthest point, along the same line, whatever
    # the lag. Half its distance, and 2 cm, are margins against the watchdog's holds (a lag
    # past input_timeout stops the move, and the next command starts it again).
    reach = offline[np.argmax(np.linalg.norm(offline - offline[0], axis=1))] - offline[0]
    assert np.linalg.norm(reach) > 0.04, reach
    direction = reach / np.linalg.norm(reach)
    along = (live - live[0]) @ direction
    assert along.max() > max(0.5 * np.linalg.norm(reach), 0.02), (along.max(), reach)
