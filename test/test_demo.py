"""README's main job: `python -m srl_bringup demo` runs the full system live over DDS on the
bundled sessions, evaluates live and offline outputs, and says what it did and where."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.graph
def test_demo_runs_the_full_graph_live_and_reports(tmp_path):
    # Rate 2 halves the run (~45 s of playing); the decoders are driven by their inputs' stamps.
    result = subprocess.run(
        [sys.executable, '-m', 'srl_bringup', 'demo', '--out', str(tmp_path), '--rate', '2'],
        capture_output=True, text=True, timeout=400, cwd=ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'graph: 7 nodes as processes' in result.stdout
    report = json.loads((tmp_path / 'report.json').read_text())
    assert set(report['exit_codes'].values()) == {0}
    pairs = report['pairs']
    # IKNS -> extra finger: the command follows the trial's true swivel (sign is the calibration's).
    assert abs(pairs['ikns']['live']['swivel_correlation']) > 0.95
    # Gaze/breath -> planar XRA: the UR trials succeed live as offline.
    assert pairs['gaze_breath']['live']['breakdown']['success'] >= 3
    assert pairs['gaze_breath']['offline']['breakdown']['success'] == 4
    # HD-EMG -> Panda: the reaches are scored and the Panda's motion drives the motors.
    assert pairs['emg']['offline']['score'] == 4 and pairs['emg']['live']['score'] >= 3
    assert pairs['emg']['live']['feedback']['motors_driven'] >= 2
    # offline == live: the same inputs give the same commands at the same stamps. IKNS and
    # EMG are open loop (a command depends on its input only): identical. Gaze/breath closes
    # the loop through the XRA's end effector (the extension stops at the target's distance),
    # which reaches the decoder with DDS latency live but at once offline: a few percent of
    # its commands switch at another belt block.
    for hmi, least in (('ikns', 0.999), ('emg', 0.999), ('gaze_breath', 0.85)):
        agreement = pairs[hmi]['agreement']
        assert agreement['identical_fraction'] >= least, (hmi, agreement)
        assert agreement['identical'] > 0.9 * agreement['offline'], (hmi, agreement)
    assert report['vipro']['trials'] == 20
    for name in ('gaze_breath/live_evaluation/ur.png', 'emg/live_evaluation/emg_reaching.png',
                 'ikns/live_vs_offline.png', 'gaze_breath/live_vs_offline.png', 'emg/live_vs_offline.png',
                 'ikns/live/metadata.yaml', 'ikns/offline/metadata.yaml'):
        assert (tmp_path / name).is_file(), name
    assert f'report: {tmp_path / "report.json"}' in result.stdout
    assert 'srl demo: OK' in result.stdout


@pytest.mark.graph
def test_roundtrip_checks_dds_between_two_processes(tmp_path):
    result = subprocess.run(
        [sys.executable, '-m', 'srl_bringup', 'roundtrip', '--count', '100', '--out', str(tmp_path)],
        capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'commands sent / echoed back           100 / 100' in result.stdout
    assert 'echoes differing from what was sent   0' in result.stdout
    assert 'command_echo exit code after SIGINT   0' in result.stdout
    assert (tmp_path / 'roundtrip_bag' / 'metadata.yaml').is_file()
