"""Fuzz suite of the gaze + respiration runner (hypothesis; srl_common.fuzzing), through its
public inputs only: breath/belt, gaze/ray or ur/target, gaze/targets, robot/end_effector,
srl/calibration/phase, ~/clear_selection, activation and the watchdog timer. Hostile sequences
never raise (a refusal is ``Outputs.refusal``), every command passes ``check_command``, every
breathing state and selection is finite, and after them a healthy session (targets, a
selection, a fresh end effector, tidal breathing) gives valid commands again."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from hypothesis import example, given
from hypothesis import strategies as st

from gaze_breath_node.core.runner import GazeBreathRunner, Outputs, Problem
from gaze_breath_node.parameters import SPECS
from srl_common.conversions import InvalidMessage
from srl_common.fuzz_messages import (
    calibration_phases,
    point,
    point_field,
    pose_fields,
    pose_stamped,
    sample_block_fields,
    sample_blocks,
)
from srl_common.fuzzing import (
    T0_NS,
    Y2038_S,
    Draft,
    Event,
    Field,
    Stamp,
    absolute,
    check_command,
    check_finite,
    check_stamp_ns,
    drafts,
    events,
    fuzz_settings,
    hostile_float32s,
    hostile_floats,
    mostly,
    texts,
    types,
)
from srl_common.parameters import resolve_parameters

FS = 512.0
PERIOD_NS = 1_953_125  # 1 / 512 s
CHUNK = 256
BASE = np.array([0.10, 0.0, 0.0])  # the default xra.base_position
BAND = np.array([math.cos(math.radians(9.0)), math.sin(math.radians(9.0)), 0.0])  # 9 deg left
TARGET = BASE + 0.2 * BAND
EYE = np.array([0.0, 0.0, 0.4])
VARIANTS = ({}, {'auto_target': True}, {'command.require_end_effector': False, 'input_timeout': 0.2})


def gaze_targets() -> st.SearchStrategy:
    """A target set: t1 and t2 (healthy), or with empty or duplicate ids, hostile centres or radii."""
    centre = point_field(st.floats(-1.0, 1.0))

    def target(target_id: str, position, radius: float):
        return types()['srl_interfaces/msg/GazeTarget'](id=target_id, position=position, radius=radius)

    ids = st.sampled_from(('t1', 't2', 't3'))
    healthy = st.lists(st.builds(target, ids, centre.good, st.floats(0.01, 0.2)), max_size=3,
                       unique_by=lambda t: t.id)
    hostile = st.lists(st.builds(target, st.one_of(st.sampled_from(('t1', '')), texts()),
                                 st.one_of(centre.good, centre.hostile),
                                 mostly(st.floats(0.01, 0.2), hostile_floats())), min_size=1, max_size=4)
    return Field(healthy, hostile)


#: Belt samples the main fuzz test tries (besides NaN and infinities): |x| <= 1e6 belt units.
#: Beyond, the respiration decoder publishes NaN and never recovers (see the strict xfail below).
BELT_LIMIT = 1e6


def inputs() -> dict[str, st.SearchStrategy]:
    """Every input; belt blocks never stamped ahead of the node clock and no finite belt sample
    beyond ``BELT_LIMIT`` (the two strict xfails below are what happens otherwise)."""
    return {
        'belt': sample_blocks(1, CHUNK, FS, 1.0, offset=5.0, frame_id='belt', ahead=False, limit=BELT_LIMIT),
        'gaze': drafts('srl_interfaces/msg/GazeRay', {
            'origin': point_field(st.floats(-1.0, 1.0)),
            'direction': point_field(st.floats(-1.0, 1.0), 'geometry_msgs/msg/Vector3'),
            'confidence': Field(st.floats(0.0, 1.0, width=32).map(np.float32),
                                hostile_float32s().map(np.float32))}, 'chest'),
        'targets': drafts('srl_interfaces/msg/GazeTargetArray', {'targets': gaze_targets()}, 'chest'),
        'ur_target': drafts('geometry_msgs/msg/PointStamped', {'point': point_field(st.floats(-1.0, 1.0))},
                            'chest'),
        'end_effector': pose_stamped(st.floats(-1.0, 1.0), 'chest'),
        'phase': calibration_phases('gaze_breath', ('baseline',), ('ikns', 'emg')),
        'clear': st.none(),
        'activate': st.none(),
        'tick': st.none(),
    }


def runner(variant: dict) -> GazeBreathRunner:
    return GazeBreathRunner(resolve_parameters(SPECS, 'gaze_breath_node', (), {
        'baseline.min_duration': 2.0, **variant}))


def deliver(r: GazeBreathRunner, event: Event, now_ns: int) -> Outputs:
    if event.kind in ('clear', 'activate', 'tick'):
        return getattr(r, event.kind)(now_ns)
    return getattr(r, event.kind)(event.payload.at(now_ns), now_ns)


def check(out: Outputs) -> None:
    for command in out.commands:
        check_command(command)
    for state in out.states:  # every number of the BreathingState, whatever fields it has
        check_stamp_ns(state.stamp_ns)
        numbers = [getattr(state, f.name) for f in dataclasses.fields(state)
                   if isinstance(getattr(state, f.name), (float, int, np.floating))]
        check_finite(*numbers, what='breathing state')
    for selection in out.selections:
        check_stamp_ns(selection.stamp_ns)
        check_finite(selection.dwell_time, what='dwell time')
        assert selection.dwell_time >= 0.0
        if selection.target is not None:
            check_finite(selection.target.position, selection.target.radius, what='selected target')
    assert out.refusal is None or (isinstance(out.refusal, InvalidMessage) and str(out.refusal))
    assert all(isinstance(p, Problem) and p.cause and p.message for p in out.problems)


class Session:
    """A healthy subject and rig: belt blocks continuing from the node clock, gaze, targets."""

    def __init__(self, r: GazeBreathRunner, now_ns: int) -> None:
        self.r, self.now_ns, self.sequence, self.first_ns = r, now_ns, 0, now_ns

    def send(self, values: np.ndarray) -> Outputs:
        first = self.first_ns
        self.first_ns += len(values) * PERIOD_NS
        self.now_ns = max(self.now_ns, first + (len(values) - 1) * PERIOD_NS)
        msg = Draft('srl_interfaces/msg/SampleBlock', Stamp(first - self.now_ns), 'belt',
                    sample_block_fields(values, 1, len(values), FS, self.sequence)).at(self.now_ns)
        self.sequence += 1
        out = self.r.belt(msg, self.now_ns)
        check(out)
        return out

    def tidal(self, seconds: float) -> np.ndarray:
        """Rest breathing at 30 /min, continuing from the next block's first sample."""
        t = (self.first_ns - T0_NS) * 1e-9 + np.arange(round(seconds * FS)) / FS
        return 5.0 + np.sin(2 * np.pi * 0.5 * t)

    def marker(self, event: int, stamp_ns: int) -> None:
        msg = Draft('srl_interfaces/msg/CalibrationPhase', Stamp(stamp_ns - self.now_ns), '', {
            'hmi': 'gaze_breath', 'phase': 'baseline', 'index': 0, 'repetition': 0, 'event': event})
        check(self.r.phase(msg.at(self.now_ns), self.now_ns))

    def baseline(self, seconds: float = 10.0) -> None:
        """A baseline phase (5 breaths: a usable baseline holds at least 3) whose END overtakes
        its last second of belt data, as live."""
        begin = self.first_ns
        self.marker(0, begin)
        signal = self.tidal(seconds + 1.0)
        for start in range(0, round(seconds * FS), CHUNK):
            if start == round((seconds - 1.0) * FS):
                self.marker(1, begin + round(seconds * 1e9) - 1)
            self.send(signal[start:start + CHUNK])
        self.send(self.tidal(CHUNK / FS))

    def select_target(self) -> None:
        targets = [types()['srl_interfaces/msg/GazeTarget'](id=i, position=point(*p), radius=0.05)
                   for i, p in (('t1', TARGET), ('t2', (0.2, -0.1, 0.0)))]
        check(self.r.targets(Draft('srl_interfaces/msg/GazeTargetArray', Stamp(0), 'chest',
                                   {'targets': targets}).at(self.now_ns), self.now_ns))
        if self.r.params.auto_target:  # the UR trial's target point selects t1
            check(self.r.ur_target(Draft('geometry_msgs/msg/PointStamped', Stamp(0), 'chest', {
                'point': point(*TARGET)}).at(self.now_ns), self.now_ns))
            return
        for _ in range(30):  # 0.6 s on t1 at 50 Hz: beyond the 0.5 s dwell
            self.now_ns += 20_000_000
            ray = Draft('srl_interfaces/msg/GazeRay', Stamp(0), 'chest', {
                'origin': point(*EYE), 'direction': point(*(TARGET - EYE), 'geometry_msgs/msg/Vector3'),
                'confidence': np.float32(1.0)})
            check(self.r.gaze(ray.at(self.now_ns), self.now_ns))

    def breathe(self, seconds: float = 2.0) -> list:
        commands = []
        self.first_ns = max(self.first_ns, self.now_ns)
        for _ in range(round(seconds * FS / CHUNK)):
            pose = Draft('geometry_msgs/msg/PoseStamped', Stamp(0), 'chest',
                         pose_fields(point(*(BASE + 0.05 * BAND))))
            check(self.r.end_effector(pose.at(self.now_ns), self.now_ns))
            commands += self.send(self.tidal(CHUNK / FS)).commands
        return commands


def hostile_then_healthy(variant: dict, sequence: list[Event]) -> None:
    r = runner(variant)
    session = Session(r, T0_NS)
    session.baseline()
    now_ns = session.now_ns
    for event in sequence:
        now_ns += event.advance_ns
        check(deliver(r, event, now_ns))
    healthy = Session(r, now_ns)
    healthy.select_target()
    commands = healthy.breathe()
    assert commands and all(c.valid for c in commands[-2:]), (r.command_status, commands[-1])


def ray(stamp: Stamp) -> Event:
    return Event(20 * 10**6, 'gaze', Draft('srl_interfaces/msg/GazeRay', stamp, 'chest', {
        'origin': point(*EYE), 'direction': point(*(TARGET - EYE), 'geometry_msgs/msg/Vector3'),
        'confidence': np.float32(1.0)}))


def target_set(stamp: Stamp) -> Event:
    target = types()['srl_interfaces/msg/GazeTarget'](id='t1', position=point(*TARGET), radius=0.05)
    return Event(0, 'targets', Draft('srl_interfaces/msg/GazeTargetArray', stamp, 'chest',
                                     {'targets': [target]}))


@fuzz_settings(max_examples=100)
@given(variant=st.sampled_from(VARIANTS), sequence=events(inputs()))
@example(variant={}, sequence=[ray(Stamp(0)), *(ray(absolute(Y2038_S, k)) for k in range(5))])  # item 9
@example(variant={'auto_target': True}, sequence=[target_set(absolute(2**31 - 1, 2**32 - 1))])  # sec overflow
def test_gaze_breath_runner_survives_hostile_input_and_recovers(variant, sequence):
    hostile_then_healthy(variant, sequence)


def absurd_block(session: Session, level: float, stamp_ns: int | None = None) -> Event:
    first = session.first_ns if stamp_ns is None else stamp_ns
    return Event(0, 'belt', Draft('srl_interfaces/msg/SampleBlock', absolute(*divmod(first, 10**9)), 'belt',
                                  sample_block_fields(np.full(CHUNK, level), 1, CHUNK, FS, 99)))


def test_an_absurd_finite_belt_block_never_publishes_nan_and_the_decoder_recovers():
    r = runner({})
    session = Session(r, T0_NS)
    session.baseline()
    out = deliver(r, absurd_block(session, 1.7976931348623157e308), session.now_ns)
    check(out)
    assert out.refusal_key == 'belt.implausible' and 'not a breathing signal' in str(out.refusal)
    healthy = Session(r, session.now_ns + CHUNK * PERIOD_NS)
    healthy.select_target()
    commands = healthy.breathe()
    assert commands and all(c.valid for c in commands[-2:])


def test_a_belt_block_stamped_2038_does_not_lock_the_belt():
    r = runner({})
    session = Session(r, T0_NS)
    session.baseline()
    check(deliver(r, absurd_block(session, 5.0, Y2038_S * 10**9), session.now_ns))
    healthy = Session(r, session.now_ns)
    healthy.select_target()
    commands = healthy.breathe()
    assert commands and all(c.valid for c in commands[-2:])
