"""Respiration pipeline throughput and per-chunk latency (issue #4: > 1000x real time at 512 Hz)."""

from __future__ import annotations

import time

import numpy as np
from stats import summary, time_calls

from gaze_breath_node.core.respiration import RespirationConfig, RespirationDecoder

FS = 512.0
TARGET_RATIO = 1000.0


def belt_signal(seconds: float) -> np.ndarray:
    t = np.arange(int(seconds * FS)) / FS
    rng = np.random.default_rng(0)
    return 5.0 + np.sin(2 * np.pi * 0.25 * t) + 0.02 * rng.standard_normal(t.size)


def calibrated_decoder(config: RespirationConfig) -> RespirationDecoder:
    decoder = RespirationDecoder(config)
    baseline = belt_signal(10.0)
    decoder.process(baseline, np.ones(baseline.size, dtype=bool))
    decoder.finish_baseline()
    return decoder


def main() -> None:
    signal = belt_signal(600.0)
    for chunk, label in ((32, 'default'), (32, 'hysteresis+min duration'), (256, 'default')):
        config = RespirationConfig() if label == 'default' else RespirationConfig(
            hysteresis=0.3, min_state_duration_s=0.2)
        decoder = calibrated_decoder(config)
        chunks = [signal[i:i + chunk] for i in range(0, signal.size - chunk + 1, chunk)]
        start = time.perf_counter()
        for part in chunks:
            decoder.process(part)
        elapsed = time.perf_counter() - start
        samples_per_s = len(chunks) * chunk / elapsed
        ratio = samples_per_s / FS
        print(f'respiration {label}, {chunk}-sample chunks: {samples_per_s:,.0f} samples/s = '
              f'{ratio:,.0f}x real time at 512 Hz (target {TARGET_RATIO:.0f}x, '
              f'ratio to target {ratio / TARGET_RATIO:.2f})')
        iterator = iter(chunks * 2)
        repeats = min(5000, len(chunks))
        times = time_calls(lambda it=iterator, d=decoder: d.process(next(it)), repeats=repeats)
        print('   ' + summary(f'per {chunk}-sample chunk ({label})', times, target_s=chunk / FS / TARGET_RATIO))


if __name__ == '__main__':
    main()
