"""HD-EMG on any grid (no rclpy): channel maps and their neighbours against hand-built tables,
bad-channel detection of a dead electrode, a gain fault, a noisy channel and line hum (with
scipy.signal.welch and a hand computation as the references for the spectra), and
calibrations of fewer DoFs or one direction."""

import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.signal import welch

from emg_node.core.calibration_io import load_emg_calibration, save_emg_calibration
from emg_node.core.channel_quality import (
    ChannelSpectra,
    assess_channels,
    channel_problems,
    line_noise_fraction,
)
from emg_node.core.decoder import SynergyDecoder
from emg_node.core.electrode_grids import PRESETS, grid_by_name, layout_from_names, load_grid_file
from emg_node.core.layout import ElectrodeGrid, GridLayout, LayoutError
from emg_node.core.preprocessing import EmgPreprocessor
from emg_node.core.session import frame_stamps_ns
from emg_node.core.synergies import CalibrationError, CalibrationSettings, calibrate, label_frames
from emg_node.core.synthetic import (
    CalibrationProtocol,
    SyntheticEmg,
    protocol_activations,
    synthetic_synergies,
)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from emg_fixtures import FS, PREPROCESSING, segments_of

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'electrode_grids.yaml'

#: GR08MM1305 as printed by openhdemg for orientation 0 (1-based channels, NaN the empty
#: corner), typed in by hand: the reference the preset's neighbours are checked against.
GR08MM1305_1_BASED = """
64 39 38 13 12
63 40 37 14 11
62 41 36 15 10
61 42 35 16  9
60 43 34 17  8
59 44 33 18  7
58 45 32 19  6
57 46 31 20  5
56 47 30 21  4
55 48 29 22  3
54 49 28 23  2
53 50 27 24  1
52 51 26 25  -
"""


# -- channel maps --------------------------------------------------------------------------

def test_the_13x5_preset_is_the_hand_typed_table_and_has_64_electrodes():
    typed = [[-1 if v == '-' else int(v) - 1 for v in line.split()] for line in GR08MM1305_1_BASED.split('\n')
             if line.strip()]
    grid = PRESETS['GR08MM1305']
    assert [list(row) for row in grid.channels] == typed
    assert grid.shape == (13, 5) and grid.electrode_count == 64 and grid.pitch_mm == 8.0
    layout = GridLayout(['GR08MM1305'])
    assert layout.channels == 64   # a rows x cols model would give 65


@pytest.mark.parametrize(('channel_1_based', 'neighbours_1_based'), [
    (1, [2, 23, 24, 25]),                       # row 11, col 4: the empty corner below it
    (25, [1, 24, 26, 27]),                      # row 12, col 3: beside the empty corner
    (64, [39, 40, 63]),                         # row 0, col 0: a corner
    (33, [17, 18, 19, 32, 34, 43, 44, 45]),     # row 5, col 2: inside
    (13, [11, 12, 14, 37, 38]),                 # row 0, col 3: an edge
])
def test_13x5_neighbours_match_a_hand_reading_of_the_table(channel_1_based, neighbours_1_based):
    layout = GridLayout(['GR08MM1305'])
    assert layout.neighbours_of(channel_1_based - 1) == [n - 1 for n in neighbours_1_based]


def test_an_8x8_description_of_a_13x5_grid_has_other_neighbours():
    """The old rows x cols model accepted a GR08MM1305 recording as 8x8, with wrong neighbours."""
    wrong, right = GridLayout(['8x8']), GridLayout(['GR08MM1305'])
    assert wrong.channels == right.channels == 64
    differ = sum(wrong.neighbours_of(c) != right.neighbours_of(c) for c in range(64))
    assert differ > 60


def test_8x8_preset_order_and_grids_in_channel_order():
    grid = PRESETS['GR10MM0808']
    # openhdemg, orientation 0: row 0 reads 57 49 41 33 25 17 9 1 (1-based).
    assert [v + 1 for v in grid.channels[0]] == [57, 49, 41, 33, 25, 17, 9, 1]
    layout = GridLayout(['GR08MM1305', 'GR10MM0808', '2x3'])
    assert layout.channels == 64 + 64 + 6
    assert layout.grid_of_channel[[0, 63, 64, 127, 128, 133]].tolist() == [0, 0, 1, 1, 2, 2]
    # Neighbours stay on their grid: channel 64 (grid 1's channel 0 at row 0, col 7).
    assert layout.neighbours_of(64) == [65, 64 + 8, 64 + 9]
    assert layout.neighbours_of(128) == [129, 131, 132]
    assert layout.channel_label(64) == 'channel 64 (grid 1 GR10MM0808, row 0, col 7)'
    assert GridLayout(**layout.as_dict()) == layout and GridLayout(**layout.as_dict()) != GridLayout()
    assert layout.describe() == '3 grid(s) (1 x GR08MM1305, 1 x GR10MM0808, 1 x 2x3) = 134 channels'


def test_the_shipped_grid_file_is_the_presets_and_replaces_them_by_name(tmp_path):
    assert load_grid_file(CONFIG) == PRESETS
    assert {name: g.pitch_mm for name, g in load_grid_file(CONFIG).items()} == {
        name: g.pitch_mm for name, g in PRESETS.items()}
    edited = yaml.safe_load(CONFIG.read_text())
    table = edited['electrode_grids']['GR08MM1305']['channels']
    table[0][0], table[0][1] = table[0][1], table[0][0]   # channels 63 and 38 swapped
    path = tmp_path / 'mine.yaml'
    path.write_text(yaml.safe_dump(edited))
    mine = layout_from_names(['GR08MM1305'], path)
    assert mine != GridLayout(['GR08MM1305']) and 38 in mine.neighbours_of(62)


@pytest.mark.parametrize(('table', 'words'), [
    ([[0, 1], [1, 2]], 'exactly once'), ([[0, 2]], 'exactly once'), ([[0, 1], [2]], 'rows'),
    ([[0.5]], 'whole numbers'), ([[-1, -1]], 'exactly once')])
def test_bad_grid_tables_are_refused(table, words):
    with pytest.raises(LayoutError, match=words):
        ElectrodeGrid(table, 'mine')


def test_unknown_grid_names_say_what_is_known():
    with pytest.raises(LayoutError, match=r"unknown electrode grid 'GR08MM1306'.*GR08MM1305.*ROWSxCOLS"):
        grid_by_name('GR08MM1306')
    assert grid_by_name('13x5').electrode_count == 65


# -- spectra and line noise ---------------------------------------------------------------

@pytest.mark.parametrize('chunk', [64, 100, 2048, 5000])
def test_streamed_spectra_equal_one_welch_call_over_the_whole_stream(chunk):
    rng = np.random.default_rng(3)
    data = rng.standard_normal((30_000, 3)) * [1.0, 2.0, 0.5] + 0.3
    spectra = ChannelSpectra(3, FS)
    for start in range(0, data.shape[0], chunk):
        spectra.add(data[start:start + chunk])
    frequencies, psd = spectra.psd()
    nperseg = 2048
    usable = (data.shape[0] - nperseg) // 1024 * 1024 + nperseg   # whole segments only
    reference_f, reference = welch(data[:usable], fs=FS, nperseg=nperseg, axis=0)
    np.testing.assert_allclose(frequencies, reference_f)
    np.testing.assert_allclose(psd, reference, rtol=1e-10)
    assert spectra.segments == (usable - nperseg) // 1024 + 1


def test_line_noise_share_of_a_sine_in_white_noise_by_hand():
    rng = np.random.default_rng(0)
    t = np.arange(round(60 * FS)) / FS
    sigma, amplitude = 1e-4, 1e-4
    x = np.column_stack([sigma * rng.standard_normal(t.size) + amplitude * np.sin(2 * np.pi * 50.0 * t),
                         sigma * rng.standard_normal(t.size),
                         sigma * rng.standard_normal(t.size) + amplitude * np.sin(2 * np.pi * 60.0 * t)])
    frequencies, psd = welch(x, fs=FS, nperseg=2048, axis=0)
    share, mains = line_noise_fraction(frequencies, psd, (20.0, 500.0))
    # White noise: density 2 sigma^2 / fs, so sigma^2 * 481 / 1024 in the 481 bins 20..500 Hz;
    # the sine adds A^2 / 2. Line bins: +-2 Hz (5 bins) at 50, 100, ..., 450 Hz and 498-500 Hz
    # (48 bins), or at 60, 120, ..., 480 Hz (40 bins).
    noise_band = sigma ** 2 * 481 / 1024
    noise_lines = {50.0: noise_band * 48 / 481, 60.0: noise_band * 40 / 481}
    sine = amplitude ** 2 / 2
    expected_50 = (sine + noise_lines[50.0]) / (sine + noise_band)
    expected_60 = (sine + noise_lines[60.0]) / (sine + noise_band)
    assert share[0] == pytest.approx(expected_50, abs=0.02) and mains[0] == 50.0
    assert share[2] == pytest.approx(expected_60, abs=0.02) and mains[2] == 60.0
    assert share[1] == pytest.approx(48 / 481, abs=0.01)


# -- bad channels of a session ------------------------------------------------------------

DEAD, GAIN, NOISE, HUM = 10, 30, 40, 52
PROTOCOL = CalibrationProtocol(repetitions=2, hold_s=1.5, ramp_s=0.3, pause_s=1.0, rest_s=3.0)


def faulty_session(layout, seed=1, protocol=PROTOCOL, **faults):
    """A session on ``layout`` with an EMG-like spectrum; frames, labels, spectra and raw."""
    synergies = synthetic_synergies(layout, protocol.dof_count, seed=seed)
    activations, markers = protocol_activations(protocol, FS)
    raw = SyntheticEmg(layout, synergies, seed=seed, emg_spectrum=True, **faults).generate(activations)
    frames, ends = EmgPreprocessor(layout, PREPROCESSING).process_all(raw)
    phases, indices = label_frames(frame_stamps_ns(0, 0, ends, FS), segments_of(markers).segments)
    spectra = ChannelSpectra(layout.channels, FS)
    for start in range(0, raw.shape[0], 128):
        spectra.add(raw[start:start + 128])
    return synergies, raw, frames, phases, indices, spectra.psd()


@pytest.fixture(scope='module')
def grid_13x5_faults():
    layout = GridLayout(['GR08MM1305'])
    _, clean, *_ = faulty_session(layout)
    typical = float(np.median(np.sqrt(np.mean(clean ** 2, axis=0))))   # a channel's RMS over the session
    faults = {'channel_gains': {DEAD: 0.03, GAIN: 5.0}, 'white_noise_volts': {NOISE: 3 * typical},
              'line_hum': {HUM: (2e-3, 50.0)}}
    return layout, faulty_session(layout, **faults)


def test_dead_gain_noise_and_hum_are_flagged_with_their_cause(grid_13x5_faults):
    layout, (_, _, frames, _, _, spectra) = grid_13x5_faults
    assessment = assess_channels(np.median(frames, axis=0), layout, spectra=spectra)
    causes = {f.channel: f.cause for f in assessment.faults}
    assert causes == {DEAD: 'dead', GAIN: 'gain', NOISE: 'noise', HUM: 'line_noise'}
    ratios = {f.channel: f.ratio for f in assessment.faults}
    assert ratios[DEAD] == pytest.approx(0.03, rel=0.5) and ratios[GAIN] == pytest.approx(5.0, rel=0.25)
    assert not assessment.grid_warnings
    # Without spectra the amplitude test still flags the three that change the amplitude.
    frames_only = {f.channel: f.cause for f in assess_channels(np.median(frames, axis=0), layout).faults}
    assert frames_only == {DEAD: 'dead', GAIN: 'amplitude', NOISE: 'amplitude', HUM: 'amplitude'}


def test_a_clean_session_flags_nothing_on_either_layout():
    for layout in (GridLayout(['GR08MM1305']), GridLayout()):
        for seed in (0, 1):
            _, _, frames, _, _, spectra = faulty_session(layout, seed=seed)
            assert not assess_channels(np.median(frames, axis=0), layout, spectra=spectra).faults


def test_hum_on_a_whole_grid_is_a_grid_warning_not_64_bad_channels():
    layout = GridLayout(['GR08MM1305'])
    hum = dict.fromkeys(range(64), (2e-4, 60.0))
    _, _, frames, _, _, spectra = faulty_session(layout, line_hum=hum)
    assessment = assess_channels(np.median(frames, axis=0), layout, spectra=spectra)
    assert not assessment.faults
    (warning,) = assessment.grid_warnings
    assert 'grid 0 (GR08MM1305)' in warning and '60 Hz line noise' in warning and 'reference' in warning


def test_calibration_excludes_them_and_reports_where_and_why(grid_13x5_faults, tmp_path):
    layout, (synergies, _, frames, phases, indices, spectra) = grid_13x5_faults
    calibration = calibrate(frames, phases, indices, layout, PREPROCESSING, CalibrationSettings(nmf_layers=5),
                            spectra=spectra)
    assert calibration.excluded_channels == sorted([DEAD, GAIN, NOISE, HUM])
    problems = dict(channel_problems(calibration.quality, layout))
    assert set(problems) == {f'bad_channel_{cause}' for cause in ('dead', 'gain', 'noise', 'line_noise')}
    assert 'channel 30 (grid 0 GR08MM1305, row 7, col 2)' in problems['bad_channel_gain']
    assert 'a gain fault' in problems['bad_channel_gain']
    assert '50 Hz line noise' in problems['bad_channel_line_noise']
    assert 'noise, not muscle signal' in problems['bad_channel_noise']
    assert 'dead electrode' in problems['bad_channel_dead']
    # The synergies are still found on the other 60 electrodes.
    included = ~calibration.excluded
    true = synergies[included] / np.linalg.norm(synergies[included], axis=0)
    cosine = np.sum(true * calibration.synergy_matrix[included], axis=0)
    assert (cosine > 0.95).all(), cosine
    path = save_emg_calibration(tmp_path / 'grid.npz', calibration)
    loaded = load_emg_calibration(path, layout, PREPROCESSING)
    assert loaded.quality['bad_channels'] == calibration.quality['bad_channels']
    assert loaded.layout == layout and loaded.layout.grids[0].name == 'GR08MM1305'


# -- fewer DoFs, one direction ---------------------------------------------------------------

ONE_MUSCLE = CalibrationProtocol(repetitions=3, hold_s=1.5, ramp_s=0.3, pause_s=1.0, rest_s=3.0,
                                 directions=('positive', 'none'))


def hold(column, seconds=1.0, level=1.0, columns=4):
    activations = np.zeros((round(seconds * FS), columns))
    activations[:, column] = level
    return activations


def test_a_single_muscle_calibrates_one_direction_of_one_dof():
    layout = GridLayout(['GR08MM1305'])
    synergies = synthetic_synergies(layout, 2, seed=4)
    activations, markers = protocol_activations(ONE_MUSCLE, FS)
    assert {(m.phase, m.index) for m in markers} == {('dof_positive', 0), ('rest', 0)}
    generator = SyntheticEmg(layout, synergies, seed=4)
    raw = generator.generate(activations)
    frames, ends = EmgPreprocessor(layout, PREPROCESSING).process_all(raw)
    phases, indices = label_frames(frame_stamps_ns(0, 0, ends, FS), segments_of(markers).segments)
    with pytest.raises(CalibrationError, match=r"lacks the phases \['dof_negative index 0'.*dof_directions"):
        calibrate(frames, phases, indices, layout, PREPROCESSING, CalibrationSettings(nmf_layers=5))
    settings = CalibrationSettings(nmf_layers=5, dof_directions=('positive', 'none'))
    calibration = calibrate(frames, phases, indices, layout, PREPROCESSING, settings)
    W = calibration.synergy_matrix
    assert np.linalg.norm(W, axis=0)[[1, 2, 3]].tolist() == [0.0, 0.0, 0.0]
    true = synergies[:, 0] / np.linalg.norm(synergies[:, 0])
    assert true @ W[:, 0] > 0.95
    assert calibration.tau[0, 1] == 0.0 and not calibration.tau[1].any() and calibration.c_max[1] == 0.0
    assert calibration.calibrated_dofs.tolist() == [True, False]

    decoder = SynergyDecoder(calibration)
    for column, expect in ((0, 'positive'), (1, 'zero'), (2, 'zero'), (None, 'zero')):
        activity = np.zeros((round(1.0 * FS), 4)) if column is None else hold(column)
        frames, _ = EmgPreprocessor(layout, PREPROCESSING).process_all(generator.generate(activity))
        decoder.reset()
        velocity, _ = decoder.decode(frames[-20:])
        assert (velocity[:, 1] == 0.0).all()            # dof2 was not calibrated: it commands 0
        assert (velocity[:, 0] >= 0.0).all()            # one direction: never negative
        if expect == 'positive':
            assert (velocity[:, 0] > 0.5).all(), velocity[:, 0]
        else:
            assert (velocity[:, 0] < 0.2).all(), velocity[:, 0]
    assert not decoder.saturated(np.full((1, 2), 10.0))[0, 1]


def test_fewer_dofs_calibrate_one_dof_both_ways(tmp_path):
    layout = GridLayout()
    protocol = CalibrationProtocol(repetitions=3, hold_s=1.5, ramp_s=0.3, pause_s=1.0, rest_s=3.0,
                                   directions=('both', 'none'))
    synergies = synthetic_synergies(layout, 2, seed=5)
    activations, markers = protocol_activations(protocol, FS)
    generator = SyntheticEmg(layout, synergies, seed=5)
    frames, ends = EmgPreprocessor(layout, PREPROCESSING).process_all(generator.generate(activations))
    phases, indices = label_frames(frame_stamps_ns(0, 0, ends, FS), segments_of(markers).segments)
    settings = CalibrationSettings(nmf_layers=5, dof_directions=('both', 'none'))
    calibration = calibrate(frames, phases, indices, layout, PREPROCESSING, settings)
    path = save_emg_calibration(tmp_path / 'one.npz', calibration)
    loaded = load_emg_calibration(path, layout, PREPROCESSING)
    assert loaded.settings.dof_directions == ('both', 'none')
    assert loaded.quality['dof_directions'] == ['both', 'none']
    decoder = SynergyDecoder(loaded)
    for column, sign in ((0, 1.0), (1, -1.0)):
        frames, _ = EmgPreprocessor(layout, PREPROCESSING).process_all(generator.generate(hold(column)))
        decoder.reset()
        velocity, _ = decoder.decode(frames[-20:])
        assert (sign * velocity[:, 0] > 0.5).all() and (velocity[:, 1] == 0.0).all()


def test_directions_are_checked():
    with pytest.raises(ValueError, match='dof_directions'):
        CalibrationSettings(dof_directions=('both',))
    with pytest.raises(ValueError, match="all 'none'"):
        CalibrationSettings(dof_directions=('none', 'none'))
    assert CalibrationSettings(dof_directions=['negative', 'both']).phases() == [
        'rest', 'dof_negative index 0', 'dof_positive index 1', 'dof_negative index 1']
