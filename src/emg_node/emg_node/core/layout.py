"""Electrode layouts as channel maps: any grid shape, neighbours per grid (no rclpy).

Seed 001, section 6.3 records 3 grids of 8 x 8 electrodes; other experiments use other
grids (13 x 5 with one empty corner, 8 x 4, ...). A grid (``ElectrodeGrid``) is a table of
its positions, rows x columns as the electrodes lie on the skin, holding the number of the
channel each electrode feeds within its grid (0-based: the adapter's channel 1 is 0), or -1
where the grid has no electrode. A layout (``GridLayout``) lists the grids in the order
their channels arrive: grid g's channels follow all channels of grids 0..g-1 (grid-major),
so grids of different shapes share one stream. The neighbours of an electrode are the
electrodes of the same grid at the 8 positions around it (fewer at an edge or next to an
empty position); bad-channel detection compares a channel with its neighbours only.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

#: The 8 positions around an electrode (row, column offsets).
NEIGHBOUR_OFFSETS = tuple((dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if (dr, dc) != (0, 0))
#: A position without an electrode.
EMPTY = -1


class LayoutError(ValueError):
    """A grid table or layout that does not describe electrodes; the message says what to fix."""


@dataclass(frozen=True)
class ElectrodeGrid:
    """One electrode grid: ``channels[row][col]`` is the grid channel at that position or -1.

    Equality compares the tables only (two grids with the same channel map are the same
    layout whatever they are called); ``name`` and ``pitch_mm`` describe the grid.
    """

    channels: tuple[tuple[int, ...], ...]
    name: str = field(default='', compare=False)
    pitch_mm: float = field(default=0.0, compare=False)

    def __post_init__(self) -> None:
        try:
            table = np.array(self.channels, dtype=float)
        except (TypeError, ValueError):
            raise LayoutError(f'grid {self.name!r}: the channel table must be rows of equal length') from None
        if table.ndim != 2 or table.size == 0:
            raise LayoutError(f'grid {self.name!r}: the channel table must be rows x columns of channel '
                              f'numbers, got shape {table.shape}')
        if not np.all(table == np.round(table)):
            raise LayoutError(f'grid {self.name!r}: channel numbers must be whole numbers')
        table = table.astype(int)
        numbers = np.sort(table[table != EMPTY])
        if numbers.size == 0 or not np.array_equal(numbers, np.arange(numbers.size)):
            raise LayoutError(f'grid {self.name!r}: the table must hold each channel 0..n-1 exactly once '
                              f'(and -1 where there is no electrode), got {numbers.tolist()}')
        object.__setattr__(self, 'channels', tuple(tuple(int(v) for v in row) for row in table))
        object.__setattr__(self, 'pitch_mm', float(self.pitch_mm))

    @classmethod
    def uniform(cls, rows: int, cols: int, name: str = '') -> ElectrodeGrid:
        """A full rows x cols grid numbered row by row."""
        if rows < 1 or cols < 1:
            raise LayoutError(f'a grid needs at least one row and one column, got {rows}x{cols}')
        table = tuple(tuple(range(r * cols, (r + 1) * cols)) for r in range(rows))
        return cls(table, name or f'{rows}x{cols}')

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.channels), len(self.channels[0])

    @property
    def electrode_count(self) -> int:
        return sum(v != EMPTY for row in self.channels for v in row)

    def positions(self) -> np.ndarray:
        """(row, col) of each grid channel, (n, 2)."""
        table = np.array(self.channels)
        out = np.empty((self.electrode_count, 2), dtype=int)
        rows, cols = np.nonzero(table != EMPTY)
        out[table[rows, cols]] = np.column_stack([rows, cols])
        return out

    def as_dict(self) -> dict[str, Any]:
        return {'name': self.name, 'pitch_mm': self.pitch_mm,
                'channels': [list(row) for row in self.channels]}

    def describe(self) -> str:
        rows, cols = self.shape
        return f'{self.name or "grid"} ({rows}x{cols}, {self.electrode_count} electrodes)'


def _grid(entry: ElectrodeGrid | str | Mapping[str, Any]) -> ElectrodeGrid:
    if isinstance(entry, ElectrodeGrid):
        return entry
    if isinstance(entry, str):
        from emg_node.core.electrode_grids import grid_by_name  # the preset tables import this module
        return grid_by_name(entry)
    if isinstance(entry, Mapping):
        return ElectrodeGrid(channels=entry['channels'], name=str(entry.get('name', '')),
                             pitch_mm=float(entry.get('pitch_mm', 0.0)))
    raise LayoutError(f'{entry!r} is not an electrode grid')


#: Seed 001, section 6.3: three GR10MM0808 grids (8 x 8, 10 mm).
DEFAULT_GRIDS = ('GR10MM0808', 'GR10MM0808', 'GR10MM0808')


@dataclass(frozen=True)
class GridLayout:
    """The grids of a recording in channel order; channel c of the stream is on one grid.

    ``grids`` holds ``ElectrodeGrid`` objects, preset names (``electrode_grids.PRESETS``),
    ``'ROWSxCOLS'`` (full, row by row) or ``as_dict`` mappings. ``GridLayout(**layout.as_dict())``
    rebuilds a layout (calibration files store it that way).
    """

    grids: tuple[ElectrodeGrid, ...] = DEFAULT_GRIDS

    def __post_init__(self) -> None:
        if isinstance(self.grids, (str, ElectrodeGrid, Mapping)) or not isinstance(self.grids, Sequence):
            raise LayoutError(f'grids must be a list of grids, got {self.grids!r}')
        if not self.grids:
            raise LayoutError('a layout needs at least one electrode grid')
        object.__setattr__(self, 'grids', tuple(_grid(entry) for entry in self.grids))

    @cached_property
    def _offsets(self) -> np.ndarray:
        return np.concatenate([[0], np.cumsum([g.electrode_count for g in self.grids])])

    @property
    def channels(self) -> int:
        return int(self._offsets[-1])

    @property
    def grid_count(self) -> int:
        return len(self.grids)

    @cached_property
    def grid_of_channel(self) -> np.ndarray:
        """Grid index of every stream channel (C,)."""
        return np.repeat(np.arange(self.grid_count), np.diff(self._offsets))

    @cached_property
    def positions(self) -> np.ndarray:
        """(row, col) of every stream channel on its grid, (C, 2)."""
        return np.vstack([g.positions() for g in self.grids])

    @cached_property
    def neighbours(self) -> np.ndarray:
        """(C, 8) stream channels at the 8 positions around each one on its grid; -1 where none."""
        out = np.full((self.channels, len(NEIGHBOUR_OFFSETS)), EMPTY, dtype=int)
        for grid, offset in zip(self.grids, self._offsets[:-1], strict=True):
            here = np.array(grid.channels)
            table = np.pad(here, 1, constant_values=EMPTY)
            rows, cols = grid.shape
            for k, (dr, dc) in enumerate(NEIGHBOUR_OFFSETS):
                shifted = table[1 + dr:1 + dr + rows, 1 + dc:1 + dc + cols]
                present = (here != EMPTY) & (shifted != EMPTY)
                out[offset + here[present], k] = offset + shifted[present]
        return out

    def neighbours_of(self, channel: int) -> list[int]:
        """The neighbours of stream channel ``channel``, ascending."""
        return sorted(int(n) for n in self.neighbours[channel] if n != EMPTY)

    def channel_label(self, channel: int) -> str:
        """Where a stream channel is, in words (for logs and diagnostics)."""
        grid = int(self.grid_of_channel[channel])
        row, col = (int(v) for v in self.positions[channel])
        name = self.grids[grid].name
        return f'channel {channel} (grid {grid}{" " + name if name else ""}, row {row}, col {col})'

    def as_dict(self) -> dict[str, Any]:
        return {'grids': [grid.as_dict() for grid in self.grids]}

    def describe(self) -> str:
        names = [g.name or 'x'.join(map(str, g.shape)) for g in self.grids]
        counts: dict[str, int] = {}
        for name in names:
            counts[name] = counts.get(name, 0) + 1
        parts = ', '.join(f'{count} x {name}' for name, count in counts.items())
        return f'{self.grid_count} grid(s) ({parts}) = {self.channels} channels'
