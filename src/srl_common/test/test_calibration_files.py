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
    with pytest.raises(CalibrationFileError, match='is not a valid calibration'):
        load_calibration(garbage, 'emg', 2)


def damaged_files(tmp_path):
    """A good file cut at several lengths, an empty file, a text file, a foreign zip, a header
    that is not an object."""
    import zipfile

    good = save_calibration(tmp_path / 'good.npz', 'emg', 1, {'source': 's'},
                            {'w': np.arange(4000.0), 'tau': np.ones((2, 2))}).read_bytes()
    files = {}
    for fraction in (0.0, 0.1, 0.5, 0.9, 0.999):
        files[f'cut_{fraction}'] = good[:round(len(good) * fraction)]
    files['text'] = b'calibration: yes\nW: [1, 2, 3]\n'
    files['zeros'] = bytes(1000)
    paths = {}
    for name, data in files.items():
        paths[name] = tmp_path / f'{name}.npz'
        paths[name].write_bytes(data)
    paths['foreign_zip'] = tmp_path / 'foreign.npz'
    with zipfile.ZipFile(paths['foreign_zip'], 'w') as archive:
        archive.writestr('readme.txt', 'not numpy')
    paths['list_header'] = tmp_path / 'list_header.npz'
    np.savez(paths['list_header'], header=np.array('[1, 2]'), w=np.ones(2))
    return paths


def test_truncated_empty_text_and_foreign_files_are_refused_naming_the_file_and_the_fix(tmp_path):
    for name, path in damaged_files(tmp_path).items():
        with pytest.raises(CalibrationFileError) as refused:
            load_calibration(path, 'emg', 1)
        text = str(refused.value)
        assert str(path) in text and 'is not a valid calibration' in text, (name, text)
        assert 're-run the calibration' in text, (name, text)


def test_non_finite_arrays_are_refused_naming_the_array(tmp_path):
    for bad in (np.nan, np.inf, -np.inf):
        tau = np.ones((2, 2))
        tau[1, 0] = bad
        path = save_calibration(tmp_path / 'nan.npz', 'emg', 1, {}, {'w': np.ones(3), 'tau': tau})
        with pytest.raises(CalibrationFileError, match=r"non-finite values in 'tau'.*re-run the calibration"):
            load_calibration(path, 'emg', 1)
    # Integer and boolean arrays cannot hold NaN; they load.
    path = save_calibration(tmp_path / 'ints.npz', 'emg', 1, {}, {'n': np.arange(3), 'b': np.ones(2, bool)})
    assert sorted(load_calibration(path, 'emg', 1).arrays) == ['b', 'n']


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
