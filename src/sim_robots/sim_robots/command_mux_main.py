"""Executable ``command_mux``: per-DoF-group arbitration of several HMI commands (lifecycle node).

Inputs ``input_topics`` (SrlCommand) are merged per DoF group into ``srl/command`` (source
``mux``); ``~/status`` (CommandMuxStatus) says which input drives each group; ``srl/mux/lock``
(std_msgs/Bool) blocks inputs below ``lock_priority``. When to publish is the core's
(``CommandMux.on_input``, ``on_lock``, ``on_tick`` every ``check_period``): on each new
command of a selected input, at once when the selection changes, and every ``hold_period``
while no input is selected (an active hold, unlike twist_mux which goes silent). A silent
input's command is never re-sent as new, so the robots' watchdog still sees the HMI stop.
An input's ``valid = false`` is taken as such whatever else the message holds; a command with
a non-finite target is refused like any invalid command.
"""

from __future__ import annotations

from functools import partial
from typing import Any

from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from std_msgs.msg import Bool

from sim_robots.core.mux import CommandMux, MergedCommand, input_command, mux_from_parameters
from sim_robots.parameters import command_mux_specs
from srl_common import qos
from srl_common.commands import fill_command_message
from srl_common.conversions import InvalidMessage, set_stamp
from srl_common.diagnostics import DiagnosticsReporter
from srl_common.lifecycle import ManagedNode, declare_autostart
from srl_common.node_main import ConfigurationError, main_for
from srl_common.parameters import declare_parameters
from srl_interfaces.msg import CommandMuxStatus, SrlCommand


class CommandMuxNode(ManagedNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__('command_mux', **kwargs)
        self.params = declare_parameters(self, command_mux_specs())
        try:
            mux_from_parameters(self.params)
        except ValueError as error:
            raise ConfigurationError(f'command_mux: {error}') from None
        self.mux: CommandMux | None = None
        declare_autostart(self)

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        p = self.params
        self.mux = mux_from_parameters(p)
        self.diagnostics = self.own(DiagnosticsReporter(self))
        self.publisher = self.own(self.create_lifecycle_publisher(SrlCommand, 'srl/command', qos.COMMAND))
        self.status_publisher = self.own(
            self.create_lifecycle_publisher(CommandMuxStatus, '~/status', qos.LATCHED))
        for name, topic in zip(p.input_names, p.input_topics, strict=True):
            self.own(self.create_subscription(SrlCommand, topic, partial(self._on_input, name), qos.COMMAND))
        self.own(self.create_subscription(Bool, 'srl/mux/lock', self._on_lock, qos.LATCHED))
        self._last_status: tuple | None = None
        self.own(self.create_timer(p.check_period, self._on_timer))
        return TransitionCallbackReturn.SUCCESS

    def _now(self) -> tuple[int, float]:
        ns = self.get_clock().now().nanoseconds
        return ns, ns * 1e-9

    def _on_input(self, name: str, msg: SrlCommand) -> None:
        now_ns, now = self._now()
        try:
            command = input_command(msg, now_ns, self.params.max_command_age)
        except InvalidMessage as error:
            self.diagnostics.problem(f'{name}.{error.cause}', f'rejected command on input {name}: {error}')
            return
        self.publish(now_ns, self.mux.on_input(name, now, command))

    def _on_lock(self, msg: Bool) -> None:
        now_ns, now = self._now()
        self.publish(now_ns, self.mux.on_lock(now, bool(msg.data)))

    def _on_timer(self) -> None:
        now_ns, now = self._now()
        self.publish(now_ns, self.mux.on_tick(now))

    def publish(self, now_ns: int, merged: MergedCommand | None) -> None:
        if merged is None:
            return
        now = now_ns * 1e-9
        msg = fill_command_message(SrlCommand(), merged.output(now_ns))
        self.publisher.publish(msg)
        status_key = (tuple(merged.selected), self.mux.locked(now),
                      tuple(self.mux.fresh(n, now) for n in self.mux.inputs))
        if status_key != self._last_status:
            self._last_status = status_key
            self.publish_status(now_ns, merged.selected)

    def publish_status(self, now_ns: int, selected: list[str]) -> None:
        now = now_ns * 1e-9
        status = CommandMuxStatus()
        set_stamp(status.header.stamp, now_ns)
        status.group_names = list(self.mux.groups)
        status.selected_inputs = list(selected)
        status.input_names = list(self.mux.inputs)
        status.input_fresh = [self.mux.fresh(n, now) for n in self.mux.inputs]
        status.input_priorities = [i.priority for i in self.mux.inputs.values()]
        status.locked = self.mux.locked(now)
        status.lock_priority = self.mux.lock_priority
        self.status_publisher.publish(status)
        self.diagnostics.set_value('selected', ', '.join(f'{g}={s or "-"}' for g, s in
                                                          zip(self.mux.groups, selected, strict=True)))


main = main_for(CommandMuxNode)
