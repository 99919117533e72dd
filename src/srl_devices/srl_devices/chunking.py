"""Cut a stream of stamped samples into blocks of ``chunk_size`` (no rclpy).

A block never spans a dropout: the samples before a gap go out as a shorter block and the
block sequence skips one number, which is how SampleBlock tells its consumers about a drop.
Block stamps (first sample) are strictly increasing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Block:
    samples: np.ndarray   # S x C
    stamp_ns: int         # first sample
    sequence: int


class Chunker:
    def __init__(self, chunk_size: int, channel_count: int) -> None:
        self.chunk_size = chunk_size
        self._samples = np.empty((0, channel_count))
        self._stamps = np.empty(0, dtype=np.int64)
        self.sequence = 0
        self._last_stamp: int | None = None

    def _emit(self, count: int) -> Block:
        samples, stamp = self._samples[:count].copy(), int(self._stamps[0])
        self._samples, self._stamps = self._samples[count:], self._stamps[count:]
        if self._last_stamp is not None and stamp <= self._last_stamp:
            stamp = self._last_stamp + 1
        self._last_stamp = stamp
        block = Block(samples, stamp, self.sequence)
        self.sequence += 1
        return block

    def add(self, samples: np.ndarray, stamps_ns: np.ndarray, gaps: np.ndarray) -> list[Block]:
        """Append S x C ``samples``; ``gaps`` are the indices that follow a dropout."""
        blocks = []
        start = 0
        for gap in [*gaps.tolist(), len(stamps_ns)]:
            self._samples = np.concatenate([self._samples, samples[start:gap]])
            self._stamps = np.concatenate([self._stamps, stamps_ns[start:gap]])
            start = gap
            while len(self._stamps) >= self.chunk_size:
                blocks.append(self._emit(self.chunk_size))
            if gap < len(stamps_ns):
                if len(self._stamps):
                    blocks.append(self._emit(len(self._stamps)))
                self.sequence += 1  # the gap
        return blocks

    def gap(self) -> list[Block]:
        """The stream was lost: flush what is buffered and mark the drop in the sequence."""
        blocks = [self._emit(len(self._stamps))] if len(self._stamps) else []
        self.sequence += 1
        return blocks
