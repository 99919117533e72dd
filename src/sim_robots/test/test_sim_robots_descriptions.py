"""The robots' URDFs against the simulators: Pinocchio parses them, their limits are the
parameters', and their forward kinematics (Pinocchio's, from the URDF) is the simulators'
closed-form end effector over a sweep of the joints."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from ament_index_python.packages import get_package_share_directory

from sim_robots.core.descriptions import (
    DEFAULT_URDFS,
    FINGER_JOINT,
    FINGER_TIP,
    XRA_END_EFFECTOR,
    XRA_JOINTS,
    locked_joints_urdf,
)
from sim_robots.core.runners import ExtraFingerRunner, PandaRunner, PlanarXraRunner
from sim_robots.offline import ROBOT_CORES, robot_description
from sim_robots.parameters import PANDA_MODE, extra_finger_specs, panda_specs, planar_xra_specs
from srl_common.parameters import resolve_parameters
from srl_common.robot_models import panda_arm_model

SOURCE_URDF = Path(__file__).resolve().parents[1] / 'urdf'
#: Non-default geometry and limits: the URDF must follow the parameters, not the defaults.
FINGER_CHANGES = {'finger_length': 0.07, 'max_speed': 3.0, 'frame_id': 'hand'}
XRA_CHANGES = {'rotation_span': 50.0, 'rotation_speed': 45.0, 'extension_range': 0.3, 'extension_speed': 0.05,
               'base_position': [0.12, -0.03, 0.04], 'reach_offset': 0.07, 'frame_id': 'torso'}


def finger_runner(**changes) -> ExtraFingerRunner:
    return ExtraFingerRunner(resolve_parameters(extra_finger_specs(), 'extra_finger', (), changes))


def xra_runner(**changes) -> PlanarXraRunner:
    return PlanarXraRunner(resolve_parameters(planar_xra_specs(), 'planar_xra', (), changes))


def model_of(urdf: str) -> pin.Model:
    return pin.buildModelFromXML(urdf)


def frame_pose(model: pin.Model, q: np.ndarray, frame: str) -> pin.SE3:
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    return pin.updateFramePlacement(model, data, model.getFrameId(frame))


def rotation_of(quaternion_xyzw: np.ndarray) -> np.ndarray:
    x, y, z, w = quaternion_xyzw
    return pin.Quaternion(w, x, y, z).toRotationMatrix()


# -------------------------------------------------------------------- parsing and limits
@pytest.mark.parametrize('name', sorted(DEFAULT_URDFS))
def test_the_shipped_urdfs_parse_and_are_the_builders_at_the_defaults(name):
    path = SOURCE_URDF / name
    model = pin.buildModelFromUrdf(str(path))
    assert model.nq == (1 if name.startswith('extra_finger') else 2)
    assert path.read_text() == DEFAULT_URDFS[name](), (
        f'{path} is stale: python tools/write_urdfs.py')
    # What the node publishes with its shipped parameter file is that same text.
    robot = name.removesuffix('.urdf')
    config = Path(get_package_share_directory('sim_robots')) / 'config' / f'{robot}.yaml'
    assert robot_description(robot, [str(config)]) == path.read_text()


def test_the_urdfs_are_installed_with_the_package():
    share = Path(get_package_share_directory('sim_robots')) / 'urdf'
    assert sorted(p.name for p in share.glob('*.urdf')) == sorted(DEFAULT_URDFS)


@pytest.mark.parametrize('changes', [{}, FINGER_CHANGES])
def test_the_finger_urdf_limits_are_the_finger_parameters(changes):
    runner = finger_runner(**changes)
    finger = runner.robot.parameters
    model = model_of(runner.description())
    assert [model.names[i] for i in range(1, model.njoints)] == [FINGER_JOINT] == list(runner.joint_names)
    # The closure range [0, 1] and speed (closure/s) of the simulator, in radians.
    np.testing.assert_allclose(model.lowerPositionLimit, runner.robot.lower * finger.max_flexion, atol=0)
    np.testing.assert_allclose(model.upperPositionLimit, runner.robot.upper * finger.max_flexion, atol=0)
    np.testing.assert_allclose(model.velocityLimit, runner.robot.max_speed * finger.max_flexion, rtol=1e-15)
    np.testing.assert_allclose(model.effortLimit, [finger.grip_stiffness * finger.finger_length], rtol=1e-15)
    assert model.frames[1].name == changes.get('frame_id', 'extra_finger_base')


@pytest.mark.parametrize('changes', [{}, XRA_CHANGES])
def test_the_xra_urdf_limits_are_the_xra_parameters(changes):
    runner = xra_runner(**changes)
    model = model_of(runner.description())
    assert tuple(model.names[i] for i in range(1, model.njoints)) == XRA_JOINTS == runner.joint_names
    np.testing.assert_allclose(model.lowerPositionLimit, runner.robot.lower, rtol=1e-15)
    np.testing.assert_allclose(model.upperPositionLimit, runner.robot.upper, rtol=1e-15)
    np.testing.assert_allclose(model.velocityLimit, runner.robot.max_speed, rtol=1e-15)
    if changes:   # the parameters in their own units: degrees and metres
        np.testing.assert_allclose(model.upperPositionLimit, [np.deg2rad(25.0), 0.3], rtol=1e-15)
        np.testing.assert_allclose(model.velocityLimit, [np.deg2rad(45.0), 0.05], rtol=1e-15)
    assert model.frames[1].name == changes.get('frame_id', 'chest')


# -------------------------------------------------------------------- forward kinematics
@pytest.mark.parametrize('changes', [{}, FINGER_CHANGES])
def test_the_finger_urdf_kinematics_is_the_simulators_fingertip(changes):
    runner = finger_runner(**changes)
    model = model_of(runner.description())
    for closure in np.linspace(0.0, 1.0, 41):
        runner.robot.closure = closure
        q = runner.joint_arrays()[0]          # the published joint position (rad)
        position, quaternion = runner.tool()  # the published end-effector pose
        pose = frame_pose(model, q, FINGER_TIP)
        np.testing.assert_allclose(pose.translation, position, atol=1e-9)
        np.testing.assert_allclose(pose.rotation, rotation_of(quaternion), atol=1e-9)
    # Hand check at closure 1: the 90 deg flexion puts the tip straight below the base.
    length = runner.robot.parameters.finger_length
    np.testing.assert_allclose(pose.translation, [0.0, 0.0, -length], atol=1e-12)


@pytest.mark.parametrize('changes', [{}, XRA_CHANGES])
def test_the_xra_urdf_kinematics_is_the_simulators_end_effector(changes):
    runner = xra_runner(**changes)
    xra = runner.robot
    model = model_of(runner.description())
    for theta in np.linspace(xra.lower[0], xra.upper[0], 13):
        for extension in np.linspace(0.0, xra.upper[1], 11):
            xra.position = np.array([theta, extension])
            q = runner.joint_arrays()[0]
            position, quaternion = runner.tool()
            pose = frame_pose(model, q, XRA_END_EFFECTOR)
            np.testing.assert_allclose(pose.translation, position, atol=1e-9)
            np.testing.assert_allclose(pose.rotation, rotation_of(quaternion), atol=1e-9)


def test_the_panda_description_is_the_simulated_arm():
    params = resolve_parameters([PANDA_MODE, *panda_specs('planar')], 'panda', (), {'mode': 'planar'})
    arm = panda_arm_model()
    description = PandaRunner(params, arm=arm).description()
    model = model_of(description)   # fingers fixed: the 7 arm joints only, no reduction needed
    assert tuple(model.names[i] for i in range(1, model.njoints)) == arm.joint_names
    for limit in ('lowerPositionLimit', 'upperPositionLimit', 'velocityLimit', 'effortLimit'):
        np.testing.assert_array_equal(getattr(model, limit), getattr(arm.model, limit))
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(arm.lower_position_limit, arm.upper_position_limit)
        a = frame_pose(model, q, arm.tool_frame)
        b = frame_pose(arm.model, q, arm.tool_frame)
        np.testing.assert_allclose(a.homogeneous, b.homogeneous, atol=1e-12)
    # Every link of the Panda's own URDF is still there (the meshes RViz draws).
    original = pin.buildModelFromUrdf(str(arm.urdf_path))
    assert {f.name for f in original.frames} == {f.name for f in model.frames}


def test_locking_a_joint_the_urdf_lacks_is_refused():
    with pytest.raises(ValueError, match='no joints'):
        locked_joints_urdf(DEFAULT_URDFS['planar_xra.urdf'](), ('xra_rotation', 'xra_lift'), 'note')


def test_robot_description_names_the_robots_and_refuses_bad_parameters():
    assert sorted(ROBOT_CORES) == ['extra_finger', 'panda', 'planar_xra']
    with pytest.raises(ValueError, match='the robots are'):
        robot_description('gripper')
    with pytest.raises(ValueError, match='finger_length'):
        robot_description('extra_finger', finger_length=-1.0)
