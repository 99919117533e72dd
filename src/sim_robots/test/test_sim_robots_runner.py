"""RobotRunner (the per-step glue of the live nodes and the offline cores) without ROS."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from sim_robots.core.robot_runner import OBJECT_OTHER, OBJECT_TARGET, CommandOutcome, RobotRunner
from sim_robots.core.runners import ExtraFingerRunner, PandaRunner, PlanarXraRunner
from sim_robots.core.safety import SafetyState
from srl_common.conversions import MODE_POSITION, MODE_VELOCITY, InvalidMessage

SECOND = 1_000_000_000


class _RecordingAxis:
    """A one-axis simulator that records what the runner asks of it."""

    axis_names = ('axis',)
    lower, upper, max_speed = np.array([-1.0]), np.array([1.0]), np.array([2.0])

    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def command(self, axis_command, dt):
        self.calls.append(('command', float(axis_command.velocity[0]), float(axis_command.position[0]), dt))

    def hold(self):
        self.calls.append(('hold',))

    def step(self, dt):
        self.calls.append(('step', dt))


class _Runner(RobotRunner):
    joint_names = ('axis',)

    def make_robot(self, params):
        return _RecordingAxis()

    def joint_arrays(self):
        return np.zeros(1), np.zeros(1), np.zeros(1)

    def tool(self):
        return np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0])


def _params(**changes):
    values = {'control_rate': 100.0, 'input_timeout': 0.2, 'max_command_age': 0.5,
              'command_dofs': ['dof1'], 'command_scales': [1.0], 'command_signs': [1.0]}
    return SimpleNamespace(**{**values, **changes})


def _command(stamp_ns, values=(0.5,), modes=(MODE_VELOCITY,), names=('dof1',), valid=True, target=None):
    sec, nanosec = divmod(stamp_ns, SECOND)
    point = SimpleNamespace(x=0.0, y=0.0, z=0.0) if target is None else SimpleNamespace(
        x=target[0], y=target[1], z=target[2])
    return SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nanosec)),
                           source='test', dof_names=list(names), dof_modes=list(modes),
                           values=np.array(values, dtype=float), valid=valid, has_target=target is not None,
                           target_id='cup' if target is not None else '', target=point)


def test_the_first_tick_and_a_clock_going_back_only_restart_the_timing():
    runner = _Runner(_params())
    assert runner.step(10.0) is None and runner.robot.calls == []
    assert runner.step(10.01) is SafetyState.NO_COMMAND
    assert runner.robot.calls == [('hold',), ('step', pytest.approx(0.01))]
    runner.robot.calls.clear()
    assert runner.step(9.0) is None and runner.robot.calls == []  # bag loop
    runner.step(9.02)
    assert runner.robot.calls[-1] == ('step', pytest.approx(0.02))


def test_the_time_step_is_capped_at_five_control_periods():
    runner = _Runner(_params(control_rate=50.0))
    runner.step(1.0)
    runner.step(3.0)  # a 2 s stall
    assert runner.robot.calls[-1] == ('step', pytest.approx(5.0 / 50.0))


def test_a_valid_command_drives_the_axis_until_the_watchdog_expires():
    runner = _Runner(_params())
    runner.step(1.0)
    assert runner.command(_command(1 * SECOND), 1 * SECOND) is CommandOutcome.APPLIED
    assert runner.step(1.01) is SafetyState.ACTIVE
    # Velocity 0.5 of the axis's 2.0 max speed, for the 10 ms step.
    (_, velocity, position, dt), step = runner.robot.calls[-2:]
    assert velocity == 1.0 and np.isnan(position) and dt == pytest.approx(0.01)
    assert step == ('step', pytest.approx(0.01))
    assert runner.step(1.21) is SafetyState.WATCHDOG  # 0.21 s after the command
    assert runner.robot.calls[-2] == ('hold',)


def test_rejected_commands_raise_and_do_not_feed_the_watchdog():
    runner = _Runner(_params())
    with pytest.raises(InvalidMessage) as stale:
        runner.command(_command(0), 1 * SECOND)  # 1 s old, limit 0.5 s
    assert stale.value.cause == 'stale'
    with pytest.raises(InvalidMessage) as out_of_range:
        runner.command(_command(SECOND, values=(1.5,)), SECOND)
    assert out_of_range.value.cause == 'range'
    runner.step(1.0)
    assert runner.step(1.01) is SafetyState.NO_COMMAND
    # max_command_age 0 disables the stale check.
    relaxed = _Runner(_params(max_command_age=0.0))
    assert relaxed.command(_command(0), 100 * SECOND) is CommandOutcome.APPLIED


def test_a_not_valid_command_holds_and_an_unbound_one_maps_to_nothing():
    runner = _Runner(_params())
    runner.step(1.0)
    runner.command(_command(SECOND), SECOND)
    assert runner.command(_command(SECOND, valid=False), SECOND) is CommandOutcome.NOT_VALID
    assert runner.step(1.01) is SafetyState.INVALID and runner.robot.calls[-2] == ('hold',)
    outcome = runner.command(_command(SECOND, names=('other',), modes=(MODE_POSITION,)), SECOND)
    assert outcome is CommandOutcome.UNBOUND
    assert not runner.axis_command.commanded().any()


def test_the_estop_holds_at_once_and_needs_a_fresh_command_after_release():
    runner = _Runner(_params())
    runner.step(1.0)
    runner.command(_command(SECOND), SECOND)
    runner.estop(1.005, True)
    assert runner.robot.calls[-1] == ('hold',)
    assert runner.step(1.01) is SafetyState.ESTOP
    runner.estop(1.02, False)
    assert runner.step(1.03) is SafetyState.ESTOP_RELEASED
    runner.command(_command(1_040_000_000), 1_040_000_000)
    assert runner.step(1.05) is SafetyState.ACTIVE


def _sim_robots_params(node, **changes):
    from pathlib import Path

    import yaml
    from ament_index_python.packages import get_package_share_directory

    path = Path(get_package_share_directory('sim_robots')) / 'config' / f'{node}.yaml'
    values = yaml.safe_load(path.read_text())['/**']['ros__parameters']
    return SimpleNamespace(**{**values, **changes})


def test_the_panda_runner_steps_whole_internal_steps_and_carries_the_remainder():
    runner = PandaRunner(_sim_robots_params('panda', mode='planar', command_dofs=['dof1', 'dof2'],
                                            command_scales=[1.0, 1.0], command_signs=[1.0, 1.0],
                                            control_rate=80.0))
    steps = []
    runner.robot.advance = lambda duration, original=runner.robot.advance: steps.append(
        original(duration)) or steps[-1]
    runner.step(0.0)
    for k in range(1, 9):  # 8 ticks of 12.5 ms at a 1 kHz internal rate
        runner.step(k * 0.0125)
    assert sum(steps) == 100 and set(steps) == {12, 13}
    position, velocity, effort = runner.joint_arrays()
    assert position.shape == velocity.shape == effort.shape == (7,)
    _, quaternion = runner.tool()
    assert np.linalg.norm(quaternion) == pytest.approx(1.0)


def test_the_extra_finger_runner_reports_a_grasp_once_made_and_once_broken():
    runner = ExtraFingerRunner(_sim_robots_params('extra_finger', object_width=0.05))
    runner.step(0.0)
    changes = []
    for k in range(1, 201):  # close for 1 s, then open for 1 s, at 100 Hz
        now_ns = k * 10_000_000
        runner.command(_command(now_ns, values=(1.0 if k <= 100 else 0.0,), modes=(MODE_POSITION,),
                                names=('closure',)), now_ns)
        runner.step(now_ns * 1e-9)
        changes += [(k, c.make, c.object_type, c.object_id) for c in runner.contact_changes()]
    assert [(make, kind, name) for _, make, kind, name in changes] == [
        (True, OBJECT_OTHER, 'object'), (False, OBJECT_OTHER, 'object')]
    assert changes[0][0] < 100 < changes[1][0]


def test_the_planar_xra_runner_touches_the_command_target():
    runner = PlanarXraRunner(_sim_robots_params('planar_xra'))
    runner.step(0.0)
    changes = []
    for k in range(1, 301):  # 3 s: centre rotation, extension 0.375 of 0.40 m = 0.15 m
        now_ns = k * 10_000_000
        runner.command(_command(now_ns, values=(0.5, 0.375), modes=(MODE_POSITION, MODE_POSITION),
                                names=('rotation', 'extension'), target=(0.30, 0.0, 0.0)), now_ns)
        runner.step(now_ns * 1e-9)
        changes += [(c.make, c.object_type, c.object_id) for c in runner.contact_changes()]
    assert runner.command_target.target_id == 'cup'
    assert changes == [(True, OBJECT_TARGET, 'cup')]
    assert runner.joint_arrays()[0][1] == pytest.approx(0.15, abs=0.002 + 1e-9)


def test_a_bad_robot_configuration_raises_value_error():
    with pytest.raises(ValueError, match='one entry per axis'):
        ExtraFingerRunner(_sim_robots_params('extra_finger', command_dofs=['closure', 'other']))
    with pytest.raises(ValueError, match='base_position'):
        PlanarXraRunner(_sim_robots_params('planar_xra', base_position=[0.1, 0.0]))
