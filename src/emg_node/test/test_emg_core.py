"""emg_node core (no rclpy): preprocessing, calibration, decoding, calibration file, scoring."""

import itertools
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.decomposition import NMF

from emg_node.core.calibration_io import load_emg_calibration, save_emg_calibration
from emg_node.core.channel_quality import assess_channels
from emg_node.core.decoder import SynergyDecoder, proportional_velocity
from emg_node.core.preprocessing import (
    EmgPreprocessor,
    GridLayout,
    PreprocessingSettings,
    RmsEnvelope,
)
from emg_node.core.synergies import (
    CalibrationError,
    CalibrationSettings,
    calibrate,
    multilayer_nmf,
    nndsvda_init,
)
from emg_node.core.synthetic import SyntheticEmg, synthetic_synergies
from srl_common.calibration_files import CalibrationFileError, save_calibration

sys.path.insert(0, str(Path(__file__).resolve().parent))
from emg_fixtures import FS, LAYOUT, PREPROCESSING, envelope_frames, make_session

FLAT, NOISY = 5, 70


@pytest.fixture(scope='module')
def session():
    return make_session(flat_channels=(FLAT,), noisy_channels=(NOISY,))


@pytest.fixture(scope='module')
def calibration(session):
    return calibrate(session.frames, session.phases, session.indices, LAYOUT, PREPROCESSING)


def test_synthetic_emg_is_deterministic_and_follows_the_synergies():
    synergies = synthetic_synergies(LAYOUT, 2, seed=0)
    np.testing.assert_array_equal(synergies, synthetic_synergies(LAYOUT, 2, seed=0))
    assert (synergies >= 0).all() and np.allclose(np.linalg.norm(synergies, axis=0), 1.0)
    activations = np.zeros((4096, 4))
    activations[:, 2] = 1.0
    first = SyntheticEmg(LAYOUT, synergies, seed=3).generate(activations)
    np.testing.assert_array_equal(first, SyntheticEmg(LAYOUT, synergies, seed=3).generate(activations))
    assert not np.array_equal(first, SyntheticEmg(LAYOUT, synergies, seed=4).generate(activations))
    # The envelope of synergy 2 alone is proportional to its column (plus the rest level).
    envelope = np.median(EmgPreprocessor(LAYOUT, PREPROCESSING).process_all(first)[0], axis=0)
    gains = SyntheticEmg(LAYOUT, synergies, seed=3).gains
    drive = envelope / gains   # undo the per-channel gains
    assert np.corrcoef(drive, synergies[:, 2])[0, 1] > 0.95


# -- preprocessing ----------------------------------------------------------------------

def _steady_gain(frequency_hz):
    t = np.arange(int(2 * FS)) / FS
    sine = np.sin(2 * np.pi * frequency_hz * t)
    filtered = EmgPreprocessor(LAYOUT, PREPROCESSING).band_pass.process(np.tile(sine[:, None], (1, 192)))
    settled = slice(int(FS), None)
    return np.sqrt(np.mean(filtered[settled, 0] ** 2) / np.mean(sine[settled] ** 2))


@pytest.mark.parametrize('frequency_hz', [40.0, 100.0, 250.0, 400.0])
def test_band_pass_passes_the_emg_band(frequency_hz):
    assert _steady_gain(frequency_hz) > 0.9


@pytest.mark.parametrize('frequency_hz', [20.0, 500.0])
def test_band_edges_are_at_minus_3_db(frequency_hz):
    assert _steady_gain(frequency_hz) == pytest.approx(1 / np.sqrt(2), abs=0.02)


@pytest.mark.parametrize('frequency_hz', [5.0, 800.0])
def test_band_pass_attenuates_motion_artefacts_and_high_frequencies(frequency_hz):
    assert _steady_gain(frequency_hz) < 0.02


@settings(max_examples=20, deadline=None)
@given(st.lists(st.integers(1, 700), min_size=1, max_size=12))
def test_chunked_preprocessing_equals_one_shot(chunk_sizes):
    rng = np.random.default_rng(3)
    raw = rng.normal(size=(sum(chunk_sizes) + 300, LAYOUT.channels))
    whole_frames, whole_ends = EmgPreprocessor(LAYOUT, PREPROCESSING).process_all(raw)
    streaming = EmgPreprocessor(LAYOUT, PREPROCESSING)
    bounds = np.cumsum([0, *chunk_sizes, 300])
    parts = [streaming.process(raw[a:b]) for a, b in itertools.pairwise(bounds)]
    frames = np.vstack([f for f, _ in parts])
    ends = np.concatenate([e for _, e in parts])
    np.testing.assert_array_equal(ends, whole_ends)
    np.testing.assert_allclose(frames, whole_frames, rtol=1e-10, atol=0)


def test_rms_window_arithmetic():
    envelope = RmsEnvelope(channels=2, window=4, hop=2)
    samples = np.array([[1.0, 2.0], [2.0, 0.0], [3.0, 2.0], [4.0, 0.0], [5.0, 2.0], [6.0, 0.0], [7.0, 0.0]])
    frames, ends = envelope.process(samples)
    # Frames end at samples 4 and 6 (exclusive): windows [1, 2, 3, 4] and [3, 4, 5, 6].
    np.testing.assert_array_equal(ends, [4, 6])
    np.testing.assert_allclose(frames[:, 0], [np.sqrt(30 / 4), np.sqrt(86 / 4)])
    np.testing.assert_allclose(frames[:, 1], [np.sqrt(8 / 4), np.sqrt(8 / 4)])
    # The seed's 125 ms at 2048 Hz is 256 samples; a constant amplitude a has RMS a.
    default = RmsEnvelope(3, PREPROCESSING.rms_window, PREPROCESSING.rms_hop)
    frames, ends = default.process(np.full((1000, 3), -0.5))
    assert PREPROCESSING.rms_window == 256 and ends[0] == 256 and np.all(np.diff(ends) == 32)
    np.testing.assert_allclose(frames, 0.5)


def test_rms_window_must_be_a_multiple_of_the_hop():
    with pytest.raises(ValueError, match='multiple'):
        PreprocessingSettings(rms_window=250, rms_hop=32)


def test_bad_channels_flat_and_exploding_are_detected(session):
    amplitude = np.median(session.frames, axis=0)
    assessment = assess_channels(amplitude, LAYOUT)
    assert np.flatnonzero(assessment.bad).tolist() == [FLAT, NOISY]
    assert [f.cause for f in assessment.faults] == ['dead', 'amplitude']


def test_bad_channel_detection_uses_grid_neighbours_only():
    layout = GridLayout(['3x3', '3x3'])
    amplitude = np.r_[np.full(9, 1.0), np.full(9, 100.0)]   # grids at different levels are fine
    assert not assess_channels(amplitude, layout).bad.any()
    amplitude[13] = 5000.0
    amplitude[0] = 0.0
    assert np.flatnonzero(assess_channels(amplitude, layout).bad).tolist() == [0, 13]


# -- calibration ------------------------------------------------------------------------

def test_recovered_synergies_match_the_true_ones_up_to_scale(session, calibration):
    included = ~calibration.excluded
    true = session.synergies[included] / np.linalg.norm(session.synergies[included], axis=0)
    found = calibration.synergy_matrix[included]
    cosine = np.sum(true * found, axis=0) / np.linalg.norm(found, axis=0)
    assert (cosine > 0.95).all(), cosine


def test_calibration_excludes_bad_and_listed_channels(session):
    settings = CalibrationSettings(nmf_layers=5, exclude_channels=(100, 101))
    result = calibrate(session.frames, session.phases, session.indices, LAYOUT, PREPROCESSING, settings)
    assert result.excluded_channels == [FLAT, NOISY, 100, 101]
    assert np.flatnonzero(result.auto_excluded).tolist() == [FLAT, NOISY]
    assert not result.synergy_matrix[result.excluded].any()


def test_tau_and_thresholds_follow_the_seed(session, calibration):
    decoder = SynergyDecoder(calibration)
    control = decoder.control(session.frames)
    for dof in range(2):
        positive = (session.phases == 'dof_positive') & (session.indices == dof)
        negative = (session.phases == 'dof_negative') & (session.indices == dof)
        # tau makes c = 1 at the extremes (95th percentile of each hold).
        assert np.percentile(control[positive, dof], 95) == pytest.approx(1.0, abs=0.05)
        assert np.percentile(-control[negative, dof], 95) == pytest.approx(1.0, abs=0.05)
    np.testing.assert_allclose(calibration.c_min, 0.1 * calibration.calibration_max)
    np.testing.assert_allclose(calibration.c_max, 0.9 * calibration.calibration_max)


def test_decoding_separates_the_dofs(session, calibration):
    _, c_mean = SynergyDecoder(calibration).decode(session.frames)
    for dof, other in ((0, 1), (1, 0)):
        holds = np.isin(session.phases, ['dof_positive', 'dof_negative']) & (session.indices == dof)
        crosstalk = np.abs(c_mean[holds, other]).mean() / np.abs(c_mean[holds, dof]).mean()
        assert crosstalk < 0.10, (dof, crosstalk)
    velocity, _ = SynergyDecoder(calibration).decode(session.frames)
    positive = (session.phases == 'dof_positive') & (session.indices == 0)
    negative = (session.phases == 'dof_negative') & (session.indices == 0)
    assert velocity[positive, 0].max() == 1.0 and velocity[negative, 0].min() == -1.0
    assert not velocity[session.phases == 'rest'].any()
    assert np.abs(velocity).max() <= 1.0


def test_co_contraction_gives_near_zero_net_velocity(session, calibration):
    hold = np.zeros((int(3 * FS), 4))
    hold[:, 0] = hold[:, 1] = 1.0          # both synergies of DoF 0 at their hold level
    single = hold.copy()
    single[:, 1] = 0.0
    generator = SyntheticEmg(LAYOUT, session.synergies, seed=9, flat_channels=(FLAT,),
                             noisy_channels=(NOISY,))
    settled = slice(20, None)
    both, _ = SynergyDecoder(calibration).decode(
        EmgPreprocessor(LAYOUT, PREPROCESSING).process_all(generator.generate(hold))[0])
    alone, _ = SynergyDecoder(calibration).decode(
        EmgPreprocessor(LAYOUT, PREPROCESSING).process_all(generator.generate(single))[0])
    assert np.abs(both[settled, 0]).mean() < 0.1
    assert alone[settled, 0].mean() > 0.8


def test_decoder_state_carries_across_calls(session, calibration):
    whole, whole_mean = SynergyDecoder(calibration).decode(session.frames)
    decoder = SynergyDecoder(calibration)
    parts = [decoder.decode(session.frames[a:a + 7]) for a in range(0, session.frames.shape[0], 7)]
    np.testing.assert_allclose(np.vstack([v for v, _ in parts]), whole)
    np.testing.assert_allclose(np.vstack([m for _, m in parts]), whole_mean, atol=1e-12)


def test_multilayer_nmf_is_deterministic_and_non_negative():
    rng = np.random.default_rng(0)
    data = rng.uniform(size=(20, 2)) @ rng.uniform(size=(2, 50))
    first = multilayer_nmf(data, 2, 5, seed=100)
    again = multilayer_nmf(data, 2, 5, seed=100)
    np.testing.assert_array_equal(first[0], again[0])
    assert (first[0] >= 0).all() and (first[1] >= 0).all()
    np.testing.assert_allclose(first[0] @ first[1], data, rtol=0.05, atol=0.01)


def test_nested_layer_init_is_scikit_learns_nndsvda():
    rng = np.random.default_rng(1)
    activations = rng.uniform(size=(2, 400))
    reference = NMF(2, init='nndsvda', max_iter=2000, random_state=0)
    expected = reference.fit_transform(activations)
    start = nndsvda_init(activations, 2)
    custom = NMF(2, init='custom', max_iter=2000, random_state=0)
    np.testing.assert_allclose(custom.fit_transform(activations, W=start[0], H=start[1]), expected, atol=1e-9)
    np.testing.assert_allclose(custom.components_, reference.components_, atol=1e-9)


@pytest.mark.parametrize('seed', [0, 2, 3])
def test_synergies_are_recovered_with_the_seeds_100_layers(seed):
    synergies = synthetic_synergies(LAYOUT, 2, seed=seed)
    frames, phases, indices = envelope_frames(synergies, seed=seed)
    found = calibrate(frames, phases, indices, LAYOUT, PREPROCESSING).synergy_matrix
    assert (np.sum(found * synergies, axis=0) / np.linalg.norm(found, axis=0) > 0.95).all()


# -- refusals ---------------------------------------------------------------------------

SYNERGIES = synthetic_synergies(LAYOUT, 2, seed=4)


@pytest.mark.parametrize(('phase', 'index', 'named'), [
    ('rest', 0, "'rest'"), ('dof_negative', 1, 'dof_negative index 1'),
    ('dof_positive', 0, 'dof_positive index 0')])
def test_missing_phase_is_refused(phase, index, named):
    frames, phases, indices = envelope_frames(SYNERGIES)
    phases[(phases == phase) & (indices == index)] = ''
    with pytest.raises(CalibrationError, match=named):
        calibrate(frames, phases, indices, LAYOUT, PREPROCESSING, CalibrationSettings(nmf_layers=2))


def test_too_little_activity_above_rest_is_refused():
    frames, phases, indices = envelope_frames(SYNERGIES)
    weak = (phases == 'dof_negative') & (indices == 1)
    frames[weak] = frames[phases == 'rest'].mean(axis=0)
    with pytest.raises(CalibrationError, match='DoF 1 negative: only 0% of the hold is above the rest'):
        calibrate(frames, phases, indices, LAYOUT, PREPROCESSING, CalibrationSettings(nmf_layers=2))


def test_rank_deficient_synergy_matrix_is_refused():
    shared = SYNERGIES[:, [0, 1, 0, 1]]    # DoF 2 uses the muscles of DoF 1
    frames, phases, indices = envelope_frames(shared)
    with pytest.raises(CalibrationError, match='rank-deficient'):
        calibrate(frames, phases, indices, LAYOUT, PREPROCESSING, CalibrationSettings(nmf_layers=2))


def test_directions_that_share_one_synergy_are_refused():
    frames, phases, indices = envelope_frames(SYNERGIES[:, [0, 0, 2, 3]])
    with pytest.raises(CalibrationError, match='cannot be told apart'):
        calibrate(frames, phases, indices, LAYOUT, PREPROCESSING, CalibrationSettings(nmf_layers=2))


def test_bad_frames_and_channels_are_refused():
    frames, phases, indices = envelope_frames(SYNERGIES)
    with pytest.raises(CalibrationError, match='do not fit'):
        calibrate(frames[:, :64], phases, indices, LAYOUT, PREPROCESSING)
    broken = frames.copy()
    broken[3, 3] = np.nan
    with pytest.raises(CalibrationError, match='NaN'):
        calibrate(broken, phases, indices, LAYOUT, PREPROCESSING)
    with pytest.raises(CalibrationError, match='exclude_channels'):
        calibrate(frames, phases, indices, LAYOUT, PREPROCESSING,
                  CalibrationSettings(exclude_channels=(192,)))
    with pytest.raises(CalibrationError, match='channels are usable'):
        calibrate(frames, phases, indices, LAYOUT, PREPROCESSING,
                  CalibrationSettings(exclude_channels=tuple(range(190))))


# -- velocity law (eqs. 6.7-6.8) ----------------------------------------------------------

def test_dead_zone_and_saturation_exactly_as_eq_6_8():
    c_min, c_max, v_max = np.array([0.1]), np.array([0.9]), 0.8
    c = np.array([0.0, 0.05, 0.1, 0.1000001, 0.45, 0.8999, 0.9, 1.7, -0.1, -0.45, -0.9, -3.0])[:, None]
    expected = [0.0, 0.0, 0.0, 0.1000001 / 0.9 * 0.8, 0.45 / 0.9 * 0.8, 0.8999 / 0.9 * 0.8, 0.8, 0.8,
                0.0, -0.45 / 0.9 * 0.8, -0.8, -0.8]
    np.testing.assert_allclose(proportional_velocity(c, c_min, c_max, v_max)[:, 0], expected, rtol=1e-15)


@given(st.floats(-10, 10), st.floats(0.01, 0.5), st.floats(0.51, 2.0), st.floats(0.1, 1.0))
def test_velocity_law_properties(c, c_min, c_max, v_max):
    v = float(proportional_velocity(np.array([c]), c_min, c_max, v_max)[0])
    assert abs(v) <= v_max
    if abs(c) <= c_min:
        assert v == 0.0
    elif abs(c) >= c_max:
        assert v == np.sign(c) * v_max
    else:
        assert v == pytest.approx(c / c_max * v_max)


# -- calibration file -------------------------------------------------------------------

def test_calibration_file_round_trip(tmp_path, calibration):
    path = save_emg_calibration(tmp_path / 'emg.npz', calibration)
    loaded = load_emg_calibration(path, LAYOUT, PREPROCESSING)
    for name in ('synergy_matrix', 'rest_level', 'tau', 'c_min', 'c_max', 'excluded'):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(calibration, name))
    assert loaded.settings == calibration.settings and loaded.excluded_channels == [FLAT, NOISY]
    frames = np.abs(np.random.default_rng(0).normal(size=(30, 192))) * 1e-5
    np.testing.assert_array_equal(SynergyDecoder(loaded).decode(frames)[0],
                                  SynergyDecoder(calibration).decode(frames)[0])


def test_calibration_file_of_another_layout_is_refused(tmp_path, calibration):
    path = save_emg_calibration(tmp_path / 'emg.npz', calibration)
    with pytest.raises(CalibrationFileError, match=r'made for 3 grid.*this node has 2 grid'):
        load_emg_calibration(path, GridLayout(['GR10MM0808', 'GR10MM0808']), PREPROCESSING)


def test_calibration_file_with_other_preprocessing_is_refused(tmp_path, calibration):
    path = save_emg_calibration(tmp_path / 'emg.npz', calibration)
    with pytest.raises(CalibrationFileError, match='recalibrate'):
        load_emg_calibration(path, LAYOUT, PreprocessingSettings(band_high_hz=400.0))


def test_calibration_file_of_another_schema_or_garbled_is_refused(tmp_path):
    path = save_calibration(tmp_path / 'other.npz', 'ikns', 1, {}, {'x': np.zeros(3)})
    with pytest.raises(CalibrationFileError, match="'ikns' calibration"):
        load_emg_calibration(path, LAYOUT, PREPROCESSING)
    path = save_calibration(tmp_path / 'garbled.npz', 'emg', 1, {'layout': {}}, {'x': np.zeros(3)})
    with pytest.raises(CalibrationFileError, match='re-run the calibration'):
        load_emg_calibration(path, LAYOUT, PREPROCESSING)
