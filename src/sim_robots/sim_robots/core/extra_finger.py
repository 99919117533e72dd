"""The wearable extra finger: one closure DoF, 0 open .. 1 closed (no rclpy).

The closure drives one revolute joint, the flexion angle q = c * max_flexion (rad, about +y
of the finger base, 0 = straight): that angle is what the joint states report and what the
URDF (``sim_robots.core.descriptions``) models; ``closure(q) = q / max_flexion`` maps back.

The actuator follows its setpoint with a first-order response of time constant ``tau``,
saturated at ``max_speed``:  dc/dt = clip((c_set - c) / tau, -v_max, v_max).
An object of width w between the fingertip and the palm blocks closure at
c_contact = 1 - w / max_aperture; the finger grasps it when it is held there while the
setpoint still closes further (by more than ``grasp_tolerance``).

A hold keeps position and grasp: the setpoint becomes the current closure, except against
the object, where the squeeze past contact (and so the grip force) is kept. The model has
no acceleration limit, so a stop takes one step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim_robots.core.command_map import AxisCommand
from sim_robots.core.setpoints import Setpoints


@dataclass(frozen=True)
class FingerParameters:
    max_speed: float = 2.0          # closure units per s (open to closed in 0.5 s)
    time_constant: float = 0.05     # s, first-order response
    max_aperture: float = 0.10      # m, fingertip-palm distance when fully open
    object_width: float = 0.0       # m, 0: no object
    grasp_tolerance: float = 0.02   # closure units
    finger_length: float = 0.09     # m, base to fingertip
    max_flexion: float = np.pi / 2  # rad, joint angle at closure 1
    grip_stiffness: float = 20.0    # N per closure unit of squeeze past contact

    def __post_init__(self) -> None:
        if self.max_speed <= 0 or self.time_constant <= 0 or self.max_aperture <= 0:
            raise ValueError('max_speed, time_constant and max_aperture must be positive')
        if not 0.0 <= self.object_width < self.max_aperture:
            raise ValueError('object_width must be in [0, max_aperture)')

    def flexion(self, closure: float) -> float:
        """Joint angle (rad) at ``closure``: q = c * max_flexion."""
        return closure * self.max_flexion

    def closure(self, flexion: float) -> float:
        """Closure (0 open .. 1 closed) at joint angle ``flexion`` (rad): c = q / max_flexion."""
        return flexion / self.max_flexion

    def grip_torque(self, force: float) -> float:
        """Joint torque (N m) of a grip force (N) at the fingertip, normal to the finger."""
        return force * self.finger_length


class ExtraFinger:
    """State and dynamics of the finger; ``step(dt)`` advances it."""

    axis_names = ('closure',)
    lower = np.zeros(1)
    upper = np.ones(1)

    def __init__(self, parameters: FingerParameters = FingerParameters(), closure: float = 0.0) -> None:
        self.parameters = parameters
        self.max_speed = np.array([parameters.max_speed])
        self.closure = float(np.clip(closure, 0.0, self.contact_closure))
        self.velocity = 0.0
        self.setpoints = Setpoints(np.array([self.closure]), self.lower, self.upper, self.max_speed)

    @property
    def contact_closure(self) -> float:
        """Closure at which the object blocks the finger (1 without an object)."""
        p = self.parameters
        return 1.0 - p.object_width / p.max_aperture if p.object_width > 0 else 1.0

    @property
    def position(self) -> np.ndarray:
        return np.array([self.closure])

    def command(self, command: AxisCommand, dt: float) -> None:
        self.setpoints.apply(command, self.position, dt)

    def hold(self) -> None:
        """Stop where it is; a finger closed on the object keeps squeezing it."""
        squeezing = (self.closure >= self.contact_closure - 1e-9
                     and self.setpoints.values[0] > self.closure)
        if not squeezing:
            self.setpoints.hold(self.position)
        self.velocity = 0.0

    def step(self, dt: float) -> None:
        """Advance by ``dt`` s: first-order response, speed saturation, object contact."""
        p = self.parameters
        setpoint = float(self.setpoints.values[0])
        # Exact discretisation of the first-order lag, then the speed limit.
        response = (setpoint - self.closure) * (1.0 - np.exp(-dt / p.time_constant))
        limit = p.max_speed * dt
        delta = min(max(response, -limit), limit)
        new = min(max(self.closure + delta, 0.0), self.contact_closure)
        self.velocity = (new - self.closure) / dt if dt > 0 else 0.0
        self.closure = new

    @property
    def grasping(self) -> bool:
        p = self.parameters
        return (p.object_width > 0 and self.closure >= self.contact_closure - 1e-9
                and self.setpoints.values[0] > self.contact_closure + p.grasp_tolerance)

    @property
    def grip_force(self) -> float:
        """N, squeeze on the object (0 when not grasping)."""
        if not self.grasping:
            return 0.0
        return self.parameters.grip_stiffness * float(self.setpoints.values[0] - self.contact_closure)

    @property
    def flexion(self) -> float:
        """Joint angle (rad)."""
        return self.parameters.flexion(self.closure)

    def fingertip(self) -> tuple[np.ndarray, float]:
        """Fingertip position (m, finger base frame: x along the open finger, z up) and the
        joint angle q (rad, a rotation about +y: the tip curls down towards -z):
        p = L (cos q, 0, -sin q)."""
        p = self.parameters
        angle = self.flexion
        return np.array([p.finger_length * np.cos(angle), 0.0, -p.finger_length * np.sin(angle)]), angle
