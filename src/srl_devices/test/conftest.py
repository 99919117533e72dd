"""Fixtures of the srl_devices tests: an in-process graph (bridge nodes + a probe node) and
emulated devices on pseudo-terminals."""

from __future__ import annotations

import pytest
from srl_devices.device_models import MODELS
from srl_devices.emulator import PtyDevice

from srl_common.node_graph import NodeGraph


class Graph(NodeGraph):
    def spin_until(self, predicate, timeout: float = 20.0) -> bool:
        """A wait bounded at 20 s by default: for a broken node only, not a bound on speed."""
        return super().spin_until(predicate, timeout)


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
