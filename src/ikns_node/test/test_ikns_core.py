"""IKNS / EKNS core against the simulated arm's ground truth and reference computations."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from ikns_node.core import simulation as sim
from ikns_node.core.arm_model import HUMAN_ARM_JOINTS, ArmParameters, HumanArmModel
from ikns_node.core.calibration import CalibrationError, CalibrationSettings, align_signs, calibrate
from ikns_node.core.calibration_io import load_ekns, load_ikns, save_ekns, save_ikns
from ikns_node.core.clustering import (
    BoundingBox,
    ClusteringError,
    cluster_workspace,
    initial_centroids,
    kmeans,
    minimal_bounding_box,
    neighbourhood,
)
from ikns_node.core.decoder import IknsDecoder
from ikns_node.core.ekns import EknsCalibrationError, calibrate_ekns, foot_signal
from ikns_node.core.mappings import OutputMapping
from ikns_node.core.natural_neighbour import InterpolationError, NaturalNeighbourInterpolator
from ikns_node.core.velocity import JointVelocityEstimator
from srl_common.calibration_files import CalibrationFileError, save_calibration
from srl_common.conversions import MODE_POSITION, MODE_VELOCITY


@pytest.fixture(scope='module')
def arm():
    return HumanArmModel()


@pytest.fixture(scope='module')
def recording(arm):
    return sim.simulate_calibration(arm, seed=3)


@pytest.fixture(scope='module')
def calibration(arm, recording):
    return calibrate(recording.positions, recording.velocities, recording.hand_positions,
                     arm.joint_names, arm_parameters=arm.parameters.as_dict(), source='simulated')


# ---------------------------------------------------------------------------- arm model

def test_arm_zero_posture_and_jacobian(arm):
    lengths = ArmParameters(0.31, 0.26, 0.07)
    model = HumanArmModel(lengths)
    assert model.joint_names == HUMAN_ARM_JOINTS
    assert np.allclose(model.hand_position(np.zeros(7)), [0, 0, -(0.31 + 0.26 + 0.07)])
    q = sim.NOMINAL_POSTURE
    J = arm.jacobian(q)
    assert J.shape == (6, 7)
    step = 1e-6
    numeric = np.column_stack([
        (arm.hand_position(q + step * e) - arm.hand_position(q - step * e)) / (2 * step) for e in np.eye(7)])
    assert np.allclose(J[:3], numeric, atol=1e-6)
    assert np.linalg.norm(J @ arm.null_space_direction(q)) < 1e-10
    with pytest.raises(ValueError, match='upper_arm_length'):
        ArmParameters(upper_arm_length=0.0)


def test_elbow_flexion_brings_the_forearm_forwards(arm):
    q = np.zeros(7)
    q[3] = np.pi / 2
    assert arm.hand_position(q)[0] == pytest.approx(0.27 + 0.08)


# ---------------------------------------------------------------------------- ground truth

def test_learned_directions_match_the_jacobian_null_space(arm, recording, calibration):
    assert calibration.cluster_count == 10
    assert np.all(calibration.explained_variance >= 0.8)
    for j, centroid in enumerate(calibration.centroids):
        nearest = int(np.argmin(np.sum((recording.hand_positions - centroid) ** 2, axis=1)))
        truth = arm.null_space_direction(recording.positions[nearest])
        assert abs(calibration.null_space_direction[j] @ truth) > 0.95, j
    # Each centroid found one of the seed's calibration points (10 clusters, 10 points).
    distance = np.linalg.norm(calibration.centroids[:, None] - sim.calibration_points()[None], axis=2)
    assert np.all(distance.min(axis=0) < 0.01)


def _decode(decoder, trial):
    return np.array([decoder.decode(q, p).control for q, p in zip(trial.positions, trial.hand_positions,
                                                                  strict=True)])


def test_swivel_recovered_while_the_hand_moves_and_hand_alone_barely_changes_c(arm, calibration):
    decoder = IknsDecoder(calibration)

    def path(t):
        return sim.BOX_CENTRE + np.array([0.04 * np.sin(0.5 * t), 0.05 * np.sin(0.3 * t),
                                          0.04 * np.cos(0.4 * t)])

    swivel_trial = sim.simulate_trial(arm, path, lambda t: 0.35 * np.sin(2 * np.pi * 0.25 * t), 8.0)
    c = _decode(decoder, swivel_trial)
    # PCA signs are a convention (module docstring): the recovered signal may be mirrored.
    assert abs(np.corrcoef(c, swivel_trial.swivel)[0, 1]) > 0.95
    assert np.ptp(c) > 0.5
    hand_only = sim.simulate_trial(arm, path, lambda t: 0.0, 8.0)
    assert np.std(_decode(decoder, hand_only)) < 0.25 * np.std(c)


# ---------------------------------------------------------------------------- interpolation

def _sites(seed, count=12):
    return np.random.default_rng(seed).uniform(size=(count, 3))


def _inside_points(interpolator, rng, count):
    weights = rng.dirichlet(np.ones(len(interpolator.sites)), size=count)
    return weights @ interpolator.sites


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), count=st.integers(5, 30))
def test_natural_neighbour_reproduces_linear_functions_with_convex_weights(seed, count):
    rng = np.random.default_rng(seed)
    interpolator = NaturalNeighbourInterpolator(_sites(seed, count))
    gradient, offset = rng.normal(size=(3, 2)), rng.normal(size=2)
    values = interpolator.sites @ gradient + offset
    for x in _inside_points(interpolator, rng, 5):
        weights = interpolator.weights(x)
        assert np.all(weights >= 0.0)
        assert weights.sum() == pytest.approx(1.0, abs=1e-12)
        assert np.allclose(weights @ interpolator.sites, x, atol=1e-9)
        assert np.allclose(interpolator.interpolate(x, values), x @ gradient + offset, atol=1e-9)


def test_sibson_weights_equal_stolen_voronoi_volumes():
    # Independent reference: Monte Carlo estimate of the volume x's cell takes from each site.
    rng = np.random.default_rng(0)
    grid = (np.stack(np.meshgrid(*[np.arange(4)] * 3), axis=-1).reshape(-1, 3) + 0.5) / 4
    sites = grid + rng.uniform(-0.08, 0.08, size=grid.shape)
    interpolator = NaturalNeighbourInterpolator(sites)
    x = np.array([0.52, 0.47, 0.55])
    half_width = 0.3
    samples = x + rng.uniform(-half_width, half_width, size=(400_000, 3))
    distance, owner = cKDTree(sites).query(samples)
    taken = np.sum((samples - x) ** 2, axis=1) < distance ** 2
    assert np.abs(samples[taken] - x).max() < 0.95 * half_width  # x's whole cell was sampled
    reference = np.bincount(owner[taken], minlength=len(sites)) / taken.sum()
    assert np.allclose(interpolator.weights(x), reference, atol=0.01)


def test_natural_neighbour_is_continuous_across_faces_and_exact_at_sites():
    interpolator = NaturalNeighbourInterpolator(_sites(11, 15))
    tri = interpolator.triangulation
    rng = np.random.default_rng(1)
    interior = [(s, f) for s in range(len(tri.simplices)) for f in range(4) if tri.neighbors[s, f] >= 0]
    for simplex, face in interior[:10]:
        vertices = interpolator.sites[np.delete(tri.simplices[simplex], face)]
        on_face = rng.dirichlet(np.ones(3)) @ vertices
        normal = np.cross(vertices[1] - vertices[0], vertices[2] - vertices[0])
        normal /= np.linalg.norm(normal)
        at_face = interpolator.weights(on_face)
        for epsilon in (1e-4, 1e-6):
            below, above = (interpolator.weights(on_face + s * epsilon * normal) for s in (-1, 1))
            assert np.abs(below - at_face).max() < 200 * epsilon
            assert np.abs(above - at_face).max() < 200 * epsilon
    for index, site in enumerate(interpolator.sites):
        assert interpolator.weights(site)[index] == pytest.approx(1.0)


def test_outside_the_hull_the_fallback_is_continuous_and_convex():
    interpolator = NaturalNeighbourInterpolator(_sites(5, 12))
    far = interpolator.sites.mean(axis=0) + np.array([3.0, 0.5, -0.2])
    assert not interpolator.inside(far)
    weights = interpolator.weights(far)
    assert np.all(weights >= 0) and weights.sum() == pytest.approx(1.0)
    nearby = interpolator.weights(far + 1e-6)
    assert np.abs(nearby - weights).max() < 1e-3
    inside_point = interpolator.project_inside(far)
    assert interpolator.inside(inside_point)


def test_interpolator_refuses_too_few_or_coplanar_sites():
    with pytest.raises(InterpolationError, match='at least 4'):
        NaturalNeighbourInterpolator(_sites(0, 3))
    flat = _sites(0, 8)
    flat[:, 2] = 0.5
    with pytest.raises(InterpolationError, match='span no volume'):
        NaturalNeighbourInterpolator(flat)


# ---------------------------------------------------------------------------- clustering

def _rotated_box_points(rng, count=4000):
    rotation = pin.rpy.rpyToMatrix(0.3, -0.2, 0.7)
    half = np.array([0.1, 0.05, 0.03])
    local = rng.uniform(-1, 1, size=(count, 3)) * half
    return local @ rotation.T + np.array([0.3, 0.0, -0.1]), 8 * np.prod(half)


def test_minimal_bounding_box_of_a_rotated_box():
    points, volume = _rotated_box_points(np.random.default_rng(0))
    box = minimal_bounding_box(points)
    assert box.volume == pytest.approx(volume, rel=0.05)
    assert box.volume < np.prod(np.ptp(points, axis=0))
    local = (points - box.centre) @ box.axes.T
    assert np.all(np.abs(local) <= box.half_extents + 1e-9)
    assert np.allclose(box.axes @ box.axes.T, np.eye(3), atol=1e-9)


@pytest.fixture
def unit_box():
    return BoundingBox(np.zeros(3), np.eye(3), np.ones(3))


def _is_corner(point):
    return np.allclose(np.abs(point), 1.0)


def _is_face_centre(point):
    return sorted(np.abs(point)) == pytest.approx([0.0, 0.0, 1.0])


@pytest.mark.parametrize('count', [4, 7])
def test_initialisation_below_8_uses_distinct_random_corners(unit_box, count):
    draws = [initial_centroids(unit_box, count, np.random.default_rng(seed)) for seed in range(5)]
    for centroids in draws:
        assert len(centroids) == count and all(_is_corner(c) for c in centroids)
        assert len({tuple(c) for c in centroids}) == count
    assert len({tuple(map(tuple, d)) for d in draws}) > 1


@pytest.mark.parametrize('count', [8, 10, 13])
def test_initialisation_8_to_13_uses_all_corners_and_random_faces(unit_box, count):
    centroids = initial_centroids(unit_box, count, np.random.default_rng(2))
    assert all(_is_corner(c) for c in centroids[:8])
    assert len({tuple(c) for c in centroids[:8]}) == 8
    faces = centroids[8:]
    assert len(faces) == count - 8 and all(_is_face_centre(c) for c in faces)
    assert len({tuple(c) for c in faces}) == count - 8


def test_clustering_tries_every_assignment_the_rule_allows(unit_box):
    from ikns_node.core.clustering import candidate_initialisations

    rng = np.random.default_rng(0)
    assert len(candidate_initialisations(unit_box, 10, rng, 5)) == 15  # C(6, 2) face pairs
    assert len(candidate_initialisations(unit_box, 5, rng, 5)) == 56   # C(8, 5) corner sets
    assert len(candidate_initialisations(unit_box, 14, rng, 5)) == 1
    assert len(candidate_initialisations(unit_box, 20, rng, 5)) == 5


def test_initialisation_14_uses_every_corner_and_face(unit_box):
    first = initial_centroids(unit_box, 14, np.random.default_rng(0))
    second = initial_centroids(unit_box, 14, np.random.default_rng(1))
    assert np.array_equal(first, second)
    assert sum(map(_is_corner, first)) == 8 and sum(map(_is_face_centre, first)) == 6


def test_initialisation_above_14_adds_random_points_on_faces(unit_box):
    centroids = initial_centroids(unit_box, 20, np.random.default_rng(0))
    assert sum(map(_is_corner, centroids[:14])) == 8 and sum(map(_is_face_centre, centroids[:14])) == 6
    extra = centroids[14:]
    assert len(extra) == 6
    assert np.all(np.isclose(np.abs(extra).max(axis=1), 1.0)) and np.all(np.abs(extra) <= 1.0)


def test_kmeans_stops_when_assignments_stop_changing_or_at_the_cap():
    rng = np.random.default_rng(0)
    centres = sim.calibration_points()
    points = np.repeat(centres, 50, axis=0) + rng.normal(scale=0.005, size=(500, 3))
    result = cluster_workspace(points, 10, max_iterations=100, seed=0)
    assert result.converged and result.iterations < 100
    assert np.linalg.norm(result.centroids[:, None] - centres[None], axis=2).min(axis=0).max() < 0.005
    # Started on 10 random samples (several in one cluster), k-means needs a few iterations.
    start = points[np.random.default_rng(0).choice(500, 10, replace=False)]
    assert kmeans(points, start, max_iterations=100).iterations > 1
    capped = kmeans(points, start, max_iterations=1)
    assert not capped.converged and capped.iterations == 1
    kept = neighbourhood(points, result, rho=0.01)
    assert 0.5 < kept.mean() < 1.0
    with pytest.raises(ClusteringError, match='received no hand positions'):
        kmeans(points, np.vstack([points[:3], [[10.0, 10.0, 10.0]]]), max_iterations=10)


def lloyd_reference(positions, centroids, max_iterations):
    """Lloyd's k-means written out (the implementation ``kmeans`` replaced): numpy nearest
    centroids, bincount means, stop when no label changes; ``None`` when a cluster empties."""
    centroids = np.array(centroids, dtype=float)

    def assign(c):
        return np.argmin(np.sum((positions[:, None, :] - c[None, :, :]) ** 2, axis=2), axis=1)

    labels = assign(centroids)
    for iteration in range(1, max_iterations + 1):
        counts = np.bincount(labels, minlength=len(centroids))
        if np.any(counts == 0):
            return None
        centroids = np.stack([np.bincount(labels, weights=positions[:, a], minlength=len(centroids)) / counts
                              for a in range(3)], axis=1)
        new_labels = assign(centroids)
        if np.array_equal(new_labels, labels):
            return centroids, labels, iteration, True
        labels = new_labels
    return centroids, labels, max_iterations, False


@pytest.mark.parametrize(('count', 'max_iterations'), [(10, 100), (5, 100), (8, 100), (10, 1), (5, 2)])
def test_kmeans_equals_the_lloyd_reference_on_the_calibration_data(recording, count, max_iterations):
    # scipy's kmeans2 steps from every start point the seed's rule allows on the simulated
    # calibration: the same labels, centroids (1e-12 m), iteration counts and empty clusters.
    positions = np.asarray(recording.hand_positions, dtype=float)
    box = minimal_bounding_box(positions)
    from ikns_node.core.clustering import candidate_initialisations

    starts = candidate_initialisations(box, count, np.random.default_rng(0), 10)
    compared = 0
    for start in starts:
        reference = lloyd_reference(positions, start, max_iterations)
        if reference is None:
            with pytest.raises(ClusteringError, match='received no hand positions'):
                kmeans(positions, start, max_iterations)
            continue
        result = kmeans(positions, start, max_iterations)
        assert np.array_equal(result.labels, reference[1])
        np.testing.assert_allclose(result.centroids, reference[0], rtol=0, atol=1e-12)
        assert (result.iterations, result.converged) == reference[2:]
        compared += 1
    assert compared >= 1


def test_sign_alignment_makes_neighbouring_directions_agree():
    rng = np.random.default_rng(4)
    centroids = sim.calibration_points()
    base = np.array([0.2, -0.5, 0.7, 0.1, 0.4, 0.0, 0.2])
    directions = base + 0.2 * rng.normal(size=(10, 7))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    flipped = directions * rng.choice([-1.0, 1.0], size=(10, 1))
    aligned = align_signs(flipped, centroids)
    assert np.all(aligned @ aligned.T > 0)
    assert np.allclose(np.abs(aligned), np.abs(directions))
    key = np.argmax(np.abs(aligned).mean(axis=0))
    assert aligned[:, key].mean() > 0


# ---------------------------------------------------------------------------- refusals

def test_refusals_say_what_to_do(arm, recording):
    q, qdot, p = recording.positions, recording.velocities, recording.hand_positions
    names = arm.joint_names
    with pytest.raises(CalibrationError, match='at least 4 clusters'):
        CalibrationSettings(n_clusters=3)
    with pytest.raises(CalibrationError, match='increase rho'):
        calibrate(q, qdot, p, names, CalibrationSettings(rho=0.0005))
    with pytest.raises(CalibrationError, match='move the elbow'):
        calibrate(q, qdot * 1e-4, p, names)
    noisy = np.random.default_rng(0).normal(size=qdot.shape)
    with pytest.raises(CalibrationError, match='PC1 explains'):
        calibrate(q, noisy, p, names, CalibrationSettings(two_pc_rule='refuse'))
    with pytest.raises(CalibrationError, match='hold each point longer'):
        calibrate(q[:100], qdot[:100], p[:100], names)
    flat = p.copy()
    flat[:, 2] = -0.2
    with pytest.raises(CalibrationError, match='span no volume'):
        calibrate(q, qdot, flat, names)
    bad = q.copy()
    bad[5, 2] = np.nan
    with pytest.raises(CalibrationError, match='NaN'):
        calibrate(bad, qdot, p, names)
    with pytest.raises(CalibrationError, match='do not match'):
        calibrate(q[:, :6], qdot, p, names)


def test_two_pc_rules_keep_or_combine_the_first_components(arm, recording):
    q, p = recording.positions, recording.hand_positions
    noisy = recording.velocities + np.random.default_rng(1).normal(scale=0.4, size=q.shape)
    first = calibrate(q, noisy, p, arm.joint_names)
    assert np.any(first.explained_variance < 0.8)
    assert first.summary()['below_pca_threshold']
    combined = calibrate(q, noisy, p, arm.joint_names, CalibrationSettings(two_pc_rule='combined'))
    low = first.explained_variance < 0.8
    assert not np.allclose(combined.null_space_direction[low], first.null_space_direction[low])
    assert np.allclose(np.linalg.norm(combined.null_space_direction, axis=1), 1.0)


# ---------------------------------------------------------------------------- decoder, EKNS, files

def test_decoder_output_is_clipped_and_flags_the_hull(calibration, recording):
    decoder = IknsDecoder(calibration)
    for q, p in zip(recording.positions[::97], recording.hand_positions[::97], strict=True):
        out = decoder.decode(q, p)
        assert 0.0 <= out.control <= 1.0
        assert out.clipped == (out.raw != out.control)
    far = decoder.decode(recording.positions[0], np.array([2.0, 2.0, 2.0]))
    assert far.outside_hull and 0.0 <= far.control <= 1.0


def test_eq4_foot_signal_and_its_calibration():
    rng = np.random.default_rng(0)
    peaks = rng.uniform(0.3, 0.4, size=10)
    repetitions = [peak * np.sin(np.linspace(0, np.pi, 80)) for peak in peaks]
    result = calibrate_ekns(repetitions, 'ankle')
    assert result.mean_maximum == pytest.approx(peaks.mean(), rel=1e-3)
    theta_hat = result.mean_maximum
    assert foot_signal(0.5 * theta_hat, theta_hat) == pytest.approx(0.5)
    assert foot_signal(theta_hat, theta_hat) == 1.0
    assert foot_signal(2.0 * theta_hat, theta_hat) == 1.0
    assert foot_signal(-0.1, theta_hat) == 0.0
    with pytest.raises(EknsCalibrationError, match='10 are needed'):
        calibrate_ekns(repetitions[:9], 'ankle')
    with pytest.raises(EknsCalibrationError, match='repetition 3'):
        calibrate_ekns([*repetitions[:3], np.array([]), *repetitions[4:]], 'ankle')
    with pytest.raises(EknsCalibrationError, match='lift the toes'):
        calibrate_ekns([r * 0.01 for r in repetitions], 'ankle')


def test_calibration_files_round_trip_and_refuse_other_schemas(tmp_path, calibration):
    path = save_ikns(tmp_path / 'ikns.npz', calibration)
    loaded = load_ikns(path, HUMAN_ARM_JOINTS)
    assert np.array_equal(loaded.null_space_direction, calibration.null_space_direction)
    assert np.array_equal(loaded.centroids, calibration.centroids)
    assert loaded.rho == calibration.rho and loaded.source == 'simulated'
    assert loaded.arm_parameters == calibration.arm_parameters
    with pytest.raises(CalibrationFileError, match='made for joints'):
        load_ikns(path, tuple(reversed(HUMAN_ARM_JOINTS)))
    with pytest.raises(CalibrationFileError, match="is a 'ikns' calibration"):
        load_ekns(path)
    other = save_calibration(tmp_path / 'emg.npz', 'emg', 1, {}, {'W': np.ones(2)})
    with pytest.raises(CalibrationFileError, match="is a 'emg' calibration"):
        load_ikns(other)
    foot = save_ekns(tmp_path / 'ekns.npz', calibrate_ekns([np.array([0.3])] * 10, 'ankle'))
    assert load_ekns(foot, 'ankle').mean_maximum == pytest.approx(0.3)
    with pytest.raises(CalibrationFileError, match='set foot_joint'):
        load_ekns(foot, 'knee')


@pytest.mark.parametrize(('name', 'mode', 'expected'), [
    ('closure', MODE_POSITION, [0.0, 0.25, 1.0]),
    ('radius', MODE_POSITION, [0.0, 0.25, 1.0]),
    ('velocity', MODE_VELOCITY, [-1.0, -0.5, 1.0]),
    ('orientation', MODE_POSITION, [0.0, (0.25 - 0.05) / 0.9, 1.0]),
])
def test_output_mappings(name, mode, expected):
    mapping = OutputMapping(name)
    assert mapping.dof_name == name and mapping.mode == mode
    assert [mapping.value(c) for c in (0.0, 0.25, 1.0)] == pytest.approx(expected)
    assert OutputMapping('orientation').value(0.03) == 0.0


def test_kalman_velocities_beat_finite_differences_on_noisy_angles():
    rng = np.random.default_rng(0)
    t = np.arange(500) / 100.0
    truth_q = np.outer(np.sin(2 * np.pi * 0.5 * t), np.linspace(0.2, 1.0, 7))
    truth_qdot = np.outer(2 * np.pi * 0.5 * np.cos(2 * np.pi * 0.5 * t), np.linspace(0.2, 1.0, 7))
    measured = truth_q + rng.normal(scale=0.003, size=truth_q.shape)
    estimator = JointVelocityEstimator(7, position_noise=0.003)  # default acceleration noise
    estimate = np.array([estimator.update(ti, qi) for ti, qi in zip(t, measured, strict=True)])
    # The causal alternative a streaming node could use: backward differences.
    differences = np.vstack([np.zeros((1, 7)), np.diff(measured, axis=0) / np.diff(t)[:, None]])
    kalman_error = np.sqrt(np.mean((estimate[100:] - truth_qdot[100:]) ** 2))
    difference_error = np.sqrt(np.mean((differences[100:] - truth_qdot[100:]) ** 2))
    assert kalman_error < 0.5 * difference_error
    assert np.all(estimator.update(t[-1] - 1.0, measured[0]) == 0.0)  # time went back: restart
