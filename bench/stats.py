"""Timing helpers shared by the benchmarks: repeat a call, report median and p99."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def time_calls(function: Callable[[], object], repeats: int, warmup: int = 10) -> np.ndarray:
    """Seconds per call of ``function`` over ``repeats`` calls after ``warmup`` calls."""
    for _ in range(warmup):
        function()
    times = np.empty(repeats)
    for i in range(repeats):
        start = time.perf_counter()
        function()
        times[i] = time.perf_counter() - start
    return times


def summary(label: str, seconds: np.ndarray, target_s: float | None = None) -> str:
    """One line: median and p99 in microseconds, and the ratio of the median to a target."""
    median, p99 = np.median(seconds), np.percentile(seconds, 99)
    line = f'{label:<48} median {median * 1e6:10.1f} us   p99 {p99 * 1e6:10.1f} us'
    if target_s is not None:
        line += f'   target {target_s * 1e6:.0f} us (median/target {median / target_s:.3f})'
    return line
