"""The command line behaves like ROS tools (issue 16, item 6): ``--ros-args`` for the tools that
start nodes and a usage error for the others, the HMI tool's help and usage errors through
``calibrate``, ``generate`` refusing its output before working, installed graphs by name, the
full graph's calibration path shared with the demo, hints naming ``--task``/``--cores`` that
fit a bag, and every ``--help`` with its defaults and choices."""

import argparse
import subprocess
import sys
from pathlib import Path

import pytest

from srl_bringup.__main__ import main as umbrella_main
from srl_bringup.cli import hints
from srl_bringup.cli import main as cli_main
from srl_bringup.cli.main import HelpFormatter, executable_main, resolve
from srl_bringup.cli.table import EXECUTABLES, ROS_SUBCOMMANDS, SUBCOMMANDS
from srl_bringup.graph.runner import GraphError, find_graph, installed_graphs, load_graph
from srl_bringup.live.session import default_out, full_system_graph, graph_calibration_files
from srl_common.bag_types import srl_typestore
from srl_common.offline import make_core, registered_cores

BAGS = Path(__file__).resolve().parents[3] / 'bags'
ROS_ARGS = ['--ros-args', '-p', 'use_sim_time:=true']


@pytest.fixture
def ran(monkeypatch):
    """The rows' runs replaced by a recorder of their parsed arguments (nothing runs)."""
    calls = []
    monkeypatch.setattr(cli_main, 'run', lambda row, args: calls.append((row.name, args)) or 0)
    return calls


MINIMAL = {'demo': [], 'roundtrip': [], 'play': ['bag'], 'record': ['out', '/t'], 'graph': ['g.yaml'],
           'offline': ['bag', 'out'], 'recover': ['bag'], 'evaluate': ['bag'], 'generate': [],
           'calibrate': ['ikns', 'bag', 'out.npz']}


def test_the_table_says_which_subcommands_start_ros_nodes():
    assert set(ROS_SUBCOMMANDS) == {'demo', 'roundtrip', 'play', 'record', 'graph'}
    assert set(MINIMAL) == {row.name for row in SUBCOMMANDS}


@pytest.mark.parametrize('name', sorted(ROS_SUBCOMMANDS))
def test_a_subcommand_that_starts_nodes_takes_ros_args_split_before_argparse(name, ran):
    assert umbrella_main([name, *MINIMAL[name], *ROS_ARGS, '-r', '__node:=x']) == 0
    (called, args), = ran
    assert called == name
    assert args.ros_args == ['python -m srl_bringup', *ROS_ARGS, '-r', '__node:=x']


def test_ros_args_reach_the_executables_too_and_a_tools_own_remaps_stay_its_own(ran):
    assert executable_main('play', ['bag', '--remap', '/a:=/b', *ROS_ARGS]) == 0
    (_, args), = ran
    assert args.remap == ['/a:=/b'] and args.ros_args == ['play', *ROS_ARGS]


@pytest.mark.parametrize('name', sorted(set(MINIMAL) - set(ROS_SUBCOMMANDS)))
def test_a_subcommand_that_starts_no_node_refuses_ros_args_saying_so(name, ran, capsys):
    with pytest.raises(SystemExit) as stop:
        umbrella_main([name, *MINIMAL[name], *ROS_ARGS])
    assert stop.value.code == 2 and not ran
    error = capsys.readouterr().err
    assert f'{name} starts no ROS node, so it takes no --ros-args' in error
    assert 'only demo, roundtrip, play, record, graph take them' in error


def test_without_ros_args_every_subcommand_gets_the_program_name_alone(ran):
    for name, arguments in MINIMAL.items():
        assert umbrella_main([name, *arguments]) == 0
    assert all(args.ros_args == ['python -m srl_bringup'] for _, args in ran)


@pytest.mark.graph
def test_srl_record_with_ros_args_as_readme_documents_runs_a_renamed_node(ros_node, tmp_path):
    # README: `srl record ... --ros-args -p use_sim_time:=true`; the rename shows rclpy got them.
    process = subprocess.Popen(
        [sys.executable, '-m', 'srl_bringup', 'record', str(tmp_path / 'bag'), '/habits/t', '--types',
         '/habits/t:=std_msgs/msg/Int64', '--discovery-timeout', '0', '--duration', '30', *ROS_ARGS,
         '-r', '__node:=habits_recorder'], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert ros_node.wait_for_node('/habits_recorder', timeout=60), process.stderr
    finally:
        process.send_signal(2)
        _, err = process.communicate(timeout=60)
    assert process.returncode == 0, err
    assert 'unrecognized arguments' not in err and f'record: closed {tmp_path / "bag"}' in err


def test_calibrate_passes_help_through_to_the_hmi_tool(capsys):
    assert umbrella_main(['calibrate', 'ikns', str(BAGS / 'ikns_session'), 'out.npz', '--', '--help']) == 0
    out = capsys.readouterr().out
    assert out.startswith('usage: ') and '--set' in out and '--params-file' in out


def test_calibrate_shows_the_hmi_tools_usage_error_and_exits_2(tmp_path, capsys):
    code = umbrella_main(['calibrate', 'ikns', str(BAGS / 'ikns_session'), str(tmp_path / 'c.npz'), '--',
                          '--no-such-flag'])
    assert code == 2
    error = capsys.readouterr().err
    assert 'unrecognized arguments: --no-such-flag' in error and error.startswith('usage: ')
    assert not (tmp_path / 'c.npz').exists()


def test_generate_refuses_an_existing_output_before_generating_naming_overwrite(tmp_path, monkeypatch,
                                                                                  capsys):
    import srl_bringup.subjects.ikns as subject

    monkeypatch.setattr(subject, 'generate_ikns_session',
                        lambda *a, **k: pytest.fail('generated before checking the output'))
    existing = tmp_path / 'session'
    existing.mkdir()
    (existing / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}\n')
    assert umbrella_main(['generate', str(existing), '--session', 'ikns']) == 1
    assert capsys.readouterr().err == (f'generate: {existing} exists: choose another output or remove it '
                                       '(or replace it with --overwrite)\n')


@pytest.mark.parametrize('name', ['full_system', 'full_system.yaml'])
def test_an_installed_graph_is_found_by_name(name):
    assert find_graph(name) == installed_graphs()['full_system'] == full_system_graph()
    assert load_graph(name).path == full_system_graph()  # what graph.launch.py graph:=NAME reads


def test_a_graph_neither_file_nor_installed_lists_the_installed_ones(tmp_path):
    with pytest.raises(GraphError) as error:
        load_graph(tmp_path / 'nope.yaml')
    text = str(error.value)
    assert 'no such graph file, nor an installed graph of that name' in text
    assert all(name in text for name in ('full_system', 'extra_finger', 'planar_xra', 'panda_vipro'))
    with pytest.raises(GraphError, match='installed graphs: none'):
        find_graph('x', share=lambda package: tmp_path)


def test_a_path_given_as_a_file_is_read_as_it_is(tmp_path):
    graph = tmp_path / 'full_system.yaml'  # shadows the installed name: the file wins
    graph.write_text('nodes: [{package: sim_robots, executable: panda}]\n')
    assert load_graph(graph).path == graph and len(load_graph(graph).nodes) == 1


def test_the_full_graph_reads_its_calibration_where_the_demo_writes_it():
    files = graph_calibration_files()
    assert files == {hmi: Path(f'out/demo/calibration/{hmi}.npz') for hmi in ('ikns', 'emg', 'ekns')}
    assert default_out() == Path('out/demo')
    parser = argparse.ArgumentParser()
    resolve('srl_bringup.live.demo:add_arguments')(parser)
    assert parser.parse_args([]).out is None  # None: default_out(), from the graph file


def test_calibration_files_in_two_folders_are_refused(tmp_path):
    from srl_common.bags import BagError

    graph = tmp_path / 'g.yaml'
    graph.write_text('nodes:\n'
                     '  - {package: ikns_node, executable: ikns_node,\n'
                     '     parameters: {calibration_file: a/i.npz}}\n'
                     '  - {package: emg_node, executable: emg_node,\n'
                     '     parameters: {calibration_file: b/e.npz}}\n')
    with pytest.raises(BagError, match='must share one folder'):
        graph_calibration_files(load_graph(graph))


def test_core_topics_are_those_of_the_built_cores():
    store = srl_typestore()
    assert set(hints.CORE_TOPICS) == set(registered_cores()) - {'gaze_breath_markers'}
    for name in sorted(hints.CORE_TOPICS):
        if name == 'emg':  # needs a calibration to build: its module's default topics instead
            from emg_node import offline as emg

            assert hints.CORE_TOPICS['emg'] == ({emg.RAW_TOPIC}, {emg.COMMAND_TOPIC, emg.ENVELOPE_TOPIC})
            continue
        core = make_core(name, store)
        assert hints.CORE_TOPICS[name] == (set(core.inputs), set(core.outputs)), name


def test_evaluate_on_an_input_session_names_the_cores_and_tasks_that_fit(capsys):
    bag = BAGS / 'ekns_pouring_session'
    assert umbrella_main(['evaluate', str(bag)]) == 1
    error = capsys.readouterr().err
    assert error.startswith(f'evaluate: {bag}: --task vipro needs /vipro/trial')
    assert f'`srl offline {bag} OUT --cores ekns panda` then `srl evaluate OUT --task pouring`' in error


def test_evaluate_on_an_output_bag_of_another_task_names_the_task_that_fits(capsys):
    bag = BAGS / 'vipro_panda_session'
    assert umbrella_main(['evaluate', str(bag), '--task', 'ur']) == 1
    expected = (f'evaluate: {bag}: --task ur needs /ur/target, /planar_xra/end_effector, not in this bag: '
                'its topics fit --task vipro\n')
    assert capsys.readouterr().err == expected


def test_offline_defaults_on_an_ikns_bag_name_the_cores_that_fit(tmp_path, capsys):
    bag = BAGS / 'ikns_session'
    assert umbrella_main(['offline', str(bag), str(tmp_path / 'out')]) == 1
    error = capsys.readouterr().err
    assert 'none of the topics --cores panda feedback consume' in error
    assert f'`srl offline {bag} OUT --cores ikns extra_finger`' in error
    assert not (tmp_path / 'out').exists()


def test_fitting_chains_for_the_gaze_breath_session():
    topics = hints.bag_topics(BAGS / 'gaze_breath_session')
    assert hints.fitting_chains(topics)[0] == (('gaze_breath', 'planar_xra'), ['ur'])
    assert hints.offline_hint('b', ['gaze_breath', 'planar_xra'], topics) is None
    assert hints.evaluate_hint('b', 'ur', topics | {'/planar_xra/end_effector'}) is None


def _options(parser: argparse.ArgumentParser):
    return [a for a in parser._actions if a.option_strings and a.dest not in ('help',)]


@pytest.mark.parametrize('name', sorted(EXECUTABLES))
def test_every_help_shows_its_defaults_and_choices(name, capsys):
    row = EXECUTABLES[name]
    parser = argparse.ArgumentParser(prog=row.name, formatter_class=HelpFormatter)
    resolve(row.add_arguments)(parser)
    text = ' '.join(parser.format_help().split())
    for action in _options(parser):
        if action.default not in (None, False, []):
            shown = ' '.join(map(str, action.default)) if isinstance(action.default, list) else action.default
            assert f'default: {shown}' in text, (name, action.dest)
        for choice in action.choices or ():
            assert str(choice) in text, (name, action.dest, choice)
    with pytest.raises(SystemExit):
        executable_main(name, ['--help'])
    defaults = [a for a in parser._actions if a.default not in (None, False, [], argparse.SUPPRESS)]
    assert ('(default: ' in capsys.readouterr().out) == bool(defaults)


def test_offline_help_lists_every_core(capsys):
    with pytest.raises(SystemExit):
        umbrella_main(['offline', '--help'])
    text = ' '.join(capsys.readouterr().out.split())
    assert f'choices: {", ".join(registered_cores())}' in text and '(default: panda feedback)' in text


@pytest.mark.graph
@pytest.mark.parametrize('composed', [False, True], ids=['processes', 'composed'])
def test_graph_ros_args_reach_every_node(ros_node, tmp_path, composed):
    # A namespace for the whole graph, as `--ros-args -r __ns:=` does for one node: every node of
    # the file moves under it (processes: each command line ends with the sections; composed:
    # the context's global arguments).
    graph = tmp_path / 'two.yaml'
    graph.write_text('nodes:\n'
                     '  - {package: sim_robots, executable: extra_finger, name: finger_a}\n'
                     '  - {package: sim_robots, executable: extra_finger, name: finger_b}\n')
    process = subprocess.Popen(
        [sys.executable, '-m', 'srl_bringup', 'graph', str(graph), '--logs', str(tmp_path / 'logs'),
         *(['--composed'] if composed else []), '--ros-args', '-r', '__ns:=/habits'],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for name in ('finger_a', 'finger_b'):
            assert ros_node.wait_for_node(f'/habits/{name}', timeout=60), name
    finally:
        process.send_signal(2)
        _, err = process.communicate(timeout=60)
    assert process.returncode == 0, err


@pytest.mark.parametrize('name', sorted(EXECUTABLES))
def test_the_help_of_a_node_starting_tool_explains_ros_args(name, capsys):
    with pytest.raises(SystemExit):
        executable_main(name, ['--help'])
    assert ('--ros-args ... [--]: ROS arguments' in capsys.readouterr().out) == EXECUTABLES[name].ros_args
