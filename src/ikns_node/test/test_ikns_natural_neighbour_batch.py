"""The batch path (``NaturalNeighbourInterpolator.prefetch``, used offline by ``IknsCore.prepare``)
against the per-query path it must equal bit for bit: weights, inside flags and hull distances
over random sites and box-corner calibrations, with queries inside, outside, near the hull
(cavities of one tetrahedron), at sites and on Delaunay faces (the nudge); and the offline core
with its prefetch (a list of messages) against the same core fed a stream (no prefetch): the
same commands, field by field, over the bundled session, decoding from a calibration file and
from the session's own calibration."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ikns_node.core import simulation as sim
from ikns_node.core.natural_neighbour import NaturalNeighbourInterpolator
from ikns_node.offline import IknsCore
from ikns_node.offline_calibration import main as calibrate_main
from srl_common.bag_types import srl_typestore
from srl_common.bags import SessionBag
from srl_common.offline import run_cores

BAGS = Path(__file__).resolve().parents[3] / 'bags'
STORE = srl_typestore()


def _sites(kind: str, rng: np.random.Generator) -> np.ndarray:
    if kind == 'random':
        return rng.uniform(-1.0, 1.0, size=(int(rng.integers(5, 16)), 3))
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    faces = np.array([[0, 0, -1], [0, 0, 1]], float)
    sites = np.concatenate([corners, faces]) * sim.BOX_HALF_EXTENTS + sim.BOX_CENTRE
    return sites + rng.normal(scale=0.01, size=sites.shape)  # a calibration's noisy centroids


def _queries(interpolator: NaturalNeighbourInterpolator, rng: np.random.Generator,
             outside: int) -> np.ndarray:
    sites = interpolator.sites
    low, high = sites.min(axis=0), sites.max(axis=0)
    span = high - low
    inside = rng.uniform(low, high, size=(400, 3))
    far = rng.uniform(low - span, high + span, size=(outside, 3))
    # Beside the hull, inside and outside it.
    directions = rng.normal(size=(200, 3))
    near = sites.mean(axis=0) + directions / np.linalg.norm(directions, axis=1, keepdims=True) * span.max()
    near = np.array([interpolator.nearest_hull_point(x) for x in near])
    near += rng.normal(scale=1e-3 * span.max(), size=near.shape)
    on_faces = sites[interpolator.triangulation.simplices[:, :3]].mean(axis=1)  # the nudge
    return np.concatenate([inside, far, near, sites, on_faces, inside[:50]])  # repeats too


def _check_prefetch(sites: np.ndarray, rng: np.random.Generator, outside: int = 300) -> list[int]:
    """Prefetch (in two calls) and compare every query with a fresh per-query interpolator;
    returns the cavity sizes prefetch left to the per-query function (one tetrahedron)."""
    reference = NaturalNeighbourInterpolator(sites)
    batch = NaturalNeighbourInterpolator(sites)
    queries = _queries(reference, rng, outside)
    single = []
    per_query = batch._stolen_volume_weights
    batch._stolen_volume_weights = lambda x, cavity: single.append(cavity.size) or per_query(x, cavity)
    batch.prefetch(queries[: len(queries) // 2])
    batch.prefetch(queries)  # a second call adds only the points not known yet
    del batch._stolen_volume_weights
    assert set(single) <= {1}
    # Most points come from the batch (the rest, e.g. sites and nudged ones, per query).
    assert len(batch._prefetched) >= 0.8 * len(np.unique(queries, axis=0))
    for x in queries:
        expected, expected_inside = reference.weights_and_inside(x)
        got, got_inside = batch.weights_and_inside(x)
        assert got_inside == expected_inside
        assert batch.last_hull_distance == reference.last_hull_distance
        np.testing.assert_array_equal(got, expected)
        got[:] = -1.0  # the caller's copy: the stored result stays as computed
        np.testing.assert_array_equal(batch.weights_and_inside(x)[0], expected)
    return single


@pytest.mark.parametrize('kind', ['random', 'box'])
@pytest.mark.parametrize('seed', range(4))
def test_prefetch_equals_per_query(kind, seed):
    rng = np.random.default_rng(seed)
    _check_prefetch(_sites(kind, rng), rng)


def test_prefetch_one_tetrahedron_cavities():
    """Projections from far outside, some beside a hull facet whose cavity is one tetrahedron
    (operands laid out otherwise: left to the per-query function)."""
    rng = np.random.default_rng(2)
    assert _check_prefetch(_sites('random', rng), rng, outside=3000)


def test_prefetch_radial_fallback_left_to_per_query():
    sites = _sites('random', np.random.default_rng(9))
    radial = NaturalNeighbourInterpolator(sites, fallback='radial')
    radial.prefetch(sites.mean(axis=0)[None])
    assert not radial._prefetched


def _fields(msg) -> tuple:
    """Every field of a rosbags SrlCommand, exactly."""
    return (int(msg.header.stamp.sec), int(msg.header.stamp.nanosec), msg.header.frame_id, msg.source,
            tuple(msg.dof_names), tuple(int(m) for m in msg.dof_modes), tuple(float(v) for v in msg.values),
            bool(msg.valid), float(msg.confidence), bool(msg.has_target), msg.target_id,
            (float(msg.target.x), float(msg.target.y), float(msg.target.z)))


def _commands(core: IknsCore, messages, as_stream: bool) -> list[tuple]:
    result = run_cores(iter(messages) if as_stream else messages, [core], STORE, copy_inputs=False)
    return [_fields(m) for topic, _, _, m in result.messages if topic == '/srl/command']


@pytest.fixture(scope='module')
def session():
    bag = BAGS / 'ikns_session'
    with SessionBag(bag, topics=['/human/joint_states', '/srl/calibration/phase']) as reader:
        return bag, list(reader.messages())


@pytest.mark.parametrize('with_file', [False, True])
def test_offline_core_with_prefetch_equals_per_message(session, with_file, tmp_path):
    bag, messages = session
    options = {}
    if with_file:
        path = tmp_path / 'ikns.npz'
        assert calibrate_main([str(bag), str(path)]) == 0
        options['calibration_file'] = str(path)
    prefetched = IknsCore(STORE, **options)
    expected = _commands(IknsCore(STORE, **options), messages, as_stream=True)
    got = _commands(prefetched, messages, as_stream=False)
    assert prefetched.runner.decoder.interpolator._prefetched  # the batch path was taken
    assert sum(c[7] for c in expected) > 900  # valid commands decoded, not holds only
    assert got == expected


def test_each_decoder_gets_each_batch_once(session, tmp_path):
    """A point the batch leaves to the per-query path does not ask for the same batch again;
    a new decoder (a new calibration) gets the coming hand positions anew."""
    bag, messages = session
    path = tmp_path / 'ikns.npz'
    assert calibrate_main([str(bag), str(path)]) == 0
    core = IknsCore(STORE, calibration_file=str(path))
    core.prepare(messages)
    first = core.upcoming_hands(8)
    assert first.shape == (8, 3)
    assert core.upcoming_hands(8).shape == (0, 3)
    core.runner.calibration = core.runner.calibration  # a new decoder of the same calibration
    np.testing.assert_array_equal(core.upcoming_hands(8), first)
