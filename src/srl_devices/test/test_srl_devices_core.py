"""The device models (the firmware rules of PROTOCOL.md) and the serial link without ROS."""

import math

import pytest
from srl_devices.device_models import TACTOR_RANGE, FingerModel, HapticModel, ViproModel, XraModel
from srl_devices.messages import (
    FLAG_HOLD,
    STATUS_HOLDING,
    STATUS_WATCHDOG,
    FingerCommand,
    HapticCommand,
    Pulse,
    ViproCommand,
    XraCommand,
)
from srl_devices.serial_link import LinkSettings, LinkState, SerialLink


def test_finger_follows_its_target_and_its_watchdog_holds():
    finger = FingerModel(command_timeout=0.25)
    state = finger.command(FingerCommand(0, 1.0), 0.0)
    assert state.status == 0
    for k in range(1, 11):
        state = finger.command(FingerCommand(0, 1.0), 0.02 * k)
    # First-order response saturated at 2 /s: 0.2 s can close at most 0.4.
    assert 0.3 < state.closure <= 0.4 + 1e-9
    finger.advance_to(0.2 + 0.3)  # no command for 0.3 s > 0.25 s
    held = finger.closure
    assert finger.target == held
    assert finger.state(0.5).status == STATUS_HOLDING | STATUS_WATCHDOG
    finger.advance_to(0.6)
    assert finger.closure == held


def test_hold_flag_keeps_position_and_switches_boards_off():
    xra = XraModel()
    xra.command(XraCommand(0, 1.0, 0.5), 0.0)
    assert xra.rotation_target == pytest.approx(math.radians(18))  # clipped to the 36 deg range
    assert xra.extension_target == pytest.approx(0.40)
    xra.command(XraCommand(0, 1.0, 0.5), 0.1)
    state = xra.command(XraCommand(FLAG_HOLD, 0.0, 0.0), 0.2)
    assert state.status & STATUS_HOLDING and xra.rotation_target == xra.rotation > 0
    vipro = ViproModel()
    vipro.command(ViproCommand(0, 1000, (100, 200)), 0.0)
    assert vipro.duty_cycles == (100, 200)
    assert vipro.command(ViproCommand(FLAG_HOLD, 1000, (100, 200)), 0.1).duty_cycles == (0, 0)


def test_haptic_pulse_runs_after_its_delay_for_its_duration():
    display = HapticModel()
    display.command(HapticCommand(0, 1.0, 0, 0, (Pulse(1, 255, 100, 250),)), 0.0)
    assert display.state(0.05).motors_running == 0
    assert display.state(0.2).motors_running == 0b10
    display.command(HapticCommand(0, 1.0, 0, 0, ()), 0.4)
    assert display.state(0.4).motors_running == 0
    assert display.angle <= TACTOR_RANGE[1]


def test_missing_port_is_counted_and_retried_each_reconnect_period(tmp_path):
    link = SerialLink(LinkSettings(str(tmp_path / 'absent'), reconnect_period=0.1))
    assert link.poll(0.0) == [] and link.state is LinkState.CLOSED
    link.poll(0.05)
    assert link.errors == {'open_failed': 1}
    link.poll(0.11)
    assert link.errors == {'open_failed': 2}
    assert 'absent' in link.last_error
    assert not link.send(FingerCommand(0, 0.5), 0.2)
