"""Panda simulator core: limits (property test), gravity torques, minimum jerk, DLS, singularity."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim_robots.core.command_map import AxisCommand
from sim_robots.core.minimum_jerk import MinimumJerkMove
from sim_robots.core.panda import MAX_ACCELERATION, PandaParameters, PandaSimulator
from sim_robots.core.singularity import DlsParameters, condition_number, slow_down_scale
from srl_common.robot_models import panda_arm_model

ARM = panda_arm_model()


def simulator(**kwargs):
    return PandaSimulator(ARM, PandaParameters(**kwargs))


def command(sim, positions=None, velocities=None):
    n = len(sim.axis_names)
    out = AxisCommand.empty(n)
    if positions is not None:
        out.position[:] = positions
    if velocities is not None:
        out.velocity[:] = velocities
    return out


axis_values = st.lists(st.floats(-5.0, 5.0, allow_nan=False), min_size=6, max_size=6)
step = st.tuples(st.booleans(), axis_values, st.integers(1, 200))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mode=st.sampled_from(['joint_velocity', 'planar', 'cartesian']),
       start=st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7),
       sequence=st.lists(step, min_size=1, max_size=6))
def test_panda_limits_hold_under_any_command_sequence(mode, start, sequence):
    lower, upper = ARM.lower_position_limit, ARM.upper_position_limit
    initial = lower + (np.array(start) + 1.0) / 2.0 * (upper - lower)
    sim = simulator(mode=mode, rate=200.0, initial_positions=tuple(initial), move_duration=0.5)
    n = len(sim.axis_names)
    previous = sim.dq.copy()
    accel = np.array(MAX_ACCELERATION)
    for as_position, values, steps in sequence:
        # Values are deliberately outside the map's ranges: the core must still hold limits.
        values = np.array(values[:n]) * np.maximum(np.abs(sim.upper), sim.max_speed)
        sim.command(command(sim, positions=values) if as_position else command(sim, velocities=values))
        for _ in range(steps):
            near_lower, near_upper = sim.q <= lower + 0.1, sim.q >= upper - 0.1
            sim.step()
            assert np.all(sim.q >= lower) and np.all(sim.q <= upper)
            assert np.all(np.abs(sim.dq) <= ARM.velocity_limit * (1 + 1e-9))
            # A joint inside the margin never moves further towards its limit.
            assert not np.any(near_lower & (sim.dq < 0)) and not np.any(near_upper & (sim.dq > 0))
            if not (near_lower | near_upper).any() and not (sim.q <= lower + 0.1).any() and not (
                    sim.q >= upper - 0.1).any():
                assert np.all(np.abs(sim.dq - previous) <= accel * sim.dt * (1 + 1e-9))
            assert np.all(np.abs(sim.effort) <= ARM.effort_limit)
            previous = sim.dq.copy()


def test_gravity_torques_match_pinocchio():
    rng = np.random.default_rng(3)
    data = ARM.model.createData()
    for _ in range(5):
        q = rng.uniform(ARM.lower_position_limit, ARM.upper_position_limit)
        sim = simulator(initial_positions=tuple(q))
        expected = pin.computeGeneralizedGravity(ARM.model, data, q)
        assert np.allclose(sim.effort, expected, atol=1e-9)
        assert np.abs(expected).max() > 1.0   # not trivially zero


def test_minimum_jerk_profile_shape_and_duration():
    move = MinimumJerkMove(np.array([0.0]), np.array([1.0]), 4.0)
    assert move.sample(0.0)[0][0] == 0.0 and move.sample(4.0)[0][0] == pytest.approx(1.0)
    assert move.sample(2.0)[0][0] == pytest.approx(0.5)
    assert move.sample(2.0)[1][0] == pytest.approx(1.875 / 4.0)
    assert move.sample(0.0)[1][0] == 0.0 and move.sample(4.0)[1][0] == pytest.approx(0.0)
    times = np.linspace(0.0, 4.0, 401)
    positions = np.array([move.sample(t)[0][0] for t in times])
    assert np.all(np.diff(positions) >= 0)
    assert move.sample(5.0)[0][0] == pytest.approx(1.0)


def test_planar_mode_moves_joints_2_and_4_by_minimum_jerk_in_the_given_time():
    sim = simulator(mode='planar', rate=500.0, move_duration=1.0)
    assert sim.axis_names == ('panda_joint2', 'panda_joint4')
    start = sim.q.copy()
    goal = start[[1, 3]] + np.array([0.3, -0.2])
    sim.command(command(sim, positions=goal))
    half = int(0.5 * 500)
    for _ in range(half):
        sim.step()
    assert np.allclose(sim.q[[1, 3]], start[[1, 3]] + 0.5 * np.array([0.3, -0.2]), atol=5e-3)
    assert np.allclose(sim.dq[[1, 3]], 1.875 * np.array([0.3, -0.2]), rtol=0.03)
    for _ in range(half + 5):
        sim.step()
    assert np.allclose(sim.q[[1, 3]], goal, atol=2e-3)
    assert np.allclose(sim.q[[0, 2, 4, 5, 6]], start[[0, 2, 4, 5, 6]])
    assert np.abs(sim.dq).max() < 0.02


def test_single_joint_velocity_mode_is_30_deg_per_s_on_the_last_joint():
    sim = simulator()
    assert sim.axis_names == ('panda_joint7',)
    start = sim.q.copy()
    sim.command(command(sim, velocities=sim.max_speed))
    sim.advance(1.0)
    assert sim.dq[6] == pytest.approx(np.deg2rad(30.0))
    assert sim.q[6] - start[6] == pytest.approx(np.deg2rad(30.0), abs=0.01)
    assert np.allclose(sim.q[:6], start[:6])


def test_dls_tracks_a_small_cartesian_motion():
    sim = simulator(mode='cartesian')
    start = sim.tool_pose().copy()
    twist = np.array([0.05, -0.02, 0.03, 0.0, 0.0, 0.0])
    sim.command(command(sim, velocities=twist))
    sim.advance(0.5)
    sim.command(command(sim, velocities=np.zeros(6)))
    sim.advance(0.05)
    end = sim.tool_pose()
    moved = end.translation - start.translation
    # 0.5 s at the twist, less the acceleration ramps (a few ms).
    assert np.allclose(moved, twist[:3] * 0.5, atol=1.5e-3)
    assert np.linalg.norm(pin.log3(start.rotation.T @ end.rotation)) < 1e-3


def test_singularity_scale_follows_moveit_servo_thresholds():
    params = DlsParameters()
    assert slow_down_scale(10.0, True, params) == 1.0
    assert slow_down_scale(23.5, True, params) == pytest.approx(0.5)
    assert slow_down_scale(30.0, True, params) == 0.0
    assert slow_down_scale(40.0, False, params) == 1.0


def test_cartesian_motion_towards_the_elbow_singularity_slows_then_halts():
    # Reaching outward stretches the elbow (joint 4 towards 0): the condition number rises.
    sim = simulator(mode='cartesian', initial_positions=(0.0, 0.3, 0.0, -1.6, 0.0, 1.9, 0.785))
    reach = sim.tool_pose().translation.copy()
    sim.command(command(sim, velocities=np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0])))
    scales = []
    for _ in range(8000):
        sim.step()
        scales.append(sim.speed_scale)
    jacobian = pin.computeFrameJacobian(ARM.model, ARM.model.createData(), sim.q, ARM.tool_frame_id,
                                        pin.LOCAL_WORLD_ALIGNED)
    assert sim.tool_pose().translation[0] > reach[0] + 0.05   # it did move outward
    assert min(scales) < 0.2                                  # it slowed down
    assert condition_number(jacobian) < 31.0                  # and stopped before the halt
    assert np.abs(sim.dq).max() < 0.05


# MoveIt Servo's Panda test poses (moveit_servo tests/test_utils.cpp) with a +x tool motion:
# ready -> no warning, approaching -> decelerate, singular -> halt; leaving (-x) is not slowed here.
SERVO_POSES = [
    ('ready', (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785), 1.0, (1.0, 1.0)),
    ('approaching', (0.0, 0.334, 0.0, -1.177, 0.0, 1.510, 0.785), 1.0, (0.05, 0.99)),
    ('singular', (-0.0001, 0.5690, 0.0005, -0.7782, 0.0, 1.3453, 0.7845), 1.0, (0.0, 0.0)),
    ('leaving', (0.0, 0.3458, 0.0, -1.1424, 0.0, 1.4865, 0.785), -1.0, (1.0, 1.0)),
]


@pytest.mark.parametrize(('label', 'pose', 'direction', 'scale_range'), SERVO_POSES)
def test_singularity_scaling_on_moveit_servo_panda_test_poses(label, pose, direction, scale_range):
    sim = simulator(mode='cartesian', initial_positions=pose)
    sim.command(command(sim, velocities=np.array([direction * 0.05, 0, 0, 0, 0, 0])))
    sim.step()
    assert scale_range[0] <= sim.speed_scale <= scale_range[1], (label, sim.condition, sim.speed_scale)
    if label == 'singular':
        assert sim.condition > 30 and not sim.dq.any()
