"""Several nodes under test in one process: a probe node, the nodes, one EventsExecutor.

``NodeGraph(context)`` holds a probe node (to publish and subscribe from the test) and the
nodes added with ``add(NodeClass, **parameters)``, all spun by one EventsExecutor on the
test's private context with bounded ``spin_until``/``spin_for``. Lifecycle nodes with
autostart configure and activate themselves on the first spin.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter


class NodeGraph:
    def __init__(self, context: Any, probe_name: str = 'probe') -> None:
        self.context = context
        self.probe = rclpy.create_node(probe_name, context=context)
        self.executor = EventsExecutor(context=context)
        self.executor.add_node(self.probe)
        self.nodes: list[Any] = []

    def add(self, factory: Callable[..., Any], **parameters: Any) -> Any:
        """``factory(context=..., parameter_overrides=...)`` with ``parameters``, spun from now on."""
        overrides = [Parameter(k, value=v) for k, v in parameters.items()]
        node = factory(context=self.context, parameter_overrides=overrides)
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def spin_until(self, predicate: Callable[[], Any], timeout: float = 20.0) -> bool:
        """Spin until ``predicate()`` is truthy or ``timeout`` s pass; its final truth (a wait for
        a broken node only: how fast the effect comes is not what a test checks)."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                return bool(predicate())
            self.executor.spin_once(timeout_sec=0.005)
        return True

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.005)

    def close(self) -> None:
        self.executor.shutdown()
        for node in [*self.nodes, self.probe]:
            node.destroy_node()
        self.nodes = []
