"""A lifecycle node that destroys what it made in ``on_configure`` at cleanup and shutdown."""

from __future__ import annotations

from typing import Any

from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.lifecycle.publisher import LifecyclePublisher
from rclpy.subscription import Subscription
from rclpy.timer import Timer


class ManagedNode(LifecycleNode):
    """``own(entity)`` registers a subscription, timer, lifecycle publisher or an object with
    ``destroy()`` (e.g. a DiagnosticsReporter); ``on_cleanup``/``on_shutdown`` destroy them."""

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self._owned: list[Any] = []

    def own(self, entity: Any) -> Any:
        self._owned.append(entity)
        return entity

    def release(self) -> None:
        for entity in reversed(self._owned):
            if isinstance(entity, Subscription):
                self.destroy_subscription(entity)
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
