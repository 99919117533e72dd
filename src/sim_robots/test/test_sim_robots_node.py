"""Robot and mux nodes in-process, exchanging real rclpy messages: mapping, watchdog, e-stop,
invalid commands, mux arbitration and status."""

import math
import time

import numpy as np
import pinocchio as pin
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from sim_robots.command_mux_main import CommandMuxNode
from sim_robots.extra_finger_main import ExtraFingerNode
from sim_robots.panda_main import PandaNode
from sim_robots.planar_xra_main import PlanarXraNode
from srl_common import qos
from srl_common.conversions import MODE_POSITION, MODE_VELOCITY, stamp_to_seconds
from srl_common.robot_models import panda_arm_model
from srl_interfaces.msg import CommandMuxStatus, ContactEvent, SrlCommand


def watch(graph, topic, msg_type=JointState, profile=qos.SENSOR_SUBSCRIPTION):
    received = []
    graph.probe.create_subscription(msg_type, topic, received.append, profile)
    return received


def test_finger_follows_a_closure_command_and_grasps(graph):
    graph.add(ExtraFingerNode, object_width=0.04)
    states = watch(graph, '/extra_finger/joint_states')
    contacts = watch(graph, '/extra_finger/contacts', ContactEvent, qos.COMMAND)
    pub = graph.probe.create_publisher(SrlCommand, 'srl/command', qos.COMMAND)
    assert graph.spin_until(lambda: states and pub.get_subscription_count() > 0)
    assert list(states[-1].name) == ['extra_finger_flexion']

    def close():
        pub.publish(graph.command(['closure'], [MODE_POSITION], [1.0], source='ikns'))

    assert graph.publish_until(close, lambda: contacts)
    assert contacts[0].kind == ContactEvent.KIND_MAKE
    made = stamp_to_seconds(contacts[0].header.stamp)

    def gripping():
        return [s for s in states if stamp_to_seconds(s.header.stamp) >= made]

    # Still commanded to close: from the contact on the finger stays where the object stops it.
    assert graph.publish_until(close, lambda: len(gripping()) >= 5)
    # The 4 cm object in the 10 cm aperture stops the closure at 0.6: flexion 0.6 pi/2 rad.
    for state in gripping():
        assert state.position[0] == pytest.approx(0.6 * math.pi / 2, abs=1e-3)
        assert state.effort[0] > 0   # grip torque, N m


def test_watchdog_holds_a_robot_whose_commands_stop_after_its_timeout(graph):
    graph.add(PlanarXraNode, control_rate=100.0, input_timeout=0.2)
    states = watch(graph, '/planar_xra/joint_states')
    pub = graph.probe.create_publisher(SrlCommand, 'srl/command', qos.COMMAND)
    assert graph.spin_until(lambda: states and pub.get_subscription_count() > 0)
    # Command full extension speed every 20 ms until the XRA runs at it (its acceleration
    # limit takes a few control steps; more wall time when the machine is loaded).
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and not (states and states[-1].velocity[1] == pytest.approx(0.085)):
        last_command = graph.probe.get_clock().now().nanoseconds * 1e-9
        pub.publish(graph.command(['extension'], [MODE_VELOCITY], [1.0]))
        graph.spin_for(0.02)
    assert states[-1].velocity[1] == pytest.approx(0.085)
    count = len(states)
    assert graph.spin_until(lambda: any(s.velocity[1] == 0.0 for s in states[count:]), timeout=2.0)
    held = next(s for s in states[count:] if s.velocity[1] == 0.0)
    # Not before the timeout (the last command was received after it was sent); the bound of
    # timeout + one period is asserted on the sim clock (test_watchdog_follows_the_sim_clock),
    # where no scheduling delay of the machine enters.
    assert stamp_to_seconds(held.header.stamp) - last_command >= 0.2 - 0.005
    position = held.position[1]
    graph.spin_for(0.1)
    assert states[-1].position[1] == position


def test_estop_holds_on_receipt_and_needs_a_fresh_command_after_release(graph):
    """The e-stop holds the robot the moment the node takes it (a zero-velocity state published
    from the e-stop callback, not at the next tick), no command moves it while active, and after
    the release only a command that arrived after it does. Each step waits for the node (in this
    process) to have taken the message, so no wall-clock bound is assumed."""
    xra = graph.add(PlanarXraNode)
    states = watch(graph, '/planar_xra/joint_states')
    pub = graph.probe.create_publisher(SrlCommand, 'srl/command', qos.COMMAND)
    estop = graph.probe.create_publisher(Bool, 'srl/estop', qos.ESTOP)
    assert graph.spin_until(lambda: states and pub.get_subscription_count() > 0
                            and estop.get_subscription_count() > 0)
    taken = []
    command = xra.runner.command
    xra.runner.command = lambda msg, now_ns: taken.append(now_ns) or command(msg, now_ns)

    def stamp_s(state):
        return stamp_to_seconds(state.header.stamp)

    def send(count):
        for _ in range(count):
            before = len(taken)
            pub.publish(graph.command(['extension'], [MODE_VELOCITY], [1.0]))
            assert graph.spin_until(lambda b=before: len(taken) > b)
            graph.spin_for(0.02)

    for _ in range(100):  # until the XRA moves (its acceleration limit takes a few steps)
        send(1)
        if states[-1].velocity[1] > 0:
            break
    assert states[-1].velocity[1] > 0
    sent_at = graph.probe.get_clock().now().nanoseconds * 1e-9
    estop.publish(Bool(data=True))
    assert graph.spin_until(lambda: xra.runner.safety.estop_active)
    taken_by = graph.probe.get_clock().now().nanoseconds * 1e-9
    # The state published on receipt: stamped between the publish and the moment we saw it taken.
    assert graph.spin_until(lambda: any(sent_at <= stamp_s(s) <= taken_by for s in states))
    assert all(s.velocity[1] == 0.0 for s in states if stamp_s(s) >= sent_at and stamp_s(s) <= taken_by)
    send(5)  # taken during the e-stop: not executed
    assert all(s.velocity[1] == 0.0 for s in states if stamp_s(s) >= taken_by)
    estop.publish(Bool(data=False))
    assert graph.spin_until(lambda: not xra.runner.safety.estop_active)
    released = graph.probe.get_clock().now().nanoseconds * 1e-9
    graph.spin_for(0.1)
    assert all(s.velocity[1] == 0.0 for s in states if stamp_s(s) >= taken_by)   # no fresh command yet
    send(5)
    assert graph.spin_until(lambda: states[-1].velocity[1] > 0 and stamp_s(states[-1]) > released)


def test_invalid_commands_are_rejected_and_reported(graph):
    from diagnostic_msgs.msg import DiagnosticArray

    graph.add(PlanarXraNode)
    states = watch(graph, '/planar_xra/joint_states')
    diagnostics = watch(graph, '/diagnostics', DiagnosticArray, qos.DIAGNOSTICS)
    pub = graph.probe.create_publisher(SrlCommand, 'srl/command', qos.COMMAND)
    assert graph.spin_until(lambda: states and pub.get_subscription_count() > 0)
    bad = [graph.command(['extension'], [MODE_VELOCITY], [math.nan]),
           graph.command(['extension'], [MODE_VELOCITY], [3.0]),
           graph.command(['extension', 'rotation'], [MODE_VELOCITY], [1.0, 0.5])]
    old = graph.command(['extension'], [MODE_VELOCITY], [1.0])
    old.header.stamp.sec -= 10

    def reported():
        values = {v.key for a in diagnostics for s in a.status if s.name == '/planar_xra' for v in s.values}
        return {'count.non_finite', 'count.range', 'count.length', 'count.stale'} <= values

    def send_bad():
        for msg in [*bad, old]:
            pub.publish(msg)

    # Sent until every rejection is reported: the node has taken each kind, and none moved it.
    assert graph.publish_until(send_bad, reported)
    assert all(s.position[1] == 0.0 for s in states)


def test_panda_node_publishes_gravity_efforts_and_drives_the_last_joint(graph):
    graph.add(PandaNode)
    states = watch(graph, '/panda/joint_states')
    poses = watch(graph, '/panda/end_effector', __import__('geometry_msgs.msg').msg.PoseStamped)
    pub = graph.probe.create_publisher(SrlCommand, 'srl/command', qos.COMMAND)
    assert graph.spin_until(lambda: states and poses and pub.get_subscription_count() > 0)
    first = states[-1]
    assert list(first.name) == [f'panda_joint{i}' for i in range(1, 8)]
    arm = panda_arm_model()
    q = np.array(first.position)
    assert np.allclose(first.effort, pin.computeGeneralizedGravity(arm.model, arm.model.createData(), q))
    assert poses[-1].header.frame_id == 'panda_link0'
    # Commanded until the last joint runs at its speed (its acceleration limit takes a few steps).
    assert graph.publish_until(
        lambda: pub.publish(graph.command(['velocity'], [MODE_VELOCITY], [-1.0], source='ikns')),
        lambda: states[-1].velocity[6] == pytest.approx(-np.deg2rad(30.0)))
    assert np.allclose(states[-1].position[:6], q[:6])


def test_mux_priority_timeout_lock_and_status(graph):
    graph.add(CommandMuxNode, input_names=['gaze', 'emg'], input_topics=['in/gaze', 'in/emg'],
              input_priorities=[10, 20], input_timeouts=[0.2, 0.2], input_groups=['', ''],
              input_renames=['', 'dof1:extension'], group_names=['rotation', 'extension'],
              group_dofs=['rotation', 'extension'], lock_priority=15)
    merged = watch(graph, 'srl/command', SrlCommand, qos.COMMAND)
    status = watch(graph, '/command_mux/status', CommandMuxStatus, qos.LATCHED)
    gaze = graph.probe.create_publisher(SrlCommand, 'in/gaze', qos.COMMAND)
    emg = graph.probe.create_publisher(SrlCommand, 'in/emg', qos.COMMAND)
    lock = graph.probe.create_publisher(Bool, 'srl/mux/lock', qos.LATCHED)
    assert graph.spin_until(lambda: merged and gaze.get_subscription_count() and emg.get_subscription_count())
    assert not merged[-1].valid and list(merged[-1].values) == [0.0, 0.0]   # active hold

    def publish_gaze():
        gaze.publish(graph.command(['rotation', 'extension'], [MODE_POSITION, MODE_VELOCITY], [0.8, 0.5],
                                   source='gaze_breath'))

    def publish_both():
        publish_gaze()
        emg.publish(graph.command(['dof1', 'dof2'], [MODE_VELOCITY, MODE_VELOCITY], [-0.6, 0.2]))

    def merging(values, selected, **status_fields):
        """The last merged command has ``values`` and the last status selects ``selected``."""
        return (merged and merged[-1].valid and list(merged[-1].values) == pytest.approx(values)
                and status and list(status[-1].selected_inputs) == selected
                and all(getattr(status[-1], k) == v for k, v in status_fields.items()))

    # Both fresh: gaze (priority 10) has the rotation, EMG (20, renamed) the extension. Each
    # stage is published until the mux has taken the inputs (a wait, not a bound on speed).
    assert graph.publish_until(publish_both, lambda: merging([0.8, -0.6], ['gaze', 'emg']))
    last = merged[-1]
    assert last.source == 'mux' and list(last.dof_names) == ['rotation', 'extension']
    assert not status[-1].locked and list(status[-1].input_fresh) == [True, True]
    lock.publish(Bool(data=True))
    # The lock (priority 15) holds gaze's group; EMG, above it, keeps the extension.
    assert graph.publish_until(publish_both, lambda: merging([0.0, -0.6], ['', 'emg'], locked=True))
    lock.publish(Bool(data=False))
    # EMG stops: after its 0.2 s timeout gaze takes the extension too.
    assert graph.publish_until(publish_gaze, lambda: merging([0.8, 0.5], ['gaze', 'gaze'], locked=False))
    assert list(status[-1].input_fresh) == [True, False]
    # Everything stops: the mux keeps publishing the hold.
    count = len(merged)
    assert graph.spin_until(lambda: len(merged) > count + 3 and not merged[-1].valid, timeout=20.0)


def test_watchdog_follows_the_sim_clock(graph):
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock

    clock = graph.probe.create_publisher(Clock, '/clock', qos.LATCHED)
    finger = graph.add(ExtraFingerNode, use_sim_time=True)
    states = watch(graph, '/extra_finger/joint_states')
    pub = graph.probe.create_publisher(SrlCommand, 'srl/command', qos.COMMAND)
    assert graph.spin_until(lambda: pub.get_subscription_count() > 0 and clock.get_subscription_count() > 0)
    sim_ns = 1000 * 10**9

    def tick(seconds, command=True):
        nonlocal sim_ns
        for _ in range(round(seconds / 0.01)):
            sim_ns += 10**7
            clock.publish(Clock(clock=Time(sec=sim_ns // 10**9, nanosec=sim_ns % 10**9)))
            if command:
                msg = graph.command(['closure'], [MODE_VELOCITY], [1.0])
                msg.header.stamp = Time(sec=sim_ns // 10**9, nanosec=sim_ns % 10**9)
                pub.publish(msg)
            graph.spin_for(0.01)

    tick(0.3)
    assert states and states[-1].velocity[0] > 0
    assert abs(stamp_to_seconds(states[-1].header.stamp) - sim_ns * 1e-9) < 0.1   # sim-time stamps
    # Wall time passes but the sim clock stands still: no watchdog hold.
    graph.spin_for(0.3)
    assert states[-1].velocity[0] > 0
    # The sim clock advances without commands: the finger holds within 0.2 s of sim time.
    before = sim_ns
    tick(0.4, command=False)
    held = [s for s in states if s.velocity[0] == 0.0 and stamp_to_seconds(s.header.stamp) > before * 1e-9]
    assert held and stamp_to_seconds(held[0].header.stamp) - before * 1e-9 <= 0.2 + 0.02
    # Its diagnostics say what the hold is measured from: the sim time the last command arrived
    # (the clock was published just before it, the clock's resolution is 10 ms).
    values = {kv.key: kv.value for kv in finger.diagnostics.status().values}
    assert values['safety_state'] == 'watchdog'
    assert float(values['last_fresh_command_s']) == pytest.approx(before * 1e-9, abs=1e-6)


def test_lifecycle_without_autostart_waits_for_configure_and_activate(graph):
    node = graph.add(PlanarXraNode, autostart=False)
    states = watch(graph, '/planar_xra/joint_states')
    graph.spin_for(0.2)
    assert not states
    node.trigger_configure()
    graph.spin_for(0.1)
    assert not states        # configured but inactive: nothing is published
    node.trigger_activate()
    assert graph.spin_until(lambda: states, timeout=20.0)
    node.trigger_deactivate()
    deactivated = graph.probe.get_clock().now().nanoseconds * 1e-9
    node.trigger_cleanup()
    graph.spin_for(0.3)
    # States still in flight may arrive; none was published after the deactivation.
    assert all(stamp_to_seconds(s.header.stamp) <= deactivated for s in states)


def test_xra_reports_contacts_with_the_gaze_target(graph):
    graph.add(PlanarXraNode)
    contacts = watch(graph, '/planar_xra/contacts', ContactEvent, qos.COMMAND)
    poses = watch(graph, '/planar_xra/end_effector', __import__('geometry_msgs.msg').msg.PoseStamped)
    pub = graph.probe.create_publisher(SrlCommand, 'srl/command', qos.COMMAND)
    assert graph.spin_until(lambda: poses and pub.get_subscription_count() > 0)
    assert poses[-1].header.frame_id == 'chest'

    def reach():
        msg = graph.command(['rotation', 'extension'], [MODE_POSITION, MODE_VELOCITY], [0.5, 1.0],
                            source='gaze_breath')
        msg.has_target, msg.target_id = True, 'cup'
        msg.target.x = 0.18   # 3 cm beyond the end effector at rest (0.15 m), radius 5 cm
        pub.publish(msg)

    assert graph.publish_until(reach, lambda: contacts)
    assert contacts[0].kind == ContactEvent.KIND_MAKE and contacts[0].object_id == 'cup'
    assert contacts[0].object_type == ContactEvent.OBJECT_TARGET


def test_panda_cartesian_mode_moves_the_tool_along_a_bound_dof(graph):
    from geometry_msgs.msg import PoseStamped

    # On a sim clock the test advances: how far the tool goes depends on the commanded time
    # only, not on how fast this machine spins the node (wall-clock ticks would).
    clock = graph.sim_clock()
    panda = graph.add(PandaNode, use_sim_time=True, mode='cartesian',
                      command_dofs=['dof1', '', '', '', '', ''],
                      command_scales=[0.5, 1.0, 1.0, 1.0, 1.0, 1.0])
    clock.nodes.append(panda)
    poses = watch(graph, '/panda/end_effector', PoseStamped)
    pub = graph.probe.create_publisher(SrlCommand, 'srl/command', qos.COMMAND)
    assert graph.spin_until(lambda: pub.get_subscription_count() > 0
                            and clock.publisher.get_subscription_count() > 0)
    taken = graph.spy(panda.runner, 'command')   # the runner is built at the (auto) configure

    def tick(command=True):
        """10 ms of sim time, then (when ``command``) a command stamped at it, taken by the node."""
        stamp = clock.advance(0.01)
        if command:
            count = len(taken)
            msg = graph.command(['dof1', 'dof2'], [MODE_VELOCITY, MODE_VELOCITY], [1.0, 1.0])
            msg.header.stamp = stamp
            pub.publish(msg)
            assert graph.spin_until(lambda: len(taken) > count, timeout=20.0)

    def at_or_after(seconds):
        return poses and stamp_to_seconds(poses[-1].header.stamp) >= seconds - 1e-9

    # The node's timer ticks on the sim clock whenever the executor runs it: the states are
    # read by their stamps, not counted per step.
    for _ in range(200):   # the first tick only starts the timing
        if poses:
            break
        tick(command=False)
    start = poses[-1]
    stop_s = clock.ns * 1e-9 + 0.4
    for _ in range(40):
        tick()
    for _ in range(200):
        if at_or_after(stop_s):
            break
        tick()
    end = poses[-1]
    elapsed = stamp_to_seconds(end.header.stamp) - stamp_to_seconds(start.header.stamp)
    assert elapsed >= 0.4
    # 0.5 x 0.10 m/s along x, less its acceleration ramp: ~0.02 m in 0.4 s; y and z held.
    dx = end.pose.position.x - start.pose.position.x
    assert 0.01 < dx <= 0.05 * elapsed + 1e-6 and dx > 0.05 * elapsed - 0.01
    start, end = start.pose.position, end.pose.position
    assert abs(end.y - start.y) < 1e-3 and abs(end.z - start.z) < 1e-3


def _installed(node):
    from pathlib import Path

    import yaml
    from ament_index_python.packages import get_package_share_directory

    path = Path(get_package_share_directory('sim_robots')) / 'config' / f'{node}.yaml'
    values = yaml.safe_load(path.read_text())['/**']['ros__parameters']
    values.pop('use_sim_time', None)
    return values


def test_a_stale_hmi_through_the_mux_holds_the_robot_within_its_watchdog_on_the_sim_clock(graph):
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock

    clock = graph.probe.create_publisher(Clock, '/clock', qos.LATCHED)
    nodes = [graph.add(CommandMuxNode, use_sim_time=True, **_installed('command_mux')),
             graph.add(PlanarXraNode, use_sim_time=True)]
    states = watch(graph, '/planar_xra/joint_states')
    merged = watch(graph, 'srl/command', SrlCommand, qos.COMMAND)
    gaze = graph.probe.create_publisher(SrlCommand, 'srl/mux/gaze_breath', qos.COMMAND)
    assert graph.spin_until(lambda: gaze.get_subscription_count() > 0 and clock.get_subscription_count() >= 2)
    sim_ns = 1000 * 10**9
    step_ns = 5 * 10**6

    def run(seconds, command=True):
        nonlocal sim_ns
        for _ in range(round(seconds * 1e9 / step_ns)):
            sim_ns += step_ns
            stamp = Time(sec=sim_ns // 10**9, nanosec=sim_ns % 10**9)
            clock.publish(Clock(clock=stamp))
            graph.spin_until(lambda now=sim_ns: all(n.get_clock().now().nanoseconds >= now for n in nodes))
            if command and sim_ns % (2 * step_ns) == 0:   # the HMI at 100 Hz
                msg = graph.command(['rotation', 'extension'], [MODE_VELOCITY] * 2, [0.0, 1.0],
                                    source='gaze_breath')
                msg.header.stamp = stamp
                gaze.publish(msg)
                # Delivered through the mux before the clock moves on (sim time stands still).
                graph.spin_until(lambda s=stamp: merged and merged[-1].header.stamp == s)
            graph.spin_for(0.004)

    run(0.5)
    assert states and states[-1].velocity[1] > 0
    last_command = sim_ns * 1e-9
    run(0.6, command=False)
    held = next(s for s in states if stamp_to_seconds(s.header.stamp) > last_command and s.velocity[1] == 0.0)
    # input_timeout + one control period (sim time), plus one clock step for the delivery.
    assert stamp_to_seconds(held.header.stamp) - last_command <= 0.2 + 0.01 + 0.005 + 1e-9
    assert all(s.velocity[1] == 0.0 for s in states if s.header.stamp.sec and
               stamp_to_seconds(s.header.stamp) >= stamp_to_seconds(held.header.stamp))


def test_the_mux_holds_on_a_not_valid_input_whatever_its_values_and_refuses_a_nan_target(graph):
    from diagnostic_msgs.msg import DiagnosticArray

    graph.add(CommandMuxNode, input_names=['gaze'], input_topics=['in/gaze'], input_priorities=[10],
              input_timeouts=[30.0], input_groups=[''], input_renames=[''],
              group_names=['rotation', 'extension'], group_dofs=['rotation', 'extension'])
    mux = graph.nodes[-1]
    merged = watch(graph, 'srl/command', SrlCommand, qos.COMMAND)
    diagnostics = watch(graph, '/diagnostics', DiagnosticArray, qos.DIAGNOSTICS)
    gaze = graph.probe.create_publisher(SrlCommand, 'in/gaze', qos.COMMAND)
    assert graph.spin_until(lambda: merged and gaze.get_subscription_count())

    def send(target_x, valid=True, value=0.5):
        msg = graph.command(['rotation', 'extension'], [MODE_POSITION] * 2, [value, value], valid=valid,
                            source='gaze_breath')
        msg.has_target, msg.target_id, msg.target.x = True, 'cup', target_x
        gaze.publish(msg)
        graph.spin_for(0.02)

    assert graph.publish_until(lambda: send(0.3), lambda: merged[-1].valid)
    assert merged[-1].target.x == pytest.approx(0.3)

    def reported():
        return any(v.key == 'count.gaze.non_finite' for a in diagnostics for s in a.status
                   if s.name == '/command_mux' for v in s.values)

    # Sent until the refusal is reported (the mux has taken them): no NaN target went out.
    assert graph.publish_until(lambda: send(math.nan), reported)
    assert all(math.isfinite(m.target.x) for m in merged)
    # valid = false with NaN values: the mux drops the input at once (its timeout is 30 s, so
    # a hold can come from nothing else). A hold is stamped with the mux clock, a valid output
    # with its input's stamp: every output since the mux took it holds.
    taken = graph.spy(mux.mux, 'on_input')
    send(0.3, valid=False, value=math.nan)
    assert graph.spin_until(lambda: taken, timeout=20.0)
    took_s = taken[0][1]
    assert taken[0][0] == 'gaze'

    def since():
        return [m for m in merged if stamp_to_seconds(m.header.stamp) >= took_s - 1e-9]

    assert graph.spin_until(lambda: len(since()) >= 3, timeout=20.0)
    assert not any(m.valid for m in since())


def test_two_commanders_on_one_robot_are_reported(graph):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray

    graph.add(PlanarXraNode)
    diagnostics = watch(graph, '/diagnostics', DiagnosticArray, qos.DIAGNOSTICS)
    other = rclpy.create_node('other_hmi', context=graph.context)
    graph.executor.add_node(other)
    graph.nodes.append(other)
    first = graph.probe.create_publisher(SrlCommand, 'srl/command', qos.COMMAND)
    second = other.create_publisher(SrlCommand, 'srl/command', qos.COMMAND)
    assert graph.spin_until(lambda: first.get_subscription_count() and second.get_subscription_count())

    def values():
        return {v.key for a in diagnostics for s in a.status if s.name == '/planar_xra' for v in s.values}

    expected = {'count.multiple_publishers', 'count.multiple_sources'}

    def both():
        first.publish(graph.command(['extension'], [MODE_VELOCITY], [1.0], source='emg'))
        second.publish(graph.command(['extension'], [MODE_VELOCITY], [-1.0], source='ikns'))

    assert graph.publish_until(both, lambda: expected <= values())
    message = next(s.message for a in reversed(diagnostics) for s in a.status if s.name == '/planar_xra')
    assert '/other_hmi' in message and '/probe' in message
