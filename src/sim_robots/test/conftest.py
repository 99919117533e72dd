"""Fixtures of the sim_robots node tests: an in-process graph of nodes under test and a probe."""

from __future__ import annotations

import time
from collections.abc import Callable

import pytest
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter

from srl_common.conversions import fill_command, set_stamp
from srl_interfaces.msg import SrlCommand


class Graph:
    def __init__(self, context) -> None:
        self.context = context
        self.probe = rclpy.create_node('probe', context=context)
        self.executor = EventsExecutor(context=context)
        self.executor.add_node(self.probe)
        self.nodes = []

    def add(self, factory, **parameters):
        overrides = [Parameter(k, value=v) for k, v in parameters.items()]
        node = factory(context=self.context, parameter_overrides=overrides)
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def spin_until(self, predicate: Callable[[], bool], timeout: float = 20.0) -> bool:
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                return predicate()
            self.executor.spin_once(timeout_sec=0.01)
        return True

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.005)

    def publish_until(self, publish: Callable[[], None], predicate: Callable[[], bool],
                      timeout: float = 20.0) -> bool:
        """``publish()`` then spin 20 ms, again, until ``predicate()`` (a wait, bounded by
        ``timeout`` s for a broken node only: how fast the effect comes is not asserted)."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                return predicate()
            publish()
            self.spin_for(0.02)
        return True

    def spy(self, obj, name: str) -> list:
        return spy(obj, name)

    def sim_clock(self, start_s: float = 1000.0) -> SimClock:
        return SimClock(self, start_s)

    def command(self, names, modes, values, *, valid=True, source='emg') -> SrlCommand:
        msg = SrlCommand()
        fill_command(msg, source=source, dof_names=names, dof_modes=modes, values=values, valid=valid)
        set_stamp(msg.header.stamp, self.probe.get_clock().now().nanoseconds)
        return msg

    def close(self) -> None:
        self.executor.shutdown()
        for node in [*self.nodes, self.probe]:
            node.destroy_node()


def spy(obj, name: str) -> list:
    """Wrap ``obj.name`` (a node's runner method) to record its arguments at each call: a test
    waits for the node to have taken a message rather than for wall time."""
    calls = []
    method = getattr(obj, name)

    def recorded(*args, **kwargs):
        calls.append(args)
        return method(*args, **kwargs)

    setattr(obj, name, recorded)
    return calls


class SimClock:
    """A ``/clock`` the test advances; each step waits until every node given has taken it."""

    def __init__(self, graph: Graph, start_s: float = 1000.0) -> None:
        from rosgraph_msgs.msg import Clock

        from srl_common import qos

        self.graph = graph
        self.ns = round(start_s * 1e9)
        self.nodes: list = []
        self.publisher = graph.probe.create_publisher(Clock, '/clock', qos.LATCHED)

    def stamp(self):
        from builtin_interfaces.msg import Time

        return Time(sec=self.ns // 10**9, nanosec=self.ns % 10**9)

    def advance(self, seconds: float):
        """Move the clock on by ``seconds``; its stamp once every node's clock reads it."""
        from rosgraph_msgs.msg import Clock

        self.ns += round(seconds * 1e9)
        self.publisher.publish(Clock(clock=self.stamp()))
        now = self.ns
        assert self.graph.spin_until(
            lambda: all(n.get_clock().now().nanoseconds >= now for n in self.nodes), timeout=20.0)
        return self.stamp()


@pytest.fixture
def graph(ros_context):
    g = Graph(ros_context)
    yield g
    g.close()
