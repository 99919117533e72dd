"""A lifecycle node driven by one poll timer: made in ``on_configure`` (cancelled), running
while active. The bridges and the LSL inlet read their device this way."""

from __future__ import annotations

from collections.abc import Callable

from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn

from srl_common.lifecycle import ManagedNode


class PolledNode(ManagedNode):
    """``active`` is true between activation and deactivation (subscriptions stay live while
    inactive, so callbacks check it before acting)."""

    active = False

    def create_poll_timer(self, rate: float, callback: Callable[[], None]) -> None:
        """The timer calling ``callback`` at ``rate`` Hz while the node is active."""
        self.poll_timer = self.own(self.create_timer(1.0 / rate, callback))
        self.poll_timer.cancel()

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.poll_timer.reset()
        self.active = True
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.poll_timer.cancel()
        self.active = False
        return super().on_deactivate(state)
