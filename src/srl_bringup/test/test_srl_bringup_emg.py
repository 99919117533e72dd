"""The HD-EMG virtual subject: calibrate dispatches to emg_node, the reaching segment decodes."""

from pathlib import Path

import numpy as np
import pytest

from emg_node.core.calibration_io import load_emg_calibration
from emg_node.core.preprocessing import GridLayout, PreprocessingSettings
from srl_bringup.__main__ import main as umbrella_main
from srl_bringup.subjects.emg import (
    FLAT_CHANNEL,
    NOISY_CHANNEL,
    PHASE_TOPIC,
    RAW_TOPIC,
    REACH_S,
    REACH_TARGETS,
    TARGET_TOPIC,
)
from srl_common.bags import SessionBag
from srl_common.conversions import stamp_to_nanoseconds


@pytest.fixture(scope='module')
def calibrated(tmp_path_factory):
    folder = tmp_path_factory.mktemp('emg')
    assert umbrella_main(['generate', str(folder / 'session'), '--session', 'emg', '--short']) == 0
    assert umbrella_main(['calibrate', 'emg', str(folder / 'session'), str(folder / 'emg.npz')]) == 0
    return folder


def test_the_emg_session_has_the_protocol_markers_and_one_dropout(calibrated):
    with SessionBag(calibrated / 'session', topics=[PHASE_TOPIC, RAW_TOPIC]) as bag:
        rows = list(bag.messages())
    markers = [(m.phase, m.index, m.event) for topic, _, m in rows if topic == PHASE_TOPIC]
    assert markers == [('dof_positive', 0, 0), ('dof_positive', 0, 1), ('dof_negative', 0, 0),
                       ('dof_negative', 0, 1), ('dof_positive', 1, 0), ('dof_positive', 1, 1),
                       ('dof_negative', 1, 0), ('dof_negative', 1, 1), ('rest', 0, 0), ('rest', 0, 1)]
    sequences = np.array([m.sequence for topic, _, m in rows if topic == RAW_TOPIC])
    assert np.count_nonzero(np.diff(sequences) == 2) == 1 and set(np.diff(sequences)) == {1, 2}


def offline_commands(session, out, *settings):
    """``offline --cores emg`` over the session: the commands (stamp ns, message)."""
    assert umbrella_main(['offline', str(session), str(out), '--cores', 'emg', '--no-inputs',
                          '--set', *settings]) == 0
    with SessionBag(out, topics=['/srl/command']) as bag:
        return [(stamp_to_nanoseconds(m.header.stamp), m) for _, _, m in bag.messages()]


def test_the_calibration_excludes_the_bad_channels_and_decodes_the_reaches(calibrated, tmp_path):
    calibration = load_emg_calibration(calibrated / 'emg.npz', GridLayout(), PreprocessingSettings())
    assert {NOISY_CHANNEL, FLAT_CHANNEL} <= set(calibration.summary()['excluded_channels'])
    commands = offline_commands(calibrated / 'session', tmp_path / 'out',
                                f'emg.calibration_file:={calibrated / "emg.npz"}')
    # One command per block after the first (each 128-sample block completes 4 frames), all valid.
    assert len(commands) == len(bag_blocks(calibrated / 'session')) - 1 and all(m.valid for _, m in commands)
    times = np.array([t for t, _ in commands])
    velocities = np.array([m.values for _, m in commands])
    with SessionBag(calibrated / 'session', topics=[TARGET_TOPIC]) as bag:
        starts = [t for _, t, _ in bag.messages()]
    ends = [*starts[1:], starts[-1] + REACH_S * 1e9]
    previous = np.zeros(2)
    for start, end, target in zip(starts, ends, REACH_TARGETS, strict=True):
        # The subject steers from the last target (where the cursor is) to this one: after the
        # 0.3 s ramp and the envelope's delay, the decoded velocity points that way.
        inside = (times > start + 0.5e9) & (times < end)
        mean, way = velocities[inside].mean(axis=0), np.array(target) - previous
        assert mean @ way / (np.linalg.norm(mean) * np.linalg.norm(way)) > 0.95
        previous = np.array(target)


def bag_blocks(path):
    with SessionBag(path, topics=[RAW_TOPIC]) as bag:
        return [t for _, t, _ in bag.raw_messages()]


def test_calibrate_and_offline_take_the_nodes_parameters(calibrated, tmp_path, capsys):
    """A calibration with another envelope hop: refused with the fix, accepted with it."""
    hop64 = tmp_path / 'hop64.npz'
    assert umbrella_main(['calibrate', 'emg', str(calibrated / 'session'), str(hop64), '--',
                          '--set', 'rms_hop_s:=0.03125', 'nmf_layers:=10']) == 0
    capsys.readouterr()
    assert umbrella_main(['offline', str(calibrated / 'session'), str(tmp_path / 'refused'), '--cores', 'emg',
                          '--set', f'emg.calibration_file:={hop64}']) == 1
    assert '--set emg.rms_hop_s:=0.03125' in capsys.readouterr().err
    params = tmp_path / 'lab.yaml'
    params.write_text('/**:\n  ros__parameters:\n    rms_hop_s: 0.03125\n')
    commands = offline_commands(calibrated / 'session', tmp_path / 'out', f'emg.calibration_file:={hop64}',
                                f'emg.params_files:=[{params}]')
    assert len(commands) == len(bag_blocks(calibrated / 'session')) - 1
    with SessionBag(tmp_path / 'out', topics=['/emg/envelope']) as bag:
        assert {m.sample_rate for _, _, m in bag.messages()} == {32.0}


def test_calibrate_reports_a_refused_calibration_in_one_line(calibrated, tmp_path):
    import subprocess
    import sys

    # The IKNS session has no EMG: emg_node's own refusal comes back as one line, exit 1.
    bundled = Path(__file__).resolve().parents[3] / 'bags' / 'ikns_session'
    result = subprocess.run([sys.executable, '-m', 'srl_bringup', 'calibrate', 'emg', str(bundled),
                             str(tmp_path / 'x.npz')], capture_output=True, text=True, timeout=300)
    assert result.returncode == 1 and result.stderr.count('\n') == 1
    assert result.stderr.startswith('calibrate: the emg calibration was refused: emg_calibrate:')
    assert not (tmp_path / 'x.npz').exists()
