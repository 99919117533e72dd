"""A rosbags typestore that knows every srl_interfaces type, and MCAP bag helpers.

The types are registered from the package's own ``.msg`` files, so a bag written by our
tools carries the same definitions (and hashes) as the messages the nodes publish, and any
rosbags-based tool can read it without a ROS installation.
"""

from __future__ import annotations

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
    """A ROS 2 Jazzy typestore with every ``srl_interfaces/msg/*`` type registered."""
    directory = Path(msg_dir) if msg_dir is not None else interface_msg_dir()
    typestore = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted(directory.glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(), f'{PACKAGE}/msg/{path.stem}'))
    if not types:
        raise TypesNotFound(f'no .msg files in {directory}')
    typestore.register(types)
    return typestore


def srl_message_types(typestore: Typestore) -> list[str]:
    """Names of the srl_interfaces message types in ``typestore``, sorted."""
    return sorted(name for name in typestore.fielddefs if name.startswith(f'{PACKAGE}/msg/'))


def open_bag_writer(path: Path | str) -> Writer:
    """A rosbag2 writer for a new bag at ``path`` in MCAP (Jazzy's default storage).

    Use as a context manager; the bag's metadata is written when it closes.
    """
    return Writer(Path(path), version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
