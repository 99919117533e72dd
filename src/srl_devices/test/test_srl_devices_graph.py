"""The installed executables: the device emulator and a bridge as separate processes
exchanging real frames and messages; bad configurations refused with exit code 2."""

import sys

import pytest
from sensor_msgs.msg import JointState

from srl_common import qos
from srl_common.conversions import MODE_POSITION, fill_command, set_stamp
from srl_common.node_main import EXIT_BAD_CONFIGURATION
from srl_common.processes import NodeProcess, executable_path, ros_args
from srl_interfaces.msg import SrlCommand


@pytest.mark.graph
def test_emulator_and_bridge_processes(ros_node, node_process, tmp_path):
    link = tmp_path / 'finger_port'
    node_process.command([sys.executable, str(executable_path('srl_devices', 'device_emulator')),
                          '--device', 'extra_finger', '--link', str(link)],
                         ready=lambda: link.exists())
    node_process('srl_devices', 'extra_finger_bridge', parameters={'port': str(link)},
                 ready=lambda: ros_node.wait_for_node('/extra_finger_bridge', timeout=0.5))
    states = []
    ros_node.node.create_subscription(JointState, '/extra_finger_bridge/joint_states', states.append,
                                      qos.SENSOR_SUBSCRIPTION)
    pub = ros_node.node.create_publisher(SrlCommand, '/srl/command', qos.COMMAND)
    assert ros_node.spin_until(lambda: states and pub.get_subscription_count() > 0, timeout=30)

    def closed() -> bool:
        msg = fill_command(SrlCommand(), source='ikns', dof_names=['closure'], dof_modes=[MODE_POSITION],
                           values=[1.0])
        set_stamp(msg.header.stamp, ros_node.node.get_clock().now().nanoseconds)
        pub.publish(msg)
        return states[-1].position[0] > 0.9

    assert ros_node.spin_until(closed, timeout=30)


@pytest.mark.parametrize(('executable', 'parameters', 'words'), [
    ('lsl_inlet', {}, 'set stream_name and/or stream_type'),
    ('lsl_inlet', {'stream_type': 'Gaze', 'kind': 'gaze', 'channel_count': 3}, 'kind gaze takes 7 channels'),
    ('vipro_bridge', {'command_rate': 500.0, 'poll_rate': 100.0}, 'must not exceed poll_rate'),
])
def test_bad_configuration_is_refused(tmp_path, executable, parameters, words):
    proc = NodeProcess([str(executable_path('srl_devices', executable)), *ros_args(parameters)], tmp_path)
    assert proc.wait(timeout=30) == EXIT_BAD_CONFIGURATION
    assert words in proc.output() and 'Traceback' not in proc.output()
