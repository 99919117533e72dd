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
vectorised in-circumsphere test over all tetrahedra and one batched 3x3 solve per cavity face,
with no Voronoi diagram built.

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
        self._tetrahedra = self.triangulation.simplices
        corners = sites[self._tetrahedra]
        self._circumcentre = _circumcentres(corners)
        self._radius2 = np.sum((corners[:, 0, :] - self._circumcentre) ** 2, axis=1)
        # Face i of a tetrahedron is opposite vertex i; _faces[i] lists its vertices.
        self._faces = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])

    def inside(self, x: np.ndarray) -> bool:
        """True if x is inside the convex hull of the sites (boundary included)."""
        return bool(np.max(self._hull_normals @ x + self._hull_offsets) <= 1e-12 * self.scale)

    def project_inside(self, x: np.ndarray) -> np.ndarray:
        """The fallback point for x outside the hull (see the module docstring)."""
        direction = x - self._mean
        heights = self._hull_normals @ direction
        slack = -(self._hull_normals @ self._mean + self._hull_offsets)
        with np.errstate(divide='ignore'):
            limits = np.where(heights > 0, slack / np.where(heights > 0, heights, 1.0), np.inf)
        t = float(np.min(limits))
        return self._mean + (1.0 - self.hull_margin) * t * direction

    def weights(self, x: np.ndarray) -> np.ndarray:
        """Sibson weights (N,) at x: non-negative, summing to 1; outside the hull, the fallback's."""
        x = np.asarray(x, dtype=float)
        if not self.inside(x):
            x = self.project_inside(x)
        distance2 = np.sum((self.sites - x) ** 2, axis=1)
        nearest = int(np.argmin(distance2))
        if distance2[nearest] <= (_SITE_TOLERANCE * self.scale) ** 2:
            out = np.zeros(len(self.sites))
            out[nearest] = 1.0
            return out
        conflict = np.sum((self._circumcentre - x) ** 2, axis=1) < self._radius2
        if not conflict.any():
            # Only possible on the hull boundary up to rounding: use the containing simplex.
            conflict[max(int(self.triangulation.find_simplex(x)), 0)] = True
        return self._stolen_volume_weights(x, self._tetrahedra[conflict], self._circumcentre[conflict])

    def _stolen_volume_weights(self, x: np.ndarray, tetrahedra: np.ndarray,
                               old_vertex: np.ndarray) -> np.ndarray:
        """Weights from the signed stolen volumes of the cavity ``tetrahedra`` (module doc)."""
        corners = self.sites[tetrahedra]                       # (K, 4, 3)
        face_vertices = corners[:, self._faces, :]              # (K, 4, 3, 3)
        normals = _cross(face_vertices[..., 1, :] - face_vertices[..., 0, :],
                         face_vertices[..., 2, :] - face_vertices[..., 0, :])
        heights = np.einsum('kfj,kfj->kf', normals, x - face_vertices[..., 0, :])
        norms = np.linalg.norm(normals, axis=-1)
        if np.any(np.abs(heights) <= _PLANE_TOLERANCE * self.scale * norms):
            x = x + _NUDGE * self.scale * self._unit(corners.reshape(-1, 3).mean(axis=0) - x)
        k = len(tetrahedra)
        simplex = np.concatenate(
            [np.broadcast_to(x, (k, 4, 1, 3)), face_vertices], axis=2).reshape(k * 4, 4, 3)
        new_vertices = _circumcentres(simplex).reshape(k, 4, 3)   # g_i, face i opposite v_i
        relative = new_vertices - old_vertex[:, None, :]
        # Orientation of each tetrahedron, so that every contribution has the same sign rule.
        edges = corners[:, 1:, :] - corners[:, :1, :]
        orientation = np.sign(_triple(edges[:, 0], edges[:, 1], edges[:, 2]))
        r0, r1, r2, r3 = (relative[:, i, :] for i in range(4))
        # Vertex j takes the tetrahedron (c_T, g over the three faces that contain v_j).
        stolen = np.stack([_triple(r1, r2, r3), -_triple(r0, r2, r3),
                           _triple(r0, r1, r3), -_triple(r0, r1, r2)], axis=1)
        stolen *= -orientation[:, None]
        out = np.bincount(tetrahedra.ravel(), weights=stolen.ravel(), minlength=len(self.sites))
        # Exact volumes are >= 0; clipping only removes rounding residue of order 1e-15.
        out = np.clip(out / out.sum(), 0.0, None)
        return out / out.sum()

    @staticmethod
    def _unit(vector: np.ndarray) -> np.ndarray:
        norm = np.linalg.norm(vector)
        return vector / norm if norm > 0 else np.array([1.0, 0.0, 0.0])

    def interpolate(self, x: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Sum over sites of weight x value: values are (N, ...) per-site arrays."""
        return np.tensordot(self.weights(x), np.asarray(values, dtype=float), axes=1)
