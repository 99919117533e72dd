"""Bad files and paths given to ``srl offline`` and ``srl play``: one clear line, exit code 1.

Every case goes through the umbrella's ``main`` as a user's command line would; a traceback
(any exception leaving ``main``) fails the test. The calibration files are real ones made by
the decoders' own code (an IKNS calibration from the simulated arm, an EMG one on a 2 x 2
electrode layout), then damaged as a disk, an editor or a wrong copy would damage them.
"""

import json
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest

from emg_node.core.calibration_io import save_emg_calibration
from emg_node.core.synergies import EmgCalibration
from emg_node.parameters import resolve as resolve_emg
from ikns_node.core import simulation as sim
from ikns_node.core.arm_model import HUMAN_ARM_JOINTS, HumanArmModel
from ikns_node.core.calibration import calibrate
from ikns_node.core.calibration_io import save_ikns
from srl_bringup.__main__ import main as umbrella_main
from srl_common.bag_types import srl_typestore
from srl_common.bags import MessageFactory, write_bag
from srl_common.conversions import fill_sample_block

SMALL = {'electrode_grids': ['2x2']}  # 4 EMG channels
SMALL_SET = [f'emg.{name}:={value}' for name, value in SMALL.items()]
FS = 2048.0
BASE_NS = 3_000_000_000


@pytest.fixture(scope='module')
def files(tmp_path_factory):
    """Input bags and good calibration files; ``bad`` makes a damaged copy of one."""
    root = tmp_path_factory.mktemp('bad_files')
    store = srl_typestore()
    make = MessageFactory(store)
    # An EMG bag: 4 channels of a 128 Hz sine at 2048 Hz, 1 s in blocks of 64 samples.
    block_type = store.types['srl_interfaces/msg/SampleBlock']
    amplitudes = np.array([1.0, 0.2, 0.5, 0.1]) * 1e-4
    messages = []
    for k in range(32):
        t = (k * 64 + np.arange(64)) / FS
        stamp = BASE_NS + round(k * 64 * 1e9 / FS)
        msg = block_type(header=make.header(stamp), sample_rate=0.0, channel_count=0, sample_count=0,
                         sequence=0, channel_names=[], data=None)
        fill_sample_block(msg, np.sin(2 * np.pi * 128.0 * t)[:, None] * amplitudes, FS, k)
        msg.data = np.frombuffer(msg.data, dtype=np.float64)
        messages.append(('/emg/raw', block_type.__msgtype__, stamp, msg))
    write_bag(root / 'emg_bag', messages, store)
    # An arm bag: the simulated arm's joint states at 100 Hz for 1 s.
    joint_type = store.types['sensor_msgs/msg/JointState']
    joints = []
    for k in range(100):
        stamp = BASE_NS + k * 10_000_000
        joints.append(('/human/joint_states', joint_type.__msgtype__, stamp, joint_type(
            header=make.header(stamp), name=list(HUMAN_ARM_JOINTS), position=np.full(7, 0.1 + 0.001 * k),
            velocity=np.zeros(7), effort=np.zeros(0))))
    write_bag(root / 'arm_bag', joints, store)
    # A real IKNS calibration (1 s per point of the simulated protocol) and a real EMG one.
    arm = HumanArmModel()
    rec = sim.simulate_calibration(arm, duration=1.0, seed=5)
    ikns = calibrate(rec.positions, rec.velocities, rec.hand_positions, arm.joint_names,
                     arm_parameters=arm.parameters.as_dict(), source='test')
    save_ikns(root / 'ikns.npz', ikns)
    settings = resolve_emg(overrides=SMALL)
    save_emg_calibration(root / 'emg.npz', EmgCalibration(
        layout=settings.layout, preprocessing=settings.preprocessing, synergy_matrix=np.eye(4),
        rest_level=np.zeros(4), activity_threshold=0.0, tau=np.ones((2, 2)), c_min=np.full(2, 0.1),
        c_max=np.full(2, 0.9), calibration_max=np.ones(2), excluded=np.zeros(4, bool),
        auto_excluded=np.zeros(4, bool), mean_frames=1))
    return root


def damaged(source: Path, target: Path, how: str) -> Path:
    """A copy of calibration ``source`` at ``target``, damaged ``how``."""
    if how == 'missing':
        return target
    data = source.read_bytes()
    if how == 'truncated':
        target.write_bytes(data[: len(data) // 2])
    elif how == 'empty':
        target.write_bytes(b'')
    elif how == 'text':
        target.write_text('calibration: done\nclusters: 10\n')
    elif how in ('nan', 'zero_clusters', 'nan_tau'):
        with np.load(source, allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
        header = json.loads(str(arrays['header']))
        if how == 'nan':
            arrays['minimum'] = np.full_like(arrays['minimum'], np.nan)
        elif how == 'nan_tau':
            arrays['tau'] = np.full_like(arrays['tau'], np.nan)
        else:  # every per-cluster array with no rows
            for name in ('centroids', 'null_space_direction', 'minimum', 'maximum', 'explained_variance',
                         'sample_count'):
                arrays[name] = arrays[name][:0]
        arrays['header'] = np.array(json.dumps(header))
        with open(target, 'wb') as stream:
            np.savez(stream, **arrays)
    else:
        raise AssertionError(how)
    return target


CALIBRATION_CASES = [
    # (core, damage, file the core is given)
    *[('ikns', how, 'ikns.npz') for how in ('truncated', 'empty', 'text', 'nan', 'zero_clusters', 'missing')],
    ('ikns', 'another_hmi', 'emg.npz'),
    *[('emg', how, 'emg.npz') for how in ('truncated', 'empty', 'text', 'nan_tau', 'missing')],
    ('emg', 'another_hmi', 'ikns.npz'),
    ('feedback', 'truncated', 'emg.npz'),
    ('feedback', 'another_hmi', 'ikns.npz'),
]


def offline_arguments(files: Path, core: str, calibration: Path, output: Path) -> list[str]:
    if core == 'emg':
        return ['offline', str(files / 'emg_bag'), str(output), '--cores', 'emg', '--set', *SMALL_SET,
                f'emg.calibration_file:={calibration}']
    if core == 'ikns':
        return ['offline', str(files / 'arm_bag'), str(output), '--cores', 'ikns', '--set',
                f'ikns.calibration_file:={calibration}']
    return ['offline', str(files / 'arm_bag'), str(output), '--cores', 'feedback', '--set',
            f'feedback.range_calibration_file:={calibration}']


def assert_one_clear_line(capsys, prefix: str, *words: str) -> str:
    err = capsys.readouterr().err.strip()
    print(err)  # shown with -rA: the line a user reads
    assert 'Traceback' not in err
    assert len(err.splitlines()) == 1, err
    assert err.startswith(f'{prefix}: '), err
    for word in words:
        assert word in err, err
    return err


@pytest.mark.parametrize(('core', 'how', 'name'), CALIBRATION_CASES,
                         ids=[f'{c}-{h}' for c, h, _ in CALIBRATION_CASES])
def test_a_bad_calibration_file_ends_offline_in_one_line(files, tmp_path, capsys, core, how, name):
    # Another HMI's file is a good file of the wrong kind; the others are damaged copies.
    calibration = (files / name if how == 'another_hmi'
                   else damaged(files / name, tmp_path / f'bad_{name}', how))
    output = tmp_path / 'out'
    assert umbrella_main(offline_arguments(files, core, calibration, output)) == 1
    assert_one_clear_line(capsys, 'offline', str(calibration))
    assert not output.exists()


def test_the_good_calibration_files_run(files, tmp_path, capsys):
    """The cases above fail because of the damage alone: the undamaged files run."""
    for core, name in (('emg', 'emg.npz'), ('ikns', 'ikns.npz')):
        output = tmp_path / f'{core}_out'
        code = umbrella_main(offline_arguments(files, core, files / name, output))
        assert code == 0, capsys.readouterr().err
        assert (output / 'metadata.yaml').is_file()


def _not_writable_directory(tmp_path: Path) -> Path:
    """A directory nobody may create entries in: read-only for a user, /proc for root."""
    if os.geteuid() == 0:
        return Path('/proc')
    locked = tmp_path / 'locked'
    locked.mkdir()
    locked.chmod(0o500)
    return locked


OUTPUT_CASES = ['under_a_file', 'onto_a_file', 'onto_a_directory', 'onto_a_directory_overwrite',
                'not_writable']


@pytest.mark.parametrize('case', OUTPUT_CASES)
def test_a_bad_output_path_ends_offline_in_one_line_before_the_run(files, tmp_path, capsys, case):
    plain = tmp_path / 'notes.txt'
    plain.write_text('keep me\n')
    folder = tmp_path / 'results'
    folder.mkdir()
    (folder / 'keep.txt').write_text('keep me too\n')
    overwrite = []
    if case == 'under_a_file':
        output = plain / 'out'
    elif case == 'onto_a_file':
        output, overwrite = plain, ['--overwrite']
    elif case.startswith('onto_a_directory'):
        output = folder
        overwrite = ['--overwrite'] if case.endswith('overwrite') else []
    else:
        output = _not_writable_directory(tmp_path) / 'srl_out'
    arguments = offline_arguments(files, 'emg', files / 'emg.npz', output) + overwrite
    assert umbrella_main(arguments) == 1
    assert_one_clear_line(capsys, 'offline', str(output))
    assert plain.read_text() == 'keep me\n' and (folder / 'keep.txt').read_text() == 'keep me too\n'


def test_overwrite_replaces_an_earlier_output_bag(files, tmp_path, capsys):
    output = tmp_path / 'out'
    arguments = offline_arguments(files, 'emg', files / 'emg.npz', output)
    assert umbrella_main(arguments) == 0
    assert umbrella_main(arguments) == 1
    assert_one_clear_line(capsys, 'offline', 'exists')
    assert umbrella_main([*arguments, '--overwrite']) == 0


@pytest.mark.parametrize('setting', ['emg.v_max:=50', 'emg.v_max:=1.5', 'emg.v_max:=-1.0', 'emg.v_max:=.nan'])
def test_a_speed_outside_the_command_range_is_refused(files, tmp_path, capsys, setting):
    output = tmp_path / 'out'
    assert umbrella_main([*offline_arguments(files, 'emg', files / 'emg.npz', output), setting]) == 1
    assert_one_clear_line(capsys, 'offline', 'v_max')
    assert not output.exists()


@pytest.mark.parametrize('arguments', [['--rate', 'nan'], ['--rate', 'inf'], ['--rate', '0'],
                                       ['--clock', '--clock-rate', 'nan'], ['--rate', '-2']])
def test_play_refuses_a_rate_that_is_not_a_positive_number(files, capsys, arguments):
    assert umbrella_main(['play', str(files / 'arm_bag'), '--quiet', *arguments]) == 1
    assert_one_clear_line(capsys, 'play', 'rate')


def test_a_truncated_file_is_what_the_case_says(files, tmp_path):
    """The damage is real: numpy's own reader fails on each damaged archive."""
    for how in ('truncated', 'empty', 'text'):
        path = damaged(files / 'ikns.npz', tmp_path / f'{how}.npz', how)
        with pytest.raises((zipfile.BadZipFile, EOFError, ValueError, OSError)), np.load(path) as archive:
            archive['header']
