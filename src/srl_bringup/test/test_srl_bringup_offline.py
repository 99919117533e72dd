"""The generator and the offline cores: the Panda reaches the targets, the feedback follows."""

import numpy as np
import pytest

from srl_bringup.subjects.vipro import (
    AREA_X,
    AREA_Z,
    CENTRE,
    PANDA_OPTIONS,
    PlanarIk,
    generate_vipro_session,
    grid_targets,
    virtual_session,
)
from srl_common.bags import SessionBag
from srl_common.commands import CommandOutput
from srl_common.offline import registered_cores, run_offline


def test_the_20_targets_are_equally_spaced_over_the_30_by_50_cm_area():
    targets = grid_targets()
    assert targets.shape == (20, 2)
    xs, zs = np.unique(targets[:, 0]), np.unique(targets[:, 1])
    # 4 columns of 7.5 cm cells across 30 cm, 5 rows of 10 cm cells across 50 cm: cell centres.
    np.testing.assert_allclose(xs, AREA_X[0] + 0.0375 + 0.075 * np.arange(4), atol=1e-12)
    np.testing.assert_allclose(zs, AREA_Z[0] + 0.05 + 0.1 * np.arange(5), atol=1e-12)
    distances = np.linalg.norm(targets[:, None] - targets[None], axis=2) + np.diag(np.full(20, np.inf))
    gaps = distances.min(axis=1)
    np.testing.assert_allclose(gaps, 0.075, atol=1e-12)  # every target's nearest neighbour
    np.testing.assert_allclose(targets.mean(axis=0), CENTRE, atol=1e-12)  # symmetric about the start


def test_virtual_session_holds_both_blocks_of_the_test_phase_deterministically():
    a, b = virtual_session(seed=3), virtual_session(seed=3)
    assert [t.condition for t in a.trials] == [t.condition for t in b.trials]
    np.testing.assert_array_equal(a.trial_targets, b.trial_targets)
    assert len(a.trials) == 50 and {t.block for t in a.trials} == {0, 1}
    targets = {tuple(t) for t in grid_targets()}
    for block in (0, 1):
        trials = [t for t in a.trials if t.block == block]
        assert len({t.encoding for t in trials}) == 1 and sum(t.catch for t in trials) == 5
        informative = sorted(tuple(t.target) for t in trials if not t.catch)
        assert informative == sorted(targets)  # each target once per block
        assert all(tuple(t.target) in targets for t in trials if t.catch)
    assert {a.trials[0].encoding, a.trials[-1].encoding} == {'kinematic', 'dynamic'}
    assert [t.condition for t in virtual_session(seed=4).trials] != [t.condition for t in a.trials]
    ik = PlanarIk()
    np.testing.assert_allclose(ik.position(a.centre_joints), CENTRE, atol=1e-9)
    commands = np.array([t.command for t in a.trials])
    assert ((commands >= 0) & (commands <= 1)).all()


@pytest.fixture(scope='module')
def session(tmp_path_factory):
    path = tmp_path_factory.mktemp('gen') / 'vipro'
    generate_vipro_session(path, seed=1, trials=2)
    return path


def end_effector_and_targets(path):
    poses, targets = [], []
    with SessionBag(path, topics=['/panda/end_effector', '/vipro/target']) as bag:
        for topic, time_ns, msg in bag.messages():
            if topic == '/vipro/target':
                targets.append((time_ns, msg.point.x, msg.point.z))
            else:
                poses.append((time_ns, msg.pose.position.x, msg.pose.position.z))
    return np.array(poses), np.array(targets)


def test_the_panda_core_reaches_each_target_in_its_minimum_jerk_move(session):
    poses, targets = end_effector_and_targets(session)
    for begin, x, z in targets:
        # 4 s move plus the command's first period; the tool is then at the target.
        after = poses[(poses[:, 0] >= begin + 4.3e9) & (poses[:, 0] <= begin + 4.5e9)]
        assert after.size, 'no pose after the move'
        np.testing.assert_allclose(after[:, 1:], np.tile([x, z], (len(after), 1)), atol=2e-3)
        halfway = poses[np.argmin(np.abs(poses[:, 0] - (begin + 2.1e9)))]
        # Minimum jerk is half-way at half time (plus the first command's delay).
        progress = np.linalg.norm(halfway[1:] - CENTRE) / np.linalg.norm(np.array([x, z]) - CENTRE)
        assert 0.3 < progress < 0.7


def test_offline_feedback_over_the_session_encodes_the_task_plane(session, tmp_path):
    assert {'panda', 'feedback'} <= set(registered_cores())
    options = {
        'feedback': {
            'kinematic.axes': ['x', 'z'],
            'kinematic.minimum': [0.35, 0.15],
            'kinematic.centre': [0.5, 0.4],
            'kinematic.maximum': [0.65, 0.65],
        }
    }
    result = run_offline(session, tmp_path / 'out', ['feedback'], options)
    assert result.output_counts['/feedback/vibrotactile'] >= 0.99 * result.duration_s * 100
    duty = []
    with SessionBag(tmp_path / 'out', topics=['/feedback/vibrotactile', '/panda/end_effector']) as bag:
        last_pose = None
        for topic, _, msg in bag.messages():
            if topic == '/panda/end_effector':
                last_pose = (msg.pose.position.x, msg.pose.position.z)
            elif last_pose is not None:
                duty.append((*last_pose, *np.asarray(msg.duty_cycles)))
    duty = np.array(duty)
    # Motor 1A (x above the centre) drives only while x > centre, 1B only below it.
    far = np.abs(duty[:, 0] - 0.5) > 0.03
    assert ((duty[far, 2] > 0) == (duty[far, 0] > 0.5)).mean() > 0.95
    assert ((duty[far, 3] > 0) == (duty[far, 0] < 0.5)).mean() > 0.95


def test_offline_panda_from_the_commands_matches_the_generated_robot_side(session, tmp_path):
    options = {
        'panda': {
            **PANDA_OPTIONS,
            'initial_positions': [float(v) for v in virtual_session(seed=1, trials=2).centre_joints],
        }
    }
    run_offline(session, tmp_path / 'again', ['panda'], options, copy_inputs=False)
    with SessionBag(tmp_path / 'again', topics=['/panda/end_effector']) as bag:
        again = np.array([(t, m.pose.position.x, m.pose.position.z) for _, t, m in bag.messages()])
    original, _ = end_effector_and_targets(session)
    np.testing.assert_array_equal(again, original)


def test_offline_extra_finger_closes_on_an_object_and_reports_the_grasp():
    from sim_robots.offline import ExtraFingerCore
    from srl_common.bag_types import srl_typestore
    from srl_common.bags import MessageFactory
    from srl_common.offline import run_cores

    typestore = srl_typestore()
    make, t = MessageFactory(typestore), typestore.types
    commands = []
    for i in range(100):  # 2 s at 50 Hz: close fully (position 1.0) for 1 s, then open (0.0)
        stamp = 10**9 + i * 20_000_000
        commands.append(
            (
                '/srl/command',
                stamp,
                t['srl_interfaces/msg/SrlCommand'](
                    header=make.header(stamp),
                    source='ikns',
                    dof_names=['closure'],
                    dof_modes=np.array([0], dtype=np.uint8),
                    values=np.array([1.0 if i < 50 else 0.0]),
                    valid=True,
                    confidence=np.float32(1.0),
                    has_target=False,
                    target_id='',
                    target=t['geometry_msgs/msg/Point'](x=0.0, y=0.0, z=0.0),
                ),
            )
        )
    finger = ExtraFingerCore(typestore, object_width=0.05)
    result = run_cores(commands, [finger], typestore, copy_inputs=False)
    states = [
        (time_ns, msg.position[0])
        for topic, _, time_ns, msg in result.messages
        if topic == '/extra_finger/joint_states'
    ]
    contacts = [
        (time_ns, msg.kind) for topic, _, time_ns, msg in result.messages if topic == '/extra_finger/contacts'
    ]
    closed = [q for time_ns, q in states if 0.8e9 < time_ns - 10**9 < 1.0e9]
    # The 5 cm object in the 10 cm aperture stops the closure at 0.5: flexion 0.5 pi/2 rad.
    np.testing.assert_allclose(closed, 0.5 * np.pi / 2, atol=1e-6)
    assert [kind for _, kind in contacts] == [0, 1]  # grasp made, then broken on opening
    assert contacts[0][0] < 10**9 + 0.5e9 and contacts[1][0] >= 10**9 + 1.0e9  # after the open command


def test_the_generator_writes_byte_identical_bags_for_the_same_seed(tmp_path):
    for folder in ('a', 'b'):
        generate_vipro_session(tmp_path / folder / 'session', seed=5, trials=1)
    first, second = (next((tmp_path / f / 'session').glob('*.mcap')).read_bytes() for f in ('a', 'b'))
    assert first == second


def test_offline_planar_xra_extends_to_the_command_and_touches_its_target():
    from sim_robots.offline import PlanarXraCore
    from srl_common.bag_types import srl_typestore
    from srl_common.bags import MessageFactory
    from srl_common.offline import run_cores

    typestore = srl_typestore()
    make, t = MessageFactory(typestore), typestore.types
    commands = []
    for i in range(60):  # 3 s at 20 Hz: centre rotation, extension 0.375 of 0.40 m = 0.15 m
        stamp = 10**9 + i * 50_000_000
        commands.append(
            (
                '/srl/command',
                stamp,
                t['srl_interfaces/msg/SrlCommand'](
                    header=make.header(stamp),
                    source='gaze_breath',
                    dof_names=['rotation', 'extension'],
                    dof_modes=np.array([0, 0], dtype=np.uint8),
                    values=np.array([0.5, 0.375]),
                    valid=True,
                    confidence=np.float32(1.0),
                    has_target=True,
                    target_id='cup',
                    target=t['geometry_msgs/msg/Point'](x=0.30, y=0.0, z=0.0),
                ),
            )
        )
    result = run_cores(commands, [PlanarXraCore(typestore)], typestore, copy_inputs=False)
    extension = [m.position[1] for topic, _, _, m in result.messages if topic == '/planar_xra/joint_states']
    # 0.15 m at <= 8.5 cm/s settles within 2.5 s, on the 4 mm grid.
    assert abs(extension[-1] - 0.15) <= 0.002 + 1e-9
    assert max(np.diff(extension)) <= 0.085 * 0.01 + 0.004 + 1e-9
    contacts = [
        (time_ns, m.kind, m.object_id)
        for topic, _, time_ns, m in result.messages
        if topic == '/planar_xra/contacts'
    ]
    # The end effector (base 0.10 + offset 0.05 + extension) enters the 5 cm sphere at 0.30 m
    # when the extension passes 0.10 m, after about 0.10 / 0.085 = 1.2 s.
    assert [(kind, name) for _, kind, name in contacts] == [(0, 'cup')]
    assert 1.0 < (contacts[0][0] - 10**9) * 1e-9 < 1.5


@pytest.mark.parametrize('robot', ['extra_finger', 'planar_xra', 'panda'])
def test_offline_robot_cores_write_the_description_and_markers_the_node_publishes(robot):
    from sim_robots.offline import ROBOT_CORES, robot_description
    from srl_common.bag_types import srl_typestore
    from srl_common.bags import MessageFactory
    from srl_common.offline import run_cores

    typestore = srl_typestore()
    make = MessageFactory(typestore)
    dof = {'extra_finger': 'closure', 'planar_xra': 'extension', 'panda': 'velocity'}[robot]
    commands = []
    for i in range(40):  # 2 s at 20 Hz, half way along the axis
        stamp = 10**9 + i * 50_000_000
        commands.append(('/srl/command', stamp, make.command(CommandOutput.make(
            stamp, 'test', [dof], [0], [0.5], True))))
    core = ROBOT_CORES[robot](typestore, marker_rate=5.0)
    result = run_cores(commands, [core], typestore, copy_inputs=False)
    descriptions = [(t, m.data) for topic, _, t, m in result.messages
                    if topic == f'/{robot}/robot_description']
    # Once, at the first tick (where the node publishes it on activation), the node's text.
    assert descriptions == [(10**9, robot_description(robot, marker_rate=5.0))]
    markers = [(t, m) for topic, _, t, m in result.messages if topic == f'/{robot}/markers']
    poses = {t: m for topic, _, t, m in result.messages if topic == f'/{robot}/end_effector'}
    times = np.array([t for t, _ in markers])
    # Every 0.2 s of bag time from the second tick on (the first only starts the timing).
    np.testing.assert_array_equal(np.diff(times), 200_000_000)
    assert len(markers) >= 9
    tool = {'extra_finger': ('extra_finger', 1), 'planar_xra': ('planar_xra', 2),
            'panda': ('panda', 1)}[robot]
    for t, array in markers:
        drawn = {(m.ns, m.id): m for m in array.markers}[tool].pose.position
        pose = poses[t].pose.position
        assert (drawn.x, drawn.y, drawn.z) == (pose.x, pose.y, pose.z)
