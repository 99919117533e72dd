"""Setpoints of speed-limited axes driven by an ``AxisCommand`` (no rclpy).

A position command sets an axis's setpoint; a velocity command moves it at that velocity.
The setpoint is kept within ``max_lead`` seconds of travel (at the axis's max speed) of the
axis position, so a velocity command against a slow actuator does not wind up.
"""

from __future__ import annotations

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

    def apply(self, command: AxisCommand, position: np.ndarray, dt: float) -> None:
        """Update from ``command`` over ``dt`` seconds; axes it does not drive keep theirs."""
        targets = np.where(np.isfinite(command.position), command.position, self.values)
        moving = np.isfinite(command.velocity)
        if moving.any():
            lead = self.max_speed * self.max_lead
            integrated = np.clip(self.values + np.where(moving, command.velocity, 0.0) * dt,
                                 position - lead, position + lead)
            targets = np.where(moving, integrated, targets)
        self.values = np.clip(targets, self.lower, self.upper)

    def hold(self, position: np.ndarray) -> None:
        """Hold: the setpoint becomes the current position."""
        self.values = np.clip(np.asarray(position, dtype=float), self.lower, self.upper)
