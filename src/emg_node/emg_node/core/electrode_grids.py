"""Named electrode grids of OT Bioelettronica, as channel tables (no rclpy).

Each preset is a table of positions (rows x columns, as printed in the source below) holding
the 0-based grid channel wired to that position (the adapter's channel 1 is 0), -1 where
the grid has no electrode. Neighbours do not depend on how the grid is turned on the skin
(a 180 degree turn maps neighbours to neighbours), so one orientation is stored.

Source of the channel orders: the electrode sorting tables of openhdemg
(``openhdemg.library.electrodes.sort_rawemg``, orientation 0, for OTBiolab+ recordings),
transcribed as data. They are NOT checked against OT Bioelettronica's datasheets, which were
not available here: when the vendor's order differs (another adapter, another software),
give the right table in a YAML file (``electrode_grid_file``; ``config/electrode_grids.yaml``
is a copy of these presets to edit) and it replaces the preset of the same name.

- GR08MM1305, GR04MM1305: 13 x 5 positions, 8 / 4 mm, 64 electrodes, the corner at row 12,
  column 4 empty; channel 0 at row 11, column 4, the numbering snaking up column 4, down
  column 3, up column 2, down column 1 and up column 0 (channel 63 at row 0, column 0).
- GR10MM0808 (the seed's grid), HD10MM0808: 8 x 8, 10 mm; channel k at row k % 8, column
  7 - k // 8.
- HD08MM1305, HD04MM1305: 13 x 5, the corner at row 12, column 0 empty; every column
  numbered upwards, column 0 first.
- HD10MM0804, HD05MM0804: 8 x 4, 10 / 5 mm.

``'ROWSxCOLS'`` (e.g. ``'13x5'``) is a full grid numbered row by row, for grids of other
makes.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import yaml

from emg_node.core.layout import ElectrodeGrid, GridLayout, LayoutError

PRESETS: dict[str, ElectrodeGrid] = {
    'GR08MM1305': ElectrodeGrid((
        ( 63,  38,  37,  12,  11),
        ( 62,  39,  36,  13,  10),
        ( 61,  40,  35,  14,   9),
        ( 60,  41,  34,  15,   8),
        ( 59,  42,  33,  16,   7),
        ( 58,  43,  32,  17,   6),
        ( 57,  44,  31,  18,   5),
        ( 56,  45,  30,  19,   4),
        ( 55,  46,  29,  20,   3),
        ( 54,  47,  28,  21,   2),
        ( 53,  48,  27,  22,   1),
        ( 52,  49,  26,  23,   0),
        ( 51,  50,  25,  24,  -1),
    ), 'GR08MM1305', 8.0),
    'GR04MM1305': ElectrodeGrid((
        ( 63,  38,  37,  12,  11),
        ( 62,  39,  36,  13,  10),
        ( 61,  40,  35,  14,   9),
        ( 60,  41,  34,  15,   8),
        ( 59,  42,  33,  16,   7),
        ( 58,  43,  32,  17,   6),
        ( 57,  44,  31,  18,   5),
        ( 56,  45,  30,  19,   4),
        ( 55,  46,  29,  20,   3),
        ( 54,  47,  28,  21,   2),
        ( 53,  48,  27,  22,   1),
        ( 52,  49,  26,  23,   0),
        ( 51,  50,  25,  24,  -1),
    ), 'GR04MM1305', 4.0),
    'GR10MM0808': ElectrodeGrid((
        ( 56,  48,  40,  32,  24,  16,   8,   0),
        ( 57,  49,  41,  33,  25,  17,   9,   1),
        ( 58,  50,  42,  34,  26,  18,  10,   2),
        ( 59,  51,  43,  35,  27,  19,  11,   3),
        ( 60,  52,  44,  36,  28,  20,  12,   4),
        ( 61,  53,  45,  37,  29,  21,  13,   5),
        ( 62,  54,  46,  38,  30,  22,  14,   6),
        ( 63,  55,  47,  39,  31,  23,  15,   7),
    ), 'GR10MM0808', 10.0),
    'HD08MM1305': ElectrodeGrid((
        ( 11,  24,  37,  50,  63),
        ( 10,  23,  36,  49,  62),
        (  9,  22,  35,  48,  61),
        (  8,  21,  34,  47,  60),
        (  7,  20,  33,  46,  59),
        (  6,  19,  32,  45,  58),
        (  5,  18,  31,  44,  57),
        (  4,  17,  30,  43,  56),
        (  3,  16,  29,  42,  55),
        (  2,  15,  28,  41,  54),
        (  1,  14,  27,  40,  53),
        (  0,  13,  26,  39,  52),
        ( -1,  12,  25,  38,  51),
    ), 'HD08MM1305', 8.0),
    'HD04MM1305': ElectrodeGrid((
        ( 11,  24,  37,  50,  63),
        ( 10,  23,  36,  49,  62),
        (  9,  22,  35,  48,  61),
        (  8,  21,  34,  47,  60),
        (  7,  20,  33,  46,  59),
        (  6,  19,  32,  45,  58),
        (  5,  18,  31,  44,  57),
        (  4,  17,  30,  43,  56),
        (  3,  16,  29,  42,  55),
        (  2,  15,  28,  41,  54),
        (  1,  14,  27,  40,  53),
        (  0,  13,  26,  39,  52),
        ( -1,  12,  25,  38,  51),
    ), 'HD04MM1305', 4.0),
    'HD10MM0808': ElectrodeGrid((
        ( 56,  48,  40,  32,  24,  16,   8,   0),
        ( 57,  49,  41,  33,  25,  17,   9,   1),
        ( 58,  50,  42,  34,  26,  18,  10,   2),
        ( 59,  51,  43,  35,  27,  19,  11,   3),
        ( 60,  52,  44,  36,  28,  20,  12,   4),
        ( 61,  53,  45,  37,  29,  21,  13,   5),
        ( 62,  54,  46,  38,  30,  22,  14,   6),
        ( 63,  55,  47,  39,  31,  23,  15,   7),
    ), 'HD10MM0808', 10.0),
    'HD10MM0804': ElectrodeGrid((
        ( 31,  23,  15,   7),
        ( 30,  22,  14,   6),
        ( 29,  21,  13,   5),
        ( 28,  20,  12,   4),
        ( 27,  19,  11,   3),
        ( 26,  18,  10,   2),
        ( 25,  17,   9,   1),
        ( 24,  16,   8,   0),
    ), 'HD10MM0804', 10.0),
    'HD05MM0804': ElectrodeGrid((
        ( 31,  23,  15,   7),
        ( 30,  22,  14,   6),
        ( 29,  21,  13,   5),
        ( 28,  20,  12,   4),
        ( 27,  19,  11,   3),
        ( 26,  18,  10,   2),
        ( 25,  17,   9,   1),
        ( 24,  16,   8,   0),
    ), 'HD05MM0804', 5.0),
}

_UNIFORM = re.compile(r'^\s*(\d+)\s*[xX]\s*(\d+)\s*$')


def grid_by_name(name: str, user_grids: Mapping[str, ElectrodeGrid] | None = None) -> ElectrodeGrid:
    """A grid from the user's tables, the presets, or ``'ROWSxCOLS'``; ``LayoutError`` if none."""
    if user_grids and name in user_grids:
        return user_grids[name]
    if name in PRESETS:
        return PRESETS[name]
    match = _UNIFORM.match(name)
    if match:
        return ElectrodeGrid.uniform(int(match.group(1)), int(match.group(2)))
    known = sorted({*PRESETS, *(user_grids or {})})
    raise LayoutError(f'unknown electrode grid {name!r}: use one of {known}, ROWSxCOLS (e.g. 8x8), '
                      'or define it in an electrode_grid_file')


def load_grid_file(path: Path | str) -> dict[str, ElectrodeGrid]:
    """The grids of a YAML file ``{electrode_grids: {NAME: {pitch_mm, channels: [[...], ...]}}}``."""
    path = Path(path)
    try:
        content = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise LayoutError(f'electrode grid file {path} cannot be read: {error}') from None
    grids = content.get('electrode_grids') if isinstance(content, dict) else None
    if not isinstance(grids, dict) or not grids:
        raise LayoutError(f'electrode grid file {path} has no electrode_grids mapping (NAME: {{channels: '
                          '[[...], ...]}}): see config/electrode_grids.yaml')
    out = {}
    for name, entry in grids.items():
        if not isinstance(entry, dict) or 'channels' not in entry:
            raise LayoutError(f'electrode grid file {path}: {name} needs a channels table')
        try:
            out[str(name)] = ElectrodeGrid(entry['channels'], str(name), float(entry.get('pitch_mm', 0.0)))
        except LayoutError as error:
            raise LayoutError(f'electrode grid file {path}: {error}') from None
    return out


def layout_from_names(names: Sequence[str], grid_file: Path | str = '') -> GridLayout:
    """The layout of grids named in channel order (``electrode_grids``), user tables first."""
    user_grids = load_grid_file(grid_file) if grid_file else {}
    return GridLayout(tuple(grid_by_name(str(name), user_grids) for name in names))
