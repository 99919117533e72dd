"""The Panda's Cartesian kernel (``sim_robots.core.cartesian_kernel``) against independent
references and against the Python form it replaced (written out here, as it stood: Pinocchio's
frame Jacobian, numpy's LAPACK SVD, ``singularity.dls_velocity`` / ``slow_down_scale`` and the
array form of the limits), with one change to the look-ahead: both ways along v_min (the
old one-sided probe's decision followed the sign LAPACK gave the pair u_min, v_min where the
probe's step look_ahead / s_min is not small, so two correct SVDs disagreed on it).

* Kinematics: the kernel's Jacobian and tool pose equal Pinocchio's ``computeFrameJacobian``
  (LOCAL_WORLD_ALIGNED) and ``updateFramePlacement`` within 1e-12 (values of order 1: a few
  eps of rounding in a different summation order).
* SVD: the Jacobi SVD reconstructs J within 1e-13 with orthonormal U and V rows, and its
  singular values equal numpy's (LAPACK gesdd) within 1e-12 s_max.
* Steps: the arithmetic differs (the SVD's algorithm, the Jacobian's summation order), so a
  trajectory agrees within a tolerance, not to the bit: joint positions and velocities within
  1e-9 rad, rad/s (the per-step differences are ~1e-16 and the step is contracting or
  neutral: far below it over thousands of steps), condition and scales within 1e-9 relative,
  and the same decisions at every control period: blending or on line, slowed down or not,
  halted or not.
"""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim_robots.core.cartesian_kernel import KinematicChain, jacobi_svd, tool_jacobian
from sim_robots.core.command_map import AxisCommand
from sim_robots.core.panda import PandaParameters, PandaSimulator
from sim_robots.core.safety import rate_limit_whole
from sim_robots.core.singularity import dls_velocity, slow_down_scale
from srl_common.robot_models import panda_arm_model

ARM = panda_arm_model()


def braking_bounds(sim, accel):
    margin = sim.parameters.joint_limit_margin
    half_step = accel * sim.dt / 2
    to_lower = np.maximum(sim.q - (sim.q_lower + margin), 0.0)
    to_upper = np.maximum((sim.q_upper - margin) - sim.q, 0.0)
    return (half_step - np.sqrt(half_step**2 + 2 * accel * to_lower),
            np.sqrt(half_step**2 + 2 * accel * to_upper) - half_step)


def limit_velocity(sim, desired, braking=True):
    margin = sim.parameters.joint_limit_margin
    accel = np.asarray(sim.parameters.max_acceleration)
    limited = np.clip(desired, *braking_bounds(sim, accel)) if braking else desired
    near_lower = (sim.q <= sim.q_lower + margin) & (limited < 0)
    near_upper = (sim.q >= sim.q_upper - margin) & (limited > 0)
    limited = np.where(near_lower | near_upper, 0.0, limited)
    ratio = np.max(np.abs(limited) / sim.dq_limit)
    return limited / ratio if ratio > 1.0 else limited


def svd(sim, q):
    jacobian = pin.computeFrameJacobian(sim.model, sim.data, q, sim.tool_frame, pin.LOCAL_WORLD_ALIGNED)
    sim._kinematics_q = None  # data now holds the kinematics of this q (maybe a probe)
    return np.linalg.svd(jacobian, full_matrices=False)


def probe_condition(sim, q):
    _, s_probe, _ = svd(sim, q)
    return s_probe[0] / max(s_probe[-1], 1e-12)


def cartesian_velocity(sim, flip=1.0):
    """The reference: ``_cartesian_velocity`` as it stood (Pinocchio, numpy's SVD), with the
    look-ahead both ways (see the module's docstring)."""
    if not sim._twist.any():
        sim.speed_scale = 1.0
        return np.zeros(7)
    u, s, vt = svd(sim, sim.q)
    u, vt = u * flip, vt * flip  # the pair's sign is any SVD's choice: flip = -1 takes the other
    sim.condition = float(s[0] / s[-1]) if s[-1] > 0 else float('inf')
    towards = False
    dls = sim.parameters.dls
    if sim.condition > dls.slow_condition:
        step = dls.look_ahead / max(s[-1], 1e-9)
        plus, minus = (probe_condition(sim, sim.q + vt[-1] * sign * step) for sign in (1.0, -1.0))
        dot = float(u[:, -1] @ sim._twist)
        towards = dot > 0.0 if plus > minus else (dot < 0.0 if minus > plus else False)
    sim.speed_scale = slow_down_scale(sim.condition, towards, dls)
    return dls_velocity(u, s, vt, sim._twist * sim.speed_scale, dls)


def array_cartesian_step(sim):
    """The reference: ``_cartesian_step`` in arrays, then ``step``'s safety net and integration."""
    max_accel = np.asarray(sim.parameters.max_acceleration)
    accel = max_accel * sim.dt
    w = cartesian_velocity(sim)
    stop_time = float(np.max(np.abs(w) / max_accel))
    together = np.abs(w) / stop_time if stop_time > 0 else max_accel
    lower, upper = braking_bounds(sim, np.maximum(together, 1e-9))
    lower, upper = np.maximum(lower, -sim.dq_limit), np.minimum(upper, sim.dq_limit)
    with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
        bound = np.where(w > 0, upper / w, np.where(w < 0, lower / w, np.inf))
        sigma_max = float(np.clip(np.min(bound), 0.0, 1.0))
        first, second = (sim.dq - accel) / w, (sim.dq + accel) / w
    moving = w != 0
    feasible = bool(np.all(np.abs(sim.dq[~moving]) <= accel[~moving]))
    low = max(0.0, float(np.max(np.minimum(first, second)[moving], initial=0.0)))
    high = min(sigma_max, float(np.min(np.maximum(first, second)[moving], initial=sigma_max)))
    sim.blending = not (feasible and low <= high) or not (moving.any() or not sim.dq.any())
    if not sim.blending:
        sim.twist_scale = high * sim.speed_scale
        dq = high * w
    else:
        sim.twist_scale = sigma_max * sim.speed_scale
        dq = limit_velocity(sim, rate_limit_whole(sim.dq, sigma_max * w, accel / sim.dt, sim.dt))
    sim.dq = limit_velocity(sim, dq, braking=False)
    sim.q = np.clip(sim.q + sim.dq * sim.dt, sim.q_lower, sim.q_upper)


def reference_advance(sim, seconds):
    for _ in range(round(seconds / sim.dt)):
        if sim.stopping:
            sim.step()  # the stop's own step, unchanged
        else:
            array_cartesian_step(sim)


TOLERANCE = 1e-9  # rad, rad/s; relative for the condition and the scales


def decisions(sim) -> tuple:
    """What the step decided: blending or on line, slowed down, halted, stopping."""
    return sim.blending, sim.speed_scale < 1.0, sim.speed_scale == 0.0, sim.twist_scale == 0.0, sim.stopping


def assert_same(fast, reference):
    np.testing.assert_allclose(fast.q, reference.q, rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(fast.dq, reference.dq, rtol=0, atol=TOLERANCE)
    assert decisions(fast) == decisions(reference)
    assert fast.condition == pytest.approx(reference.condition, rel=TOLERANCE)
    assert fast.speed_scale == pytest.approx(reference.speed_scale, rel=TOLERANCE, abs=TOLERANCE)
    assert fast.twist_scale == pytest.approx(reference.twist_scale, rel=TOLERANCE, abs=TOLERANCE)


def random_positions(rng, count, spread=1.0):
    lower, upper = ARM.lower_position_limit, ARM.upper_position_limit
    middle, half = (lower + upper) / 2, (upper - lower) / 2 * spread
    return rng.uniform(middle - half, middle + half, size=(count, 7))


def test_the_kernel_jacobian_and_tool_pose_equal_pinocchio():
    model, data, frame = ARM.model, ARM.model.createData(), ARM.tool_frame_id
    chain = KinematicChain(model, frame)
    jacobian, rotation, translation = np.empty((6, 7)), np.empty((3, 3)), np.empty(3)
    for q in random_positions(np.random.default_rng(1), 2000, spread=1.5):  # beyond the limits too
        tool_jacobian(q, *chain.arguments(), jacobian, rotation, translation)
        expected = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)
        placement = pin.updateFramePlacement(model, data, frame)
        np.testing.assert_allclose(jacobian, expected, rtol=0, atol=1e-12)
        np.testing.assert_allclose(rotation, placement.rotation, rtol=0, atol=1e-12)
        np.testing.assert_allclose(translation, placement.translation, rtol=0, atol=1e-12)


def test_the_chain_refuses_joints_it_does_not_model():
    model = pin.Model()
    prismatic = pin.JointModelPrismaticUnaligned(np.array([1.0, 0.0, 0.0]))
    joint = model.addJoint(0, prismatic, pin.SE3.Identity(), 'j')
    model.addFrame(pin.Frame('tool', joint, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    with pytest.raises(ValueError, match='revolute'):
        KinematicChain(model, model.getFrameId('tool'))


def svd_cases():
    """Panda Jacobians (near singular ones included: a straight elbow, a straight wrist) and
    random matrices of condition numbers up to 1e8."""
    rng = np.random.default_rng(2)
    chain = KinematicChain(ARM.model, ARM.tool_frame_id)
    jacobian, rotation, translation = np.empty((6, 7)), np.empty((3, 3)), np.empty(3)
    near_singular = np.array([[0.0, 0.3, 0.0, -0.0698, 0.0, 1.0, 0.0],
                              [0.2, -0.5, 0.1, -2.0, 0.0, 1e-6, 0.3]])
    for q in [*random_positions(rng, 300), *near_singular]:
        tool_jacobian(q, *chain.arguments(), jacobian, rotation, translation)
        yield jacobian.copy()
    for exponent in range(0, 9):
        left, _ = np.linalg.qr(rng.normal(size=(6, 6)))
        right, _ = np.linalg.qr(rng.normal(size=(7, 6)))
        yield (left * np.logspace(0, -exponent, 6)) @ right.T


def test_the_jacobi_svd_equals_numpy_and_reconstructs_the_matrix():
    u, s, vt = np.empty((6, 6)), np.empty(6), np.empty((6, 7))
    for matrix in svd_cases():
        jacobi_svd(matrix, u, s, vt)
        expected = np.linalg.svd(matrix, compute_uv=False)
        np.testing.assert_allclose(s, expected, rtol=0, atol=1e-12 * expected[0])
        assert np.all(np.diff(s) <= 0.0)
        np.testing.assert_allclose((u * s) @ vt, matrix, rtol=0, atol=1e-13 * expected[0])
        np.testing.assert_allclose(u.T @ u, np.eye(6), rtol=0, atol=1e-13)
        np.testing.assert_allclose(vt @ vt.T, np.eye(6), rtol=0, atol=1e-12)


#: (twist as fractions of the axis speeds, hold instead, control periods of 10 ms)
twists = st.lists(st.tuples(st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=6, max_size=6),
                            st.booleans(), st.integers(1, 60)), min_size=1, max_size=6)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(start=st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7), sequence=twists)
def test_kernel_steps_follow_the_python_steps(start, sequence):
    lower, upper = ARM.lower_position_limit, ARM.upper_position_limit
    initial = tuple(lower + (upper - lower) * np.array(start))
    fast, reference = (PandaSimulator(ARM, PandaParameters(mode='cartesian', initial_positions=initial))
                       for _ in range(2))
    for fractions, hold, periods in sequence:
        for sim in (fast, reference):
            if hold:
                sim.hold()
            else:
                command = AxisCommand.empty(6)
                command.velocity[:] = np.array(fractions) * sim.max_speed
                sim.command(command)
        for _ in range(periods):
            fast.advance(0.01)
            reference_advance(reference, 0.01)
            assert_same(fast, reference)


def test_a_twist_into_the_joint_limits_and_back_steps_as_the_python_form():
    """Driven into a limit (the braking bounds and the margin stop decide), then reversed (a blend)."""
    fast, reference = (PandaSimulator(ARM, PandaParameters(mode='cartesian')) for _ in range(2))
    blends, scaled = 0, 0
    for twist in ([1.0, 0.0, 0.0, 0.0, 0.0, 0.0], [-1.0, 0.0, 0.5, 0.0, 0.0, 1.0],
                  [0.0, 0.0, -1.0, 0.0, 1.0, 0.0]):
        for sim in (fast, reference):
            command = AxisCommand.empty(6)
            command.velocity[:] = np.array(twist) * sim.max_speed
            sim.command(command)
        for _ in range(300):
            fast.advance(0.01)
            reference_advance(reference, 0.01)
            assert_same(fast, reference)
            blends += fast.blending
            scaled += 0.0 < fast.twist_scale < 1.0
    assert blends > 0 and scaled > 0  # both paths and the bounds were exercised


def test_five_seconds_of_a_session_like_twist_follow_the_python_steps():
    """The bench's case: the tool's x and z driven by two smooth command signals (as dof1 and
    dof2 of the ViPro session) at a 100 Hz control rate, 5 s, from the ready pose."""
    fast, reference = (PandaSimulator(ARM, PandaParameters(mode='cartesian')) for _ in range(2))
    worst = 0.0
    for period in range(500):
        t = period * 0.01
        for sim in (fast, reference):
            command = AxisCommand.empty(6)
            command.velocity[:] = np.array([np.sin(1.3 * t), 0.0, np.sin(0.7 * t + 1.0), 0.0, 0.0, 0.0]) \
                * sim.max_speed
            sim.command(command)
        fast.advance(0.01)
        reference_advance(reference, 0.01)
        assert_same(fast, reference)
        worst = max(worst, float(np.abs(fast.q - reference.q).max()))
    assert np.abs(fast.q - np.array(fast.parameters.initial_positions)).max() > 0.05  # it moved


def test_the_direction_towards_the_singularity_does_not_depend_on_the_svd_signs():
    """Near singular poses (c > c_slow) and twists along +-u_min: the kernel's slow-down equals
    the reference's with numpy's signs and with the pair (u_min, v_min) flipped."""
    rng = np.random.default_rng(3)
    decided = {True: 0, False: 0}
    for q in random_positions(rng, 400):
        q[3], q[5] = -0.0698 - rng.uniform(0.0, 0.3), rng.uniform(-0.0175, 0.3)  # elbow, wrist near straight
        parameters = PandaParameters(mode='cartesian', initial_positions=tuple(q))
        fast, reference, flipped = (PandaSimulator(ARM, parameters) for _ in range(3))
        u, s, _ = np.linalg.svd(pin.computeFrameJacobian(ARM.model, fast.data, fast.q, fast.tool_frame,
                                                         pin.LOCAL_WORLD_ALIGNED))
        if s[0] / s[-1] <= fast.parameters.dls.slow_condition:
            continue
        twist = u[:, -1] * rng.choice([-1.0, 1.0]) * 0.05
        for sim in (fast, reference, flipped):
            sim._twist = twist.copy()
        w = fast._cartesian_velocity()
        np.testing.assert_allclose(w, cartesian_velocity(reference), rtol=0, atol=1e-9)
        np.testing.assert_allclose(w, cartesian_velocity(flipped, flip=-1.0), rtol=0, atol=1e-9)
        assert fast.speed_scale == pytest.approx(reference.speed_scale, abs=1e-9)
        assert flipped.speed_scale == reference.speed_scale
        decided[fast.speed_scale < 1.0] += 1
    assert decided[True] > 10 and decided[False] > 10  # towards and away both met


def test_a_repeated_command_keeps_its_twist_and_a_hold_drops_it():
    """``command`` takes a command with the values of the previous one without recomputing the
    twist: the same twist as computing it; after a hold (twist zeroed) the same values are
    taken again; values changed in place are a new command."""
    sim = PandaSimulator(ARM, PandaParameters(mode='cartesian'))
    command = AxisCommand.empty(6)
    command.velocity[:3] = [0.05, 0.0, -0.02]
    command.position[3] = 0.1  # a position-mode axis: mapped to a velocity already
    expected = np.array([0.05, 0.0, -0.02, 0.1, 0.0, 0.0])
    sim.command(command)
    np.testing.assert_array_equal(sim._twist, expected)
    sim.command(command)
    np.testing.assert_array_equal(sim._twist, expected)
    sim.hold()
    assert not sim._twist.any() and sim.stopping
    sim.command(command)
    np.testing.assert_array_equal(sim._twist, expected)
    assert not sim.stopping
    command.velocity[1] = 0.03
    sim.command(command)
    np.testing.assert_array_equal(sim._twist, [0.05, 0.03, -0.02, 0.1, 0.0, 0.0])
