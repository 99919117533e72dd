"""``minimal_bounding_box`` with np.cross, np.roll and np.ptp written out (``_cross3``, a
concatenation, max - min) against the implementation before (``_reference_box``, kept here):
bit-for-bit the same box (centre, axes, half extents) on random clouds, box-corner calibrations
and the bundled session's calibration hand positions; ``_cross3`` equal to np.cross."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull, QhullError

from ikns_node.core import simulation as sim
from ikns_node.core.arm_model import HumanArmModel
from ikns_node.core.clustering import BoundingBox, _cross3, minimal_bounding_box

BAGS = Path(__file__).resolve().parents[3] / 'bags'


def _reference_rectangle(points):
    hull = points[ConvexHull(points).vertices]
    edges = np.roll(hull, -1, axis=0) - hull
    angles = np.unique(np.mod(np.arctan2(edges[:, 1], edges[:, 0]), np.pi / 2))
    c, s = np.cos(angles), np.sin(angles)
    axis_u = np.stack([c, s], axis=1)
    axis_v = np.stack([-s, c], axis=1)
    pu, pv = hull @ axis_u.T, hull @ axis_v.T
    areas = np.ptp(pu, axis=0) * np.ptp(pv, axis=0)
    best = int(np.argmin(areas))
    axes = np.stack([axis_u[best], axis_v[best]])
    projected = hull @ axes.T
    return float(areas[best]), axes, projected.min(axis=0), projected.max(axis=0)


def _reference_box(positions):
    """The implementation before (np.cross, np.roll, np.ptp)."""
    positions = np.asarray(positions, dtype=float)
    hull = ConvexHull(positions)
    vertices = positions[hull.vertices]
    best = None
    for normal in np.unique(np.round(hull.equations[:, :3], 12), axis=0):
        normal = normal / np.linalg.norm(normal)
        helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
        first = np.cross(normal, helper)
        first /= np.linalg.norm(first)
        second = np.cross(normal, first)
        plane = vertices @ np.stack([first, second]).T
        try:
            area, axes2d, low, high = _reference_rectangle(plane)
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
    return best[1]


def _assert_same(box, reference):
    np.testing.assert_array_equal(box.centre, reference.centre)
    np.testing.assert_array_equal(box.axes, reference.axes)
    np.testing.assert_array_equal(box.half_extents, reference.half_extents)


def test_cross3_equals_numpy():
    rng = np.random.default_rng(0)
    for u, v in rng.normal(size=(2000, 2, 3)) * rng.uniform(1e-6, 1e3, size=(2000, 2, 1)):
        np.testing.assert_array_equal(_cross3(u, v), np.cross(u, v))
    np.testing.assert_array_equal(_cross3(np.array([0.0, 0.0, 1.0]), np.eye(3)[0]), [0.0, 1.0, 0.0])


@pytest.mark.parametrize('seed', range(6))
def test_box_equals_reference_on_clouds(seed):
    rng = np.random.default_rng(seed)
    cloud = rng.normal(size=(int(rng.integers(20, 400)), 3)) * rng.uniform(0.05, 1.0, size=3)
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    _assert_same(minimal_bounding_box(cloud @ rotation), _reference_box(cloud @ rotation))


def test_box_equals_reference_on_calibrations():
    arm = HumanArmModel()
    for seed in range(3):
        recording = sim.simulate_calibration(arm, duration=1.0, rate=100.0, seed=seed)
        _assert_same(minimal_bounding_box(recording.hand_positions),
                     _reference_box(recording.hand_positions))
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    _assert_same(minimal_bounding_box(corners * sim.BOX_HALF_EXTENTS + sim.BOX_CENTRE),
                 _reference_box(corners * sim.BOX_HALF_EXTENTS + sim.BOX_CENTRE))


def test_box_equals_reference_on_the_bundled_session(monkeypatch):
    """The box of the session's own calibration (the offline core's automatic compute)."""
    from ikns_node.core import clustering
    from ikns_node.offline import IknsCore
    from srl_common.bag_types import srl_typestore
    from srl_common.bags import SessionBag
    from srl_common.offline import run_cores

    boxes = []

    def spy(positions):
        box = minimal_bounding_box(positions)
        boxes.append((np.array(positions), box))
        return box

    monkeypatch.setattr(clustering, 'minimal_bounding_box', spy)
    store = srl_typestore()
    with SessionBag(BAGS / 'ikns_session', topics=['/human/joint_states', '/srl/calibration/phase']) as bag:
        run_cores(list(bag.messages()), [IknsCore(store)], store, copy_inputs=False)
    assert len(boxes) == 1 and len(boxes[0][0]) > 1000
    _assert_same(boxes[0][1], _reference_box(boxes[0][0]))
