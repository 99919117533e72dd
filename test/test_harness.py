"""The test harness itself and the behaviour every node executable shares: isolated domains,
processes started with --ros-args and stopped with SIGINT, refusal of bad parameters at
start."""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from srl_common import qos
from srl_common.conversions import MODE_VELOCITY, fill_command
from srl_common.node_main import EXIT_BAD_CONFIGURATION
from srl_common.processes import NodeProcess, ros_args
from srl_interfaces.msg import SrlCommand

HELPERS = Path(__file__).resolve().parent / 'helpers'


def test_run_is_isolated_on_its_own_domain():
    domain = int(os.environ['ROS_DOMAIN_ID'])
    assert 1 <= domain <= 100
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    # A second, concurrent test run cannot claim the id this run holds.
    other = subprocess.run(
        [sys.executable, '-c', 'from srl_common.testing import claim_domain_id; print(claim_domain_id())'],
        capture_output=True, text=True, check=True)
    assert int(other.stdout) != domain


def test_ros_args_literals():
    args = ros_args({'rate': 100.0, 'names': ['a', 'b'], 'on': True, 'path': ''},
                    {'in': '/x'}, name='n1')
    assert args == ['--ros-args', '-r', '__node:=n1', '-p', 'rate:=100.0', '-p', 'names:=[a,b]',
                    '-p', 'on:=true', '-p', "path:=''", '-r', 'in:=/x']


@pytest.mark.graph
def test_node_process_with_remaps_exchanges_messages_and_stops_on_sigint(ros_node, node_process):
    echo = node_process('srl_bringup', 'command_echo', name='echo_under_test',
                        remappings={'command_in': '/harness/in', 'command_out': '/harness/out'},
                        ready=lambda: ros_node.wait_for_node('/echo_under_test', timeout=0.5))
    received = []
    publisher = ros_node.node.create_publisher(SrlCommand, '/harness/in', qos.COMMAND)
    ros_node.node.create_subscription(SrlCommand, '/harness/out', received.append, qos.COMMAND)
    assert ros_node.spin_until(lambda: publisher.get_subscription_count() > 0
                               and ros_node.node.count_publishers('/harness/out') > 0)
    command = fill_command(SrlCommand(), source='emg', dof_names=['x', 'y'],
                           dof_modes=[MODE_VELOCITY] * 2, values=[0.25, -0.5])
    # Our writer can see the echo's reader before that reader has matched our writer, and a
    # volatile message sent in between reaches no one: send until one comes back.
    deadline = time.monotonic() + 60.0
    while not received and time.monotonic() < deadline:
        publisher.publish(command)
        ros_node.spin_until(lambda: received, timeout=0.5)
    assert received and received[0] == command
    assert echo.stop() == 0


def test_bad_parameter_is_refused_at_start_with_a_fix(tmp_path):
    proc = NodeProcess([sys.executable, str(HELPERS / 'param_node.py'),
                        *ros_args({'gain': 5.0})], tmp_path)
    assert proc.wait(timeout=30) == EXIT_BAD_CONFIGURATION
    out = proc.output()
    assert "parameter 'gain' = 5.0" in out and 'Fix it' in out
    assert 'Traceback' not in out


def test_bad_choice_and_list_element_are_refused(tmp_path):
    for overrides, words in [({'mapping': 'radius'}, "must be one of ['closure', 'velocity']"),
                             ({'weights': [0.5, 1.5]}, 'must be <= 1.0')]:
        proc = NodeProcess([sys.executable, str(HELPERS / 'param_node.py'), *ros_args(overrides)],
                           tmp_path)
        assert proc.wait(timeout=30) == EXIT_BAD_CONFIGURATION
        assert words in proc.output()
