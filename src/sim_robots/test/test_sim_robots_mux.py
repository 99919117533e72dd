"""Per-DoF-group command mux core: priority, timeout fall-back, lock, groups, renames."""

from types import SimpleNamespace

import numpy as np
import pytest

from sim_robots.core.mux import (
    CommandMux,
    InputCommand,
    MuxInput,
    input_command,
    parse_list,
    parse_renames,
)
from srl_common.conversions import MODE_POSITION, MODE_VELOCITY, InvalidMessage

GROUPS = {'rotation': ('rotation',), 'extension': ('extension',)}


def gaze(value=0.7, ext=0.5, stamp_ns=100):
    return InputCommand(0.0, stamp_ns, ('rotation', 'extension'), np.array([MODE_POSITION, MODE_VELOCITY]),
                        np.array([value, ext]), 0.9, ('t1', (0.3, 0.0, 0.0), 'chest'))


def emg(value=-0.4, stamp_ns=200):
    return InputCommand(0.0, stamp_ns, ('dof1', 'dof2'), np.array([MODE_VELOCITY, MODE_VELOCITY]),
                        np.array([value, 0.1]), 1.0)


def mux(**kwargs):
    inputs = [MuxInput('gaze', 10, 0.2), MuxInput('emg', 20, 0.3, renames={'dof1': 'extension'})]
    return CommandMux(inputs, GROUPS, **kwargs)


def test_priority_selects_the_highest_fresh_input_per_group():
    m = mux()
    m.receive('gaze', 1.0, gaze())
    m.receive('emg', 1.0, emg())
    merged = m.merge(1.05)
    # EMG (priority 20) wins extension; only gaze drives rotation.
    assert merged.selected == ['gaze', 'emg']
    assert merged.dof_names == ['rotation', 'extension']
    assert merged.modes == [MODE_POSITION, MODE_VELOCITY]
    assert merged.values == pytest.approx([0.7, -0.4])
    assert merged.valid and merged.stamp_ns == 200 and merged.confidence == pytest.approx(0.9)
    assert merged.target[0] == 't1'


def test_timeout_falls_back_to_the_next_input_then_holds():
    m = mux()
    m.receive('gaze', 1.0, gaze())
    m.receive('emg', 1.1, emg())
    assert m.merge(1.15).selected == ['gaze', 'emg']
    # Gaze times out at 1.2: rotation is held (zero velocity), extension still EMG.
    merged = m.merge(1.25)
    assert merged.selected == ['', 'emg']
    assert merged.modes[0] == MODE_VELOCITY and merged.values[0] == 0.0
    # EMG times out at 1.4: everything held, the merged command says hold.
    merged = m.merge(1.45)
    assert merged.selected == ['', ''] and not merged.valid
    assert merged.values == [0.0, 0.0]
    # A fresh gaze command: gaze takes the extension back as the only fresh input.
    m.receive('gaze', 1.5, gaze(ext=-0.3, stamp_ns=300))
    assert m.merge(1.5).values == pytest.approx([0.7, -0.3])


def test_lock_blocks_inputs_below_its_priority():
    m = mux(lock_priority=15, lock_timeout=0.5)
    m.receive('gaze', 1.0, gaze())
    m.receive('emg', 1.0, emg())
    m.set_lock(1.0, True)
    assert m.merge(1.1).selected == ['', 'emg']
    m.set_lock(1.1, False)
    assert m.merge(1.15).selected == ['gaze', 'emg']
    m.set_lock(1.15, True)
    m.receive('gaze', 1.7, gaze(stamp_ns=300))
    # The lock expired after 0.5 s and EMG is stale: gaze drives both groups.
    assert m.merge(1.7).selected == ['gaze', 'gaze']


def test_invalid_command_removes_the_input():
    m = mux()
    m.receive('emg', 1.0, emg())
    m.receive('gaze', 1.0, gaze())
    m.receive('emg', 1.01, None)
    assert m.merge(1.02).selected == ['gaze', 'gaze']


def test_input_restricted_to_groups():
    inputs = [MuxInput('gaze', 30, 0.2, groups=('rotation',)), MuxInput('breath', 10, 0.2)]
    m = CommandMux(inputs, GROUPS)
    m.receive('gaze', 1.0, gaze())
    m.receive('breath', 1.0, gaze(value=0.1, ext=0.9))
    merged = m.merge(1.0)
    assert merged.selected == ['gaze', 'breath'] and merged.values == pytest.approx([0.7, 0.9])


def test_configuration_errors_are_refused():
    with pytest.raises(ValueError, match='exactly one'):
        CommandMux([MuxInput('a', 1, 0.1)], {'g1': ('x',), 'g2': ('x',)})
    with pytest.raises(ValueError, match='unique'):
        CommandMux([MuxInput('a', 1, 0.1), MuxInput('a', 2, 0.1)], GROUPS)
    with pytest.raises(ValueError, match='unknown groups'):
        CommandMux([MuxInput('a', 1, 0.1, groups=('nope',))], GROUPS)
    with pytest.raises(ValueError, match='from:to'):
        parse_renames('dof1')
    assert parse_renames(' dof1:extension, dof2:rotation') == {'dof1': 'extension', 'dof2': 'rotation'}
    assert parse_list('a, b,,c') == ('a', 'b', 'c')


def message(confidence=1.0, valid=True, values=(0.25,), target=None):
    """An SrlCommand as the mux node receives it (fields by name)."""
    point = target or (0.0, 0.0, 0.0)
    return SimpleNamespace(
        header=SimpleNamespace(stamp=SimpleNamespace(sec=1, nanosec=0), frame_id='chest'), source='emg',
        dof_names=['dof1'], dof_modes=bytes([MODE_VELOCITY]), values=np.array(values), valid=valid,
        confidence=confidence, has_target=target is not None, target_id='cup' if target else '',
        target=SimpleNamespace(x=point[0], y=point[1], z=point[2]))


def test_an_input_confidence_outside_0_1_is_refused_so_the_merged_command_never_carries_it():
    command = input_command(message(0.75, target=(0.3, 0.0, 0.0)), 10**9, 0.5)
    assert (command.stamp_ns, command.dof_names, command.values.tolist(), command.confidence) == (
        10**9, ('dof1',), [0.25], 0.75)
    assert command.target == ('cup', (0.3, 0.0, 0.0), 'chest') and command.received == 1.0
    for confidence in (float('nan'), float('inf'), -0.1, 1.5):
        with pytest.raises(InvalidMessage) as refused:
            input_command(message(confidence), 10**9, 0.5)
        assert refused.value.cause == 'confidence' and 'not in [0, 1]' in str(refused.value)
    # valid = false is a hold whatever else the message holds (NaN values, confidence, target).
    nan = float('nan')
    assert input_command(message(nan, False, (nan,), (nan, nan, nan)), 10**9, 0.5) is None
