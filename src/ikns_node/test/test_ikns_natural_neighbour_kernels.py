"""The per-query natural-neighbour path calling numpy's kernels directly (``np.add.reduce``,
``c_einsum``, the ``det`` gufunc, max-then-min for ``np.clip``) against the wrapper calls it
replaced, written out here as they stood before (``_Reference``): bit-for-bit equal weights,
inside flags and hull distances over random sites, queries inside, outside and on the hull, at
sites, on Delaunay faces (the nudge) and box-corner calibrations, with both fallbacks."""

from __future__ import annotations

import numpy as np
import pytest

from ikns_node.core.natural_neighbour import (
    _COFACTOR_ROWS,
    _CROSS_A,
    _CROSS_B,
    _CROSS_C,
    _CROSS_D,
    _FIRST_CORNER,
    _NUDGE,
    _NUMERATOR,
    _OPPOSITE_PAIR,
    _SITE_TOLERANCE,
    NaturalNeighbourInterpolator,
)


class _Reference(NaturalNeighbourInterpolator):
    """The query path with numpy's public wrappers (the implementation before)."""

    def nearest_hull_point(self, x):
        x = np.asarray(x, dtype=float)
        a, e = self._facet_a, self._facet_edges
        rhs = np.sum(e * (x - a)[:, None, :], axis=2)
        uv = np.sum(self._facet_gram_inverse * rhs[:, None, :], axis=2)
        inside = (uv >= 0).all(axis=1) & (uv.sum(axis=1) <= 1)
        on_plane = a + uv[:, :1] * e[:, 0] + uv[:, 1:] * e[:, 1]
        start, edge = self._facet_corners, self._boundary_edges
        t = np.clip(np.sum((x - start) * edge, axis=2) / self._boundary_lengths2, 0.0, 1.0)
        on_edges = start + t[..., None] * edge
        candidates = np.concatenate([on_plane[:, None], on_edges], axis=1)
        distance2 = np.sum((candidates - x) ** 2, axis=2)
        distance2[~inside, 0] = np.inf
        facet, which = np.unravel_index(int(np.argmin(distance2)), distance2.shape)
        return candidates[facet, which]

    def weights_and_inside(self, x):
        x = np.asarray(x, dtype=float)
        inside = self.inside(x)
        self.last_hull_distance = 0.0
        if not inside:
            boundary = self.nearest_hull_point(x) if self.fallback == 'nearest' else self.radial_hull_point(x)
            if self.fallback == 'nearest':
                self.last_hull_distance = float(np.linalg.norm(boundary - x))
            else:
                self.last_hull_distance = self.hull_distance(x)
            x = boundary + self.hull_margin * (self._mean - boundary)
        offset = self._points - x
        distance2 = np.einsum('ij,ij->i', offset, offset)
        sites = len(self.sites)
        nearest = int(np.argmin(distance2[:sites]))
        if distance2[nearest] <= (_SITE_TOLERANCE * self.scale) ** 2:
            out = np.zeros(sites)
            out[nearest] = 1.0
            return out, inside
        cavity = np.flatnonzero(distance2[sites:] < self._radius2)
        if cavity.size == 0:
            cavity = np.array([max(int(self.triangulation.find_simplex(x)), 0)])
        return self._stolen_volume_weights(x, cavity), inside

    def _stolen_volume_weights(self, x, cavity):
        corners, centre, orientation, plane_limit, vertices = self._gathered(cavity)
        q, pairs, denominator = self._face_terms(x, corners)
        if (np.abs(denominator) <= plane_limit).any():
            x = x + _NUDGE * self.scale * self._unit(self.sites[vertices].mean(axis=0) - x)
            q, pairs, denominator = self._face_terms(x, corners)
        count = len(cavity)
        squared = np.einsum('kvj,kvj->kv', q, q)
        numerator = _NUMERATOR @ (squared[:, :, None, None] * pairs[:, None]).reshape(count, 24, 3)
        relative = orientation * ((x + numerator / denominator[..., None]) - centre)
        stolen = np.linalg.det(relative[:, _COFACTOR_ROWS, :])
        out = np.bincount(vertices, weights=stolen.ravel(), minlength=len(self.sites))
        out = np.maximum(out / out.sum(), 0.0)
        return out / out.sum()

    @staticmethod
    def _face_terms(x, corners):
        q = corners - x
        flat = q.reshape(len(corners), 12)
        pairs = flat[:, _CROSS_A] * flat[:, _CROSS_B] - flat[:, _CROSS_C] * flat[:, _CROSS_D]
        denominator = 2.0 * np.einsum('kfj,kfj->kf', q[:, _FIRST_CORNER], pairs[:, _OPPOSITE_PAIR])
        return q, pairs, denominator


def _box_corner_sites(rng):
    corners = np.array([[x, y, z] for x in (0.24, 0.36) for y in (-0.13, 0.03) for z in (-0.26, -0.14)])
    centres = np.array([[0.30, -0.05, -0.14], [0.30, -0.05, -0.26]])
    return np.concatenate([corners, centres]) + rng.normal(0.0, 0.001, size=(10, 3))


def _queries(sites, tetrahedra, rng, count):
    """Inside (convex combinations), around the hull (an enlarged box), at sites, on faces."""
    inside = rng.dirichlet(np.ones(len(sites)), size=count) @ sites
    low, high = sites.min(axis=0), sites.max(axis=0)
    around = rng.uniform(low - 0.5 * (high - low), high + 0.5 * (high - low), size=(count, 3))
    on_faces = sites[tetrahedra[:, :3]].mean(axis=1)[:count]
    return np.concatenate([inside, around, sites, on_faces])


@pytest.mark.parametrize('fallback', ['nearest', 'radial'])
@pytest.mark.parametrize('seed', range(6))
def test_direct_kernels_equal_the_wrappers_bit_for_bit(seed, fallback):
    rng = np.random.default_rng(seed)
    sites = _box_corner_sites(rng) if seed == 0 else rng.uniform(size=(int(rng.integers(5, 31)), 3))
    fast = NaturalNeighbourInterpolator(sites, fallback=fallback)
    reference = _Reference(sites, fallback=fallback)
    outside = 0
    for x in _queries(sites, fast.triangulation.simplices, rng, 150):
        weights, inside = fast.weights_and_inside(x)
        expected, expected_inside = reference.weights_and_inside(x)
        assert inside == expected_inside
        np.testing.assert_array_equal(weights, expected)
        assert fast.last_hull_distance == reference.last_hull_distance
        if not inside:
            outside += 1
            np.testing.assert_array_equal(fast.nearest_hull_point(x), reference.nearest_hull_point(x))
    assert outside >= 30  # the fallback path was exercised
