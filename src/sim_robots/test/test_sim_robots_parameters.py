"""Honest parameters on running robot and mux nodes (issue 16 item 3): every writable parameter
takes effect when set, every other one is refused with a reason; the EMG -> planar XRA swap
by setting command_dofs at run time moves the robot."""

from __future__ import annotations

import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from sim_robots.command_mux_main import CommandMuxNode
from sim_robots.extra_finger_main import ExtraFingerNode
from sim_robots.panda_main import PandaNode
from sim_robots.planar_xra_main import PlanarXraNode
from srl_common import qos
from srl_common.conversions import MODE_VELOCITY
from srl_common.testing import check_parameters_honest


def robot_effects(node, axes: int) -> dict:
    """The live rows of a robot (sim_robots.parameters.LIVE_ROBOT_PARAMETERS) and what shows
    that each took effect: the runner's command map, watchdog, marker clock and the namespace
    ``command`` reads max_command_age from."""
    runner = lambda: node.runner  # noqa: E731 - rebuilt at configure
    return {
        'command_dofs': ([f'hmi_dof{i + 1}' for i in range(axes)],
                         lambda: [b.dof for b in runner().command_map.bindings]),
        'command_scales': ([0.5] * axes, lambda: [b.scale for b in runner().command_map.bindings]),
        'command_signs': ([-1.0] * axes, lambda: [b.sign for b in runner().command_map.bindings]),
        'input_timeout': (0.35, lambda: runner().safety.watchdog_timeout),
        'max_command_age': (2.5, lambda: runner().params.max_command_age),
        'marker_rate': (4.0, lambda: 1.0 / runner().marker_clock.period),
    }


@pytest.mark.parametrize(('factory', 'parameters', 'axes'), [
    (ExtraFingerNode, {}, 1),
    (PlanarXraNode, {}, 2),
    (PandaNode, {'mode': 'planar'}, 2),
    (PandaNode, {'mode': 'cartesian'}, 6),
], ids=['extra_finger', 'planar_xra', 'panda_planar', 'panda_cartesian'])
def test_every_robot_parameter_takes_effect_or_is_refused(graph, factory, parameters, axes):
    node = graph.add(factory, **parameters)
    assert graph.spin_until(lambda: node.runner is not None)
    reasons = check_parameters_honest(node, robot_effects(node, axes))
    assert 'control_rate' in reasons and 'frame_id' in reasons and 'autostart' in reasons
    # The new binding survives a configure cycle (the runner is rebuilt from the same values).
    node.trigger_deactivate()
    node.trigger_cleanup()
    node.trigger_configure()
    assert [b.dof for b in node.runner.command_map.bindings] == [f'hmi_dof{i + 1}' for i in range(axes)]
    assert node.runner.safety.watchdog_timeout == 0.35


def test_a_binding_that_does_not_fit_the_axes_is_refused_and_nothing_changes(graph):
    node = graph.add(PlanarXraNode)
    assert graph.spin_until(lambda: node.runner is not None)
    result = node.set_parameters([Parameter('command_dofs', value=['dof1'])])[0]
    assert not result.successful and 'one entry per axis (2)' in result.reason
    assert [b.dof for b in node.runner.command_map.bindings] == ['rotation', 'extension']
    assert node.get_parameter('command_dofs').value == ['rotation', 'extension']


def test_emg_on_the_planar_xra_by_setting_command_dofs_at_run_time(graph):
    """Issue 16 item 3/5: command_dofs set on a running XRA binds EMG's dof1/dof2 at once."""
    # On a sim clock the test advances: the distance moved is bounded by the commanded speed
    # times the sim time between two states' stamps, whatever the machine's load.
    clock = graph.sim_clock()
    node = graph.add(PlanarXraNode, use_sim_time=True)
    clock.nodes.append(node)
    states = []
    graph.probe.create_subscription(JointState, '/planar_xra/joint_states', states.append,
                                    qos.SENSOR_SUBSCRIPTION)
    pub = graph.probe.create_publisher(type(graph.command([], [], [])), 'srl/command', qos.COMMAND)
    assert graph.spin_until(lambda: pub.get_subscription_count() > 0
                            and clock.publisher.get_subscription_count() > 0)
    taken = graph.spy(node.runner, 'command')   # built at the (auto) configure

    def step():
        """10 ms of sim time and a dof1/dof2 command stamped at it, taken by the node."""
        stamp = clock.advance(0.01)
        msg = graph.command(['dof1', 'dof2'], [MODE_VELOCITY] * 2, [0.0, 1.0], source='emg')
        msg.header.stamp = stamp
        count = len(taken)
        pub.publish(msg)
        assert graph.spin_until(lambda: len(taken) > count, timeout=20.0)

    def stamp_s(state):
        return state.header.stamp.sec + state.header.stamp.nanosec * 1e-9

    for _ in range(200):   # the first tick only starts the timing
        if states:
            break
        clock.advance(0.01)
    assert states
    first = states[-1]
    for _ in range(30):
        step()
    assert all(s.position[1] == first.position[1] for s in states)  # dof1/dof2 bind no axis: holding
    assert node.set_parameters([Parameter('command_dofs', value=['dof1', 'dof2'])])[0].successful
    start = states[-1]
    for _ in range(50):
        step()
    for _ in range(200):   # until the node has published a state since
        if stamp_s(states[-1]) >= clock.ns * 1e-9 - 1e-9:
            break
        step()
    end = states[-1]
    moved = end.position[1] - start.position[1]
    # dof2 = 1 is the band's full speed, 8.5 cm/s (seed 002): it moves out, at most that fast.
    assert 0.0 < moved <= 0.085 * (stamp_s(end) - stamp_s(start)) + 1e-9


def test_the_mux_is_read_only(graph):
    node = graph.add(CommandMuxNode)
    assert graph.spin_until(lambda: node._state_machine is not None)
    reasons = check_parameters_honest(node, {})
    assert 'input_topics' in reasons and 'read-only' in reasons['input_topics']


def test_the_runner_rebinds_and_keeps_its_command_when_only_the_watchdog_changes():
    """RobotRunner.apply_parameters without ROS: the XRA's extension follows dof2 after the
    rebind; a change of input_timeout alone keeps the current axis command."""
    import numpy as np

    from sim_robots.core.runners import PlanarXraRunner
    from sim_robots.parameters import planar_xra_specs
    from srl_common.conversions import fill_command, set_stamp
    from srl_common.parameters import resolve_parameters
    from srl_interfaces.msg import SrlCommand

    params = resolve_parameters(planar_xra_specs(), 'planar_xra')
    runner = PlanarXraRunner(params)

    def command(now_ns, names, values):
        msg = SrlCommand()
        fill_command(msg, source='emg', dof_names=names, dof_modes=[MODE_VELOCITY] * len(names),
                     values=values, valid=True)
        set_stamp(msg.header.stamp, now_ns)
        return runner.command(msg, now_ns)

    runner.step(1.0)
    command(1_000_000_000, ['dof1', 'dof2'], [0.0, 1.0])
    assert np.isnan(runner.axis_command.velocity).all()  # unbound: nothing driven
    rebound = type(params)(**{**vars(params), 'command_dofs': ['dof1', 'dof2']})
    runner.apply_parameters(rebound)
    command(1_010_000_000, ['dof1', 'dof2'], [0.0, 1.0])
    assert runner.axis_command.velocity[1] == pytest.approx(0.085)  # full band speed (seed 002)
    runner.apply_parameters(type(params)(**{**vars(rebound), 'input_timeout': 0.4}))
    assert runner.axis_command.velocity[1] == pytest.approx(0.085) and runner.safety.watchdog_timeout == 0.4
    for t in range(2, 12):
        runner.step(1.0 + t * 0.01)
    assert runner.joint_arrays()[0][1] > 0.0  # the band moved out
    with pytest.raises(ValueError, match='one entry per axis'):
        runner.apply_parameters(type(params)(**{**vars(rebound), 'command_dofs': ['dof1']}))
    assert [b.dof for b in runner.command_map.bindings] == ['dof1', 'dof2']
