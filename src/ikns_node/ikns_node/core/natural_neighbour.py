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

Speed. Everything about a face that does not depend on x is computed once per
triangulation: with the face's base vertex a, edges e1, e2 and normal n = e1 x e2, the
circumcentre of (x, face) is g = a + (|d|^2 n + d x w) / (2 d . n), d = x - a,
w = |e2|^2 e1 - |e1|^2 e2 (the circumcentre formula based at a), so a query costs about
twenty batched array operations over its cavity (8 to 15 tetrahedra for 10 sites), with no
Python loop. The result equals the earlier per-query construction (circumcentres based at x)
to rounding: against both evaluated in 80-bit precision, its worst error over random
queries is 3e-11 (the earlier 2e-10), reached where x is within 1e-4 of the scale from a
cavity face plane (g far away, the signed volumes cancel) or on the fallback points near
the hull; where x is 1e-3 of the scale or more from every cavity face plane the two agree
to 1e-12 (test_ikns_natural_neighbour_speed.py).

Degenerate positions: at a site the weights are that site's indicator; when x lies within
1e-9 (relative) of a cavity face's plane, g is at infinity and x is nudged by 1e-7 of the
sites' scale towards the cavity centre (the interpolant is continuous, so the result moves by
that order).

Outside the hull (where Voronoi cells are unbounded and Sibson weights undefined) the
fallback is the value at the radial projection of x onto the hull, taken towards the sites'
mean and pulled inside by ``hull_margin`` of the distance: continuous outside the hull, and
equal to the inside value up to that margin at the hull boundary.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, Delaunay, QhullError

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

    def __init__(self, sites: np.ndarray, hull_margin: float = 1e-3) -> None:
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
        self._tetrahedra = self.triangulation.simplices
        self._precompute_faces(sites[self._tetrahedra])

    def _precompute_faces(self, corners: np.ndarray) -> None:
        """The query-independent parts of every tetrahedron and face (module docstring)."""
        self._circumcentre = _circumcentres(corners)
        self._radius2 = np.sum((corners[:, 0, :] - self._circumcentre) ** 2, axis=1)
        # Sites and circumcentres together, so one pass gives both squared distances to x.
        self._points = np.concatenate([self.sites, self._circumcentre])
        # Face i of a tetrahedron is opposite vertex i; _OTHERS[i] lists its vertices.
        face_vertices = corners[:, _OTHERS, :]                    # (T, 4, 3, 3)
        base = face_vertices[..., 0, :]
        e1, e2 = face_vertices[..., 1, :] - base, face_vertices[..., 2, :] - base
        # n and w as they are: normalising n would round n, w and d . n inconsistently, which
        # costs digits where x is near the face's plane (g far away).
        normal = _cross(e1, e2)
        w = np.sum(e2 * e2, axis=-1)[..., None] * e1 - np.sum(e1 * e1, axis=-1)[..., None] * e2
        edges = corners[:, 1:, :] - corners[:, :1, :]
        # Orientation s of each tetrahedron: the stolen volumes are -s times the cofactors of
        # the rows g_i - c_T; scaling those rows by s (|d|^2 n, d x w and a - c_T, not the
        # height) leaves the cofactors times s^3 = s, so one sign-free formula serves all.
        s = np.sign(_triple(edges[:, 0], edges[:, 1], edges[:, 2]))[:, None, None]
        zero = np.zeros_like(w[..., 0])
        # Rows 2 n (2 d . n), then d x (s w) as a matrix acting on d, with rows
        # (0, w_z, -w_y), (-w_z, 0, w_x), (w_y, -w_x, 0) for w = s w.
        sw = s * w
        operator = np.stack([2.0 * normal,
                             np.stack([zero, sw[..., 2], -sw[..., 1]], axis=-1),
                             np.stack([-sw[..., 2], zero, sw[..., 0]], axis=-1),
                             np.stack([sw[..., 1], -sw[..., 0], zero], axis=-1)], axis=-2)   # (T, 4, 4, 3)
        # |2 d . n| at the plane tolerance: 2 |n| times 1e-9 of the scale.
        plane_limit = 2.0 * _PLANE_TOLERANCE * self.scale * np.linalg.norm(normal, axis=-1)
        # One row of 22 numbers per face (a, the operator, s n, s (a - c_T), the plane limit),
        # so a cavity is gathered in one indexing operation.
        self._faces = np.concatenate([base, operator.reshape(*operator.shape[:2], 12), s * normal,
                                      s * (base - self._circumcentre[:, None, :]), plane_limit[..., None]],
                                     axis=-1)
        self._cache: tuple[bytes, np.ndarray, np.ndarray] = (b'', self._faces[:0], self._tetrahedra[:0, 0])

    def _gathered(self, cavity: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """The cavity's face rows and vertex indices; the last cavity's are kept (a slowly
        moving query keeps its cavity for many samples)."""
        key = cavity.tobytes()
        if key != self._cache[0]:
            self._cache = (key, self._faces[cavity], self._tetrahedra[cavity].ravel())
        return self._cache[1], self._cache[2], len(cavity)

    def inside(self, x: np.ndarray) -> bool:
        """True if x is inside the convex hull of the sites (boundary included)."""
        return bool((self._hull_normals @ x + self._hull_offsets).max() <= self._inside_tolerance)

    def project_inside(self, x: np.ndarray) -> np.ndarray:
        """The fallback point for x outside the hull (see the module docstring)."""
        direction = x - self._mean
        heights = self._hull_normals @ direction
        positive = heights > 0
        t = float(np.min(self._mean_slack[positive] / heights[positive])) if positive.any() else np.inf
        return self._mean + (1.0 - self.hull_margin) * t * direction

    def weights(self, x: np.ndarray) -> np.ndarray:
        """Sibson weights (N,) at x: non-negative, summing to 1; outside the hull, the fallback's."""
        return self.weights_and_inside(x)[0]

    def weights_and_inside(self, x: np.ndarray) -> tuple[np.ndarray, bool]:
        """``weights(x)`` and ``inside(x)`` from one hull test."""
        x = np.asarray(x, dtype=float)
        inside = self.inside(x)
        if not inside:
            x = self.project_inside(x)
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
            # Only possible on the hull boundary up to rounding: use the containing simplex.
            cavity = np.array([max(int(self.triangulation.find_simplex(x)), 0)])
        return self._stolen_volume_weights(x, cavity), inside

    def _stolen_volume_weights(self, x: np.ndarray, cavity: np.ndarray) -> np.ndarray:
        """Weights from the signed stolen volumes of the ``cavity`` tetrahedra (module doc)."""
        faces, vertices, count = self._gathered(cavity)            # (K, 4, 22)
        operator = faces[..., 3:15].reshape(count, 4, 4, 3)
        d = x - faces[..., :3]
        # 2 d . n (12 times the volume of x and the face), then d x (s w).
        projected = np.einsum('kfij,kfj->kfi', operator, d)
        if (np.abs(projected[..., 0]) <= faces[..., 21]).any():
            centre = self.sites[vertices].mean(axis=0)
            x = x + _NUDGE * self.scale * self._unit(centre - x)
            d = x - faces[..., :3]
            projected = np.einsum('kfij,kfj->kfi', operator, d)
        # s (g_i - c_T) for the face opposite v_i.
        squared = np.matmul(d[..., None, :], d[..., :, None])[..., 0]        # |d|^2, (K, 4, 1)
        numerator = squared * faces[..., 15:18] + projected[..., 1:]
        relative = faces[..., 18:21] + numerator / projected[..., :1]
        stolen = np.linalg.det(relative[:, _COFACTOR_ROWS, :])
        out = np.bincount(vertices, weights=stolen.ravel(), minlength=len(self.sites))
        # Exact volumes are >= 0; clipping only removes rounding residue of order 1e-15.
        out = np.maximum(out / out.sum(), 0.0)
        return out / out.sum()

    @staticmethod
    def _unit(vector: np.ndarray) -> np.ndarray:
        norm = np.linalg.norm(vector)
        return vector / norm if norm > 0 else np.array([1.0, 0.0, 0.0])

    def interpolate(self, x: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Sum over sites of weight x value: values are (N, ...) per-site arrays."""
        return np.tensordot(self.weights(x), np.asarray(values, dtype=float), axes=1)
