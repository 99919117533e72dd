"""``srl_common.fast_encode.serialize_command`` against rosbags' serialiser: the same bytes for
commands of every shape (0 to 4 DoFs, names of 0 to 7 bytes and non-ASCII, empty and long
strings in every string field, valid or not, with and without a target, stamps at the int32
limits), and None (rosbags' turn) for a message whose sequences are not numpy arrays."""

from __future__ import annotations

import numpy as np
import pytest

from srl_common.bag_types import srl_typestore
from srl_common.bags import MessageFactory
from srl_common.commands import CommandOutput
from srl_common.fast_encode import SRL_COMMAND, serialize_command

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
    for command in _commands(np.random.default_rng(seed), 400):
        msg = MAKE.command(command)
        expected = STORE.serialize_cdr(msg, SRL_COMMAND)
        assert serialize_command(msg) == bytes(expected)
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
