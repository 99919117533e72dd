"""Fuzz suite of the EMG runner (hypothesis; srl_common.fuzzing): hostile sequences on every
input (emg/raw blocks of any counts, rate, sequence, stamp and samples; srl/calibration/phase;
the stale-input timer; the calibration services) never raise (a refused block is the Step's
refusal, a refused calibration a ValueError as the service expects), every command passes
``check_command``, every envelope block is finite, and a healthy stream afterwards gives valid
commands again."""

from __future__ import annotations

import numpy as np
from hypothesis import example, given
from hypothesis import strategies as st

from emg_node.core.runner import EmgRunner, EnvelopeOutput, Problem, Step
from emg_node.core.synergies import EmgCalibration
from emg_node.parameters import resolve
from srl_common.conversions import InvalidMessage
from srl_common.fuzz_messages import (
    calibration_phases,
    sample_block_fields,
    sample_blocks,
)
from srl_common.fuzzing import (
    T0_NS,
    Y2038_S,
    Draft,
    Event,
    S,
    Stamp,
    absolute,
    check_command,
    check_finite,
    check_stamp_ns,
    events,
    fuzz_settings,
)

FS = 2048.0
BLOCK = 64
CHANNELS = 4
SMALL = {'electrode_grids': ['2x2']}  # 4 channels, as test_emg_runner
VARIANTS = ({}, {'publish_envelope': False, 'v_max': 0.5},
            {'calibrate_from_markers': False, 'input_timeout': 0.05})


def identity_calibration(settings) -> EmgCalibration:
    """W = I (test_emg_runner): c1 = z0 - z1, c2 = z2 - z3."""
    return EmgCalibration(
        layout=settings.layout, preprocessing=settings.preprocessing, synergy_matrix=np.eye(4),
        rest_level=np.zeros(4), activity_threshold=0.0, tau=np.ones((2, 2)), c_min=np.full(2, 0.1),
        c_max=np.full(2, 0.9), calibration_max=np.ones(2), excluded=np.zeros(4, bool),
        auto_excluded=np.zeros(4, bool), mean_frames=1)


INPUTS = {
    'block': sample_blocks(CHANNELS, BLOCK, FS, 1e-3, frame_id='grids'),
    'phase': calibration_phases('emg', ('rest', 'dof_positive', 'dof_negative'), ('ikns', 'gaze_breath')),
    'tick': st.none(),
    'call': st.sampled_from(('start_calibration', 'stop_calibration', 'compute_calibration')),
}


def deliver(runner: EmgRunner, event: Event, now_ns: int) -> Step:
    if event.kind == 'block':
        return runner.block(event.payload.at(now_ns), now_ns)
    if event.kind == 'phase':
        return runner.phase(event.payload.at(now_ns), now_ns)
    if event.kind == 'tick':
        return runner.tick(now_ns)
    try:  # the calibration service's handler: ValueError is its refusal
        getattr(runner, event.payload)(*(('fuzz',) if event.payload == 'start_calibration' else ()))
    except ValueError as error:
        assert str(error)
    return Step()


def check_step(runner: EmgRunner, step: Step, now_ns: int) -> None:
    tolerance_ns = round(runner.settings.time_jump_tolerance * 1e9)
    for command in step.commands:
        check_command(command)
        assert command.stamp_ns <= now_ns + tolerance_ns, 'a command stamped ahead of the node clock'
    for envelope in step.envelopes:
        assert isinstance(envelope, EnvelopeOutput) and envelope.frames.shape[1] == CHANNELS
        check_finite(envelope.frames, envelope.frame_rate, what='envelope')
        check_stamp_ns(envelope.stamp_ns, 'envelope stamp')
    assert step.refusal is None or (isinstance(step.refusal, InvalidMessage) and str(step.refusal))
    assert all(isinstance(p, Problem) and p.cause and p.message for p in step.problems)


def good_run(runner: EmgRunner, now_ns: int, blocks: int = 40) -> list:
    """A healthy 2048 Hz source: 64-sample blocks of 1 mV sines, contiguous stamps, sequence
    counting from 0 (a restarted device), the node clock at each block's last sample."""
    commands, start_ns = [], now_ns
    t = np.arange(BLOCK * blocks) / FS
    samples = 1e-3 * np.sin(2 * np.pi * 128.0 * t)[:, None] * np.array([1.0, 0.2, 0.5, 0.8])
    for k in range(blocks):
        stamp_ns = start_ns + round(k * BLOCK * 1e9 / FS)
        now_ns = start_ns + round((k + 1) * BLOCK * 1e9 / FS)
        msg = Draft('srl_interfaces/msg/SampleBlock', Stamp(stamp_ns - now_ns), 'grids', sample_block_fields(
            samples[k * BLOCK:(k + 1) * BLOCK], CHANNELS, BLOCK, FS, k)).at(now_ns)
        step = runner.block(msg, now_ns)
        check_step(runner, step, now_ns)
        assert step.refusal is None, step.refusal
        commands += step.commands
    return commands


def block(stamp: Stamp, level: float, sequence: int) -> Event:
    data = np.full((BLOCK, CHANNELS), level)
    return Event(BLOCK * S // 2048, 'block', Draft('srl_interfaces/msg/SampleBlock', stamp, 'grids',
                                                  sample_block_fields(data, CHANNELS, BLOCK, FS, sequence)))


@fuzz_settings(max_examples=120)
@given(variant=st.sampled_from(VARIANTS), sequence=events(INPUTS))
@example(variant={}, sequence=[block(absolute(Y2038_S, k), 1e-3, k) for k in range(5)])  # issue 18 item 9
@example(variant={}, sequence=[block(Stamp(0), 1e300, k) for k in range(8)])  # item 10: absurd samples
@example(variant={}, sequence=[block(Stamp(0), 9.99, k) for k in range(8)])  # the plausible limit
def test_emg_runner_survives_hostile_input_and_recovers(variant, sequence):
    runner = EmgRunner(resolve(overrides={**SMALL, **variant}))
    runner.use(identity_calibration(runner.settings))
    now_ns = T0_NS
    for event in sequence:
        now_ns += event.advance_ns
        check_step(runner, deliver(runner, event, now_ns), now_ns)
    commands = good_run(runner, now_ns)
    assert runner.decoder is not None and commands and all(c.valid for c in commands[-5:]), commands[-1]
