"""Hold semantics without ROS: the stale-input hold through the mux, holds that keep the
grasp, the Panda's controlled stop within Franka's datasheet, Cartesian commands scaled or
halted as a whole, and commands that must not move (or break) a robot.

Everything runs on a controlled clock (integer nanoseconds), driving the cores and runners
directly, so the bounds are asserted exactly, not within a scheduling margin.
"""

from __future__ import annotations

from array import array
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from ament_index_python.packages import get_package_share_directory

from sim_robots.core.command_map import AxisCommand, bindings_from_parameters
from sim_robots.core.mux import InputCommand, mux_from_parameters
from sim_robots.core.panda import MAX_ACCELERATION, PandaParameters, PandaSimulator
from sim_robots.core.robot_runner import CommandOutcome
from sim_robots.core.runners import ExtraFingerRunner, PandaRunner, PlanarXraRunner
from sim_robots.core.safety import SafetyState, rate_limit_whole
from sim_robots.parameters import (
    PANDA_MODE,
    command_mux_specs,
    extra_finger_specs,
    panda_specs,
    planar_xra_specs,
)
from srl_common.conversions import MODE_POSITION, MODE_VELOCITY, InvalidMessage, fill_command, set_stamp
from srl_common.parameters import resolve_parameters
from srl_common.robot_models import panda_arm_model
from srl_interfaces.msg import SrlCommand

CONFIG = Path(get_package_share_directory('sim_robots')) / 'config'
MS = 1_000_000
ARM = panda_arm_model()
#: Franka Emika Panda datasheet ("Robot and interface specifications"), joint acceleration
#: limits q-ddot_max of joints 1-7 in rad/s^2.
FRANKA_DATASHEET_ACCELERATION = (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)


def command(stamp_ns, names, modes, values, *, valid=True, source='emg', target=None) -> SrlCommand:
    msg = SrlCommand()
    fill_command(msg, source=source, dof_names=names, dof_modes=modes, values=values, valid=valid)
    set_stamp(msg.header.stamp, stamp_ns)
    if target is not None:
        msg.has_target, msg.target_id = True, 'cup'
        msg.target.x, msg.target.y, msg.target.z = target
    return msg


def merged_message(merged, now_ns) -> SrlCommand:
    """What ``command_mux`` publishes for a ``MergedCommand`` (``CommandMuxNode.publish``)."""
    return command(merged.stamp_ns if merged.valid else now_ns, merged.dof_names, merged.modes,
                   merged.values, valid=merged.valid, source='mux')


def robot_runner(robot, **overrides):
    specs = {'extra_finger': extra_finger_specs, 'planar_xra': planar_xra_specs}
    if robot == 'panda':
        mode = overrides.get('mode', 'joint_velocity')
        params = resolve_parameters([PANDA_MODE, *panda_specs(mode)], 'panda', [str(CONFIG / 'panda.yaml')],
                                    {'mode': mode, **overrides})
        return PandaRunner(params, mode=mode, arm=ARM)
    params = resolve_parameters(specs[robot](), robot, [str(CONFIG / f'{robot}.yaml')], overrides)
    return (ExtraFingerRunner if robot == 'extra_finger' else PlanarXraRunner)(params)


def installed_mux(**overrides):
    return mux_from_parameters(resolve_parameters(command_mux_specs(), 'command_mux',
                                                  [str(CONFIG / 'command_mux.yaml')], overrides))


class Chain:
    """HMI inputs -> mux core -> robot runner on one controlled clock (1 ms resolution), with
    the node's event order: a message is handled when it is published (in-process latency is
    far below a millisecond), the mux checks every ``check_period`` and the robot ticks at
    its ``control_rate``, each at its own phase."""

    def __init__(self, mux, runner, mux_phase_ms=0, robot_phase_ms=0) -> None:
        self.mux, self.runner = mux, runner
        self.check_ms = round(mux.check_period * 1e3)
        self.robot_ms = round(1e3 / runner.params.control_rate)
        self.mux_phase, self.robot_phase = mux_phase_ms, robot_phase_ms
        self.states: list[tuple[int, SafetyState | None, AxisCommand]] = []

    def deliver(self, merged, now_ns) -> None:
        if merged is not None:
            try:
                self.runner.command(merged_message(merged, now_ns), now_ns)
            except InvalidMessage as error:  # pragma: no cover - a failure of the test's premise
                raise AssertionError(f'the robot refused the mux output: {error}') from error

    def run(self, start_ms, end_ms, inputs) -> None:
        """``inputs(t_ms)`` gives the (input name, InputCommand) pairs sent at t_ms."""
        for t in range(start_ms, end_ms):
            now_ns, now = t * MS, t * 1e-3
            for name, sent in inputs(t):
                self.deliver(self.mux.on_input(name, now, sent), now_ns)
            if (t - self.mux_phase) % self.check_ms == 0:
                self.deliver(self.mux.on_tick(now), now_ns)
            if (t - self.robot_phase) % self.robot_ms == 0:
                state = self.runner.step(now)
                axis = self.runner.axis_command
                self.states.append((t, state, AxisCommand(axis.position.copy(), axis.velocity.copy())))


def hmi(name, names, values, period_ms=10, phase_ms=0, until_ms=10**9):
    """An HMI publishing velocity commands every ``period_ms``, stamped when sent."""
    def inputs(t):
        if t >= until_ms or (t - phase_ms) % period_ms:
            return []
        return [(name, InputCommand(t * 1e-3, t * MS, tuple(names), np.full(len(names), MODE_VELOCITY),
                                    np.array(values, dtype=float), 1.0))]
    return inputs


#: The robots behind the shipped mux graphs, each with the mux input its HMI joins on.
MUX_ROBOTS = {
    'extra_finger': ({}, 'ikns', ['closure'], [0.5]),
    'planar_xra': ({}, 'gaze_breath', ['rotation', 'extension'], [0.0, 1.0]),
    'panda': ({'mode': 'planar', 'command_dofs': ['dof1', 'dof2'], 'command_scales': [1.0, 1.0],
               'command_signs': [1.0, 1.0]}, 'emg', ['dof1', 'dof2'], [0.5, -0.5]),
}


# ----------------------------------------------------------------------- item 1: mux hold
@pytest.mark.parametrize('robot', sorted(MUX_ROBOTS))
@pytest.mark.parametrize(('hmi_phase', 'mux_phase', 'robot_phase'),
                         [(0, 0, 0), (3, 7, 1), (9, 2, 5), (5, 5, 9)])
def test_a_stale_hmi_holds_the_robot_through_the_mux_within_the_watchdog_plus_one_period(
        robot, hmi_phase, mux_phase, robot_phase):
    overrides, name, names, values = MUX_ROBOTS[robot]
    runner = robot_runner(robot, **overrides)
    chain = Chain(installed_mux(), runner, mux_phase, robot_phase)
    last_ms = 1000 + hmi_phase   # the HMI's last command (t0)
    chain.run(0, 2000, hmi(name, names, values, phase_ms=hmi_phase, until_ms=last_ms + 1))
    ticks = [(t, state) for t, state, _ in chain.states if t > 100]
    # Neither the mux (timeout - check_period) nor the robot drops the HMI early.
    assert all(state is SafetyState.ACTIVE for t, state in ticks if t <= last_ms + 180)
    held = next(t for t, state in ticks if state is not SafetyState.ACTIVE)
    # The robot's watchdog (input_timeout) plus one control period, through the mux.
    assert held - last_ms <= 200 + 1000 / runner.params.control_rate
    assert all(state is not SafetyState.ACTIVE for t, state in ticks if t >= held)


@pytest.mark.parametrize(('mux_phase', 'robot_phase'), [(0, 0), (4, 8), (9, 3)])
def test_a_stale_input_of_one_group_stops_its_axis_while_another_input_stays_fresh(mux_phase, robot_phase):
    # Gaze keeps the rotation going; EMG (renamed onto the extension) stops: the XRA's
    # watchdog is fed by gaze, so the mux must drop EMG's extension in time.
    mux = installed_mux(input_renames=['', 'dof1:extension', ''])
    runner = robot_runner('planar_xra')
    chain = Chain(mux, runner, mux_phase, robot_phase)
    gaze = hmi('gaze_breath', ['rotation'], [0.2], phase_ms=1)
    emg = hmi('emg', ['dof1'], [1.0], phase_ms=6, until_ms=1007)

    chain.run(0, 2000, lambda t: gaze(t) + emg(t))
    last_ms = 1006
    extension = [(t, float(axis.velocity[1])) for t, state, axis in chain.states
                 if t > 100 and state is SafetyState.ACTIVE]
    assert all(v > 0 for t, v in extension if t <= last_ms + 180)
    stopped = next(t for t, v in extension if t > last_ms and v == 0.0)
    assert stopped - last_ms <= 200 + 10
    assert all(v == 0.0 for t, v in extension if t >= stopped)
    assert all(axis.velocity[0] > 0 for t, state, axis in chain.states if 100 < t < 2000)  # gaze goes on


def test_a_repeated_command_is_executed_but_does_not_feed_the_watchdog():
    runner = robot_runner('planar_xra')
    runner.step(0.0)
    for t_ms in range(10, 400, 10):   # a relay repeats the HMI's command stamped 10 ms
        assert runner.command(command(10 * MS, ['extension'], [MODE_VELOCITY], [1.0]), t_ms * MS) is (
            CommandOutcome.APPLIED)
        state = runner.step(t_ms * 1e-3)
        assert state is (SafetyState.ACTIVE if t_ms <= 210 else SafetyState.WATCHDOG), t_ms
    # With max_command_age 0 stamps are not trusted, nor compared.
    relaxed = robot_runner('planar_xra', max_command_age=0.0)
    relaxed.step(0.0)
    for t_ms in range(10, 400, 10):
        relaxed.command(command(0, ['extension'], [MODE_VELOCITY], [1.0]), t_ms * MS)
        assert relaxed.step(t_ms * 1e-3) is SafetyState.ACTIVE


def test_the_mux_never_resends_a_silent_inputs_command_as_new():
    mux = installed_mux()
    sent = [mux.on_input('emg', 0.0, InputCommand(0.0, 5 * MS, ('dof1',), np.array([MODE_VELOCITY]),
                                                  np.array([0.3]), 1.0))]
    sent += [mux.on_tick(k * 0.01) for k in range(1, 60)]
    published = [m for m in sent if m is not None]
    assert published[0].valid and published[0].stamp_ns == 5 * MS
    # Nothing while the input is fresh and silent; then the hold, within its timeout.
    valid = [m for m in published if m.valid]
    assert valid == published[:1]
    first_hold = next(k for k, m in enumerate(sent) if m is not None and not m.valid)
    assert first_hold * 0.01 <= 0.2


# ----------------------------------------------------------------------- item 2: grasp
@pytest.mark.parametrize('hold', ['watchdog', 'not_valid', 'estop', 'deactivate'])
def test_every_hold_keeps_the_grasp(hold):
    runner = robot_runner('extra_finger', object_width=0.04)
    runner.step(0.0)
    events = []
    for k in range(1, 101):   # close on the object for 1 s
        runner.command(command(k * 10 * MS, ['closure'], [MODE_POSITION], [1.0], source='ikns'), k * 10 * MS)
        runner.step(k * 0.01)
        events += runner.contact_changes()
    assert [e.make for e in events] == [True]
    grip = runner.joint_arrays()[2][0]
    # grip_stiffness x squeeze past contact: 8 N at the tip of the 9 cm finger, 0.72 N m.
    assert grip == pytest.approx(20.0 * (1.0 - 0.6) * 0.09)
    first = 101
    if hold == 'not_valid':
        runner.command(command(1010 * MS, ['closure'], [MODE_POSITION], [np.nan], valid=False), 1010 * MS)
    elif hold == 'estop':
        runner.estop(1.005, True)
    elif hold == 'deactivate':   # as RobotNode.on_deactivate; activated again 2 s later
        runner.hold()
        runner.restart_timing()
        first = 301
        assert runner.joint_arrays()[2][0] == grip
    elif hold == 'watchdog':
        first = 122   # the watchdog expired (0.2 s after the last command)
    states = set()
    for k in range(first, first + 200):   # 2 s without (usable) commands
        states.add(runner.step(k * 0.01))
        events += runner.contact_changes()
        assert runner.joint_arrays()[2][0] == grip
        assert runner.joint_arrays()[0][0] == pytest.approx(0.6 * np.pi / 2)   # flexion at closure 0.6
    assert SafetyState.ACTIVE not in states
    assert [e.make for e in events] == [True]   # no BREAK
    # A fresh command opens the finger: the grasp breaks only then.
    now = (first + 200) * 10 * MS
    runner.estop(now * 1e-9, False)
    runner.command(command(now, ['closure'], [MODE_POSITION], [0.0], source='ikns'), now)
    runner.step(now * 1e-9 + 0.01)
    assert [e.make for e in events + runner.contact_changes()] == [True, False]


def test_a_hold_stops_an_open_finger_where_it_is():
    runner = robot_runner('extra_finger')
    runner.step(0.0)
    for k in range(1, 21):
        runner.command(command(k * 10 * MS, ['closure'], [MODE_POSITION], [1.0]), k * 10 * MS)
        runner.step(k * 0.01)
    closures = []
    for k in range(21, 80):   # the watchdog expires at 0.41 s
        if runner.step(k * 0.01) is not SafetyState.ACTIVE:
            closures.append(runner.joint_arrays()[0][0])
            assert runner.joint_arrays()[1][0] == 0.0
    assert 0.5 * np.pi / 2 < closures[0] < np.pi / 2 and set(closures) == {closures[0]}   # flexion, rad


# ----------------------------------------------------------------------- item 4: Panda stop
def test_the_acceleration_limits_are_frankas_datasheet():
    assert MAX_ACCELERATION == FRANKA_DATASHEET_ACCELERATION


def test_a_whole_vector_rate_limit_keeps_the_direction():
    out = rate_limit_whole(np.array([1.0, -2.0]), np.zeros(2), np.array([10.0, 10.0]), 0.01)
    assert np.allclose(out, [1.0, -2.0] * np.array(1 - 0.1 / 2.0))   # joint 2 limits: 0.1 of 2.0
    assert np.array_equal(rate_limit_whole(np.zeros(2), np.array([0.01, 0.0]), np.ones(2), 1.0),
                          [0.01, 0.0])


def _moving_panda(mode):
    """A Panda at speed in ``mode`` (the simulator on its own, 1 kHz)."""
    if mode == 'cartesian':
        sim = PandaSimulator(ARM, PandaParameters(mode='cartesian'))
        twist = AxisCommand(np.full(6, np.nan), np.array([0.0, 0.1, -0.05, 0.0, 0.0, 0.2]))
    elif mode == 'planar':
        sim = PandaSimulator(ARM, PandaParameters(mode='planar'))
        twist = AxisCommand(np.full(2, np.nan), np.array([0.5, -0.5]))
    else:
        sim = PandaSimulator(ARM, PandaParameters())
        twist = AxisCommand(np.full(1, np.nan), np.array([np.deg2rad(30.0)]))
    sim.command(twist)
    sim.advance(0.3)
    return sim


@pytest.mark.parametrize('mode', ['joint_velocity', 'planar', 'cartesian'])
def test_a_panda_hold_is_a_controlled_stop_within_the_datasheet(mode):
    sim = _moving_panda(mode)
    before = sim.dq.copy()
    assert np.abs(before).max() > 0.1
    bound = sim.stop_time()
    # The documented worst case: from the URDF top speeds, max_i v_max_i / a_i = 2.175 / 7.5 s.
    worst = np.max(ARM.velocity_limit / np.array(FRANKA_DATASHEET_ACCELERATION))
    assert bound <= worst and worst == pytest.approx(0.29)
    sim.hold()
    limit = np.array(FRANKA_DATASHEET_ACCELERATION) * sim.dt
    previous, positions = before, []
    for k in range(int(np.ceil(bound / sim.dt)) + 1):
        sim.step()
        if k == 0:
            assert np.abs(sim.dq).max() > 0.5 * np.abs(before).max()   # not stopped in one step
        assert np.all(np.abs(sim.dq - previous) <= limit * (1 + 1e-9))   # decelerating within the datasheet
        # as a whole: the joint velocity keeps its direction while it shrinks
        assert np.allclose(sim.dq, before * (sim.dq @ before) / (before @ before), atol=1e-12)
        previous = sim.dq.copy()
        positions.append(sim.q.copy())
    assert not sim.dq.any()   # zero velocity within the documented stop time
    q = sim.q.copy()
    sim.advance(0.5)
    assert np.array_equal(sim.q, q)   # then it holds the position where it stopped


@pytest.mark.parametrize('hold', ['watchdog', 'not_valid', 'estop'])
def test_every_panda_hold_decelerates_and_reaches_zero_velocity_in_the_bound(hold):
    runner = robot_runner('panda')   # joint_velocity: joint 7 at 30 deg/s
    runner.step(0.0)
    for k in range(1, 31):
        runner.command(command(k * 10 * MS, ['velocity'], [MODE_VELOCITY], [1.0], source='ikns'), k * 10 * MS)
        runner.step(k * 0.01)
    speed = runner.joint_arrays()[1][6]
    assert speed == pytest.approx(np.deg2rad(30.0))
    start_ms = 300
    if hold == 'not_valid':
        runner.command(command(301 * MS, ['velocity'], [MODE_VELOCITY], [np.nan], valid=False), 301 * MS)
    elif hold == 'estop':
        runner.estop(0.301, True)
    else:
        start_ms = 300 + 200   # the watchdog expires 200 ms after the last command
    velocities = {}
    for k in range(31, 70):
        runner.step(k * 0.01)
        velocities[k * 10] = runner.joint_arrays()[1][6]
    stop_ms = 1e3 * speed / FRANKA_DATASHEET_ACCELERATION[6]   # 26 ms at 20 rad/s^2
    first_tick = min(t for t in velocities if t > start_ms)
    assert 0.0 < velocities[first_tick] < speed   # braking, not stopped in one step
    assert all(v == 0.0 for t, v in velocities.items() if t >= first_tick + stop_ms + 10)


# ----------------------------------------------------------------------- item 3: Cartesian
def _line_run(twist, seconds, **parameters):
    sim = PandaSimulator(ARM, PandaParameters(mode='cartesian', **parameters))
    start = sim.tool_pose().copy()
    sim.command(AxisCommand(np.full(6, np.nan), np.array(twist, dtype=float)))
    direction = np.array(twist[:3]) / np.linalg.norm(twist[:3])
    off_line, rotation, travel = 0.0, 0.0, []
    for _ in range(round(seconds * sim.parameters.rate)):
        sim.step()
        moved = sim.tool_pose().translation - start.translation
        off_line = max(off_line, float(np.linalg.norm(moved - (moved @ direction) * direction)))
        rotation = max(rotation, float(np.linalg.norm(pin.log3(start.rotation.T @ sim.tool_pose().rotation))))
        travel.append(float(moved @ direction))
    return sim, off_line, np.rad2deg(rotation), np.array(travel)


@pytest.mark.parametrize('twist', [[-0.1, 0, 0, 0, 0, 0], [0, 0, -0.1, 0, 0, 0]])
def test_a_cartesian_line_into_a_joint_limit_halts_on_the_line(twist):
    sim, off_line, rotation, travel = _line_run(twist, 8.0)
    margin = sim.parameters.joint_limit_margin
    at_margin = (sim.q <= sim.q_lower + margin + 1e-3) | (sim.q >= sim.q_upper - margin - 1e-3)
    assert at_margin.any() and not sim.dq.any()   # a joint limit halted the whole motion
    assert travel[-1] > 0.1
    assert off_line < 2e-4 and rotation < 0.01   # (bent by 7.6 cm and 28 deg joint by joint)


def test_a_fast_cartesian_start_is_scaled_as_a_whole_and_stays_on_the_line():
    sim, off_line, rotation, travel = _line_run([0.25, 0, 0, 0, 0, 0], 0.5, linear_speed=0.25)
    speed = np.diff(travel) * sim.parameters.rate
    assert speed[-1] == pytest.approx(0.25, rel=1e-3)   # it got to the commanded speed
    assert np.argmax(speed > 0.249) > 20                # through an acceleration ramp
    assert off_line < 1e-4 and rotation < 1e-6          # (8.7 mm and 1.7 deg joint by joint)


def test_a_cartesian_stop_decelerates_on_the_line():
    sim = _moving_panda('cartesian')
    start, before = sim.tool_pose().copy(), sim.dq.copy()
    sim.command(AxisCommand(np.full(6, np.nan), np.zeros(6)))   # a zero twist, not a hold
    for _ in range(300):
        sim.step()
        assert np.allclose(sim.dq, before * (sim.dq @ before) / (before @ before), atol=1e-12)
    assert not sim.dq.any()
    assert np.linalg.norm(sim.tool_pose().translation - start.translation) < 0.01


# ----------------------------------------------------------------------- items 5-7: bad commands
@pytest.mark.parametrize('robot', ['extra_finger', 'planar_xra', 'panda'])
def test_a_not_valid_command_holds_at_once_whatever_its_values(robot):
    overrides, _, names, values = MUX_ROBOTS[robot]
    runner = robot_runner(robot, **overrides)
    runner.step(0.0)
    runner.command(command(10 * MS, names, [MODE_VELOCITY] * len(names), values), 10 * MS)
    assert runner.step(0.02) is SafetyState.ACTIVE
    garbage = command(25 * MS, names, [MODE_VELOCITY] * len(names), [float('nan')] * len(names), valid=False)
    garbage.dof_modes = array('B', [7] * len(names))
    assert runner.command(garbage, 25 * MS) is CommandOutcome.NOT_VALID
    assert runner.step(0.03) is SafetyState.INVALID


@pytest.mark.parametrize('bad', [float('nan'), float('inf')])
def test_a_non_finite_target_is_refused_and_the_xra_stays_finite(bad):
    runner = robot_runner('planar_xra', aim_at_command_target=True, command_dofs=['', 'extension'])
    runner.step(0.0)
    for k in range(1, 50):
        now = k * 10 * MS
        target = (0.3, bad, 0.0) if k < 25 else (1.1, np.tan(np.deg2rad(10.0)), 0.0)
        msg = command(now, ['extension'], [MODE_POSITION], [0.5], source='gaze_breath', target=target)
        if k < 25:
            with pytest.raises(InvalidMessage) as refused:
                runner.command(msg, now)
            assert refused.value.cause == 'non_finite'
        else:
            runner.command(msg, now)
        runner.step(k * 0.01)
        position, velocity, _ = runner.joint_arrays()
        tool, quaternion = runner.tool()
        assert np.isfinite(position).all() and np.isfinite(velocity).all()
        assert np.isfinite(tool).all() and np.isfinite(quaternion).all()
    assert runner.joint_arrays()[0][0] > 0.0   # the good target's bearing (10 deg) afterwards


def test_duplicate_dof_names_are_refused_in_the_configuration_and_in_a_command():
    with pytest.raises(ValueError, match=r"\['dof1'\] for more than one axis"):
        bindings_from_parameters(['dof1', 'dof1'], [1.0, 1.0], [1.0, 1.0], axes=2)
    with pytest.raises(ValueError, match='more than one axis'):
        robot_runner('panda', mode='planar', command_dofs=['dof1', 'dof1'], command_scales=[1.0, 1.0],
                     command_signs=[1.0, 1.0])
    bindings_from_parameters(['', ''], [1.0, 1.0], [1.0, 1.0], axes=2)   # unbound axes are not names
    runner = robot_runner('planar_xra')
    with pytest.raises(InvalidMessage) as refused:
        runner.command(command(0, ['extension', 'extension'], [MODE_VELOCITY] * 2, [1.0, -1.0]), 0)
    assert refused.value.cause == 'duplicate_dof'


def test_commands_from_two_sources_within_the_watchdog_time_are_a_conflict():
    runner = robot_runner('planar_xra')
    runner.command(command(10 * MS, ['extension'], [MODE_VELOCITY], [1.0], source='emg'), 10 * MS)
    runner.command(command(20 * MS, ['extension'], [MODE_VELOCITY], [1.0], source='emg'), 20 * MS)
    assert runner.source_conflict is None
    runner.command(command(30 * MS, ['extension'], [MODE_VELOCITY], [-1.0], source='gaze_breath'), 30 * MS)
    assert runner.source_conflict == ('emg', 'gaze_breath')
    runner.source_conflict = None
    # A hand-over after the watchdog time is not a conflict.
    runner.command(command(500 * MS, ['extension'], [MODE_VELOCITY], [1.0], source='ikns'), 500 * MS)
    assert runner.source_conflict is None
