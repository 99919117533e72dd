"""Style: ruff (pyflakes, pycodestyle, import order, bugbear, ...) over the whole workspace,
configured in pyproject.toml. Part of `make test`, like ament_flake8 in a ROS package."""

import shutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_finds_nothing():
    ruff = shutil.which('ruff')
    assert ruff, 'ruff is not installed: run make setup'
    result = subprocess.run([ruff, 'check', '--no-cache', '--output-format', 'concise', str(ROOT)],
                            capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
