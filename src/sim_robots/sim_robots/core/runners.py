"""The three simulated robots as ``RobotRunner``s: simulator from parameters, state, contacts.

Shared by the live nodes (``panda_main``, ``extra_finger_main``, ``planar_xra_main``) and the
offline cores, with the parameter names of ``config/<robot>.yaml`` (no rclpy).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from sim_robots.core.contacts import KIND_MAKE, ContactTracker, SphereTarget, targets_from_parameters
from sim_robots.core.descriptions import FINGER_JOINT, extra_finger_urdf, panda_urdf, planar_xra_urdf
from sim_robots.core.extra_finger import ExtraFinger, FingerParameters
from sim_robots.core.panda import PandaParameters, PandaSimulator
from sim_robots.core.planar_xra import PlanarXra, XraParameters
from sim_robots.core.robot_runner import OBJECT_OTHER, OBJECT_TARGET, ContactChange, RobotRunner
from sim_robots.core.scene import PandaMarkers, extra_finger_markers, planar_xra_markers
from sim_robots.core.singularity import DlsParameters
from srl_common.markers import Marker
from srl_common.robot_models import PANDA_ARM_JOINTS, PANDA_FINGER_JOINTS, ArmModel, panda_arm_model


class PandaRunner(RobotRunner):
    """Joints panda_joint1..7; efforts are the gravity torques (N m). ``mode`` defaults to
    ``params.mode``; ``arm`` to a new ``panda_arm_model()``."""

    joint_names = PANDA_ARM_JOINTS

    def __init__(self, params: Any, mode: str | None = None, arm: ArmModel | None = None) -> None:
        self.mode = params.mode if mode is None else mode
        self.arm = panda_arm_model() if arm is None else arm
        self._carry = 0.0
        super().__init__(params)

    def make_robot(self, p: Any) -> PandaSimulator:
        self._description: str | None = None
        self._markers: PandaMarkers | None = None
        return PandaSimulator(self.arm, PandaParameters(
            mode=self.mode, rate=p.internal_rate, single_joint=p.single_joint,
            single_joint_speed=np.deg2rad(p.single_joint_speed), planar_speed=p.planar_speed,
            move_duration=p.move_duration, linear_speed=p.linear_speed, angular_speed=p.angular_speed,
            joint_limit_margin=p.joint_limit_margin, initial_positions=tuple(p.initial_positions),
            dls=DlsParameters(max_damping=p.damping, damping_threshold=p.damping_threshold,
                              slow_condition=p.slow_condition, halt_condition=p.halt_condition)))

    def advance(self, dt: float) -> None:
        # Whole internal steps; the remainder carries to the next control period.
        self._carry += dt
        steps = self.robot.advance(self._carry)
        self._carry -= steps * self.robot.dt

    def joint_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.robot.q, self.robot.dq, self.robot.effort

    def tool(self) -> tuple[np.ndarray, np.ndarray]:
        # One call for the position and the quaternion x y z w: the bits of
        # (translation, pin.Quaternion(rotation).coeffs()), at a twentieth of their cost (tested).
        pose = pin.SE3ToXYZQUAT(self.robot.tool_pose())
        return pose[:3], pose[3:]

    def description(self) -> str:
        """The URDF the arm model was loaded from, fingers fixed (read once)."""
        if self._description is None:
            if self.arm.urdf_path is None:
                raise ValueError('the Panda arm model names no URDF file to describe it')
            self._description = panda_urdf(self.arm.urdf_path, PANDA_FINGER_JOINTS)
        return self._description

    def markers(self) -> list[Marker]:
        if self._markers is None:
            self._markers = PandaMarkers(self.robot)
        return self._markers.markers(self.params.frame_id)


class ExtraFingerRunner(RobotRunner):
    """Joint ``extra_finger_flexion``: the closure's joint angle q = closure * max_flexion (rad,
    pi/2 at closure 1; closure = q / max_flexion), its rate (rad/s) and the grip torque, grip
    force (N) times finger_length (N m); a contact with the object ('object') when a grasp is
    made or broken."""

    joint_names = (FINGER_JOINT,)

    def make_robot(self, p: Any) -> ExtraFinger:
        self._grasping = False
        return ExtraFinger(FingerParameters(
            max_speed=p.max_speed, time_constant=p.time_constant, max_aperture=p.max_aperture,
            object_width=p.object_width, grasp_tolerance=p.grasp_tolerance, finger_length=p.finger_length))

    def joint_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        f, p = self.robot, self.robot.parameters
        return (np.array([p.flexion(f.closure)]), np.array([p.flexion(f.velocity)]),
                np.array([p.grip_torque(f.grip_force)]))

    def tool(self) -> tuple[np.ndarray, np.ndarray]:
        tip, angle = self.robot.fingertip()
        # Flexion is a rotation by +angle about y: the fingertip curls down towards -z.
        return tip, np.array([0.0, np.sin(angle / 2), 0.0, np.cos(angle / 2)])

    def contact_changes(self) -> list[ContactChange]:
        grasping = self.robot.grasping
        if grasping == self._grasping:
            return []
        self._grasping = grasping
        return [ContactChange(grasping, OBJECT_OTHER, 'object', self.robot.fingertip()[0])]

    def description(self) -> str:
        return extra_finger_urdf(self.robot.parameters, self.params.frame_id)

    def markers(self) -> list[Marker]:
        return extra_finger_markers(self.robot, self.params.frame_id)


class PlanarXraRunner(RobotRunner):
    """Joints xra_rotation (rad) and xra_extension (m), end effector in the chest frame;
    contacts with the fixed targets and the latest command's target sphere."""

    joint_names = ('xra_rotation', 'xra_extension')

    def make_robot(self, p: Any) -> PlanarXra:
        if len(p.base_position) != 3:
            raise ValueError('base_position needs 3 values')
        ids = [i for i in p.target_ids if i]
        self.fixed_targets = targets_from_parameters(
            ids, p.target_positions if ids else [], p.target_radii if ids else [])
        self.tracker = ContactTracker()
        self.command_target: SphereTarget | None = None
        self._contact_key: tuple | None = None  # what the last contact update saw
        return PlanarXra(XraParameters(
            rotation_span=np.deg2rad(p.rotation_span), rotation_speed=np.deg2rad(p.rotation_speed),
            extension_range=p.extension_range, extension_speed=p.extension_speed,
            extension_resolution=p.extension_resolution, base_position=tuple(p.base_position),
            reach_offset=p.reach_offset))

    def after_command(self, msg: Any) -> None:
        if not msg.has_target:
            return
        point = (msg.target.x, msg.target.y, msg.target.z)
        if self.params.command_target_radius > 0:
            self.command_target = SphereTarget(msg.target_id or 'command_target', point,
                                               self.params.command_target_radius)
        rotation_commanded = np.isfinite(self.axis_command.position[0]) or np.isfinite(
            self.axis_command.velocity[0])
        if self.params.aim_at_command_target and not rotation_commanded:
            self.robot.aim_at(np.array(point))

    def joint_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.robot.position, self.robot.velocity, np.zeros(2)

    def tool(self) -> tuple[np.ndarray, np.ndarray]:
        position, heading = self.robot.end_effector()
        return position, np.array([0.0, 0.0, np.sin(heading / 2), np.cos(heading / 2)])

    def contact_changes(self) -> list[ContactChange]:
        # The same axis positions against the same targets since the last update (a holding
        # or settled XRA: most ticks) make and break nothing: the tracker is not consulted.
        key = (self.robot.position.tolist(), self.fixed_targets, self.command_target, self.tracker.inside)
        last = self._contact_key
        self._contact_key = key
        if (last is not None and key[0] == last[0] and key[1] is last[1] and key[2] == last[2]
                and key[3] is last[3]):
            return []
        changes = self._contact_changes()
        self._contact_key = (*key[:3], self.tracker.inside)
        return changes

    def _contact_changes(self) -> list[ContactChange]:
        targets = list(self.fixed_targets)
        if self.command_target is not None and all(
                t.target_id != self.command_target.target_id for t in targets):
            targets.append(self.command_target)
        position, _ = self.robot.end_effector()
        return [ContactChange(kind == KIND_MAKE, OBJECT_TARGET, target_id, position)
                for kind, target_id in self.tracker.update(position, targets)]

    def description(self) -> str:
        return planar_xra_urdf(self.robot.parameters, self.params.frame_id)

    def markers(self) -> list[Marker]:
        return planar_xra_markers(self.robot, self.params.frame_id, self.fixed_targets, self.command_target,
                                  self.tracker.inside)
