"""Bag round trip through our writer, and the tools' clear errors for unusable bags."""

import subprocess
import sys

import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_types_from_msg

from srl_common.bag_types import open_bag_writer, srl_typestore
from srl_common.bags import BagError, SessionBag, write_bag

COMMAND = 'srl_interfaces/msg/SrlCommand'


def command(typestore, index):
    t = typestore.types
    return t[COMMAND](
        header=t['std_msgs/msg/Header'](
            stamp=t['builtin_interfaces/msg/Time'](sec=index, nanosec=7), frame_id='f'
        ),
        source='emg',
        dof_names=['dof1', 'dof2'],
        dof_modes=np.array([0, 1], dtype=np.uint8),
        values=np.array([0.25 * (index % 4), -0.5]),
        valid=True,
        confidence=np.float32(0.5),
        has_target=False,
        target_id='',
        target=t['geometry_msgs/msg/Point'](x=0.0, y=0.0, z=0.0),
    )


@pytest.fixture
def bag(tmp_path):
    typestore = srl_typestore()
    path = tmp_path / 'session'
    write_bag(
        path, [('/srl/command', COMMAND, 1_000 + i, command(typestore, i)) for i in range(5)], typestore
    )
    return path


def test_our_bag_reads_back_with_rosbags_and_mcap_ros2(bag):
    typestore = srl_typestore()
    with Reader(bag) as reader:
        read = [(t, typestore.deserialize_cdr(d, c.msgtype)) for c, t, d in reader.messages()]
    assert [t for t, _ in read] == [1_000 + i for i in range(5)]
    assert [m.header.stamp.sec for _, m in read] == list(range(5))
    assert [float(m.values[0]) for _, m in read] == [0.0, 0.25, 0.5, 0.75, 0.0]

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(next(bag.glob('*.mcap')), 'rb') as stream:
        independent = list(make_reader(stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    assert [m.log_time for _, _, m, _ in independent] == [1_000 + i for i in range(5)]
    assert [list(d.dof_names) for _, _, _, d in independent] == [['dof1', 'dof2']] * 5
    assert [d.values[1] for _, _, _, d in independent] == [-0.5] * 5
    _, channel, _, decoded = independent[3]
    assert decoded.source == 'emg' and channel.topic == '/srl/command'


def test_session_bag_gives_messages_in_log_time_order(tmp_path):
    typestore = srl_typestore()
    path = tmp_path / 'two'
    write_bag(
        path,
        [
            ('/a', COMMAND, 30, command(typestore, 3)),
            ('/b', COMMAND, 10, command(typestore, 1)),
            ('/a', COMMAND, 20, command(typestore, 2)),
        ],
        typestore,
    )
    with SessionBag(path) as session:
        assert [(topic, t) for topic, t, _ in session.messages()] == [('/b', 10), ('/a', 20), ('/a', 30)]


def corrupt(path):
    mcap = next(path.glob('*.mcap'))
    mcap.write_bytes(b'\x89MCAP0\r\n' + bytes(range(256)) * 4)


def truncate(path):
    mcap = next(path.glob('*.mcap'))
    mcap.write_bytes(mcap.read_bytes()[:200])


def make_foreign(path):
    import shutil

    shutil.rmtree(path)
    typestore = srl_typestore()
    typestore.register(get_types_from_msg('float64 level', 'foreign_pkg/msg/Level'))
    with open_bag_writer(path) as writer:
        connection = writer.add_connection('/level', 'foreign_pkg/msg/Level', typestore=typestore)
        writer.write(
            connection,
            5,
            typestore.serialize_cdr(
                typestore.types['foreign_pkg/msg/Level'](level=1.0), 'foreign_pkg/msg/Level'
            ),
        )


@pytest.mark.parametrize(
    ('damage', 'topics', 'words'),
    [
        (corrupt, (), 'corrupt or truncated'),
        (truncate, (), 'corrupt or truncated'),
        (make_foreign, (), 'unknown message type foreign_pkg/msg/Level'),
        (None, ('/not/there',), 'no topic /not/there'),
    ],
)
def test_unusable_bags_raise_one_clear_error(bag, damage, topics, words):
    if damage:
        damage(bag)
    with pytest.raises(BagError, match=words), SessionBag(bag, topics=topics) as session:
        list(session.messages())


@pytest.mark.parametrize('tool', ['play', 'offline', 'evaluate'])
@pytest.mark.parametrize('damage', ['truncate', 'foreign', 'missing'])
def test_tools_report_unusable_bags_without_a_traceback(bag, tmp_path, tool, damage):
    {'truncate': truncate, 'foreign': make_foreign, 'missing': lambda p: None}[damage](bag)
    extra = {
        'play': ['--topics', '/not/there'] if damage == 'missing' else ['--quiet'],
        'offline': [str(tmp_path / 'out')],
        'evaluate': ['--out', str(tmp_path / 'ev')],
    }[tool]
    if damage == 'missing' and tool == 'offline':
        extra += ['--cores', 'feedback']  # its /panda/* inputs are not in the bag
    result = subprocess.run(
        [sys.executable, '-m', 'srl_bringup', tool, str(bag), *extra],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 1, result.stdout + result.stderr
    assert 'Traceback' not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'{tool}: {bag}'), result.stderr


def test_sqlite3_bags_are_read_too(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer

    typestore = srl_typestore()
    with Writer(tmp_path / 'sqlite', version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        connection = writer.add_connection('/srl/command', COMMAND, typestore=typestore)
        for i in range(3):
            writer.write(connection, 100 + i, typestore.serialize_cdr(command(typestore, i), COMMAND))
    with SessionBag(tmp_path / 'sqlite', topics=['/srl/command']) as session:
        assert [(t, m.header.stamp.sec) for _, t, m in session.messages()] == [(100, 0), (101, 1), (102, 2)]
