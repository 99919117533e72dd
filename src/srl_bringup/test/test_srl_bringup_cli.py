"""The subcommand table builds both command lines: the umbrella and one executable per tool."""

import ast
from pathlib import Path

import pytest

from srl_bringup import executables
from srl_bringup.__main__ import main as umbrella_main
from srl_bringup.cli.main import executable_main
from srl_bringup.cli.table import EXECUTABLES, SUBCOMMANDS
from srl_common.entry import DeferredMain

SETUP = Path(__file__).resolve().parents[1] / 'setup.py'


def _console_scripts() -> dict[str, str]:
    for node in ast.walk(ast.parse(SETUP.read_text())):
        if isinstance(node, ast.keyword) and node.arg == 'entry_points':
            specs = ast.literal_eval(node.value)['console_scripts']
            return dict(tuple(part.strip() for part in spec.split('=')) for spec in specs)
    return {}


def test_every_tool_executable_is_a_row_of_the_table_and_a_light_deferred_main():
    scripts = _console_scripts()
    assert set(scripts) == {*EXECUTABLES, 'command_echo', 'gaze_breath_markers'}   # + the two nodes
    for name, target in scripts.items():
        assert target == f'srl_bringup.executables:{name}'
        assert isinstance(getattr(executables, name), DeferredMain)
    for name in EXECUTABLES:
        main = getattr(executables, name).target()
        assert main.func is executable_main and main.args == (name,)


def test_the_umbrella_has_one_subcommand_per_row(capsys):
    with pytest.raises(SystemExit) as stop:
        umbrella_main(['--help'])
    assert stop.value.code == 0
    listed = capsys.readouterr().out
    assert '{' + ','.join(row.name for row in SUBCOMMANDS) + '}' in listed
    assert all(row.help in listed for row in SUBCOMMANDS)


@pytest.mark.parametrize('name', sorted(EXECUTABLES))
def test_an_executable_parses_its_row_under_the_subcommand_name(name, capsys):
    with pytest.raises(SystemExit) as stop:
        executable_main(name, ['--help'])
    assert stop.value.code == 0
    assert capsys.readouterr().out.startswith(f'usage: {EXECUTABLES[name].name} ')


def test_an_unusable_input_is_one_line_named_after_the_tool(tmp_path, capsys):
    assert executable_main('run_graph', [str(tmp_path / 'missing.yaml')]) == 1
    missing = tmp_path / 'missing.yaml'
    error = capsys.readouterr().err
    assert error.startswith(f'graph: {missing}: no such graph file, nor an installed graph of that name')
    assert len(error.splitlines()) == 1
    assert umbrella_main(['evaluate', str(tmp_path / 'missing')]) == 1
    assert capsys.readouterr().err.startswith(f'evaluate: {tmp_path / "missing"}: no such bag')
