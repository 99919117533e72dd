"""The workspace as a ROS machine sees it: every package in the ament index, every declared
executable where ``ros2 run`` looks for it, package manifests in format 3, config installed."""

import ast
import os
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from ament_index_python.packages import (
    get_package_prefix,
    get_package_share_directory,
    get_packages_with_prefixes,
)

SRC = Path(__file__).resolve().parents[1] / 'src'
PACKAGES = sorted(p.parent.name for p in SRC.glob('*/package.xml'))
PYTHON_PACKAGES = sorted(p.parent.name for p in SRC.glob('*/setup.py'))


def console_scripts(package: str) -> list[str]:
    """Executable names declared in ``entry_points['console_scripts']`` of setup.py."""
    tree = ast.parse((SRC / package / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == 'entry_points':
            entry_points = ast.literal_eval(node.value)
            return [spec.split('=')[0].strip() for spec in entry_points.get('console_scripts', [])]
    return []


def test_layout_has_every_package_the_guide_names():
    assert set(PACKAGES) >= {'srl_interfaces', 'srl_common', 'srl_bringup', 'ikns_node',
                             'gaze_breath_node', 'emg_node', 'vibrotactile_node', 'sim_robots'}


@pytest.mark.parametrize('package', PACKAGES)
def test_package_manifest_is_format_3_and_matches_its_directory(package):
    root = ET.parse(SRC / package / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == package
    build_type = root.find('export/build_type').text
    assert build_type == ('ament_python' if package in PYTHON_PACKAGES else 'ament_cmake')
    assert root.findtext('license') and root.find('maintainer').get('email')


@pytest.mark.parametrize('package', PACKAGES)
def test_package_is_in_the_ament_index(package):
    assert package in get_packages_with_prefixes()
    assert (Path(get_package_share_directory(package)) / 'package.xml').is_file()


# ------------------------------------------------------------------ the apt route (rosdep)

ROOT = SRC.parent
#: rosdep keys verified to resolve on Jazzy, one a line with where (test/rosdep_keys.txt).
KNOWN_KEYS = {line.split()[0] for line in (ROOT / 'test' / 'rosdep_keys.txt').read_text().splitlines()
              if line.strip() and not line.startswith('#')}
#: Keys in no rosdistro: a manifest must not name them (rosdep install fails on the first).
NOT_IN_ROSDISTRO = {'example-robot-data', 'pylsl', 'mcap', 'mcap-ros2-support', 'python3-pylsl-pip'}
#: Third-party Python modules -> their rosdep keys (ROS packages are imported by their key).
IMPORT_KEYS = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'sklearn': 'python3-sklearn',
               'yaml': 'python3-yaml', 'matplotlib': 'python3-matplotlib', 'serial': 'python3-serial',
               'pytest': 'python3-pytest', 'hypothesis': 'python3-hypothesis', 'pinocchio': 'pinocchio',
               'rosbags': 'python3-rosbags-pip', 'filterpy': 'python3-filterpy-pip'}
#: Modules with no rosdep key -> the pip package README's apt section installs.
#: (numba's rosdep key python3-numba resolves on bionic and focal only, not on Jazzy's noble.)
PIP_ONLY = {'numba': 'numba', 'pylsl': 'pylsl', 'mcap': 'mcap', 'mcap_ros2': 'mcap-ros2-support',
            'neurokit2': 'neurokit2'}
#: Test imports a test_depend cannot declare: the other package depends on this one, and colcon
#: cannot order a dependency cycle (test dependencies included).
UNDECLARABLE_TEST_IMPORTS = {('ikns_node', 'srl_bringup'), ('gaze_breath_node', 'srl_bringup')}
DEPENDENCY_TAGS = ('depend', 'build_depend', 'buildtool_depend', 'build_export_depend', 'exec_depend',
                   'test_depend', 'doc_depend')


def manifest_keys(package: str, tags=DEPENDENCY_TAGS) -> set[str]:
    return {e.text.strip() for e in ET.parse(SRC / package / 'package.xml').getroot() if e.tag in tags}


def imported_modules(paths) -> dict[str, str]:
    """Top-level modules imported by the files ``paths`` -> one file that imports it."""
    modules = {}
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            for name in names:
                modules.setdefault(name.split('.')[0], str(path.relative_to(SRC)))
    return modules


def required_keys(package: str, paths, local: set[str]) -> tuple[dict[str, str], dict[str, str]]:
    """``(keys, pip)`` the files need: rosdep key -> importing file, pip package -> file."""
    keys, pip = {}, {}
    for module, where in imported_modules(paths).items():
        if module in sys.stdlib_module_names or module in local or module == package:
            continue
        if module in PIP_ONLY:
            pip[PIP_ONLY[module]] = where
        elif module in PACKAGES or module in KNOWN_KEYS:
            keys[module] = where
        else:
            key = IMPORT_KEYS.get(module)
            assert key, f'{where} imports {module!r}: add its rosdep key to IMPORT_KEYS (or PIP_ONLY)'
            keys[key] = where
    return keys, pip


def package_code(package: str) -> list[Path]:
    """What runs when the package is used: its modules, launch files and scripts."""
    return [p for d in (package, 'launch', 'scripts') for p in (SRC / package / d).rglob('*.py')]


@pytest.mark.parametrize('package', PACKAGES)
def test_every_manifest_key_resolves_in_jazzy_or_is_a_workspace_package(package):
    keys = manifest_keys(package)
    unknown = sorted(keys - KNOWN_KEYS - set(PACKAGES))
    assert not unknown, (f'{package}/package.xml: {unknown} resolve in no rosdistro we checked: verify '
                         'each in ros/rosdistro and add it to test/rosdep_keys.txt, or install it with pip')
    assert not keys & NOT_IN_ROSDISTRO


def test_the_known_keys_are_listed_once_with_their_evidence():
    lines = [line.split(maxsplit=1) for line in (ROOT / 'test' / 'rosdep_keys.txt').read_text().splitlines()
             if line.strip() and not line.startswith('#')]
    assert all(len(line) == 2 and len(line[1]) > 10 for line in lines)
    assert len(lines) == len(KNOWN_KEYS) and not KNOWN_KEYS & NOT_IN_ROSDISTRO
    assert set(IMPORT_KEYS.values()) <= KNOWN_KEYS


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_python_package_depends_on_what_it_imports(package):
    # Every import of the package's code (modules, launch files, scripts) is an exec_depend (or
    # depend) rosdep key; every import of its tests is one of those or a test_depend.
    run = manifest_keys(package, ('depend', 'exec_depend'))
    tests = list((SRC / package / 'test').rglob('*.py'))
    local = {p.stem for p in tests}  # the tests' own helper modules
    needed, _ = required_keys(package, package_code(package), set())
    missing = sorted(set(needed) - run)
    assert not missing, f'{package}/package.xml lacks exec_depend on {missing} (imported by ' + ', '.join(
        needed[k] for k in missing) + ')'
    needed_by_tests, _ = required_keys(package, tests, local)
    allowed = run | manifest_keys(package, ('test_depend',)) | {
        other for pkg, other in UNDECLARABLE_TEST_IMPORTS if pkg == package}
    missing = sorted(set(needed_by_tests) - allowed)
    assert not missing, f'{package}/package.xml lacks test_depend on {missing} (imported by ' + ', '.join(
        needed_by_tests[k] for k in missing) + ')'


def test_undeclarable_test_imports_are_really_dependency_cycles():
    for package, other in UNDECLARABLE_TEST_IMPORTS:
        assert package in manifest_keys(other, ('depend', 'exec_depend', 'build_depend'))


def _apt_section() -> str:
    readme = (ROOT / 'README.md').read_text()
    start = readme.index('## On a ROS 2 Jazzy machine')
    return readme[start:readme.index('\n## ', start + 1)]


def _pins() -> dict[str, str]:
    pins = {}
    for line in (ROOT / 'requirements.txt').read_text().splitlines():
        name, sep, version = line.split('#')[0].strip().partition('==')
        if sep:
            pins[name.split('[')[0].lower()] = version
    return pins


def test_readmes_apt_route_installs_what_has_no_key_into_a_venv_that_sees_apt():
    section = _apt_section()
    commands = [line.split('#')[0].strip() for line in section.splitlines()]
    # Ubuntu 24.04's Python is externally managed (PEP 668): pip goes into a venv that still
    # sees the apt packages, and colcon runs with the venv's Python so the executables do too.
    assert any(c.startswith('python3 -m venv --system-site-packages') for c in commands)
    assert any(c.startswith('source') and c.endswith('/bin/activate') for c in commands)
    # rosdep's pip keys with the venv's pip (no sudo), so they land in the venv too.
    assert any('rosdep install --from-paths src --ignore-src' in c and '--as-root pip:false' in c
               for c in commands)
    assert any(c.startswith('python -m colcon build') for c in commands)
    [pip_line] = [c for c in commands if c.startswith('pip install') and 'pylsl' in c]
    pins = _pins()
    needed = set()
    for package in PYTHON_PACKAGES:
        tests = list((SRC / package / 'test').rglob('*.py'))
        for paths, local in ((package_code(package), set()), (tests, {p.stem for p in tests})):
            needed |= set(required_keys(package, paths, local)[1])
    # Exactly the packages without a rosdep key, at the versions requirements.txt pins.
    assert sorted(pip_line.split()[2:]) == sorted(f'{name}=={pins[name]}' for name in needed)
@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_executables_are_installed_where_ros2_run_looks(package):
    prefix = Path(get_package_prefix(package))
    for executable in console_scripts(package):
        path = prefix / 'lib' / package / executable
        assert path.is_file(), f'ros2 run {package} {executable}: {path} missing'
        assert os.access(path, os.X_OK), f'{path} is not executable'


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_config_files_are_installed(package):
    sources = sorted(p.name for p in (SRC / package / 'config').glob('*.yaml'))
    installed = Path(get_package_share_directory(package)) / 'config'
    for name in sources:
        assert (installed / name).is_file(), f'{package}/config/{name} is not installed'


def test_node_packages_ship_their_parameter_file():
    for package, config in [('ikns_node', 'ikns'), ('gaze_breath_node', 'gaze_breath'),
                            ('emg_node', 'emg'), ('vibrotactile_node', 'vibrotactile')]:
        assert (SRC / package / 'config' / f'{config}.yaml').is_file()


def test_the_umbrella_command_is_on_path_after_sourcing_the_workspace():
    import subprocess

    setup = SRC.parent / 'install' / 'setup.bash'
    result = subprocess.run(['bash', '-c', f'source {setup} && command -v srl && srl --help'],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    path, *help_text = result.stdout.splitlines()
    assert path.endswith('install/srl_bringup/bin/srl')
    for subcommand in ('demo', 'play', 'record', 'graph', 'calibrate', 'offline', 'evaluate', 'generate'):
        assert subcommand in help_text[1], help_text[:3]
