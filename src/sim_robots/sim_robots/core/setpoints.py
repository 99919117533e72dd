"""Setpoints of speed-limited axes driven by an ``AxisCommand`` (no rclpy).

A position command sets an axis's setpoint; a velocity command moves it at that velocity.
The setpoint is kept within ``max_lead`` seconds of travel (at the axis's max speed) of the
axis position, so a velocity command against a slow actuator does not wind up.
"""

from __future__ import annotations

import math

import numpy as np

from sim_robots.core.command_map import AxisCommand


class Setpoints:
    """The setpoint of each axis, in axis units, inside [lower, upper]."""

    def __init__(self, initial: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 max_speed: np.ndarray, max_lead: float = 0.1) -> None:
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.max_speed = np.asarray(max_speed, dtype=float)
        self.max_lead = max_lead
        self.values = np.clip(np.asarray(initial, dtype=float), self.lower, self.upper)
        self._lower, self._upper = self.lower.tolist(), self.upper.tolist()
        self._max_speed = self.max_speed.tolist()

    def apply(self, command: AxisCommand, position: np.ndarray, dt: float) -> None:
        """Update from ``command`` over ``dt`` seconds; axes it does not drive keep theirs."""
        # Per axis on floats (one or two axes: numpy's per-call cost would be most of the work);
        # the same operations as the array form, clip(x, a, b) = min(max(x, a), b).
        values = []
        for target, velocity, value, now, speed, low, high in zip(
                command.position.tolist(), command.velocity.tolist(), self.values.tolist(),
                np.asarray(position, dtype=float).tolist(), self._max_speed, self._lower, self._upper,
                strict=True):
            if math.isfinite(velocity):
                lead = speed * self.max_lead
                target = min(max(value + velocity * dt, now - lead), now + lead)
            elif not math.isfinite(target):
                target = value
            values.append(min(max(target, low), high))
        self.values = np.array(values)

    def hold(self, position: np.ndarray) -> None:
        """Hold: the setpoint becomes the current position."""
        self.values = np.clip(np.asarray(position, dtype=float), self.lower, self.upper)
