"""README's main job: `python -m srl_bringup demo` runs and says what it did."""

import subprocess
import sys

import pytest


@pytest.mark.graph
def test_demo_round_trip_runs_and_reports(tmp_path):
    result = subprocess.run(
        [sys.executable, '-m', 'srl_bringup', 'demo', '--count', '100', '--out', str(tmp_path)],
        capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'commands sent / echoed back           100 / 100' in result.stdout
    assert 'echoes differing from what was sent   0' in result.stdout
    assert 'command_echo exit code after SIGINT   0' in result.stdout
    assert (tmp_path / 'roundtrip_bag' / 'metadata.yaml').is_file()
