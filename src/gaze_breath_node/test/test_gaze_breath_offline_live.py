"""offline == live, in this process: one message list through the real node (EventsExecutor,
sim clock stepped to each message's time and through each timer period) and through the
offline core (``srl_common.offline.run_cores``) gives identical output messages."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from srl_common.bag_types import srl_typestore
from srl_common.bags import MessageFactory, SessionBag

sys.path.insert(0, str(Path(__file__).resolve().parent))
from gaze_breath_live import LiveGazeBreath, assert_same_outputs, run_offline

BAGS = Path(__file__).resolve().parents[3] / 'bags'
CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'gaze_breath.yaml'
SESSION_TOPICS = ['/breath/belt', '/gaze/ray', '/gaze/targets', '/srl/calibration/phase']
EE_TOPIC = '/planar_xra/end_effector'
FS = 512.0
PERIOD_NS = 1_953_125  # 1 / 512 s
T0_NS = 1_000_000_000_000
BASE = np.array([0.10, 0.0, 0.0])
BAND = np.array([math.cos(math.radians(9.0)), math.sin(math.radians(9.0)), 0.0])
TARGET = BASE + 0.2 * BAND

TS = srl_typestore()
MAKE = MessageFactory(TS)
T = TS.types


def point(p):
    return T['geometry_msgs/msg/Point'](x=float(p[0]), y=float(p[1]), z=float(p[2]))


def pose(ns, position, frame='chest'):
    orientation = T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)
    return (EE_TOPIC, ns, T['geometry_msgs/msg/PoseStamped'](
        header=MAKE.header(ns, frame), pose=T['geometry_msgs/msg/Pose'](position=point(position),
                                                                         orientation=orientation)))


def targets(ns, *entries, frame='chest'):
    target = T['srl_interfaces/msg/GazeTarget']
    listed = [target(id=i, position=point(p), radius=r) for i, p, r in entries]
    return ('/gaze/targets', ns, T['srl_interfaces/msg/GazeTargetArray'](header=MAKE.header(ns, frame),
                                                                          targets=listed))


def marker(ns, event):
    return ('/srl/calibration/phase', ns, T['srl_interfaces/msg/CalibrationPhase'](
        header=MAKE.header(ns), hmi='gaze_breath', phase='baseline', index=0, repetition=0, event=event))


def ray(log_ns, direction, stamp_ns=None, frame='chest'):
    eye = np.array([0.0, 0.0, 0.4])
    return ('/gaze/ray', log_ns, T['srl_interfaces/msg/GazeRay'](
        header=MAKE.header(log_ns if stamp_ns is None else stamp_ns, frame), origin=point(eye),
        direction=T['geometry_msgs/msg/Vector3'](x=float(direction[0]), y=float(direction[1]),
                                                 z=float(direction[2])),
        confidence=np.float32(0.95)))


def belt(first_ns, values, sequence, rate=FS, channels=1, log_ns=None):
    data = np.asarray(values, dtype=float).reshape(-1)
    newest = first_ns + max(data.size // channels - 1, 0) * PERIOD_NS
    return ('/breath/belt', newest if log_ns is None else log_ns, T['srl_interfaces/msg/SampleBlock'](
        header=MAKE.header(first_ns, 'belt'), sample_rate=rate, channel_count=channels,
        sample_count=data.size // channels, sequence=sequence, channel_names=[], data=data))


def ns(seconds):
    return T0_NS + round(seconds * 1e9)


@pytest.fixture
def live(ros_context):
    made = []

    def make(first_ns, *args, **kwargs):
        made.append(LiveGazeBreath(ros_context, first_ns, *args, **kwargs))
        return made[-1]

    yield make
    for node in made:
        node.close()


def session_slice(seconds=35.0):
    """The bundled session's first ``seconds`` (baseline, the first UR trial) and an
    end-effector path along the band to t1, past it and back (a pose every 20 ms)."""
    with SessionBag(BAGS / 'gaze_breath_session', topics=SESSION_TOPICS) as bag:
        start = bag.start_ns
        messages = [(topic, t, m) for topic, t, m in bag.messages() if t <= start + round(seconds * 1e9)]
    t1 = next(m for topic, _, m in messages if topic == '/gaze/targets').targets[0]
    offset = np.array([t1.position.x, t1.position.y, 0.0]) - BASE
    distance, direction = float(np.linalg.norm(offset)), offset / np.linalg.norm(offset)
    for k in range(round(seconds * 50)):
        s = k / 50
        # Out from 5 cm at 10 cm/s from 27 s (the held expansion starts at 27.5 s) to 5 mm before the
        # target (the approach zone), 2 cm past it from 29.2 s, back from 33 s.
        along = min(0.05 + 0.1 * max(s - 27.0, 0.0), distance - 0.005)
        if s > 29.2:
            along = distance + 0.02 if s <= 33.0 else max(distance + 0.02 - 0.03 * (s - 33.0), 0.05)
        messages.append(pose(start + k * 20_000_000, BASE + along * direction))
    return sorted(messages, key=lambda m: m[1])


def test_the_bundled_session_gives_identical_outputs(live):
    messages = session_slice()
    offline, rejected = run_offline(messages, [str(CONFIG)])
    node = live(messages[0][1], [str(CONFIG)])
    node.feed(messages, offline)
    assert_same_outputs(node.records, offline)
    assert rejected == {}
    # The slice exercises what the command decides: holds, valid commands towards t1 at full and
    # approach speed, arrival, and the selection events.
    commands = [m for _, m in offline['/srl/command']]
    moving = {round(c.values[1], 6) for c in commands if c.valid}
    assert not commands[0].valid and {c.target_id for c in commands if c.valid} == {'t1'}
    assert 1.0 in moving and 0.0 in moving and any(0.0 < abs(v) < 1.0 for v in moving)
    assert any(s.selected for _, s in offline['/gaze/selection'])
    assert len(offline['/breath/state']) > 500


#: Refused belt blocks, by the index of the good block they precede.
BAD_BLOCKS = (4, 6, 8, 10, 12)


def bad_block(block, first_ns, chunk, sequence):
    if block == 4:  # NaN
        return belt(first_ns, np.where(np.arange(chunk.size) == 3, np.nan, chunk), sequence)
    if block == 6:
        return belt(first_ns, chunk, sequence, rate=500.0)
    if block == 8:
        return belt(first_ns, np.repeat(chunk, 2), sequence, channels=2)
    if block == 10:  # starts 0.5 s back: out of order (within time_jump_tolerance)
        return belt(first_ns - 256 * PERIOD_NS, chunk, sequence, log_ns=first_ns)
    return belt(first_ns, [], sequence, log_ns=first_ns)


def held(t, begin, end, level, edge=0.4):
    """0 outside, ``level`` from ``begin + edge`` to ``end``, raised-cosine edges."""
    rise = np.clip((t - begin) / edge, 0.0, 1.0)
    fall = np.clip((end + edge - t) / edge, 0.0, 1.0)
    return level * 0.5 * (1 - np.cos(np.pi * np.minimum(rise, fall)))


def refusal_session():
    """Good input interleaved with every kind of refused message; a stale end effector (poses
    stop at 25.6 s) and a stale belt (no block from 26 s to 27.5 s)."""
    messages = [targets(ns(0.0), ('t1', TARGET, 0.05), ('t2', (0.2, -0.1, 0.0), 0.05)),
                marker(ns(0.0), 1),  # END without BEGIN
                marker(ns(0.01), 0), marker(ns(18.0) - 1, 1)]
    t = np.arange(round(28.5 * FS)) / FS
    # Normal breathing; a held expansion (FORWARD) and, after a pause, a held contraction (BACKWARD).
    expansion, contraction = held(t, 20.5, 22.0, 1.0), held(t, 23.5, 24.5, 1.0)
    breathing = np.sin(2 * np.pi * 0.25 * t) * (1 - 0.98 * (expansion + contraction))
    signal = 5.0 + breathing + 3.0 * expansion - 3.0 * contraction
    sequence = 0
    for block, first in enumerate(range(0, t.size, 128)):
        first_ns = T0_NS + first * PERIOD_NS
        if 26.0 <= t[first] < 27.5:
            continue  # the belt goes quiet: the timer holds
        chunk = signal[first:first + 128]
        if block in BAD_BLOCKS:
            messages.append(bad_block(block, first_ns, chunk, sequence))
        if block == 14:
            sequence += 2  # two blocks lost on the way
        messages.append(belt(first_ns, chunk, sequence))
        sequence += 1
    eye = np.array([0.0, 0.0, 0.4])
    for k in range(60):  # 18.5 .. 19.7 s at 50 Hz on t1
        messages.append(ray(ns(18.5) + k * 20_000_000, TARGET - eye))
    messages += [ray(ns(18.61), (np.nan, 0.0, 1.0)), ray(ns(18.71), (0.0, 0.0, 0.0)),
                 ray(ns(18.81), TARGET - eye, frame='world'), ray(ns(18.91), TARGET - eye, stamp_ns=ns(18.0))]
    messages += [targets(ns(19.8), ('a', TARGET, 0.05), ('a', BASE, 0.05)),
                 targets(ns(19.9), ('t1', TARGET, 0.05), frame='world'),
                 targets(ns(20.0), ('t1', TARGET, 0.0))]
    for k in range(1280):  # 0 .. 25.6 s at 50 Hz, out along the band at 0.5 cm/s
        messages.append(pose(ns(k / 50), BASE + (0.02 + 0.005 * k / 50) * BAND))
    messages += [pose(ns(2.001), (np.nan, 0.0, 0.0)), pose(ns(2.101), BASE, frame='world')]
    return sorted(messages, key=lambda m: m[1])


def test_every_refusal_gives_identical_outputs_and_is_reported_alike(live):
    messages = refusal_session()
    parameters = {'baseline.min_duration': 2.0}
    offline, rejected = run_offline(messages, **parameters)
    node = live(messages[0][1], **parameters)
    node.feed(messages, offline)
    assert_same_outputs(node.records, offline)
    assert rejected == {
        'calibration.phase': 1, 'belt.non_finite': 1, 'belt.sample_rate': 1, 'belt.channel_count': 1,
        'belt.time_backwards': 1, 'belt.empty': 1, 'gaze.non_finite': 1, 'gaze.zero_direction': 1,
        'gaze.frame': 1, 'gaze.time_backwards': 1, 'targets.target_ids': 1, 'targets.frame': 1,
        'targets.radius': 1, 'end_effector.non_finite': 1, 'end_effector.frame': 1}
    totals = node.node.diagnostics.tracker.total
    assert {cause: totals.get(cause) for cause in rejected} == rejected
    assert totals['belt.dropped'] == 1 and totals['belt.stale'] == 1 and totals['end_effector.stale'] == 1
    commands = [m for _, m in offline['/srl/command']]
    valid = [c for c in commands if c.valid]
    assert any(c.values[1] == 1.0 for c in valid) and any(c.values[1] == -1.0 for c in valid)
    # Holds stamped by the timer while the belt is quiet (stamps on the 100 ms grid).
    quiet = [c for c in commands
             if ns(26.6) <= c.header.stamp.sec * 10**9 + c.header.stamp.nanosec <= ns(27.4)]
    assert len(quiet) == 9 and not any(c.valid for c in quiet)


def test_auto_target_ur_trials_give_identical_outputs(live):
    def trial(seconds, p, frame='chest'):
        return ('/ur/target', ns(seconds), T['geometry_msgs/msg/PointStamped'](
            header=MAKE.header(ns(seconds), frame), point=point(p)))

    messages = [targets(ns(0.0), ('t1', TARGET, 0.05), ('t2', (0.2, -0.1, 0.0), 0.05)),
                trial(0.5, (0.21, -0.1, 0.0)), trial(1.0, (1.0, 1.0, 1.0)), trial(1.5, TARGET, frame='world'),
                trial(2.0, TARGET)]
    t = np.arange(round(3 * FS)) / FS
    for sequence, first in enumerate(range(0, t.size, 128)):
        messages.append(belt(T0_NS + first * PERIOD_NS, 5.0 + np.sin(2 * np.pi * 0.25 * t[first:first + 128]),
                             sequence))
    messages = sorted(messages, key=lambda m: m[1])
    parameters = {'auto_target': True, 'command.require_end_effector': False, 'baseline.required': False}
    offline, rejected = run_offline(messages, **parameters)
    node = live(messages[0][1], **parameters)
    node.feed(messages, offline)
    assert_same_outputs(node.records, offline)
    assert rejected == {'ur_target.unknown_target': 1, 'ur_target.frame': 1}
    assert [s.target_id for _, s in offline['/gaze/selection']] == ['t1', 't2', 't1']
    assert {c.target_id for _, c in offline['/srl/command'] if c.valid} == {'t1', 't2'}
