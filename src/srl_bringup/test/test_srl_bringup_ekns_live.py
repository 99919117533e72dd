"""EKNS live (seed 000 eq. 4): the full graph's ekns_node and pouring_panda as processes, with
their command lines from graphs/full_system.yaml; foot dorsiflexion angles in, the Panda's last
joint velocity out, against the hand computation f = theta / theta-hat (capped at 1), value
2 f - 1, velocity value x 30 deg/s (exp. 4's -30..30 deg/s)."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from ikns_node.core.calibration_io import save_ekns
from ikns_node.core.ekns import EknsCalibration
from srl_bringup.graph.runner import load_graph, node_command
from srl_common import qos
from srl_interfaces.msg import SrlCommand

FULL = Path(__file__).resolve().parents[1] / 'graphs' / 'full_system.yaml'
THETA_HAT = 0.3  # rad


@pytest.mark.graph
def test_the_foot_drives_the_pouring_pandas_last_joint(ros_node, node_process, tmp_path):
    calibration = tmp_path / 'ekns.npz'
    save_ekns(calibration, EknsCalibration(THETA_HAT, np.full(10, THETA_HAT), 'ankle_dorsiflexion'))
    nodes = {n.label: n for n in load_graph(FULL).nodes}
    ekns = nodes['ekns_node']
    ekns = dataclasses.replace(ekns, parameters={**ekns.parameters, 'calibration_file': str(calibration)})
    for node in (nodes['pouring_panda'], ekns):
        node_process.command(node_command(node, FULL.parent),
                             ready=lambda name=node.label: ros_node.wait_for_node(f'/{name}', timeout=0.5))
    test = ros_node.node
    commands, joints = [], []
    test.create_subscription(SrlCommand, '/srl/command/ekns', commands.append, qos.COMMAND)
    test.create_subscription(JointState, '/pouring_panda/joint_states', joints.append,
                             qos.SENSOR_SUBSCRIPTION)
    foot = test.create_publisher(JointState, '/human/foot_joint_states', qos.SENSOR_PUBLICATION)
    theta = [0.0]

    def publish_foot():
        msg = JointState(name=['ankle_dorsiflexion'], position=[theta[0]])
        msg.header.stamp = test.get_clock().now().to_msg()
        foot.publish(msg)

    test.create_timer(0.02, publish_foot)
    speed = math.radians(30.0)  # the Panda's single_joint_speed at command 1
    # Short phases keep joint 7 (from 0.785 rad) well inside its limits.
    for angle in (0.75 * THETA_HAT, 0.0, 1.5 * THETA_HAT):
        theta[0] = angle
        value = 2.0 * min(max(angle / THETA_HAT, 0.0), 1.0) - 1.0  # eq. 4, then the velocity mapping
        assert ros_node.spin_until(
            lambda v=value: commands and commands[-1].valid and commands[-1].values[0] == v,
            timeout=60), (angle, commands[-1] if commands else None)
        last = commands[-1]
        assert (last.source, list(last.dof_names), last.dof_modes[0]) == (
            'ekns', ['velocity'], SrlCommand.MODE_VELOCITY)

        def joint7_at(v=value):
            if not joints:
                return False
            msg = joints[-1]
            return abs(msg.velocity[list(msg.name).index('panda_joint7')] - v * speed) < 1e-9

        assert ros_node.spin_until(joint7_at, timeout=60), (angle, joints[-1].velocity if joints else None)
