"""srl_common.fuzzing, the fuzz suites' strategies and output checks: the checks refuse what
must never be published, the strategies reach both healthy and hostile fields, and a
derandomized test draws the same examples whatever else the session has imported."""

from __future__ import annotations

import importlib.util
import math
import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from srl_common.commands import CommandOutput
from srl_common.conversions import InvalidMessage, command_arrays, stamp_to_nanoseconds
from srl_common.fuzz_messages import (
    srl_commands,
)
from srl_common.fuzzing import (
    INT32_MAX,
    T0_NS,
    S,
    Stamp,
    absolute,
    check_command,
    check_stamp_ns,
    fuzz_settings,
)


def command(values=(0.5,), modes=(0,), stamp_ns=T0_NS, confidence=1.0, target=None, names=('closure',)):
    return CommandOutput.make(stamp_ns, 'ikns', names, modes, values, True, confidence,
                              target=None if target is None else np.array(target))


def test_check_command_passes_a_good_command_and_a_hold_and_refuses_what_must_not_be_published():
    check_command(command())
    check_command(CommandOutput.make(T0_NS, 'emg', ('dof1', 'dof2'), (1, 1), (-1.0, 1.0), False))
    for bad, cause in ((command(values=(math.nan,)), 'non_finite'), (command(values=(-0.1,)), 'range'),
                       (command(modes=(2,)), 'mode'), (command(values=(0.5, 0.5)), 'length')):
        with pytest.raises(InvalidMessage) as refused:
            check_command(bad)
        assert refused.value.cause == cause
    for bad in (command(target=(0.0, math.inf, 0.0)), command(confidence=math.nan), command(confidence=1.5),
                command(names=('a', 'a'), modes=(0, 0), values=(0.1, 0.2)),
                command(stamp_ns=(INT32_MAX + 1) * S)):
        with pytest.raises(AssertionError):
            check_command(bad)


def test_stamps_relative_to_the_node_clock_and_absolute_ones():
    assert Stamp(-5).at(T0_NS) == divmod(T0_NS - 5, S) and absolute(3, 2 * S).at(T0_NS) == (3, 2 * S)
    assert stamp_to_nanoseconds(absolute(INT32_MAX, 2**32 - 1).time(0)) == INT32_MAX * S + 2**32 - 1
    check_stamp_ns(INT32_MAX * S + S - 1)
    with pytest.raises(AssertionError, match='does not fit'):
        check_stamp_ns(INT32_MAX * S + 2**32 - 1)


def test_commands_are_drawn_healthy_and_hostile():
    seen = set()

    @fuzz_settings(max_examples=200)
    @given(srl_commands(('rotation', 'extension')))
    def draw(draft):
        msg = draft.at(T0_NS)
        try:
            command_arrays(msg)
            healthy = msg.valid and all(math.isfinite(v) for v in (msg.target.x, msg.target.y, msg.target.z))
            seen.add('healthy' if healthy else 'spoilt_but_well_formed')
        except InvalidMessage as error:
            seen.add(error.cause)

    draw()
    assert {'healthy', 'spoilt_but_well_formed', 'length', 'non_finite', 'range', 'mode'} <= seen, seen


def test_derandomized_draws_do_not_depend_on_the_modules_the_session_loaded(tmp_path):
    def examples() -> list:
        drawn = []

        @fuzz_settings(max_examples=100)
        @given(st.lists(st.floats(), min_size=20, max_size=20), st.integers(), st.text(max_size=5))
        def draw(floats, integer, text):
            drawn.append((np.array(floats).tobytes(), integer, text))  # bytes: NaN == NaN

        draw()
        return drawn

    before = examples()
    # A local module full of constants Hypothesis would otherwise pick up and mix into its draws.
    module_path = tmp_path / 'srl_fuzz_constants_probe.py'
    values = ', '.join(f'{k}.0625, {k * 7919}, "p{k}"' for k in range(300))
    module_path.write_text(f'VALUES = [{values}]\n')
    spec = importlib.util.spec_from_file_location('srl_fuzz_constants_probe', module_path)
    probe = importlib.util.module_from_spec(spec)
    sys.modules['srl_fuzz_constants_probe'] = probe
    try:
        spec.loader.exec_module(probe)
        assert examples() == before
    finally:
        del sys.modules['srl_fuzz_constants_probe']
