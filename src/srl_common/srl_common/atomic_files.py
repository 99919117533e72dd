"""Files written atomically: a reader (or a crash) never leaves half a file behind (no rclpy)."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO


def write_atomically(path: Path | str, write: Callable[[BinaryIO], None]) -> Path:
    """Write through ``write(stream)`` into a temporary file beside ``path``, flush it to
    disk, then rename it over ``path``; on any error the temporary file is removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f'.{path.name}.')
    try:
        with os.fdopen(fd, 'wb') as stream:
            write(stream)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_directory_atomically(path: Path | str, build: Callable[[Path], None],
                               replace: bool = False) -> Path:
    """Build a new directory through ``build(directory)`` (the directory does not exist yet
    when ``build`` is called, as a bag writer wants; it is named as ``path``, so files named
    after their directory stay right), flush its files to disk, then rename it to ``path``: a
    reader (or a crash) sees the whole directory or none. An existing ``path`` is an error
    unless ``replace``, when it is swapped out only once the new one is complete. On any
    error the partial directory is removed and ``path`` is left as it was."""
    import shutil

    path = Path(path)
    if path.exists() and not replace:
        raise FileExistsError(f'{path} exists')
    path.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=path.parent, prefix=f'.{path.name}.'))
    try:
        built = staging / path.name
        build(built)
        for file in built.rglob('*'):
            if file.is_file():
                with open(file, 'rb') as stream:
                    os.fsync(stream.fileno())
        if path.exists():
            os.rename(path, staging / 'replaced')  # removed with the staging directory
        os.rename(built, path)
        _fsync_directory(path.parent)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return path


def _fsync_directory(directory: Path) -> None:
    """Make a rename in ``directory`` durable (its entry list reaches the disk)."""
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
