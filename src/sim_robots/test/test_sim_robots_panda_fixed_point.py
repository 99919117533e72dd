"""``PandaSimulator.advance`` skips the rest of a control period once a stop or Cartesian step
leaves q and dq unchanged (a fixed point): against running every internal step (the loop as it
stood before, written out here), bit-for-bit equal positions, velocities and the values a step
leaves (condition, speed and twist scales, blending) over random command, twist and hold
sequences, stops at rest and twists into a halt included."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim_robots.core.command_map import AxisCommand
from sim_robots.core.panda import PandaParameters, PandaSimulator
from srl_common.robot_models import panda_arm_model

ARM = panda_arm_model()


def every_step(sim: PandaSimulator, seconds: float) -> int:
    """The reference: ``advance`` before the skip (every step of a stop or the Cartesian mode)."""
    steps = round(seconds / sim.dt)
    if not sim.stopping and sim.parameters.mode != 'cartesian':
        sim._joint_steps(steps)
        return steps
    for _ in range(steps):
        sim.step()
    return steps


def state(sim: PandaSimulator) -> tuple:
    return (sim.q.tobytes(), sim.dq.tobytes(), sim.condition, sim.speed_scale, sim.twist_scale,
            sim.blending, sim.stopping)


#: (kind, values, periods): 'command' (axis velocities), 'hold', or 'zero' (a zero command).
actions = st.lists(st.tuples(st.sampled_from(['command', 'hold', 'zero']),
                             st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=6, max_size=6),
                             st.integers(1, 40)), min_size=1, max_size=6)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mode=st.sampled_from(['cartesian', 'joint_velocity', 'planar']),
       start=st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7), sequence=actions)
def test_skipping_a_fixed_point_gives_the_bits_of_every_step(mode, start, sequence):
    lower, upper = ARM.lower_position_limit, ARM.upper_position_limit
    initial = tuple(lower + (upper - lower) * np.array(start))
    fast, reference = (PandaSimulator(ARM, PandaParameters(mode=mode, initial_positions=initial))
                       for _ in range(2))
    for kind, values, periods in sequence:
        for sim in (fast, reference):
            if kind == 'hold':
                sim.hold()
                continue
            command = AxisCommand.empty(len(sim.axis_names))
            if kind == 'command':
                command.velocity[:] = np.array(values[:len(sim.axis_names)]) * sim.max_speed
            else:
                command.velocity[:] = 0.0
            sim.command(command)
        for _ in range(periods):  # control periods of 10 ms
            assert fast.advance(0.01) == every_step(reference, 0.01)
            assert state(fast) == state(reference)


def test_a_finished_stop_runs_one_step_per_period():
    sim = PandaSimulator(ARM, PandaParameters(mode='cartesian'))
    command = AxisCommand.empty(6)
    command.velocity[:] = [0.05, 0.0, 0.0, 0.0, 0.0, 0.0]
    sim.command(command)
    sim.advance(0.2)
    sim.hold()
    sim.advance(0.5)  # stopped: t_stop <= 0.29 s
    assert not sim.dq.any()
    steps = []
    original = sim.step

    def counted() -> None:
        steps.append(1)
        original()

    sim.step = counted
    assert sim.advance(0.01) == 10
    assert len(steps) <= 1  # at most the one step that finds the fixed point (none from dq = +0.0)
    assert sim.advance(0.01) == 10
    assert len(steps) <= 1
