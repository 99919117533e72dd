"""Fixtures of the srl_devices tests: an in-process graph (bridge nodes + a probe node) and
emulated devices on pseudo-terminals."""

from __future__ import annotations

import time
from collections.abc import Callable

import pytest
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter
from srl_devices.device_models import MODELS
from srl_devices.emulator import PtyDevice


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
            self.executor.spin_once(timeout_sec=0.005)
        return True

    def close(self) -> None:
        self.executor.shutdown()
        for node in [*self.nodes, self.probe]:
            node.destroy_node()


@pytest.fixture
def graph(ros_context):
    g = Graph(ros_context)
    yield g
    g.close()


@pytest.fixture
def emulated(tmp_path):
    """``emulated('extra_finger')`` -> a running PtyDevice behind ``tmp_path/extra_finger``."""
    devices = []

    def start(kind: str, **model_args) -> PtyDevice:
        device = PtyDevice(MODELS[kind](**model_args), tmp_path / kind).start()
        devices.append(device)
        return device

    yield start
    for device in devices:
        device.stop()
