"""emg_node benchmarks: online pipeline at 192 x 2048 Hz, per-block latency, calibration time.

Targets (issue #5): online pipeline over 50x real time on one core; calibration of a full
seed-protocol session (5 holds of 3 s per direction and DoF, 5 s rest) under 10 s.
"""

from __future__ import annotations

import time

import numpy as np
from stats import summary, time_calls

from emg_node.core.channel_quality import ChannelSpectra, assess_channels
from emg_node.core.decoder import SynergyDecoder
from emg_node.core.preprocessing import EmgPreprocessor, GridLayout, PreprocessingSettings
from emg_node.core.session import frame_stamps_ns
from emg_node.core.synergies import calibrate, label_frames
from emg_node.core.synthetic import (
    CalibrationProtocol,
    SyntheticEmg,
    protocol_activations,
    synthetic_synergies,
)
from srl_common.calibration_phases import PhaseSegments
from srl_common.conversions import fill_sample_block, sample_block_to_array

BLOCK = 32
REAL_TIME_TARGET = 50.0


def main() -> None:
    layout, settings = GridLayout(), PreprocessingSettings()
    fs = settings.sample_rate_hz
    synergies = synthetic_synergies(layout)
    activations, markers = protocol_activations(CalibrationProtocol(), fs)
    raw = SyntheticEmg(layout, synergies, flat_channels=(5,), noisy_channels=(70,)).generate(activations)

    preprocessor = EmgPreprocessor(layout, settings)
    start = time.perf_counter()
    frames, ends = preprocessor.process_all(raw)
    preprocess_s = time.perf_counter() - start
    segments = PhaseSegments('emg')
    for marker in markers:
        segments.add_marker(marker, round(marker.time_s * 1e9))
    phases, indices = label_frames(frame_stamps_ns(0, 0, ends, fs), segments.segments)
    start = time.perf_counter()
    calibration = calibrate(frames, phases, indices, layout, settings)
    calibration_s = time.perf_counter() - start
    session_s = raw.shape[0] / fs

    decoder = SynergyDecoder(calibration)
    preprocessor.reset()
    blocks = [raw[k:k + BLOCK] for k in range(0, raw.shape[0] - BLOCK + 1, BLOCK)]
    position = [0]

    def online_block() -> None:
        block = blocks[position[0] % len(blocks)]
        position[0] += 1
        block_frames, _ = preprocessor.process(block)
        decoder.decode(block_frames)

    block_s = BLOCK / fs
    times = time_calls(online_block, repeats=3000)
    print(summary(f'online block {BLOCK}x192 (band-pass, RMS, decode)', times,
                  target_s=block_s / REAL_TIME_TARGET))
    print(f'   real-time factor (median) {block_s / np.median(times):.0f}x, target > {REAL_TIME_TARGET:.0f}x '
          f'(ratio {block_s / np.median(times) / REAL_TIME_TARGET:.2f})')

    from srl_interfaces.msg import SampleBlock
    message = fill_sample_block(SampleBlock(), blocks[0], fs, 0)
    print(summary('SampleBlock 32x192 -> array (validated)',
                  time_calls(lambda: sample_block_to_array(message, expected_channels=192, expected_rate=fs),
                             repeats=3000)))
    envelope = frames[:1]
    print(summary('decode one envelope frame (pinv 4x192 @ z, eqs. 6.4-6.8)',
                  time_calls(lambda: decoder.decode(envelope), repeats=3000)))
    # Bad-channel spectra while a calibration collects (Welch over 8 s runs of 1 s segments).
    spectra = ChannelSpectra(layout.channels, fs)
    position[0] = 0

    def spectra_block() -> None:
        spectra.add(blocks[position[0] % len(blocks)])
        position[0] += 1

    times = time_calls(spectra_block, repeats=3000)
    print(f'   calibration spectra per {BLOCK}x192 block: mean {np.mean(times) * 1e6:.1f} us '
          f'(Welch amortised; {np.mean(times) / block_s:.2%} of the block\'s duration), '
          f'max {np.max(times) * 1e3:.1f} ms')
    start = time.perf_counter()
    assessment = assess_channels(np.median(frames, axis=0), layout, spectra=spectra.psd())
    print(f'   bad-channel assessment of {layout.describe()}: {(time.perf_counter() - start) * 1e3:.1f} ms, '
          f'flagged {[(f.channel, f.cause) for f in assessment.faults]}')
    print(f'calibration of a {session_s:.0f} s seed-protocol session: {calibration_s:.2f} s '
          f'(target < 10 s, ratio {calibration_s / 10:.2f}); preprocessing it one-shot {preprocess_s:.2f} s '
          f'({session_s / preprocess_s:.0f}x real time); nmf_layers {calibration.settings.nmf_layers}')


if __name__ == '__main__':
    main()
