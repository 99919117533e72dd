"""IKNS calibration: clusters, per-cluster PCA, signs and ranges (seed 000, section 4.2.2).

Input: per sample the joint angles q (S, J), joint velocities q-dot (S, J) and hand position
p (S, 3) recorded while the user held the hand at calibration points and explored the null
space. Output: per cluster j the centroid mu_j, the direction Z_j (unit, 1 x J), and m_j, M_j
(minimum and maximum of Z_j q over the cluster's samples, used by eq. 2).

PCA rule (the seed's 80 %): Z_j is the first principal component of the cluster's joint
velocities; the explained fraction of PC1 is stored per cluster. When it is below
``pca_threshold`` the seed allows "the norm of the first two PCs"; here ``two_pc_rule``
chooses: ``'first'`` (keep PC1, as every subject of the seed's experiments did; the summary
lists the cluster), ``'combined'`` (Z_j = unit vector of sqrt(l1) PC1 + sqrt(l2) PC2, the
direction of the two-PC motion's standard deviation, PC2 signed to agree with the
neighbours' directions) or ``'refuse'``.

PCA signs are arbitrary: every Z_j is aligned to its neighbour along a minimum spanning tree
of the centroids (nearest clusters first, so slowly turning directions stay consistent), then
the whole set is flipped so that the joint with the largest mean |Z| has a positive mean
component (a deterministic convention: c grows with that joint).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.sparse.csgraph import breadth_first_order, minimum_spanning_tree
from scipy.spatial.distance import cdist

from ikns_node.core.clustering import ClusteringError, cluster_workspace, neighbourhood
from ikns_node.core.natural_neighbour import InterpolationError, NaturalNeighbourInterpolator


class CalibrationError(ValueError):
    """Calibration data the decoder refuses; the message says what to do."""


@dataclass(frozen=True)
class CalibrationSettings:
    """Tunables of the calibration (defaults from seed 000)."""

    n_clusters: int = 10
    rho: float = 0.05                 # eq. 1 neighbourhood radius, metres
    pca_threshold: float = 0.8        # PC1 explained-variance rule
    two_pc_rule: str = 'first'
    max_iterations: int = 100
    min_cluster_samples: int = 30
    min_velocity_rms: float = 0.02    # rad/s: below, the user did not move in the cluster
    range_percentile: float = 0.0     # 0: m_j, M_j are min and max; p: the p and 100-p percentiles
    seed: int = 0
    restarts: int = 10

    def __post_init__(self) -> None:
        if self.two_pc_rule not in ('first', 'combined', 'refuse'):
            raise ValueError(f"two_pc_rule {self.two_pc_rule!r} must be 'first', 'combined' or 'refuse'")
        if self.n_clusters < 4:
            raise CalibrationError(
                f'n_clusters = {self.n_clusters}: the 3D triangulation needs at least 4 clusters '
                '(the seed uses 10): set n_clusters >= 4')
        if not 0.0 <= self.range_percentile < 50.0:
            raise ValueError('range_percentile must be in [0, 50)')


@dataclass
class IknsCalibration:
    """A calibrated IKNS: one row per cluster (N clusters, J joints)."""

    joint_names: tuple[str, ...]
    centroids: np.ndarray               # (N, 3) metres, hand frame of reference
    null_space_direction: np.ndarray    # (N, J) Z_j, unit rows, signs aligned
    minimum: np.ndarray                 # (N,) m_j, radians along Z_j
    maximum: np.ndarray                 # (N,) M_j
    explained_variance: np.ndarray      # (N,) fraction of PC1
    sample_count: np.ndarray            # (N,) samples used per cluster (within rho)
    rho: float
    arm_parameters: dict[str, float] = field(default_factory=dict)
    source: str = ''
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def cluster_count(self) -> int:
        return len(self.centroids)

    def summary(self) -> dict[str, Any]:
        return {
            'clusters': self.cluster_count, 'rho_m': self.rho, 'source': self.source,
            'explained_variance': [round(float(v), 3) for v in self.explained_variance],
            'below_pca_threshold': [int(j) for j in np.flatnonzero(
                self.explained_variance < self.settings.get('pca_threshold', 0.8))],
            'samples_per_cluster': [int(n) for n in self.sample_count],
            'range_rad': [round(float(v), 4) for v in self.maximum - self.minimum],
        }


def _principal_components(velocities: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (descending) and eigenvectors (rows) of the velocities' covariance."""
    centred = velocities - velocities.mean(axis=0)
    _, singular, vt = np.linalg.svd(centred, full_matrices=False)
    return singular ** 2 / max(len(velocities) - 1, 1), vt


def align_signs(directions: np.ndarray, centroids: np.ndarray) -> np.ndarray:
    """Flip rows of ``directions`` (N, J) to a common orientation (module docstring)."""
    directions = np.array(directions, dtype=float)
    if len(directions) > 1:
        tree = minimum_spanning_tree(cdist(centroids, centroids) + 1e-12)
        order, predecessors = breadth_first_order(tree, 0, directed=False)
        for node in order[1:]:
            if directions[node] @ directions[predecessors[node]] < 0:
                directions[node] *= -1.0
    mean = directions.mean(axis=0)
    key = int(np.argmax(np.abs(directions).mean(axis=0)))
    if mean[key] < 0:
        directions *= -1.0
    return directions


def calibrate(positions: np.ndarray, velocities: np.ndarray, hand_positions: np.ndarray,
              joint_names: Sequence[str], settings: CalibrationSettings | None = None, *,
              arm_parameters: dict[str, float] | None = None, source: str = '') -> IknsCalibration:
    """Compute the IKNS calibration from samples (q (S, J), q-dot (S, J), p (S, 3)).

    Raises ``CalibrationError`` (with what to do) for too few samples, empty or small
    clusters, clusters without motion, PC1 below the threshold under ``'refuse'``, and
    centroids that cannot be triangulated.
    """
    settings = settings or CalibrationSettings()
    q = np.asarray(positions, dtype=float)
    qdot = np.asarray(velocities, dtype=float)
    p = np.asarray(hand_positions, dtype=float)
    joints = len(joint_names)
    if q.ndim != 2 or q.shape[1] != joints or qdot.shape != q.shape or p.shape != (len(q), 3):
        raise CalibrationError(
            f'calibration arrays do not match: q {q.shape}, q-dot {qdot.shape}, hand {p.shape} '
            f'for {joints} joints')
    if not (np.isfinite(q).all() and np.isfinite(qdot).all() and np.isfinite(p).all()):
        raise CalibrationError('calibration samples contain NaN or infinity: re-record them')
    needed = settings.n_clusters * settings.min_cluster_samples
    if len(q) < needed:
        raise CalibrationError(
            f'{len(q)} calibration samples, at least {needed} are needed ({settings.n_clusters} '
            f'clusters x min_cluster_samples {settings.min_cluster_samples}): hold each point longer')
    try:
        clustering = cluster_workspace(p, settings.n_clusters, settings.max_iterations,
                                       settings.seed, settings.restarts)
    except ClusteringError as error:
        raise CalibrationError(str(error)) from None
    kept = neighbourhood(p, clustering, settings.rho)
    directions, explained, counts, second = [], [], [], []
    for j in range(settings.n_clusters):
        members = kept & (clustering.labels == j)
        count = int(members.sum())
        if count < settings.min_cluster_samples:
            raise CalibrationError(
                f'cluster {j} (hand near {np.round(clustering.centroids[j], 3).tolist()} m) has '
                f'{count} samples within rho = {settings.rho} m, at least '
                f'{settings.min_cluster_samples} are needed: hold the hand steadier at that '
                'point, hold it longer, or increase rho')
        variances, components = _principal_components(qdot[members])
        total = float(variances.sum())
        if np.sqrt(total) < settings.min_velocity_rms:
            raise CalibrationError(
                f'cluster {j}: the joints barely moved (velocity RMS {np.sqrt(total):.4f} rad/s '
                f'< {settings.min_velocity_rms}): at each point move the elbow through its whole '
                'range while holding the hand still')
        ratio = float(variances[0] / total)
        if ratio < settings.pca_threshold and settings.two_pc_rule == 'refuse':
            raise CalibrationError(
                f'cluster {j}: PC1 explains {100 * ratio:.0f} % of the joint-velocity variance, '
                f'below {100 * settings.pca_threshold:.0f} %: explore only the elbow swivel '
                "while holding the hand still, or set two_pc_rule to 'first' or 'combined'")
        directions.append(components[0])
        second.append(components[1] * np.sqrt(variances[1] / variances[0]) if len(variances) > 1
                      else np.zeros(joints))
        explained.append(ratio)
        counts.append(count)
    centroids = clustering.centroids
    Z = align_signs(np.array(directions), centroids)
    if settings.two_pc_rule == 'combined':
        for j in np.flatnonzero(np.array(explained) < settings.pca_threshold):
            extra = second[j] if second[j] @ Z.mean(axis=0) >= 0 else -second[j]
            combined = Z[j] + extra
            Z[j] = combined / np.linalg.norm(combined)
    minimum, maximum = np.empty(len(Z)), np.empty(len(Z))
    for j in range(len(Z)):
        projection = q[kept & (clustering.labels == j)] @ Z[j]
        low = settings.range_percentile
        minimum[j], maximum[j] = np.percentile(projection, [low, 100.0 - low])
    calibration = IknsCalibration(
        joint_names=tuple(joint_names), centroids=centroids, null_space_direction=Z,
        minimum=minimum, maximum=maximum, explained_variance=np.array(explained),
        sample_count=np.array(counts), rho=settings.rho, arm_parameters=dict(arm_parameters or {}),
        source=source, settings=settings.__dict__.copy())
    # Refuse here, not at the first decoded sample, when the centroids span no volume.
    try:
        NaturalNeighbourInterpolator(centroids)
    except InterpolationError as error:
        raise CalibrationError(str(error)) from None
    return calibration
