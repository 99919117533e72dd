"""``srl_common.fast_encode.serialize_command`` against rosbags' serialiser: the same bytes for
commands of every shape (0 to 4 DoFs, names of 0 to 7 bytes and non-ASCII, empty and long
strings in every string field, valid or not, with and without a target, stamps at the int32
limits), and None (rosbags' turn) for a message whose sequences are not numpy arrays; the
one-shot ``MessageFactory.command`` against filling an empty message; and ``write_bag``'s MCAP
message writer against rosbags' ``Writer.write`` (every file of the bags byte-equal)."""

from __future__ import annotations

import numpy as np
import pytest

from srl_common.bag_types import srl_typestore
from srl_common.bags import McapMessageWriter, MessageFactory, write_bag
from srl_common.commands import CommandOutput
from srl_common.fast_encode import SRL_COMMAND, CommandSerializer, serialize_command

STORE = srl_typestore()
MAKE = MessageFactory(STORE)
WORDS = ['', 'a', 'ab', 'abc', 'dof1', 'closure', 'rotación', 'x' * 37]


def _commands(rng: np.random.Generator, count: int):
    for _ in range(count):
        dofs = int(rng.integers(0, 5))
        target = rng.normal(size=3) if rng.random() < 0.5 else None
        yield CommandOutput.make(
            int(rng.integers(0, 2**31 - 1)) * 10**9 + int(rng.integers(0, 10**9)),
            str(rng.choice(WORDS)), [str(rng.choice(WORDS)) for _ in range(dofs)],
            rng.integers(0, 2, size=dofs), rng.uniform(-1, 1, size=dofs), bool(rng.random() < 0.7),
            float(rng.random()), frame_id=str(rng.choice(WORDS)), target_id=str(rng.choice(WORDS)),
            target=target)


@pytest.mark.parametrize('seed', range(3))
def test_commands_serialise_to_rosbags_bytes(seed):
    cached = CommandSerializer()
    cached.LAYOUTS = 8  # forgotten and rebuilt along the way
    commands = list(_commands(np.random.default_rng(seed), 400))
    for command in commands + commands[::-1]:  # the second pass reuses the layouts
        msg = MAKE.command(command)
        expected = STORE.serialize_cdr(msg, SRL_COMMAND)
        assert serialize_command(msg) == bytes(expected)
        assert cached(msg) == bytes(expected)
        assert STORE.deserialize_cdr(serialize_command(msg), SRL_COMMAND).dof_names == list(command.dof_names)


def test_stamps_at_the_limits_and_a_confidence_of_a_python_float():
    command = CommandOutput.make(0, 'ikns', ['closure'], [0], [0.5], True)
    msg = MAKE.command(command)
    for sec, nanosec in ((0, 0), (2**31 - 1, 999_999_999), (-1, 5)):
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        msg.confidence = 0.1
        assert serialize_command(msg) == bytes(STORE.serialize_cdr(msg, SRL_COMMAND))


def test_other_field_types_are_left_to_rosbags():
    msg = MAKE.command(CommandOutput.make(0, 'ikns', ['closure'], [0], [0.5], True))
    msg.values = [0.5]
    assert serialize_command(msg) is None
    msg = MAKE.command(CommandOutput.make(0, 'ikns', ['closure'], [0], [0.5], True))
    msg.dof_modes = np.array([0], dtype=np.int64)
    assert serialize_command(msg) is None


def _fields(msg):
    """Every field of a rosbags message, recursively, with numpy arrays as (dtype, values)."""
    if hasattr(msg, '__dataclass_fields__'):
        return tuple((name, _fields(getattr(msg, name))) for name in msg.__dataclass_fields__)
    if isinstance(msg, np.ndarray):
        return (str(msg.dtype), msg.tolist())
    return (type(msg).__name__, msg)


@pytest.mark.parametrize('seed', range(2))
def test_the_factory_builds_what_filling_the_message_gives(seed):
    # MessageFactory.command builds the message at once; fill_command_message (the live node's
    # path) on an empty one is the reference: every field, its type and dtype equal.
    for command in _commands(np.random.default_rng(10 + seed), 300):
        assert _fields(MAKE.command(command)) == _fields(MAKE.command_by_filling(command))


def _bag_files(path):
    return {p.relative_to(path).as_posix(): p.read_bytes() for p in sorted(path.rglob('*')) if p.is_file()}


def test_bags_written_with_the_fast_message_writer_equal_rosbags_writes(tmp_path, monkeypatch):
    # The same messages (commands serialised, recorded bytes of two other topics; over 2 MiB, so
    # chunks close mid-run) through write_bag twice: with McapMessageWriter, and with rosbags'
    # Writer.write; every file of the two bags byte for byte (same bag name, separate folders).
    rng = np.random.default_rng(5)
    messages = []
    for i, command in enumerate(_commands(rng, 2500)):
        time_ns = 10**9 + i * 10**7
        messages.append(('/srl/command', SRL_COMMAND, time_ns, MAKE.command(command)))
        text = STORE.types['std_msgs/msg/String'](data='x' * int(rng.integers(0, 2000)))
        messages.append(('/raw', 'std_msgs/msg/String', time_ns + 1,
                         bytes(STORE.serialize_cdr(text, 'std_msgs/msg/String'))))
    messages.append(('/late', 'std_msgs/msg/String', 5, bytes(STORE.serialize_cdr(
        STORE.types['std_msgs/msg/String'](data='early stamp, written last'), 'std_msgs/msg/String'))))
    qos = lambda topic: []  # noqa: E731 -- no QoS profiles: the bags differ only in the write path
    write_bag(tmp_path / 'fast' / 'bag', messages, STORE, offered_qos=qos)
    monkeypatch.setattr(McapMessageWriter, 'for_writer', classmethod(lambda cls, writer: writer.write))
    write_bag(tmp_path / 'rosbags' / 'bag', messages, STORE, offered_qos=qos)
    fast, reference = _bag_files(tmp_path / 'fast' / 'bag'), _bag_files(tmp_path / 'rosbags' / 'bag')
    assert list(fast) == list(reference) and sum(map(len, fast.values())) > 2 * 2**20
    assert fast == reference


def test_a_repeated_layout_reuses_its_bytes_and_stays_exact():
    # One layout (a decoder's stream: the same names, modes, flags), new stamps, values, targets.
    rng = np.random.default_rng(9)
    cached = CommandSerializer()
    for i in range(300):
        command = CommandOutput.make(i * 10**7, 'ikns', ['closure', 'rotación'], [0, 1],
                                     [rng.random(), rng.uniform(-1, 1)], True, 1.0, target_id='cup',
                                     target=rng.normal(size=3))
        msg = MAKE.command(command)
        assert cached(msg) == bytes(STORE.serialize_cdr(msg, SRL_COMMAND))
    assert len(cached._layouts) == 1
