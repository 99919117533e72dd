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
    assert 'graph: 10 nodes as processes' in result.stdout
    report = json.loads((tmp_path / 'report.json').read_text())
    assert set(report['exit_codes'].values()) == {0}
    pairs = report['pairs']
    # Offline is deterministic: the seeds' metrics of the bundled sessions, exactly.
    assert pairs['gaze_breath']['offline']['breakdown']['success'] == 4
    assert pairs['emg']['offline']['score'] == 4
    assert abs(pairs['ikns']['offline']['swivel_correlation']) > 0.99
    # The chest display on the XRA: the seed's tactor mapping exactly, a pulse per target contact.
    display = pairs['gaze_breath']['offline']['display']
    assert display['tactor_max_deviation_deg'] < 1e-9 and display['pulses_at_their_contact'] == 8
    assert display['pulses'] == {'left': 4, 'right': 4}
    # EKNS: the foot pours with the pouring Panda's last joint (seed 000 exp. 4: 12.0 +- 5.2 g).
    assert pairs['ekns']['offline']['trials'] == 2 and pairs['ekns']['offline']['error_mean_g'] < 10.0
    # Live runs over DDS between processes: what DDS guarantees is that every pair ran and
    # its commands flowed to its robot; how closely live follows offline is reported (and
    # measured by the latency bench), not asserted on a shared machine.
    for hmi in ('ikns', 'gaze_breath', 'emg', 'ekns'):
        agreement = pairs[hmi]['agreement']
        assert agreement['offline'] > 100 and agreement['identical'] > 0, (hmi, agreement)
    assert pairs['emg']['live']['feedback']['motors_driven'] >= 1
    assert pairs['gaze_breath']['live']['display']['pulses']['left'] >= 1  # contacts felt live
    assert pairs['ekns']['live']['trials'] == 2
    vipro = report['vipro']
    assert vipro['trials'] == 50
    assert {n: vipro['conditions'][n]['trials'] for n in ('kinematic', 'dynamic', 'catch')} == {
        'kinematic': 20, 'dynamic': 20, 'catch': 10}
    assert vipro['cohens_d']['kinematic vs dynamic']['normalised_position_error'] is not None
    for name in ('gaze_breath/live_evaluation/ur.png', 'emg/live_evaluation/emg_reaching.png',
                 'ikns/live_vs_offline.png', 'gaze_breath/live_vs_offline.png', 'emg/live_vs_offline.png',
                 'ekns/live_vs_offline.png', 'ekns/live_evaluation/pouring.png', 'vipro/vipro.png',
                 'ikns/live/metadata.yaml', 'ikns/offline/metadata.yaml'):
        assert (tmp_path / name).is_file(), name
    assert f'report: {tmp_path / "report.json"}' in result.stdout
    # The verdict compares live with offline per pair (srl_bringup.live.verdict): OK only when every
    # check is within its tolerance, else DIFFERS naming them; which one a shared machine gives is
    # not asserted (see above), that the word follows the checks is.
    from srl_bringup.live.verdict import verdict

    ok, lines = verdict(pairs)
    assert report['verdict'] == {'ok': ok, 'lines': lines}
    assert all(line in result.stdout for line in lines)
    assert ('srl demo: OK' in result.stdout) == ok and ('srl demo: DIFFERS' in result.stdout) == (not ok)
    assert 'play [##############################]    ' in result.stdout  # play's progress, relayed
    assert (tmp_path / 'calibration' / 'ikns.npz').is_file()  # the graph file's names, under --out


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
