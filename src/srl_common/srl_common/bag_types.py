"""A rosbags typestore that knows every srl_interfaces type, and MCAP bag helpers.

The types are registered from the package's own ``.msg`` files, so a bag written by our
tools carries the same definitions (and hashes) as the messages the nodes publish, and any
rosbags-based tool can read it without a ROS installation.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

PACKAGE = 'srl_interfaces'
#: Environment variable naming a directory of srl_interfaces ``.msg`` files (overrides lookup).
MSG_DIR_ENV = 'SRL_INTERFACES_MSG_DIR'
#: rosbag2 format version written by Jazzy's ros2 bag.
BAG_VERSION = 9


class TypesNotFound(RuntimeError):
    """The srl_interfaces message definitions could not be located."""


def interface_msg_dir() -> Path:
    """Directory holding srl_interfaces' ``.msg`` files.

    Looked up in this order: ``$SRL_INTERFACES_MSG_DIR``; the ament index (an installed
    workspace, after ``source install/setup.bash``); the source tree next to this package.
    """
    override = os.environ.get(MSG_DIR_ENV)
    if override:
        return Path(override)
    try:
        from ament_index_python.packages import get_package_share_directory

        share = Path(get_package_share_directory(PACKAGE)) / 'msg'
        if share.is_dir():
            return share
    except (ImportError, LookupError):
        pass
    source = Path(__file__).resolve().parents[2] / PACKAGE / 'msg'
    if source.is_dir():
        return source
    raise TypesNotFound(
        f'cannot find the {PACKAGE} .msg files: source install/setup.bash after building the '
        f'workspace, or set {MSG_DIR_ENV} to the directory that holds them')


def srl_typestore(msg_dir: Path | None = None) -> Typestore:
    """A ROS 2 Jazzy typestore with every ``srl_interfaces/msg/*`` type registered (a new one per
    call: a caller may register more types on it)."""
    directory = Path(msg_dir) if msg_dir is not None else interface_msg_dir()
    files = sorted(directory.glob('*.msg'))
    types = _parsed_definitions(tuple((str(path), *_stamp(path)) for path in files))
    if not types:
        raise TypesNotFound(f'no .msg files in {directory}')
    typestore = get_typestore(Stores.ROS2_JAZZY)
    typestore.register(dict(types))
    return typestore


def _stamp(path: Path) -> tuple[int, int]:
    status = path.stat()
    return status.st_mtime_ns, status.st_size


@functools.lru_cache(maxsize=8)
def _parsed_definitions(files: tuple[tuple[str, int, int], ...]) -> dict:
    """The types of the ``.msg`` files ``(path, mtime_ns, size)``: parsed once per process and
    version of the files (parsing takes ~30 ms, as long as the rest of an offline run's set-up)."""
    types = {}
    for path, _, _ in files:
        types.update(get_types_from_msg(Path(path).read_text(), f'{PACKAGE}/msg/{Path(path).stem}'))
    return types


def srl_message_types(typestore: Typestore) -> list[str]:
    """Names of the srl_interfaces message types in ``typestore``, sorted."""
    return sorted(name for name in typestore.fielddefs if name.startswith(f'{PACKAGE}/msg/'))


def open_bag_writer(path: Path | str) -> Writer:
    """A rosbag2 writer for a new bag at ``path`` in MCAP (Jazzy's default storage).

    Use as a context manager; the bag's metadata is written when it closes.
    """
    return Writer(Path(path), version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
