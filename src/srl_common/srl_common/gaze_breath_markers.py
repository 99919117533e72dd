"""Markers of the gaze/breath HMI (seed 002): the gaze ray, the targets and the breathing state
(no rclpy; messages are read by field name, so rclpy and rosbags messages both do).

* ``gaze/ray``: an arrow from the eye along the gaze, ``ray_length`` m, in the ray's frame;
  more opaque the higher the tracker confidence.
* ``gaze/targets`` (+ ``gaze/target_labels``): each target's selection sphere (radius r),
  green when selected, yellow while the gaze dwells on it, blue otherwise; targets gone
  since the last set are deleted.
* ``breath/state``: a gauge at ``breath_position`` in ``breath_frame``: a bar whose top is the
  filtered belt signal, with the lower threshold at 1/4 and the upper at 3/4 of
  ``gauge_height`` (level = h (1/4 + (s - lower) / (2 (upper - lower))), clipped to [0, h]),
  coloured by the state (green FORWARD, red BACKWARD, grey REST, orange before calibration),
  and the state's name above it.

``GazeBreathMarkers`` keeps the latest of each input and builds the markers on a tick; the
relay node ``srl_bringup.live.gaze_breath_markers`` and its offline core drive it (a later
change can call the same builders from the decoder itself).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from srl_common.conversions import InvalidMessage
from srl_common.markers import Marker, arrow, cube, delete, line_strip, sphere, text

RAY = (0.1, 0.9, 0.9)
SELECTED = (0.2, 0.9, 0.3, 0.6)
CANDIDATE = (1.0, 0.9, 0.2, 0.5)
TARGET = (0.3, 0.6, 1.0, 0.35)
LABEL = (1.0, 1.0, 1.0, 1.0)
#: BreathingState.state -> (name, colour).
STATES = {0: ('REST', (0.6, 0.6, 0.6, 0.9)), 1: ('FORWARD', (0.2, 0.9, 0.3, 0.9)),
          2: ('BACKWARD', (0.9, 0.3, 0.2, 0.9))}
UNCALIBRATED = ('CALIBRATING', (1.0, 0.6, 0.1, 0.9))


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _xyz(point: Any) -> np.ndarray:
    return np.array([point.x, point.y, point.z], dtype=float)


def gaze_ray_markers(ray: Any, length: float) -> list[Marker]:
    """The ray (GazeRay) as an arrow; ``InvalidMessage`` for a non-finite or zero direction."""
    origin, direction = _xyz(ray.origin), _xyz(ray.direction)
    if not _finite(*origin, *direction, float(ray.confidence)):
        raise InvalidMessage('non_finite', 'gaze ray with NaN or infinity: not drawn')
    norm = float(np.linalg.norm(direction))
    if norm == 0.0:
        raise InvalidMessage('zero_direction', 'gaze ray with a zero direction: not drawn')
    alpha = 0.3 + 0.7 * min(max(float(ray.confidence), 0.0), 1.0)
    return [arrow('gaze/ray', 0, ray.header.frame_id, origin, origin + length * direction / norm, 0.005,
                  (*RAY, alpha))]


def check_targets(targets: Any) -> None:
    """``InvalidMessage`` for a GazeTargetArray with a non-finite centre or a negative radius."""
    for target in targets.targets:
        if not _finite(*_xyz(target.position), float(target.radius)):
            raise InvalidMessage('non_finite', f'gaze target {target.id!r} with NaN or infinity: '
                                 'targets not drawn')
        if target.radius < 0:
            raise InvalidMessage('range', f'gaze target {target.id!r} with radius {target.radius} < 0: '
                                 'targets not drawn')


def gaze_target_markers(targets: Any, selection: Any | None, previous_count: int = 0) -> list[Marker]:
    """Each target's sphere and label, coloured by the selection (GazeSelection or None);
    markers of targets beyond the current set (up to ``previous_count``) deleted."""
    frame = targets.header.frame_id
    selected = selection.target_id if selection is not None and selection.selected else None
    candidate = selection.candidate_id if selection is not None else None
    markers = []
    for k, target in enumerate(targets.targets):
        colour = SELECTED if target.id == selected else CANDIDATE if target.id == candidate else TARGET
        centre = _xyz(target.position)
        markers.append(sphere('gaze/targets', k, frame, centre, target.radius, colour))
        above = centre + np.array([0.0, 0.0, target.radius + 0.02])
        markers.append(text('gaze/target_labels', k, frame, above, target.id, 0.02, LABEL))
    for k in range(len(targets.targets), previous_count):
        markers += [delete('gaze/targets', k, frame), delete('gaze/target_labels', k, frame)]
    return markers


def gauge_level(signal: float, lower: float, upper: float, height: float) -> float:
    """Bar height (m) of the belt signal: lower threshold at h/4, upper at 3h/4, clipped."""
    if not upper > lower:
        return height / 2
    return min(max(height * (0.25 + 0.5 * (signal - lower) / (upper - lower)), 0.0), height)


def breathing_state_markers(state: Any, frame_id: str, position: Any, height: float) -> list[Marker]:
    """The gauge of a BreathingState; ``InvalidMessage`` for a non-finite signal or threshold."""
    values = (float(state.filtered_signal), float(state.lower_threshold), float(state.upper_threshold))
    if not _finite(*values):
        raise InvalidMessage('non_finite', 'breathing state with NaN or infinity: not drawn')
    name, colour = STATES.get(int(state.state), STATES[0]) if state.calibrated else UNCALIBRATED
    base = np.asarray(position, dtype=float)
    level = gauge_level(*values, height)
    width = 0.02
    bar = max(level, 1e-3)  # a zero-height cube is not drawn

    def tick(z: float) -> list[np.ndarray]:
        return [base + np.array([0.0, -width, z]), base + np.array([0.0, width, z])]

    return [
        cube('breath/state', 0, frame_id, base + np.array([0.0, 0.0, bar / 2]), (width, width, bar), colour),
        line_strip('breath/state', 1, frame_id, tick(height / 4), 0.004, LABEL),
        line_strip('breath/state', 2, frame_id, tick(3 * height / 4), 0.004, LABEL),
        text('breath/state', 3, frame_id, base + np.array([0.0, 0.0, height + 0.03]), name, 0.025, colour),
    ]


@dataclass
class MarkerSettings:
    """The relay's parameters (SI units)."""

    ray_length: float = 1.0                                  # m
    breath_frame: str = 'chest'
    breath_position: tuple[float, float, float] = (0.0, -0.3, 0.3)  # m, gauge foot in breath_frame
    gauge_height: float = 0.2                                # m


class GazeBreathMarkers:
    """Latest ray, targets, selection and breathing state -> the markers of one tick.

    ``ray``/``targets``/``breath`` raise ``InvalidMessage`` for input that cannot be drawn (the
    previous input stays); ``selection`` only recolours the targets.
    """

    def __init__(self, settings: MarkerSettings) -> None:
        self.settings = settings
        self._ray: list[Marker] = []
        self._targets: Any = None
        self._selection: Any = None
        self._breath: list[Marker] = []
        self._drawn_targets = 0  # targets in the last markers built (their ids to delete)

    def ray(self, msg: Any) -> None:
        self._ray = gaze_ray_markers(msg, self.settings.ray_length)

    def targets(self, msg: Any) -> None:
        check_targets(msg)
        self._targets = msg

    def selection(self, msg: Any) -> None:
        self._selection = msg

    def breath(self, msg: Any) -> None:
        s = self.settings
        self._breath = breathing_state_markers(msg, s.breath_frame, s.breath_position, s.gauge_height)

    def markers(self) -> list[Marker]:
        """Everything known so far (empty before any input)."""
        markers = list(self._ray)
        if self._targets is not None:
            markers += gaze_target_markers(self._targets, self._selection, self._drawn_targets)
            self._drawn_targets = len(self._targets.targets)
        return markers + self._breath
