"""offline == live for vibrotactile_node, in one process, exactly.

One message list goes (a) to the real ``VibrotactileNode`` on the test's EventsExecutor, on a
controlled sim clock (``use_sim_time``; the clock set as ``/clock`` would set it, one event at a
time), with each message deserialised by rclpy from its CDR bytes and handed to the node's
subscription callback at its time, and every timer tick spun until both commands arrive over
DDS; and (b) to the ``feedback`` offline core through ``srl_common.offline.run_cores``. The
published messages must be identical field by field, and so must the refusals counted.
Also: the offline core honours the node's parameters from ``--set`` and from a ``/**`` params
file, and refuses an unknown name.
"""

import math
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty

from srl_common import qos
from srl_common.bag_types import srl_typestore
from srl_common.bags import SessionBag
from srl_common.offline import make_core, run_cores, run_offline
from srl_common.parameters import ParameterError
from srl_common.testing import message_to_dict
from srl_interfaces.msg import ContactEvent, HapticDisplayCommand, VibrotactileCommand
from vibrotactile_node.offline import FeedbackCore
from vibrotactile_node.vibrotactile_node import VibrotactileNode

BAG = Path(__file__).resolve().parents[3] / 'bags' / 'vipro_panda_session'
S, MS = 1_000_000_000, 1_000_000
TYPES = {'/panda/joint_states': 'sensor_msgs/msg/JointState',
         '/panda/end_effector': 'geometry_msgs/msg/PoseStamped',
         '/panda/contacts': 'srl_interfaces/msg/ContactEvent'}
RCLPY_TYPES = {'/panda/joint_states': JointState, '/panda/end_effector': PoseStamped,
               '/panda/contacts': ContactEvent}
#: The ViPro graph's parameters (srl_bringup/graphs/panda_vipro.yaml): the planar Panda's x-z plane.
TASK_PLANE = {'kinematic.axes': ['x', 'z'], 'kinematic.minimum': [0.35, 0.15],
              'kinematic.centre': [0.5, 0.4], 'kinematic.maximum': [0.65, 0.65]}
STORE = srl_typestore()
T = STORE.types
PANDA_JOINTS = [f'panda_joint{i}' for i in range(1, 8)]
Y2038 = 2_145_916_800 * S  # 2038-01-01


def header(time_ns):
    sec, nanosec = divmod(time_ns, S)
    return T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec),
                                    frame_id='panda_link0')


def pose(stamp_ns, x, y, z):
    return T['geometry_msgs/msg/PoseStamped'](header=header(stamp_ns), pose=T['geometry_msgs/msg/Pose'](
        position=T['geometry_msgs/msg/Point'](x=x, y=y, z=z),
        orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)))


def joint_state(stamp_ns, efforts, names=None):
    names = list(reversed(PANDA_JOINTS)) if names is None else names
    return T['sensor_msgs/msg/JointState'](header=header(stamp_ns), name=names,
                                           position=np.zeros(len(names)), velocity=np.zeros(0),
                                           effort=np.array(efforts, dtype=np.float64))


def contact(stamp_ns, kind):
    return T['srl_interfaces/msg/ContactEvent'](header=header(stamp_ns), kind=kind, object_type=0,
                                                object_id='target',
                                                position=T['geometry_msgs/msg/Point'](x=0.5, y=0.0, z=0.4))


def as_inputs(items):
    """``(topic, time_ns, cdr)`` of ``(topic, time_ns, rosbags message)``, time-ordered."""
    items = sorted(items, key=lambda item: item[1])
    return [(topic, time_ns, bytes(STORE.serialize_cdr(msg, TYPES[topic]))) for topic, time_ns, msg in items]


def session_slice(seconds=6.0):
    """The bundled ViPro session's robot state (25 Hz) over its first seconds, with a contact
    made and broken (the bag has none)."""
    with SessionBag(BAG, topics=['/panda/joint_states', '/panda/end_effector']) as bag:
        end = bag.start_ns + round(seconds * S)
        inputs = [(c.topic, t, bytes(data)) for c, t, data in bag.raw_messages() if t <= end]
        start = bag.start_ns
    events = as_inputs([('/panda/contacts', start + 1234 * MS, contact(start + 1230 * MS, 0)),
                        ('/panda/contacts', start + 1300 * MS, contact(start + 1300 * MS, 1))])
    return sorted(inputs + events, key=lambda item: item[1])


def refusal_inputs(start=1_767_225_600 * S):
    """50 Hz poses and joint states with every refusal: NaN, wrong size, missing names, no
    efforts, time going back, an unknown contact kind; a gap long enough to go stale."""
    items = []
    efforts = [0.0, 2.0, 0.0, 15.0, 0.0, -30.0, 0.0]  # reversed order: J2 = -30, J4 = 15
    for k in range(150):
        t = start + k * 20 * MS + 3 * MS  # between the 10 ms ticks, as live
        if 60 <= k < 80:
            continue  # 0.4 s without robot state: stale, ramp, recovery
        x, z = 0.5 + 0.12 * math.sin(k / 15), 0.4 + 0.2 * math.cos(k / 20)
        items.append(('/panda/end_effector', t, pose(t, x, 0.0, z)))
        items.append(('/panda/joint_states', t + MS, joint_state(t, efforts)))
    bad = [
        ('/panda/end_effector', start + 503 * MS, pose(start + 503 * MS, math.nan, 0.0, 0.4)),
        ('/panda/end_effector', start + 611 * MS, pose(start + 611 * MS, 0.5, math.inf, 0.4)),
        ('/panda/end_effector', start + 707 * MS, pose(start + 100 * MS, 0.6, 0.0, 0.4)),  # time back
        ('/panda/joint_states', start + 905 * MS, joint_state(start + 905 * MS, efforts[:6])),  # size
        ('/panda/joint_states', start + 1005 * MS,
         joint_state(start + 1005 * MS, [0.0] * 3, ['a', 'b', 'c'])),  # wrong names
        ('/panda/joint_states', start + 2005 * MS,
         joint_state(start + 2005 * MS, efforts[:5], list(reversed(PANDA_JOINTS))[:5])),  # missing joints
        ('/panda/joint_states', start + 2105 * MS, joint_state(start + 2105 * MS, [math.nan] * 7)),
        ('/panda/joint_states', start + 2205 * MS, joint_state(start + 2205 * MS, [])),  # no efforts
        ('/panda/joint_states', start + 2305 * MS, joint_state(start + 1 * S, efforts)),  # time back
        ('/panda/contacts', start + 2405 * MS, contact(start + 2400 * MS, 0)),
        ('/panda/contacts', start + 2505 * MS, contact(start + 2505 * MS, 9)),  # unknown kind
        ('/panda/contacts', start + 2606 * MS, contact(start + 2000 * MS, 1)),  # late: played now
    ]
    for k in range(5):  # stamped in 2038 (a clock glitch): refused, the streams go on after them
        bad.append(('/panda/end_effector', start + (2705 + k) * MS, pose(Y2038 + k, 0.6, 0.0, 0.4)))
        bad.append(('/panda/joint_states', start + (2715 + k) * MS, joint_state(Y2038 + k, efforts)))
    # The robot restarts 20 s back: both streams restart from it (joint_states at 2305 ms went
    # back 1.3 s, beyond time_jump_tolerance too); 20 ms later they are back in time.
    restart = start - 20 * S + 2805 * MS
    bad.append(('/panda/end_effector', start + 2805 * MS, pose(restart, 0.4, 0.0, 0.3)))
    bad.append(('/panda/joint_states', start + 2806 * MS, joint_state(restart, efforts)))
    return as_inputs(items + bad)


def offline(inputs, parameters):
    core = FeedbackCore(STORE, **parameters)
    messages = [(topic, t, STORE.deserialize_cdr(data, TYPES[topic])) for topic, t, data in inputs]
    result = run_cores(messages, [core], STORE, copy_inputs=False)
    return result.messages, core.refused


def live(ros_node, inputs, parameters, tick_times, period_ns):
    """The node's outputs for ``inputs`` with its clock stepped through inputs and ticks."""
    node = VibrotactileNode(context=ros_node.context, parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('autostart', value=False),
        *(Parameter(name, value=value) for name, value in parameters.items())])
    ros_node.executor.add_node(node)
    clock = node.get_clock()
    vibrotactile, display = [], []
    test = ros_node.node
    test.create_subscription(VibrotactileCommand, '/feedback/vibrotactile', vibrotactile.append, qos.COMMAND)
    test.create_subscription(HapticDisplayCommand, '/feedback/haptic_display', display.append, qos.COMMAND)
    callbacks = {'/panda/joint_states': '_on_joint_state', '/panda/end_effector': '_on_pose',
                 '/panda/contacts': '_on_contact'}
    # The EventsExecutor (rclpy 7.1) re-evaluates its timers on queued events (a clock jump, a
    # timer added, reset or just run), each reading the clock when it runs: two such events queued
    # while a tick is due dispatch it twice. So the queue is drained after every jump: a message
    # through DDS to ourselves is queued after what is already there; three round trips cover a
    # jump's chain (jump -> dispatch -> re-evaluation).
    passed = []
    barrier_pub = test.create_publisher(Empty, '/vibrotactile_test/barrier', qos.COMMAND)
    test.create_subscription(Empty, '/vibrotactile_test/barrier', passed.append, qos.COMMAND)

    def barrier():
        for _ in range(3):
            count = len(passed) + 1
            barrier_pub.publish(Empty())
            assert ros_node.spin_until(lambda c=count: len(passed) == c)

    try:
        clock.set_ros_time_override(Time(nanoseconds=tick_times[0] - period_ns))  # first tick: first input
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        assert ros_node.spin_until(lambda: node._vibrotactile_pub.get_subscription_count() > 0
                                   and node._display_pub.get_subscription_count() > 0
                                   and barrier_pub.get_subscription_count() > 0)
        barrier()  # the timers are added to the executor while the clock is before the first tick
        done = 0  # ticks due so far (one at a message's time may run in that message's barrier)

        def tick_until(limit_ns, inclusive):
            nonlocal done
            while done < len(tick_times) and (tick_times[done] <= limit_ns if inclusive
                                              else tick_times[done] < limit_ns):
                done += 1
                clock.set_ros_time_override(Time(nanoseconds=tick_times[done - 1]))
                assert ros_node.spin_until(lambda n=done: len(vibrotactile) >= n and len(display) >= n), \
                    f'no tick at {tick_times[done - 1]}'
                barrier()

        for index, (topic, time_ns, data) in enumerate(inputs):
            tick_until(time_ns, inclusive=False)  # a tick at a message's time runs after it
            clock.set_ros_time_override(Time(nanoseconds=time_ns))
            getattr(node, callbacks[topic])(deserialize_message(data, RCLPY_TYPES[topic]))
            if index + 1 == len(inputs) or inputs[index + 1][1] != time_ns:
                barrier()  # after all messages of this time: a tick due now runs after them
        tick_until(inputs[-1][1], inclusive=True)
        ros_node.spin_for(0.05)  # nothing more may come
        refused = {cause: n for cause, n in node.diagnostics.tracker.total.items()
                   if not cause.startswith('stale_input')}
        return vibrotactile, display, refused
    finally:
        ros_node.executor.remove_node(node)
        node.destroy_node()


SCENARIOS = {
    'session': (session_slice, TASK_PLANE),
    'refusals kinematic': (refusal_inputs, {**TASK_PLANE, 'input_timeout': 0.15, 'stale_ramp_time': 0.2}),
    'refusals dynamic': (refusal_inputs, {'encoding': 'dynamic', 'catch_trial': True,
                                          'rest_position_from_first_pose': True}),
}


@pytest.mark.parametrize('scenario', list(SCENARIOS))
def test_live_node_publishes_exactly_what_the_offline_core_writes(ros_node, scenario):
    make_inputs, parameters = SCENARIOS[scenario]
    inputs = make_inputs()
    expected, expected_refused = offline(inputs, parameters)
    by_topic = {t: [m for topic, _, _, m in expected if topic == t]
                for t in ('/feedback/vibrotactile', '/feedback/haptic_display')}
    tick_times = [t for topic, _, t, _ in expected if topic == '/feedback/vibrotactile']
    assert len(tick_times) == len(by_topic['/feedback/haptic_display']) > 100
    vibrotactile, display, refused = live(ros_node, inputs, parameters, tick_times, 10 * MS)
    assert [message_to_dict(m) for m in vibrotactile] == [message_to_dict(m) for m in
                                                          by_topic['/feedback/vibrotactile']]
    assert [message_to_dict(m) for m in display] == [message_to_dict(m) for m in
                                                     by_topic['/feedback/haptic_display']]
    assert refused == expected_refused
    # The inputs did exercise the encoding, the ramps and the pulses (not all-zero output).
    assert max(max(m.duty_cycles) for m in vibrotactile) > 0.5
    assert any(m.events for m in display) and any(m.left_intensity > 0 for m in display)
    if scenario != 'session':
        causes = {cause.partition('.')[2] for cause in refused}
        assert causes >= {'non_finite_pose', 'time_backwards', 'contact_kind', 'time_future', 'time_jump'}
        assert refused['end_effector.time_future'] == 5
        if parameters.get('encoding') == 'dynamic':
            assert causes >= {'length', 'missing_joint', 'non_finite', 'missing_effort'}
            assert all(m.catch_trial for m in vibrotactile)


# ---------------------------------------------------------------------- offline parameters

def test_offline_core_honours_set_and_params_file_parameters_and_refuses_unknown_names(tmp_path):
    params = tmp_path / 'params.yaml'
    params.write_text('/**:\n  ros__parameters:\n    publish_rate: 50.0\n    motor_ids: [a, b, c, d]\n'
                      'vibrotactile_node:\n  ros__parameters:\n    input_timeout: 0.5\n')
    core = make_core('feedback', STORE, params_files=[str(params)], **{'kinematic.axes': ['x', 'z']})
    assert isinstance(core, FeedbackCore)
    assert (core.period_ns, core.params.input_timeout) == (20 * MS, 0.5)
    assert core.params.kinematic_axes == ['x', 'z']
    later = make_core('feedback', STORE, params_files=[str(params)], publish_rate=25.0)
    assert later.period_ns == 40 * MS  # --set after the file
    with pytest.raises(ParameterError, match=r"unknown parameter 'stale_timeout'.*input_timeout"):
        FeedbackCore(STORE, stale_timeout=0.2)
    # Through the engine over the bag: the file's rate and motor ids, --set's axes.
    out = tmp_path / 'out'
    result = run_offline(BAG, out, ['feedback'], {'feedback': {'params_files': [str(params)], **TASK_PLANE}},
                         copy_inputs=False)
    assert result.output_counts['/feedback/vibrotactile'] == pytest.approx(result.duration_s * 50, abs=2)
    with SessionBag(out, topics=['/feedback/vibrotactile']) as bag:
        first = next(msg for _, _, msg in bag.messages())
    assert list(first.motor_ids) == ['a', 'b', 'c', 'd']


def test_offline_core_takes_the_nodes_own_parameter_file():
    config = Path(__file__).resolve().parents[1] / 'config' / 'vibrotactile.yaml'
    core = FeedbackCore(STORE, params_files=[str(config)], encoding='dynamic')
    assert (core.params.input_timeout, core.params.encoding, core.period_ns) == (0.2, 'dynamic', 10 * MS)


def test_offline_core_refuses_a_range_file_that_does_not_fit(tmp_path):
    from srl_common.calibration_files import CalibrationFileError

    with pytest.raises(CalibrationFileError, match='does not exist'):
        FeedbackCore(STORE, range_calibration_file=str(tmp_path / 'missing.npz'))
