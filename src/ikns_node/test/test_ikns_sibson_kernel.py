"""The compiled Sibson kernel (``ikns_node.core.sibson_kernel``, called by
``NaturalNeighbourInterpolator``) against the numpy per-query path it replaced, kept here verbatim
as ``NumpyReference`` (the earlier interpolator without its batch path).

The kernel does the reference's operations, but numpy's dot products (einsum, BLAS matmul) sum
in their own order and its determinant comes from an LU factorisation (exp of the log-
determinant), the kernel's from the cofactor expansion. Stated tolerance: weights within 1e-12
where x is clear of every cavity face plane (relative distance >= 1e-3: the stolen volumes are
then well conditioned, float64 rounding of O(10) terms), within 1e-9 everywhere else except where
the two paths' plane tests decide the nudge differently (|2 q_a . (q_b x q_c)| within rounding of
the limit), where the query moves by the nudge (1e-7 of the scale) and the weights by that order
(1e-5 stated: the interpolant's slope times the nudge). Inside flags equal, hull distances and
nearest hull points within 1e-12 m. The independent references (Voronoi volumes of scipy's
Voronoi cells, the extended-precision construction) are in ``test_ikns_core`` and
``test_ikns_natural_neighbour_speed``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.linalg import _umath_linalg
from scipy.spatial import ConvexHull, Delaunay, QhullError

from ikns_node.core import simulation as sim
from ikns_node.core.calibration import IknsCalibration
from ikns_node.core.decoder import IknsDecoder
from ikns_node.core.natural_neighbour import NaturalNeighbourInterpolator
from ikns_node.core.sibson_kernel import OK, sibson_weights

_add = np.add.reduce
_all = np.logical_and.reduce
_einsum = np._core.multiarray.c_einsum

_SITE_TOLERANCE = 1e-9
_PLANE_TOLERANCE = 1e-9
_NUDGE = 1e-7


#: The other three of 0..3: the vertices of the face opposite vertex i, and the faces
#: (new vertices g) that contain vertex i.
_OTHERS = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])
#: Vertex j takes -(-1)^j times the determinant of the other three rows (a cofactor):
#: the other rows, with the first two swapped where that sign is negative.
_COFACTOR_ROWS = np.array([[2, 1, 3], [0, 2, 3], [1, 0, 3], [0, 1, 2]])
_NEXT = np.array([1, 2, 0])
_PREV = np.array([2, 0, 1])

#: The six corner pairs (a, b), a < b, of a tetrahedron, and the flat indices of
#: q_a x q_b = q_a[next] q_b[prev] - q_a[prev] q_b[next] into the (K, 12) corner array.
_PAIRS = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
_CROSS_A, _CROSS_B, _CROSS_C, _CROSS_D = (
    np.array([[3 * pair[side] + int(component[j]) for j in range(3)] for pair in _PAIRS])
    for side, component in ((0, _NEXT), (1, _PREV), (0, _PREV), (1, _NEXT)))


def _face_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each face (a, b, c) = _OTHERS[i]: its first corner a, the pair (b, c), and the
    (4, 24) map from |q_v|^2 (q_p x q_p') over (corner v, pair) to the circumcentre's
    numerator |q_a|^2 q_b x q_c + |q_b|^2 q_c x q_a + |q_c|^2 q_a x q_b."""
    numerator = np.zeros((4, 4, 6))
    for face, (a, b, c) in enumerate(_OTHERS):
        numerator[face, a, _PAIRS.index((b, c))] = 1.0
        numerator[face, b, _PAIRS.index((a, c))] = -1.0  # q_c x q_a = -(q_a x q_c)
        numerator[face, c, _PAIRS.index((a, b))] = 1.0
    first = _OTHERS[:, 0]
    opposite = np.array([_PAIRS.index((int(b), int(c))) for _, b, c in _OTHERS])
    return first, opposite, numerator.reshape(4, 24)


_FIRST_CORNER, _OPPOSITE_PAIR, _NUMERATOR = _face_tables()


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """u x v over the last axis (np.cross costs ~40 us per call in Python overhead)."""
    return u[..., _NEXT] * v[..., _PREV] - u[..., _PREV] * v[..., _NEXT]


def _triple(u: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
    """u . (v x w) over the last axis (six times the signed tetrahedron volume)."""
    return np.sum(u * _cross(v, w), axis=-1)


def _circumcentres(points: np.ndarray) -> np.ndarray:
    """Circumcentres of K tetrahedra given as (K, 4, 3) vertex arrays (closed form)."""
    base = points[:, 0, :]
    u, v, w = (points[:, i, :] - base for i in (1, 2, 3))
    vw, wu, uv = _cross(v, w), _cross(w, u), _cross(u, v)
    numerator = (np.sum(u * u, axis=1)[:, None] * vw + np.sum(v * v, axis=1)[:, None] * wu
                 + np.sum(w * w, axis=1)[:, None] * uv)
    return base + numerator / (2.0 * np.sum(u * vw, axis=1))[:, None]


class NumpyReference:
    """Sibson interpolation of per-site values over sites in 3D.

    ``sites``: (N, 3) points, N >= 4, not all coplanar. ``values`` passed to
    ``interpolate`` are (N, ...) arrays (one row per site).
    """

    def __init__(self, sites: np.ndarray, hull_margin: float = 1e-3, fallback: str = 'nearest') -> None:
        if fallback not in ('nearest', 'radial'):
            raise ValueError(f"fallback {fallback!r} must be 'nearest' or 'radial'")
        self.fallback = fallback
        self.last_hull_distance = 0.0
        sites = np.asarray(sites, dtype=float)
        if sites.ndim != 2 or sites.shape[1] != 3:
            raise ValueError(f'sites must be an N x 3 array, got shape {sites.shape}')
        if sites.shape[0] < 4:
            raise ValueError(
                f'{sites.shape[0]} sites cannot be triangulated in 3D (at least 4 not in one '
                'plane are needed): calibrate at more points')
        if not np.isfinite(sites).all():
            raise ValueError('sites contain NaN or infinity')
        try:
            self.triangulation = Delaunay(sites)
            self._hull = ConvexHull(sites)
        except QhullError:
            raise ValueError(
                'the sites lie in one plane or line and span no volume: place calibration '
                'points on the corners of a 3D box (different heights, depths and widths)') from None
        self.sites = sites
        self.scale = float(np.max(np.ptp(sites, axis=0)))
        self.hull_margin = float(hull_margin)
        self._mean = sites.mean(axis=0)
        self._hull_normals = self._hull.equations[:, :3]
        self._hull_offsets = self._hull.equations[:, 3]
        self._inside_tolerance = 1e-12 * self.scale
        # Slack of the sites' mean to each hull plane (the fallback's ray starts there).
        self._mean_slack = -(self._hull_normals @ self._mean + self._hull_offsets)
        # The hull's triangles as corner a and edges b - a, c - a (nearest-point fallback).
        triangles = sites[self._hull.simplices]
        self._facet_a = triangles[:, 0]
        self._facet_edges = triangles[:, 1:] - triangles[:, :1]
        gram = np.einsum('fik,fjk->fij', self._facet_edges, self._facet_edges)
        self._facet_gram_inverse = np.linalg.inv(gram)
        self._facet_corners = triangles
        self._boundary_edges = np.roll(triangles, -1, axis=1) - triangles
        self._boundary_lengths2 = np.einsum('fek,fek->fe', self._boundary_edges, self._boundary_edges)
        self._tetrahedra = self.triangulation.simplices
        self._precompute_faces(sites[self._tetrahedra])

    def _precompute_faces(self, corners: np.ndarray) -> None:
        """The query-independent parts of every tetrahedron and face (module docstring)."""
        self._circumcentre = _circumcentres(corners)
        self._radius2 = np.sum((corners[:, 0, :] - self._circumcentre) ** 2, axis=1)
        # Sites and circumcentres together, so one pass gives both squared distances to x.
        self._points = np.concatenate([self.sites, self._circumcentre])
        face_vertices = corners[:, _OTHERS, :]                    # (T, 4, 3, 3), face i opposite v_i
        normal = _cross(face_vertices[..., 1, :] - face_vertices[..., 0, :],
                        face_vertices[..., 2, :] - face_vertices[..., 0, :])
        # |2 q_a . (q_b x q_c)| = 12 |volume of x and the face| at the plane tolerance.
        self._plane_limit = 2.0 * _PLANE_TOLERANCE * self.scale * np.linalg.norm(normal, axis=-1)
        edges = corners[:, 1:, :] - corners[:, :1, :]
        # Orientation s of each tetrahedron: the stolen volumes are -s times the cofactors of
        # the rows g_i - c_T; scaling the rows by s leaves the cofactors times s^3 = s.
        self._orientation = np.sign(_triple(edges[:, 0], edges[:, 1], edges[:, 2]))
        self._corners = corners
        self._cache: tuple = (b'',)

    def _gathered(self, cavity: np.ndarray) -> tuple:
        """The cavity's corners, circumcentres, orientations, plane limits and vertex
        indices; the last cavity's are kept (a slowly moving query keeps its cavity)."""
        key = cavity.tobytes()
        if key != self._cache[0]:
            self._cache = (key, self._corners.take(cavity, axis=0),
                           self._circumcentre.take(cavity, axis=0)[:, None, :],
                           self._orientation.take(cavity)[:, None, None],
                           self._plane_limit.take(cavity, axis=0),
                           self._tetrahedra.take(cavity, axis=0).ravel())
        return self._cache[1:]

    def inside(self, x: np.ndarray) -> bool:
        """True if x is inside the convex hull of the sites (boundary included)."""
        return bool((self._hull_normals @ x + self._hull_offsets).max() <= self._inside_tolerance)

    def project_inside(self, x: np.ndarray) -> np.ndarray:
        """The fallback point for x outside the hull (see the module docstring)."""
        boundary = self.nearest_hull_point(x) if self.fallback == 'nearest' else self.radial_hull_point(x)
        return boundary + self.hull_margin * (self._mean - boundary)

    def radial_hull_point(self, x: np.ndarray) -> np.ndarray:
        """Where the ray from the sites' mean through x leaves the hull."""
        direction = x - self._mean
        heights = self._hull_normals @ direction
        positive = heights > 0
        t = float(np.min(self._mean_slack[positive] / heights[positive])) if positive.any() else np.inf
        return self._mean + t * direction

    def nearest_hull_point(self, x: np.ndarray) -> np.ndarray:
        """The point of the hull's surface nearest to x (closest point over its triangles)."""
        x = np.asarray(x, dtype=float)
        a, e = self._facet_a, self._facet_edges
        start, edge = self._facet_corners, self._boundary_edges
        to_x = x - start                                       # x - a is its first corner's row
        # Plane projection in the triangle's own coordinates (u, v): the 2x2 Gram system.
        rhs = _add(e * to_x[:, :1], axis=2)
        uv = _add(self._facet_gram_inverse * rhs[:, None, :], axis=2)
        inside = _all(uv >= 0, axis=1) & (_add(uv, axis=1) <= 1)
        on_plane = a + uv[:, :1] * e[:, 0] + uv[:, 1:] * e[:, 1]
        # Nearest points of the three edges (a, b), (b, c), (c, a) of every triangle
        # (t clipped to [0, 1]: np.clip's max-then-min, without its wrapper).
        t = np.minimum(np.maximum(_add(to_x * edge, axis=2) / self._boundary_lengths2, 0.0), 1.0)
        on_edges = start + t[..., None] * edge
        candidates = np.concatenate([on_plane[:, None], on_edges], axis=1)
        distance2 = _add((candidates - x) ** 2, axis=2)
        distance2[~inside, 0] = np.inf
        facet, which = divmod(int(distance2.argmin()), distance2.shape[1])
        return candidates[facet, which]

    def hull_distance(self, x: np.ndarray) -> float:
        """Distance (same unit as the sites) from x outside the hull to it; 0 inside."""
        x = np.asarray(x, dtype=float)
        return 0.0 if self.inside(x) else float(np.linalg.norm(self.nearest_hull_point(x) - x))

    def weights(self, x: np.ndarray) -> np.ndarray:
        """Sibson weights (N,) at x: non-negative, summing to 1; outside the hull, the fallback's."""
        return self.weights_and_inside(x)[0]

    def weights_and_inside(self, x: np.ndarray) -> tuple[np.ndarray, bool]:
        """``weights(x)`` and ``inside(x)`` from one hull test; ``last_hull_distance`` is x's
        distance to the hull (0 inside; with the nearest fallback, at no extra cost)."""
        x = np.asarray(x, dtype=float)
        inside = self.inside(x)
        self.last_hull_distance = 0.0
        if not inside:
            boundary = self.nearest_hull_point(x) if self.fallback == 'nearest' else self.radial_hull_point(x)
            if self.fallback == 'nearest':
                gap = boundary - x
                self.last_hull_distance = math.sqrt(float(gap.dot(gap)))  # np.linalg.norm's sum
            else:
                self.last_hull_distance = self.hull_distance(x)
            x = boundary + self.hull_margin * (self._mean - boundary)
        offset = self._points - x
        distance2 = _einsum('ij,ij->i', offset, offset)
        sites = len(self.sites)
        nearest = int(distance2[:sites].argmin())
        if distance2[nearest] <= (_SITE_TOLERANCE * self.scale) ** 2:
            out = np.zeros(sites)
            out[nearest] = 1.0
            return out, inside
        cavity = (distance2[sites:] < self._radius2).nonzero()[0]
        if cavity.size == 0:
            # Only possible on the hull boundary up to rounding: use the containing simplex.
            cavity = np.array([max(int(self.triangulation.find_simplex(x)), 0)])
        return self._stolen_volume_weights(x, cavity), inside

    def _stolen_volume_weights(self, x: np.ndarray, cavity: np.ndarray) -> np.ndarray:
        """Weights from the signed stolen volumes of the ``cavity`` tetrahedra (module doc)."""
        corners, centre, orientation, plane_limit, vertices = self._gathered(cavity)
        q, pairs, denominator = self._face_terms(x, corners)
        if (np.abs(denominator) <= plane_limit).any():
            x = x + _NUDGE * self.scale * self._unit(self.sites[vertices].mean(axis=0) - x)
            q, pairs, denominator = self._face_terms(x, corners)
        count = len(cavity)
        squared = _einsum('kvj,kvj->kv', q, q)
        # sum over the face's corners v of +-|q_v|^2 times the cross product of the other two.
        numerator = _NUMERATOR @ (squared[:, :, None, None] * pairs[:, None]).reshape(count, 24, 3)
        # s (g_i - c_T) for the face opposite v_i.
        relative = orientation * ((x + numerator / denominator[..., None]) - centre)
        stolen = _umath_linalg.det(relative.take(_COFACTOR_ROWS, axis=1), signature='d->d')
        out = np.bincount(vertices, weights=stolen.ravel(), minlength=len(self.sites))
        # Exact volumes are >= 0; clipping only removes rounding residue of order 1e-15.
        out = np.maximum(out / out.sum(), 0.0)
        return out / out.sum()

    @staticmethod
    def _face_terms(x: np.ndarray, corners: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q_v = v - x (K, 4, 3), the six q_a x q_b per tetrahedron (K, 6, 3), and each face's
        2 q_a . (q_b x q_c) (K, 4)."""
        q = corners - x
        flat = q.reshape(len(corners), 12)
        # Fancy indexing kept here (take() is cheaper): einsum's summation order follows its
        # operands' memory layout, and take() lays pairs out differently (other floats).
        pairs = flat[:, _CROSS_A] * flat[:, _CROSS_B] - flat[:, _CROSS_C] * flat[:, _CROSS_D]
        denominator = 2.0 * _einsum('kfj,kfj->kf', q[:, _FIRST_CORNER], pairs[:, _OPPOSITE_PAIR])
        return q, pairs, denominator

    @staticmethod
    def _unit(vector: np.ndarray) -> np.ndarray:
        norm = np.linalg.norm(vector)
        return vector / norm if norm > 0 else np.array([1.0, 0.0, 0.0])

    def interpolate(self, x: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Sum over sites of weight x value: values are (N, ...) per-site arrays."""
        return np.tensordot(self.weights(x), np.asarray(values, dtype=float), axes=1)



# Tests --------------------------------------------------------------------------------------


def _sites(kind: str, rng: np.random.Generator) -> np.ndarray:
    if kind == 'random':
        return rng.uniform(-1.0, 1.0, size=(int(rng.integers(5, 31)), 3))
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    faces = np.array([[0, 0, -1], [0, 0, 1]], float)
    sites = np.concatenate([corners, faces]) * sim.BOX_HALF_EXTENTS + sim.BOX_CENTRE
    return sites + rng.normal(scale=0.001, size=sites.shape)  # a calibration's noisy centroids


def _queries(reference: NumpyReference, rng: np.random.Generator) -> np.ndarray:
    """Inside, far outside, beside the hull (both sides), at sites and on Delaunay faces."""
    sites = reference.sites
    low, high = sites.min(axis=0), sites.max(axis=0)
    span = high - low
    inside = rng.uniform(low, high, size=(300, 3))
    far = rng.uniform(low - span, high + span, size=(300, 3))
    directions = rng.normal(size=(200, 3))
    near = sites.mean(axis=0) + directions / np.linalg.norm(directions, axis=1, keepdims=True) * span.max()
    near = np.array([reference.nearest_hull_point(x) for x in near])
    near += rng.normal(scale=1e-3 * span.max(), size=near.shape)
    on_faces = sites[reference.triangulation.simplices[:, :3]].mean(axis=1)
    return np.concatenate([inside, far, near, sites, on_faces])


def _clearance(reference: NumpyReference, x: np.ndarray) -> float:
    """Relative distance of x (after the fallback) to the nearest face plane of its cavity."""
    if not reference.inside(x):
        x = reference.project_inside(x)
    offset = reference._points - x
    distance2 = np.einsum('ij,ij->i', offset, offset)
    cavity = np.flatnonzero(distance2[len(reference.sites):] < reference._radius2)
    if cavity.size == 0:
        return 0.0
    faces = reference._corners[cavity][:, _OTHERS, :]
    normal = np.cross(faces[..., 1, :] - faces[..., 0, :], faces[..., 2, :] - faces[..., 0, :])
    height = np.abs(np.einsum('kfj,kfj->kf', normal, x - faces[..., 0, :])) / np.linalg.norm(normal, axis=-1)
    return float(height.min()) / reference.scale


@pytest.mark.parametrize('fallback', ['nearest', 'radial'])
@pytest.mark.parametrize(('kind', 'seed'), [('random', s) for s in range(5)] + [('box', s) for s in range(3)])
def test_kernel_equals_the_numpy_path(kind, seed, fallback):
    rng = np.random.default_rng(seed)
    sites = _sites(kind, rng)
    kernel = NaturalNeighbourInterpolator(sites, fallback=fallback)
    reference = NumpyReference(sites, fallback=fallback)
    outside = clear = 0
    for x in _queries(reference, rng):
        weights, inside = kernel.weights_and_inside(x)
        expected, expected_inside = reference.weights_and_inside(x)
        assert inside == expected_inside
        assert abs(kernel.last_hull_distance - reference.last_hull_distance) <= 1e-12
        assert weights.shape == expected.shape and abs(weights.sum() - 1.0) <= 1e-12 and weights.min() >= 0.0
        error = np.abs(weights - expected).max()
        clearance = _clearance(reference, x)
        if clearance >= 1e-3:
            clear += 1
            assert error <= 1e-12
        elif clearance > 1e-8:
            assert error <= 1e-9
        else:
            assert error <= 1e-5  # the plane tests may nudge differently here
        if not inside:
            outside += 1
            np.testing.assert_allclose(kernel.nearest_hull_point(x), reference.nearest_hull_point(x),
                                       rtol=0, atol=1e-12)
    assert outside >= 200 and clear >= 100  # both the fallback and the well-conditioned regime ran


def test_kernel_at_sites_is_the_indicator_and_an_empty_cavity_takes_the_simplex():
    sites = _sites('random', np.random.default_rng(11))
    kernel = NaturalNeighbourInterpolator(sites)
    for index, site in enumerate(sites):
        weights, inside = kernel.weights_and_inside(site)
        assert inside and weights[index] == 1.0 and weights.sum() == 1.0
    # A forced one-tetrahedron cavity (what the caller does when no circumsphere holds x, only
    # possible on the hull up to rounding): the reference's stolen volumes of that tetrahedron.
    reference = NumpyReference(sites)
    x = sites[reference.triangulation.simplices[0]].mean(axis=0)
    weights, used = np.empty(len(sites)), np.empty(3)
    status, _, _ = sibson_weights(x, kernel.sites, kernel._tets, kernel._tetrahedra, kernel._hull_table,
                                  kernel._facets, kernel._settings, 0, weights, used)
    assert status == OK
    expected = reference._stolen_volume_weights(x, np.array([0]))
    np.testing.assert_allclose(weights, expected, rtol=0, atol=1e-12)


def test_kernel_refuses_nothing_on_non_finite_queries():
    # The runner refuses non-finite hand positions before decoding; the kernel itself stays
    # defined (no crash): a NaN query is outside and gives finite weights of some hull point.
    kernel = NaturalNeighbourInterpolator(_sites('random', np.random.default_rng(2)))
    weights, inside = kernel.weights_and_inside(np.array([np.nan, 0.0, 0.0]))
    assert not inside and weights.shape == (len(kernel.sites),)


def _numpy_decode(decoder, q, hand):
    """The decoder before the kernels: weights from the interpolator, eq. 2 in numpy."""
    weights, inside = decoder.interpolator.weights_and_inside(hand)
    interpolated = weights @ decoder._table
    direction, low, high = interpolated[:-2], interpolated[-2], interpolated[-1]
    span = abs(high - low)
    raw = float((direction @ q - low) / span) if span > 1e-9 else 0.0
    return raw, not inside, decoder.interpolator.last_hull_distance


@pytest.mark.parametrize('fallback', ['nearest', 'radial'])
def test_the_decoder_kernel_equals_weights_then_equation_2(fallback):
    # The fused kernel (weights + eq. 2 in one call) against the interpolator's weights fed to
    # eq. 2 in numpy (matmul and dot: their own summation order, so within 1e-12 of c's scale).
    rng = np.random.default_rng(4)
    sites = _sites('box', rng)
    calibration = IknsCalibration(tuple(f'j{i}' for i in range(7)), sites, rng.normal(size=(10, 7)),
                                  rng.uniform(-1.0, -0.2, 10), rng.uniform(0.2, 1.0, 10), np.ones(10),
                                  np.full(10, 100), 0.05)
    decoder = IknsDecoder(calibration, fallback=fallback)
    reference = IknsDecoder(calibration, fallback=fallback)
    outside = 0
    for hand in _queries(NumpyReference(sites), rng):
        q = rng.uniform(-1.5, 1.5, 7)
        decoded = decoder.decode(q, hand)
        raw, out, distance = _numpy_decode(reference, q, hand)
        assert abs(decoded.raw - raw) <= 1e-12 * max(1.0, abs(raw))
        assert decoded.outside_hull == out and decoded.hull_distance == distance
        assert decoded.control == min(max(decoded.raw, 0.0), 1.0)
        outside += out
    assert outside >= 200
