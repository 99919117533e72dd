"""The workspace as a ROS machine sees it: every package in the ament index, every declared
executable where ``ros2 run`` looks for it, package manifests in format 3, config installed."""

import ast
import os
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


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_python_package_depends_on_what_it_imports(package):
    # Every first-party ROS package imported by the package's code is declared in package.xml.
    declared = {e.text for e in ET.parse(SRC / package / 'package.xml').getroot()
                if e.tag in ('depend', 'exec_depend')}
    imported = set()
    for path in (SRC / package / package).rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                imported.add(node.module.split('.')[0])
            elif isinstance(node, ast.Import):
                imported.update(alias.name.split('.')[0] for alias in node.names)
    ros_packages = set(get_packages_with_prefixes()) - {package}
    missing = sorted((imported & ros_packages) - declared)
    assert not missing, f'{package}/package.xml lacks exec_depend on {missing}'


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
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    path, *help_text = result.stdout.splitlines()
    assert path.endswith('install/srl_bringup/bin/srl')
    for subcommand in ('demo', 'play', 'record', 'graph', 'calibrate', 'offline', 'evaluate', 'generate'):
        assert subcommand in help_text[1], help_text[:3]
