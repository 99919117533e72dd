"""Make the ROS 2 wheels' exported CMake files point at this machine's Python.

The ros-jazzy-* wheels were built in a manylinux container whose Python lived under
``/opt/python/cp311-cp311``. Their exported CMake targets (``*Export.cmake``) still name
that prefix for the Python and numpy include directories, so ``rosidl_generate_interfaces``
fails to configure on any other machine. This rewrites those paths in place to the
running interpreter's include directory and site-packages. It is idempotent: a second run
finds nothing to change and writes nothing.

Run it with the virtualenv's interpreter: ``.venv/bin/python tools/fix_wheel_cmake_paths.py``.
"""

from __future__ import annotations

import os
import re
import sys
import sysconfig
import tempfile
from pathlib import Path

BUILD_PREFIX = re.compile(r"/opt/python/cp3\d+-cp3\d+")


def replacements() -> list[tuple[str, str]]:
    """Return (build-machine path, this machine's path) pairs, most specific first."""
    version = f"python{sys.version_info.major}.{sys.version_info.minor}"
    site_packages = sysconfig.get_paths()["purelib"]
    return [
        (f"/include/{version}", sysconfig.get_paths()["include"]),
        (f"/lib/{version}/site-packages", site_packages),
    ]


def rewrite(text: str) -> str:
    """Rewrite every build-machine Python path of a known layout in ``text``."""
    for suffix, target in replacements():
        text = re.sub(BUILD_PREFIX.pattern + re.escape(suffix), lambda _m, t=target: t, text)
    return text


def write_atomically(path: Path, text: str) -> None:
    """Replace ``path`` with ``text`` so that a crash never leaves a half-written file."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "w") as handle:
            handle.write(text)
        os.chmod(tmp, path.stat().st_mode)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def main() -> int:
    prefix = Path(sys.prefix)
    changed = 0
    for cmake_file in sorted((prefix / "share").glob("*/cmake/*.cmake")):
        text = cmake_file.read_text()
        if not BUILD_PREFIX.search(text):
            continue
        fixed = rewrite(text)
        if fixed != text:
            write_atomically(cmake_file, fixed)
            changed += 1
    remaining = [
        str(f) for f in (prefix / "share").glob("*/cmake/*.cmake") if BUILD_PREFIX.search(f.read_text())
    ]
    if remaining:
        sys.stderr.write(
            "fix_wheel_cmake_paths: build-machine paths of an unknown layout remain in:\n  "
            + "\n  ".join(remaining)
            + "\nExtend replacements() in tools/fix_wheel_cmake_paths.py for them.\n"
        )
        return 1
    print(f"fix_wheel_cmake_paths: rewrote {changed} CMake file(s) under {prefix}/share")
    return 0


if __name__ == "__main__":
    sys.exit(main())
