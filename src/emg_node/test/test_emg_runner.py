"""EmgRunner (no rclpy node): block checks, restart rule, envelope and command outputs, stale
ticks, phase markers and the calibration handler, on duck-typed messages with hand-computed
expectations (a 2x2-electrode layout and an identity synergy matrix)."""

from types import SimpleNamespace

import numpy as np
import pytest

from emg_node.core.calibration_io import save_emg_calibration
from emg_node.core.preprocessing import GridLayout
from emg_node.core.runner import EmgRunner, fill_envelope_message
from emg_node.core.synergies import CalibrationError, EmgCalibration
from emg_node.parameters import resolve
from srl_common.calibration_files import CalibrationFileError
from srl_common.calibration_phases import EVENT_BEGIN, EVENT_END
from srl_common.conversions import MODE_VELOCITY
from srl_common.parameters import ParameterError

FS = 2048.0
BLOCK = 64
BASE_NS = 7_000_000_000
SMALL = {'electrode_grids': ['2x2']}  # 4 channels


def stamp(ns):
    return SimpleNamespace(sec=ns // 10**9, nanosec=ns % 10**9)


def block(samples, sequence, stamp_ns, rate=FS, channels=None):
    samples = np.atleast_2d(samples)
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp(stamp_ns), frame_id='grids'), sample_rate=rate,
                           channel_count=samples.shape[1] if channels is None else channels,
                           sample_count=samples.shape[0], sequence=sequence, data=samples.reshape(-1))


def sample_ns(k):
    """Time of sample k of the stream (blocks are stamped with their first sample)."""
    return BASE_NS + round(k * 1e9 / FS)


def identity_calibration(settings):
    """W = I: c1 = z0 - z1, c2 = z2 - z3 (eqs. 6.4-6.6, tau = 1, no rest level, no mean)."""
    return EmgCalibration(
        layout=settings.layout, preprocessing=settings.preprocessing, synergy_matrix=np.eye(4),
        rest_level=np.zeros(4), activity_threshold=0.0, tau=np.ones((2, 2)), c_min=np.full(2, 0.1),
        c_max=np.full(2, 0.9), calibration_max=np.ones(2), excluded=np.zeros(4, bool),
        auto_excluded=np.zeros(4, bool), mean_frames=1)


def runner(**overrides):
    return EmgRunner(resolve(overrides={**SMALL, **overrides}))


def sine(amplitudes, start, count, hz=128.0):
    """Channel c: amplitudes[c] * sin(2 pi hz t), samples start..start+count."""
    t = (start + np.arange(count)) / FS
    return np.sin(2 * np.pi * hz * t)[:, None] * np.asarray(amplitudes)[None, :]


def stream(r, amplitudes, blocks, first_block=0, now_ns=None):
    steps = []
    for k in range(first_block, first_block + blocks):
        start = k * BLOCK
        steps.append(r.block(block(sine(amplitudes, start, BLOCK), k, sample_ns(start)),
                             sample_ns(start + BLOCK) if now_ns is None else now_ns))
    return steps


def test_frames_commands_and_envelopes_of_an_uncalibrated_stream():
    r = runner()
    steps = stream(r, [0.0] * 4, 6)
    # The first frame needs a full 256-sample window (4 blocks), then 2 frames per block.
    assert [len(s.commands) for s in steps] == [0, 0, 0, 1, 1, 1]
    assert [len(s.envelopes) for s in steps] == [0, 0, 0, 1, 1, 1]
    assert [s.envelopes[0].frames.shape[0] for s in steps[3:]] == [1, 2, 2]
    # Stamped with the newest sample of the last frame (255, 319, 383) and the first one.
    assert [s.commands[0].stamp_ns for s in steps[3:]] == [sample_ns(255), sample_ns(319), sample_ns(383)]
    assert [s.envelopes[0].stamp_ns for s in steps[3:]] == [sample_ns(255), sample_ns(287), sample_ns(351)]
    assert [s.envelopes[0].sequence for s in steps[3:]] == [0, 1, 2]
    envelope = steps[4].envelopes[0]
    assert envelope.frame_rate == 64.0 and envelope.frame_id == 'grids' and (envelope.frames == 0.0).all()
    command = steps[3].commands[0]
    assert not command.valid and command.confidence == 0.0 and command.source == 'emg'
    assert command.dof_names == ('dof1', 'dof2') and command.dof_modes == (MODE_VELOCITY,) * 2
    assert (command.values == 0.0).all()
    assert not any(s.problems or s.refusal for s in steps)


def test_calibrated_velocity_follows_the_envelope_by_hand():
    r = runner()
    r.use(identity_calibration(r.settings))
    # 128 Hz: 16 samples per period, 16 periods per window: the RMS of a*sin is a / sqrt(2),
    # and the band-pass (20-500 Hz) passes it once its transient has settled.
    steps = stream(r, [0.9, 0.0, 0.0, 0.4], 40)
    v = steps[-1].commands[0].values
    assert steps[-1].commands[0].valid
    # c1 = 0.9/sqrt(2) = 0.636 -> v1 = c1 / c_max = 0.707; c2 = -0.4/sqrt(2) = -0.283 -> -0.314.
    np.testing.assert_allclose(v, [0.9 / np.sqrt(2) / 0.9, -0.4 / np.sqrt(2) / 0.9], rtol=0.01)
    assert r.frames_decoded == 1 + 2 * 36


def test_refused_blocks_give_an_invalid_command_with_the_blocks_stamp_and_their_cause():
    r = runner()
    r.use(identity_calibration(r.settings))
    good = sine([1.0] * 4, 0, BLOCK)
    nan = good.copy()
    nan[3, 1] = np.nan
    cases = {'non_finite': block(nan, 0, 111), 'channel_count': block(np.zeros((BLOCK, 3)), 0, 222),
             'sample_rate': block(good, 0, 333, rate=1000.0), 'empty': block(np.zeros((0, 4)), 0, 444),
             'shape': block(good, 0, 555, channels=5)}
    for cause, msg in cases.items():
        step = r.block(msg, 10**9)
        assert step.refusal is not None and step.refusal.cause == cause
        assert [p.cause for p in step.problems] == [cause] and 'dropped' in step.problems[0].message
        (command,) = step.commands
        assert not command.valid and command.stamp_ns == stamp_to_ns(msg) and (command.values == 0).all()
        assert not step.envelopes
    assert r.refused == dict.fromkeys(cases, 1)
    # Refused blocks are not part of the stream: it still needs its first 256 samples.
    assert [len(s.commands) for s in stream(r, [1.0] * 4, 4)] == [0, 0, 0, 1]


def stamp_to_ns(msg):
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


def test_the_restart_rule_sequence_or_time_back_restarts_a_gap_counts_drops():
    r = runner()
    r.use(identity_calibration(r.settings))
    stream(r, [0.5] * 4, 6)
    # A gap of 2 blocks: counted, no restart, frames continue (2 per block).
    (step,) = stream(r, [0.5] * 4, 1, first_block=8)
    assert [p.cause for p in step.problems] == ['dropped_blocks'] and r.dropped_blocks == 2
    assert len(step.envelopes[0].frames) == 2
    # The sequence goes back (a replay restarting): filters restart, 4 blocks to the next frame.
    restarted = stream(r, [0.5] * 4, 5, first_block=0)
    assert [p.cause for p in restarted[0].problems] == ['stream_restart']
    assert [len(s.commands) for s in restarted] == [0, 0, 0, 1, 1]
    # Time goes back with the sequence increasing (a clock jump): the same restart.
    back = r.block(block(sine([0.5] * 4, 0, BLOCK), 5, sample_ns(0)), 0)
    assert [p.cause for p in back.problems] == ['stream_restart'] and not back.commands
    # Within 1 ms of the expected stamp is no jump (stamps carry rounding).
    late = r.block(block(sine([0.5] * 4, 0, BLOCK), 6, sample_ns(BLOCK) - 999_000), 0)
    assert not late.problems
    assert r.dropped_blocks == 2


def test_stale_input_once_per_episode_and_refused_blocks_do_not_count_as_input():
    r = runner(input_timeout=0.2)
    assert r.settings.tick_period_s == 0.1
    assert not r.tick(BASE_NS).commands  # nothing received yet: not stale
    stream(r, [0.0] * 4, 1, now_ns=BASE_NS)
    assert not r.tick(BASE_NS + 200_000_000).commands  # exactly the timeout: not yet
    r.block(block(np.full((BLOCK, 4), np.nan), 1, sample_ns(BLOCK)), BASE_NS + 150_000_000)
    step = r.tick(BASE_NS + 200_000_001)
    (command,) = step.commands
    assert not command.valid and command.stamp_ns == BASE_NS + 200_000_001
    assert [p.cause for p in step.problems] == ['stale'] and '0.20 s' in step.problems[0].message
    assert not r.tick(BASE_NS + 300_000_000).commands  # reported once
    (back,) = stream(r, [0.0] * 4, 1, first_block=1, now_ns=BASE_NS + 400_000_000)
    assert back.resolved == ['stale']
    assert not r.tick(BASE_NS + 500_000_000).commands


def marker(phase, event, stamp_ns, hmi='emg', index=0):
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp(stamp_ns)), hmi=hmi, phase=phase, index=index,
                           repetition=0, event=event)


def test_phase_markers_start_a_collection_and_bad_markers_are_reported():
    r = runner()
    assert not r.phase(marker('rest', EVENT_BEGIN, 1, hmi='ikns'), 5).notes and r.session is None
    step = r.phase(marker('rest', EVENT_BEGIN, 10), 99)
    assert step.notes == ['calibration collection started by a phase marker']
    assert r.collecting and r.session.label == 'emg_node@99'
    stream(r, [0.1] * 4, 6)
    assert r.session.frame_count == 5
    bad = r.phase(marker('dof_positive', EVENT_END, 20), 0)
    assert [p.cause for p in bad.problems] == ['phase_markers']
    # Without calibrate_from_markers a marker alone collects nothing.
    quiet = runner(calibrate_from_markers=False)
    assert not quiet.phase(marker('rest', EVENT_BEGIN, 10), 0).notes and quiet.session is None


def test_a_full_session_stops_collecting_with_one_problem():
    r = runner(max_calibration_s=1.0)  # 64 frames
    r.start_calibration('lab')
    steps = stream(r, [0.1] * 4, 40)  # 1 + 2 x 36 frames
    assert [(k, p.cause) for k, s in enumerate(steps) for p in s.problems] == [(35, 'calibration_full')]
    assert r.session.frame_count == 64 and not r.collecting


def test_calibration_handler_refusals_and_file_round_trip(tmp_path):
    r = runner(calibration_file=str(tmp_path / 'default.npz'))
    with pytest.raises(CalibrationError, match='no calibration session'):
        r.compute_calibration('')
    message, summary = r.start_calibration('subject-3')
    assert 'subject-3' in message and summary['frame_rate_hz'] == 64.0
    assert r.stop_calibration()[0] == 'stopped; 0 frames kept'
    with pytest.raises(CalibrationError, match='no envelope frames'):
        r.compute_calibration('')
    assert runner().stop_calibration()[0].startswith('no calibration was started')
    with pytest.raises(ValueError, match='calibration_file is empty'):
        runner().load_calibration('')
    path = save_emg_calibration(tmp_path / 'default.npz', identity_calibration(r.settings))
    message, summary = r.load_calibration('')
    assert message == f'loaded {path}' and r.decoder is not None and summary['excluded_channels'] == []


def test_a_file_of_other_preprocessing_is_refused_naming_the_parameters_to_set(tmp_path):
    made = runner(rms_hop_s=0.03125)
    path = save_emg_calibration(tmp_path / 'hop64.npz', identity_calibration(made.settings))
    with pytest.raises(CalibrationFileError) as refused:
        runner().load_calibration(str(path))
    text = str(refused.value)
    assert 'rms_hop_s = 0.03125 (here 0.015625)' in text and '--set emg.rms_hop_s:=0.03125' in text
    assert 'rms_window_s' not in text and '-p rms_hop_s:=0.03125' in text
    assert runner(rms_hop_s=0.03125).load_calibration(str(path))[0].startswith('loaded')
    other = save_emg_calibration(tmp_path / 'grid.npz', identity_calibration(made.settings).__class__(
        **{**identity_calibration(made.settings).__dict__, 'layout': GridLayout(['4x1'])}))
    with pytest.raises(CalibrationFileError, match=r'made for 1 grid\(s\) \(1 x 4x1\).*this node has '
                       r'1 grid\(s\) \(1 x 2x2\).*set electrode_grids'):
        runner(rms_hop_s=0.03125).load_calibration(str(other))


def test_publish_envelope_false_and_the_envelope_message():
    r = runner(publish_envelope=False)
    assert not any(s.envelopes for s in stream(r, [0.2] * 4, 5))
    (envelope,) = stream(runner(), [0.2] * 4, 5)[-1].envelopes
    msg = SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=0, nanosec=0), frame_id=''))
    fill_envelope_message(msg, envelope, numpy_sequences=True)
    assert (msg.sample_count, msg.channel_count, msg.sample_rate, msg.sequence) == (2, 4, 64.0, 1)
    assert stamp_to_ns(msg) == envelope.stamp_ns and msg.header.frame_id == 'grids'
    np.testing.assert_array_equal(msg.data, envelope.frames.reshape(-1))


def test_settings_refusals_name_the_parameter():
    with pytest.raises(ParameterError, match=r"'rms_hop_s' = 0\.0007 s is not a whole number"):
        resolve(overrides={'rms_hop_s': 0.0007})
    with pytest.raises(ParameterError, match='must be a multiple of rms_hop_s'):
        resolve(overrides={'rms_hop_s': 0.0234375})  # 48 samples
    with pytest.raises(ParameterError, match='c_min_fraction must be below'):
        resolve(overrides={'c_min_fraction': 0.95})
    with pytest.raises(ParameterError, match=r'exclude_channels \[4\] are not channels'):
        resolve(overrides={**SMALL, 'exclude_channels': [4]})
    with pytest.raises(ParameterError, match="unknown parameter 'stale_timeout_s'"):
        resolve(overrides={'stale_timeout_s': 0.3})
    with pytest.raises(ParameterError, match=r"electrode_grids \['GR99'\]: unknown electrode grid 'GR99'"):
        resolve(overrides={'electrode_grids': ['GR99']})
    with pytest.raises(ParameterError, match='dof_directions'):
        resolve(overrides={'dof_directions': ['none', 'none']})
    with pytest.raises(ParameterError, match='dof_directions'):
        resolve(overrides={'dof_directions': ['up', 'both']})


def test_a_grid_file_replaces_a_preset_and_names_new_grids(tmp_path):
    path = tmp_path / 'grids.yaml'
    path.write_text('electrode_grids:\n  GR10MM0808:\n    channels: [[0, 1], [2, 3]]\n'
                    '  strip:\n    pitch_mm: 5\n    channels: [[1, 0, -1, 2]]\n')
    layout = resolve(overrides={'electrode_grids': ['GR10MM0808', 'strip'],
                                'electrode_grid_file': str(path)}).layout
    assert layout.channels == 7 and layout.grids[1].pitch_mm == 5.0
    assert layout.neighbours_of(4) == [5] and layout.neighbours_of(6) == []   # the gap separates them
    path.write_text('electrode_grids:\n  bad:\n    channels: [[0, 0]]\n')
    with pytest.raises(ParameterError, match=r'each channel 0\.\.n-1 exactly once'):
        resolve(overrides={'electrode_grids': ['bad'], 'electrode_grid_file': str(path)})


def test_a_one_direction_session_asks_only_for_its_phases():
    r = runner(dof_directions=['positive', 'none'])
    _, summary = r.start_calibration('one muscle')
    assert summary['phases'] == ['rest', 'dof_positive index 0']


Y2038 = 2_145_916_800 * 10**9  # 2038-01-01


def test_five_blocks_stamped_2038_are_refused_and_later_blocks_decode_again():
    r = runner()
    r.use(identity_calibration(r.settings))
    before = stream(r, [0.9, 0.0, 0.0, 0.4], 8)
    assert before[-1].commands[0].valid
    now_ns = sample_ns(8 * BLOCK)
    for k in range(8, 13):  # the source's clock glitches for five blocks
        step = r.block(block(sine([0.9, 0.0, 0.0, 0.4], k * BLOCK, BLOCK), k, Y2038 + k), now_ns)
        assert step.refusal.cause == 'time_future' and 'ahead of the node clock' in str(step.refusal)
        (command,) = step.commands
        # Stamped with the node clock: a 2038 stamp would outlive every later command.
        assert not command.valid and command.stamp_ns == now_ns and not step.envelopes
    after = stream(r, [0.9, 0.0, 0.0, 0.4], 5, first_block=13)
    assert all(s.commands[0].valid for s in after) and after[0].refusal is None
    assert [p.cause for p in after[0].problems] == ['dropped_blocks']  # the five refused ones
    assert 'stream_restart' not in [p.cause for s in after for p in s.problems]
    # 1 s ahead of the node clock is within time_jump_tolerance.
    k = 18
    ahead = r.block(block(sine([0.9, 0.0, 0.0, 0.4], k * BLOCK, BLOCK), k, sample_ns(k * BLOCK)),
                    sample_ns(k * BLOCK) - 10**9)
    assert ahead.refusal is None


def test_absurd_finite_blocks_are_refused_and_never_give_a_valid_nan_command():
    r = runner()
    r.use(identity_calibration(r.settings))
    stream(r, [0.9, 0.0, 0.0, 0.4], 8)
    for k in range(8, 16):
        step = r.block(block(np.full((BLOCK, 4), 1e300), k, sample_ns(k * BLOCK)), sample_ns((k + 1) * BLOCK))
        assert step.refusal.cause == 'implausible' and '10 V' in str(step.refusal)
        (command,) = step.commands
        assert not command.valid and np.isfinite(command.values).all()
    # Plausible input decodes again: the filters never saw the absurd samples.
    after = stream(r, [0.9, 0.0, 0.0, 0.4], 4, first_block=16)
    assert all(s.commands[0].valid and np.isfinite(s.commands[0].values).all() for s in after)
    expected = [0.9 / np.sqrt(2) / 0.9, -0.4 / np.sqrt(2) / 0.9]  # as in the calibrated test above
    np.testing.assert_allclose(after[-1].commands[0].values, expected, rtol=0.02)


def test_a_non_finite_decoder_output_is_never_published_as_valid():
    r = runner()
    calibration = identity_calibration(r.settings)
    # tau at the float limit: c = tau (z0 - z1) overflows to inf - inf = NaN on two active channels.
    r.use(EmgCalibration(**{**calibration.__dict__, 'tau': np.full((2, 2), 1.7e308)}))
    steps = stream(r, [2.0, 2.0, 0.0, 0.0], 8)
    commands = [c for s in steps for c in s.commands]
    assert commands and not any(c.valid for c in commands)
    assert all(np.isfinite(c.values).all() for c in commands)
    assert 'non_finite_output' in [p.cause for s in steps for p in s.problems]
    assert all(np.isfinite(e.frames).all() for s in steps for e in s.envelopes)
    # The 62.5 ms mean and the filters restart: a calm signal decodes again.
    r.use(identity_calibration(r.settings))
    again = stream(r, [0.9, 0.0, 0.0, 0.4], 6, first_block=8)
    assert again[-1].commands[0].valid


def test_an_emg_calibration_with_nan_tau_or_a_bad_dead_zone_is_refused_at_load(tmp_path):
    r = runner()
    calibration = identity_calibration(r.settings)
    tau = np.ones((2, 2))
    tau[0, 1] = np.nan
    path = save_emg_calibration(tmp_path / 'nan.npz', EmgCalibration(**{**calibration.__dict__, 'tau': tau}))
    with pytest.raises(CalibrationFileError, match=r"non-finite values in 'tau'.*re-run the calibration"):
        r.load_calibration(str(path))
    assert r.decoder is None
    bad = {'c_max': np.array([0.9, 0.05]), 'tau': -np.ones((2, 2)), 'c_min': np.full(3, 0.1)}
    for name, value in bad.items():
        path = save_emg_calibration(tmp_path / f'{name}.npz', EmgCalibration(**{**calibration.__dict__,
                                                                               name: value}))
        with pytest.raises(CalibrationFileError, match=name):
            runner().load_calibration(str(path))
