"""The Panda's Cartesian step on floats (``PandaSimulator._cartesian_step`` and
``_cartesian_integration``) against the array form it replaces (written out here, as it stood
before): equal positions, velocities, twist scale and blending flag over random twist
sequences, direction changes (blends), joint limits and stops included. Equal by value: the
operations per joint are the array form's, so the bits agree, except that a zero may differ in
sign (numpy's and Python's min/max pick different ones of +0.0 and -0.0; -0.0 == 0.0, and a
signed zero times dt adds nothing to q)."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim_robots.core.command_map import AxisCommand
from sim_robots.core.panda import PandaParameters, PandaSimulator
from sim_robots.core.safety import rate_limit_whole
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


def array_cartesian_step(sim):
    """The reference: ``_cartesian_step`` in arrays, then ``step``'s safety net and integration."""
    max_accel = np.asarray(sim.parameters.max_acceleration)
    accel = max_accel * sim.dt
    w = sim._cartesian_velocity()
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


def assert_same(fast, reference):
    assert np.array_equal(fast.q, reference.q) and np.array_equal(fast.dq, reference.dq)
    assert (fast.condition, fast.speed_scale, fast.twist_scale, fast.blending) == (
        reference.condition, reference.speed_scale, reference.twist_scale, reference.blending)


#: (twist as fractions of the axis speeds, hold instead, control periods of 10 ms)
twists = st.lists(st.tuples(st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=6, max_size=6),
                            st.booleans(), st.integers(1, 60)), min_size=1, max_size=6)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(start=st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7), sequence=twists)
def test_float_cartesian_steps_equal_the_array_steps(start, sequence):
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


def test_a_twist_into_the_joint_limits_and_back_steps_as_the_array_form():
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
