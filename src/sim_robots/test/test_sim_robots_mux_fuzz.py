"""Fuzz suite of the command mux core (hypothesis; srl_common.fuzzing) with the installed
parameters: hostile sequences of SrlCommands on every input (through ``input_command``, the
node's own adapter), srl/mux/lock and the check timer. Nothing but the documented
``InvalidMessage`` escapes; every command the mux publishes (``MergedCommand.output``) passes
``check_command`` and is stamped no further ahead of the node clock than max_command_age; and
fresh valid commands on one input afterwards are forwarded again, exactly."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
from ament_index_python.packages import get_package_share_directory
from hypothesis import example, given
from hypothesis import strategies as st

from sim_robots.core.mux import CommandMux, MergedCommand, input_command, mux_from_parameters
from sim_robots.parameters import command_mux_specs
from srl_common.conversions import InvalidMessage
from srl_common.fuzz_messages import (
    good_command,
    srl_commands,
)
from srl_common.fuzzing import (
    T0_NS,
    Event,
    Stamp,
    check_command,
    events,
    fuzz_settings,
)
from srl_common.parameters import resolve_parameters

MS = 1_000_000
#: Every DoF of the installed groups, and the EMG DoFs an input may rename.
DOFS = ('rotation', 'extension', 'closure', 'velocity', 'orientation', 'radius', 'dof1', 'dof2')


@cache
def params():
    path = Path(get_package_share_directory('sim_robots')) / 'config' / 'command_mux.yaml'
    return resolve_parameters(command_mux_specs(), 'command_mux', (str(path),))


def inputs(names: list[str]) -> dict[str, st.SearchStrategy]:
    return {**{f'input.{name}': srl_commands(DOFS, (name, 'emg', 'mux')) for name in names},
            'lock': st.booleans(), 'tick': st.none()}


def check_published(merged: MergedCommand | None, now_ns: int, max_age: float) -> MergedCommand | None:
    if merged is None:
        return None
    output = merged.output(now_ns)
    check_command(output)
    assert output.source == 'mux' and output.stamp_ns <= now_ns + round(max_age * 1e9)
    return merged


def deliver(mux: CommandMux, p, event: Event, now_ns: int) -> MergedCommand | None:
    now = now_ns * 1e-9
    if event.kind == 'lock':
        return mux.on_lock(now, event.payload)
    if event.kind == 'tick':
        return mux.on_tick(now)
    name = event.kind.removeprefix('input.')
    try:
        command = input_command(event.payload.at(now_ns), now_ns, p.max_command_age)
    except InvalidMessage as error:  # the documented refusal (reported, nothing published)
        assert error.cause and str(error)
        return None
    return mux.on_input(name, now, command)


def command(name: str, valid: bool = True, values: float = 0.5, target: float = 0.3,
            confidence: float = 1.0) -> Event:
    draft = good_command(('rotation', 'extension'), (0, 1), (values, values), name, target=(target, 0.0, 0.0))
    draft.fields.update(valid=valid, confidence=np.float32(confidence))
    return Event(10 * MS, f'input.{name}', draft)


NAN = float('nan')


@fuzz_settings(max_examples=60)
@given(sequence=events(inputs(list(params().input_names))))
@example(sequence=[command('gaze_breath', target=NAN)])  # issue 18 item 6: no NaN target forwarded
@example(sequence=[command('emg', confidence=NAN)])  # nor a NaN confidence
@example(sequence=[command('gaze_breath'),  # item 5: not valid, whatever else it holds
                   command('gaze_breath', valid=False, values=NAN, target=NAN)])
def test_the_mux_survives_hostile_inputs_and_forwards_good_ones_again(sequence):
    p = params()
    mux = mux_from_parameters(p)
    now_ns = T0_NS
    for event in sequence:
        now_ns += event.advance_ns
        check_published(deliver(mux, p, event, now_ns), now_ns, p.max_command_age)
    # The operator unlocks; EMG streams at 100 Hz for longer than any input timeout, with ticks.
    check_published(mux.on_lock(now_ns * 1e-9, False), now_ns, p.max_command_age)
    published = []
    for k in range(50):
        now_ns += 10 * MS
        values = [0.5 * np.sin(0.1 * k), -0.3]
        command = input_command(good_command(('dof1', 'dof2'), (1, 1), values, 'emg', Stamp(0)).at(now_ns),
                                now_ns, p.max_command_age)
        published.append(check_published(mux.on_input('emg', now_ns * 1e-9, command), now_ns,
                                         p.max_command_age))
        check_published(mux.on_tick(now_ns * 1e-9), now_ns, p.max_command_age)
    last = published[-1]
    assert last is not None and last.valid and last.stamp_ns == now_ns
    assert last.selected[list(mux.groups).index('emg')] == 'emg'
    merged = dict(zip(last.dof_names, last.values, strict=True))
    assert [merged['dof1'], merged['dof2']] == values
    assert all(v == 0.0 for d, v in merged.items() if d not in ('dof1', 'dof2'))  # the other groups hold
