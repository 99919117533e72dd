"""A tool's own arguments vs its ``--ros-args`` sections (``srl_bringup.cli.ros``), checked
against rcl's own parser (``rclpy.utilities.remove_ros_args``) and ``rclpy.init``."""

import rclpy
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.utilities import remove_ros_args

from srl_bringup.cli.ros import split_arguments

OWN = st.sampled_from(['bags/ikns_session', '--rate', '2', '--quiet', '--loop', 'out', '-', '-x'])
ROS_PAIR = st.sampled_from([['-p', 'use_sim_time:=true'], ['-r', '__node:=player'], ['-r', 'a:=b'],
                            ['--log-level', 'debug'], ['--disable-rosout-logs'],
                            ['--enclave', '/x']])


@st.composite
def command_lines(draw):
    """A program name, then own arguments and ROS sections in any order; every section but a
    last one is closed with ``--``."""
    argv = ['prog']
    for _ in range(draw(st.integers(0, 4))):
        argv += draw(st.lists(OWN, max_size=3))
        section = ['--ros-args'] + [arg for pair in draw(st.lists(ROS_PAIR, max_size=3)) for arg in pair]
        argv += [*section, '--']
    argv += draw(st.lists(OWN, max_size=3))
    if draw(st.booleans()):
        argv += ['--ros-args'] + [arg for pair in draw(st.lists(ROS_PAIR, max_size=2)) for arg in pair]
    return argv


@settings(max_examples=200, deadline=None)
@given(command_lines())
def test_own_arguments_are_what_rcl_leaves_of_the_command_line(argv):
    own, ros = split_arguments(argv)
    assert own == remove_ros_args(argv)[1:]
    assert remove_ros_args(ros) == ['prog']  # the ROS part holds nothing but ROS arguments


def test_a_tools_own_remap_arguments_are_kept_where_rcl_would_take_them():
    argv = ['play', 'bag', '--remap', '/a:=/b', '--ros-args', '-p', 'use_sim_time:=true']
    assert split_arguments(argv) == (['bag', '--remap', '/a:=/b'],
                                     ['play', '--ros-args', '-p', 'use_sim_time:=true'])
    # rcl reads a bare a:=b as a deprecated remap rule: the reason the split is not remove_ros_args.
    assert remove_ros_args(argv) == ['play', 'bag', '--remap']


def test_rclpy_takes_the_ros_part_its_parameters_reach_the_node():
    _, ros = split_arguments(['record', 'out', '/t', '--types', '/t:=std_msgs/msg/Int64', '--ros-args', '-p',
                              'use_sim_time:=true', '-r', '__node:=renamed', '--', 'tail'])
    context = rclpy.Context()
    rclpy.init(args=ros, context=context)
    try:
        node = rclpy.create_node('srl_record', context=context)
        assert node.get_name() == 'renamed'
        assert node.get_parameter('use_sim_time').value is True
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
