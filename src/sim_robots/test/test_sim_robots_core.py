"""Cores of the extra finger, the planar XRA, the command map and the safety layer."""

import numpy as np
import pytest

from sim_robots.core.command_map import AxisBinding, AxisCommand, CommandMap, bindings_from_parameters
from sim_robots.core.contacts import KIND_BREAK, KIND_MAKE, ContactTracker, SphereTarget
from sim_robots.core.extra_finger import ExtraFinger, FingerParameters
from sim_robots.core.planar_xra import PlanarXra
from sim_robots.core.safety import SafetyLayer, SafetyState, clamp, rate_limit
from srl_common.conversions import MODE_POSITION, MODE_VELOCITY

DT = 0.01


def run(robot, command, seconds, dt=DT):
    for _ in range(round(seconds / dt)):
        robot.command(command, dt)
        robot.step(dt)


def position_command(values):
    return AxisCommand(np.array(values, dtype=float), np.full(len(values), np.nan))


def velocity_command(values):
    return AxisCommand(np.full(len(values), np.nan), np.array(values, dtype=float))


# ---------------------------------------------------------------------------- command map
def test_command_map_maps_both_modes_with_scale_and_sign():
    mapping = CommandMap([AxisBinding('closure'), AxisBinding('velocity', 0.5, -1.0)],
                         lower=np.array([0.0, -1.0]), upper=np.array([1.0, 1.0]),
                         max_speed=np.array([2.0, 0.4]))
    out = mapping.map(['velocity', 'closure'], np.array([MODE_VELOCITY, MODE_POSITION]),
                      np.array([1.0, 0.25]))
    assert out.position[0] == pytest.approx(0.25) and np.isnan(out.velocity[0])
    assert out.velocity[1] == pytest.approx(-0.5 * 0.4) and np.isnan(out.position[1])
    # Position mode on the second axis: mirrored and halved about the centre.
    out = mapping.map(['velocity'], np.array([MODE_POSITION]), np.array([1.0]))
    assert out.position[1] == pytest.approx(-1.0 + 2.0 * (0.5 - 0.5 * 0.5))
    assert not out.commanded()[0]


def test_command_map_cache_of_dof_name_lists_is_bounded():
    mapping = CommandMap([AxisBinding('closure')], lower=np.array([0.0]), upper=np.array([1.0]),
                         max_speed=np.array([1.0]))
    for k in range(2000):  # a source sending ever new DoF name lists (1500 grew extra_finger by 208 MB)
        out = mapping.map([f'dof_{k}', 'closure'], np.array([MODE_VELOCITY, MODE_POSITION]),
                          np.array([0.0, 0.75]))
        assert out.position[0] == pytest.approx(0.75)
    assert len(mapping._cache) <= 64


def test_bindings_from_parameters_refuses_mismatched_lists():
    with pytest.raises(ValueError, match='one entry per axis'):
        bindings_from_parameters(['a'], [1.0, 1.0], [1.0], axes=1)
    with pytest.raises(ValueError, match='must be \\+1 or -1'):
        bindings_from_parameters(['a'], [1.0], [0.5], axes=1)


# ---------------------------------------------------------------------------- safety
def test_watchdog_holds_after_timeout_on_the_given_clock():
    safety = SafetyLayer(0.2)
    assert safety.state(0.0) is SafetyState.NO_COMMAND
    safety.command_received(10.0, True)
    assert safety.may_act(10.2)
    assert safety.state(10.21) is SafetyState.WATCHDOG
    safety.command_received(10.3, False)
    assert safety.state(10.3) is SafetyState.INVALID


def test_estop_holds_until_a_fresh_command_after_release():
    safety = SafetyLayer(0.2)
    safety.command_received(1.0, True)
    safety.estop(1.05, True)
    assert safety.state(1.06) is SafetyState.ESTOP
    safety.command_received(1.07, True)
    assert not safety.may_act(1.08)
    safety.estop(1.1, False)
    assert safety.state(1.11) is SafetyState.ESTOP_RELEASED
    safety.command_received(1.12, True)
    assert safety.may_act(1.12)


def test_clamp_and_rate_limit():
    assert np.array_equal(clamp(np.array([-2.0, np.nan, 3.0]), -1.0, 1.0)[[0, 2]], [-1.0, 1.0])
    assert np.isnan(clamp(np.array([np.nan]), 0.0, 1.0)[0])
    out = rate_limit(np.zeros(2), np.array([1.0, -1.0]), np.array([10.0, 50.0]), 0.01)
    assert np.allclose(out, [0.1, -0.5])


# ---------------------------------------------------------------------------- finger
def test_finger_first_order_response_and_speed_limit():
    params = FingerParameters(max_speed=2.0, time_constant=0.05)
    finger = ExtraFinger(params)
    finger.command(position_command([1.0]), DT)
    finger.step(DT)
    # Far from the target the speed limit binds: 2.0 closure/s for 10 ms.
    assert finger.closure == pytest.approx(0.02)
    run(finger, position_command([1.0]), 1.0)
    assert finger.closure == pytest.approx(1.0, abs=1e-5)
    # Small steps follow the first-order lag: 1 - exp(-dt / tau) of the error per step.
    finger = ExtraFinger(params, closure=0.5)
    finger.command(position_command([0.51]), DT)
    finger.step(DT)
    assert finger.closure == pytest.approx(0.5 + 0.01 * (1 - np.exp(-DT / 0.05)))


def test_finger_stays_within_limits_under_velocity_commands():
    finger = ExtraFinger()
    run(finger, velocity_command([-2.0]), 0.5)
    assert finger.closure == 0.0
    run(finger, velocity_command([2.0]), 2.0)
    assert finger.closure == pytest.approx(1.0)
    assert abs(finger.velocity) <= 2.0 + 1e-9


def test_finger_grasps_an_object_and_stops_at_it():
    finger = ExtraFinger(FingerParameters(object_width=0.04, max_aperture=0.10))
    assert finger.contact_closure == pytest.approx(0.6)
    run(finger, position_command([0.5]), 1.0)
    assert not finger.grasping
    run(finger, position_command([1.0]), 1.0)
    assert finger.closure == pytest.approx(0.6) and finger.grasping
    assert finger.grip_force == pytest.approx(20.0 * 0.4)
    run(finger, position_command([0.0]), 1.0)
    assert not finger.grasping and finger.closure == pytest.approx(0.0, abs=1e-5)


def test_finger_refuses_an_object_wider_than_its_aperture():
    with pytest.raises(ValueError, match='object_width'):
        FingerParameters(object_width=0.2, max_aperture=0.1)


# ---------------------------------------------------------------------------- XRA
def test_xra_workspace_limits():
    xra = PlanarXra()
    run(xra, position_command([1.0 * np.pi, 1.0]), 10.0)
    assert xra.position[0] == pytest.approx(np.deg2rad(18.0))
    assert xra.position[1] == pytest.approx(0.40)
    run(xra, velocity_command([-1.0, -0.085]), 10.0)
    assert xra.position[0] == pytest.approx(-np.deg2rad(18.0))
    assert xra.position[1] == pytest.approx(0.0)


def test_xra_extension_speed_is_8_5_cm_per_s():
    xra = PlanarXra()
    run(xra, position_command([0.0, 0.40]), 2.0)
    assert xra.position[1] == pytest.approx(0.17, abs=1e-9)
    assert xra.velocity[1] == pytest.approx(0.085)


def test_xra_settles_on_its_0_4_cm_grid():
    xra = PlanarXra()
    run(xra, position_command([0.0, 0.1013]), 3.0)
    assert xra.position[1] == pytest.approx(0.100)
    assert xra.position[1] / 0.004 == pytest.approx(round(xra.position[1] / 0.004))


def test_xra_end_effector_in_chest_frame_and_contacts():
    xra = PlanarXra()
    position, heading = xra.end_effector()
    assert np.allclose(position, [0.15, 0.0, 0.0]) and heading == 0.0
    target = SphereTarget('t1', (0.35, 0.0, 0.0), 0.05)
    tracker = ContactTracker()
    events = []
    for _ in range(400):
        xra.command(velocity_command([0.0, 0.085]), DT)
        xra.step(DT)
        events += tracker.update(xra.end_effector()[0], [target])
    assert events == [(KIND_MAKE, 't1'), (KIND_BREAK, 't1')]


def test_xra_aims_at_a_target():
    xra = PlanarXra()
    xra.aim_at(np.array([0.10 + 1.0, np.tan(np.deg2rad(10.0)), 0.0]))
    run(xra, AxisCommand.empty(2), 2.0)
    assert xra.position[0] == pytest.approx(np.deg2rad(10.0))


def test_cores_do_not_import_rclpy():
    import subprocess
    import sys

    code = ('import sys, sim_robots.core.panda, sim_robots.core.mux, sim_robots.core.extra_finger, '
            'sim_robots.core.planar_xra, sim_robots.command_checks, sim_robots.core.runners, '
            'sim_robots.core.descriptions, sim_robots.core.scene, srl_common.markers, '
            'srl_common.gaze_breath_markers; '
            "sys.exit(1 if 'rclpy' in sys.modules else 0)")
    assert subprocess.run([sys.executable, '-c', code], timeout=300).returncode == 0
