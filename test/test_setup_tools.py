"""tools/fix_wheel_cmake_paths.py: the build-machine paths in the wheels' CMake exports are
rewritten to this interpreter's, only for known layouts, and a second run changes nothing."""

import importlib.util
import sys
import sysconfig
from pathlib import Path

import numpy

TOOL = Path(__file__).resolve().parents[1] / 'tools' / 'fix_wheel_cmake_paths.py'
spec = importlib.util.spec_from_file_location('fix_wheel_cmake_paths', TOOL)
fix = importlib.util.module_from_spec(spec)
spec.loader.exec_module(fix)

PY = f'python{sys.version_info.major}.{sys.version_info.minor}'
EXPORT = (
    f'INTERFACE_INCLUDE_DIRECTORIES "/opt/python/cp311-cp311/include/{PY};'
    f'/opt/python/cp311-cp311/lib/{PY}/site-packages/numpy/_core/include"\n')


def test_rewrites_python_and_numpy_include_dirs():
    fixed = fix.rewrite(EXPORT)
    assert '/opt/python' not in fixed
    assert sysconfig.get_paths()['include'] in fixed
    assert str(Path(numpy.get_include())) in fixed


def test_is_idempotent_and_leaves_other_text_alone():
    once = fix.rewrite(EXPORT)
    assert fix.rewrite(once) == once
    other = 'set(_IMPORT_PREFIX "/usr/lib")\n'
    assert fix.rewrite(other) == other


def test_installed_cmake_exports_resolve():
    # After make setup, no exported CMake file of the venv names the build machine.
    share = Path(sys.prefix) / 'share'
    offenders = [p for p in share.glob('*/cmake/*.cmake') if '/opt/python/' in p.read_text()]
    assert not offenders


def test_write_atomically_keeps_mode(tmp_path):
    target = tmp_path / 'x.cmake'
    target.write_text('old')
    target.chmod(0o640)
    fix.write_atomically(target, 'new')
    assert target.read_text() == 'new'
    assert target.stat().st_mode & 0o777 == 0o640
    assert list(tmp_path.iterdir()) == [target]
