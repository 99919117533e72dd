"""run_node: how a node executable ends (exit codes) whatever stops it."""

import pytest
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from srl_common import node_main
from srl_common.node_main import EXIT_BAD_CONFIGURATION, ConfigurationError, run_node


def _stopped_by(exception):
    def spin(executor, period=0.1):
        raise exception
    return spin


@pytest.mark.parametrize('stop', [KeyboardInterrupt(), ExternalShutdownException()])
def test_a_stop_from_outside_exits_0_and_shuts_rclpy_down(monkeypatch, stop):
    # rclpy's SIGINT handler may shut the context down before Python sees KeyboardInterrupt:
    # the executor then raises ExternalShutdownException (1 stop in 37 here). Both are Ctrl-C.
    monkeypatch.setattr(node_main, 'spin', _stopped_by(stop))
    nodes = []
    assert run_node(lambda: nodes.append(Node('stopped_node')) or nodes[-1], args=[]) == 0
    assert not rclpy.ok()
    assert len(nodes) == 1   # the node was built, then spun


def test_a_refused_configuration_exits_2():
    def refuse():
        raise ConfigurationError('bad file')
    assert run_node(refuse, args=[]) == EXIT_BAD_CONFIGURATION
    assert not rclpy.ok()


def test_a_node_shut_down_by_rclpy_ends_the_spin_with_exit_0():
    # The real path: a callback shuts the context down (as rclpy's signal handler does).
    class Quits(Node):
        def __init__(self):
            super().__init__('quits')
            self.create_timer(0.01, rclpy.shutdown)

    assert run_node(Quits, args=[]) == 0


def test_the_startup_objects_are_frozen_before_the_spin(monkeypatch):
    """No full garbage collection walks the imports and the node while it spins (a 30 ms stall)."""
    import gc

    seen = {}

    def spin(executor, period=0.1):
        node = executor.get_nodes()[0]
        seen['frozen'] = gc.get_freeze_count()
        seen['node tracked'] = any(o is node for o in gc.get_objects())
        raise KeyboardInterrupt

    gc.unfreeze()
    monkeypatch.setattr(node_main, 'spin', spin)
    try:
        assert run_node(lambda: Node('frozen_node'), args=[]) == 0
    finally:
        gc.unfreeze()
    assert seen['frozen'] > 1000 and not seen['node tracked']
