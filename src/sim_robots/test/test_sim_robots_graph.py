"""The installed executables as processes: one HMI's command stream drives each robot after a
remap, through the mux, with the installed parameter file."""

import time
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_share_directory
from sensor_msgs.msg import JointState

from srl_common import qos
from srl_common.conversions import MODE_VELOCITY, fill_command, set_stamp
from srl_interfaces.msg import SrlCommand

CONFIG = Path(get_package_share_directory('sim_robots')) / 'config'
# Each robot binds the EMG decoder's 'dof1' to one axis.
ROBOTS = {
    'extra_finger': ({'command_dofs': ['dof1']}, 0),
    'planar_xra': ({'command_dofs': ['', 'dof1']}, 1),
    'panda': ({'command_dofs': ['dof1']}, 6),
}


@pytest.mark.graph
def test_one_hmi_stream_drives_each_robot_through_the_mux_after_a_remap(ros_node, node_process):
    node = ros_node.node
    states = {name: [] for name in ROBOTS}
    for name in ROBOTS:
        node.create_subscription(JointState, f'/{name}/joint_states', states[name].append,
                                 qos.SENSOR_SUBSCRIPTION)
    # The robots listen to the mux's output, remapped; the EMG stream goes to the mux's emg input.
    node_process('sim_robots', 'command_mux', params_file=str(CONFIG / 'command_mux.yaml'),
                 remappings={'srl/command': 'robots/command'},
                 ready=lambda: ros_node.wait_for_subscriber('/srl/mux/emg', timeout=0.5))
    for name, (parameters, _) in ROBOTS.items():
        node_process('sim_robots', name, params_file=str(CONFIG / f'{name}.yaml'), parameters=parameters,
                     remappings={'srl/command': 'robots/command'},
                     ready=lambda name=name: ros_node.spin_until(lambda: states[name], timeout=0.5))
    emg = node.create_publisher(SrlCommand, 'srl/mux/emg', qos.COMMAND)
    start = {name: states[name][-1].position[axis] for name, (_, axis) in ROBOTS.items()}

    def moved():
        return all(states[name][-1].position[axis] - start[name] > 0.02
                   for name, (_, axis) in ROBOTS.items())

    deadline = time.monotonic() + 60.0   # a deadline for broken processes, not a bound on speed
    while time.monotonic() < deadline and not moved():
        msg = SrlCommand()
        fill_command(msg, source='emg', dof_names=['dof1', 'dof2'], dof_modes=[MODE_VELOCITY] * 2,
                     values=[1.0, 0.0])
        set_stamp(msg.header.stamp, node.get_clock().now().nanoseconds)
        emg.publish(msg)
        ros_node.spin_for(0.02)
    assert moved(), {name: states[name][-1].position[axis] - start[name]
                     for name, (_, axis) in ROBOTS.items()}
    # The stream stops: each robot holds after the mux's input timeout.
    assert ros_node.spin_until(lambda: all(abs(states[n][-1].velocity[a]) < 1e-9
                                           for n, (_, a) in ROBOTS.items()), timeout=30.0)


@pytest.mark.graph
@pytest.mark.parametrize(('executable', 'parameters', 'words'), [
    ('extra_finger', ['-p', 'command_dofs:=[a,b]'], 'one entry per axis'),
    ('planar_xra', ['-p', 'command_dofs:=[rotation,rotation]'], 'more than one axis'),
    ('panda', ['-p', 'mode:=flying'], 'must be one of'),
    ('command_mux', ['-p', 'input_priorities:=[1]'], 'one entry per input_names'),
])
def test_bad_configuration_exits_with_code_2(executable, parameters, words):
    import subprocess

    from srl_common.processes import executable_path

    result = subprocess.run([str(executable_path('sim_robots', executable)), '--ros-args', *parameters],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2, result.stderr
    assert words in result.stderr + result.stdout
