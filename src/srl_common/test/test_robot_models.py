"""srl_common.robot_models: the Panda arm reduced to its 7 joints with the URDF's limits."""

import numpy as np
import pinocchio as pin
import pytest

from srl_common.robot_models import (
    PANDA_ARM_JOINTS,
    ROBOT_DATA_ENV,
    RobotModelNotFound,
    example_robot_data_dir,
    panda_arm_model,
)


def test_panda_arm_has_seven_joints_and_urdf_limits():
    arm = panda_arm_model()
    assert arm.joint_names == PANDA_ARM_JOINTS and arm.model.nq == 7
    np.testing.assert_allclose(arm.upper_position_limit[[0, 3]], [2.8973, -0.0698])
    np.testing.assert_allclose(arm.effort_limit, [87] * 4 + [12] * 3)
    np.testing.assert_allclose(arm.velocity_limit[:4], 2.175)


def test_gravity_torques_at_home_are_plausible():
    arm = panda_arm_model()
    data = arm.model.createData()
    q = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
    tau = pin.computeGeneralizedGravity(arm.model, data, q)
    assert abs(tau[0]) < 1e-9            # the base axis is vertical: no gravity torque
    assert 1.0 < abs(tau[1]) < arm.effort_limit[1]
    pin.framesForwardKinematics(arm.model, data, q)
    tcp = data.oMf[arm.tool_frame_id].translation
    assert 0.2 < tcp[0] < 0.7 and 0.2 < tcp[2] < 0.8


def test_missing_description_is_refused_clearly(tmp_path, monkeypatch):
    monkeypatch.setenv(ROBOT_DATA_ENV, str(tmp_path))
    assert example_robot_data_dir() != tmp_path
    monkeypatch.setattr('sysconfig.get_paths', lambda: {'purelib': str(tmp_path)})
    monkeypatch.setattr('ament_index_python.packages.get_package_share_directory',
                        lambda name: str(tmp_path))
    with pytest.raises(RobotModelNotFound, match='set EXAMPLE_ROBOT_DATA_DIR'):
        example_robot_data_dir()
