"""srl_common.calibration_files: versioned, atomic, refused clearly."""

import numpy as np
import pytest

from srl_common.calibration_files import CalibrationFileError, load_calibration, save_calibration


def test_round_trip_keeps_arrays_and_metadata(tmp_path):
    path = save_calibration(tmp_path / 'c.npz', 'ikns', 1, {'rho': 0.05, 'joints': ['a', 'b']},
                            {'centroids': np.eye(3), 'z': np.ones((3, 7))})
    calibration = load_calibration(path, 'ikns', 1)
    assert calibration.metadata['rho'] == 0.05 and calibration.metadata['joints'] == ['a', 'b']
    assert 'created' in calibration.metadata
    np.testing.assert_array_equal(calibration.arrays['centroids'], np.eye(3))
    assert sorted(p.name for p in tmp_path.iterdir()) == ['c.npz']  # no temporary left


def test_other_schema_version_missing_and_garbage_are_refused(tmp_path):
    path = save_calibration(tmp_path / 'c.npz', 'emg', 2, {}, {'w': np.ones(2)})
    with pytest.raises(CalibrationFileError, match="is a 'emg' calibration, this node needs 'ikns'"):
        load_calibration(path, 'ikns', 2)
    with pytest.raises(CalibrationFileError, match='schema version 2, this node reads version 3'):
        load_calibration(path, 'emg', 3)
    with pytest.raises(CalibrationFileError, match='does not exist'):
        load_calibration(tmp_path / 'none.npz', 'emg', 2)
    garbage = tmp_path / 'g.npz'
    garbage.write_bytes(b'not a zip')
    with pytest.raises(CalibrationFileError, match='is not a calibration archive'):
        load_calibration(garbage, 'emg', 2)


def test_failed_write_leaves_the_old_file(tmp_path):
    path = save_calibration(tmp_path / 'c.npz', 'emg', 1, {}, {'w': np.ones(2)})
    with pytest.raises(TypeError):
        save_calibration(path, 'emg', 1, {'bad': object()}, {'w': np.zeros(2)})
    np.testing.assert_array_equal(load_calibration(path, 'emg', 1).arrays['w'], np.ones(2))
    assert sorted(p.name for p in tmp_path.iterdir()) == ['c.npz']


def test_a_failed_write_leaves_the_earlier_file_whole_and_no_temporary_file(tmp_path):
    from srl_common.atomic_files import write_atomically

    target = write_atomically(tmp_path / 'f.bin', lambda stream: stream.write(b'first'))

    def half_then_fail(stream):
        stream.write(b'half')
        raise OSError('disk full')

    with pytest.raises(OSError, match='disk full'):
        write_atomically(target, half_then_fail)
    assert target.read_bytes() == b'first'
    assert [p.name for p in tmp_path.iterdir()] == ['f.bin']
