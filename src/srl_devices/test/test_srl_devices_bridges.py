"""Each bridge against its emulator on a pty pair: commands reach the device, state comes
back, unplug/replug recovers (holding until a fresh command), a dead device is reported."""

import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from srl_devices.feedback_bridges import HapticDisplayBridge, ViproBridge
from srl_devices.messages import FLAG_HOLD
from srl_devices.robot_bridges import ExtraFingerBridge, PlanarXraBridge
from std_msgs.msg import Bool

from srl_common import qos
from srl_common.conversions import MODE_POSITION, MODE_VELOCITY, fill_command, set_stamp
from srl_common.diagnostics import ERROR, OK
from srl_interfaces.msg import HapticDisplayCommand, SrlCommand, VibrationEvent, VibrotactileCommand

# A device is dead after 2 s without a state frame and an input stale after 20 s: long beside
# the scheduling of a loaded machine (the emulator is a thread of this process), so a test sees
# a dead device or a watchdog hold only where it makes one; the vipro test sets its own timeout.
LINK = {'device_timeout': 2.0, 'reconnect_period': 0.05, 'input_timeout': 20.0}


def command(graph, names, modes, values, valid=True):
    msg = fill_command(SrlCommand(), source='ikns', dof_names=names, dof_modes=modes, values=values,
                       valid=valid)
    set_stamp(msg.header.stamp, graph.probe.get_clock().now().nanoseconds)
    return msg


def level(node):
    return node.diagnostics.status().level[0]


def start_bridge(graph, emulated, kind, factory, state_topic, state_type, input_type, input_topic, **params):
    """Emulator + bridge; returns once the bridge publishes states and hears ``input_topic``."""
    device = emulated(kind)
    bridge = graph.add(factory, port=str(device.link), **{**LINK, **params})
    states = []
    graph.probe.create_subscription(state_type, state_topic, states.append, qos.SENSOR_SUBSCRIPTION
                                    if state_type is JointState else qos.COMMAND)
    pub = graph.probe.create_publisher(input_type, input_topic, qos.COMMAND)
    assert graph.spin_until(lambda: states and pub.get_subscription_count() > 0)
    return device, bridge, states, pub


def start_finger(graph, emulated, **params):
    return start_bridge(graph, emulated, 'extra_finger', ExtraFingerBridge,
                        '/extra_finger_bridge/joint_states', JointState, SrlCommand, 'srl/command', **params)


def test_finger_command_reaches_the_device_and_state_comes_back(graph, emulated):
    device, bridge, states, pub = start_finger(graph, emulated)
    assert device.model.commands[0].flags & FLAG_HOLD  # nothing commanded yet: hold
    pub.publish(command(graph, ['closure'], [MODE_POSITION], [0.8]))
    assert graph.spin_until(lambda: device.model.target == pytest.approx(0.8, abs=1e-6))
    # The simulator's joint: flexion q = closure * pi/2 (rad).
    assert graph.spin_until(lambda: states[-1].position[0] > 0.5 * math.pi / 2)
    assert list(states[-1].name) == ['extra_finger_flexion']
    assert level(bridge) == OK
    assert bridge.link.decoder.counters.crc_errors == 0


def test_finger_holds_on_invalid_command_and_estop(graph, emulated):
    device, _, _, pub = start_finger(graph, emulated)
    pub.publish(command(graph, ['closure'], [MODE_POSITION], [1.0]))
    assert graph.spin_until(lambda: device.model.target == 1.0)
    estop = graph.probe.create_publisher(Bool, 'srl/estop', qos.ESTOP)
    estop.publish(Bool(data=True))
    assert graph.spin_until(lambda: device.model.holding and device.model.target < 1.0)
    estop.publish(Bool(data=False))
    pub.publish(command(graph, ['closure'], [MODE_POSITION], [0.2]))
    assert graph.spin_until(lambda: device.model.target == pytest.approx(0.2, abs=1e-6))
    pub.publish(command(graph, ['closure'], [MODE_POSITION], [0.9], valid=False))
    assert graph.spin_until(lambda: device.model.holding)
    assert device.model.target != pytest.approx(0.9)


def test_finger_unplug_is_reported_and_replug_recovers_holding_until_fresh_command(graph, emulated):
    device, bridge, states, pub = start_finger(graph, emulated)
    pub.publish(command(graph, ['closure'], [MODE_POSITION], [0.6]))
    assert graph.spin_until(lambda: device.model.target == pytest.approx(0.6, abs=1e-6))
    device.unplug()
    assert graph.spin_until(lambda: level(bridge) == ERROR and bridge.device_dead)
    assert 'not answering' in bridge.diagnostics.status().message
    before = len(device.model.commands)
    device.replug()
    count = len(states)
    assert graph.spin_until(lambda: len(states) > count + 2 and level(bridge) == OK)
    # The command from before the unplug is not fresh: the device is told to hold.
    assert all(c.flags & FLAG_HOLD for c in device.model.commands[before:])
    pub.publish(command(graph, ['closure'], [MODE_POSITION], [0.3]))
    assert graph.spin_until(lambda: device.model.target == pytest.approx(0.3, abs=1e-6)
                            and not device.model.holding)
    assert bridge.link.connections == 2


def test_silent_device_is_dead_and_recovers_when_it_answers(graph, emulated):
    device, bridge, _, _ = start_finger(graph, emulated)
    device.responsive = False
    assert graph.spin_until(lambda: level(bridge) == ERROR)
    device.responsive = True
    assert graph.spin_until(lambda: level(bridge) == OK)


def test_corrupted_state_frames_are_counted_and_dropped(graph, emulated):
    device, bridge, _, _ = start_finger(graph, emulated)
    frame = bytearray(device.model.state(0.0).frame())
    frame[5] ^= 0xFF
    device.inject(b'\x00garbage' + bytes(frame))
    assert graph.spin_until(lambda: bridge.link.decoder.counters.crc_errors >= 1)
    assert bridge.link.decoder.counters.garbage_bytes >= 8
    assert level(bridge) == OK


def test_xra_rotation_position_and_extension_velocity(graph, emulated):
    device, bridge, states, pub = start_bridge(graph, emulated, 'planar_xra', PlanarXraBridge,
                                               '/planar_xra_bridge/joint_states', JointState, SrlCommand,
                                               'srl/command')
    pub.publish(command(graph, ['rotation', 'extension'], [MODE_POSITION, MODE_VELOCITY], [1.0, 1.0]))
    assert graph.spin_until(lambda: device.model.rotation_target == pytest.approx(math.radians(18), abs=1e-6)
                            and device.model.extension_target > 0.005)
    assert graph.spin_until(lambda: states[-1].position[0] > 0.05 and states[-1].position[1] > 0.0)
    assert list(states[-1].name) == ['xra_rotation', 'xra_extension']
    pub.publish(command(graph, ['extension'], [MODE_POSITION], [0.5]))
    assert graph.spin_until(lambda: device.model.extension_target == pytest.approx(0.2, abs=1e-6))
    device.unplug()
    assert graph.spin_until(lambda: level(bridge) == ERROR)
    device.replug()
    assert graph.spin_until(lambda: level(bridge) == OK)


def test_vipro_duty_cycles_reach_the_board_and_watchdog_switches_off(graph, emulated):
    device, bridge, applied, pub = start_bridge(
        graph, emulated, 'vipro', ViproBridge, '/vipro_bridge/applied', VibrotactileCommand,
        VibrotactileCommand, 'feedback/vibrotactile', input_timeout=0.3)
    msg = VibrotactileCommand(motor_ids=['1A', '2B'], duty_cycles=[0.5, 0.25], pwm_period=1e-3,
                              supply_voltage=3.6)
    pub.publish(msg)

    def sent():
        # Read from every frame the board took: the 0.3 s watchdog may already have switched it off.
        return [c for c in device.model.commands if not c.flags & FLAG_HOLD
                and tuple(c.duty_cycles[:4]) == (32768, 0, 0, 16384)]

    assert graph.spin_until(sent)
    assert sent()[0].pwm_period_us == 1000

    def reported():
        return [a for a in applied if a.duty_cycles and a.duty_cycles[0] == pytest.approx(0.5, abs=1e-4)]

    assert graph.spin_until(reported)
    assert list(reported()[0].motor_ids)[:4] == ['1A', '1B', '2A', '2B']
    # No fresh command: the bridge sends hold and the board switches its motors off.
    assert graph.spin_until(lambda: device.model.holding and not any(device.model.duty_cycles))
    pub.publish(VibrotactileCommand(motor_ids=['9A'], duty_cycles=[0.5], pwm_period=1e-3))
    assert graph.spin_until(lambda: 'unknown_motor' in bridge.diagnostics.tracker.problems)


def test_haptic_display_angle_and_pulses(graph, emulated):
    device, bridge, states, pub = start_bridge(graph, emulated, 'haptic_display', HapticDisplayBridge,
                                               '/haptic_display_bridge/joint_states', JointState,
                                               HapticDisplayCommand, 'feedback/haptic_display')
    event = VibrationEvent(motor=VibrationEvent.MOTOR_RIGHT, intensity=1.0, duration=0.25)
    event.start = graph.probe.get_clock().now().to_msg()
    pub.publish(HapticDisplayCommand(tactor_angle=math.radians(45), left_intensity=0.0, right_intensity=0.0,
                                     events=[event]))
    assert graph.spin_until(lambda: any(c.pulses for c in device.model.commands))
    pulse = next(c for c in device.model.commands if c.pulses).pulses[0]
    assert (pulse.motor, pulse.intensity, pulse.duration_ms) == (1, 255, 250)
    assert graph.spin_until(lambda: states[-1].position[0] == pytest.approx(math.radians(45), abs=1e-5))
    assert sum(len(c.pulses) for c in device.model.commands) == 1  # each pulse is sent once
    assert level(bridge) == OK


def test_dead_device_is_an_error_on_the_diagnostics_topic(graph, emulated):
    device, _, _, _ = start_finger(graph, emulated)
    statuses = []
    graph.probe.create_subscription(DiagnosticArray, '/diagnostics', lambda m: statuses.extend(m.status),
                                    qos.DIAGNOSTICS)
    device.unplug()
    assert graph.spin_until(lambda: any(s.name == '/extra_finger_bridge' and s.level[0] == ERROR
                                        for s in statuses), timeout=20.0)
    error = next(s for s in statuses if s.level[0] == ERROR)
    assert error.hardware_id == str(device.link)
    assert {v.key: v.value for v in error.values}['link_state'] == 'closed'


def test_deactivate_tells_the_device_to_hold(graph, emulated):
    device, bridge, _, pub = start_finger(graph, emulated)
    pub.publish(command(graph, ['closure'], [MODE_POSITION], [0.7]))
    assert graph.spin_until(lambda: not device.model.holding)
    bridge.trigger_deactivate()
    assert graph.spin_until(lambda: device.model.holding)
    count = len(device.model.commands)
    pub.publish(command(graph, ['closure'], [MODE_POSITION], [0.1]))
    graph.spin_for(0.1)
    assert len(device.model.commands) == count  # inactive: no more frames, not even for new commands
    bridge.trigger_activate()
    pub.publish(command(graph, ['closure'], [MODE_POSITION], [0.1]))
    assert graph.spin_until(lambda: device.model.target == pytest.approx(0.1, abs=1e-6))


def test_devices_mirror_a_simulators_joint_states(graph, emulated):
    finger, _, _, finger_target = start_bridge(
        graph, emulated, 'extra_finger', ExtraFingerBridge, '/extra_finger_bridge/joint_states', JointState,
        JointState, 'joint_target', input='joint_target')
    # The simulator's flexion 0.4 * pi/2 rad is closure 0.4.
    finger_target.publish(JointState(name=['other', 'extra_finger_flexion'],
                                     position=[9.0, 0.4 * math.pi / 2]))
    assert graph.spin_until(lambda: finger.model.target == pytest.approx(0.4, abs=1e-6))
    finger_target.publish(JointState(name=['other'], position=[0.1]))
    assert graph.spin_until(lambda: 'missing_joint' in graph.nodes[0].diagnostics.tracker.problems)


def test_xra_mirrors_joint_positions(graph, emulated):
    device, _, _, target = start_bridge(
        graph, emulated, 'planar_xra', PlanarXraBridge, '/planar_xra_bridge/joint_states', JointState,
        JointState, 'joint_target', input='joint_target')
    target.publish(JointState(name=['xra_rotation', 'xra_extension'], position=[-0.1, 0.25]))
    assert graph.spin_until(lambda: device.model.rotation_target == pytest.approx(-0.1, abs=1e-6)
                            and device.model.extension_target == pytest.approx(0.25, abs=1e-6))
