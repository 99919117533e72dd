"""Online IKNS decoder: natural-neighbour interpolation and eq. 2 (seed 000, section 4.2.3).

c = (Z-hat q - m-hat) / |M-hat - m-hat|, clipped to [0, 1], where Z-hat, m-hat, M-hat are the
Sibson interpolation of the clusters' Z_j, m_j, M_j at the current hand position.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ikns_node.core.calibration import IknsCalibration
from ikns_node.core.natural_neighbour import NaturalNeighbourInterpolator

#: |M-hat - m-hat| below this (radians) is treated as no range (c = 0, reported as clipped).
_MIN_RANGE = 1e-9


@dataclass(frozen=True)
class Decoded:
    """One decoder output: c in [0, 1], the unclipped value, and whether it was clipped or
    extrapolated (hand outside the centroids' hull)."""

    control: float
    raw: float
    clipped: bool
    outside_hull: bool


class IknsDecoder:
    """Pure function of (q, hand position) once built from a calibration."""

    def __init__(self, calibration: IknsCalibration) -> None:
        self.calibration = calibration
        self.interpolator = NaturalNeighbourInterpolator(calibration.centroids)
        # One table so a single weighted sum interpolates Z, m and M together.
        self._table = np.column_stack([calibration.null_space_direction,
                                       calibration.minimum, calibration.maximum])

    def decode(self, q: np.ndarray, hand_position: np.ndarray) -> Decoded:
        """Eq. 2 at joint angles q (J,) radians and hand position (3,) metres."""
        weights, inside = self.interpolator.weights_and_inside(hand_position)
        interpolated = weights @ self._table
        direction, low, high = interpolated[:-2], interpolated[-2], interpolated[-1]
        span = abs(high - low)
        raw = float((direction @ q - low) / span) if span > _MIN_RANGE else 0.0
        control = min(max(raw, 0.0), 1.0)
        return Decoded(control, raw, control != raw or span <= _MIN_RANGE, not inside)
