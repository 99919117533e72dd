"""Report files written atomically (a reader never sees half a JSON or PNG)."""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO


def write_atomically(path: Path | str, write: Callable[[BinaryIO], None]) -> Path:
    """Write through ``write(stream)`` into a temporary file beside ``path``, then rename."""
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


def _finite(value: Any) -> Any:
    """JSON has no inf/nan: they become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def write_json(path: Path | str, data: Any) -> Path:
    """``data`` as indented JSON (inf and nan as null), atomically."""
    text = json.dumps(_finite(data), indent=2, allow_nan=False).encode()
    return write_atomically(path, lambda stream: stream.write(text))


def save_figure(figure, path: Path | str) -> Path:
    """A matplotlib figure as PNG, atomically."""
    return write_atomically(path, lambda stream: figure.savefig(stream, format='png'))
