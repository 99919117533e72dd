"""The planar extra robotic arm of seed 002 ("The planar XRA"), worn on the chest (no rclpy).

A base rotation theta over a 36 deg span (centred on the chest's forward axis) and an
extensible band e of 40 cm, driven at up to 8.5 cm/s; the band settles on a 0.4 cm grid
(the seed's precision). End effector in the chest frame (x forward, y left, z up):

    p = base + (reach_offset + e) [cos theta, sin theta, 0]
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim_robots.core.command_map import AxisCommand
from sim_robots.core.setpoints import Setpoints


@dataclass(frozen=True)
class XraParameters:
    rotation_span: float = np.deg2rad(36.0)      # rad, full span, centred on 0
    rotation_speed: float = np.deg2rad(30.0)     # rad/s (the seed gives none)
    extension_range: float = 0.40                # m
    extension_speed: float = 0.085               # m/s
    extension_resolution: float = 0.004          # m
    base_position: tuple[float, float, float] = (0.10, 0.0, 0.0)  # m, chest frame
    reach_offset: float = 0.05                   # m, base to end effector at e = 0

    def __post_init__(self) -> None:
        if min(self.rotation_span, self.rotation_speed, self.extension_range,
               self.extension_speed, self.extension_resolution) <= 0:
            raise ValueError('XRA spans, speeds and resolution must be positive')


class PlanarXra:
    """Axes: 0 rotation (rad), 1 extension (m)."""

    axis_names = ('rotation', 'extension')

    def __init__(self, parameters: XraParameters = XraParameters()) -> None:
        p = self.parameters = parameters
        self.lower = np.array([-p.rotation_span / 2, 0.0])
        self.upper = np.array([p.rotation_span / 2, p.extension_range])
        self.max_speed = np.array([p.rotation_speed, p.extension_speed])
        self.position = np.zeros(2)
        self.velocity = np.zeros(2)
        self.setpoints = Setpoints(self.position, self.lower, self.upper, self.max_speed)
        self._lower, self._upper = self.lower.tolist(), self.upper.tolist()
        self._max_speed = self.max_speed.tolist()
        self.holding = True

    def command(self, command: AxisCommand, dt: float) -> None:
        self.setpoints.apply(command, self.position, dt)
        self.holding = False

    def hold(self) -> None:
        """Stop where it is (off the grid if need be) until the next command."""
        self.setpoints.hold(self.position)
        self.velocity[:] = 0.0
        self.holding = True

    def aim_at(self, point: np.ndarray) -> None:
        """Set the rotation setpoint to the bearing of ``point`` (chest frame), clamped; a
        point that is not finite is ignored (the command checks refuse it before)."""
        offset = np.asarray(point, dtype=float) - np.asarray(self.parameters.base_position)
        if not np.isfinite(offset).all():
            return
        bearing = np.arctan2(offset[1], offset[0])
        self.setpoints.values[0] = np.clip(bearing, self.lower[0], self.upper[0])
        self.holding = False

    def goal(self) -> np.ndarray:
        """Where the actuators settle: the setpoint, extension on the resolution grid."""
        return np.array(self._goal_values())

    def _goal_values(self) -> list[float]:
        rotation, extension = self.setpoints.values.tolist()
        resolution = self.parameters.extension_resolution
        # round() rounds half to even, as np.round does.
        on_grid = round(extension / resolution) * resolution
        return [rotation, min(max(on_grid, self._lower[1]), self._upper[1])]

    def step(self, dt: float) -> None:
        """Move each axis towards its goal at no more than its max speed."""
        if self.holding:
            self.velocity = np.zeros(2)
            return
        # On floats, per axis, the same operations as the array form.
        position, velocity = [], []
        for goal, now, speed, low, high in zip(self._goal_values(), self.position.tolist(), self._max_speed,
                                               self._lower, self._upper, strict=True):
            limit = speed * dt
            delta = min(max(goal - now, -limit), limit)
            position.append(min(max(now + delta, low), high))
            velocity.append(delta / dt if dt > 0 else 0.0)
        self.position, self.velocity = np.array(position), np.array(velocity)

    def end_effector(self) -> tuple[np.ndarray, float]:
        """End-effector position (m, chest frame) and heading (rad about z)."""
        theta, extension = self.position.tolist()  # floats: numpy costs ~10x more on 3 values
        reach = self.parameters.reach_offset + extension
        x, y, z = self.parameters.base_position
        return np.array([x + reach * math.cos(theta), y + reach * math.sin(theta), z + reach * 0.0]), theta
