"""Versioned calibration files, written atomically, refused clearly when they do not fit.

A calibration file is an ``.npz`` archive: a ``header`` entry holding JSON (schema name,
schema version, creation date, source recording and any scalar metadata) and one entry per
array. ``save_calibration`` writes to a temporary file in the same directory and renames
it over the target, so a crash never leaves a half-written calibration. ``load_calibration``
checks the schema name and version and reports, in words, what is wrong and what to do;
a file that is not a readable archive (truncated, empty, text, another zip) and arrays that
hold NaN or infinity are refused the same way, as ``CalibrationFileError``, never as the
reader's own exception.
"""

from __future__ import annotations

import datetime as dt
import json
import zipfile
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from srl_common.atomic_files import write_atomically


class CalibrationFileError(ValueError):
    """A calibration file that cannot be used; the message says why and how to fix it."""


@dataclass
class Calibration:
    """A loaded calibration: its header (JSON-compatible metadata) and arrays."""

    schema: str
    version: int
    metadata: dict[str, Any] = field(default_factory=dict)
    arrays: dict[str, np.ndarray] = field(default_factory=dict)


def save_calibration(path: Path | str, schema: str, version: int, metadata: Mapping[str, Any],
                     arrays: Mapping[str, np.ndarray]) -> Path:
    """Write a calibration file atomically; return its path.

    ``metadata`` must be JSON-serialisable; ``created`` (UTC, ISO 8601) is added unless given.
    """
    path = Path(path)
    if 'header' in arrays:
        raise ValueError("'header' is reserved for the file header")
    header = {'schema': schema, 'version': int(version),
              'created': dt.datetime.now(dt.UTC).isoformat(timespec='seconds'),
              **dict(metadata)}
    return write_atomically(path, lambda stream: np.savez(
        stream, header=np.array(json.dumps(header)), **{k: np.asarray(v) for k, v in arrays.items()}))


def load_calibration(path: Path | str, schema: str, version: int) -> Calibration:
    """Load a calibration file of ``schema`` at ``version``.

    Raises ``CalibrationFileError`` for a missing or unreadable file (truncated, empty, not an
    archive of this format), another schema, another version, or an array holding NaN or
    infinity, with a message that names the file and what to do.
    """
    path = Path(path)
    if not path.is_file():
        raise CalibrationFileError(
            f'calibration file {path} does not exist: run a calibration (ComputeCalibration '
            'service, or the calibrate tool on a recorded session) or set calibration_file')
    try:
        with np.load(path, allow_pickle=False) as archive:
            if not isinstance(archive, np.lib.npyio.NpzFile):
                raise ValueError('a single .npy array, not an .npz archive')
            header = json.loads(str(archive['header']))
            if not isinstance(header, dict):
                raise ValueError(f'its header is {type(header).__name__}, not an object')
            arrays = {name: archive[name] for name in archive.files if name != 'header'}
    # What np.load raises for a damaged file: a cut zip (BadZipFile, EOFError, zlib.error), an
    # empty one (EOFError), text or pickles (ValueError), a missing header (KeyError).
    except (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile, zlib.error) as error:
        raise CalibrationFileError(
            f'calibration file {path} is not a valid calibration (truncated, empty, or not a '
            f'calibration archive: {type(error).__name__}: {error}): re-run the calibration to write it '
            'again, or point the calibration file parameter at a valid one') from None
    for name, values in arrays.items():
        if np.issubdtype(values.dtype, np.inexact) and not np.isfinite(values).all():
            raise CalibrationFileError(
                f'calibration file {path} holds non-finite values in {name!r} (NaN or infinity): '
                're-run the calibration to write a new one')
    found = header.get('schema')
    if found != schema:
        raise CalibrationFileError(
            f'calibration file {path} is a {found!r} calibration, this node needs {schema!r}: '
            'point calibration_file at a calibration made for this node')
    if header.get('version') != version:
        raise CalibrationFileError(
            f'calibration file {path} has {schema} schema version {header.get("version")}, '
            f'this node reads version {version}: re-run the calibration with this release')
    metadata = {k: v for k, v in header.items() if k not in ('schema', 'version')}
    return Calibration(schema, version, metadata, arrays)
