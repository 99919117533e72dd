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

    def spin_until(self, predicate: Callable[[], bool], timeout: float = 5.0) -> bool:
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

    def command(self, names, modes, values, *, valid=True, source='emg') -> SrlCommand:
        msg = SrlCommand()
        fill_command(msg, source=source, dof_names=names, dof_modes=modes, values=values, valid=valid)
        set_stamp(msg.header.stamp, self.probe.get_clock().now().nanoseconds)
        return msg

    def close(self) -> None:
        self.executor.shutdown()
        for node in [*self.nodes, self.probe]:
            node.destroy_node()


@pytest.fixture
def graph(ros_context):
    g = Graph(ros_context)
    yield g
    g.close()
