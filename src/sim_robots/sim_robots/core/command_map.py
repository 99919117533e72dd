"""Map the shared command's DoFs onto a robot's axes (no rclpy).

Each robot axis is bound by parameters to one command DoF name, with a scale and a sign, so
any HMI drives any robot after a remap. Both command modes are accepted on every axis:

* MODE_POSITION p in [0, 1] sets a target across the axis range. The scale stretches about
  the centre and the sign mirrors: p' = clip(0.5 + sign * scale * (p - 0.5), 0, 1);
  target = lower + p' (upper - lower).
* MODE_VELOCITY v in [-1, 1] is a velocity, 1 = the axis's max speed:
  velocity = clip(sign * scale * v, -1, 1) * max_speed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from srl_common.conversions import MODE_POSITION, MODE_VELOCITY


@dataclass(frozen=True)
class AxisBinding:
    """Which command DoF drives an axis, with its scale and sign (+1 or -1)."""

    dof: str
    scale: float = 1.0
    sign: float = 1.0


@dataclass
class AxisCommand:
    """Per-axis command in axis units: a position target or a velocity; NaN where absent."""

    position: np.ndarray
    velocity: np.ndarray

    @classmethod
    def empty(cls, axes: int) -> AxisCommand:
        return cls(np.full(axes, np.nan), np.full(axes, np.nan))

    def commanded(self) -> np.ndarray:
        """True for each axis that this command drives."""
        return np.isfinite(self.position) | np.isfinite(self.velocity)


def bindings_from_parameters(
    dofs: Sequence[str], scales: Sequence[float], signs: Sequence[float], axes: int,
) -> list[AxisBinding]:
    """Axis bindings from the parallel parameter lists; raises ValueError if they disagree."""
    if not (len(dofs) == len(scales) == len(signs) == axes):
        raise ValueError(
            f'command_dofs, command_scales and command_signs need one entry per axis ({axes}), '
            f'got {len(dofs)}, {len(scales)} and {len(signs)}')
    if any(sign not in (-1.0, 1.0) for sign in signs):
        raise ValueError(f'command_signs must be +1 or -1, got {list(signs)}')
    named = [d for d in dofs if d]
    repeated = sorted({d for d in named if named.count(d) > 1})
    if repeated:
        raise ValueError(f'command_dofs names {repeated} for more than one axis ({list(dofs)}); '
                         'each DoF drives one axis')
    return [AxisBinding(d, float(s), float(g)) for d, s, g in zip(dofs, scales, signs, strict=True)]


class CommandMap:
    """Turns ``(dof_names, dof_modes, values)`` into an ``AxisCommand`` for one robot."""

    def __init__(self, bindings: Sequence[AxisBinding], lower: np.ndarray, upper: np.ndarray,
                 max_speed: np.ndarray) -> None:
        self.bindings = list(bindings)
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.max_speed = np.asarray(max_speed, dtype=float)
        self._cache: dict[tuple[str, ...], list[tuple[int, int]]] = {}

    def pairs(self, dof_names: Sequence[str]) -> list[tuple[int, int]]:
        """(axis index, command index) of each bound axis present in the command."""
        key = tuple(dof_names)
        pairs = self._cache.get(key)
        if pairs is None:
            where = {name: i for i, name in enumerate(key)}
            pairs = [(axis, where[b.dof]) for axis, b in enumerate(self.bindings)
                     if b.dof and b.dof in where]
            if len(self._cache) >= 64:  # bounded: ever new DoF name lists must not grow memory
                self._cache.pop(next(iter(self._cache)))
            self._cache[key] = pairs
        return pairs

    def map(self, dof_names: Sequence[str], modes: np.ndarray, values: np.ndarray) -> AxisCommand:
        out = AxisCommand.empty(len(self.bindings))
        for axis, index in self.pairs(dof_names):
            binding = self.bindings[axis]
            value = float(values[index])
            if modes[index] == MODE_POSITION:
                fraction = min(max(0.5 + binding.sign * binding.scale * (value - 0.5), 0.0), 1.0)
                out.position[axis] = self.lower[axis] + fraction * (self.upper[axis] - self.lower[axis])
            elif modes[index] == MODE_VELOCITY:
                normalised = min(max(binding.sign * binding.scale * value, -1.0), 1.0)
                out.velocity[axis] = normalised * self.max_speed[axis]
        return out
