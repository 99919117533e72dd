"""offline == live, in one process: the same inputs through the real rclpy node (sim time, the
test's EventsExecutor; see conftest.py) and through the offline core (``run_cores``) give
identical commands, field by field, in the same order; on the bundled session and on inputs
holding every kind of refused message."""

from pathlib import Path

import numpy as np
import pytest

from ikns_node.core import simulation as sim
from ikns_node.core.arm_model import HUMAN_ARM_JOINTS, HumanArmModel
from ikns_node.core.calibration import calibrate
from ikns_node.core.calibration_io import save_ikns
from ikns_node.ikns_node import EknsNode, IknsNode
from ikns_node.offline import EknsCore, IknsCore
from srl_common.bag_types import srl_typestore
from srl_common.bags import MessageFactory, SessionBag

BAGS = Path(__file__).resolve().parents[3] / 'bags'
START_NS = 1_000_000_000_000
STEP_NS = 10_000_000
SECOND = 1_000_000_000
Y2038 = 2_145_916_800 * SECOND  # 2038-01-01
STORE = srl_typestore()
MAKE = MessageFactory(STORE)
T = STORE.types


def joint_state(stamp_ns, names, positions, velocities=()):
    return T['sensor_msgs/msg/JointState'](
        header=MAKE.header(stamp_ns), name=list(names), position=np.asarray(positions, float),
        velocity=np.asarray(velocities, float), effort=np.empty(0))


def hand_pose(stamp_ns, position):
    point = T['geometry_msgs/msg/Point'](x=float(position[0]), y=float(position[1]), z=float(position[2]))
    orientation = T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)
    return T['geometry_msgs/msg/PoseStamped'](header=MAKE.header(stamp_ns),
                                              pose=T['geometry_msgs/msg/Pose'](position=point,
                                                                               orientation=orientation))


def marker(stamp_ns, hmi, phase, event, index=0, repetition=0):
    return T['srl_interfaces/msg/CalibrationPhase'](header=MAKE.header(stamp_ns), hmi=hmi, phase=phase,
                                                    index=index, repetition=repetition, event=event)


@pytest.fixture(scope='module')
def arm():
    return HumanArmModel()


@pytest.fixture(scope='module')
def calibration_file(tmp_path_factory, arm):
    rec = sim.simulate_calibration(arm, duration=1.0, seed=5)
    calibration = calibrate(rec.positions, rec.velocities, rec.hand_positions, arm.joint_names,
                            arm_parameters=arm.parameters.as_dict(), source='test')
    return str(save_ikns(tmp_path_factory.mktemp('calibration') / 'ikns.npz', calibration))


def test_the_bundled_session_slice_live_equals_offline(replay, tmp_path):
    """The last two calibration points (markers: collecting, not enough points to compute), the
    gap before the trial (a stale-input hold) and the trial's start with its dropout; the
    calibration is the one computed from the whole session by ikns_calibrate."""
    from ikns_node.offline_calibration import main as calibrate_main

    assert calibrate_main([str(BAGS / 'ikns_session'), str(tmp_path / 'session.npz')]) == 0
    with SessionBag(BAGS / 'ikns_session', topics=['/human/joint_states', '/srl/calibration/phase']) as bag:
        rows = list(bag.messages())
    begins = [t for topic, t, m in rows if topic == '/srl/calibration/phase' and m.event == 0]
    first = begins[-2]
    joints = [t for topic, t, _ in rows if topic == '/human/joint_states' and t > first]
    gaps = np.flatnonzero(np.diff(joints) > 0.1e9)
    end = joints[gaps[2] + 100]  # past the point-to-trial gap and the trial's dropout
    messages = [row for row in rows if first <= row[1] <= end]
    parameters = {'calibration_file': str(tmp_path / 'session.npz'), 'output_mapping': 'orientation'}
    offline = replay.offline(IknsCore(STORE, **parameters), messages)
    live, node = replay.live(IknsNode, messages, **parameters)
    assert live == offline
    valid = [c[7] for c in offline]
    joint_count = sum(topic == '/human/joint_states' for topic, _, _ in messages)
    # Every joint state decoded; a stale-input hold in each 1 s gap (the 0.3 s dropout may end
    # before a tick sees it stale).
    assert sum(valid) == joint_count and 2 <= len(valid) - joint_count <= 3
    assert node.runner.collecting and node.runner.session.points_recorded() == 2


def test_the_whole_bundled_session_calibrates_and_decodes_live_as_offline(replay):
    """No calibration file: both collect on the phase markers, compute the calibration after the
    tenth point (auto_compute) and decode the trial with it."""
    with SessionBag(BAGS / 'ikns_session', topics=['/human/joint_states', '/srl/calibration/phase']) as bag:
        messages = list(bag.messages())
    offline = replay.offline(IknsCore(STORE), messages)
    live, node = replay.live(IknsNode, messages)
    assert live == offline
    assert node.runner.calibrated and not node.runner.collecting
    trial = [c for c in offline if c[7]]
    assert len(trial) > 900 and len({c[6] for c in trial}) > 500  # decoded: values vary


def ikns_refusals(arm, trial):
    """Joint states with every refused kind, hand poses (missing, late, NaN) and bad markers."""
    messages, stamp = [], START_NS
    messages.append(('/human/joint_states', stamp, joint_state(stamp, HUMAN_ARM_JOINTS,
                                                               np.full(7, np.nan))))  # first: hold at 0
    bad = {10: ('non_finite', lambda q, v: (HUMAN_ARM_JOINTS, np.where(np.arange(7) == 2, np.nan, q), v)),
           11: ('length', lambda q, v: (HUMAN_ARM_JOINTS, q[:6], v)),
           12: ('missing_joint', lambda q, v: (('x', *HUMAN_ARM_JOINTS[1:]), q, v)),
           13: ('velocity_non_finite', lambda q, v: (HUMAN_ARM_JOINTS, q, np.full(7, np.inf))),
           14: ('velocity_length', lambda q, v: (HUMAN_ARM_JOINTS, q, v[:3]))}
    for k in range(1, 120):
        stamp += STEP_NS if k != 90 else 40 * STEP_NS  # a 0.4 s gap: the input goes stale
        q, v = trial.positions[k], trial.velocities[k]
        if not 40 <= k < 70:  # no hand pose: stale from k = 49 (105 ms > hand_pose_timeout)
            position = np.full(3, np.nan) if k == 80 else arm.hand_position(q)
            messages.append(('/human/hand_pose', stamp, hand_pose(stamp - STEP_NS // 2, position)))
        names, positions, velocities = bad[k][1](q, v) if k in bad else (HUMAN_ARM_JOINTS, q, v)
        if k == 20:
            velocities = ()  # no velocities: the Kalman filter's (velocity_source auto)
        message_stamp = START_NS + STEP_NS if k == 15 else stamp  # time going backwards (0.14 s)
        if 100 <= k < 105:
            message_stamp = Y2038 + k  # five stamped in the future: refused, never locking
        if k == 110:  # the source restarts 30 s back (its hand pose too): a new stream, decoded
            message_stamp = stamp - 30 * SECOND
            messages.append(('/human/hand_pose', stamp, hand_pose(message_stamp, arm.hand_position(q))))
        message = joint_state(message_stamp, names, positions, velocities)
        messages.append(('/human/joint_states', stamp, message))
        if k == 30:  # a BEGIN (collecting), the END of another point (refused), another HMI's (ignored)
            for hmi, phase, event, index in (('ikns', 'point', 0, 3), ('ikns', 'point', 1, 4),
                                             ('ekns', 'max_dorsiflexion', 0, 0)):
                messages.append(('/srl/calibration/phase', stamp, marker(stamp, hmi, phase, event, index)))
    return messages


def test_ikns_with_every_refused_input_live_equals_offline(replay, arm, calibration_file):
    def path(t):
        return sim.BOX_CENTRE + np.array([0.03 * np.sin(0.8 * t), 0.04 * np.sin(0.5 * t), 0.0])

    trial = sim.simulate_trial(arm, path, lambda t: 0.35 * np.sin(2 * np.pi * 0.5 * t), 1.2)
    messages = ikns_refusals(arm, trial)
    parameters = {'calibration_file': calibration_file, 'use_hand_pose': True, 'output_mapping': 'velocity'}
    core = IknsCore(STORE, **parameters)
    assert '/human/hand_pose' in core.inputs  # use_hand_pose: offline reads the hand pose like the node
    offline = replay.offline(core, messages)
    live, node = replay.live(IknsNode, messages, **parameters)
    assert live == offline
    causes = {'non_finite', 'length', 'missing_joint', 'velocity_non_finite', 'velocity_length',
              'time_backwards', 'time_future', 'hand_pose_stale', 'hand_pose_non_finite'}
    assert set(core.rejected) == causes and core.rejected['time_future'] == 5
    assert causes | {'phase_markers', 'stale_input', 'time_jump'} <= set(node.diagnostics.tracker.total)
    # One command per joint state (a hold for each refused one) and one stale-input hold.
    joint_count = sum(topic == '/human/joint_states' for topic, _, _ in messages)
    assert len(offline) == joint_count + 1
    holds = [c for c in offline if not c[7]]
    # The first, bad[], time backwards, k = 49..69 without a hand pose, the stale gap (the NaN
    # pose is refused but the previous one is still fresh), the five stamped in 2038; the
    # joint state after the jump back and those after it decode.
    assert len(holds) == 1 + 5 + 1 + 21 + 1 + 5
    restarted = [c for c in offline if (c[0], c[1]) == divmod(START_NS + (110 + 39) * STEP_NS
                                                              - 30 * SECOND, SECOND)]
    assert len(restarted) == 1 and restarted[0][7]
    assert holds[0][:2] == (0, 0) and all(c[6] == (0.0,) and c[4] == ('velocity',) for c in holds)


def ekns_session():
    """Ten maximal dorsiflexions with markers (calibrated on the first sample after the last),
    then decoding with refused foot joint states and a stale gap."""
    messages, stamp = [], START_NS
    peaks = np.linspace(0.30, 0.39, 10)

    def foot(angle, names=('knee', 'ankle_dorsiflexion'), positions=None, message_stamp=None):
        values = [0.1, angle] if positions is None else positions
        message = joint_state(stamp if message_stamp is None else message_stamp, names, values)
        messages.append(('/human/foot_joint_states', stamp, message))

    for repetition, peak in enumerate(peaks):
        messages.append(('/srl/calibration/phase', stamp,
                         marker(stamp, 'ekns', 'max_dorsiflexion', 0, repetition=repetition)))
        for angle in peak * np.sin(np.linspace(0.0, np.pi, 11)):
            foot(angle)
            stamp += STEP_NS
        messages.append(('/srl/calibration/phase', stamp - STEP_NS,
                         marker(stamp - STEP_NS, 'ekns', 'max_dorsiflexion', 1, repetition=repetition)))
        stamp += 5 * STEP_NS
    for k in range(60):
        angle = 0.4 * np.sin(0.3 * k)
        if k == 10:
            foot(angle, positions=[0.1, np.nan])
        elif k == 11:
            foot(angle, names=('knee', 'ankle'))
        elif k == 12:
            foot(angle, positions=[0.1])
        elif k == 13:
            foot(angle, message_stamp=stamp - 5 * STEP_NS)  # before the last accepted: refused
        elif 20 <= k < 25:
            foot(angle, message_stamp=Y2038 + k)  # stamped in the future: refused, never locking
        elif k == 40:
            foot(angle, message_stamp=START_NS)  # 2.5 s back: the stream restarts, decoded
        else:
            foot(angle)
        stamp += STEP_NS if k != 30 else 50 * STEP_NS
    return messages


def test_ekns_calibration_and_refused_input_live_equals_offline(replay, tmp_path):
    messages = ekns_session()
    parameters = {'output_mapping': 'velocity', 'calibration_file': str(tmp_path / 'ekns.npz')}
    core = EknsCore(STORE, **parameters)
    offline = replay.offline(core, messages)
    live, node = replay.live(EknsNode, messages, **parameters)
    assert live == offline
    assert set(core.rejected) == {'non_finite', 'missing_joint', 'length', 'time_backwards', 'time_future'}
    assert 'time_jump' in node.diagnostics.tracker.total
    assert node.runner.calibration.mean_maximum == pytest.approx(core.runner.calibration.mean_maximum)
    assert (tmp_path / 'ekns.npz').is_file()  # the node saved its calibration; offline left files alone
    valid = [c[7] for c in offline]
    # Uncalibrated holds until the sample after the last END, then eq. 4 except the refused ones.
    # (the sample that triggers the calibration is still decoded uncalibrated: computed after it).
    assert not any(valid[:111]) and valid[111] and sum(not v for v in valid[111:]) == 4 + 5 + 1
    assert {c[3] for c in offline} == {'ekns'}
