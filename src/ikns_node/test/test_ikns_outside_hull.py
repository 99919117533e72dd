"""IKNS outside the calibrated box (no rclpy): the nearest-hull-point fallback against a
hand computation (for a box-shaped hull it is the clamp to the box), and a virtual subject
whose hand leaves the box above and in front while the elbow swivels: c stays continuous,
in [0, 1], and its gain within stated bounds of the in-box gain."""

import numpy as np
import pytest

from ikns_node.core import simulation as sim
from ikns_node.core.arm_model import HumanArmModel
from ikns_node.core.calibration import calibrate
from ikns_node.core.decoder import IknsDecoder
from ikns_node.core.natural_neighbour import NaturalNeighbourInterpolator

#: The stated bounds: outside the box the gain dc/dpsi stays within 15 % of the gain at the
#: box centre, and a +-0.4 rad swivel sweep (inside the calibration's +-0.5 rad) saturates
#: in at most 5 % of the samples.
GAIN_TOLERANCE = 0.15
MAX_SATURATED = 0.05
OUTSIDE = 0.08  # m beyond the box's faces
ABOVE = np.array([0.0, 0.0, sim.BOX_HALF_EXTENTS[2] + OUTSIDE])
IN_FRONT = np.array([sim.BOX_HALF_EXTENTS[0] + OUTSIDE, 0.0, 0.0])


def decode_all(decoder, recording):
    return [decoder.decode(q, p) for q, p in zip(recording.positions, recording.hand_positions, strict=True)]


@pytest.fixture(scope='module')
def subject():
    arm = HumanArmModel()
    recording = sim.simulate_calibration(arm, seed=0)
    calibration = calibrate(recording.positions, recording.velocities, recording.hand_positions,
                            arm.joint_names, arm_parameters=arm.parameters.as_dict())
    return arm, IknsDecoder(calibration)


def test_nearest_hull_point_of_a_box_is_the_clamp_to_the_box():
    low, high = np.array([0.1, -0.2, -0.3]), np.array([0.4, 0.1, -0.1])
    corners = np.array([[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1])
                        for z in (low[2], high[2])])
    rng = np.random.default_rng(0)
    sites = np.vstack([corners, rng.uniform(low, high, size=(6, 3))])   # inner sites do not change the hull
    interpolator = NaturalNeighbourInterpolator(sites)
    for x in rng.uniform(low - 0.3, high + 0.3, size=(200, 3)):
        if interpolator.inside(x):
            assert interpolator.hull_distance(x) == 0.0
            continue
        clamp = np.clip(x, low, high)
        np.testing.assert_allclose(interpolator.nearest_hull_point(x), clamp, atol=1e-12)
        assert interpolator.hull_distance(x) == pytest.approx(np.linalg.norm(x - clamp), abs=1e-12)
        assert interpolator.inside(interpolator.project_inside(x))


def test_the_fallback_is_1_lipschitz_and_its_values_stay_in_the_sites_range(subject):
    _, decoder = subject
    interpolator = decoder.interpolator
    rng = np.random.default_rng(1)
    centre = sim.BOX_CENTRE
    values = decoder.calibration.maximum - decoder.calibration.minimum
    for _ in range(100):
        x = centre + rng.normal(size=3) * 0.3
        if interpolator.inside(x):
            continue
        step = rng.normal(size=3) * 1e-4
        moved = interpolator.nearest_hull_point(x + step) - interpolator.nearest_hull_point(x)
        assert np.linalg.norm(moved) <= np.linalg.norm(step) * (1 + 1e-9)
        span = interpolator.weights(x) @ values
        assert values.min() - 1e-12 <= span <= values.max() + 1e-12


@pytest.mark.parametrize(('where', 'offset'), [
    ('above', ABOVE), ('in front', IN_FRONT), ('above and in front', ABOVE + IN_FRONT)])
def test_gain_and_saturation_outside_the_box_stay_near_the_in_box_ones(subject, where, offset):
    arm, decoder = subject
    def raw(q, p):
        return decoder.decode(q, p).raw

    reference = sim.swivel_response(raw, sim.swivel_sweep(arm, sim.BOX_CENTRE))
    recording = sim.swivel_sweep(arm, sim.BOX_CENTRE + offset)
    outputs = decode_all(decoder, recording)
    assert all(o.outside_hull and o.hull_distance > 0.05 for o in outputs), where
    assert all(0.0 <= o.control <= 1.0 for o in outputs)
    response = sim.swivel_response(raw, recording)
    assert reference.saturated == 0.0
    assert abs(response.gain / reference.gain - 1.0) <= GAIN_TOLERANCE, (where, response, reference)
    assert response.saturated <= MAX_SATURATED, (where, response)


def test_c_is_continuous_as_the_hand_leaves_the_box_and_moves_away(subject):
    arm, decoder = subject
    start, end = sim.BOX_CENTRE, sim.BOX_CENTRE + np.array([0.0, 0.0, sim.BOX_HALF_EXTENTS[2] + 0.15])

    def path(t):
        return start + (end - start) * min(t / 6.0, 1.0)

    # The hand rises out of the box in 6 s at ~3.5 cm/s while the swivel sweeps +-0.3 rad.
    recording = sim.simulate_trial(arm, path, lambda t: 0.3 * np.sin(2 * np.pi * 0.25 * t), 7.0)
    outputs = decode_all(decoder, recording)
    c = np.array([o.raw for o in outputs])
    outside = np.array([o.outside_hull for o in outputs])
    assert outside.any() and not outside[0]
    # Per 10 ms sample, c moves with the swivel (|dc/dpsi| ~1, dpsi <= 0.005 rad) and the
    # drift of the posture: never a jump, at the crossing or after it.
    steps = np.abs(np.diff(c))
    crossing = int(np.argmax(outside))
    assert steps.max() < 0.02, steps.max()
    assert steps[crossing - 1] < 0.02
    distances = np.array([o.hull_distance for o in outputs])
    assert distances[crossing] < 0.002 and np.all(np.diff(distances[crossing:]) > -1e-3)


def test_the_earlier_radial_fallback_is_kept_for_comparison(subject):
    _, decoder = subject
    radial = IknsDecoder(decoder.calibration, fallback='radial')
    beside = sim.BOX_CENTRE + np.array([0.0, sim.BOX_HALF_EXTENTS[1] + 0.3, 0.0])
    near = decoder.interpolator.nearest_hull_point(beside)
    ray = radial.interpolator.radial_hull_point(beside)
    assert np.linalg.norm(near - beside) <= np.linalg.norm(ray - beside) + 1e-12
    with pytest.raises(ValueError, match='fallback'):
        NaturalNeighbourInterpolator(decoder.calibration.centroids, fallback='extrapolate')
