"""Fuzz suite of the robot runners (hypothesis; srl_common.fuzzing): the Panda in its three
modes, the extra finger (with and without an object) and the planar XRA (aiming at command
targets, fixed targets) get hostile sequences of srl/command (every field: names, modes,
values, valid, confidence, target, stamp), srl/estop and control ticks at any times. Nothing
but the documented ``InvalidMessage`` escapes ``command``; after every tick and e-stop the
state the node publishes is finite and inside the robot's limits (positions, speeds, efforts,
the Panda's datasheet accelerations, a unit quaternion, finite contacts); and after the e-stop
is released, fresh valid commands drive the robot again."""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim_robots.core.panda import MAX_ACCELERATION
from sim_robots.core.robot_runner import ContactChange, RobotRunner
from sim_robots.core.runners import ExtraFingerRunner, PandaRunner, PlanarXraRunner
from sim_robots.core.safety import SafetyState
from sim_robots.parameters import PANDA_MODE, extra_finger_specs, panda_specs, planar_xra_specs
from srl_common.conversions import InvalidMessage
from srl_common.fuzz_messages import (
    good_command,
    srl_commands,
)
from srl_common.fuzzing import (
    T0_NS,
    Y2038_S,
    Event,
    Stamp,
    absolute,
    check_finite,
    events,
    fuzz_settings,
)
from srl_common.parameters import resolve_parameters
from srl_common.robot_models import panda_arm_model

MS = 1_000_000
CARTESIAN_DOFS = ('vx', 'vy', 'vz', 'wx', 'wy', 'wz')
#: (robot, parameter overrides, the DoFs its command_dofs bind).
ROBOTS = {
    'finger': ('extra_finger', {}, ('closure',)),
    'finger_object': ('extra_finger', {'object_width': 0.05}, ('closure',)),
    'xra': ('planar_xra', {}, ('rotation', 'extension')),
    'xra_aiming': ('planar_xra', {'aim_at_command_target': True, 'command_dofs': ['', 'extension'],
                                  'target_ids': ['cup'], 'target_positions': [0.3, 0.05, 0.0]},
                   ('extension',)),
    'panda_joint': ('panda', {'mode': 'joint_velocity'}, ('velocity',)),
    'panda_planar': ('panda', {'mode': 'planar'}, ('dof1', 'dof2')),
    'panda_cartesian': ('panda', {'mode': 'cartesian', 'command_dofs': list(CARTESIAN_DOFS)}, CARTESIAN_DOFS),
}
CONTROL_PERIOD_NS = 10 * MS  # control_rate 100 Hz


@cache
def arm():
    return panda_arm_model()


def make_runner(name: str) -> RobotRunner:
    node, overrides, _ = ROBOTS[name]
    if node == 'extra_finger':
        return ExtraFingerRunner(resolve_parameters(extra_finger_specs(), node, (), overrides))
    if node == 'planar_xra':
        return PlanarXraRunner(resolve_parameters(planar_xra_specs(), node, (), overrides))
    params = resolve_parameters([PANDA_MODE, *panda_specs(overrides['mode'])], node, (), overrides)
    return PandaRunner(params, arm=arm())


def inputs(name: str) -> dict[str, st.SearchStrategy]:
    dofs = ROBOTS[name][2]
    return {'command': srl_commands((*dofs, 'other')), 'estop': st.booleans(), 'tick': st.none()}


class StateCheck:
    """The published state after each tick and e-stop: finite, inside the robot's limits."""

    def __init__(self, runner: RobotRunner) -> None:
        self.runner = runner
        self.velocity: np.ndarray | None = None
        self.stepped_s = 0.0  # simulated time since the previous check
        self.tick_s: float | None = None  # of the previous tick (the runner times its steps from it)

    def __call__(self) -> None:
        r = self.runner
        position, velocity, effort = (np.asarray(a, dtype=float) for a in r.joint_arrays())
        n = len(r.joint_names)
        assert position.shape == velocity.shape == effort.shape == (n,)
        check_finite(position, velocity, effort, what='joint state')
        tool, quaternion = r.tool()
        check_finite(tool, quaternion, what='end-effector pose')
        assert abs(np.linalg.norm(quaternion) - 1.0) < 1e-9, quaternion
        getattr(self, type(r).__name__)(position, velocity, effort, tool)
        for change in r.contact_changes():
            assert isinstance(change, ContactChange) and isinstance(change.object_id, str)
            check_finite(change.position, what='contact position')
        self.velocity, self.stepped_s = velocity, 0.0

    def PandaRunner(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, tool: np.ndarray) -> None:
        model = self.runner.arm
        assert (q >= model.lower_position_limit).all() and (q <= model.upper_position_limit).all(), q
        assert (np.abs(dq) <= model.velocity_limit * (1 + 1e-9)).all(), dq
        assert (np.abs(tau) <= model.effort_limit).all(), tau
        assert np.linalg.norm(tool) < 1.5, tool  # the Panda reaches 0.855 m (+ base height, hand)
        if self.velocity is not None:  # Franka's datasheet accelerations, per internal step
            internal_dt = 1.0 / self.runner.params.internal_rate
            bound = np.asarray(MAX_ACCELERATION) * (self.stepped_s + internal_dt) * (1 + 1e-9) + 1e-12
            assert (np.abs(dq - self.velocity) <= bound).all(), (dq - self.velocity, bound)

    def ExtraFingerRunner(self, flexion: np.ndarray, rate: np.ndarray, torque: np.ndarray, tip) -> None:
        # The joint is a flexion angle: closure x pi/2 rad, its rate in rad/s, grip torque in N m.
        p = self.runner.params
        quarter = np.pi / 2
        assert 0.0 <= flexion[0] <= quarter * (1 + 1e-9) and torque[0] >= 0.0
        assert abs(rate[0]) <= p.max_speed * quarter * (1 + 1e-9)
        assert abs(np.linalg.norm(tip) - p.finger_length) < 1e-9, tip

    def PlanarXraRunner(self, position: np.ndarray, speed: np.ndarray, effort: np.ndarray, tool) -> None:
        robot = self.runner.robot
        assert (position >= robot.lower).all() and (position <= robot.upper).all(), position
        assert (np.abs(speed) <= robot.max_speed * (1 + 1e-9)).all(), speed
        reach = np.linalg.norm(tool - np.asarray(self.runner.params.base_position))
        assert reach <= self.runner.params.reach_offset + robot.upper[1] + 1e-9


def deliver(runner: RobotRunner, check: StateCheck, event: Event, now_ns: int) -> None:
    if event.kind == 'command':
        try:
            runner.command(event.payload.at(now_ns), now_ns)
        except InvalidMessage as error:  # the documented refusal
            assert error.cause and str(error)
        runner.source_conflict = None  # the node reports it and clears it
    elif event.kind == 'estop':
        runner.estop(now_ns * 1e-9, event.payload)
        if event.payload:  # the node publishes the state at once
            check()
    else:
        now_s, before = now_ns * 1e-9, check.tick_s
        check.tick_s = now_s
        if runner.step(now_s) is not None:  # None: the timing (re)started, nothing moved
            check.stepped_s += min(now_s - before, 5.0 / runner.params.control_rate)
            check()


def good_values(name: str, runner: RobotRunner) -> tuple[list[int], list[float]]:
    """A command towards the middle of each axis (position mode), or for the Panda's joint modes a
    velocity away from the nearer limit, and a small twist in Cartesian mode."""
    dofs = ROBOTS[name][2]
    if name.startswith('panda_cartesian'):
        return [1] * 6, [0.2, 0.0, 0.0, 0.0, 0.0, 0.0]
    if name == 'finger_object':  # close on the object: a grasp
        return [0], [1.0]
    if name.startswith('panda'):
        joints = runner.robot.axis_joints
        q, middle = runner.robot.q[list(joints)], (runner.robot.lower + runner.robot.upper) / 2
        return [1] * len(dofs), [0.5 if qi < mi else -0.5 for qi, mi in zip(q, middle, strict=True)]
    return [0] * len(dofs), [0.3] * len(dofs)


def good_run(name: str, runner: RobotRunner, check: StateCheck, now_ns: int) -> int:
    """E-stop released, then valid commands stamped with the node clock at the control rate for
    0.6 s, a tick after each: the robot is active and follows them."""
    runner.estop(now_ns * 1e-9, False)
    dofs = ROBOTS[name][2]
    modes, values = good_values(name, runner)
    start = axis_position(runner)
    states = []
    for _ in range(60):
        now_ns += CONTROL_PERIOD_NS
        runner.command(good_command(dofs, modes, values, 'ikns', Stamp(0)).at(now_ns), now_ns)
        deliver(runner, check, Event(0, 'tick'), now_ns)
        states.append(runner.safety.state(now_ns * 1e-9))
    assert states[-50:] == [SafetyState.ACTIVE] * 50, states
    assert runner.axis_command.commanded().sum() == len(dofs)
    position, velocity, _ = (np.asarray(a, dtype=float) for a in runner.joint_arrays())
    following(name, runner, start, position, velocity, values)
    return now_ns


def axis_position(runner: Any) -> np.ndarray:
    """The robot's position in its command's units (the finger's closure, not its flexion in rad)."""
    robot = getattr(runner, 'robot', None)
    if hasattr(robot, 'setpoints'):
        return np.array(robot.position, dtype=float)
    return np.asarray(runner.joint_arrays()[0], dtype=float).copy()


def following(name: str, runner: Any, start: np.ndarray, position: np.ndarray, velocity: np.ndarray,
              values: list[float]) -> None:
    if name == 'finger_object':
        assert runner.robot.grasping and runner.robot.grip_force > 0.0
    elif name.startswith(('finger', 'xra')):  # position commands: the axes approach their targets
        robot = runner.robot
        target = runner.axis_command.position
        bound = np.isfinite(target)
        position = axis_position(runner)
        before, after = np.abs(start[bound] - target[bound]), np.abs(position[bound] - target[bound])
        assert (after <= np.maximum(before - robot.max_speed[bound] * 0.2, 0.0) + 0.01).all(), (before, after)
    elif name in ('panda_joint', 'panda_planar'):  # velocity commands away from the limits
        joints = list(runner.robot.axis_joints)
        wanted = np.asarray(values) * runner.robot.max_speed
        np.testing.assert_allclose(velocity[joints], wanted, atol=1e-6)


def stop(name: str, runner: RobotRunner, check: StateCheck, now_ns: int) -> None:
    """The e-stop during the motion: a controlled stop within the accelerations (checked at each
    tick), at rest after 0.3 s (the Panda stops within 0.29 s), then holding its position, and
    a grasp kept."""
    grasp = runner.robot.grip_force if name == 'finger_object' else None
    runner.estop(now_ns * 1e-9, True)
    check()
    for _ in range(40):
        now_ns += CONTROL_PERIOD_NS
        deliver(runner, check, Event(0, 'tick'), now_ns)
        if _ == 30:
            held = np.asarray(runner.joint_arrays()[0], dtype=float).copy()
    position, velocity, _ = (np.asarray(a, dtype=float) for a in runner.joint_arrays())
    assert (velocity == 0.0).all() and (position == held).all(), (velocity, position - held)
    if grasp is not None:
        assert runner.robot.grasping and runner.robot.grip_force == grasp


def hostile_then_good(name: str, sequence: list[Event]) -> RobotRunner:
    runner = make_runner(name)
    check = StateCheck(runner)
    now_ns = T0_NS
    for event in sequence:
        now_ns += event.advance_ns
        deliver(runner, check, event, now_ns)
        if event.kind != 'tick':  # the control timer runs between inputs too
            deliver(runner, check, Event(0, 'tick'), now_ns)
    stop(name, runner, check, good_run(name, runner, check, now_ns))
    return runner


@pytest.mark.parametrize('name', sorted(ROBOTS))
@fuzz_settings(max_examples=25)
@given(data=st.data())
def test_robot_runners_survive_hostile_commands_and_follow_good_ones_again(name, data):
    hostile_then_good(name, data.draw(events(inputs(name)), label='sequence'))


def command(name: str, stamp: Stamp | None = None, valid: bool = True, value: float = 0.5,
            target: tuple[float, float, float] | None = None, twice: bool = False) -> Event:
    dofs = ROBOTS[name][2]
    names = [*dofs, dofs[0]] if twice else list(dofs)
    draft = good_command(names, [1] * len(names), [value] * len(names), 'ikns', stamp, target)
    draft.fields['valid'] = valid
    return Event(CONTROL_PERIOD_NS, 'command', draft)


NAN = float('nan')
#: The commands of issue 18 (items 5-7, 9), then a healthy stream (``good_run``).
ISSUE_CASES = {
    'not_valid_with_nan': lambda name: [command(name),
                                        command(name, valid=False, value=NAN, target=(NAN,) * 3)],
    'nan_target': lambda name: [command(name, target=(NAN, 0.0, 0.0))] * 3,
    'duplicate_dof': lambda name: [command(name, twice=True)] * 3,
    'stamped_2038': lambda name: [command(name, absolute(Y2038_S, k)) for k in range(5)],
    'absurd_values': lambda name: [command(name, value=1e300), command(name, value=-1e300)],
}


@pytest.mark.parametrize('case', sorted(ISSUE_CASES))
@pytest.mark.parametrize('name', sorted(ROBOTS))
def test_the_issue_18_commands_leave_every_robot_within_its_limits_and_following_again(name, case):
    hostile_then_good(name, ISSUE_CASES[case](name))


@pytest.mark.parametrize('name', sorted(ROBOTS))
def test_a_not_valid_command_holds_at_once_whatever_else_it_holds(name):
    runner = make_runner(name)
    for event in ISSUE_CASES['not_valid_with_nan'](name):
        runner.command(event.payload.at(T0_NS), T0_NS)
    assert runner.safety.state(T0_NS * 1e-9) is SafetyState.INVALID
