"""srl_common.robot_models: the Panda arm reduced to its 7 joints with the URDF's limits, from
the description shipped in the package, checked against example-robot-data's own file."""

import re
import sysconfig
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from srl_common import robot_models
from srl_common.robot_models import (
    PANDA_ARM_JOINTS,
    RobotModelNotFound,
    panda_arm_model,
    panda_urdf_path,
    robot_description_dir,
)

#: example-robot-data's own Panda, where the wheel route (requirements.txt) installed it.
ORIGINAL = (Path(sysconfig.get_paths()['purelib']) / 'cmeel.prefix' / 'share' / 'example-robot-data'
            / 'robots' / 'panda_description' / 'urdf' / 'panda.urdf')
needs_original = pytest.mark.skipif(not ORIGINAL.is_file(), reason='example-robot-data is not installed '
                                    '(apt route): nothing to compare the shipped copy with')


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


def test_missing_description_is_refused_clearly(monkeypatch):
    monkeypatch.setattr(robot_models, 'PANDA_URDF', Path('robots/nothing/here.urdf'))
    with pytest.raises(RobotModelNotFound, match='build the workspace'):
        panda_urdf_path()


@needs_original
def test_the_shipped_urdf_is_example_robot_datas_but_for_its_mesh_files():
    shipped = panda_urdf_path().read_text()
    # Undo the stated change (the header comment, the mesh filenames): the rest is identical.
    restored = re.sub(r'<!-- Modified by the SRL control workspace.*?-->\n', '', shipped, flags=re.S)
    original = ORIGINAL.read_text()
    mesh = re.compile(r'filename="package://[^"]*/meshes/(?:visual|collision)/\w+\.(?:dae|stl)"')
    assert mesh.sub('MESH', restored) == mesh.sub('MESH', original)
    assert restored != shipped and 'Apache-2.0' in shipped[:600]


@needs_original
def test_the_shipped_model_equals_the_model_of_example_robot_datas_file():
    ours, theirs = pin.buildModelFromUrdf(str(panda_urdf_path())), pin.buildModelFromUrdf(str(ORIGINAL))
    assert list(ours.names) == list(theirs.names) and ours.nq == theirs.nq == 9
    for name in ('lowerPositionLimit', 'upperPositionLimit', 'velocityLimit', 'effortLimit'):
        np.testing.assert_array_equal(getattr(ours, name), getattr(theirs, name))
    for a, b in zip(ours.jointPlacements, theirs.jointPlacements, strict=True):
        assert a.isApprox(b, 0.0)
    for a, b in zip(ours.inertias, theirs.inertias, strict=True):
        assert a.isApprox(b, 0.0)
    assert [f.name for f in ours.frames] == [f.name for f in theirs.frames]


def test_every_mesh_of_the_urdf_is_shipped_and_the_licence_with_it():
    root = robot_description_dir()
    meshes = [m.get('filename') for m in ET.parse(panda_urdf_path()).getroot().iter('mesh')]
    assert len(meshes) == 20  # a visual and a collision mesh per link, the fingers visual only
    for uri in meshes:
        package, _, path = uri.removeprefix('package://').partition('/')
        assert package == 'srl_common' and (root / path).is_file(), uri
    licence = (root / 'robots' / 'panda_description' / 'LICENSE').read_text()
    assert 'Apache License' in licence and 'Version 2.0' in licence


def test_the_installed_share_directory_holds_the_description():
    from ament_index_python.packages import get_package_share_directory

    share = Path(get_package_share_directory('srl_common'))
    assert (share / 'robots' / 'panda_description' / 'urdf' / 'panda.urdf').is_file()
    assert robot_description_dir() == share  # package:// resolves where the model is read
