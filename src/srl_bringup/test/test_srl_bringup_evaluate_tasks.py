"""evaluate: UR outcomes (gaze/breath) and EMG reaching score on constructed output bags."""

import json
import subprocess
import sys

import numpy as np
import pytest

from srl_bringup.evaluation.tasks import evaluate_emg_reaching, evaluate_ur
from srl_bringup.subjects import START_NS
from srl_common.bag_types import srl_typestore
from srl_common.bags import BagError, MessageFactory, SessionBag, write_bag

STORE = srl_typestore()
MAKE = MessageFactory(STORE)
T = STORE.types


def point(time_ns, xyz):
    xyz_point = T['geometry_msgs/msg/Point'](x=xyz[0], y=xyz[1], z=xyz[2])
    return T['geometry_msgs/msg/PointStamped'](header=MAKE.header(time_ns, 'chest'), point=xyz_point)


def pose(time_ns, xyz):
    xyz_pose = T['geometry_msgs/msg/Pose'](
        position=T['geometry_msgs/msg/Point'](x=xyz[0], y=xyz[1], z=xyz[2]),
        orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0))
    return T['geometry_msgs/msg/PoseStamped'](header=MAKE.header(time_ns, 'chest'), pose=xyz_pose)


def command(time_ns, values, valid=True):
    return T['srl_interfaces/msg/SrlCommand'](
        header=MAKE.header(time_ns), source='emg', dof_names=['dof1', 'dof2'],
        dof_modes=np.array([1, 1], dtype=np.uint8), values=np.asarray(values, dtype=np.float64), valid=valid,
        confidence=np.float32(1.0), has_target=False, target_id='',
        target=T['geometry_msgs/msg/Point'](x=0.0, y=0.0, z=0.0))


def ur_bag(path):
    """Trial 0: straight to the target in 2 s, stops inside (success at 2.0 + 0.5 s); trial 1:
    never moves (NE); trial 2: passes through the target and stops 10 cm beyond it (WE)."""
    rest, target = np.array([0.2, 0.0, 0.0]), np.array([0.4, 0.0, 0.0])
    messages = []
    for k in range(3):
        begin = START_NS + k * 10 * 10**9
        messages.append(('/ur/target', 'geometry_msgs/msg/PointStamped', begin, point(begin, target)))
        for i in range(1000):  # 100 Hz for 10 s
            s = i / 100
            if k == 0:
                xyz = rest + (target - rest) * min(s / 2.0, 1.0)
            elif k == 1:
                xyz = rest
            else:
                xyz = rest + (target + np.array([0.1, 0, 0]) - rest) * min(s / 3.0, 1.0)
            stamp = begin + i * 10**7 + 1
            messages.append(('/planar_xra/end_effector', 'geometry_msgs/msg/PoseStamped', stamp,
                             pose(stamp, xyz)))
    write_bag(path, messages, STORE)
    return path


def test_ur_outcomes_and_success_rate_of_a_constructed_output(tmp_path):
    report = evaluate_ur(ur_bag(tmp_path / 'ur'), tmp_path / 'eval')
    outcomes = [t['outcome'] for t in report['trials']]
    assert outcomes == ['success', 'NE', 'WE']
    # Inside the 5 cm sphere from 0.2 - 0.05 / 0.2 * 2 s = 1.5 s but still moving at 10 cm/s;
    # stopped (<= 1 cm/s) from 2.0 s, so the 500 ms hold completes at 2.5 s.
    assert report['trials'][0]['execution_time_s'] == pytest.approx(2.5, abs=0.011)
    summary = json.loads((tmp_path / 'eval' / 'ur.json').read_text())['summary']
    assert summary['success_rate'] == pytest.approx(1 / 3)
    assert summary['breakdown'] == {'success': 1, 'NE': 1, 'TE': 0, 'WE': 1}
    assert (tmp_path / 'eval' / 'ur.png').stat().st_size > 10_000


def breathing_state(time_ns, state, calibrated=True):
    return T['srl_interfaces/msg/BreathingState'](
        header=MAKE.header(time_ns), filtered_signal=0.0, upper_threshold=1.0, lower_threshold=-1.0,
        state=state, calibrated=calibrated, breathing_rate=15.0, tidal_amplitude=1.0, quality=0)


def manoeuvre(time_ns, phase, index, event):
    return T['srl_interfaces/msg/CalibrationPhase'](
        header=MAKE.header(time_ns), hmi='gaze_breath', phase=phase, index=index, repetition=0, event=event)


def test_ur_reports_false_activations_detection_and_latency_against_the_ground_truth(tmp_path):
    """States at 16 Hz: uncalibrated for 2 s; an expansion asked at 5 s, FORWARD from 5.5 s; a
    contraction asked at 12 s, never given; FORWARD at 20 s for 0.25 s that nobody asked for."""
    bag = ur_bag(tmp_path / 'ur')
    messages = []
    for i in range(30 * 16):
        seconds = i / 16
        state = 1 if 5.5 <= seconds < 7.0 or 20.0 <= seconds < 20.25 else 0
        stamp = START_NS + round(seconds * 1e9)
        messages.append(('/breath/state', 'srl_interfaces/msg/BreathingState', stamp,
                         breathing_state(stamp, state, seconds >= 2.0)))
    for phase, index, begin, end in (('expansion', 0, 5.0, 7.5), ('contraction', 0, 12.0, 14.0)):
        for seconds, event in ((begin, 0), (end, 1)):
            stamp = START_NS + round(seconds * 1e9)
            messages.append(('/subject/manoeuvre', 'srl_interfaces/msg/CalibrationPhase', stamp,
                             manoeuvre(stamp, phase, index, event)))
    write_bag(tmp_path / 'truth', messages, STORE)
    with SessionBag(bag) as source:
        copied = [(t.name, t.msgtype) for t in source.topics]
        rows = [(topic, dict(copied)[topic], time_ns, msg) for topic, time_ns, msg in source.messages()]
    write_bag(tmp_path / 'both', sorted(rows + messages, key=lambda m: m[2]), STORE)
    summary = evaluate_ur(tmp_path / 'both', tmp_path / 'eval')['summary']
    assert summary['breakdown'] == {'success': 1, 'NE': 1, 'TE': 0, 'WE': 1}  # as without the truth
    breathing = summary['breathing']
    assert breathing['manoeuvres'] == {
        'expansion': {'intended': 1, 'detected': 1, 'median_latency_s': 0.5},
        'contraction': {'intended': 1, 'detected': 0, 'median_latency_s': None}}
    assert breathing['false_activations'] == 1
    assert breathing['max_false_travel_m'] == pytest.approx(0.25 * 0.085)
    assert breathing['scored_min'] == pytest.approx((30.0 - 1 / 16 - 2.0) / 60)
    # Without the ground truth there is nothing to score the breathing against.
    assert 'breathing' not in evaluate_ur(bag, tmp_path / 'eval2')['summary']


def test_emg_reaching_score_and_normalised_time_of_a_constructed_output(tmp_path):
    """Velocity 1 along dof1 (cursor 0.5 units/s at 100 Hz) reaches target 0 at x = 0.5025
    (radius 0.1) on sample 80: t = 0.80 s from d = 0.4975 (the cursor's first sample);
    eq. 6.9: 0.80 / (2.0 * 0.4975). Then the commands stop: target 1 is never reached."""
    later = START_NS + 2 * 10**9
    messages = [('/emg/reach/target', 'geometry_msgs/msg/PointStamped', START_NS,
                 point(START_NS, (0.5025, 0.0, 0.0))),
                ('/emg/reach/target', 'geometry_msgs/msg/PointStamped', later, point(later, (0.0, 0.6, 0.0)))]
    for i in range(500):
        stamp = START_NS + i * 10**7
        velocity = (1.0, 0.0) if i < 120 else (0.0, 0.0)
        messages.append(('/srl/command', 'srl_interfaces/msg/SrlCommand', stamp, command(stamp, velocity)))
    write_bag(tmp_path / 'emg', messages, STORE)
    summary = evaluate_emg_reaching(tmp_path / 'emg', tmp_path / 'eval')['summary']
    assert summary['score'] == 1 and summary['targets'] == 2
    # Stamps in s since 1970 as float64: 1e-6 s resolution.
    assert summary['mean_trial_time_s'] == pytest.approx(0.80, abs=1e-6)
    assert summary['normalised_trial_time'] == pytest.approx(0.80 / (2.0 * 0.4975), rel=1e-5)
    assert (tmp_path / 'eval' / 'emg_reaching.png').exists()


def test_evaluate_refuses_a_bag_missing_the_task_topics(tmp_path):
    write_bag(tmp_path / 'b', [('/srl/command', 'srl_interfaces/msg/SrlCommand', START_NS,
                                command(START_NS, (0.0, 0.0)))], STORE)
    with pytest.raises(BagError, match='/ur/target'):
        evaluate_ur(tmp_path / 'b', tmp_path / 'eval')
    result = subprocess.run([sys.executable, '-m', 'srl_bringup', 'evaluate', str(tmp_path / 'b'),
                             '--task', 'emg'], capture_output=True, text=True, timeout=300)
    assert result.returncode == 1 and 'Traceback' not in result.stderr
    assert '/emg/reach/target' in result.stderr
