"""Robot models shared by the simulators and the feedback encoders (no rclpy).

The Franka Panda's URDF (from ``example-robot-data``, Apache-2.0, with its licence) is shipped
in this package (``robots/panda_description/``, installed to ``share/srl_common``), so the
apt route, where no rosdistro has example-robot-data, and the wheel route load the same file.
It has 9 joints (7 arm joints and two finger joints); ``panda_arm_model`` locks the fingers
and returns the 7-joint arm as a Pinocchio model with the URDF's position, velocity and
effort limits.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

PACKAGE = 'srl_common'
#: The Panda description inside this package's share directory (and its source tree).
PANDA_URDF = Path('robots/panda_description/urdf/panda.urdf')
PANDA_ARM_JOINTS = tuple(f'panda_joint{i}' for i in range(1, 8))
PANDA_FINGER_JOINTS = ('panda_finger_joint1', 'panda_finger_joint2')
#: Tool frame at the centre between the fingertips.
PANDA_TCP_FRAME = 'panda_hand_tcp'


class RobotModelNotFound(RuntimeError):
    """The robot description files could not be located."""


def robot_description_dir() -> Path:
    """The directory ``package://srl_common/`` names: the installed share directory (ament
    index) where the workspace is built and sourced, else this package's source tree."""
    candidates = []
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory(PACKAGE)))
    except (ImportError, LookupError):
        pass
    candidates.append(Path(__file__).resolve().parents[1])
    for candidate in candidates:
        if (candidate / PANDA_URDF).is_file():
            return candidate
    raise RobotModelNotFound(
        f'cannot find {PANDA_URDF} (looked in ' + ', '.join(map(str, candidates)) +
        '): build the workspace (make setup, or colcon build) and source install/setup.bash')


def panda_urdf_path() -> Path:
    """The Panda's URDF file (its meshes are ``package://srl_common/...`` URIs)."""
    return robot_description_dir() / PANDA_URDF


@dataclass(frozen=True)
class ArmModel:
    """A fixed-base arm: Pinocchio model plus the names and limits a simulator needs (SI)."""

    model: pin.Model
    joint_names: tuple[str, ...]
    tool_frame: str
    #: The URDF the model was built from (what the robot node publishes as its description).
    urdf_path: Path | None = None

    @property
    def lower_position_limit(self) -> np.ndarray:
        return self.model.lowerPositionLimit.copy()

    @property
    def upper_position_limit(self) -> np.ndarray:
        return self.model.upperPositionLimit.copy()

    @property
    def velocity_limit(self) -> np.ndarray:
        return self.model.velocityLimit.copy()

    @property
    def effort_limit(self) -> np.ndarray:
        return self.model.effortLimit.copy()

    @property
    def tool_frame_id(self) -> int:
        return self.model.getFrameId(self.tool_frame)


def panda_arm_model() -> ArmModel:
    """The Panda's 7 arm joints (fingers locked at 0), with the URDF's limits."""
    path = panda_urdf_path()
    full = pin.buildModelFromUrdf(str(path))
    locked = [full.getJointId(name) for name in PANDA_FINGER_JOINTS]
    arm = pin.buildReducedModel(full, locked, pin.neutral(full))
    names = tuple(arm.names[i] for i in range(1, arm.njoints))
    if names != PANDA_ARM_JOINTS:
        raise RobotModelNotFound(f'unexpected Panda joints {names} in the URDF')
    return ArmModel(arm, names, PANDA_TCP_FRAME, path)
