"""Parametric 7-DoF human arm (shoulder 3, elbow 1, forearm 1, wrist 2) as a Pinocchio model.

Frame of the model (``shoulder`` frame, fixed to the trunk at the shoulder centre): x
forward, y to the left, z up, metres. Zero posture: the arm hangs straight down along -z,
palm facing the body (medially), hand pointing down. Joints, in chain order (radians):

====================  ======  ==============================================  ===========
joint                 axis    positive rotation                               at
====================  ======  ==============================================  ===========
shoulder_flexion      -y      raises the hanging arm forwards                 shoulder
shoulder_abduction    -x      raises the arm sideways, away from the body     shoulder
shoulder_rotation     +z      internal rotation of the upper arm              shoulder
elbow_flexion         -y      bends the elbow (forearm comes forwards)        elbow
forearm_pronation     +z      pronation about the forearm's long axis         elbow
wrist_flexion         -y      palmar flexion                                  wrist
wrist_deviation       -x      radial/ulnar deviation                          wrist
====================  ======  ==============================================  ===========

Axes are in each joint's frame at the zero posture (the signs of "abduction" and
"deviation" are those of a right arm; a left arm mirrors them). The elbow sits
``upper_arm_length`` below the shoulder, the wrist ``forearm_length`` below the elbow and the
hand point (the hand marker) ``hand_length`` below the wrist. With the hand pose held fixed
the shoulder and wrist centres are fixed, so the one-dimensional null space of the 6x7
Jacobian is the elbow's swivel about the shoulder-wrist axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

HUMAN_ARM_JOINTS = ('shoulder_flexion', 'shoulder_abduction', 'shoulder_rotation', 'elbow_flexion',
                    'forearm_pronation', 'wrist_flexion', 'wrist_deviation')
_AXES = ((0, -1, 0), (-1, 0, 0), (0, 0, 1), (0, -1, 0), (0, 0, 1), (0, -1, 0), (-1, 0, 0))
HAND_FRAME = 'hand'
ELBOW_FRAME = 'elbow'
WRIST_FRAME = 'wrist'


@dataclass(frozen=True)
class ArmParameters:
    """Segment lengths of the human arm model, metres."""

    upper_arm_length: float = 0.30
    forearm_length: float = 0.27
    hand_length: float = 0.08

    def __post_init__(self) -> None:
        for name in ('upper_arm_length', 'forearm_length', 'hand_length'):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0.01 <= value <= 1.0):
                raise ValueError(f'{name} = {value} m: a human arm segment is between 0.01 and 1 m')

    def as_dict(self) -> dict[str, float]:
        return {'upper_arm_length': self.upper_arm_length, 'forearm_length': self.forearm_length,
                'hand_length': self.hand_length}


class HumanArmModel:
    """Hand pose and 6x7 Jacobian of the parametric arm (see the module docstring)."""

    def __init__(self, parameters: ArmParameters | None = None) -> None:
        self.parameters = parameters or ArmParameters()
        self.joint_names = HUMAN_ARM_JOINTS
        self.model = self._build(self.parameters)
        self.data = self.model.createData()
        self.hand_frame_id = self.model.getFrameId(HAND_FRAME)
        self.elbow_frame_id = self.model.getFrameId(ELBOW_FRAME)
        self.wrist_frame_id = self.model.getFrameId(WRIST_FRAME)

    @staticmethod
    def _build(parameters: ArmParameters) -> pin.Model:
        model = pin.Model()
        model.name = 'human_arm'
        offsets = {3: parameters.upper_arm_length, 5: parameters.forearm_length}
        parent = 0
        for index, (name, axis) in enumerate(zip(HUMAN_ARM_JOINTS, _AXES, strict=True)):
            placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, -offsets.get(index, 0.0)]))
            joint = pin.JointModelRevoluteUnaligned(np.array(axis, dtype=float))
            parent = model.addJoint(parent, joint, placement, name)
            # Kinematics only: a light body keeps the model valid for dynamics tools.
            model.appendBodyToJoint(parent, pin.Inertia.FromSphere(0.1, 0.01), pin.SE3.Identity())
            if name == 'elbow_flexion':
                model.addFrame(pin.Frame(ELBOW_FRAME, parent, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
            if name == 'wrist_flexion':
                model.addFrame(pin.Frame(WRIST_FRAME, parent, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
        hand = pin.SE3(np.eye(3), np.array([0.0, 0.0, -parameters.hand_length]))
        model.addFrame(pin.Frame(HAND_FRAME, parent, hand, pin.FrameType.OP_FRAME))
        model.lowerPositionLimit = np.full(7, -np.pi)
        model.upperPositionLimit = np.full(7, np.pi)
        return model

    def hand_pose(self, q: np.ndarray) -> pin.SE3:
        """Pose of the hand frame in the shoulder frame (a copy)."""
        # The joints' placements and the one frame needed (framesForwardKinematics updates all).
        pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return pin.SE3(pin.updateFramePlacement(self.model, self.data, self.hand_frame_id))

    def hand_position(self, q: np.ndarray) -> np.ndarray:
        """Hand position p (3,) in the shoulder frame, metres."""
        # hand_pose's placement without its SE3 copy (the per-message path).
        pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return pin.updateFramePlacement(self.model, self.data, self.hand_frame_id).translation.copy()

    def elbow_wrist_positions(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return (self.data.oMf[self.elbow_frame_id].translation.copy(),
                self.data.oMf[self.wrist_frame_id].translation.copy())

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """6x7 hand Jacobian (linear rows first) in the shoulder-aligned hand frame."""
        q = np.asarray(q, dtype=float)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        return pin.getFrameJacobian(self.model, self.data, self.hand_frame_id,
                                    pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).copy()

    def null_space_direction(self, q: np.ndarray) -> np.ndarray:
        """Unit vector spanning the null space of the 6x7 Jacobian (sign arbitrary)."""
        _, _, vt = np.linalg.svd(self.jacobian(q))
        return vt[-1].copy()

    def swivel_angle(self, q: np.ndarray) -> float:
        """Elbow swivel angle about the shoulder-wrist axis, radians.

        Measured from the plane containing that axis and the downward vertical (0: elbow
        as low as it can be), positive about the shoulder-to-wrist direction.
        """
        elbow, wrist = self.elbow_wrist_positions(q)
        axis = wrist / np.linalg.norm(wrist)
        down = np.array([0.0, 0.0, -1.0])
        reference = down - (down @ axis) * axis
        reference /= np.linalg.norm(reference)
        elbow_perp = elbow - (elbow @ axis) * axis
        return float(np.arctan2(np.cross(reference, elbow_perp) @ axis, reference @ elbow_perp))
