"""The precomputed natural-neighbour path against the earlier per-query construction.

``_reference_weights`` is the earlier implementation of ``NaturalNeighbourInterpolator.weights``
(circumcentres of x and each cavity face built per query, based at x), kept here as the
reference, generic over the float type so that it can also run in 80-bit extended precision
(the module's closed-form helpers keep the input's float type).
"""

from __future__ import annotations

import numpy as np
import pytest

# The closed-form helpers the earlier implementation used (unchanged, pure numpy).
from ikns_node.core.natural_neighbour import NaturalNeighbourInterpolator, _circumcentres, _cross, _triple

_FACES = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])


def _reference_weights(interpolator, x, dtype=float):
    """The earlier weights(x) (hull test and fallback point as given by ``interpolator``)."""
    x = np.asarray(x, dtype=float)
    if not interpolator.inside(x):
        x = interpolator.project_inside(x)
    sites, tetrahedra, scale = interpolator.sites.astype(dtype), interpolator.triangulation.simplices, \
        interpolator.scale
    x = x.astype(dtype)
    corners_all = sites[tetrahedra]
    circumcentre = _circumcentres(corners_all)
    radius2 = np.sum((corners_all[:, 0, :] - circumcentre) ** 2, axis=1)
    distance2 = np.sum((sites - x) ** 2, axis=1)
    nearest = int(np.argmin(distance2))
    if distance2[nearest] <= (1e-9 * scale) ** 2:
        out = np.zeros(len(sites))
        out[nearest] = 1.0
        return out, np.inf
    conflict = np.sum((circumcentre - x) ** 2, axis=1) < radius2
    cavity = tetrahedra[conflict]
    corners = sites[cavity]
    face_vertices = corners[:, _FACES, :]
    normals = _cross(face_vertices[..., 1, :] - face_vertices[..., 0, :],
                     face_vertices[..., 2, :] - face_vertices[..., 0, :])
    heights = np.einsum('kfj,kfj->kf', normals, x - face_vertices[..., 0, :])
    norms = np.sqrt(np.sum(normals * normals, axis=-1))
    if np.any(np.abs(heights) <= 1e-9 * scale * norms):
        centre = corners.reshape(-1, 3).mean(axis=0) - x
        x = x + 1e-7 * scale * centre / np.sqrt(np.sum(centre * centre))
    k = len(cavity)
    simplex = np.concatenate([np.broadcast_to(x, (k, 4, 1, 3)), face_vertices], axis=2).reshape(k * 4, 4, 3)
    relative = _circumcentres(simplex).reshape(k, 4, 3) - circumcentre[conflict][:, None, :]
    edges = corners[:, 1:, :] - corners[:, :1, :]
    orientation = np.sign(_triple(edges[:, 0], edges[:, 1], edges[:, 2]))
    r0, r1, r2, r3 = (relative[:, i, :] for i in range(4))
    stolen = np.stack([_triple(r1, r2, r3), -_triple(r0, r2, r3),
                       _triple(r0, r1, r3), -_triple(r0, r1, r2)], axis=1) * -orientation[:, None]
    out = np.zeros(len(sites), dtype=dtype)
    np.add.at(out, cavity.ravel(), stolen.ravel())
    out = np.clip(out / out.sum(), 0.0, None)
    # Distance (in units of the scale) from x to the nearest cavity face plane: where the
    # circumcentres g go to infinity and float64 evaluations lose digits.
    clearance = float(np.min(np.abs(heights) / norms)) / scale
    return (out / out.sum()).astype(float), clearance


def _queries(interpolator, rng, count):
    """Half convex combinations of the sites (inside), half uniform in an enlarged box
    (mostly outside the hull)."""
    sites = interpolator.sites
    inside = rng.dirichlet(np.ones(len(sites)), size=count // 2) @ sites
    low, high = sites.min(axis=0), sites.max(axis=0)
    box = rng.uniform(low - 0.5 * (high - low), high + 0.5 * (high - low), size=(count - count // 2, 3))
    return np.concatenate([inside, box])


@pytest.mark.parametrize('seed', range(6))
def test_fast_weights_equal_the_reference_where_well_conditioned(seed):
    rng = np.random.default_rng(seed)
    interpolator = NaturalNeighbourInterpolator(rng.uniform(size=(int(rng.integers(6, 31)), 3)))
    outside = compared = 0
    for x in _queries(interpolator, rng, 200):
        reference, clearance = _reference_weights(interpolator, x)
        fast, inside = interpolator.weights_and_inside(x)
        assert inside == interpolator.inside(x)
        outside += not inside
        # Everywhere: equal up to float64 rounding amplified near cavity face planes.
        assert np.abs(fast - reference).max() <= 1e-9
        if clearance >= 1e-3:
            compared += 1
            assert np.abs(fast - reference).max() <= 1e-12
    assert outside >= 50 and compared >= 50  # both regimes were exercised


@pytest.mark.skipif(np.finfo(np.longdouble).eps > 1e-18, reason='needs 80-bit long double')
def test_fast_weights_are_at_least_as_accurate_as_the_reference():
    # Against the reference evaluated in extended precision (the same formulas with 11 more
    # bits), over inside and outside queries: the worst error is no larger than the earlier
    # implementation's.
    fast_errors, reference_errors = [], []
    for seed in range(6):
        rng = np.random.default_rng(100 + seed)
        interpolator = NaturalNeighbourInterpolator(rng.uniform(size=(int(rng.integers(6, 31)), 3)))
        for x in _queries(interpolator, rng, 200):
            exact, _ = _reference_weights(interpolator, x, np.longdouble)
            fast_errors.append(np.abs(interpolator.weights(x) - exact).max())
            reference_errors.append(np.abs(_reference_weights(interpolator, x)[0] - exact).max())
    assert max(fast_errors) <= max(reference_errors) + 1e-12
    assert np.percentile(fast_errors, 99) <= 1e-12


@pytest.mark.skipif(np.finfo(np.longdouble).eps > 1e-18, reason='needs 80-bit long double')
def test_fast_weights_keep_the_reference_accuracy_on_box_corner_calibrations():
    # The seed's calibration points for N = 10: a box's 8 corners and 2 face centres (here
    # with 1 mm of jitter). Co-planar and co-spherical points give flat tetrahedra and face
    # planes through the box, near which g is far away and the volumes cancel.
    rng = np.random.default_rng(7)
    corners = np.array([[x, y, z] for x in (0.24, 0.36) for y in (-0.13, 0.03) for z in (-0.26, -0.14)])
    centres = np.array([[0.30, -0.05, -0.14], [0.30, -0.05, -0.26]])
    interpolator = NaturalNeighbourInterpolator(np.concatenate([corners, centres])
                                                + rng.normal(0.0, 0.001, size=(10, 3)))
    fast_errors, reference_errors = [], []
    for x in rng.uniform(corners.min(axis=0), corners.max(axis=0), size=(300, 3)):
        exact, _ = _reference_weights(interpolator, x, np.longdouble)
        fast_errors.append(np.abs(interpolator.weights(x) - exact).max())
        reference_errors.append(np.abs(_reference_weights(interpolator, x)[0] - exact).max())
    assert max(fast_errors) <= 2.0 * max(reference_errors) + 1e-12
    assert np.median(fast_errors) <= 2.0 * np.median(reference_errors) + 1e-15


def test_fast_weights_at_sites_and_on_faces_match_the_reference():
    # The degenerate branches: a query at a site, and one on a Delaunay face (nudged).
    interpolator = NaturalNeighbourInterpolator(np.random.default_rng(3).uniform(size=(12, 3)))
    for index, site in enumerate(interpolator.sites):
        weights = interpolator.weights(site)
        assert weights[index] == 1.0 and weights.sum() == 1.0
    tri = interpolator.triangulation
    for simplex in range(5):
        on_face = interpolator.sites[tri.simplices[simplex, :3]].mean(axis=0)
        reference, _ = _reference_weights(interpolator, on_face)
        assert np.abs(interpolator.weights(on_face) - reference).max() <= 1e-6
