"""Online IKNS decoder: natural-neighbour interpolation and eq. 2 (seed 000, section 4.2.3).

c = (Z-hat q - m-hat) / |M-hat - m-hat|, clipped to [0, 1], where Z-hat, m-hat, M-hat are the
Sibson interpolation of the clusters' Z_j, m_j, M_j at the current hand position.

Outside the calibrated hull (the convex hull of the centroids) Z-hat, m-hat and M-hat are
those of the nearest hull point (``NaturalNeighbourInterpolator``, ``fallback='nearest'``):
c is continuous as the hand crosses the hull and moves outside it, bounded to [0, 1], and
its gain is bounded by the in-hull one: per radian of joint motion along the null space,
|dc/dtheta| = |Z-hat . n| / |M-hat - m-hat| <= |Z-hat| / |M-hat - m-hat|, the value at a hull
point, since Z-hat, m-hat and M-hat are convex combinations of the clusters' (no
extrapolation). What still changes outside is the arm's own geometry (joint motion per
radian of elbow swivel), which no choice of Z, m, M can undo.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ikns_node.core.calibration import IknsCalibration
from ikns_node.core.natural_neighbour import NaturalNeighbourInterpolator
from ikns_node.core.natural_neighbour import warm_up as warm_up_interpolation
from ikns_node.core.sibson_kernel import NO_CAVITY, OK, sibson_weights
from srl_common.compiled import kernel

#: |M-hat - m-hat| below this (radians) is treated as no range (c = 0, reported as clipped).
_MIN_RANGE = 1e-9


@kernel
def equation_2(weights, table, q, min_range):
    """(raw c, |M-hat - m-hat|) from the Sibson weights (N,), the table [Z_j, m_j, M_j] (N, J + 2)
    and q (J,): Z-hat, m-hat, M-hat = sum_j w_j row_j (sites in order), raw = (Z-hat . q - m-hat)
    / |M-hat - m-hat| (joints in order), 0 when the span is <= ``min_range``."""
    joints = q.shape[0]
    dot = 0.0
    for k in range(joints):
        interpolated = 0.0
        for j in range(weights.shape[0]):
            interpolated += weights[j] * table[j, k]
        dot += interpolated * q[k]
    low = 0.0
    high = 0.0
    for j in range(weights.shape[0]):
        low += weights[j] * table[j, joints]
        high += weights[j] * table[j, joints + 1]
    span = abs(high - low)
    return ((dot - low) / span if span > min_range else 0.0), span


@kernel
def _decode(hand, q, sites, tets, vertices, hull, facets, settings, table, min_range, weights, used):
    """Sibson weights at the hand position (``sibson_kernel.sibson_weights``) and eq. 2 in one
    call: (status, inside, hull distance, raw c, span)."""
    status, inside, distance = sibson_weights(hand, sites, tets, vertices, hull, facets, settings, -1,
                                              weights, used)
    if status != OK:
        return status, inside, distance, 0.0, 0.0
    raw, span = equation_2(weights, table, q, min_range)
    return status, inside, distance, raw, span


class Decoded(NamedTuple):
    """One decoder output: c in [0, 1], the unclipped value, whether it was clipped, whether the
    hand was outside the centroids' hull, and how far outside (m; 0 inside)."""

    control: float
    raw: float
    clipped: bool
    outside_hull: bool
    hull_distance: float = 0.0


class IknsDecoder:
    """Pure function of (q, hand position) once built from a calibration."""

    def __init__(self, calibration: IknsCalibration, fallback: str = 'nearest') -> None:
        self.calibration = calibration
        self.interpolator = NaturalNeighbourInterpolator(calibration.centroids, fallback=fallback)
        # One table so a single weighted sum interpolates Z, m and M together.
        self._table = np.ascontiguousarray(np.column_stack(
            [calibration.null_space_direction, calibration.minimum, calibration.maximum]), dtype=float)
        self._weights, self._used = np.empty(len(calibration.centroids)), np.empty(3)

    def decode(self, q: np.ndarray, hand_position: np.ndarray) -> Decoded:
        """Eq. 2 at joint angles q (J,) radians and hand position (3,) metres.

        One kernel call with the nearest fallback; the interpolator's own path (the same
        kernel) for the radial one and the rare query with no cavity (on the hull up to
        rounding), whose weights then go through the same ``equation_2``."""
        q = np.asarray(q, dtype=float)
        interpolator = self.interpolator
        status = NO_CAVITY
        if interpolator.fallback == 'nearest':
            i = interpolator
            status, inside, distance, raw, span = _decode(
                np.asarray(hand_position, dtype=float), q, i.sites, i._tets, i._tetrahedra, i._hull_table,
                i._facets, i._settings, self._table, _MIN_RANGE, self._weights, self._used)
            interpolator.last_hull_distance = distance
        if status != OK:
            weights, inside = interpolator.weights_and_inside(hand_position)
            raw, span = equation_2(weights, self._table, q, _MIN_RANGE)
        control = min(max(raw, 0.0), 1.0)
        return Decoded(control, raw, control != raw or span <= _MIN_RANGE, not inside,
                       interpolator.last_hull_distance)


def warm_up() -> None:
    """Compile (or load from numba's cache) the decoder's kernels (at configure)."""
    warm_up_interpolation()
    equation_2(np.ones(1), np.ones((1, 3)), np.ones(1), _MIN_RANGE)
    sites = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.3, 0.3, 0.3]])
    calibration = IknsCalibration(tuple(f'j{i}' for i in range(7)), sites, np.ones((5, 7)), np.zeros(5),
                                  np.ones(5), np.ones(5), np.full(5, 100), 0.05)
    IknsDecoder(calibration).decode(np.zeros(7), np.array([0.2, 0.2, 0.1]))
