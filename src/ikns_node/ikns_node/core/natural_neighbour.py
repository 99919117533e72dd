"""3D natural-neighbour (Sibson) interpolation over scattered sites (seed 000, section 4.2.3).

Method (exact Sibson coordinates, Watson's circumcentre construction). For a query point x
inside the convex hull of the sites, the tetrahedra of the sites' Delaunay triangulation
whose circumsphere contains x are the ones inserting x would destroy (Bowyer-Watson
cavity); their vertices are x's natural neighbours. The Sibson weight of neighbour j is the
volume x's new Voronoi cell takes from j's old cell, divided by the volume of x's cell. For
each destroyed tetrahedron T with circumcentre c_T (an old Voronoi vertex) and faces F_i
opposite its vertices v_i, let g_i be the circumcentre of x and F_i (a vertex of x's new
cell, lying on the old Voronoi edge dual to F_i). The part of T's Voronoi vertex
neighbourhood that x takes from v_j is the tetrahedron (c_T, g_k, g_l, g_m) over the three
faces that contain v_j; summing these signed volumes over the cavity gives exactly the
stolen volumes (the contributions of faces inside the cavity cancel). Per query this is a
vectorised in-circumsphere test over all tetrahedra and a closed form per cavity face, with
no Voronoi diagram built.

Speed. What does not depend on x is computed once per triangulation (circumcentres,
radii, orientations, the corner arrays, index and coefficient tables), so a query is about
twenty batched array operations over its cavity (8 to 15 tetrahedra for 10 sites), with no
Python loop: with q_v = v - x for the cavity's corners, the six cross products q_a x q_b of
each tetrahedron give, for each face (a, b, c), g = x + (|q_a|^2 q_b x q_c + |q_b|^2 q_c x q_a
+ |q_c|^2 q_a x q_b) / (2 q_a . (q_b x q_c)), the circumcentre formula based at x of the
earlier per-face construction, term for term. Based at x it keeps the accuracy of that
construction where x is near a face plane (g far away), which calibrations on the corners
and face centres of a box produce often; a formula based at a face vertex with the face's
normal precomputed was faster but lost a factor 10-40 in accuracy there.

Degenerate positions: at a site the weights are that site's indicator; when x lies within
1e-9 (relative) of a cavity face's plane, g is at infinity and x is nudged by 1e-7 of the
sites' scale towards the cavity centre (the interpolant is continuous, so the result moves by
that order).

Outside the hull (where Voronoi cells are unbounded and Sibson weights undefined) the
fallback (``fallback='nearest'``, the default) is the value at the point of the hull nearest
to x (the closest point over the hull's triangles: the plane projection when it falls inside
a triangle, else the nearest point of its edges), pulled towards the sites' mean by
``hull_margin`` of that distance. The nearest-point map of a convex set is 1-Lipschitz, so
the fallback is continuous outside the hull and equal to the inside value (up to the margin)
on the boundary; the weights stay those of a hull point, so every interpolated value stays
within the range the sites span (no extrapolation). ``fallback='radial'`` takes the hull
point on the ray from the sites' mean through x instead (the earlier rule, kept for
comparison: for x beside a long face it lands far from x).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.linalg import _umath_linalg
from scipy.spatial import ConvexHull, Delaunay, QhullError

# Per-query calls go straight to the kernels the public wrappers end in (np.sum is add.reduce,
# np.einsum without optimize is c_einsum, np.linalg.det of float64 is the 'd->d' gufunc): the
# same floats, without the wrappers' ~2-15 us of argument handling per call on small arrays.
_add = np.add.reduce
_all = np.logical_and.reduce
_einsum = np._core.multiarray.c_einsum

_SITE_TOLERANCE = 1e-9
_PLANE_TOLERANCE = 1e-9
_NUDGE = 1e-7


class InterpolationError(ValueError):
    """Sites that cannot be triangulated; the message says what to do."""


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


class NaturalNeighbourInterpolator:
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
            raise InterpolationError(f'sites must be an N x 3 array, got shape {sites.shape}')
        if sites.shape[0] < 4:
            raise InterpolationError(
                f'{sites.shape[0]} sites cannot be triangulated in 3D (at least 4 not in one '
                'plane are needed): calibrate at more points')
        if not np.isfinite(sites).all():
            raise InterpolationError('sites contain NaN or infinity')
        try:
            self.triangulation = Delaunay(sites)
            self._hull = ConvexHull(sites)
        except QhullError:
            raise InterpolationError(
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
        # Results of ``prefetch``: x's bytes -> (weights, inside, hull distance).
        self._prefetched: dict[bytes, tuple[np.ndarray, bool, float]] = {}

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
        if self._prefetched:
            known = self._prefetched.get(x.tobytes())
            if known is not None:
                weights, inside, self.last_hull_distance = known
                return weights.copy(), inside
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

    # Batch path (offline) -------------------------------------------------------------------
    def prefetched(self, x: np.ndarray) -> bool:
        """Whether ``prefetch`` holds the result at x."""
        return np.asarray(x, dtype=float).tobytes() in self._prefetched

    def prefetch(self, points: np.ndarray) -> None:
        """Compute ``weights_and_inside`` for many points (M, 3) at once and keep the results,
        which ``weights_and_inside`` then returns for exactly these points (bytes equal).

        The same operations as the per-query path, stacked over the points (elementwise
        operations, reductions over the same short axes, one matmul / det / bincount per
        slice), so the results are the per-query ones bit for bit
        (``test_ikns_natural_neighbour_batch``); points at a site, on a cavity face's plane (the
        nudge) or with no cavity are left to the per-query path, as is the radial fallback.
        """
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        if len(points) == 0:
            return
        points = np.unique(points, axis=0)
        points = points[[x.tobytes() not in self._prefetched for x in points]] if self._prefetched else points
        if len(points) == 0 or self.fallback != 'nearest':
            return
        heights = np.matmul(self._hull_normals, points[:, :, None])[..., 0] + self._hull_offsets
        inside = heights.max(axis=1) <= self._inside_tolerance
        queries = points.copy()
        distances = np.zeros(len(points))
        outside = (~inside).nonzero()[0]
        if outside.size:
            boundary = self._nearest_hull_points(points[outside])
            gap = boundary - points[outside]
            distances[outside] = [math.sqrt(float(g.dot(g))) for g in gap]
            queries[outside] = boundary + self.hull_margin * (self._mean - boundary)
        offset = self._points - queries[:, None, :]
        distance2 = _einsum('nij,nij->ni', offset, offset)
        sites = len(self.sites)
        nearest = distance2[:, :sites].argmin(axis=1)
        usable = distance2[np.arange(len(points)), nearest] > (_SITE_TOLERANCE * self.scale) ** 2
        conflicts = distance2[:, sites:] < self._radius2
        usable &= conflicts.any(axis=1)
        groups: dict[bytes, list[int]] = {}
        for index in usable.nonzero()[0]:
            groups.setdefault(conflicts[index].tobytes(), []).append(int(index))
        for members in groups.values():
            cavity = conflicts[members[0]].nonzero()[0]
            if cavity.size == 1:
                # One tetrahedron lays the per-query operands out otherwise (einsum's order
                # with them): the per-query function itself, nudge included.
                weights = [self._stolen_volume_weights(queries[index], cavity) for index in members]
                good = [True] * len(members)
            else:
                with np.errstate(divide='ignore', invalid='ignore'):  # rows to nudge: not kept
                    weights, good = self._stolen_volume_weights_batch(queries[members], cavity)
            for row, index in enumerate(members):
                if good[row]:
                    self._prefetched[points[index].tobytes()] = (
                        np.array(weights[row]), bool(inside[index]), float(distances[index]))

    def _nearest_hull_points(self, x: np.ndarray) -> np.ndarray:
        """``nearest_hull_point`` of each row of x (M, 3), stacked."""
        a, e = self._facet_a, self._facet_edges
        start, edge = self._facet_corners, self._boundary_edges
        to_x = x[:, None, None, :] - start
        rhs = _add(e * to_x[:, :, :1], axis=3)
        uv = _add(self._facet_gram_inverse * rhs[:, :, None, :], axis=3)
        inside = _all(uv >= 0, axis=2) & (_add(uv, axis=2) <= 1)
        on_plane = a + uv[..., :1] * e[:, 0] + uv[..., 1:] * e[:, 1]
        t = np.minimum(np.maximum(_add(to_x * edge, axis=3) / self._boundary_lengths2, 0.0), 1.0)
        on_edges = start + t[..., None] * edge
        candidates = np.concatenate([on_plane[:, :, None], on_edges], axis=2)
        distance2 = _add((candidates - x[:, None, None, :]) ** 2, axis=3)
        distance2[..., 0][~inside] = np.inf
        flat = candidates.reshape(len(x), -1, 3)
        return flat[np.arange(len(x)), distance2.reshape(len(x), -1).argmin(axis=1)]

    def _stolen_volume_weights_batch(self, x: np.ndarray,
                                     cavity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``_stolen_volume_weights`` of the rows of x (M, 3) sharing one cavity, and which
        rows need no nudge (the others are not valid here).

        The M cavities are stacked along the tetrahedron axis and go through ``_face_terms``
        and the same expressions as one query's: einsum's summation order follows its
        operands' memory layout, which this keeps.
        """
        corners, centre, orientation, plane_limit, vertices = self._gathered(cavity)
        count, rows = len(cavity), len(x)
        stacked = count * rows
        at = np.repeat(x, count, axis=0)[:, None, :]                      # (M K, 1, 3)
        q, pairs, denominator = self._face_terms(at, np.tile(corners, (rows, 1, 1)))
        good = ~(np.abs(denominator) <= np.tile(plane_limit, (rows, 1))).reshape(rows, -1).any(axis=1)
        squared = _einsum('kvj,kvj->kv', q, q)
        numerator = _NUMERATOR @ (squared[:, :, None, None] * pairs[:, None]).reshape(stacked, 24, 3)
        relative = np.tile(orientation, (rows, 1, 1)) * (
            (at + numerator / denominator[..., None]) - np.tile(centre, (rows, 1, 1)))
        stolen = _umath_linalg.det(relative.take(_COFACTOR_ROWS, axis=1), signature='d->d')
        sites = len(self.sites)
        shifted = (vertices + sites * np.arange(rows)[:, None]).ravel()
        out = np.bincount(shifted, weights=stolen.ravel(), minlength=rows * sites).reshape(rows, sites)
        # Row sums as one query's sum over its sites (the same pairwise order along a row).
        out = np.maximum(out / _add(out, axis=1)[:, None], 0.0)
        return out / _add(out, axis=1)[:, None], good
