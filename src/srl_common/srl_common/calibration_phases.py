"""Calibration segments from phase markers, live or from a bag (no rclpy).

A calibration session is a recording plus ``srl_interfaces/CalibrationPhase`` markers
(BEGIN / END of a phase, with an index and repetition). ``PhaseSegments`` turns the markers
of one HMI into closed time intervals and says which phase, if any, a sample time falls in,
so a decoder can label its samples the same way live and offline.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

#: Mirrors srl_interfaces/msg/CalibrationPhase.msg.
EVENT_BEGIN = 0
EVENT_END = 1


@dataclass(frozen=True)
class PhaseKey:
    """Which phase: its name, index (calibration point or DoF) and repetition."""

    phase: str
    index: int = 0
    repetition: int = 0


@dataclass(frozen=True)
class Segment:
    """A closed phase interval ``[begin_ns, end_ns]`` in the sensor time base."""

    key: PhaseKey
    begin_ns: int
    end_ns: int

    def contains(self, stamp_ns: int) -> bool:
        return self.begin_ns <= stamp_ns <= self.end_ns


class PhaseError(ValueError):
    """Markers that do not form valid segments (END without BEGIN, overlapping phases)."""


class PhaseSegments:
    """Collects the phase markers of one HMI into segments."""

    def __init__(self, hmi: str) -> None:
        self.hmi = hmi
        self.segments: list[Segment] = []
        self._open: tuple[PhaseKey, int] | None = None

    @property
    def open_phase(self) -> PhaseKey | None:
        return None if self._open is None else self._open[0]

    def add_marker(self, msg: Any, stamp_ns: int) -> Segment | None:
        """Add one marker (an rclpy or rosbags ``CalibrationPhase``); return a closed segment.

        Markers of other HMIs are ignored. Raises ``PhaseError`` for a BEGIN inside an open
        phase or an END that does not match the open phase.
        """
        if msg.hmi != self.hmi:
            return None
        key = PhaseKey(str(msg.phase), int(msg.index), int(msg.repetition))
        if int(msg.event) == EVENT_BEGIN:
            if self._open is not None:
                raise PhaseError(f'{self.hmi}: phase {key} begins while {self._open[0]} is open')
            self._open = (key, stamp_ns)
            return None
        if self._open is None or self._open[0] != key:
            raise PhaseError(f'{self.hmi}: phase {key} ends but {self.open_phase} is open')
        begin = self._open[1]
        self._open = None
        if stamp_ns < begin:
            raise PhaseError(f'{self.hmi}: phase {key} ends before it begins')
        segment = Segment(key, begin, stamp_ns)
        self.segments.append(segment)
        return segment

    def phase_at(self, stamp_ns: int) -> PhaseKey | None:
        """The phase (closed or still open) that ``stamp_ns`` falls in, or None."""
        if self._open is not None and stamp_ns >= self._open[1]:
            return self._open[0]
        for segment in reversed(self.segments):
            if segment.contains(stamp_ns):
                return segment.key
        return None

    def phases(self) -> set[str]:
        return {segment.key.phase for segment in self.segments}
