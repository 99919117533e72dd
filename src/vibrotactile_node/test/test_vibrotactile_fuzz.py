"""Fuzz suite of the feedback runner (hypothesis; srl_common.fuzzing): hostile sequences on every
input (robot/joint_states, robot/end_effector, robot/contacts, the catch_trial request and the
publishing timer) raise nothing but the documented ``InvalidMessage``; every tick's duty cycles
stay finite in [0, duty_cycle_max], the tactor angle in [tactor_angle_min, tactor_angle_max]
and the coin motors' intensities in [0, 1]; and after a healthy second of robot state the
outputs are exactly those of a node that only ever saw that second."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
from hypothesis import example, given
from hypothesis import strategies as st

from srl_common.conversions import InvalidMessage
from srl_common.fuzz_messages import (
    joint_states,
    point,
    point_field,
    pose_fields,
    pose_stamped,
)
from srl_common.fuzzing import (
    T0_NS,
    Y2038_S,
    Draft,
    Event,
    Field,
    Stamp,
    absolute,
    check_finite,
    check_stamp_ns,
    drafts,
    events,
    fuzz_settings,
    texts,
    uint,
)
from srl_common.parameters import resolve_parameters
from vibrotactile_node.core.runner import FeedbackRunner, FeedbackTick
from vibrotactile_node.parameters import NODE_NAME, SPECS

MS = 1_000_000
PANDA_JOINTS = tuple(f'panda_joint{i}' for i in range(1, 8))
VARIANTS = ({}, {'encoding': 'dynamic'}, {'encoding': 'dynamic', 'input_timeout': 0.05, 'dead_band': 0.2},
            {'catch_trial_amplitude': 1.0, 'stale_ramp_time': 0.05, 'time_jump_tolerance': 0.3})

INPUTS = {
    'joint_state': joint_states(PANDA_JOINTS, st.floats(-2.0, 2.0), st.floats(-2.0, 2.0),
                                st.floats(-80.0, 80.0)),
    'end_effector': pose_stamped(st.floats(-1.0, 1.0), 'panda_link0'),
    'contact': drafts('srl_interfaces/msg/ContactEvent', {
        'kind': Field(st.sampled_from((0, 1)), uint(8)),
        'object_type': Field(st.sampled_from((0, 1, 2)), uint(8)),
        'object_id': Field(st.just('cube'), texts()), 'position': point_field(st.floats(-1.0, 1.0))},
        'panda_link0'),
    'catch_trial': st.booleans(),
    'tick': st.none(),
}


def runner(variant: dict) -> FeedbackRunner:
    return FeedbackRunner(resolve_parameters(SPECS, NODE_NAME, overrides=variant))


def deliver(r: FeedbackRunner, event: Event, now_ns: int) -> None:
    if event.kind == 'tick':
        check_tick(r, r.tick(now_ns), now_ns)
    elif event.kind == 'catch_trial':
        r.request_catch_trial(event.payload)
    else:
        try:
            result = getattr(r, event.kind)(event.payload.at(now_ns), now_ns)
        except InvalidMessage as error:  # the documented refusal
            assert error.cause and str(error)
            return
        if event.kind != 'contact':  # the warnings of a restarted stream
            assert all(cause and text for cause, text in result)


def check_tick(r: FeedbackRunner, tick: FeedbackTick, now_ns: int) -> None:
    p, vibro, display = r.params, tick.vibrotactile, tick.display
    assert vibro.stamp_ns == display.stamp_ns == now_ns
    check_stamp_ns(now_ns)
    assert vibro.motor_ids == tuple(p.motor_ids) and vibro.duty_cycles.shape == (len(p.motor_ids),)
    check_finite(vibro.duty_cycles, vibro.pwm_period, vibro.supply_voltage, what='vibrotactile command')
    assert ((vibro.duty_cycles >= 0.0) & (vibro.duty_cycles <= p.duty_cycle_max)).all(), vibro.duty_cycles
    check_finite(display.tactor_angle, display.left_intensity, display.right_intensity, what='haptic display')
    assert p.tactor_angle_min - 1e-12 <= display.tactor_angle <= p.tactor_angle_max + 1e-12, display
    assert 0.0 <= display.left_intensity <= 1.0 and 0.0 <= display.right_intensity <= 1.0, display
    for pulse in display.events:
        check_finite(pulse.intensity, pulse.duration_s, what='pulse')
        check_stamp_ns(pulse.start_ns, 'pulse start')
        assert 0.0 <= pulse.intensity <= 1.0 and pulse.duration_s > 0 and pulse.start_ns <= now_ns


def healthy_run(r: FeedbackRunner, now_ns: int) -> FeedbackTick:
    """The catch trial stopped, then the robot moving at 100 Hz for time_jump_tolerance + 0.5 s:
    poses (and joint states), stamped with the node clock, a tick after each. Until the stamps
    overtake one accepted up to the tolerance ahead, they are refused as out of order."""
    r.request_catch_trial(False)
    tolerance_ns = round(r.params.time_jump_tolerance * 1e9)
    start_ns, tick = now_ns, None
    for k in range(round(r.params.time_jump_tolerance * 100) + 50):
        now_ns += 10 * MS
        x, y = 0.5 + 0.1 * np.sin(0.05 * k), 0.2 * np.cos(0.05 * k)
        messages = [(r.end_effector, Draft('geometry_msgs/msg/PoseStamped', Stamp(0), 'panda_link0',
                                           pose_fields(point(x, y, 0.3))))]
        if r.params.encoding == 'dynamic':
            messages.append((r.joint_state, Draft('sensor_msgs/msg/JointState', Stamp(0), '', {
                'name': list(PANDA_JOINTS), 'position': np.zeros(7), 'velocity': np.zeros(7),
                'effort': np.array([0.0, -30.0 + 20 * np.sin(0.05 * k), 0.0, 10.0 + 10 * y, 0, 0, 0])})))
        for take, draft in messages:
            try:
                assert all(cause == 'time_jump' for cause, _ in take(draft.at(now_ns), now_ns))
            except InvalidMessage as error:
                assert error.cause == 'time_backwards' and now_ns - start_ns <= tolerance_ns, error
        tick = r.tick(now_ns)
        check_tick(r, tick, now_ns)
    return tick


@cache
def reference_run(variant: tuple) -> FeedbackTick:
    """The healthy run on a fresh node (its outputs do not depend on when it starts)."""
    return healthy_run(runner(dict(variant)), T0_NS)


def pose(stamp: Stamp, x: float = 0.6) -> Event:
    return Event(10 * MS, 'end_effector', Draft('geometry_msgs/msg/PoseStamped', stamp, 'panda_link0',
                                                pose_fields(point(x, 0.1, 0.3))))


def efforts(stamp: Stamp, value: float) -> Event:
    return Event(10 * MS, 'joint_state', Draft('sensor_msgs/msg/JointState', stamp, '', {
        'name': list(PANDA_JOINTS), 'position': np.zeros(7), 'velocity': np.zeros(7),
        'effort': np.full(7, value)}))


@fuzz_settings(max_examples=100)
@given(variant=st.sampled_from(VARIANTS), sequence=events(INPUTS))
@example(variant={}, sequence=[pose(Stamp(0)), *(pose(absolute(Y2038_S, k)) for k in range(5))])  # item 9
@example(variant={'encoding': 'dynamic'}, sequence=[  # absurd efforts, a 2038 stamp, a NaN pose
    efforts(Stamp(0), -30.0), efforts(Stamp(0), 1e300), efforts(absolute(Y2038_S, 0), -30.0),
    pose(Stamp(0), math.nan)])
def test_feedback_runner_survives_hostile_input_and_recovers(variant, sequence):
    r = runner(variant)
    now_ns = T0_NS
    for event in sequence:
        now_ns += event.advance_ns
        deliver(r, event, now_ns)
        check_tick(r, r.tick(now_ns), now_ns)  # the publishing timer, after every input too
    after = healthy_run(r, now_ns)
    reference = reference_run(tuple(sorted(variant.items())))
    np.testing.assert_array_equal(after.vibrotactile.duty_cycles, reference.vibrotactile.duty_cycles)
    assert (after.display.tactor_angle, after.display.left_intensity, after.display.right_intensity) == (
        reference.display.tactor_angle, reference.display.left_intensity, reference.display.right_intensity)
    assert not after.vibrotactile.catch_trial and after.recovered == ()
