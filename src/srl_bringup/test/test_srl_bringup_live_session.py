"""The full live run's parts: sessions merged on one clock, the per-pair split, the offline
options taken from the graph, and the offline == live comparison, on constructed bags."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from srl_bringup.live.report import compare_commands, ikns_tracking, offline_options, split_pair
from srl_bringup.live.session import PAIRS, LiveRun, live_graph
from srl_common.bag_types import srl_typestore
from srl_common.bags import BagError, MergedBags, MessageFactory, SessionBag, write_bag
from srl_common.offline import make_core

STORE = srl_typestore()
MAKE = MessageFactory(STORE)
T = STORE.types
COMMAND = 'srl_interfaces/msg/SrlCommand'
FLOAT = 'std_msgs/msg/Float64'
START = 1_767_225_600_000_000_000
MS = 1_000_000


def command(stamp_ns, values, valid=True):
    return T[COMMAND](
        header=MAKE.header(stamp_ns), source='ikns', dof_names=['closure'] * len(values),
        dof_modes=np.zeros(len(values), dtype=np.uint8), values=np.asarray(values, dtype=np.float64),
        valid=valid, confidence=np.float32(1.0), has_target=False, target_id='',
        target=T['geometry_msgs/msg/Point'](x=0.0, y=0.0, z=0.0))


def command_bag(path, rows, topic='/srl/command'):
    write_bag(path, [(topic, COMMAND, stamp, command(stamp, values, valid)) for stamp, values, valid in rows],
              STORE)


def test_merged_bags_yield_every_message_in_log_time_order(tmp_path):
    write_bag(tmp_path / 'a', [('/a', FLOAT, START + k * 30 * MS, T[FLOAT](data=float(k))) for k in range(5)])
    write_bag(tmp_path / 'b', [('/b', FLOAT, START + 10 * MS + k * 20 * MS, T[FLOAT](data=float(k)))
                               for k in range(6)])
    with SessionBag(tmp_path / 'a') as a, SessionBag(tmp_path / 'b') as b:
        merged = MergedBags([a, b])
        times = [t for _, t, _ in merged.raw_messages()]
        assert {t.name: t.count for t in merged.topics} == {'/a': 5, '/b': 6}
        assert merged.start_ns == START and merged.end_ns == START + 120 * MS + 1  # rosbags: last + 1 ns
    assert len(times) == 11 and times == sorted(times)


def test_merged_bags_refuse_a_topic_with_two_types(tmp_path):
    write_bag(tmp_path / 'a', [('/x', FLOAT, START, T[FLOAT](data=1.0))])
    command_bag(tmp_path / 'b', [(START, [0.5], True)], topic='/x')
    with SessionBag(tmp_path / 'a') as a, SessionBag(tmp_path / 'b') as b, pytest.raises(BagError) as error:
        MergedBags([a, b])
    assert '/x is std_msgs/msg/Float64' in str(error.value) and '--topics' in str(error.value)


@pytest.mark.graph
def test_play_publishes_two_bags_merged_on_one_clock(ros_node, tmp_path):
    write_bag(tmp_path / 'a', [('/live/a', FLOAT, START + k * 50 * MS, T[FLOAT](data=float(k)))
                               for k in range(10)])
    write_bag(tmp_path / 'b', [('/live/b', 'sensor_msgs/msg/JointState', START + 25 * MS + k * 50 * MS,
                                T['sensor_msgs/msg/JointState'](header=MAKE.header(START + k), name=['j'],
                                                                position=np.array([float(k)]),
                                                                velocity=np.array([]), effort=np.array([])))
                               for k in range(10)])
    arrivals = []
    ros_node.node.create_subscription(Float64, '/live/a', lambda m: arrivals.append(('a', m.data)), 100)
    # A reliable reader, as play's writers are: the test is that play delivers every message.
    ros_node.node.create_subscription(JointState, '/live/b', lambda m: arrivals.append(('b', m.position[0])),
                                      100)
    player = subprocess.Popen([sys.executable, '-m', 'srl_bringup', 'play', str(tmp_path / 'a'),
                               str(tmp_path / 'b'), '--clock', '--quiet', '--wait-subscribers', '60'],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert ros_node.spin_until(lambda: player.poll() is not None, timeout=120)
    assert player.returncode == 0, player.communicate()[1]
    # Sent before the player exited: taken by this process, however slowly.
    assert ros_node.spin_until(lambda: len(arrivals) == 20, timeout=20)
    # Each bag's messages arrive complete and in order, interleaved by their shared time base.
    assert [v for s, v in arrivals if s == 'a'] == list(range(10))
    assert [v for s, v in arrivals if s == 'b'] == list(range(10))
    assert 'published 20 messages on 2 topics' in player.communicate()[1]


def test_play_names_a_topic_in_none_of_the_bags(tmp_path):
    write_bag(tmp_path / 'a', [('/a', FLOAT, START, T[FLOAT](data=1.0))])
    write_bag(tmp_path / 'b', [('/b', FLOAT, START, T[FLOAT](data=1.0))])
    done = subprocess.run([sys.executable, '-m', 'srl_bringup', 'play', str(tmp_path / 'a'),
                           str(tmp_path / 'b'), '--topics', '/a', '/nope', '--quiet'],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 1
    assert done.stderr.strip().splitlines()[-1].startswith('play: no topic /nope in any of')
    assert 'Traceback' not in done.stderr


def test_compare_commands_counts_identical_shifted_and_timer_only_commands(tmp_path):
    period = 62_500_000  # one belt block
    offline = [(START + k * period, [0.1 * k], True) for k in range(10)]
    live = list(offline)
    live[4] = (live[4][0], [0.1 * 5], True)  # the value offline has one block later
    live.insert(6, (START + 6 * period + 1_000, [0.0], False))  # a hold timer between inputs
    live.append((START + 20 * period, [0.0], False))  # after the offline span: not compared
    del live[8]  # an input lost live
    command_bag(tmp_path / 'offline', offline)
    command_bag(tmp_path / 'live', live)
    agreement = compare_commands(tmp_path / 'live', tmp_path / 'offline')
    counts = agreement.identical, agreement.differing, agreement.live_only, agreement.offline_only
    assert counts == (8, 1, 1, 1)
    assert agreement.max_shift_s == pytest.approx(period * 1e-9)
    assert agreement.max_abs_difference == pytest.approx(0.1)
    assert agreement.identical_fraction == pytest.approx(8 / 9)


def test_split_pair_writes_the_pairs_topics_with_its_command_as_srl_command(tmp_path):
    ikns = next(p for p in PAIRS if p.hmi == 'ikns')
    rows = [(START + k * 20 * MS, [0.5], True) for k in range(3)]
    messages = [('/srl/command/ikns', COMMAND, s, command(s, v)) for s, v, _ in rows]
    messages += [('/srl/command/emg', COMMAND, s, command(s, [0.1, 0.2])) for s, _, _ in rows]
    messages += [('/ikns/true_swivel', FLOAT, s, T[FLOAT](data=0.2)) for s, _, _ in rows]
    write_bag(tmp_path / 'recording', sorted(messages, key=lambda m: m[2]), STORE)
    counts = split_pair(tmp_path / 'recording', ikns, tmp_path / 'ikns')
    assert counts == {'/srl/command': 3, '/ikns/true_swivel': 3}
    with pytest.raises(BagError, match='no /srl/command/gaze_breath recorded'):
        split_pair(tmp_path / 'recording', next(p for p in PAIRS if p.hmi == 'gaze_breath'), tmp_path / 'g')


def test_split_pair_renames_the_pouring_panda_and_adds_the_sessions_task_inputs(tmp_path):
    ekns = next(p for p in PAIRS if p.hmi == 'ekns')
    stamps = [START + k * 20 * MS for k in range(3)]
    joints = [T['sensor_msgs/msg/JointState'](header=MAKE.header(s), name=['panda_joint7'],
                                              position=np.zeros(1), velocity=np.zeros(1), effort=np.zeros(1))
              for s in stamps]
    recording = [('/srl/command/ekns', COMMAND, s, command(s, [0.5])) for s in stamps]
    recording += [('/pouring_panda/joint_states', 'sensor_msgs/msg/JointState', s, j)
                  for s, j in zip(stamps, joints, strict=True)]
    recording += [('/human/joint_states', 'sensor_msgs/msg/JointState', s, j)  # not the pair's
                  for s, j in zip(stamps, joints, strict=True)]
    write_bag(tmp_path / 'recording', sorted(recording, key=lambda m: m[2]), STORE)
    session = [('/human/joint_states', 'sensor_msgs/msg/JointState', s + MS, j)
               for s, j in zip(stamps, joints, strict=True)]
    session += [('/ikns/task/trial', 'std_msgs/msg/String', START, T['std_msgs/msg/String'](data='pouring'))]
    write_bag(tmp_path / 'session', sorted(session, key=lambda m: m[2]), STORE)
    counts = split_pair(tmp_path / 'recording', ekns, tmp_path / 'ekns', tmp_path / 'session')
    # The live bag reads like an offline one: /panda/joint_states, and the arm from the session.
    assert counts == {'/srl/command': 3, '/panda/joint_states': 3, '/human/joint_states': 3,
                      '/ikns/task/trial': 1}
    with SessionBag(tmp_path / 'ekns', topics=['/human/joint_states']) as bag:
        assert [t for _, t, _ in bag.messages()] == [s + MS for s in stamps]


def test_the_live_graph_runs_on_sim_time_and_the_offline_cores_take_its_parameters(tmp_path):
    run = LiveRun(tmp_path, calibration={'ikns': tmp_path / 'i.npz', 'emg': tmp_path / 'e.npz',
                                         'ekns': tmp_path / 'f.npz'})
    graph = live_graph(run)
    assert all(node.parameters['use_sim_time'] is True for node in graph.nodes)
    by_name = {node.label: node for node in graph.nodes}
    assert by_name['ikns_node'].parameters['calibration_file'] == str((tmp_path / 'i.npz').resolve())
    # Live and offline decode with one calibration: the markers do not make ikns_node recompute it.
    assert by_name['ikns_node'].parameters['auto_compute'] is False
    assert by_name['emg_node'].parameters['calibration_file'] == str((tmp_path / 'e.npz').resolve())
    cores, options = offline_options(graph, next(p for p in PAIRS if p.hmi == 'emg'))
    assert cores == ['emg', 'panda', 'feedback']
    assert options['panda']['mode'] == 'planar'
    # The ViPro node's params file is the Panda task's: the tool's x-z plane.
    assert make_core('feedback', STORE, **options['feedback']).params.kinematic_axes == ['x', 'z']
    assert all('use_sim_time' not in o for o in options.values())
    assert options['emg']['calibration_file'] == str((tmp_path / 'e.npz').resolve())
    # The chest display's core is the chest_display node's (no params file, its parameters) on the
    # XRA's topics and its own display topic, as the node's remappings.
    cores, options = offline_options(graph, next(p for p in PAIRS if p.hmi == 'gaze_breath'))
    assert cores == ['gaze_breath', 'planar_xra', 'feedback']
    assert options['feedback'] == {'params_files': [], 'robot_topic': '/planar_xra',
                                   'feedback_topic': '/chest_display',
                                   'publish_vipro': False, 'tactor_joint': 'xra_extension',
                                   'tactor_joint_rest': 0.0, 'range_of_motion': 0.4}
    node = by_name['chest_display']
    topics = options['feedback']
    assert node.remappings['feedback/haptic_display'] == f"{topics['feedback_topic']}/haptic_display"
    assert node.remappings['robot/joint_states'] == f"{options['feedback']['robot_topic']}/joint_states"
    # EKNS: its calibration, not recomputed live; the pouring Panda's core with the node's defaults.
    assert by_name['ekns_node'].parameters['calibration_file'] == str((tmp_path / 'f.npz').resolve())
    assert by_name['ekns_node'].parameters['auto_compute'] is False
    cores, options = offline_options(graph, next(p for p in PAIRS if p.hmi == 'ekns'))
    assert cores == ['ekns', 'panda'] and options['panda'] == {'params_files': []}
    assert options['ekns']['output_mapping'] == 'velocity'


def test_ikns_tracking_correlates_the_trial_commands_with_the_true_swivel(tmp_path):
    stamps = START + np.arange(50) * 20 * MS
    swivel = 0.4 * np.sin(np.arange(50) / 8)
    trial = list(zip(stamps.tolist(), swivel, strict=True))
    messages = [('/ikns/true_swivel', FLOAT, s, T[FLOAT](data=float(v))) for s, v in trial]
    # Commands before the trial (calibration) do not count; inside, c = 0.5 - swivel.
    messages += [('/srl/command', COMMAND, s, command(s, [0.5 - v])) for s, v in trial]
    messages += [('/srl/command', COMMAND, START - 1_000 * MS, command(START - 1_000 * MS, [0.9]))]
    write_bag(tmp_path / 'out', sorted(messages, key=lambda m: m[2]), STORE)
    result = ikns_tracking(tmp_path / 'out')
    assert result['trial_commands'] == 50
    assert result['swivel_correlation'] == pytest.approx(-1.0)
    assert result['command_range'] == pytest.approx([0.5 - swivel.max(), 0.5 - swivel.min()])


def test_the_demo_entry_point_is_installed():
    from srl_common.processes import executable_path

    assert Path(executable_path('srl_bringup', 'demo')).is_file()


def test_reports_are_written_atomically_and_as_strict_json(tmp_path):
    import json

    from srl_bringup.evaluation.reports import write_json

    write_json(tmp_path / 'r.json', {'shift': float('inf'), 'values': [1.0, float('nan')], 'n': 3})
    assert json.loads((tmp_path / 'r.json').read_text()) == {'shift': None, 'values': [1.0, None], 'n': 3}
    with pytest.raises(TypeError):
        write_json(tmp_path / 'r.json', {'not json': object()})
    # The failed write left the earlier file whole and no temporary file behind.
    assert json.loads((tmp_path / 'r.json').read_text())['n'] == 3
    assert [p.name for p in tmp_path.iterdir()] == ['r.json']
