"""Selection + breathing state -> the planar XRA command (seed 002, "The planar XRA").

Frame: the chest frame (x forward, y left, z up, metres), origin anywhere; the XRA base
(rotation axis) is at ``base_position`` and its rotation centre points along azimuth
``heading`` (rad, about +z from +x). The XRA rotates over ``rotation_span`` (36 deg) and
extends a band along the rotated direction.

- rotation (MODE_POSITION, [0, 1]): ``0.5 + (azimuth(target - base) - heading) / span``,
  so 0.5 is the centre and 1 the left (+y) end; clipped at the span's ends.
- extension (MODE_VELOCITY, [-1, 1]): FORWARD moves along end effector -> target
  (+speed while the target lies further out along the band than the end effector, -speed
  when the end effector is past it, 0 within ``arrival_tolerance``), slowing linearly inside
  ``approach_distance`` of the target: a full-speed command held for a belt block (62.5 ms,
  5 mm at 8.5 cm/s) plus the loop's latency would overshoot the tolerance and chatter around
  the target; BACKWARD moves the other way at full speed (away from the target; retracts when
  at it); REST holds (0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gaze_breath_node.core.respiration import STATE_BACKWARD, STATE_FORWARD

#: DoF names of the command (the contract with the planar XRA).
DOF_ROTATION = 'rotation'
DOF_EXTENSION = 'extension'


@dataclass(frozen=True)
class XraGeometry:
    """Where the XRA sits in the chest frame and how far it rotates."""

    base_position: np.ndarray
    heading_rad: float = 0.0
    rotation_span_rad: float = math.radians(36.0)


@dataclass(frozen=True)
class XraCommand:
    """Normalised rotation position and extension velocity."""

    rotation: float
    extension: float
    rotation_clipped: bool


def band_direction(target: np.ndarray, geometry: XraGeometry) -> np.ndarray:
    """Unit vector in the x-y plane from the XRA base towards the target."""
    offset = np.asarray(target, dtype=float)[:2] - np.asarray(geometry.base_position, dtype=float)[:2]
    norm = float(np.hypot(*offset))
    if norm < 1e-9:
        return np.array([math.cos(geometry.heading_rad), math.sin(geometry.heading_rad), 0.0])
    return np.array([offset[0] / norm, offset[1] / norm, 0.0])


def rotation_command(target: np.ndarray, geometry: XraGeometry) -> tuple[float, bool]:
    """Normalised rotation pointing the band at ``target``, and whether it was clipped."""
    direction = band_direction(target, geometry)
    azimuth = math.atan2(direction[1], direction[0]) - geometry.heading_rad
    azimuth = math.atan2(math.sin(azimuth), math.cos(azimuth))
    value = 0.5 + azimuth / geometry.rotation_span_rad
    clipped = min(max(value, 0.0), 1.0)
    return clipped, clipped != value


def extension_command(state: int, end_effector: np.ndarray | None, target: np.ndarray,
                      geometry: XraGeometry, speed: float = 1.0,
                      arrival_tolerance_m: float = 0.002, approach_distance_m: float = 0.0) -> float:
    """Normalised extension velocity for ``state`` (see the module docstring).

    ``end_effector`` None: the end effector is taken to lie between base and target.
    ``approach_distance_m`` 0: FORWARD at full speed up to the tolerance.
    """
    if state not in (STATE_FORWARD, STATE_BACKWARD):
        return 0.0
    if end_effector is None:
        towards, remaining = 1.0, math.inf
    else:
        remaining = float(np.dot(np.asarray(target, dtype=float) - end_effector,
                                 band_direction(target, geometry)))
        towards = 0.0 if abs(remaining) <= arrival_tolerance_m else math.copysign(1.0, remaining)
    if state == STATE_FORWARD:
        approach = 1.0 if approach_distance_m <= 0.0 else min(1.0, abs(remaining) / approach_distance_m)
        return speed * towards * approach
    return -speed * (towards if towards != 0.0 else 1.0)


def xra_command(state: int, end_effector: np.ndarray | None, target: np.ndarray,
                geometry: XraGeometry, speed: float = 1.0,
                arrival_tolerance_m: float = 0.002, approach_distance_m: float = 0.0) -> XraCommand:
    """Rotation towards the target and extension from the breathing state."""
    rotation, clipped = rotation_command(target, geometry)
    extension = extension_command(state, end_effector, target, geometry, speed, arrival_tolerance_m,
                                  approach_distance_m)
    return XraCommand(rotation, extension, clipped)
