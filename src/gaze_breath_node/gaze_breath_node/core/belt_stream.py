"""Belt blocks + baseline phase markers -> the respiration decoder, live and offline (no rclpy).

``core.runner.GazeBreathRunner`` feeds every ``SampleBlock`` and ``CalibrationPhase`` message
through one ``BeltStream``, live (rclpy messages) and offline (rosbags messages): the fields
are read by name.

Sample ``k`` of a block is at ``stamp + k / sample_rate``. A sample belongs to the baseline
when its time lies between a BEGIN and the matching END marker of phase ``baseline`` for HMI
``gaze_breath``; the baseline is computed once samples past the END stamp have been
processed, so an END marker that overtakes belt data does not cut the baseline short.

Time that jumps: a block that starts before the end of the previous one (``time_backwards``)
or more than ``JUMP_TOLERANCE_S`` after it (``time_jump``) is refused, and remembered; when
the next block continues *its* time base (it starts within the tolerance after its end), the
clock has jumped, not glitched once: the stream is reset (``BlockResult.jumped_s`` says by
how much) and decodes on from that block. A single stray block is refused and the stream
goes on; a clock that steps never locks the stream.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gaze_breath_node.core.respiration import (
    BaselineError,
    BaselineStats,
    BreathingOutput,
    RespirationConfig,
    RespirationDecoder,
)
from srl_common.calibration_phases import EVENT_BEGIN, PhaseSegments
from srl_common.conversions import InvalidMessage, sample_block_to_array, stamp_to_nanoseconds

#: Mirror srl_interfaces: SrlCommand.SOURCE_GAZE_BREATH and CalibrationPhase.PHASE_BASELINE.
HMI = 'gaze_breath'
PHASE_BASELINE = 'baseline'
#: A block may start at most this long after the end of the previous one (lost blocks, a
#: paused sensor); later, or earlier than that end, is a time jump (s).
JUMP_TOLERANCE_S = 10.0
#: Belt samples beyond this magnitude are no breathing (any ADC count, volt or strain unit is far
#: below it); they would overflow the filter and leave its state NaN for good.
PLAUSIBLE_MAGNITUDE = 1e12


@dataclass(frozen=True)
class BlockResult:
    """One processed block: decoder output, sample times and baselines it completed."""

    output: BreathingOutput
    times_ns: np.ndarray
    baselines: list[BaselineStats | BaselineError] = field(default_factory=list)
    jumped_s: float | None = None  # the stream was reset: its time base moved by this much
    baseline_abandoned: bool = False  # a baseline recording under way was dropped by the reset

    @property
    def last_ns(self) -> int:
        return int(self.times_ns[-1])


class BeltStream:
    """Validates belt blocks, labels baseline samples and runs the decoder."""

    def __init__(self, config: RespirationConfig, rate_tolerance: float = 0.01) -> None:
        self.config = config
        self.rate_tolerance = rate_tolerance
        self.decoder = RespirationDecoder(config)
        self.phases = PhaseSegments(HMI)
        self._pending: list[tuple[int, int]] = []
        self._begin_ns: int | None = None
        self._next_ns: int | None = None
        self._sequence: int | None = None
        self._stray: tuple[int, int] | None = None  # (first ns, next ns) of the last refused block
        self.lost_blocks = 0
        self.resets = 0
        self._offsets: dict[tuple[int, float], np.ndarray] = {}

    def add_marker(self, msg: Any) -> bool:
        """Add a ``CalibrationPhase`` marker; True if it began or ended a baseline phase.

        Raises ``PhaseError`` for markers that do not form valid segments.
        """
        stamp_ns = stamp_to_nanoseconds(msg.header.stamp)
        segment = self.phases.add_marker(msg, stamp_ns)
        if msg.hmi != HMI or msg.phase != PHASE_BASELINE:
            return False
        if int(msg.event) == EVENT_BEGIN:
            self._begin_ns = stamp_ns
            self.decoder.start_baseline()
        elif segment is not None:
            self._begin_ns = None
            self._pending.append((segment.begin_ns, segment.end_ns))
        return True

    def note_sequence(self, sequence: int) -> int:
        """Record a block's sequence counter; return how many blocks were lost before it."""
        lost = 0 if self._sequence is None else max(int(sequence) - self._sequence - 1, 0)
        self._sequence = int(sequence)
        self.lost_blocks += lost
        return lost

    def restart_timing(self) -> None:
        """Forget the previous block's end: the source's clock restarted."""
        self._next_ns = None

    def process(self, msg: Any) -> BlockResult:
        """Decode one ``SampleBlock``; raises ``InvalidMessage`` (block not used) for empty or
        malformed blocks, NaN, a wrong rate field or time that jumps (see the module docstring)."""
        rate = self.config.sample_rate_hz
        block = sample_block_to_array(msg, expected_channels=1, expected_rate=rate,
                                      rate_tolerance=self.rate_tolerance, finite=False)
        # Both checks from the block's two extremes: every sample is finite exactly when both are
        # (a NaN makes both NaN), and within the limit exactly when both are.
        high, low = float(block.max()), float(block.min())
        if not (math.isfinite(high) and math.isfinite(low)):
            raise InvalidMessage('non_finite', 'sample block contains NaN or infinite samples')
        if not (high <= PLAUSIBLE_MAGNITUDE and low >= -PLAUSIBLE_MAGNITUDE):
            raise InvalidMessage('implausible', (
                f'belt sample of magnitude {float(np.abs(block).max()):.3g} (beyond '
                f'{PLAUSIBLE_MAGNITUDE:g}): not a breathing signal, check the belt and its scaling'))
        period_ns = 1e9 / rate
        first_ns = stamp_to_nanoseconds(msg.header.stamp)
        next_ns = int(first_ns + block.shape[0] * period_ns)
        jumped, abandoned = None, False
        if self._next_ns is not None and not self._continues(first_ns, self._next_ns, period_ns):
            if self._stray is None or not self._continues(first_ns, self._stray[1], period_ns):
                self._stray = (first_ns, next_ns)
                if first_ns < self._next_ns:
                    raise InvalidMessage('time_backwards', (
                        f'belt block at {first_ns} ns starts before the end of the previous one '
                        f'({self._next_ns} ns)'))
                raise InvalidMessage('time_jump', (
                    f'belt block at {first_ns} ns starts {(first_ns - self._next_ns) * 1e-9:.3f} s after the '
                    f'end of the previous one (more than {JUMP_TOLERANCE_S:g} s)'))
            jumped = (self._stray[0] - self._next_ns) * 1e-9
            abandoned = self._reset()
        self._stray = None
        times_ns = first_ns + self._offsets_ns(block.shape[0], period_ns)
        output = self.decoder.process(block[:, 0], self._baseline_mask(times_ns))
        self._next_ns = next_ns
        return BlockResult(output, times_ns, self._finish_baselines(int(times_ns[-1])), jumped, abandoned)

    def _offsets_ns(self, size: int, period_ns: float) -> np.ndarray:
        """``(arange(size) * period_ns).astype(int64)``, kept per block size and rate (read-only)."""
        key = (size, period_ns)
        offsets = self._offsets.get(key)
        if offsets is None:
            offsets = (np.arange(size) * period_ns).astype(np.int64)
            offsets.flags.writeable = False
            self._offsets = {key: offsets}  # one block size and rate at a time
        return offsets

    @staticmethod
    def _continues(first_ns: int, next_ns: int, period_ns: float) -> bool:
        return next_ns - period_ns / 2 <= first_ns <= next_ns + JUMP_TOLERANCE_S * 1e9

    def _reset(self) -> bool:
        """A new time base: drop the baseline under way (its samples' times are no longer
        comparable with its markers) and the decoder's excursion; keep a finished baseline."""
        self.resets += 1
        abandoned = self._begin_ns is not None or bool(self._pending)
        self._begin_ns, self._pending = None, []
        self.decoder.start_baseline()
        self.decoder.reset_stream()
        return abandoned

    def _baseline_mask(self, times_ns: np.ndarray) -> np.ndarray | None:
        intervals = list(self._pending)
        if self._begin_ns is not None:
            intervals.append((self._begin_ns, np.iinfo(np.int64).max))
        if not intervals:
            return None
        mask = np.zeros(times_ns.size, dtype=bool)
        for begin, end in intervals:
            mask |= (times_ns >= begin) & (times_ns <= end)
        return mask

    def _finish_baselines(self, last_ns: int) -> list[BaselineStats | BaselineError]:
        finished: list[BaselineStats | BaselineError] = []
        while self._pending and self._pending[0][1] <= last_ns:
            self._pending.pop(0)
            try:
                finished.append(self.decoder.finish_baseline())
            except BaselineError as error:
                finished.append(error)
        return finished
