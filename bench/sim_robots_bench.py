"""Simulated robots: Panda step cost (FK + RNEA + integration) and faster-than-real-time factors.

Targets: a Panda internal step under 100 us, so that 1 kHz uses under 10 % of a core. The
real-time factor is simulated seconds per wall-clock second when a core is stepped offline at
the node's rates (finger and XRA at 100 Hz; Panda at 1 kHz internal, in each mode).
"""

from __future__ import annotations

import time

import numpy as np
from stats import summary, time_calls

from sim_robots.core.command_map import AxisCommand
from sim_robots.core.extra_finger import ExtraFinger
from sim_robots.core.panda import PandaParameters, PandaSimulator
from sim_robots.core.planar_xra import PlanarXra
from srl_common.robot_models import panda_arm_model

PANDA_STEP_TARGET_S = 100e-6


def real_time_factor(step, dt: float, simulated: float) -> float:
    steps = int(simulated / dt)
    start = time.perf_counter()
    for _ in range(steps):
        step()
    return simulated / (time.perf_counter() - start)


def panda(arm, mode: str, velocities: np.ndarray) -> PandaSimulator:
    sim = PandaSimulator(arm, PandaParameters(mode=mode))
    command = AxisCommand.empty(len(sim.axis_names))
    command.velocity[:] = velocities[:len(sim.axis_names)]
    sim.command(command)
    return sim


def main() -> None:
    arm = panda_arm_model()
    small = np.array([0.02, 0.01, -0.01, 0.0, 0.0, 0.0])
    for mode in ('joint_velocity', 'planar', 'cartesian'):
        sim = panda(arm, mode, small)
        print(summary(f'panda step ({mode}: FK + RNEA + integration)', time_calls(sim.step, 3000),
                      PANDA_STEP_TARGET_S))
    # What any Cartesian step pays before its limits: the Jacobian, its SVD and the DLS solve,
    # once per internal step (1 kHz), here one kernel call from Python each (call overhead
    # included); the steps of a control period run in one call (``advance``, below).
    sim = panda(arm, 'cartesian', small)
    floor = time_calls(sim._cartesian_velocity, 3000)
    print(summary('panda Cartesian floor (Jacobian + SVD + DLS)', floor, PANDA_STEP_TARGET_S))
    print(f'{"panda Cartesian real-time factor at that floor":<48} {sim.dt / np.median(floor):8.1f} x')
    sim = panda(arm, 'cartesian', small)
    periods = time_calls(lambda: sim.advance(0.01), 300)  # 10 internal steps per call, as the node
    print(summary('panda Cartesian control period (10 steps)', periods, 10 * PANDA_STEP_TARGET_S))
    print(f'{"panda real-time factor (cartesian, 10 ms calls)":<48} {0.01 / np.median(periods):8.1f} x')
    # A controlled stop (hold): the stop is held at speed by re-commanding between calls.
    sim = panda(arm, 'cartesian', small * 5)
    sim.advance(0.2)
    moving = sim.dq.copy()

    def stopping_step() -> None:
        sim.dq[:] = moving
        sim.hold()
        sim.step()

    print(summary('panda step (controlled stop)', time_calls(stopping_step, 3000), PANDA_STEP_TARGET_S))
    for mode in ('joint_velocity', 'planar', 'cartesian'):
        sim = panda(arm, mode, small)
        print(f'{"panda real-time factor (" + mode + ", 1 kHz)":<48} '
              f'{real_time_factor(sim.step, sim.dt, 1.0):8.1f} x')

    finger = ExtraFinger()
    closing = AxisCommand(np.array([1.0]), np.array([np.nan]))

    def finger_step() -> None:
        finger.command(closing, 0.01)
        finger.step(0.01)

    factor = real_time_factor(finger_step, 0.01, 20.0)
    print(f'{"extra_finger real-time factor (100 Hz)":<48} {factor:8.1f} x')
    xra = PlanarXra()
    extending = AxisCommand(np.array([0.1, np.nan]), np.array([np.nan, 0.085]))

    def xra_step() -> None:
        xra.command(extending, 0.01)
        xra.step(0.01)

    factor = real_time_factor(xra_step, 0.01, 20.0)
    print(f'{"planar_xra real-time factor (100 Hz)":<48} {factor:8.1f} x')


if __name__ == '__main__':
    main()
