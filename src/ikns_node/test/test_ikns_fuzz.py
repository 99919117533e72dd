"""Fuzz suite of the IKNS and EKNS runners (hypothesis; srl_common.fuzzing): hostile sequences
on every input (human/joint_states or human/foot_joint_states, human/hand_pose,
srl/calibration/phase, the stale-input timer and the calibration services) never raise
(a refusal is a ``Step.refused`` entry), every command passes ``check_command`` and is stamped
no later than time_jump_tolerance ahead of the node clock, and a healthy stream afterwards
decodes valid commands again."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
from hypothesis import example, given
from hypothesis import strategies as st

from ikns_node.core import simulation as sim
from ikns_node.core.arm_model import HUMAN_ARM_JOINTS, HumanArmModel
from ikns_node.core.calibration import calibrate
from ikns_node.core.ekns import EknsCalibration
from ikns_node.core.runner import CalibrationOutcome, DecoderRunner, EknsRunner, IknsRunner, Problem, Step
from ikns_node.parameters import parameter_specs
from srl_common.conversions import InvalidMessage
from srl_common.fuzz_messages import (
    calibration_phases,
    joint_states,
    point,
    pose_fields,
    pose_stamped,
)
from srl_common.fuzzing import (
    T0_NS,
    Y2038_S,
    Draft,
    Event,
    Stamp,
    absolute,
    check_command,
    events,
    fuzz_settings,
)
from srl_common.parameters import resolve_parameters

MS = 1_000_000
FOOT = ('knee', 'ankle_dorsiflexion')
#: The node variants fuzzed: hand from the arm model or measured, each velocity source, each mapping.
IKNS_VARIANTS = (
    {},
    {'use_hand_pose': True},
    {'velocity_source': 'kalman', 'output_mapping': 'velocity'},
    {'velocity_source': 'message', 'output_mapping': 'orientation'},
    {'use_hand_pose': True, 'output_mapping': 'radius', 'n_clusters': 4},
)
EKNS_VARIANTS = ({}, {'output_mapping': 'velocity'}, {'output_mapping': 'radius', 'ekns_repetitions': 1})
ALL_VARIANTS = [*(('ikns', v) for v in IKNS_VARIANTS), *(('ekns', v) for v in EKNS_VARIANTS)]


def params(mode: str, overrides: dict):
    return resolve_parameters(parameter_specs(mode), f'{mode}_node', (), {'mode': mode, **overrides})


@cache
def ikns_calibration():
    arm = HumanArmModel()
    rec = sim.simulate_calibration(arm, duration=1.0, seed=5)
    return calibrate(rec.positions, rec.velocities, rec.hand_positions, arm.joint_names,
                     arm_parameters=arm.parameters.as_dict(), source='fuzz')


def ekns_calibration() -> EknsCalibration:
    return EknsCalibration(0.3, np.full(10, 0.3), 'ankle_dorsiflexion')


# -- inputs --------------------------------------------------------------------------------

ANGLES = st.floats(-3.0, 3.0)
RATES = st.floats(-5.0, 5.0)
CALLS = st.sampled_from(('start_calibration', 'stop_calibration', 'compute_calibration'))
IKNS_INPUTS = {
    'joint_state': joint_states(HUMAN_ARM_JOINTS, ANGLES, RATES),
    'hand_pose': pose_stamped(st.floats(-1.0, 1.0)),
    'phase': calibration_phases('ikns', ('point',), ('ekns', 'emg')),
    'tick': st.none(),
    'call': CALLS,
}
EKNS_INPUTS = {
    'joint_state': joint_states(FOOT, st.floats(-1.0, 1.0), RATES),
    'phase': calibration_phases('ekns', ('max_dorsiflexion',), ('ikns', 'emg')),
    'tick': st.none(),
    'call': CALLS,
}


def deliver(runner: DecoderRunner, event: Event, now_ns: int) -> Step:
    if event.kind == 'joint_state':
        return runner.joint_state(event.payload.at(now_ns), now_ns)
    if event.kind == 'hand_pose':  # ikns_node only: ekns_node has no hand pose topic
        return runner.hand_pose(event.payload.at(now_ns)) if isinstance(runner, IknsRunner) else Step()
    if event.kind == 'phase':
        return runner.phase(event.payload.at(now_ns))
    if event.kind == 'tick':
        return runner.tick(now_ns)
    if event.payload == 'start_calibration':
        runner.start_calibration('fuzz')
        return Step()
    if event.payload == 'stop_calibration':
        runner.stop_calibration()
        return Step()
    return runner.compute_calibration()


def check_step(runner: DecoderRunner, step: Step, now_ns: int) -> None:
    tolerance_ns = round(runner.params.time_jump_tolerance * 1e9)
    for command in step.commands:
        check_command(command)
        assert command.source == runner.mode
        assert command.stamp_ns <= now_ns + tolerance_ns, 'a command stamped ahead of the node clock'
    assert all(isinstance(e, InvalidMessage) and e.cause and str(e) for e in step.refused)
    assert all(isinstance(p, Problem) and p.cause and p.message for p in step.problems)
    assert step.calibration is None or isinstance(step.calibration, CalibrationOutcome)
    assert len(step.commands) <= 1
    runner.status()  # the diagnostics' values, after every input


def run(runner: DecoderRunner, sequence: list[Event]) -> int:
    now_ns = T0_NS
    for event in sequence:
        now_ns += event.advance_ns
        check_step(runner, deliver(runner, event, now_ns), now_ns)
    return now_ns


def good_arm(now_ns: int, k: int) -> Draft:
    q = sim.NOMINAL_POSTURE + 0.05 * np.sin(0.1 * k + np.arange(7))
    return Draft('sensor_msgs/msg/JointState', Stamp(0), '', {
        'name': list(HUMAN_ARM_JOINTS), 'position': q, 'velocity': 0.2 * np.cos(0.1 * k + np.arange(7)),
        'effort': np.empty(0)})


def good_run(runner: DecoderRunner, now_ns: int, arm: HumanArmModel | None = None) -> list:
    """A healthy source at 50 Hz stamped with the node clock, for time_jump_tolerance + 0.2 s
    (a stamp accepted up to the tolerance ahead of the clock has been overtaken by then)."""
    commands = []
    for k in range(round((runner.params.time_jump_tolerance + 0.2) * 50)):
        now_ns += 20 * MS
        if arm is not None:
            q = good_arm(now_ns, k).fields['position']
            hand = Draft('geometry_msgs/msg/PoseStamped', Stamp(0), '',
                         pose_fields(point(*arm.hand_position(q))))
            check_step(runner, runner.hand_pose(hand.at(now_ns)), now_ns)
        if isinstance(runner, IknsRunner):
            msg = good_arm(now_ns, k).at(now_ns)
        else:
            msg = Draft('sensor_msgs/msg/JointState', Stamp(0), '', {
                'name': list(FOOT), 'position': np.array([0.2, 0.15 + 0.1 * np.sin(0.1 * k)]),
                'velocity': np.empty(0), 'effort': np.empty(0)}).at(now_ns)
        step = runner.joint_state(msg, now_ns)
        check_step(runner, step, now_ns)
        commands += step.commands
    return commands


def state(stamp: Stamp, position=sim.NOMINAL_POSTURE, names=HUMAN_ARM_JOINTS, velocity=()) -> Draft:
    return Draft('sensor_msgs/msg/JointState', stamp, '', {
        'name': list(names), 'position': np.asarray(position, float), 'velocity': np.asarray(velocity, float),
        'effort': np.empty(0)})


GLITCH = [Event(MS, 'joint_state', state(absolute(Y2038_S, k))) for k in range(5)]  # issue 18 item 9


@fuzz_settings(max_examples=120)
@given(variant=st.sampled_from(IKNS_VARIANTS), sequence=events(IKNS_INPUTS))
@example(variant={}, sequence=[Event(0, 'joint_state', state(Stamp(0))), *GLITCH])
@example(variant={'velocity_source': 'kalman'}, sequence=[  # item 12: absurd angles; far back; a NaN pose
    Event(0, 'joint_state', state(Stamp(0), np.full(7, 1e300))),
    Event(0, 'joint_state', state(absolute(1, 0))),
    Event(0, 'hand_pose', Draft('geometry_msgs/msg/PoseStamped', Stamp(0), '',
                                pose_fields(point(math.nan, 0, 0))))])
def test_ikns_runner_survives_hostile_input_and_recovers(variant, sequence):
    runner = IknsRunner(params('ikns', variant), save_calibrations=False)
    runner.calibration = ikns_calibration()
    now_ns = run(runner, sequence)
    arm = HumanArmModel() if runner.params.use_hand_pose else None
    commands = good_run(runner, now_ns, arm)
    assert runner.calibrated and all(c.valid for c in commands[-10:]), commands[-1]


@fuzz_settings(max_examples=80)
@given(variant=st.sampled_from(EKNS_VARIANTS), sequence=events(EKNS_INPUTS))
@example(variant={}, sequence=[Event(MS, 'joint_state', state(absolute(Y2038_S, k), (0.2, 0.3), FOOT))
                               for k in range(5)])
def test_ekns_runner_survives_hostile_input_and_recovers(variant, sequence):
    runner = EknsRunner(params('ekns', variant), save_calibrations=False)
    runner.calibration = ekns_calibration()
    now_ns = run(runner, sequence)
    commands = good_run(runner, now_ns)
    assert runner.calibrated and all(c.valid for c in commands[-10:]), commands[-1]


@fuzz_settings(max_examples=40)
@given(mode_variant=st.sampled_from(ALL_VARIANTS), data=st.data())
def test_uncalibrated_runners_calibrate_from_hostile_sessions_without_raising(mode_variant, data):
    """From no calibration: phase markers and services over hostile samples either compute a
    calibration (then a healthy stream decodes valid commands) or refuse it as a Step problem."""
    mode, variant = mode_variant
    sequence = data.draw(events(IKNS_INPUTS if mode == 'ikns' else EKNS_INPUTS), label='sequence')
    runner = (EknsRunner if mode == 'ekns' else IknsRunner)(params(mode, variant), save_calibrations=False)
    runner.start_calibration('fuzz')
    now_ns = run(runner, sequence)
    check_step(runner, runner.compute_calibration(), now_ns)
    if runner.calibrated:
        arm = HumanArmModel() if runner.params.use_hand_pose else None
        assert all(c.valid for c in good_run(runner, now_ns, arm)[-10:])


@cache
def calibration_session(mode: str) -> tuple[Event, ...]:
    """A healthy calibration session as the node receives it: for each of 4 IKNS points (or 2
    EKNS repetitions) a BEGIN marker, joint states at 100 Hz (the simulated arm holding the hand
    at the point and sweeping the swivel; the foot up to 0.3-0.4 rad), an END marker."""
    def marker(event: int, index: int) -> Event:
        phase = 'point' if mode == 'ikns' else 'max_dorsiflexion'
        return Event(0, 'phase', Draft('srl_interfaces/msg/CalibrationPhase', Stamp(0), '', {
            'hmi': mode, 'phase': phase, 'index': index if mode == 'ikns' else 0,
            'repetition': 0 if mode == 'ikns' else index, 'event': event}))

    def sample(names, position, velocity) -> Event:
        return Event(10 * MS, 'joint_state', Draft('sensor_msgs/msg/JointState', Stamp(0), '', {
            'name': list(names), 'position': np.asarray(position, float),
            'velocity': np.asarray(velocity, float), 'effort': np.empty(0)}))

    session = []
    if mode == 'ikns':
        rec = sim.simulate_calibration(HumanArmModel(), sim.calibration_points()[:4], duration=1.0, seed=5)
        for index in range(4):
            rows = np.flatnonzero(rec.point == index)
            session += [marker(0, index), *(sample(HUMAN_ARM_JOINTS, rec.positions[k], rec.velocities[k])
                                            for k in rows), marker(1, index)]
    else:
        for repetition, peak in enumerate((0.3, 0.4)):
            angles = peak * np.sin(np.linspace(0.0, np.pi, 30))
            samples = [sample(FOOT, [0.2, a], []) for a in angles]
            session += [marker(0, repetition), *samples, marker(1, repetition)]
    return tuple(session)


@st.composite
def perturbed(draw, mode: str) -> list[Event]:
    """The healthy session with up to 8 of its events replaced by, or preceded by, hostile ones."""
    session = list(calibration_session(mode))
    hostile = st.sampled_from(sorted(IKNS_INPUTS if mode == 'ikns' else EKNS_INPUTS)).flatmap(
        lambda kind: st.builds(Event, st.sampled_from((0, MS, 10 * MS)), st.just(kind),
                               (IKNS_INPUTS if mode == 'ikns' else EKNS_INPUTS)[kind]))
    for _ in range(draw(st.integers(0, 8))):
        at, event = draw(st.integers(0, len(session) - 1)), draw(hostile)
        session[at:at + draw(st.sampled_from((0, 1)))] = [event]
    return session


@fuzz_settings(max_examples=15)
@given(mode=st.sampled_from(('ikns', 'ekns')), data=st.data())
def test_a_calibration_session_with_hostile_messages_calibrates_or_is_refused(mode, data):
    """A session's markers and samples mixed with hostile ones: the automatic or requested
    calibration either succeeds (then a healthy stream decodes valid commands) or is refused as
    a Step problem; nothing raises."""
    overrides = {'n_clusters': 4} if mode == 'ikns' else {'ekns_repetitions': 2}
    runner = (IknsRunner if mode == 'ikns' else EknsRunner)(params(mode, overrides), save_calibrations=False)
    now_ns = run(runner, data.draw(perturbed(mode), label='session'))
    if not runner.calibrated:
        step = runner.compute_calibration()
        check_step(runner, step, now_ns)
        assert step.calibration.ok == runner.calibrated
    if runner.calibrated:
        assert all(c.valid for c in good_run(runner, now_ns)[-10:])
