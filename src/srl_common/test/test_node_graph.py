"""NodeGraph: nodes added with parameters exchange messages with the probe; spins are bounded."""

import time

from rclpy.node import Node
from std_msgs.msg import String

from srl_common.node_graph import NodeGraph


class Echo(Node):
    def __init__(self, **kwargs):
        super().__init__('echo', **kwargs)
        prefix = self.declare_parameter('prefix', '').value
        publisher = self.create_publisher(String, 'out', 10)
        self.create_subscription(String, 'in', lambda m: publisher.publish(String(data=prefix + m.data)), 10)


def test_added_node_gets_its_parameters_and_exchanges_messages(ros_context):
    graph = NodeGraph(ros_context)
    try:
        echo = graph.add(Echo, prefix='echo: ')
        assert echo.get_parameter('prefix').value == 'echo: '
        received = []
        graph.probe.create_subscription(String, 'out', received.append, 10)
        pub = graph.probe.create_publisher(String, 'in', 10)
        assert graph.spin_until(lambda: pub.get_subscription_count() > 0)
        pub.publish(String(data='hi'))
        assert graph.spin_until(lambda: received)
        assert received[0].data == 'echo: hi'
    finally:
        graph.close()


def test_spin_until_returns_false_after_its_timeout(ros_context):
    graph = NodeGraph(ros_context)
    try:
        start = time.monotonic()
        assert graph.spin_until(lambda: False, timeout=0.2) is False
        assert time.monotonic() - start >= 0.2
    finally:
        graph.close()
