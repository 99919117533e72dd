"""Regenerate the shipped URDFs from the robots' default parameters.

    python tools/write_urdfs.py [DIRECTORY]   (default: src/sim_robots/urdf)

Run it in the built workspace (``source install/setup.bash``) after changing a robot's
default geometry; ``test_sim_robots_descriptions.py`` fails while a shipped file is stale.
"""

import sys
from pathlib import Path

from sim_robots.core.descriptions import write_default_urdfs

DEFAULT_DIRECTORY = Path(__file__).resolve().parents[1] / 'src' / 'sim_robots' / 'urdf'

if __name__ == '__main__':
    for path in write_default_urdfs(sys.argv[1] if len(sys.argv) > 1 else DEFAULT_DIRECTORY):
        print(path)
