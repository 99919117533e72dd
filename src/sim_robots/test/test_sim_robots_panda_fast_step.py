"""The Panda's float-based joint-mode steps (``PandaSimulator._joint_steps``) against the array
form they replace (the numpy step written out here, as it stood before): bit-for-bit equal
positions and velocities over random command sequences, near the limits included, and the
lazily computed tool pose and gravity torques equal to Pinocchio's at the same q."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim_robots.core.command_map import AxisCommand
from sim_robots.core.minimum_jerk import MinimumJerkMove
from sim_robots.core.panda import PandaParameters, PandaSimulator
from sim_robots.core.safety import rate_limit
from srl_common.robot_models import panda_arm_model

ARM = panda_arm_model()


class ArrayStep:
    """The joint-mode step in numpy arrays (the reference), on its own state."""

    def __init__(self, sim: PandaSimulator) -> None:
        self.sim, self.q, self.dq, self.move = sim, sim.q.copy(), sim.dq.copy(), None

    def braking_bounds(self):
        s, p = self.sim, self.sim.parameters
        accel = np.asarray(p.max_acceleration)
        half_step = accel * s.dt / 2
        to_lower = np.maximum(self.q - (s.q_lower + p.joint_limit_margin), 0.0)
        to_upper = np.maximum((s.q_upper - p.joint_limit_margin) - self.q, 0.0)
        return (half_step - np.sqrt(half_step**2 + 2 * accel * to_lower),
                np.sqrt(half_step**2 + 2 * accel * to_upper) - half_step)

    def limit_velocity(self, desired, braking=True):
        s, margin = self.sim, self.sim.parameters.joint_limit_margin
        limited = np.clip(desired, *self.braking_bounds()) if braking else desired
        near_lower = (self.q <= s.q_lower + margin) & (limited < 0)
        near_upper = (self.q >= s.q_upper - margin) & (limited > 0)
        limited = np.where(near_lower | near_upper, 0.0, limited)
        ratio = np.max(np.abs(limited) / s.dq_limit)
        return limited / ratio if ratio > 1.0 else limited

    def desired_velocity(self):
        s, p = self.sim, self.sim.parameters
        desired = s._joint_velocity.copy()
        targets = np.isfinite(s._target_position)
        if p.mode == 'planar' and targets.any():
            joints = list(s.axis_joints)
            target = s._target_position[joints]
            goal = np.where(np.isfinite(target), target, self.q[joints])
            if self.move is None or (self.move.finished and np.abs(goal - self.move.goal).max() > 1e-6):
                self.move = MinimumJerkMove(self.q[joints], goal, p.move_duration)
            position, velocity = self.move.advance(s.dt)
            desired[joints] = velocity + p.position_gain * (position - self.q[joints])
            return desired
        if targets.any():
            error = np.where(targets, s._target_position - self.q, 0.0)
            speed = p.single_joint_speed
            desired = np.where(targets, np.clip(p.position_gain * error, -speed, speed), desired)
        return desired

    def step(self):
        s = self.sim
        desired = self.limit_velocity(self.desired_velocity())
        dq = rate_limit(self.dq, desired, np.asarray(s.parameters.max_acceleration), s.dt)
        self.dq = self.limit_velocity(dq, braking=False)
        self.q = np.clip(self.q + self.dq * s.dt, s.q_lower, s.q_upper)


values = st.lists(st.floats(-3.0, 3.0, allow_nan=False), min_size=2, max_size=2)
commands = st.lists(st.tuples(st.booleans(), values, st.integers(1, 120)), min_size=1, max_size=5)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mode=st.sampled_from(['joint_velocity', 'planar']),
       start=st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7), sequence=commands)
def test_float_steps_equal_the_array_steps_bit_for_bit(mode, start, sequence):
    lower, upper = ARM.lower_position_limit, ARM.upper_position_limit
    initial = lower + np.array(start) * (upper - lower)  # the limits and margins included
    sim = PandaSimulator(ARM, PandaParameters(mode=mode, rate=500.0, initial_positions=tuple(initial),
                                              move_duration=0.2))
    reference = ArrayStep(sim)
    n = len(sim.axis_names)
    for as_position, axis_values, steps in sequence:
        command = AxisCommand.empty(n)
        scaled = np.array(axis_values[:n]) * np.maximum(np.abs(sim.upper), sim.max_speed)
        (command.position if as_position else command.velocity)[:] = scaled
        sim.command(command)
        if sim._move is None:
            reference.move = None
        for index in range(steps):
            if index % 2:
                sim.step()
            else:
                sim.advance(sim.dt)
            reference.step()
            np.testing.assert_array_equal(sim.q, reference.q)
            np.testing.assert_array_equal(sim.dq, reference.dq)
    data = ARM.model.createData()
    np.testing.assert_array_equal(sim.effort, pin.rnea(ARM.model, data, sim.q, np.zeros(7), np.zeros(7)))
    pin.framesForwardKinematics(ARM.model, data, sim.q)
    np.testing.assert_array_equal(sim.tool_pose().homogeneous, data.oMf[ARM.tool_frame_id].homogeneous)


def test_a_run_of_steps_equals_the_steps_one_by_one():
    one, many = (PandaSimulator(ARM, PandaParameters(mode='planar')) for _ in range(2))
    for sim in (one, many):
        command = AxisCommand.empty(2)
        command.position[:] = [0.3, -2.0]
        sim.command(command)
    for _ in range(700):
        one.step()
    assert many.advance(0.7) == 700
    np.testing.assert_array_equal(one.q, many.q)
    np.testing.assert_array_equal(one.dq, many.dq)
    assert np.abs(one.dq).max() > 0


def counted_limited_steps(sim):
    """Count the steps ``_joint_steps`` leaves to the general (every limit) step."""
    calls = []
    general = sim._limited_step

    def counting(*arguments):
        calls.append(1)
        return general(*arguments)
    sim._limited_step = counting
    return calls


@pytest.mark.parametrize('targets', [(0.3, -2.0), (1.70, -0.2), (-1.7, -3.0)])
def test_free_steps_equal_the_array_steps_far_from_and_near_the_limits(targets):
    """Planar moves at the node's rates: the free steps of a move (no limit near) and the
    general steps near the limits (the second and third targets are inside the margins) give
    the array form's bits, and both kinds of step ran."""
    sim = PandaSimulator(ARM, PandaParameters(mode='planar', move_duration=1.0))
    reference = ArrayStep(sim)
    calls = counted_limited_steps(sim)
    command = AxisCommand.empty(2)
    command.position[:] = targets
    sim.command(command)
    for _ in range(150):  # 1.5 s at 100 Hz control, 10 internal steps each
        sim.advance(0.01)
        for _ in range(10):
            reference.step()
        np.testing.assert_array_equal(sim.q, reference.q)
        np.testing.assert_array_equal(sim.dq, reference.dq)
    assert (0 < len(calls) < 1500) if targets != (0.3, -2.0) else not calls


@pytest.mark.parametrize('as_position', [False, True])
@pytest.mark.parametrize('value', [1.0, -0.4, 2.8])
def test_single_axis_free_steps_equal_the_array_steps(as_position, value):
    """joint_velocity mode at the node's rates, a velocity (rad/s) or a position (rad) command
    of the last joint (2.8 rad is inside its upper margin, 2.8973 - 0.1; the velocity moves run
    into the limits): the free steps and the general steps give the array form's bits."""
    sim = PandaSimulator(ARM, PandaParameters(mode='joint_velocity'))
    reference = ArrayStep(sim)
    calls = counted_limited_steps(sim)
    command = AxisCommand.empty(1)
    (command.position if as_position else command.velocity)[:] = value
    sim.command(command)
    for _ in range(400):  # 4 s at 100 Hz control, 10 internal steps each
        sim.advance(0.01)
        for _ in range(10):
            reference.step()
        np.testing.assert_array_equal(sim.q, reference.q)
        np.testing.assert_array_equal(sim.dq, reference.dq)
    assert np.abs(sim.q - np.array(sim.parameters.initial_positions)).max() > 0.1
    if value == 2.8 and not as_position:  # beyond the joint's URDF speed (2.61 rad/s): never free
        assert len(calls) == 4000
    else:
        assert len(calls) < 4000


def test_runner_tool_quaternion_is_the_rotation_of_the_tool_pose():
    """``PandaRunner.tool()`` (the quaternion's coefficients read at once) against the x y z w
    properties it replaces, bit for bit, and against SciPy's conversion of the rotation."""
    from scipy.spatial.transform import Rotation

    from sim_robots.offline import PandaCore
    from srl_common.bag_types import srl_typestore

    runner = PandaCore(srl_typestore()).runner
    rng = np.random.default_rng(3)
    for _ in range(20):
        runner.robot.q = ARM.lower_position_limit + rng.random(7) * (ARM.upper_position_limit
                                                                     - ARM.lower_position_limit)
        position, quaternion = runner.tool()
        placement = runner.robot.tool_pose()
        q = pin.Quaternion(placement.rotation)
        np.testing.assert_array_equal(quaternion, [q.x, q.y, q.z, q.w])
        np.testing.assert_array_equal(position, placement.translation)
        independent = Rotation.from_matrix(placement.rotation).as_quat()
        sign = np.sign(independent @ quaternion)
        np.testing.assert_allclose(quaternion, sign * independent, atol=1e-12)
