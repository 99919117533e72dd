"""A calibration session being recorded: envelope frames, their times and phase markers.

The same object collects live (the node) and offline (frames computed from a bag): frames
are labelled by the closed phase segments only when the calibration is computed, so markers
may arrive before or after the samples they mark (no rclpy). With a sample rate it also
accumulates the raw samples' Welch spectra (``channel_quality.ChannelSpectra``), with which
bad-channel detection finds line noise and tells gain faults from noise.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from emg_node.core.channel_quality import ChannelSpectra
from emg_node.core.preprocessing import EmgPreprocessor, GridLayout, PreprocessingSettings
from emg_node.core.synergies import (
    CalibrationError,
    CalibrationSettings,
    EmgCalibration,
    calibrate,
    label_frames,
)
from srl_common.calibration_phases import PhaseSegments
from srl_common.compiled import kernel

HMI = 'emg'


@kernel
def _frame_stamps(block_stamp_ns: int, block_start_sample: int, frame_end_samples: np.ndarray,
                  period_ns: float, stamps: np.ndarray) -> None:
    for i in range(frame_end_samples.size):
        offset = frame_end_samples[i] - 1 - block_start_sample
        stamps[i] = block_stamp_ns + np.int64(np.rint(offset * period_ns))


def frame_stamps_ns(block_stamp_ns: int, block_start_sample: int, frame_end_samples: np.ndarray,
                    sample_rate_hz: float) -> np.ndarray:
    """Time of the newest sample of each frame; ``block_stamp_ns`` is the block's first sample:
    t_k = t_0 + round((end_k - 1 - start) * 1e9 / fs) ns, rounded half to even (``np.round``),
    in int64 (compiled: numpy's per-call cost is what the 4 frames of a block spend)."""
    ends = np.ascontiguousarray(frame_end_samples, dtype=np.int64)
    stamps = np.empty(ends.shape, dtype=np.int64)
    _frame_stamps(int(block_stamp_ns), int(block_start_sample), ends.reshape(-1), 1e9 / sample_rate_hz,
                  stamps.reshape(-1))
    return stamps


class EnvelopeStream:
    """Raw blocks with their first-sample stamps in, envelope frames with stamps out."""

    def __init__(self, layout: GridLayout, preprocessing: PreprocessingSettings) -> None:
        self.preprocessor = EmgPreprocessor(layout, preprocessing)
        self.sample_rate_hz = preprocessing.sample_rate_hz
        # Compiled (or loaded from numba's cache) here, not at the first block.
        frame_stamps_ns(0, 0, np.zeros(0, dtype=np.int64), self.sample_rate_hz)

    def reset(self) -> None:
        self.preprocessor.reset()

    def push(self, block: np.ndarray, stamp_ns: int) -> tuple[np.ndarray, np.ndarray]:
        """Frames (``F x C``) completed by ``block`` and the time of each one's newest sample."""
        start_sample = self.preprocessor.envelope.samples_seen
        frames, ends = self.preprocessor.process(block)
        return frames, frame_stamps_ns(stamp_ns, start_sample, ends, self.sample_rate_hz)


class CalibrationSession:
    """Frames (``T x C``) with stamps, and the markers of the ``emg`` HMI, up to ``max_frames``."""

    def __init__(self, channels: int, max_frames: int, label: str = '',
                 sample_rate_hz: float | None = None) -> None:
        self.channels, self.max_frames, self.label = channels, int(max_frames), label
        self.spectra = None if sample_rate_hz is None else ChannelSpectra(channels, sample_rate_hz)
        self.segments = PhaseSegments(HMI)
        self._frames: list[np.ndarray] = []
        self._stamps: list[np.ndarray] = []
        self.frame_count = 0

    @property
    def full(self) -> bool:
        return self.frame_count >= self.max_frames

    def add_frames(self, frames: np.ndarray, stamps_ns: np.ndarray) -> bool:
        """Keep frames while there is room; False once the session is full."""
        room = self.max_frames - self.frame_count
        if room <= 0:
            return False
        self._frames.append(np.array(frames[:room]))
        self._stamps.append(np.asarray(stamps_ns[:room], dtype=np.int64))
        self.frame_count += min(room, frames.shape[0])
        return frames.shape[0] <= room

    def add_samples(self, block: np.ndarray) -> None:
        """Raw samples (``S x C`` volts) for the spectra, while the session has room."""
        if self.spectra is not None and not self.full:
            self.spectra.add(block)

    def add_marker(self, msg: Any, stamp_ns: int) -> None:
        """Raises ``PhaseError`` for markers that do not pair up."""
        self.segments.add_marker(msg, stamp_ns)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        if not self._frames:
            return np.empty((0, self.channels)), np.empty(0, dtype=np.int64)
        return np.vstack(self._frames), np.concatenate(self._stamps)

    def summary(self, frame_rate_hz: float) -> dict[str, Any]:
        phases = Counter(segment.key.phase for segment in self.segments.segments)
        return {'frames': self.frame_count, 'seconds': round(self.frame_count / frame_rate_hz, 3),
                'phases': dict(phases), 'open_phase': str(self.segments.open_phase or '')}

    def compute(self, layout: GridLayout, preprocessing: PreprocessingSettings,
                settings: CalibrationSettings) -> EmgCalibration:
        frames, stamps = self.arrays()
        if frames.shape[0] == 0:
            raise CalibrationError('no envelope frames were collected: start the calibration '
                                   '(StartCalibration or phase markers) while EMG is streaming')
        phases, indices = label_frames(stamps, self.segments.segments)
        spectra = None if self.spectra is None else self.spectra.psd()
        return calibrate(frames, phases, indices, layout, preprocessing, settings, self.label, spectra)
