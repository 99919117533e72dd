"""The motors stop when the robot stops (seed 001 7.3.2), the tactor driven by a joint (the
planar XRA's extension, seed 002), catch trials from a topic and a display-only node: the
runner and the offline core, without ROS, against hand-computed expectations."""

import math
from array import array
from types import SimpleNamespace

import numpy as np
import pytest

from srl_common.bag_types import srl_typestore
from srl_common.bags import MessageFactory
from srl_common.conversions import InvalidMessage
from srl_common.offline import run_cores
from srl_common.parameters import resolve_parameters
from vibrotactile_node.core.motion import StillDetector, still_onsets
from vibrotactile_node.core.runner import JOINT_STATES, FeedbackRunner
from vibrotactile_node.offline import FeedbackCore
from vibrotactile_node.parameters import NODE_NAME, SPECS

S, MS = 1_000_000_000, 1_000_000
#: The ViPro task's kinematic encoding (config/vibrotactile.yaml): x-z plane of the area.
TASK = {'kinematic.axes': ['x', 'z'], 'kinematic.minimum': [0.35, 0.15], 'kinematic.centre': [0.5, 0.4],
        'kinematic.maximum': [0.65, 0.65], 'stop_when_still': True}


def runner(**overrides):
    return FeedbackRunner(resolve_parameters(SPECS, NODE_NAME, overrides=overrides))


def stamp(time_ns):
    sec, nanosec = divmod(time_ns, S)
    return SimpleNamespace(sec=sec, nanosec=nanosec)


def pose(time_ns, x, z, y=0.0):
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp(time_ns)),
                           pose=SimpleNamespace(position=SimpleNamespace(x=x, y=y, z=z)))


def joints(time_ns, names, positions):
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp(time_ns)), name=list(names),
                           position=array('d', positions), effort=array('d'))


def minimum_jerk(start, goal, duration_s, t_s):
    """s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 from ``start`` to ``goal``."""
    tau = min(max(t_s / duration_s, 0.0), 1.0)
    start, goal = np.asarray(start), np.asarray(goal)
    return start + (goal - start) * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)


def test_still_needs_the_position_to_stay_within_the_distance_for_the_time():
    detector = StillDetector(0.001, 0.2)
    rng = np.random.default_rng(0)
    assert detector.update([0.5, 0.0, 0.4], 0) and detector.still_since_ns == 0  # not seen moving
    assert not detector.update([0.5012, 0.0, 0.4], 10 * MS)  # 1.2 mm away: moving
    for k in range(2, 32):  # 0.3 mm of noise at 100 Hz: still 0.2 s after the last anchor
        noisy = [0.5012 + 3e-4 * rng.uniform(-0.5, 0.5), 0.0, 0.4]
        assert detector.update(noisy, k * 10 * MS) == (k >= 21)
    assert (detector.still_since_ns, detector.anchor_ns) == (210 * MS, 210 * MS)  # re-anchored there
    # Still: creeping 0.9 mm from where it stopped stays still (a move's tail), 1.1 mm moves.
    assert detector.update([0.5012 + 9e-4, 0.0, 0.4], 400 * MS)
    assert not detector.update([0.5012 + 1.1e-3 + 1.5e-4, 0.0, 0.4], 500 * MS)
    # Time going back (a restarted stream) restarts the wait instead of freezing it.
    moving = StillDetector(0.001, 0.2)
    moving.update([0.0, 0.0, 0.0], 10 * S)
    assert not moving.update([0.01, 0.0, 0.0], 10 * S + 10 * MS)
    assert not moving.update([0.01, 0.0, 0.0], 2 * S)  # 8 s back
    assert moving.update([0.01, 0.0, 0.0], 2 * S + 200 * MS) and moving.still_since_ns == 2 * S + 200 * MS
    # A track's stops: (the pose it stopped at, the pose at which it reads still).
    times = np.arange(30) * 40 * MS
    x = np.r_[np.zeros(5), np.linspace(0.0, 0.05, 10), np.full(15, 0.05)]
    assert still_onsets(times, np.column_stack([x, 0 * x])) == [(14, 19)]
    # 4 mm/s (below 1 mm / 0.2 s) reads still, 6 mm/s never does, at 25 Hz as at 1 kHz.
    for speed, expected in ((0.004, True), (0.006, False)):
        for period_ms in (40, 1):
            times = np.arange(0, 2 * S, period_ms * MS)
            track = np.column_stack([0.5 + speed * times * 1e-9, np.zeros(times.size),
                                     np.full(times.size, 0.4)])
            assert bool(still_onsets(times, track)) == expected, (speed, period_ms)
    with pytest.raises(ValueError, match='positive'):
        StillDetector(0.0, 0.2)


def test_the_motors_vibrate_while_the_robot_moves_and_stop_when_it_stops():
    """A 4 s minimum-jerk move from the centre to (0.6, 0.6) at 25 Hz poses, 100 Hz ticks."""
    r = runner(**TASK)
    ticks, still = {}, {}
    for k in range(601):  # 6 s
        t = k * 10 * MS
        if k % 4 == 0:
            x, z = minimum_jerk([0.5, 0.4], [0.6, 0.6], 4.0, t * 1e-9)
            r.end_effector(pose(t, x, z), t)
        ticks[k], still[k] = r.tick(t).vibrotactile.duty_cycles, r.robot_still
    # Not seen moving until the tool leaves the start by 1 mm, at 0.31 s (10 d tau^3, d = 0.224 m):
    # still (motors off) until the pose of 0.32 s.
    assert [k for k in range(60) if still[k]] == list(range(32))
    # At 3.7 s (pose of 3.68 s) the encoding of the position, by hand: 1A and 2A.
    x, z = minimum_jerk([0.5, 0.4], [0.6, 0.6], 4.0, 3.68)
    expected = [0.25 + 0.6 * (x - 0.5) / 0.15, 0.0, 0.25 + 0.6 * (z - 0.4) / 0.25, 0.0]
    np.testing.assert_allclose(ticks[370], expected, rtol=0, atol=1e-12)
    # From t_1mm on the tool stays within 1 mm of its goal, so the last anchor is at or before the
    # first pose from t_1mm and the robot reads still by that pose + 0.2 s; the motors then fall
    # at the rate limit from the onset tick on (10 /s: 0.1 per tick, 0.73 is gone at onset + 7).
    remaining = [np.linalg.norm(minimum_jerk([0.5, 0.4], [0.6, 0.6], 4.0, t) - [0.6, 0.6])
                 for t in np.arange(3.0, 4.0, 1e-4)]
    t_1mm = 3.0 + 1e-4 * next(i for i, d in enumerate(remaining) if d < 1e-3)
    latest = math.ceil(t_1mm / 0.04) * 4 + 20  # tick index of that pose + 0.2 s
    onset = next(k for k in range(300, 601) if still[k])
    assert 100 * (t_1mm - 0.2) <= onset <= latest
    assert all(ticks[k].any() for k in range(32, onset))
    off = next(k for k in range(onset, 601) if not ticks[k].any())
    assert off - onset == 7 and not any(ticks[k].any() for k in range(off, 601))
    np.testing.assert_allclose(ticks[onset], np.maximum(ticks[onset - 1] - 0.1, 0.0), atol=1e-12)
    assert r.robot_still
    # Moving again (back towards the centre): the encoding resumes at once.
    r.end_effector(pose(6010 * MS, 0.59, 0.58), 6010 * MS)
    assert not r.robot_still and r.tick(6020 * MS).vibrotactile.duty_cycles.any()


def test_a_catch_trial_stops_with_the_robot_too_and_without_stop_when_still_nothing_stops():
    r = runner(**TASK, catch_trial_seed=3)
    r.request_catch_trial(True)
    for k in range(100):
        t = k * 10 * MS
        r.end_effector(pose(t, 0.5 + 0.002 * min(k, 50), 0.4), t)  # moves 0.5 s, then stands
        tick = r.tick(t).vibrotactile
        assert tick.catch_trial
        if k == 45:
            assert tick.duty_cycles.any()
    assert not tick.duty_cycles.any()  # 0.5 s standing: still, the pattern is off
    steady = runner(**{**TASK, 'stop_when_still': False})
    for k in range(100):
        steady.end_effector(pose(k * 10 * MS, 0.65, 0.65), k * 10 * MS)
        tick = steady.tick(k * 10 * MS).vibrotactile
    np.testing.assert_allclose(tick.duty_cycles, [0.85, 0.0, 0.85, 0.0])
    assert not steady.robot_still


def test_the_tactor_follows_a_joints_distance_from_rest_not_the_pose():
    r = runner(tactor_joint='xra_extension', range_of_motion=0.4, tactor_rate_limit=1e4, input_timeout=0.2,
               stale_ramp_time=0.5)
    assert JOINT_STATES in r.streams
    names = ['xra_rotation', 'xra_extension']
    for k, extension in enumerate((0.0, 0.1, 0.3, 0.5)):  # 0.5 m: beyond the range, 80 deg
        t = k * 10 * MS
        r.end_effector(pose(t, 2.0, 2.0), t)  # far from rest_position: must not matter
        r.joint_state(joints(t, names, [0.2, extension]), t)
        angle = r.tick(t).display.tactor_angle
        assert angle == pytest.approx(math.radians(10 + 70 * min(extension / 0.4, 1.0)))
    rest = runner(tactor_joint='elbow', tactor_joint_rest=0.5, range_of_motion=1.0, tactor_rate_limit=1e4)
    rest.joint_state(joints(0, ['elbow'], [0.25]), 0)  # 0.25 rad before its rest: a distance of 0.25
    rest.tick(0)  # the first tick sets the output stage's clock
    assert rest.tick(10 * MS).display.tactor_angle == pytest.approx(math.radians(10 + 70 * 0.25))
    with pytest.raises(InvalidMessage) as error:
        r.joint_state(joints(50 * MS, ['xra_rotation'], [0.1]), 50 * MS)
    assert error.value.cause == 'missing_joint'
    # The refused joint state (50 ms) ramps the tactor from 80 deg to rest over 0.5 s, at once.
    stale = []
    for k in range(5, 80):
        tick = r.tick(k * 10 * MS)
        stale += [k] if tick.went_stale else []
        if k == 30:
            assert tick.display.tactor_angle == pytest.approx(math.radians(10 + 70 * 0.5))
    assert tick.display.tactor_angle == pytest.approx(math.radians(10))
    assert stale == [24]  # the last accepted joint state (30 ms) + input_timeout, reported once


def test_offline_core_takes_catch_trials_from_their_topic_and_can_drive_the_display_only():
    store = srl_typestore()
    make, t = MessageFactory(store), store.types

    def pose_msg(time_ns, x):
        return t['geometry_msgs/msg/PoseStamped'](
            header=make.header(time_ns), pose=t['geometry_msgs/msg/Pose'](
                position=t['geometry_msgs/msg/Point'](x=x, y=0.0, z=0.4),
                orientation=t['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)))

    messages = [('/panda/end_effector', k * 20 * MS, pose_msg(k * 20 * MS, 0.5 + 0.001 * k))
                for k in range(100)]
    messages += [('/feedback/catch_trial', 500 * MS, t['std_msgs/msg/Bool'](data=True)),
                 ('/feedback/catch_trial', 1500 * MS, t['std_msgs/msg/Bool'](data=False))]
    messages.sort(key=lambda m: m[1])
    result = run_cores(messages, [FeedbackCore(store, **TASK)], store, copy_inputs=False)
    flags = [(time_ns, m.catch_trial) for topic, _, time_ns, m in result.messages
             if topic == '/feedback/vibrotactile']
    # A request starts or ends the catch trial from the next tick, one at its own time included.
    assert [time_ns for time_ns, on in flags if on] == list(range(500 * MS, 1500 * MS, 10 * MS))
    display_only = FeedbackCore(store, robot_topic='/planar_xra', publish_vipro=False)
    assert display_only.outputs == {'/feedback/haptic_display': 'srl_interfaces/msg/HapticDisplayCommand'}
    assert '/planar_xra/joint_states' in display_only.inputs
    out = run_cores([(f'/planar_xra{topic[6:]}', time_ns, m) for topic, time_ns, m in messages
                     if topic.startswith('/panda')], [display_only], store, copy_inputs=False)
    assert {topic for topic, *_ in out.messages} == {'/feedback/haptic_display'}
