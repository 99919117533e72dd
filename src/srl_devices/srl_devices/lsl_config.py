"""Where liblsl reads its configuration (no rclpy, no pylsl import).

liblsl reads the file named by ``LSLAPICFG`` once, when the library is first used, so this
runs before ``pylsl`` is imported anywhere in the process.
"""

from __future__ import annotations

import os
from pathlib import Path


def default_config() -> Path:
    """``share/srl_devices/config/lsl_api.cfg`` when installed, else the source tree's copy."""
    try:
        from ament_index_python.packages import get_package_share_directory

        path = Path(get_package_share_directory('srl_devices')) / 'config' / 'lsl_api.cfg'
        if path.is_file():
            return path
    except (ImportError, LookupError, ValueError):
        pass
    return Path(__file__).resolve().parent.parent / 'config' / 'lsl_api.cfg'


def ensure_lsl_config(path: str = '') -> str:
    """Point ``LSLAPICFG`` at ``path`` (or, if it is unset, at the workspace's machine-local file)."""
    if path:
        os.environ['LSLAPICFG'] = path
    else:
        os.environ.setdefault('LSLAPICFG', str(default_config()))
    return os.environ['LSLAPICFG']
