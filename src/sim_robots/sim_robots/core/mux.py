"""Per-DoF-group command mux (no rclpy).

Like twist_mux, inputs have priorities and per-input timeouts and a lock input blocks every
input whose priority is below the lock's. Unlike twist_mux, arbitration is per DoF group:
each group takes its DoFs from the highest-priority fresh input that may drive it and sends
them, so one robot's rotation can come from gaze while its extension comes from EMG. An
input may rename its DoFs (EMG's 'dof1' -> 'extension') and be restricted to some groups.
A group with no fresh input is actively held: its DoFs are sent as zero velocity; when no
group has an input the merged command is ``valid = false`` (hold).

When to publish (``on_input``, ``on_lock``, ``on_tick``) is decided here too, so that the
mux adds nothing to the robots' stale-input hold (<= watchdog + one control period end to
end): a merged command is sent when a selected input brings a new command, when the
selection changes (an input goes stale or invalid, the lock changes) and, while no input is
selected, every ``hold_period`` (``valid = false``). A silent input's last command is never
re-sent as if new: a publish that carries no new command (a selection change) repeats the
stamp of the previous one, which the robots execute without feeding their watchdog. An input
is stale at the first check (``on_tick``, every ``check_period``) after
``timeout - check_period`` since its last new command, so no later than its timeout.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sim_robots.command_checks import checked_command
from srl_common.commands import CommandOutput
from srl_common.conversions import MODE_VELOCITY, InvalidMessage, stamp_to_nanoseconds

#: SrlCommand.SOURCE_MUX.
SOURCE_MUX = 'mux'


@dataclass(frozen=True)
class MuxInput:
    """One command input: ``name``, ``priority`` (higher wins), ``timeout`` (s), the groups it
    may drive (empty: all) and DoF renames applied to its commands."""

    name: str
    priority: int
    timeout: float
    groups: tuple[str, ...] = ()
    renames: dict[str, str] = field(default_factory=dict)


@dataclass
class InputCommand:
    """The latest valid command of an input, after renames (arrays by DoF)."""

    received: float
    stamp_ns: int
    dof_names: tuple[str, ...]
    modes: np.ndarray
    values: np.ndarray
    confidence: float
    target: tuple[str, tuple[float, float, float], str] | None = None  # (id, point, frame)


@dataclass
class MergedCommand:
    dof_names: list[str]
    modes: list[int]
    values: list[float]
    valid: bool
    stamp_ns: int
    confidence: float
    target: tuple[str, tuple[float, float, float], str] | None
    selected: list[str]   # per group: input name or ''

    def output(self, now_ns: int) -> CommandOutput:
        """The ``srl/command`` the mux publishes (source ``mux``): stamped with the new command's
        sensor time (a repeat keeps the previous one), or the node clock when holding; the
        target in its input's frame."""
        target_id, point, frame_id = self.target if self.target is not None else ('', None, '')
        return CommandOutput.make(
            self.stamp_ns if self.valid else now_ns, SOURCE_MUX, self.dof_names, self.modes, self.values,
            self.valid, self.confidence, frame_id=frame_id, target_id=target_id,
            target=None if point is None else np.array(point, dtype=float))


def input_command(msg: Any, now_ns: int, max_age: float) -> InputCommand | None:
    """The mux's view of one input ``SrlCommand`` received at ``now_ns`` (node clock): None when
    it says ``valid = false`` (hold, whatever else it holds), else its checked DoFs, stamp,
    confidence and target. Raises ``InvalidMessage`` (``checked_command``'s causes, e.g. a
    non-finite target, and ``confidence``: not in [0, 1], NaN included, since the merged command
    carries the lowest confidence of its inputs) for a command the mux must not forward."""
    if not msg.valid:
        return None
    modes, values = checked_command(msg, now_ns, max_age)
    confidence = float(msg.confidence)
    if not 0.0 <= confidence <= 1.0:
        raise InvalidMessage('confidence', f'command confidence {confidence} is not in [0, 1]')
    target = ((msg.target_id, (msg.target.x, msg.target.y, msg.target.z), msg.header.frame_id)
              if msg.has_target else None)
    return InputCommand(now_ns * 1e-9, stamp_to_nanoseconds(msg.header.stamp), tuple(msg.dof_names),
                        modes.copy(), values.copy(), confidence, target)


def parse_renames(text: str) -> dict[str, str]:
    """'dof1:extension,dof2:rotation' -> {'dof1': 'extension', 'dof2': 'rotation'}."""
    renames = {}
    for item in filter(None, (part.strip() for part in text.split(','))):
        source, sep, target = item.partition(':')
        if not sep or not source.strip() or not target.strip():
            raise ValueError(f'DoF rename {item!r} is not of the form from:to')
        renames[source.strip()] = target.strip()
    return renames


def parse_list(text: str) -> tuple[str, ...]:
    """'a, b,c' -> ('a', 'b', 'c'); '' -> ()."""
    return tuple(filter(None, (part.strip() for part in text.split(','))))


class CommandMux:
    """Holds each input's latest command and merges them per DoF group at ``merge(now)``."""

    def __init__(self, inputs: Sequence[MuxInput], groups: dict[str, tuple[str, ...]],
                 lock_priority: int = 0, lock_timeout: float = 0.0, check_period: float = 0.0,
                 hold_period: float = 0.05) -> None:
        names = [i.name for i in inputs]
        if len(set(names)) != len(names) or not names:
            raise ValueError(f'input names must be unique and non-empty, got {names}')
        dofs = [d for g in groups.values() for d in g]
        if not groups or len(set(dofs)) != len(dofs) or not all(groups.values()):
            raise ValueError(f'each DoF must belong to exactly one non-empty group, got {groups}')
        for i in inputs:
            unknown = set(i.groups) - set(groups)
            if unknown:
                raise ValueError(f'input {i.name} names unknown groups {sorted(unknown)}')
            if i.timeout <= check_period:
                raise ValueError(f'input {i.name} needs a timeout longer than check_period '
                                 f'({check_period} s), got {i.timeout}')
        if check_period < 0 or hold_period <= 0:
            raise ValueError('check_period must be >= 0 and hold_period positive')
        self.inputs = {i.name: i for i in inputs}
        self.groups = dict(groups)
        self.group_of = {d: g for g, ds in groups.items() for d in ds}
        self.lock_priority = lock_priority
        self.lock_timeout = lock_timeout
        self.check_period = check_period
        self.hold_period = hold_period
        self.latest: dict[str, InputCommand] = {}
        self._locked = False
        self._lock_received = 0.0
        self._published_at: float | None = None
        self._published_key: tuple | None = None
        self._published_stamp_ns = 0   # of the latest valid merged command

    def receive(self, name: str, now: float, command: InputCommand | None) -> bool:
        """Store input ``name``'s command (``None``: the input says valid = false); True if it
        is a new command (a repeat of the previous stamp is stored but not fresh)."""
        if command is None:
            self.latest.pop(name, None)
            return False
        renames = self.inputs[name].renames
        if renames:
            command.dof_names = tuple(renames.get(d, d) for d in command.dof_names)
        previous = self.latest.get(name)
        new = previous is None or command.stamp_ns != previous.stamp_ns
        command.received = now if new else previous.received
        self.latest[name] = command
        return new

    def set_lock(self, now: float, locked: bool) -> None:
        self._locked = locked
        self._lock_received = now

    def locked(self, now: float) -> bool:
        if not self._locked:
            return False
        return self.lock_timeout <= 0 or now - self._lock_received <= self.lock_timeout

    def fresh(self, name: str, now: float) -> bool:
        """Whether input ``name`` still counts: its last new command is no older than its
        timeout less one check period (so a check never finds it stale late)."""
        command = self.latest.get(name)
        return command is not None and now - command.received <= self.inputs[name].timeout - self.check_period

    def selection(self, now: float) -> dict[str, str]:
        """Selected input per group ('' when none)."""
        locked = self.locked(now)
        candidates = sorted(
            (i for i in self.inputs.values()
             if self.fresh(i.name, now) and not (locked and i.priority < self.lock_priority)),
            key=lambda i: -i.priority)
        selected = {}
        for group, dofs in self.groups.items():
            selected[group] = ''
            for candidate in candidates:
                if candidate.groups and group not in candidate.groups:
                    continue
                if set(self.latest[candidate.name].dof_names) & set(dofs):
                    selected[group] = candidate.name
                    break
        return selected

    def merge(self, now: float) -> MergedCommand:
        selected = self.selection(now)
        names: list[str] = []
        modes: list[int] = []
        values: list[float] = []
        used = []
        for group, dofs in self.groups.items():
            source = selected[group]
            if not source:
                for dof in dofs:
                    names.append(dof)
                    modes.append(MODE_VELOCITY)
                    values.append(0.0)
                continue
            command = self.latest[source]
            if source not in used:
                used.append(source)
            index = {d: k for k, d in enumerate(command.dof_names)}
            for dof in dofs:
                if dof in index:
                    names.append(dof)
                    modes.append(int(command.modes[index[dof]]))
                    values.append(float(command.values[index[dof]]))
        used.sort(key=lambda name: -self.inputs[name].priority)
        commands = [self.latest[name] for name in used]
        target = next((c.target for c in commands if c.target), None)
        return MergedCommand(
            dof_names=names, modes=modes, values=values, valid=bool(used),
            stamp_ns=max((c.stamp_ns for c in commands), default=0),
            confidence=min((c.confidence for c in commands), default=0.0),
            target=target, selected=[selected[g] for g in self.groups])

    # Publishing policy ------------------------------------------------------------------------
    def _key(self, now: float) -> tuple:
        return (tuple(self.selection(now).items()), self.locked(now),
                tuple(self.fresh(n, now) for n in self.inputs))

    def _publish(self, now: float, stamp_ns: int | None) -> MergedCommand:
        """The merged command to send now; ``stamp_ns`` that of the new command it carries,
        None for a repeat (the previous valid stamp, else the newest input's)."""
        merged = self.merge(now)
        if merged.valid:
            if stamp_ns is None:
                stamp_ns = self._published_stamp_ns or merged.stamp_ns
            merged.stamp_ns = self._published_stamp_ns = stamp_ns
        self._published_at = now
        self._published_key = self._key(now)
        return merged

    def on_input(self, name: str, now: float, command: InputCommand | None) -> MergedCommand | None:
        """Input ``name`` sent ``command`` (None: valid = false): what to publish, if anything."""
        new = self.receive(name, now, command)
        if command is not None and name in self.selection(now).values():
            return self._publish(now, command.stamp_ns if new else None)
        if self._key(now) != self._published_key:
            return self._publish(now, None)
        return None

    def on_lock(self, now: float, locked: bool) -> MergedCommand:
        self.set_lock(now, locked)
        return self._publish(now, None)

    def on_tick(self, now: float) -> MergedCommand | None:
        """Every ``check_period``: a selection change at once, else the hold every
        ``hold_period`` while no input is selected."""
        if self._key(now) != self._published_key:
            return self._publish(now, None)
        idle = not any(self.selection(now).values())
        if idle and (self._published_at is None or now - self._published_at >= 0.9 * self.hold_period):
            return self._publish(now, None)
        return None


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
    return CommandMux(inputs, groups, p.lock_priority, p.lock_timeout, p.check_period, p.hold_period)
