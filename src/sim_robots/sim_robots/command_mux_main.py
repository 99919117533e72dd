"""Executable ``command_mux``: per-DoF-group arbitration of several HMI commands (lifecycle node).

Inputs ``input_topics`` (SrlCommand) are merged per DoF group into ``srl/command`` (source
``mux``); ``~/status`` (CommandMuxStatus) says which input drives each group; ``srl/mux/lock``
(std_msgs/Bool) blocks inputs below ``lock_priority``. The merged command is published on
each arrival from a selected input and, when none arrives, every ``hold_period`` (an active
hold, unlike twist_mux which goes silent).
"""

from __future__ import annotations

from functools import partial
from typing import Any

from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from std_msgs.msg import Bool

from sim_robots.command_checks import checked_command
from sim_robots.core.mux import CommandMux, InputCommand, MuxInput, parse_list, parse_renames
from srl_common import qos
from srl_common.conversions import InvalidMessage, fill_command, set_stamp, stamp_to_nanoseconds
from srl_common.diagnostics import DiagnosticsReporter
from srl_common.lifecycle import ManagedNode, declare_autostart
from srl_common.node_main import ConfigurationError, main_for
from srl_common.parameters import ParameterSpec, declare_parameters
from srl_interfaces.msg import CommandMuxStatus, SrlCommand

SPECS = [
    ParameterSpec('input_names', ['gaze_breath', 'emg', 'ikns'], 'name of each command input'),
    ParameterSpec('input_topics', ['srl/mux/gaze_breath', 'srl/mux/emg', 'srl/mux/ikns'],
                  'SrlCommand topic of each input'),
    ParameterSpec('input_priorities', [30, 20, 10], 'priority of each input (higher wins)',
                  minimum=0, maximum=1000),
    ParameterSpec('input_timeouts', [0.5, 0.5, 0.5], 'an input is stale this long after its last valid '
                  'command', 's', 0.001, 60.0),
    ParameterSpec('input_groups', ['', '', ''], 'groups each input may drive, comma-separated '
                  '(empty: all)'),
    ParameterSpec('input_renames', ['', '', ''], "DoF renames of each input, 'from:to' comma-separated"),
    ParameterSpec('group_names', ['rotation', 'extension', 'closure', 'velocity', 'position', 'emg'],
                  'DoF groups, each arbitrated separately'),
    ParameterSpec('group_dofs', ['rotation', 'extension', 'closure', 'velocity', 'orientation,radius',
                                 'dof1,dof2'], 'DoFs of each group, comma-separated'),
    ParameterSpec('lock_priority', 100, 'while locked, inputs below this priority are ignored',
                  minimum=0, maximum=1001),
    ParameterSpec('lock_timeout', 0.0, 'the lock expires this long after its last message (0: never)',
                  's', 0.0, 3600.0),
    ParameterSpec('hold_period', 0.05, 'publishing period when no selected input publishes', 's',
                  0.001, 10.0),
    ParameterSpec('max_command_age', 0.5, 'reject input commands whose stamp is further than this from '
                  'the node clock (0: no check)', 's', 0.0, 60.0),
]


def mux_from_parameters(p: Any) -> CommandMux:
    """The mux core from the node's parameters; ValueError says what disagrees."""
    n = len(p.input_names)
    lists = [p.input_topics, p.input_priorities, p.input_timeouts, p.input_groups, p.input_renames]
    if any(len(values) != n for values in lists):
        raise ValueError(f'input_topics, input_priorities, input_timeouts, input_groups and '
                         f'input_renames need one entry per input_names ({n})')
    if len(p.group_dofs) != len(p.group_names):
        raise ValueError('group_dofs needs one entry per group_names')
    inputs = [MuxInput(name, int(priority), float(timeout), parse_list(groups),
                       parse_renames(renames))
              for name, priority, timeout, groups, renames in
              zip(p.input_names, p.input_priorities, p.input_timeouts, p.input_groups, p.input_renames,
                  strict=True)]
    groups = {g: parse_list(d) for g, d in zip(p.group_names, p.group_dofs, strict=True)}
    return CommandMux(inputs, groups, p.lock_priority, p.lock_timeout)


class CommandMuxNode(ManagedNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__('command_mux', **kwargs)
        self.params = declare_parameters(self, SPECS)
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
        self._last_publish = 0.0
        self._last_status: tuple | None = None
        self.own(self.create_timer(p.hold_period, self._on_timer))
        return TransitionCallbackReturn.SUCCESS

    def _now(self) -> tuple[int, float]:
        ns = self.get_clock().now().nanoseconds
        return ns, ns * 1e-9

    def _on_input(self, name: str, msg: SrlCommand) -> None:
        now_ns, now = self._now()
        try:
            modes, values = checked_command(msg, now_ns, self.params.max_command_age)
        except InvalidMessage as error:
            self.diagnostics.problem(f'{name}.{error.cause}', f'rejected command on input {name}: {error}')
            return
        if not msg.valid:
            self.mux.receive(name, now, None)
        else:
            target = ((msg.target_id, (msg.target.x, msg.target.y, msg.target.z), msg.header.frame_id)
                      if msg.has_target else None)
            self.mux.receive(name, now, InputCommand(
                now, stamp_to_nanoseconds(msg.header.stamp), tuple(msg.dof_names), modes.copy(),
                values.copy(), float(msg.confidence), target))
        if name in self.mux.selection(now).values() or not msg.valid:
            self.publish_merged(now_ns)

    def _on_lock(self, msg: Bool) -> None:
        now_ns, now = self._now()
        self.mux.set_lock(now, bool(msg.data))
        self.publish_merged(now_ns)

    def _on_timer(self) -> None:
        now_ns, now = self._now()
        if now - self._last_publish >= 0.9 * self.params.hold_period:
            self.publish_merged(now_ns)

    def publish_merged(self, now_ns: int) -> None:
        now = now_ns * 1e-9
        merged = self.mux.merge(now)
        msg = SrlCommand()
        fill_command(msg, source=SrlCommand.SOURCE_MUX, dof_names=merged.dof_names, dof_modes=merged.modes,
                     values=merged.values, valid=merged.valid, confidence=merged.confidence)
        # Stamp: the newest sensor time of the merged inputs; the node clock when holding.
        set_stamp(msg.header.stamp, merged.stamp_ns if merged.valid else now_ns)
        if merged.target is not None:
            msg.has_target = True
            msg.target_id, point, msg.header.frame_id = merged.target
            msg.target.x, msg.target.y, msg.target.z = point
        self.publisher.publish(msg)
        self._last_publish = now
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
