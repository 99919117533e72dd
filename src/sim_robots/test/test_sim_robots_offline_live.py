"""offline == live for the Panda node (``panda``), in one process, exactly.

One command list goes (a) to the real ``PandaNode`` on the test's EventsExecutor, on a
controlled sim clock (``use_sim_time``; the clock set as ``/clock`` would set it, one event at
a time), each command deserialised by rclpy from its CDR bytes and handed to the node's
subscription callback at its time, and every control tick spun until its messages arrive over
DDS; and (b) to the ``panda`` offline core (``srl_common.offline.make_core``, i.e.
``sim_robots.offline.PandaCore``) through ``srl_common.offline.run_cores``. Both drive the
same ``PandaRunner``, so what they publish must be identical field by field (no tolerance):
``/panda/joint_states``, ``/panda/end_effector``, ``/panda/markers`` and the
``/panda/robot_description``; and the commands refused must be counted alike, cause by cause.

The inputs: the bundled ViPro session's commands (``bags/vipro_panda_session``: its first
trial, out to the target and back, planar mode as the ViPro graph runs it), and commands built
here in each mode (planar, joint_velocity, cartesian) with every refusal (NaN, infinity, wrong
sizes, unknown mode, out of range, a DoF twice, stale and future stamps), holds (valid = false,
unbound DoFs, a repeated stamp, a gap past the watchdog) and commands between the ticks.

This replaces a played-bag comparison whose result depended on how late the node process got
each /clock step (srl_bringup's test_srl_bringup_offline_live is now a smoke test).
"""

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import PoseStamped
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty, String
from visualization_msgs.msg import MarkerArray

from sim_robots.offline import PandaCore
from sim_robots.panda_main import PandaNode
from srl_common import qos
from srl_common.bag_types import srl_typestore
from srl_common.bags import SessionBag
from srl_common.conversions import MODE_POSITION, MODE_VELOCITY
from srl_common.offline import make_core, run_cores
from srl_common.testing import message_to_dict
from srl_interfaces.msg import SrlCommand

ROOT = Path(__file__).resolve().parents[3]
BAG = ROOT / 'bags' / 'vipro_panda_session'
#: The node's own parameter file (what the ViPro graph and ``ros2 run`` give it).
PARAMS = Path(__file__).resolve().parents[1] / 'config' / 'panda.yaml'
S, MS = 1_000_000_000, 1_000_000
STORE = srl_typestore()
T = STORE.types
COMMAND_TOPIC = '/srl/command'
COMMAND_TYPE = 'srl_interfaces/msg/SrlCommand'
#: What the node publishes: rclpy type, bag type.
OUTPUTS = {'/panda/joint_states': (JointState, 'sensor_msgs/msg/JointState'),
           '/panda/end_effector': (PoseStamped, 'geometry_msgs/msg/PoseStamped'),
           '/panda/markers': (MarkerArray, 'visualization_msgs/msg/MarkerArray'),
           '/panda/robot_description': (String, 'std_msgs/msg/String')}
#: The generator's Panda (``srl_bringup.subjects.vipro.PANDA_OPTIONS``, which wrote the bundled
#: bag's robot side), copied: srl_bringup depends on sim_robots, so its tests cannot import it.
VIPRO_PANDA = {'mode': 'planar', 'command_dofs': ['dof1', 'dof2'], 'control_rate': 25.0,
               'internal_rate': 100.0}
#: A command stamped in 2038 (a decoder's clock glitch).
Y2038 = 2_145_916_800 * S


def installed_parameters() -> dict:
    """The parameter file's values, as ``--params-file`` gives them to the node."""
    return dict(yaml.safe_load(PARAMS.read_text())['/**']['ros__parameters'])


def command(stamp_ns, names, modes, values, *, valid=True, source='emg', target=None):
    sec, nanosec = divmod(stamp_ns, S)
    x, y, z = target if target is not None else (0.0, 0.0, 0.0)
    return T[COMMAND_TYPE](
        header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec),
                                        frame_id=''),
        source=source, dof_names=list(names), dof_modes=np.array(modes, dtype=np.uint8),
        values=np.array(values, dtype=np.float64), valid=valid, confidence=np.float32(1.0),
        has_target=target is not None, target_id='', target=T['geometry_msgs/msg/Point'](x=x, y=y, z=z))


def as_inputs(items):
    """``(topic, time_ns, cdr)`` of ``(time_ns, rosbags SrlCommand)``, time-ordered."""
    items = sorted(items, key=lambda item: item[0])
    return [(COMMAND_TOPIC, t, bytes(STORE.serialize_cdr(msg, COMMAND_TYPE))) for t, msg in items]


# ------------------------------------------------------------------------------- inputs

def vipro_first_trial():
    """The bundled ViPro session's commands (10 Hz, EMG dof1/dof2 positions of J2/J4) from its
    start to the second trial's: the robot reaches out to the first target and comes back;
    ``(inputs, parameters, recorded end-effector path)``."""
    with SessionBag(BAG, topics=[COMMAND_TOPIC, '/vipro/trial', '/panda/joint_states',
                                 '/panda/end_effector']) as bag:
        records = [(c.topic, t, bytes(data)) for c, t, data in bag.raw_messages()]
        decode = bag.typestore.deserialize_cdr
    second_trial = [t for topic, t, _ in records if topic == '/vipro/trial'][1]
    inputs = [r for r in records if r[0] == COMMAND_TOPIC and r[1] < second_trial]
    # The generator's Panda started at the centre, which the bag does not hold: its first joint
    # state (one tick later) is the start here, for both runs alike.
    first_joints = decode(next(d for topic, _, d in records if topic == '/panda/joint_states'),
                          'sensor_msgs/msg/JointState')
    recorded = np.array([(t, m.pose.position.x, m.pose.position.y, m.pose.position.z)
                         for topic, t, data in records if topic == '/panda/end_effector' and t < second_trial
                         for m in [decode(data, 'geometry_msgs/msg/PoseStamped')]])
    parameters = {**VIPRO_PANDA, 'initial_positions': first_joints.position.tolist()}
    return inputs, parameters, recorded


def refusal_commands(start, names, modes, value, period_ns):
    """Commands every ``period_ns`` (3 ms after a multiple of it: between the ticks, as live)
    of ``value(k)`` on ``names`` over 3 s, with every refusal and hold among them:
    ``(topic, time_ns, cdr)``. Times from ``start``: refusals at 0.4-0.7 s, a hold request at
    0.9 s, no command from 1.2 s to 1.8 s (past ``input_timeout``, 0.2 s, the robot holds), and
    from 2.0 s to 2.6 s one stamp repeated every 10 ms (a decoder that stopped updating its
    stamp: executed but not fresh, so the watchdog holds from 2.2 s; the last 10, more than
    ``max_command_age``, 0.5 s, older than the node clock, are refused as stale)."""
    # First a hold (a decoder not yet calibrated): the ticks run from its time (run_cores' grid,
    # and the live test's), so the commands 3 ms later fall between the ticks.
    items = [(start, command(start, names, modes, value(0), valid=False))]
    for k in range(1, round(3.0 * S / period_ns)):
        t = start + k * period_ns + 3 * MS
        if 1.2 * S <= t - start < 1.8 * S or 2.0 * S <= t - start < 2.6 * S:
            continue
        items.append((t, command(t, names, modes, value(k))))
    n, position = len(names), [0.5] * len(names)
    hold = [MODE_POSITION] * n
    bad = [
        command(0, names, modes, [math.nan] * n),  # non_finite (the stamp is set below)
        command(0, names, modes, [math.inf] + [0.5] * (n - 1)),  # non_finite
        command(0, names, hold, position, target=(math.nan, 0.0, 0.0)),  # non_finite target
        command(0, names, modes[:-1], [0.5] * n),  # length: a mode short
        command(0, names, hold, [*position, 0.5]),  # length: a value too many
        command(0, names, [7] * n, position),  # mode
        command(0, names, hold, [1.5] * n),  # range
        command(0, names, [MODE_VELOCITY] * n, [-1.01] * n),  # range
        command(0, [names[0], names[0]], [MODE_POSITION] * 2, [0.5, 0.5]),  # duplicate_dof
    ]
    for i, msg in enumerate(bad):
        t = start + (407 + 10 * i) * MS
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, S)
        items.append((t, msg))
    items += [
        (start + 601 * MS, command(start - 400 * MS, names, modes, value(3))),  # stale: 1 s old
        (start + 613 * MS, command(Y2038, names, modes, value(3))),  # stale: in the future
        (start + 625 * MS, command(start + 625 * MS, ['not_bound'], [MODE_VELOCITY], [1.0])),  # unbound
        (start + 902 * MS, command(start + 902 * MS, names, modes, value(3), valid=False)),  # hold
        (start + 915 * MS, command(0, ['x', 'y'], [255], [math.nan], valid=False)),  # hold, garbage
    ]
    repeated = start + 2_000 * MS
    items += [(repeated + k * 10 * MS + 5 * MS, command(repeated, names, modes, value(k))) for k in range(60)]
    return as_inputs(items)


#: Stopped (all joint velocities zero) in these spans (s from the start): the gap's watchdog
#: hold from about 1.39 s and the repeated stamp's from 2.21 s, each after its controlled stop
#: (within the datasheet accelerations: at most 0.26 s here, in planar mode).
HELD_S = ((1.7, 1.79), (2.5, 2.59))
START = 1_767_225_600 * S  # 2026-01-01


def planar_refusals():
    """Planar mode (J2/J4), positions sweeping across the range, at 50 Hz into 100 Hz ticks."""
    def value(k):
        return [0.5 + 0.4 * math.sin(k / 9), 0.5 + 0.3 * math.cos(k / 13)]
    inputs = refusal_commands(START, ['dof1', 'dof2'], [MODE_POSITION] * 2, value, 20 * MS)
    return inputs, {'mode': 'planar', 'move_duration': 0.5}


def joint_velocity_refusals():
    """joint_velocity mode: the last joint's velocity, IKNS's 'velocity' DoF."""
    inputs = refusal_commands(START, ['velocity'], [MODE_VELOCITY], lambda k: [math.sin(k / 7)], 20 * MS)
    return inputs, {'mode': 'joint_velocity'}


def cartesian_refusals():
    """Cartesian mode: x, z and the yaw rate bound to three velocity DoFs (DLS, singularity
    scaling), at 25 Hz into 50 Hz ticks."""
    def value(k):
        return [0.8 * math.sin(k / 5), -0.6 * math.cos(k / 8), 0.5]
    inputs = refusal_commands(START, ['dof1', 'dof2', 'dof3'], [MODE_VELOCITY] * 3, value, 40 * MS)
    return inputs, {'mode': 'cartesian', 'command_dofs': ['dof1', '', 'dof2', '', '', 'dof3'],
                    'command_scales': [1.0, 1.0, 0.5, 1.0, 1.0, 1.0], 'command_signs': [1.0] * 6,
                    'control_rate': 50.0}


# ------------------------------------------------------------------------ offline and live

def offline(inputs, parameters):
    core = make_core('panda', STORE, params_files=[str(PARAMS)], **parameters)
    assert isinstance(core, PandaCore)
    messages = [(topic, t, STORE.deserialize_cdr(data, COMMAND_TYPE)) for topic, t, data in inputs]
    result = run_cores(messages, [core], STORE, copy_inputs=False)
    return result.messages, core


def as_published(topic, msg):
    """A rosbags output as a subscriber gets it: through its CDR bytes (float32 fields, e.g. the
    markers' colours, are rounded there as on the wire)."""
    msg_type, msgtype = OUTPUTS[topic]
    return deserialize_message(bytes(STORE.serialize_cdr(msg, msgtype)), msg_type)


def live(ros_node, inputs, parameters, tick_times, counts):
    """The node's outputs for ``inputs`` with its clock stepped through inputs and ticks;
    ``counts[topic][k]``: how many ``topic`` messages the offline core wrote up to tick ``k``."""
    overrides = {**installed_parameters(), **parameters}
    node = PandaNode(context=ros_node.context, parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('autostart', value=False),
        *(Parameter(name, value=value) for name, value in overrides.items())])
    ros_node.executor.add_node(node)
    clock = node.get_clock()
    test = ros_node.node
    received = {topic: [] for topic in OUTPUTS}
    for topic, (msg_type, _) in OUTPUTS.items():
        profile = qos.LATCHED if topic.endswith('robot_description') else qos.SENSOR_PUBLICATION
        test.create_subscription(msg_type, topic, received[topic].append, profile)
    # The EventsExecutor (rclpy 7.1) re-evaluates its timers on queued events (a clock jump, a
    # timer added, reset or just run), each reading the clock when it runs: so the queue is
    # drained after every jump: a message through DDS to ourselves is queued after what is
    # already there; three round trips cover a jump's chain (jump -> dispatch -> re-evaluation).
    # (The runner is indifferent to a tick dispatched twice at one time: it moves nothing.)
    passed = []
    barrier_pub = test.create_publisher(Empty, '/panda_test/barrier', qos.COMMAND)
    test.create_subscription(Empty, '/panda_test/barrier', passed.append, qos.COMMAND)

    def barrier():
        for _ in range(3):
            count = len(passed) + 1
            barrier_pub.publish(Empty())
            assert ros_node.spin_until(lambda c=count: len(passed) == c)

    def arrived(k):
        return all(len(received[topic]) >= n[k] for topic, n in counts.items())

    period_ns = round(1e9 / node.params.control_rate)
    try:
        clock.set_ros_time_override(Time(nanoseconds=tick_times[0] - period_ns))  # first tick: first input
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        assert ros_node.spin_until(lambda: all(
            p.get_subscription_count() > 0 for p in (node.joint_publisher, node.pose_publisher,
                                                     node.marker_publisher, barrier_pub)))
        assert ros_node.spin_until(lambda: len(received['/panda/robot_description']) == 1)
        barrier()  # the timer is added to the executor while the clock is before the first tick
        done = 0  # ticks due so far (one at a message's time may run in that message's barrier)

        def tick_until(limit_ns, inclusive):
            nonlocal done
            while done < len(tick_times) and (tick_times[done] <= limit_ns if inclusive
                                              else tick_times[done] < limit_ns):
                done += 1
                time_ns = tick_times[done - 1]
                clock.set_ros_time_override(Time(nanoseconds=time_ns))
                # The first tick publishes nothing (it starts the runner's timing): its mark is
                # the runner's clock.
                assert ros_node.spin_until(lambda k=done - 1, t=time_ns: arrived(k) and (
                    node.runner._last_s == t * 1e-9)), f'no tick at {time_ns}'
                barrier()

        for index, (_, time_ns, data) in enumerate(inputs):
            tick_until(time_ns, inclusive=False)  # a tick at a message's time runs after it
            clock.set_ros_time_override(Time(nanoseconds=time_ns))
            node._on_command(deserialize_message(data, SrlCommand))
            if index + 1 == len(inputs) or inputs[index + 1][1] != time_ns:
                barrier()  # after all messages of this time: a tick due now runs after them
        tick_until(inputs[-1][1], inclusive=True)
        ros_node.spin_for(0.05)  # nothing more may come
        return received, dict(node.diagnostics.tracker.total)
    finally:
        ros_node.executor.remove_node(node)
        node.destroy_node()


SCENARIOS = {
    'vipro session planar': vipro_first_trial,
    'refusals planar': planar_refusals,
    'refusals joint_velocity': joint_velocity_refusals,
    'refusals cartesian': cartesian_refusals,
}


@pytest.mark.parametrize('scenario', list(SCENARIOS))
def test_live_panda_publishes_exactly_what_the_offline_core_writes(ros_node, scenario):
    inputs, parameters, *recorded = SCENARIOS[scenario]()
    expected, core = offline(inputs, parameters)
    by_topic = {topic: [(t, m) for topic_, _, t, m in expected if topic_ == topic] for topic in OUTPUTS}
    # Ticks: the first (it publishes only the description, and starts the timing), then one per
    # joint state.
    tick_times = [inputs[0][1]] + [t for t, _ in by_topic['/panda/joint_states']]
    assert np.all(np.diff(tick_times) == core.period_ns) and len(tick_times) > 100
    counts = {topic: [sum(1 for t, _ in by_topic[topic] if t <= tick) for tick in tick_times]
              for topic in ('/panda/joint_states', '/panda/end_effector', '/panda/markers')}
    received, diagnostics = live(ros_node, inputs, parameters, tick_times, counts)
    for topic in OUTPUTS:
        assert [message_to_dict(m) for m in received[topic]] == [
            message_to_dict(as_published(topic, m)) for _, m in by_topic[topic]], topic
    assert len(by_topic['/panda/markers']) >= 10 and len(by_topic['/panda/robot_description']) == 1
    # The refusals, cause by cause; the node also reports a command that drives no axis
    # (no_bound_dof: executed offline alike, as a hold of the axes, but not a refusal).
    unbound = diagnostics.pop('no_bound_dof', 0)
    assert diagnostics == core.rejected
    # The run did exercise the robot: it moved, and (built inputs) every refusal occurred.
    positions = np.array([m.position for _, m in by_topic['/panda/joint_states']])
    assert np.ptp(positions, axis=0).max() > 0.05
    if scenario.startswith('refusals'):
        # stale: one 1 s old, one from 2038, and the repeated stamp's last 10.
        assert core.rejected == {'non_finite': 3, 'length': 2, 'mode': 1, 'range': 2, 'duplicate_dof': 1,
                                 'stale': 12}
        assert unbound == 1
        speeds = np.abs(np.array([m.velocity for _, m in by_topic['/panda/joint_states']])).max(axis=1)
        times = np.array([t for t, _ in by_topic['/panda/joint_states']])
        # Held (stopped) in the command gap and under the repeated stamp, past the watchdog.
        for begin_s, end_s in HELD_S:
            held = (times >= START + begin_s * S) & (times <= START + end_s * S)
            assert held.any() and speeds[held].max() < 1e-9, (begin_s, speeds[held].max())
    else:
        (path,) = recorded
        assert unbound == 0 and core.rejected == {}
        # The offline core over the recorded commands gives the recorded robot side again (the
        # generator closed the loop through the same core, with VIPRO_PANDA): on the same ticks,
        # and to 10 um: the start configuration here is the first recorded joint state, one 40 ms
        # step after the generator's (the paths differ by 3.3 um at most, from the first tick).
        poses = np.array([(t, m.pose.position.x, m.pose.position.y, m.pose.position.z)
                          for t, m in by_topic['/panda/end_effector']])
        path = path[path[:, 0] <= inputs[-1][1]]  # offline ticks end at the last command
        assert poses.shape == path.shape and np.array_equal(poses[:, 0], path[:, 0])
        np.testing.assert_allclose(poses[:, 1:], path[:, 1:], rtol=0, atol=1e-5)
        assert np.ptp(path[:, 1]) > 0.03 or np.ptp(path[:, 3]) > 0.03  # it reached out
