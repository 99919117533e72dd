"""An LSL stream as chunks of samples with ROS-time stamps, dropouts and rate drift (no rclpy).

``LslSource.poll(ros_now)`` finds the stream (a continuous resolver, never blocking), checks
it against the expected channel count and nominal rate, pulls what arrived and returns it.
Timestamps: liblsl's clock-sync post-processing maps the outlet's timestamps into this
machine's LSL clock (``local_clock()``, monotonic seconds); ROS time is then
t_ros = t_lsl + (ros_now - local_clock()) with the offset measured at each pull.
A stream that sends nothing for ``stream_timeout`` is reported; a lost outlet (LostError)
or a quiet one for which a newer outlet appeared is dropped and the stream resolved again,
so an outlet that restarts (a new uid) is picked up.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass, field

import numpy as np
import pylsl
from pylsl.util import LostError


class StreamMismatch(ValueError):
    """The resolved stream is not the one the parameters describe."""


@dataclass(frozen=True)
class StreamSpec:
    name: str
    type: str
    channel_count: int
    nominal_rate: float          # Hz
    rate_tolerance: float = 0.02  # relative
    stream_timeout: float = 1.0   # s without samples -> lost, resolve again
    max_chunk: int = 4096         # samples per pull
    dropout_tolerance: float = 0.01  # s a sample step may exceed 1 / nominal_rate (push jitter)

    def predicate(self) -> str:
        terms = [f"{key}='{value}'" for key, value in (('name', self.name), ('type', self.type)) if value]
        return ' and '.join(terms)

    def check(self, info: pylsl.StreamInfo) -> None:
        label = f"LSL stream '{info.name()}' (type '{info.type()}', source '{info.source_id()}')"
        if info.channel_count() != self.channel_count:
            raise StreamMismatch(f'{label} has {info.channel_count()} channels but channel_count is '
                                 f'{self.channel_count}: set channel_count or resolve another stream')
        rate = info.nominal_srate()
        if abs(rate - self.nominal_rate) > self.rate_tolerance * self.nominal_rate:
            raise StreamMismatch(f'{label} has nominal rate {rate} Hz but nominal_rate is {self.nominal_rate}'
                                 f' Hz (tolerance {self.rate_tolerance:.0%}): set nominal_rate')


@dataclass
class Chunk:
    """S x C samples (float64) and their ROS times in ns (S,)."""

    samples: np.ndarray
    stamps_ns: np.ndarray


@dataclass
class SourceStatus:
    connected: bool = False
    stalled: bool = False           # connected, but no samples for stream_timeout
    connections: int = 0
    samples: int = 0
    dropouts: int = 0
    samples_lost: int = 0
    measured_rate: float = float('nan')
    drift: float = 0.0              # measured / nominal - 1
    mismatch: str = ''
    events: list[str] = field(default_factory=list)


class LslSource:
    """Resolve, check, pull; ``status`` holds what diagnostics report."""

    def __init__(self, spec: StreamSpec, drift_window: float = 2.0) -> None:
        self.spec = spec
        self.status = SourceStatus()
        self.drift_window = drift_window
        self._resolver = pylsl.ContinuousResolver(pred=spec.predicate(),
                                                 forget_after=max(spec.stream_timeout, 0.5))
        self._inlet: pylsl.StreamInlet | None = None
        self._uid = ''
        self._created_at = 0.0
        self._refused: set[str] = set()
        self._dropped: set[str] = set()
        self._last_sample_local: float | None = None
        self._last_ts: float | None = None
        self._last_data_at = 0.0
        self._window: collections.deque[tuple[float, int]] = collections.deque()

    def _connect(self) -> None:
        candidates = [info for info in self._resolver.results()
                      if info.uid() not in self._dropped and info.uid() not in self._refused]
        if not candidates:
            return
        info = max(candidates, key=lambda i: i.created_at())
        try:
            self.spec.check(info)
        except StreamMismatch as error:
            self._refused.add(info.uid())
            self.status.mismatch = str(error)
            self.status.events.append('mismatch')
            return
        self.status.mismatch = ''
        self._inlet = pylsl.StreamInlet(info, max_buflen=10,  # s of samples liblsl keeps if we fall behind
                                        recover=False, as_numpy=True,
                                        processing_flags=pylsl.proc_clocksync | pylsl.proc_monotonize)
        self._uid, self._created_at = info.uid(), info.created_at()
        self._last_data_at = pylsl.local_clock()
        self._last_ts = None
        self._window.clear()
        self.status.connected = True
        self.status.connections += 1
        self.status.events.append('connected')

    def _stalled(self) -> None:
        """No samples for stream_timeout: reported once; the inlet is kept unless a newer
        outlet of the same stream appeared."""
        if not self.status.stalled:
            self.status.stalled = True
            self.status.events.append('stalled')
        # A gone outlet raises LostError on pull; a quiet one is replaced only by a newer outlet
        # (the resolver's list flickers between its waves, so absence from it proves nothing).
        if any(i.uid() != self._uid and i.uid() not in self._refused and i.created_at() > self._created_at
               for i in self._resolver.results()):
            self._drop('replaced')

    def _drop(self, reason: str) -> None:
        if self._inlet is not None:
            self._inlet.close_stream()
        self._inlet = None
        self._dropped.add(self._uid)
        self.status.connected = False
        self.status.stalled = False
        self.status.events.append(reason)

    def poll(self, ros_now_ns: int) -> Chunk | None:
        """Samples that arrived since the last call, or None."""
        if self._inlet is None:
            self._connect()
            if self._inlet is None:
                return None
        try:
            samples, timestamps = self._inlet.pull_chunk(timeout=0.0, max_samples=self.spec.max_chunk)
        except LostError:
            self._drop('lost')
            return None
        local_now = pylsl.local_clock()
        if len(timestamps) == 0:
            if local_now - self._last_data_at > self.spec.stream_timeout:
                self._stalled()
            return None
        if self.status.stalled:
            self.status.stalled = False
            self.status.events.append('resumed')
        self._last_data_at = local_now
        timestamps = np.asarray(timestamps, dtype=np.float64)
        self._account(timestamps)
        offset_ns = ros_now_ns - round(local_now * 1e9)
        stamps = np.round(timestamps * 1e9).astype(np.int64) + offset_ns
        return Chunk(np.asarray(samples, dtype=np.float64).reshape(len(timestamps), -1), stamps)

    def _account(self, timestamps: np.ndarray) -> None:
        """Dropouts: a step between samples above 1 / nominal_rate + dropout_tolerance.
        Drift: measured rate (samples over timestamp span of the last drift_window s) / nominal - 1."""
        period = 1.0 / self.spec.nominal_rate
        steps = np.diff(timestamps) if self._last_ts is None else np.diff(timestamps, prepend=self._last_ts)
        gaps = steps[steps > period + self.spec.dropout_tolerance]
        lost = int(np.sum(np.round(gaps / period) - 1))
        # Sample index counting the samples lost, so a dropout is not mistaken for a slow rate.
        first = self.status.samples + self.status.samples_lost
        self.status.dropouts += int(gaps.size)
        self.status.samples_lost += lost
        self._last_ts = float(timestamps[-1])
        self.status.samples += len(timestamps)
        window = self._window
        window.append((float(timestamps[0]), first))
        window.append((float(timestamps[-1]), first + len(timestamps) - 1 + lost))
        while len(window) > 2 and window[-1][0] - window[2][0] >= self.drift_window:
            window.popleft()
        span = window[-1][0] - window[0][0]
        if span >= 0.5 * self.drift_window:
            self.status.measured_rate = (window[-1][1] - window[0][1]) / span
            self.status.drift = self.status.measured_rate / self.spec.nominal_rate - 1.0

    def gap_before(self, stamps_ns: np.ndarray) -> np.ndarray:
        """Indices i where sample i follows a dropout (used to split blocks)."""
        limit_ns = (1.0 / self.spec.nominal_rate + self.spec.dropout_tolerance) * 1e9
        return np.flatnonzero(np.diff(stamps_ns) > limit_ns) + 1

    def close(self) -> None:
        if self._inlet is not None:
            self._inlet.close_stream()
        self._inlet = None
