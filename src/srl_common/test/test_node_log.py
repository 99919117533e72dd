"""srl_common.node_log: the node's lines reach /rosout as rclpy's logger sends them, with the caller."""

import inspect

import rclpy
from rcl_interfaces.msg import Log
from rclpy.logging import LoggingSeverity
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from srl_common.node_log import NodeLog

ROSOUT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


def test_lines_reach_rosout_with_level_name_and_the_callers_place(ros_node, ros_context):
    node = rclpy.create_node('logging_node', context=ros_context)
    lines = []
    ros_node.node.create_subscription(Log, '/rosout', lines.append, ROSOUT_QOS)
    log = NodeLog(node)
    here = inspect.currentframe()
    first_line = here.f_lineno + 2
    for level in ('info', 'warning', 'error'):  # one call site, three severities
        assert log.log(level, f'{level} line')
    assert log.warning('direct warning')
    assert ros_node.spin_until(lambda: len([m for m in lines if m.name == 'logging_node']) >= 4, 10.0)
    ours = [m for m in lines if m.name == 'logging_node']
    assert [(m.level, m.msg) for m in ours] == [
        (Log.INFO, 'info line'), (Log.WARN, 'warning line'), (Log.ERROR, 'error line'),
        (Log.WARN, 'direct warning')]
    assert all(m.file == __file__ and m.function == here.f_code.co_name for m in ours)
    assert [m.line for m in ours[:3]] == [first_line] * 3
    node.destroy_node()


def test_a_level_below_the_loggers_is_not_logged(ros_context):
    node = rclpy.create_node('quiet_node', context=ros_context)
    node.get_logger().set_level(LoggingSeverity.ERROR)
    log = NodeLog(node)
    assert not log.info('not shown') and not log.warning('not shown')
    assert log.error('shown')
    node.destroy_node()
