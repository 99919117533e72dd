"""Managed (lifecycle) nodes that also start by themselves under ``ros2 run``.

``ManagedNode`` owns what it creates in ``on_configure`` and destroys it at cleanup and
shutdown, so a node can be configured, cleaned up and configured again.

The PyPI wheels have no ``ros2 lifecycle`` command and most users start nodes with
``ros2 run``; a node made with ``declare_autostart`` reads its ``autostart`` parameter
(default true) and, if set, configures and activates itself once spinning starts. A
lifecycle manager sets ``autostart:=false`` and drives the transitions itself through the
standard ``~/change_state`` service.
"""

from __future__ import annotations

from typing import Any

from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.lifecycle.publisher import LifecyclePublisher
from rclpy.service import Service
from rclpy.subscription import Subscription
from rclpy.timer import Timer

from srl_common.parameters import ParameterSpec, declare_parameters, warn_unknown_parameters

AUTOSTART = ParameterSpec(
    'autostart', True, 'configure and activate at start (false: wait for a lifecycle manager)',
    read_only=True)


def declare_autostart(node: LifecycleNode) -> bool:
    """Declare ``autostart``; if true, configure and activate ``node`` on the first spin.

    A failed configure is logged by the node's own ``on_configure``; the node then stays
    unconfigured (and keeps running) so that a corrected file can be loaded. Called last in a
    node's constructor, after its tables: it also warns about the names given to the node that
    it does not declare (``warn_unknown_parameters``).
    """
    autostart = declare_parameters(node, [AUTOSTART]).autostart
    warn_unknown_parameters(node)
    if not autostart:
        return False

    started = False

    def _start() -> None:
        # The EventsExecutor may run a zero-period timer again before destroy_timer takes
        # effect; a second configure from the active state would raise and end the node.
        nonlocal started
        node.destroy_timer(timer)
        if started:
            return
        started = True
        if node.trigger_configure() == TransitionCallbackReturn.SUCCESS:
            node.trigger_activate()

    timer = node.create_timer(0.0, _start)
    return True


class ManagedNode(LifecycleNode):
    """``own(entity)`` registers a subscription, service, timer, lifecycle publisher or an
    object with ``destroy()`` (e.g. a DiagnosticsReporter); ``on_cleanup``/``on_shutdown``
    destroy them in reverse order."""

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self._owned: list[Any] = []

    def clock_ns(self) -> int:
        """The node clock (sim time with ``use_sim_time``) in integer ns, read without building an
        rclpy ``Time`` (a third of ``get_clock().now()``'s cost, on every message's path)."""
        clock = self.get_clock()
        with clock.handle:
            return clock.handle.get_now().nanoseconds

    def own(self, entity: Any) -> Any:
        self._owned.append(entity)
        return entity

    def release(self) -> None:
        for entity in reversed(self._owned):
            if isinstance(entity, Subscription):
                self.destroy_subscription(entity)
            elif isinstance(entity, Service):
                self.destroy_service(entity)
            elif isinstance(entity, Timer):
                self.destroy_timer(entity)
            elif isinstance(entity, LifecyclePublisher):
                self.destroy_lifecycle_publisher(entity)
            else:
                entity.destroy()
        self._owned = []

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.release()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.release()
        return TransitionCallbackReturn.SUCCESS
