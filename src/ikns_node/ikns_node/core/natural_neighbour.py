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
radii, orientations, the corner arrays, the hull's triangles), packed into a few tables, and a
query is one call of a compiled kernel (``sibson_kernel``) over its cavity (8 to 15
tetrahedra for 10 sites): with q_v = v - x for the cavity's corners, the six cross products
q_a x q_b of each tetrahedron give, for each face (a, b, c), g = x + (|q_a|^2 q_b x q_c +
|q_b|^2 q_c x q_a + |q_c|^2 q_a x q_b) / (2 q_a . (q_b x q_c)), the circumcentre formula based
at x. Based at x it keeps the accuracy where x is near a face plane (g far away), which
calibrations on the corners and face centres of a box produce often; a formula based at a face
vertex with the face's normal precomputed was faster but lost a factor 10-40 in accuracy there.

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

import numpy as np
from scipy.spatial import ConvexHull, Delaunay, QhullError

from ikns_node.core.sibson_kernel import NO_CAVITY, _nearest_hull_point, pack, sibson_weights

_SITE_TOLERANCE = 1e-9
_PLANE_TOLERANCE = 1e-9
_NUDGE = 1e-7


class InterpolationError(ValueError):
    """Sites that cannot be triangulated; the message says what to do."""


#: The other three of 0..3: the vertices of the face opposite vertex i, and the faces
#: (new vertices g) that contain vertex i.
_OTHERS = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])
_NEXT = np.array([1, 2, 0])
_PREV = np.array([2, 0, 1])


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
        self._tetrahedra = np.ascontiguousarray(self.triangulation.simplices, dtype=np.int64)
        self._precompute_faces(sites[self._tetrahedra])
        self._hull_table = np.ascontiguousarray(self._hull.equations, dtype=float)
        self._settings = np.array([self.scale, self._inside_tolerance, self.hull_margin,
                                   (_SITE_TOLERANCE * self.scale) ** 2, _NUDGE, *self._mean])
        self._tets, self._facets = pack(
            [self._corners, self._circumcentre, self._radius2, self._orientation, self._plane_limit],
            [self._facet_a, self._facet_edges, self._facet_gram_inverse, self._facet_corners,
             self._boundary_edges, self._boundary_lengths2])
        self.sites = np.ascontiguousarray(sites)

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
        out = np.empty(3)
        _nearest_hull_point(np.asarray(x, dtype=float), self._facets, out)
        return out

    def hull_distance(self, x: np.ndarray) -> float:
        """Distance (same unit as the sites) from x outside the hull to it; 0 inside."""
        x = np.asarray(x, dtype=float)
        return 0.0 if self.inside(x) else float(np.linalg.norm(self.nearest_hull_point(x) - x))

    def weights(self, x: np.ndarray) -> np.ndarray:
        """Sibson weights (N,) at x: non-negative, summing to 1; outside the hull, the fallback's."""
        return self.weights_and_inside(x)[0]

    def weights_and_inside(self, x: np.ndarray) -> tuple[np.ndarray, bool]:
        """``weights(x)`` and ``inside(x)`` from one hull test; ``last_hull_distance`` is x's
        distance to the hull (0 inside; with the nearest fallback, at no extra cost).

        One call of the compiled kernel (``sibson_kernel.sibson_weights``); the radial fallback
        gives it the fallback point (inside the hull) itself."""
        x = np.asarray(x, dtype=float)
        inside = True
        if self.fallback == 'radial':
            inside = self.inside(x)
            self.last_hull_distance = 0.0 if inside else self.hull_distance(x)
            if not inside:
                x = self.project_inside(x)
        weights, used = np.empty(len(self.sites)), np.empty(3)
        status, kernel_inside, distance = sibson_weights(
            x, self.sites, self._tets, self._tetrahedra, self._hull_table, self._facets, self._settings, -1,
            weights, used)
        if status == NO_CAVITY:
            # Only possible on the hull boundary up to rounding: use the containing simplex.
            simplex = max(int(self.triangulation.find_simplex(used)), 0)
            sibson_weights(used, self.sites, self._tets, self._tetrahedra, self._hull_table, self._facets,
                           self._settings, simplex, weights, used)
        if self.fallback == 'nearest':
            inside, self.last_hull_distance = kernel_inside, distance
        return weights, inside

    def interpolate(self, x: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Sum over sites of weight x value: values are (N, ...) per-site arrays."""
        return np.tensordot(self.weights(x), np.asarray(values, dtype=float), axes=1)


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels, at configure rather than in a message
    callback: one query inside and one outside the hull of a small set of sites."""
    sites = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.3, 0.3, 0.3]])
    interpolator = NaturalNeighbourInterpolator(sites)
    interpolator.weights_and_inside(np.array([0.2, 0.2, 0.1]))
    interpolator.weights_and_inside(np.array([2.0, 2.0, 2.0]))
