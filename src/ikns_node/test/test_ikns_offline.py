"""ikns_calibrate: the calibration recomputed from a recorded session equals the live one."""

import numpy as np
import pytest

from ikns_node.core import simulation as sim
from ikns_node.core.arm_model import HUMAN_ARM_JOINTS, HumanArmModel
from ikns_node.core.calibration import calibrate
from ikns_node.core.calibration_io import load_ekns, load_ikns
from ikns_node.offline_calibration import main
from srl_common.bag_types import open_bag_writer, srl_typestore

START_NS = 2_000_000_000_000


def _time(store, stamp_ns):
    stamp_ns = int(stamp_ns)
    return store.types['builtin_interfaces/msg/Time'](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)


def _header(store, stamp_ns):
    return store.types['std_msgs/msg/Header'](stamp=_time(store, stamp_ns), frame_id='')


def _write_session(path, samples, markers, topic):
    """A bag of JointState ``samples`` (stamp_ns, names, positions, velocities) and phase
    ``markers`` (stamp_ns, hmi, phase, event, index, repetition), stamped as recorded."""
    store = srl_typestore()
    joint_state = store.types['sensor_msgs/msg/JointState']
    phase = store.types['srl_interfaces/msg/CalibrationPhase']
    records = []
    for stamp, names, positions, velocities in samples:
        msg = joint_state(header=_header(store, stamp), name=list(names),
                          position=np.asarray(positions, float), velocity=np.asarray(velocities, float),
                          effort=np.empty(0))
        records.append((stamp, topic, 'sensor_msgs/msg/JointState', msg))
    for stamp, hmi, name, event, index, repetition in markers:
        msg = phase(header=_header(store, stamp), hmi=hmi, phase=name, index=index,
                    repetition=repetition, event=event)
        records.append((stamp, '/srl/calibration/phase', 'srl_interfaces/msg/CalibrationPhase', msg))
    records.sort(key=lambda record: record[0])
    with open_bag_writer(path) as writer:
        connections = {}
        for stamp, name, msgtype, msg in records:
            if name not in connections:
                connections[name] = writer.add_connection(name, msgtype, typestore=store)
            writer.write(connections[name], int(stamp), store.serialize_cdr(msg, msgtype))


@pytest.fixture(scope='module')
def recording():
    return sim.simulate_calibration(HumanArmModel(), duration=1.0, seed=8)


def test_ikns_calibration_from_a_bag_matches_the_direct_computation(tmp_path, recording):
    samples, markers = [], []
    for row in range(len(recording.time)):
        samples.append((START_NS + row * 10**7, HUMAN_ARM_JOINTS, recording.positions[row],
                        recording.velocities[row]))
    for point in range(10):
        rows = np.flatnonzero(recording.point == point)
        # The first sample of each point is left outside its phase: labelling must drop it.
        markers.append((START_NS + (rows[0] + 1) * 10**7, 'ikns', 'point', 0, point, 0))
        markers.append((START_NS + rows[-1] * 10**7, 'ikns', 'point', 1, point, 0))
    bag = tmp_path / 'session'
    _write_session(bag, samples, markers, '/human/joint_states')
    output = tmp_path / 'ikns.npz'
    assert main([str(bag), str(output)]) == 0
    offline = load_ikns(output, HUMAN_ARM_JOINTS)
    inside = np.ones(len(recording.time), bool)
    inside[[np.flatnonzero(recording.point == p)[0] for p in range(10)]] = False
    # The tool takes hand positions from the arm model's kinematics, as the node does.
    arm = HumanArmModel()
    hand = np.array([arm.hand_position(q) for q in recording.positions[inside]])
    direct = calibrate(recording.positions[inside], recording.velocities[inside], hand, HUMAN_ARM_JOINTS)
    assert np.allclose(offline.centroids, direct.centroids)
    assert np.allclose(offline.null_space_direction, direct.null_space_direction)
    assert np.allclose(offline.minimum, direct.minimum) and np.allclose(offline.maximum, direct.maximum)
    assert offline.source == 'session' and offline.sample_count.sum() == inside.sum()


def test_ekns_calibration_from_a_bag_and_a_clear_refusal(tmp_path, capsys):
    samples, markers = [], []
    stamp = START_NS
    peaks = np.linspace(0.2, 0.3, 10)
    for repetition, peak in enumerate(peaks):
        markers.append((stamp, 'ekns', 'max_dorsiflexion', 0, 0, repetition))
        for angle in peak * np.sin(np.linspace(0, np.pi, 21)):
            samples.append((stamp, ['ankle_dorsiflexion'], [angle], []))
            stamp += 10**7
        markers.append((stamp - 10**7, 'ekns', 'max_dorsiflexion', 1, 0, repetition))
        stamp += 10**8
    bag = tmp_path / 'foot'
    _write_session(bag, samples, markers, '/human/foot_joint_states')
    output = tmp_path / 'ekns.npz'
    assert main([str(bag), str(output), '--mode', 'ekns']) == 0
    assert load_ekns(output, 'ankle_dorsiflexion').mean_maximum == pytest.approx(peaks.mean())
    assert main([str(bag), str(tmp_path / 'x.npz'), '--mode', 'ekns', '--repetitions', '12']) == 2
    assert '12 are needed' in capsys.readouterr().err
    assert main([str(bag), str(tmp_path / 'y.npz')]) == 2
    assert 'has no /human/joint_states topic' in capsys.readouterr().err
    assert main([str(tmp_path / 'missing'), str(tmp_path / 'z.npz')]) == 2
    assert 'missing' in capsys.readouterr().err
