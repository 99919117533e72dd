"""Workspace clustering of the calibration hand positions (seed 000, section 4.2.2, steps 1-6).

Step 1: a minimal-volume bounding box of the hand positions Y (Korsawe 2015's approach:
for every face of Y's convex hull, the box flush with that face whose cross-section is the
minimal-area rectangle of the projected hull, found by rotating an edge of the 2D hull;
the smallest of these boxes). Step 2: the N initial centroids on the box's 8 corners and
6 face centres by the seed's rules (``initial_centroids``; ``cluster_workspace`` tries
every assignment the rule allows and keeps the best). Steps 3-5: Lloyd iterations
(``scipy.cluster.vq.kmeans2`` steps) until the assignments stop changing or
``max_iterations``. Step 6: eq. 1, keep the samples within ``rho`` of their centroid.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np
from scipy.cluster.vq import ClusterError, kmeans2, vq
from scipy.spatial import ConvexHull, QhullError


class ClusteringError(ValueError):
    """Hand positions that cannot be clustered; the message says what to do."""


@dataclass(frozen=True)
class BoundingBox:
    """An oriented box: ``centre`` (3,), ``axes`` (3, 3) rows = unit edge directions,
    ``half_extents`` (3,), metres."""

    centre: np.ndarray
    axes: np.ndarray
    half_extents: np.ndarray

    @property
    def volume(self) -> float:
        return float(8.0 * np.prod(self.half_extents))

    def corners(self) -> np.ndarray:
        """The 8 corners (8, 3), in the order of the sign patterns (-,-,-), (-,-,+), ..."""
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
        return self.centre + (signs * self.half_extents) @ self.axes

    def face_centres(self) -> np.ndarray:
        """The 6 face centres (6, 3): -axis0, +axis0, -axis1, +axis1, -axis2, +axis2."""
        offsets = np.array([s * self.half_extents[i] * self.axes[i] for i in range(3) for s in (-1, 1)])
        return self.centre + offsets

    def random_face_points(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """``count`` points uniformly at random on random faces of the box (count, 3)."""
        faces = rng.integers(0, 6, size=count)
        local = rng.uniform(-1.0, 1.0, size=(count, 3))
        axis = faces // 2
        local[np.arange(count), axis] = np.where(faces % 2, 1.0, -1.0)
        return self.centre + (local * self.half_extents) @ self.axes


def _cross3(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """u x v of two 3-vectors: np.cross's products and differences, term for term (the same
    floats), without its ~50 us of argument handling per call (two per hull face)."""
    (u0, u1, u2), (v0, v1, v2) = u.tolist(), v.tolist()
    return np.array([u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0])


def _min_area_rectangle(points: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """Minimal-area enclosing rectangle of 2D points: (area, unit axes (2, 2), low, high)."""
    hull = points[ConvexHull(points).vertices]
    # np.roll's and np.ptp's operations written out (the same floats, without their wrappers).
    edges = np.concatenate([hull[1:], hull[:1]]) - hull
    angles = np.unique(np.mod(np.arctan2(edges[:, 1], edges[:, 0]), np.pi / 2))
    c, s = np.cos(angles), np.sin(angles)
    axis_u = np.stack([c, s], axis=1)
    axis_v = np.stack([-s, c], axis=1)
    pu, pv = hull @ axis_u.T, hull @ axis_v.T
    areas = (pu.max(axis=0) - pu.min(axis=0)) * (pv.max(axis=0) - pv.min(axis=0))
    best = int(np.argmin(areas))
    axes = np.stack([axis_u[best], axis_v[best]])
    projected = hull @ axes.T
    return float(areas[best]), axes, projected.min(axis=0), projected.max(axis=0)


def minimal_bounding_box(positions: np.ndarray) -> BoundingBox:
    """Minimal-volume oriented bounding box of hand positions (S, 3) (module docstring)."""
    positions = np.asarray(positions, dtype=float)
    try:
        hull = ConvexHull(positions)
    except QhullError:
        raise ClusteringError(
            'the calibration hand positions span no volume (all in one plane or line): place '
            'the calibration points at the corners of a 3D box in front of the body') from None
    vertices = positions[hull.vertices]
    best: tuple[float, BoundingBox] | None = None
    for normal in np.unique(np.round(hull.equations[:, :3], 12), axis=0):
        normal = normal / np.linalg.norm(normal)
        helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
        first = _cross3(normal, helper)
        first /= np.linalg.norm(first)
        second = _cross3(normal, first)
        plane = vertices @ np.stack([first, second]).T
        try:
            area, axes2d, low, high = _min_area_rectangle(plane)
        except QhullError:
            continue
        heights = vertices @ normal
        volume = area * float(np.ptp(heights))
        if best is None or volume < best[0]:
            axes = np.stack([axes2d[0, 0] * first + axes2d[0, 1] * second,
                             axes2d[1, 0] * first + axes2d[1, 1] * second, normal])
            low3 = np.array([low[0], low[1], heights.min()])
            high3 = np.array([high[0], high[1], heights.max()])
            centre = (0.5 * (low3 + high3)) @ axes
            best = (volume, BoundingBox(centre, axes, 0.5 * (high3 - low3)))
    if best is None:
        raise ClusteringError('no bounding box found for the calibration hand positions')
    return best[1]


def initial_centroids(box: BoundingBox, count: int, rng: np.random.Generator) -> np.ndarray:
    """The seed's k-means initialisation (section 4.2.2, step 2), (count, 3).

    N < 8: N distinct corners at random; 8 <= N < 14: the 8 corners and the centres of N - 8
    distinct faces at random; N = 14: all corners and face centres; N > 14: those 14 and
    N - 14 points uniformly at random on random faces.
    """
    if count < 1:
        raise ClusteringError(f'cannot make {count} clusters: n_clusters must be at least 1')
    corners, faces = box.corners(), box.face_centres()
    if count < 8:
        return corners[rng.choice(8, size=count, replace=False)]
    if count < 14:
        return np.vstack([corners, faces[rng.choice(6, size=count - 8, replace=False)]])
    if count == 14:
        return np.vstack([corners, faces])
    return np.vstack([corners, faces, box.random_face_points(count - 14, rng)])


@dataclass(frozen=True)
class Clustering:
    """k-means result: centroids (N, 3), labels (S,), iterations run, converged flag."""

    centroids: np.ndarray
    labels: np.ndarray
    iterations: int
    converged: bool

    def inertia(self, positions: np.ndarray) -> float:
        return float(np.sum((positions - self.centroids[self.labels]) ** 2))


def kmeans(positions: np.ndarray, centroids: np.ndarray, max_iterations: int) -> Clustering:
    """Lloyd's k-means from ``centroids`` (steps 3-5): stop when no label changes.

    Each iteration is one ``scipy.cluster.vq.kmeans2`` step from the current centroids
    (``minit='matrix'``: assign every sample to its nearest centroid, then move each centroid
    to the mean of its samples); kmeans2 itself only runs a fixed number of steps, so the
    seed's stopping rule (the assignments stopped changing) is checked here between steps.
    Raises ``ClusteringError`` when a cluster loses all its samples.
    """
    centroids = np.array(centroids, dtype=float)
    labels = None
    for iteration in range(max_iterations):
        try:
            moved, new_labels = kmeans2(positions, centroids, iter=1, minit='matrix', missing='raise')
        except ClusterError:
            counts = np.bincount(vq(positions, centroids)[0], minlength=len(centroids))
            raise ClusteringError(
                f'k-means cluster(s) {np.flatnonzero(counts == 0).tolist()} received no hand '
                f'positions: calibrate at as many distinct points as n_clusters ({len(centroids)}) '
                'spread over a 3D box, or lower n_clusters') from None
        if labels is not None and np.array_equal(new_labels, labels):
            return Clustering(centroids, labels, iteration, True)  # ``moved`` equals ``centroids``
        labels, centroids = new_labels, moved
    # At the cap: the assignment to the last centroids, which are not moved again.
    new_labels = vq(positions, centroids)[0]
    converged = labels is not None and np.array_equal(new_labels, labels)
    return Clustering(centroids, new_labels, max_iterations, converged)


def candidate_initialisations(box: BoundingBox, count: int, rng: np.random.Generator,
                              restarts: int) -> list[np.ndarray]:
    """Every initialisation the seed's rule allows where they are few, else random draws.

    N < 8 (at most C(8, 4) = 70 corner subsets) and 8 <= N < 14 (at most C(6, 3) = 20 face
    subsets): all of them, in a fixed order. N = 14: the one. N > 14: ``restarts`` draws.
    """
    corners, faces = box.corners(), box.face_centres()
    if count < 8:
        return [corners[list(subset)] for subset in combinations(range(8), count)]
    if count < 14:
        return [np.vstack([corners, faces[list(subset)]]) for subset in combinations(range(6), count - 8)]
    return [initial_centroids(box, count, rng) for _ in range(1 if count == 14 else max(1, restarts))]


def cluster_workspace(positions: np.ndarray, count: int, max_iterations: int, seed: int,
                      restarts: int = 10) -> Clustering:
    """Steps 1-5: bounding box, seed initialisation, k-means; the best of the candidates.

    The seed assigns centroids to corners or faces at random when N != 14; one random draw
    can start from faces where nobody calibrated (that centroid then stays empty), so every
    assignment the rule allows is tried (random draws for N > 14, deterministic ``seed``) and
    the clustering with the least within-cluster sum of squares is kept. Candidates that
    leave a cluster empty are skipped; if all do, the first one's refusal is raised.
    """
    positions = np.asarray(positions, dtype=float)
    if len(positions) < count:
        raise ClusteringError(
            f'{len(positions)} hand positions for {count} clusters: collect more samples')
    box = minimal_bounding_box(positions)
    rng = np.random.default_rng(seed)
    best: Clustering | None = None
    error: ClusteringError | None = None
    for start in candidate_initialisations(box, count, rng, restarts):
        try:
            result = kmeans(positions, start, max_iterations)
        except ClusteringError as failure:
            error = error or failure
            continue
        if best is None or result.inertia(positions) < best.inertia(positions):
            best = result
    if best is None:
        raise error if error is not None else ClusteringError('k-means failed')
    return best


def neighbourhood(positions: np.ndarray, clustering: Clustering, rho: float) -> np.ndarray:
    """Eq. 1: mask (S,) of samples within ``rho`` metres of their own centroid."""
    offsets = positions - clustering.centroids[clustering.labels]
    return np.sqrt(np.sum(offsets ** 2, axis=1)) <= rho
