"""README's main job: `python -m srl_bringup demo` runs and says what it did: the live command
round trip, then the bundled sessions through the decoders, robots and metrics offline."""

import subprocess
import sys
from pathlib import Path

import pytest


@pytest.mark.graph
def test_demo_round_trip_runs_and_reports(tmp_path):
    result = subprocess.run(
        [sys.executable, '-m', 'srl_bringup', 'demo', '--count', '100', '--out', str(tmp_path)],
        capture_output=True, text=True, timeout=240, cwd=Path(__file__).resolve().parents[1])
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'commands sent / echoed back           100 / 100' in result.stdout
    assert 'echoes differing from what was sent   0' in result.stdout
    assert 'command_echo exit code after SIGINT   0' in result.stdout
    assert (tmp_path / 'roundtrip_bag' / 'metadata.yaml').is_file()
    # The offline stage over the bundled sessions: real decoders, robots and metrics.
    assert 'clusters 10' in result.stdout
    assert '4/4 UR trials succeeded' in result.stdout
    assert '20 trials, normalised position error' in result.stdout
    for report in ('ur_evaluation/ur.json', 'ur_evaluation/ur.png', 'vipro_evaluation/vipro.json'):
        assert (tmp_path / 'sessions' / report).is_file(), report
