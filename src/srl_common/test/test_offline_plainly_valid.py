"""``offline.plainly_valid`` (the engine's quick acceptance of a command) against
``conversions.command_arrays`` (the full check it short-cuts): over random commands, valid and
broken in every way ``command_arrays`` refuses (unknown mode, NaN, infinity, out of range by a
hair, length mismatches) and of other sequence types, a command it accepts is one
``command_arrays`` accepts; and it accepts the plain commands the cores write."""

from __future__ import annotations

import numpy as np
import pytest

from srl_common.bag_types import srl_typestore
from srl_common.bags import MessageFactory
from srl_common.commands import CommandOutput
from srl_common.conversions import InvalidMessage, command_arrays
from srl_common.offline import plainly_valid

MAKE = MessageFactory(srl_typestore())


def _accepted(msg) -> bool:
    try:
        command_arrays(msg)
    except InvalidMessage:
        return False
    return True


@pytest.mark.parametrize('seed', range(3))
def test_what_it_accepts_command_arrays_accepts(seed):
    rng = np.random.default_rng(seed)
    accepted = refused = 0
    for _ in range(3000):
        dofs = int(rng.integers(0, 4))
        modes = rng.integers(0, 2, size=dofs)
        values = np.where(modes == 0, rng.uniform(0, 1, dofs), rng.uniform(-1, 1, dofs))
        msg = MAKE.command(CommandOutput.make(0, 'x', [f'd{i}' for i in range(dofs)], modes, values, True))
        if dofs and rng.random() < 0.5:
            broken = int(rng.integers(0, 8))
            index = int(rng.integers(0, dofs))
            if broken == 0:
                msg.dof_modes[index] = int(rng.integers(2, 256))
            elif broken == 1:
                msg.values[index] = np.nan
            elif broken == 2:
                msg.values[index] = rng.choice([np.inf, -np.inf])
            elif broken == 3:
                msg.values[index] = np.nextafter(1.0, 2.0)
            elif broken == 4:
                low = 0.0 if msg.dof_modes[index] == 0 else -1.0
                msg.values[index] = np.nextafter(low, -2.0)
            elif broken == 5:
                msg.dof_names = [*msg.dof_names, 'extra']
            elif broken == 6:
                msg.values = msg.values.tolist()  # another sequence type: left to command_arrays
            else:
                msg.dof_modes = msg.dof_modes[:-1]
        if plainly_valid(msg):
            accepted += 1
            assert _accepted(msg)
        else:
            refused += not _accepted(msg)
    assert accepted >= 1000 and refused >= 500  # both sides ran


def test_it_accepts_plain_commands():
    for mode, value in ((0, 0.0), (0, 1.0), (1, -1.0), (1, 1.0), (1, 0.0)):
        assert plainly_valid(MAKE.command(CommandOutput.make(5, 'ikns', ['a'], [mode], [value], True)))
    assert plainly_valid(MAKE.command(CommandOutput.make(5, 'ikns', [], [], [], False)))
