"""The EMG hot path's rewrites (issue 17) equal, bit for bit, the code as it stood, kept verbatim
below as references: the RMS envelope (``RmsEnvelope.process`` and the channels-first path the
preprocessor now takes), the preprocessor (band-pass then envelope), the decoder's
``decode_latest`` (against ``decode`` + ``saturated``), and the runner's ``block`` (its checks,
decoding and command), compared on every output (commands, envelope blocks, problems,
refusals), on the counters and on the state left behind, over 192-channel synthetic EMG with a
real calibration, blocks of several sizes (hop-aligned or not), refused blocks of every kind,
restarts, drops and a calibration collected along the way."""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from emg_node.core.calibration_io import save_emg_calibration
from emg_node.core.decoder import SynergyDecoder, proportional_velocity
from emg_node.core.preprocessing import EmgPreprocessor, RmsEnvelope, band_pass_sos
from emg_node.core.runner import (
    PLAUSIBLE_EMG_V,
    EmgRunner,
    InvalidMessage,
    Problem,
    Step,
    fill_envelope_message,
)
from emg_node.core.synergies import CalibrationSettings, calibrate
from emg_node.core.synthetic import SyntheticEmg, synthetic_synergies
from emg_node.offline import COMMAND_TOPIC, ENVELOPE_TOPIC, RAW_TOPIC, EmgCore
from emg_node.parameters import resolve
from srl_common.bag_types import srl_typestore
from srl_common.bags import MessageFactory
from srl_common.calibration_phases import EVENT_BEGIN, EVENT_END
from srl_common.conversions import sample_block_to_array, stamp_to_nanoseconds
from srl_common.input_monitor import check_stamp
from srl_common.offline import run_cores
from srl_common.signal_filters import butterworth_sos

try:
    from scipy.signal._sosfilt import _sosfilt
except ImportError:  # a scipy that moved it: the reference filter uses the public sosfilt
    _sosfilt = None
from scipy import signal

sys.path.insert(0, str(Path(__file__).resolve().parent))
from emg_fixtures import FS, LAYOUT, PREPROCESSING, envelope_frames

# -- the references (verbatim, as before the rewrite) -----------------------------------------

class ReferenceEnvelope(RmsEnvelope):
    """``RmsEnvelope.process`` as it was."""

    def reset(self) -> None:
        self._partial = np.zeros(self.channels)
        self._partial_count = 0
        self._history = np.zeros((self._hops_per_window - 1, self.channels))
        self._hops_done = 0

    def process(self, chunk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        squared = np.square(chunk)
        count = squared.shape[0]
        need = self.hop - self._partial_count
        if count < need:
            self._partial += squared.sum(axis=0)
            self._partial_count += count
            return np.empty((0, self.channels)), np.empty(0, dtype=np.int64)
        ends = np.arange(need, count + 1, self.hop)
        starts = ends - self.hop
        starts[0] = 0
        remainder = ends[-1] < count
        sums = np.add.reduceat(squared, np.append(starts, ends[-1]) if remainder else starts, axis=0)
        new_hops = ends.size
        hop_sums = sums[:new_hops]
        hop_sums[0] += self._partial
        if remainder:
            self._partial = sums[-1].copy()
            self._partial_count = count - ends[-1]
        else:
            self._partial = np.zeros(self.channels)
            self._partial_count = 0
        extended = np.concatenate([self._history, hop_sums])
        windows = extended[:new_hops].copy()
        for offset in range(1, self._hops_per_window):
            windows += extended[offset:offset + new_hops]
        first_hop = self._hops_done
        self._hops_done += new_hops
        self._history = extended[extended.shape[0] - (self._hops_per_window - 1):]
        skip = min(max(self._hops_per_window - 1 - first_hop, 0), new_hops)
        frame_ends = (first_hop + 1 + np.arange(skip, new_hops)) * self.hop
        return np.sqrt(windows[skip:] / self.window), frame_ends


class ReferenceSosFilter:
    """``StreamingSosFilter``'s multi-section path as it was: scipy's kernel on a channel-major copy,
    the output its transposed view (what the reference envelope was given)."""

    def __init__(self, sos: np.ndarray, channels: int) -> None:
        self.sos = np.ascontiguousarray(sos, dtype=float)
        self._channel_state = np.zeros((channels, self.sos.shape[0], 2))

    def reset(self) -> None:
        self._channel_state[:] = 0.0

    def process(self, chunk: np.ndarray) -> np.ndarray:
        samples = np.asarray(chunk, dtype=float)
        if _sosfilt is None:
            out, state = signal.sosfilt(self.sos, samples, axis=0, zi=np.moveaxis(self._channel_state, 0, -1))
            self._channel_state = np.ascontiguousarray(np.moveaxis(state, -1, 0))
            return np.array(out.T, order='C').T
        channel_major = np.array(samples.T, order='C')
        _sosfilt(self.sos, channel_major, self._channel_state)
        return channel_major.T


class ReferencePreprocessor(EmgPreprocessor):
    """The preprocessor as it was: scipy's design per instance, ``process`` of the band-pass's
    samples-first output (channel-major in memory), the reference envelope."""

    def __init__(self, layout, settings) -> None:
        self.layout, self.settings = layout, settings
        sos = butterworth_sos(settings.filter_order, (settings.band_low_hz, settings.band_high_hz),
                              settings.sample_rate_hz, 'bandpass')
        self.band_pass = ReferenceSosFilter(sos, layout.channels)
        self.envelope = ReferenceEnvelope(layout.channels, settings.rms_window, settings.rms_hop)

    def process(self, chunk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.envelope.process(self.band_pass.process(chunk))


def reference_frame_stamps_ns(block_stamp_ns: int, block_start_sample: int, frame_end_samples: np.ndarray,
                              sample_rate_hz: float) -> np.ndarray:
    """``session.frame_stamps_ns`` as it was."""
    offsets = np.asarray(frame_end_samples, dtype=np.int64) - 1 - block_start_sample
    return block_stamp_ns + np.round(offsets * (1e9 / sample_rate_hz)).astype(np.int64)


def reference_control(decoder: SynergyDecoder, frames: np.ndarray) -> np.ndarray:
    """``SynergyDecoder.control`` as it was."""
    activity = np.maximum(frames - decoder.rest_level, 0.0)
    components = activity @ decoder.pseudo_inverse.T
    return decoder.tau[:, 0] * components[:, 0::2] - decoder.tau[:, 1] * components[:, 1::2]


def reference_decode(decoder: SynergyDecoder, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``SynergyDecoder.decode`` as it was."""
    control = reference_control(decoder, np.atleast_2d(frames))
    extended = np.concatenate([decoder._history, control])
    cumulative = np.cumsum(np.vstack([np.zeros(decoder.dof_count), extended]), axis=0)
    k = decoder.mean_frames
    sums = cumulative[k:] - cumulative[:-k]
    seen = np.minimum(decoder._frames_seen + np.arange(1, control.shape[0] + 1), k)
    c_mean = sums / seen[:, None]
    decoder._frames_seen += control.shape[0]
    decoder._history = extended[extended.shape[0] - (k - 1):]
    velocity = proportional_velocity(c_mean, decoder.c_min, decoder.c_max, decoder.v_max)
    return np.where(decoder.calibrated, velocity, 0.0), c_mean


def reference_speed(c: float, c_min: float, c_max: float, v_max: float) -> float:
    """``decoder._proportional_speed`` as it was."""
    magnitude = abs(c)
    if magnitude >= c_max:
        speed = v_max
    elif magnitude != magnitude:
        speed = magnitude  # NaN
    else:
        speed = magnitude / c_max * v_max
    if magnitude <= c_min:
        speed = 0.0
    sign = 1.0 if c > 0 else -1.0 if c < 0 else 0.0 if c == 0 else c
    return sign * speed


def reference_decode_latest(decoder: SynergyDecoder, frames: np.ndarray) -> tuple[np.ndarray, int]:
    """``SynergyDecoder.decode_latest`` as it was (on Python floats)."""
    dofs_count = decoder.dof_count
    tau_p, tau_n = decoder.tau[:, 0].tolist(), decoder.tau[:, 1].tolist()
    c_min_all = np.broadcast_to(np.asarray(decoder.c_min, dtype=np.float64), (dofs_count,)).tolist()
    c_max = np.broadcast_to(np.asarray(decoder.c_max, dtype=np.float64), (dofs_count,)).tolist()
    calibrated = np.broadcast_to(np.asarray(decoder.calibrated, dtype=bool), (dofs_count,)).tolist()
    activity = frames - decoder.rest_level
    np.maximum(activity, 0.0, out=activity)
    components = (activity @ decoder.pseudo_inverse.T).tolist()
    k = decoder.mean_frames
    dofs = range(len(tau_p))
    rows = decoder._history.tolist()
    history_rows = len(rows)
    rows += [[tau_p[i] * row[2 * i] - tau_n[i] * row[2 * i + 1] for i in dofs] for row in components]
    cumulative = [[0.0] * len(tau_p)]
    for row in rows:
        previous = cumulative[-1]
        cumulative.append([previous[i] + row[i] for i in dofs])
    seen = decoder._frames_seen
    saturated, c_mean = 0, []
    for j in range(len(rows) - history_rows):
        divisor = min(seen + j + 1, k)
        c_mean = [(cumulative[k + j][i] - cumulative[j][i]) / divisor for i in dofs]
        saturated += any(calibrated[i] and abs(c_mean[i]) >= c_max[i] for i in dofs)
    decoder._frames_seen = seen + len(rows) - history_rows
    decoder._history = np.array(rows[len(rows) - (k - 1):], dtype=np.float64).reshape(k - 1, len(tau_p))
    velocity = [reference_speed(c, c_min_all[i], c_max[i], decoder.v_max) if calibrated[i] else 0.0
                for i, c in enumerate(c_mean)]
    return np.array(velocity, dtype=np.float64), saturated


class ReferenceRunner(EmgRunner):
    """``EmgRunner.block`` as it was (and its preprocessor and decoding)."""

    def __init__(self, settings, name: str = 'emg_node') -> None:
        super().__init__(settings, name)
        self.stream.preprocessor = ReferencePreprocessor(settings.layout, settings.preprocessing)

    def block(self, msg: Any, now_ns: int) -> Step:
        step = Step()
        self.blocks_received += 1
        stamp_ns = stamp_to_nanoseconds(msg.header.stamp)
        s = self.settings
        try:
            check_stamp(stamp_ns, None, now_ns, round(s.time_jump_tolerance * 1e9), 'emg/raw block')
        except InvalidMessage as error:
            return self._refuse(step, error, now_ns)
        try:
            block = sample_block_to_array(msg, expected_channels=s.layout.channels,
                                          expected_rate=s.sample_rate, rate_tolerance=1e-3)
            peak = max(float(block.max()), -float(block.min()))
            if peak > PLAUSIBLE_EMG_V:
                raise InvalidMessage('implausible', f'samples up to {peak:.3g} V, beyond the plausible '
                                     f'{PLAUSIBLE_EMG_V:g} V of EMG (check the source\'s units: volts)')
        except InvalidMessage as error:
            return self._refuse(step, error, stamp_ns)
        self._continuity(int(msg.sequence), stamp_ns, step)
        if self.monitor.received(now_ns, stamp_ns):
            step.resolved.append('stale')
        if self.collecting:
            self.session.add_samples(block)
        frames, stamps = self.stream.push(block, stamp_ns)
        self.samples_received += block.shape[0]
        self._next_stamp_ns = stamp_ns + round(block.shape[0] * 1e9 / s.sample_rate)
        if frames.shape[0] == 0:
            return step
        if not np.isfinite(frames).all():
            return self._non_finite(step, int(stamps[-1]), 'envelope')
        if self.collecting and not self.session.add_frames(frames, stamps):
            self.collecting = False
            step.problems.append(Problem('calibration_full', 'calibration session reached max_calibration_s '
                                         f'= {s.max_calibration_s} s: collection stopped'))
        if s.publish_envelope:
            from emg_node.core.runner import EnvelopeOutput
            step.envelopes.append(EnvelopeOutput(int(stamps[0]), str(msg.header.frame_id), frames,
                                                 s.frame_rate, self._envelope_sequence))
            self._envelope_sequence += 1
        if self.decoder is None:
            step.commands.append(self.command(int(stamps[-1]), None))
            return step
        with np.errstate(over='ignore', invalid='ignore'):
            velocity, c_mean = reference_decode(self.decoder, frames)
        if not np.isfinite(velocity[-1]).all():
            return self._non_finite(step, int(stamps[-1]), 'velocity')
        self.frames_decoded += frames.shape[0]
        self.saturated_frames += int(self.decoder.saturated(c_mean).any(axis=1).sum())
        step.commands.append(self.command(int(stamps[-1]), velocity[-1]))
        return step


# -- comparisons ------------------------------------------------------------------------------

def same_array(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal shape and dtype; floats within |a - b| <= 1e-18 + 1e-12 |b| with NaN where NaN is.

    A fast path may reduce in another order than the reference (a running sum, a channels-first
    layout), and numpy's SIMD reductions round differently between CPUs and memory layouts: no
    more than rounding may differ. 1e-18 is far below any EMG sample here (V, ~1e-6 and up). The
    compiled band-pass, hop sums and decoder do the reference's very operations in its order and
    agree to the last bit on this machine; the tolerance is what holds on another CPU. A NaN's
    sign and payload are not compared (LLVM may swap a product's operands; a NaN velocity is
    never published).
    """
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    if a.dtype.kind != 'f':
        return bool(np.array_equal(a, b))
    return bool(np.allclose(a, b, rtol=1e-12, atol=1e-18, equal_nan=True))


def assert_same_steps(new: Step, old: Step) -> None:
    assert len(new.commands) == len(old.commands)
    for n, o in zip(new.commands, old.commands, strict=True):
        assert (n.stamp_ns, n.source, n.dof_names, n.dof_modes, n.valid, n.confidence, n.frame_id,
                n.target_id) == (o.stamp_ns, o.source, o.dof_names, o.dof_modes, o.valid, o.confidence,
                                 o.frame_id, o.target_id)
        assert type(n.stamp_ns) is type(o.stamp_ns) and type(n.valid) is type(o.valid)
        assert n.target is None and o.target is None
        assert same_array(n.values, o.values), (n.values, o.values)
    assert len(new.envelopes) == len(old.envelopes)
    for n, o in zip(new.envelopes, old.envelopes, strict=True):
        assert (n.stamp_ns, n.frame_id, n.frame_rate, n.sequence) == (o.stamp_ns, o.frame_id, o.frame_rate,
                                                                     o.sequence)
        assert same_array(n.frames, o.frames)
    assert new.problems == old.problems
    assert new.resolved == old.resolved
    assert new.notes == old.notes
    assert (new.refusal is None) == (old.refusal is None)
    if new.refusal is not None:
        assert (new.refusal.cause, str(new.refusal)) == (old.refusal.cause, str(old.refusal))


def assert_same_state(new: EmgRunner, old: EmgRunner) -> None:
    for name in ('blocks_received', 'samples_received', 'dropped_blocks', 'frames_decoded',
                 'saturated_frames',
                 'refused', 'collecting', '_envelope_sequence', '_last_sequence', '_next_stamp_ns'):
        assert getattr(new, name) == getattr(old, name), name
    n, o = new.stream.preprocessor, old.stream.preprocessor
    assert same_array(n.band_pass._state, np.moveaxis(o.band_pass._channel_state, 0, -1))
    assert_same_envelope_state(n.envelope, o.envelope)
    if new.decoder is not None:
        assert new.decoder._frames_seen == old.decoder._frames_seen
        assert same_array(new.decoder._history, old.decoder._history)
    if new.session is not None:
        nf, ns = new.session.arrays()
        of, os_ = old.session.arrays()
        assert same_array(nf, of) and same_array(ns, os_)


def assert_same_envelope_state(new: RmsEnvelope, old: RmsEnvelope) -> None:
    assert (new._partial_count, new._hops_done, new.samples_seen) == (old._partial_count, old._hops_done,
                                                                      old.samples_seen)
    assert same_array(new._partial, old._partial)
    assert same_array(new._history, old._history)


# -- the envelope ---------------------------------------------------------------------------------

@pytest.mark.parametrize('seed', range(8))
def test_envelope_equals_the_reference_for_any_chunking_and_layout(seed):
    """Random chunk sizes (shorter than a hop, hop-aligned, ragged, empty, over 129 samples: numpy's
    pairwise halves), windows of 1-8 hops, hops up to 300 samples, C- and F-ordered chunks: frames,
    end samples and state after every chunk, across a reset, bit for bit the reference given the
    chunk channel-major in memory (the band-pass's output it was always given: a partial hop's
    numpy sum depends on the memory layout, the compiled one reproduces the channel-major order)."""
    rng = np.random.default_rng(seed)
    channels = int(rng.integers(1, 40)) if seed % 4 else 192
    hop = int(rng.choice([1, 3, 8, 32, 300]))
    window = hop * int(rng.integers(1, 9))
    reference, new = ReferenceEnvelope(channels, window, hop), RmsEnvelope(channels, window, hop)
    for step in range(60):
        if step == 30:
            reference.reset()
            new.reset()
        count = int(rng.choice([0, 1, hop - 1 if hop > 1 else 1, hop, 4 * hop, int(rng.integers(1, 700))]))
        chunk = rng.standard_normal((count, channels)) * 10.0 ** rng.uniform(-6, 1)
        if step % 3 == 1:
            chunk = np.asfortranarray(chunk)
        got = new.process(chunk)
        expected = reference.process(np.array(chunk.T, order='C').T)
        assert same_array(got[0], expected[0]) and same_array(got[1], expected[1])
        assert (new._partial_count, new._hops_done) == (reference._partial_count, reference._hops_done)
        assert same_array(new._partial, reference._partial) and same_array(new._history, reference._history)


def test_hop_square_sums_are_reduceat_and_sum_of_channel_major_squares():
    """The kernels against numpy itself (reduceat and sum of ``np.square`` of the channel-major
    block, as the reference envelope computed them): segments of 1-700 samples, NaN, infinity."""
    from emg_node.core.preprocessing import hop_square_sums, pairwise_square_sum

    rng = np.random.default_rng(11)
    for trial in range(300):
        count, channels = int(rng.integers(1, 700)), int(rng.choice([1, 2, 3, 31, 192]))
        samples = rng.standard_normal((count, channels)) * 10.0 ** rng.uniform(-6, 2, size=(1, channels))
        if trial % 10 == 0:
            samples[rng.integers(count), rng.integers(channels)] = rng.choice([np.nan, np.inf, -np.inf])
        cuts = rng.choice(np.arange(1, count), size=min(count - 1, int(rng.integers(0, 8))), replace=False)
        starts = np.concatenate([[0], np.sort(cuts)]).astype(np.int64)
        squares = np.square(np.array(samples.T, order='C')).T
        sums = np.empty((starts.size, channels))
        hop_square_sums(samples, starts, sums)
        assert same_array(sums, np.add.reduceat(squares, starts, axis=0))
        total = np.empty(channels)
        pairwise_square_sum(samples, 0, count, total)
        assert same_array(0.0 + total, squares.sum(axis=0))


def test_frame_stamps_equal_the_reference_and_round_half_to_even():
    """Random stamps (up to 2100), block starts and frame ends at rates whose sample period in ns
    is fractional (2048 Hz: 488281.25 ns, so offsets land on .5 exactly), exactly the numpy code
    it replaces; and by hand: 2 samples at 2048 Hz are 976562.5 ns, rounded to the even 976562."""
    from emg_node.core.session import frame_stamps_ns

    rng = np.random.default_rng(5)
    for rate in (2048.0, 2000.0, 1000.3, 512.0, 4096.0):
        for _ in range(50):
            stamp_ns = int(rng.integers(0, 4_100_000_000_000_000_000))
            start = int(rng.integers(0, 10**7))
            ends = start + 1 + np.sort(rng.integers(0, 10**6, size=int(rng.integers(0, 9))))
            assert same_array(frame_stamps_ns(stamp_ns, start, ends, rate),
                             reference_frame_stamps_ns(stamp_ns, start, ends, rate))
    assert frame_stamps_ns(10, 0, np.array([3, 5]), 2048.0).tolist() == [10 + 976562, 10 + 1953125]


@pytest.mark.parametrize('chunk', [128, 32, 100, 7, 300])
def test_preprocessor_equals_the_reference_on_192_channels(chunk):
    """The preprocessor (cached design, compiled band-pass and hop sums) against
    the reference on 10 s of synthetic 192-channel EMG with flat and noisy channels."""
    synergies = synthetic_synergies(LAYOUT, 2, seed=3)
    activations = np.zeros((round(4 * FS), 4))
    activations[: round(FS), 0] = 1.0
    activations[round(2 * FS):round(3 * FS), 3] = 0.7
    emg = SyntheticEmg(LAYOUT, synergies, seed=3, flat_channels=(5,), noisy_channels=(40,))
    raw = emg.generate(activations)
    new, old = EmgPreprocessor(LAYOUT, PREPROCESSING), ReferencePreprocessor(LAYOUT, PREPROCESSING)
    assert np.array_equal(new.band_pass.sos, old.band_pass.sos)
    for start in range(0, raw.shape[0], chunk):
        got, expected = new.process(raw[start:start + chunk]), old.process(raw[start:start + chunk])
        assert same_array(got[0], expected[0]) and same_array(got[1], expected[1])
    assert same_array(new.band_pass._state, np.moveaxis(old.band_pass._channel_state, 0, -1))
    assert_same_envelope_state(new.envelope, old.envelope)


def test_the_cached_design_is_scipys_and_a_copy_each_time():
    """Exactly: the cache holds what the same scipy call returns."""
    first = band_pass_sos(4, 20.0, 500.0, 2048.0)
    assert np.array_equal(first, butterworth_sos(4, (20.0, 500.0), 2048.0, 'bandpass'))
    first[:] = 0.0  # a caller's copy: the next design is untouched
    assert np.array_equal(band_pass_sos(4, 20, 500, 2048),
                          butterworth_sos(4, (20.0, 500.0), 2048.0, 'bandpass'))
    assert np.array_equal(band_pass_sos(2, 10.0, 300.0, 1000.0),
                          butterworth_sos(2, (10.0, 300.0), 1000.0, 'bandpass'))


# -- the decoder ----------------------------------------------------------------------------------

@pytest.fixture(scope='module')
def calibration():
    synergies = synthetic_synergies(LAYOUT, 2, seed=4)
    frames, phases, indices = envelope_frames(synergies)
    settings = CalibrationSettings(nmf_layers=5)
    return calibrate(frames, phases, indices, LAYOUT, PREPROCESSING, settings), frames


@pytest.mark.parametrize('mean_frames', [1, 2, 4, 9])
def test_decode_latest_equals_decode_and_saturated(calibration, mean_frames):
    """From a fresh decoder (the mean over the frames seen so far) and on, across a reset, with
    chunks of 1-12 frames, the last velocity, the saturated-frame count and the state."""
    from dataclasses import replace

    cal, frames = calibration
    cal = replace(cal, mean_frames=mean_frames)
    rng = np.random.default_rng(mean_frames)
    new, old = SynergyDecoder(cal, v_max=0.7), SynergyDecoder(cal, v_max=0.7)
    as_was = SynergyDecoder(cal, v_max=0.7)
    start, calls = 0, 0
    while start < frames.shape[0]:
        if calls == 25:
            for decoder in (new, old, as_was):
                decoder.reset()
        count = int(rng.integers(1, 13))
        chunk = frames[start:start + count] * rng.uniform(0.5, 3.0)  # some saturating
        velocity, saturated = new.decode_latest(chunk)
        expected, c_mean = reference_decode(old, chunk)
        assert same_array(velocity, expected[-1])
        assert saturated == int(old.saturated(c_mean).any(axis=1).sum())
        assert new._frames_seen == old._frames_seen and same_array(new._history, old._history)
        # Bit for bit the decode_latest it replaces (the same operations on Python floats).
        velocity_was, saturated_was = reference_decode_latest(as_was, chunk)
        assert same_array(velocity, velocity_was) and saturated == saturated_was
        assert new._frames_seen == as_was._frames_seen and same_array(new._history, as_was._history)
        start, calls = start + count, calls + 1
    assert calls > 30


@pytest.mark.parametrize('variant', ['zeros', 'non_finite', 'uncalibrated_dof', 'c_max_zero', 'huge'])
def test_decode_latest_equals_decode_on_edge_values(calibration, variant):
    """Frames that give c = 0 exactly (the sign of zero), NaN and infinities, overflowing values, a
    DoF left uncalibrated (it commands 0) and a zero c_max (the division decode does not take)."""
    from dataclasses import replace

    cal, frames = calibration
    frames = frames[:40].copy()
    with np.errstate(all='ignore'):
        if variant == 'zeros':
            frames[:] = cal.rest_level  # no activity: c = +-0
            frames[5] *= 2.0
        elif variant == 'non_finite':
            frames[3, 10], frames[9, 0], frames[17, 5] = np.nan, np.inf, -np.inf
        elif variant == 'uncalibrated_dof':
            cal = replace(cal, settings=replace(cal.settings, dof_directions=('both', 'none')))
        elif variant == 'c_max_zero':
            cal = replace(cal, c_max=np.array([0.0, cal.c_max[1]]), c_min=np.array([0.0, cal.c_min[1]]))
            frames[7:12] = cal.rest_level
        else:
            frames *= 1e305
        new, old = SynergyDecoder(cal, v_max=1.3), SynergyDecoder(cal, v_max=1.3)
        as_was = SynergyDecoder(cal, v_max=1.3)
        for start in range(0, frames.shape[0], 3):
            chunk = frames[start:start + 3]
            velocity, saturated = new.decode_latest(chunk)
            expected, c_mean = reference_decode(old, chunk)
            assert same_array(velocity, expected[-1]), (variant, start, velocity, expected[-1])
            assert saturated == int(old.saturated(c_mean).any(axis=1).sum())
            assert same_array(new._history, old._history)
            velocity_was, saturated_was = reference_decode_latest(as_was, chunk)
            assert same_array(velocity, velocity_was) and saturated == saturated_was
            assert same_array(new._history, as_was._history)


# -- the runner -----------------------------------------------------------------------------------

BASE_NS = 5_000_000_000


def stamp(ns: int) -> SimpleNamespace:
    return SimpleNamespace(sec=ns // 10**9, nanosec=ns % 10**9)


def block_msg(samples: np.ndarray, sequence: int, stamp_ns: int, rate: float = FS,
              channels: int | None = None) -> SimpleNamespace:
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp(stamp_ns), frame_id='grids'), sample_rate=rate,
                           channel_count=samples.shape[1] if channels is None else channels,
                           sample_count=samples.shape[0], sequence=sequence,
                           data=np.ascontiguousarray(samples).reshape(-1))


def marker(event: int, phase: str, stamp_ns: int) -> SimpleNamespace:
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp(stamp_ns)), hmi='emg', phase=phase, event=event,
                           index=0, repetition=0)


#: Every seventh block is spoilt, in turn, one of these ways.
SPOILT = ('nan', 'inf', 'implausible', 'channel_count', 'sample_rate', 'future', 'empty', 'shape', 'dropped',
          'sequence_restart', 'time_back', 'stale')


def session_stream(seed: int, sizes: list[int]) -> list[tuple[str, int, Any]]:
    """``(kind, now_ns, msg)``: a synthetic session cut into blocks of ``sizes`` (cycled), with
    refused blocks of every cause, a sequence restart, a clock jump back, dropped sequences,
    ticks finding the stream stale, and a calibration phase marked."""
    synergies = synthetic_synergies(LAYOUT, 2, seed=4)
    n = round(1.5 * FS)
    activations = np.zeros((5 * n, 4))
    activations[:n, 0] = 1.0
    activations[n:2 * n, 1] = 0.6
    activations[2 * n:3 * n, 2] = 0.9
    activations[3 * n:4 * n, 3] = 0.4
    raw = SyntheticEmg(LAYOUT, synergies, seed=seed, flat_channels=(7,)).generate(activations)
    rng = np.random.default_rng(seed)
    items: list[tuple[str, int, Any]] = []
    sample, sequence, index = 0, 0, 0

    def t(k: int) -> int:
        return BASE_NS + round(k * 1e9 / FS)

    items.append(('phase', t(0), marker(EVENT_BEGIN, 'rest', t(0))))
    ended = False
    while sample < raw.shape[0]:
        size = sizes[index % len(sizes)]
        chunk = raw[sample:sample + size]
        now = t(sample + chunk.shape[0])
        spoilt = SPOILT[(index // 7) % len(SPOILT)] if index % 7 == 6 else ''
        index += 1
        bad = chunk.copy()
        if spoilt in ('nan', 'inf'):
            where = rng.integers(chunk.shape[0]), rng.integers(chunk.shape[1])
            bad[where] = np.nan if spoilt == 'nan' else -np.inf
            items.append(('block', now, block_msg(bad, sequence, t(sample))))
        elif spoilt == 'implausible':
            items.append(('block', now, block_msg(chunk * 1e5, sequence, t(sample))))
        elif spoilt == 'channel_count':
            items.append(('block', now, block_msg(chunk[:, :100], sequence, t(sample))))
        elif spoilt == 'sample_rate':
            items.append(('block', now, block_msg(chunk, sequence, t(sample), rate=1000.0)))
        elif spoilt == 'future':
            items.append(('block', now, block_msg(chunk, sequence, t(sample) + 10**12)))
        elif spoilt == 'empty':
            items.append(('block', now, block_msg(np.empty((0, 192)), sequence, t(sample))))
        elif spoilt == 'shape':
            items.append(('block', now, block_msg(chunk, sequence, t(sample), channels=191)))
        elif spoilt == 'dropped':
            sequence += 2
            items.append(('block', now, block_msg(chunk, sequence, t(sample))))
        elif spoilt == 'sequence_restart':
            items.append(('block', now, block_msg(chunk, 0, t(sample))))
        elif spoilt == 'time_back':
            items.append(('block', now, block_msg(chunk, sequence, t(max(sample - 4000, 0)))))
        else:
            items.append(('block', now, block_msg(chunk, sequence, t(sample))))
        if spoilt == 'stale':
            items.append(('tick', now + 300_000_000, None))  # stale; the next good block resolves it
        sequence += 1
        sample += chunk.shape[0]
        if sample >= n and not ended:
            items.append(('phase', now, marker(EVENT_END, 'rest', now)))
            ended = True
    return items


def run_pair(new: EmgRunner, old: EmgRunner, items: list[tuple[str, int, Any]]) -> Counter:
    """Both runners over ``items``, compared after every call; what the new one produced."""
    seen: Counter = Counter()
    for kind, now, msg in items:
        if kind == 'block':
            got, expected = new.block(msg, now), old.block(msg, now)
        elif kind == 'phase':
            got, expected = new.phase(msg, now), old.phase(msg, now)
        else:
            got, expected = new.tick(now), old.tick(now)
        assert_same_steps(got, expected)
        assert_same_state(new, old)
        seen.update('valid' if c.valid else 'invalid' for c in got.commands)
        seen.update(p.cause for p in got.problems)
        seen.update('envelope' for _ in got.envelopes)
    return seen


@pytest.mark.parametrize('sizes', [[128], [32], [128, 100, 31, 300, 1, 64]])
@pytest.mark.parametrize('seed', [0, 1])
def test_runner_block_equals_the_reference(calibration, sizes, seed):
    """Decoding (a real calibration, the absurd one for a stretch), uncalibrated and collecting runners:
    every Step and the state after it, the new runner against the reference."""
    from dataclasses import replace

    cal, _ = calibration
    items = session_stream(seed, sizes)
    settings = resolve(overrides={'calibrate_from_markers': True, 'input_timeout': 0.25})
    new, old = EmgRunner(settings), ReferenceRunner(settings)
    for runner in (new, old):
        runner.use(cal)
    absurd = replace(cal, tau=np.full_like(cal.tau, np.inf))  # inf - inf: non_finite_output
    half = len(items) // 2
    seen = run_pair(new, old, items[:half])
    for runner in (new, old):
        runner.use(absurd)
    seen += run_pair(new, old, items[half:half + 20])
    for runner in (new, old):
        runner.use(cal)
    seen += run_pair(new, old, items[half + 20:])
    # The stream exercises valid commands, saturation, every refusal cause and the restarts.
    assert seen['valid'] > 60 and seen['envelope'] > 80 and new.saturated_frames > 0
    assert {'non_finite', 'implausible', 'channel_count', 'sample_rate', 'time_future', 'empty', 'shape',
            'stale', 'stream_restart', 'dropped_blocks', 'non_finite_output'} <= set(seen), seen
    # The uncalibrated runner, collecting the calibration from the markers (invalid commands).
    new, old = EmgRunner(settings), ReferenceRunner(settings)
    seen = run_pair(new, old, items)
    assert seen['invalid'] > 80 and seen['valid'] == 0
    assert new.session is not None and new.session.frame_count > 100


def test_a_non_finite_peak_is_the_non_finite_refusal():
    """The folded check refuses NaN and infinities with sample_block_to_array's own cause and text."""
    settings = resolve()
    runner = EmgRunner(settings)
    for value in (np.nan, np.inf, -np.inf):
        samples = np.zeros((32, 192))
        samples[3, 9] = value
        step = runner.block(block_msg(samples, 0, BASE_NS), BASE_NS)
        assert step.refusal is not None and step.refusal.cause == 'non_finite'
        with pytest.raises(InvalidMessage) as error:
            sample_block_to_array(block_msg(samples, 0, BASE_NS))
        assert str(step.refusal) == str(error.value)
    assert runner.refused == {'non_finite': 3}


# -- the offline core, end to end -----------------------------------------------------------------

class ReferenceCore(EmgCore):
    """``EmgCore`` as it was: the reference runner, and ``_outputs`` filling empty messages built first."""

    def __init__(self, typestore, **options) -> None:
        super().__init__(typestore, **options)
        reference = ReferenceRunner(self.runner.settings)
        reference.use(self.runner.calibration)
        self.runner = reference

    def _outputs(self, step: Step) -> list:
        outputs = []
        for envelope in step.envelopes:
            msg = self._block_type(header=self.make.header(0), sample_rate=0.0, channel_count=0,
                                   sample_count=0, sequence=0, channel_names=[], data=None)
            outputs.append((self.envelope_topic, fill_envelope_message(msg, envelope, numpy_sequences=True)))
        outputs += [(self.command_topic, self.make.command(command)) for command in step.commands]
        return outputs


@pytest.mark.parametrize('sizes', [[128], [128, 100, 31, 300, 1, 64]])
def test_offline_core_writes_the_same_bytes_as_the_reference(calibration, tmp_path, sizes):
    """``run_cores`` over a recorded-style stream (every refusal kind, ticks from the engine): the
    same topics, log times and CDR bytes of every output message as the reference core's."""
    store = srl_typestore()
    make = MessageFactory(store)
    block_type = store.types['srl_interfaces/msg/SampleBlock']
    path = str(save_emg_calibration(tmp_path / 'calibration.npz', calibration[0]))
    messages = []
    for kind, now, msg in session_stream(2, sizes):
        if kind != 'block':
            continue
        header = make.header(stamp_to_nanoseconds(msg.header.stamp), 'grids')
        messages.append((RAW_TOPIC, now, block_type(
            header=header, sample_rate=float(msg.sample_rate), channel_count=int(msg.channel_count),
            sample_count=int(msg.sample_count), sequence=int(msg.sequence), channel_names=[],
            data=np.asarray(msg.data, dtype=np.float64))))
    cores = EmgCore(store, calibration_file=path), ReferenceCore(store, calibration_file=path)
    new, old = (run_cores(messages, [core], store, copy_inputs=False).messages for core in cores)
    assert len(new) == len(old) > 150
    assert {topic for topic, *_ in new} == {COMMAND_TOPIC, ENVELOPE_TOPIC}
    for (topic, msgtype, time_ns, msg), (topic_o, msgtype_o, time_o, msg_o) in zip(new, old, strict=True):
        assert (topic, msgtype, time_ns) == (topic_o, msgtype_o, time_o)
        assert bytes(store.serialize_cdr(msg, msgtype)) == bytes(store.serialize_cdr(msg_o, msgtype_o))
