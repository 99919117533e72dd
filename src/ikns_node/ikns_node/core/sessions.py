"""Calibration sessions: samples collected live or from a bag, labelled by phase markers.

Samples and markers may arrive in any order (two topics), so samples are buffered with
their stamps and labelled only when the calibration is computed. The same code runs in
the node and offline over a recording (``PhaseSegments`` from srl_common).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ikns_node.core.calibration import CalibrationError, CalibrationSettings, IknsCalibration, calibrate
from ikns_node.core.ekns import EknsCalibration, EknsCalibrationError, calibrate_ekns
from srl_common.calibration_phases import PhaseSegments, Segment

PHASE_POINT = 'point'
PHASE_MAX_DORSIFLEXION = 'max_dorsiflexion'


@dataclass
class SampleBuffer:
    """Growable rows of float64 samples with integer nanosecond stamps."""

    width: int
    capacity: int = 100_000
    stamps: list[int] = field(default_factory=list)
    rows: list[np.ndarray] = field(default_factory=list)

    def append(self, stamp_ns: int, row: np.ndarray) -> bool:
        """Store one sample; False (not stored) when the buffer is full."""
        if len(self.rows) >= self.capacity:
            return False
        self.stamps.append(int(stamp_ns))
        self.rows.append(np.asarray(row, dtype=float))
        return True

    def __len__(self) -> int:
        return len(self.rows)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        if not self.rows:
            return np.empty(0, dtype=np.int64), np.empty((0, self.width))
        return np.array(self.stamps, dtype=np.int64), np.vstack(self.rows)

    def clear(self) -> None:
        self.stamps.clear()
        self.rows.clear()


def _in_segments(stamps: np.ndarray, segments: list[Segment]) -> list[np.ndarray]:
    return [(stamps >= s.begin_ns) & (stamps <= s.end_ns) for s in segments]


class IknsSession:
    """IKNS samples [q, q-dot, p] (J + J + 3 columns) and the 'point' phase markers."""

    def __init__(self, joint_names: tuple[str, ...], capacity: int = 100_000) -> None:
        self.joint_names = joint_names
        self.phases = PhaseSegments('ikns')
        self.samples = SampleBuffer(2 * len(joint_names) + 3, capacity)

    def add(self, stamp_ns: int, q: np.ndarray, qdot: np.ndarray, hand: np.ndarray) -> bool:
        return self.samples.append(stamp_ns, np.concatenate([q, qdot, hand]))

    def point_segments(self) -> list[Segment]:
        return [s for s in self.phases.segments if s.key.phase == PHASE_POINT]

    def points_recorded(self) -> int:
        return len({s.key.index for s in self.point_segments()})

    def compute(self, settings: CalibrationSettings, arm_parameters: dict, source: str) -> IknsCalibration:
        """Calibrate from the samples inside 'point' phases (all samples if no phase closed)."""
        stamps, rows = self.samples.arrays()
        segments = self.point_segments()
        if segments:
            selected = np.logical_or.reduce(_in_segments(stamps, segments))
            rows = rows[selected]
        j = len(self.joint_names)
        if len(rows) == 0:
            raise CalibrationError(
                'no calibration samples were collected: call StartCalibration (or replay a '
                'session with phase markers) while human/joint_states is published')
        return calibrate(rows[:, :j], rows[:, j:2 * j], rows[:, 2 * j:], self.joint_names, settings,
                         arm_parameters=arm_parameters, source=source)


class EknsSession:
    """Foot angle samples and the 'max_dorsiflexion' phase markers."""

    def __init__(self, joint_name: str, capacity: int = 100_000) -> None:
        self.joint_name = joint_name
        self.phases = PhaseSegments('ekns')
        self.samples = SampleBuffer(1, capacity)

    def add(self, stamp_ns: int, theta: float) -> bool:
        return self.samples.append(stamp_ns, np.array([theta]))

    def repetition_segments(self) -> list[Segment]:
        return [s for s in self.phases.segments if s.key.phase == PHASE_MAX_DORSIFLEXION]

    def points_recorded(self) -> int:
        return len({s.key.repetition for s in self.repetition_segments()})

    def compute(self, repetitions: int, source: str) -> EknsCalibration:
        stamps, rows = self.samples.arrays()
        segments = self.repetition_segments()
        if not segments:
            raise EknsCalibrationError(
                'no max_dorsiflexion phase was recorded: mark each of the repetitions with '
                "'srl/calibration/phase' (hmi 'ekns', phase 'max_dorsiflexion') markers")
        samples = [rows[mask, 0] for mask in _in_segments(stamps, segments)]
        return calibrate_ekns(samples, self.joint_name, required=repetitions, source=source)
