"""Per-DoF-group command mux (no rclpy).

Like twist_mux, inputs have priorities and per-input timeouts and a lock input blocks every
input whose priority is below the lock's. Unlike twist_mux, arbitration is per DoF group:
each group takes its DoFs from the highest-priority fresh input that may drive it and sends
them, so one robot's rotation can come from gaze while its extension comes from EMG. An
input may rename its DoFs (EMG's 'dof1' -> 'extension') and be restricted to some groups.
A group with no fresh input is actively held: its DoFs are sent as zero velocity; when no
group has an input the merged command is ``valid = false`` (hold).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from srl_common.conversions import MODE_VELOCITY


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
                 lock_priority: int = 0, lock_timeout: float = 0.0) -> None:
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
            if i.timeout <= 0:
                raise ValueError(f'input {i.name} needs a positive timeout')
        self.inputs = {i.name: i for i in inputs}
        self.groups = dict(groups)
        self.group_of = {d: g for g, ds in groups.items() for d in ds}
        self.lock_priority = lock_priority
        self.lock_timeout = lock_timeout
        self.latest: dict[str, InputCommand] = {}
        self._locked = False
        self._lock_received = 0.0

    def receive(self, name: str, now: float, command: InputCommand | None) -> None:
        """Store input ``name``'s command (``None``: the input says valid = false)."""
        if command is None:
            self.latest.pop(name, None)
            return
        renames = self.inputs[name].renames
        if renames:
            command.dof_names = tuple(renames.get(d, d) for d in command.dof_names)
        command.received = now
        self.latest[name] = command

    def set_lock(self, now: float, locked: bool) -> None:
        self._locked = locked
        self._lock_received = now

    def locked(self, now: float) -> bool:
        if not self._locked:
            return False
        return self.lock_timeout <= 0 or now - self._lock_received <= self.lock_timeout

    def fresh(self, name: str, now: float) -> bool:
        command = self.latest.get(name)
        return command is not None and now - command.received <= self.inputs[name].timeout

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
