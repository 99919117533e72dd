"""Executable ``planar_xra``: the chest-worn planar extra arm of seed 002 (lifecycle node)."""

from __future__ import annotations

from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped

from sim_robots.core.contacts import KIND_MAKE, ContactTracker, SphereTarget, targets_from_parameters
from sim_robots.core.planar_xra import PlanarXra, XraParameters
from sim_robots.robot_node import RobotNode, common_specs, set_pose
from srl_common import qos
from srl_common.node_main import main_for
from srl_common.parameters import ParameterSpec
from srl_interfaces.msg import ContactEvent, SrlCommand

DEFAULTS = XraParameters()


class PlanarXraNode(RobotNode):
    """Joints xra_rotation (rad) and xra_extension (m); end effector in the chest frame."""

    joint_names = ('xra_rotation', 'xra_extension')

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('planar_xra', **kwargs)

    def robot_specs(self) -> list[ParameterSpec]:
        return [
            *common_specs(PlanarXra.axis_names, ('rotation', 'extension')),
            ParameterSpec('rotation_span', float(np.rad2deg(DEFAULTS.rotation_span)),
                          'base rotation span, centred on the chest forward axis', 'deg', 1.0, 180.0),
            ParameterSpec('rotation_speed', float(np.rad2deg(DEFAULTS.rotation_speed)),
                          'base rotation speed limit', 'deg/s', 0.1, 360.0),
            ParameterSpec('extension_range', DEFAULTS.extension_range, 'band travel', 'm', 0.01, 2.0),
            ParameterSpec('extension_speed', DEFAULTS.extension_speed, 'band speed limit', 'm/s',
                          0.001, 1.0),
            ParameterSpec('extension_resolution', DEFAULTS.extension_resolution, 'band position grid',
                          'm', 1e-5, 0.1),
            ParameterSpec('base_position', list(DEFAULTS.base_position), 'base in the chest frame (x, y, z)',
                          'm', -2.0, 2.0),
            ParameterSpec('reach_offset', DEFAULTS.reach_offset, 'base to end effector at zero extension',
                          'm', 0.0, 1.0),
            ParameterSpec('aim_at_command_target', False, 'set the rotation to the bearing of the '
                          "command's target when no command DoF drives it (seed 002's simplified "
                          'XRA)'),
            ParameterSpec('target_ids', [''], 'ids of fixed contact targets (empty string: none)'),
            ParameterSpec('target_positions', [0.0, 0.0, 0.0],
                          'target centres, x y z per target, chest frame', 'm'),
            ParameterSpec('target_radii', [0.05], 'target sphere radii', 'm', 0.0, 1.0),
            ParameterSpec('command_target_radius', 0.05, "radius of the command's target sphere "
                          '(seed 002: 5 cm; 0: ignore command targets)', 'm', 0.0, 1.0),
            ParameterSpec('frame_id', 'chest', 'frame of the end effector and targets'),
        ]

    def make_robot(self, p: Any) -> PlanarXra:
        if len(p.base_position) != 3:
            raise ValueError('base_position needs 3 values')
        ids = [i for i in p.target_ids if i]
        self.fixed_targets = targets_from_parameters(
            ids, p.target_positions if ids else [], p.target_radii if ids else [])
        return PlanarXra(XraParameters(
            rotation_span=np.deg2rad(p.rotation_span), rotation_speed=np.deg2rad(p.rotation_speed),
            extension_range=p.extension_range, extension_speed=p.extension_speed,
            extension_resolution=p.extension_resolution, base_position=tuple(p.base_position),
            reach_offset=p.reach_offset))

    def on_configure(self, state: Any) -> Any:
        result = super().on_configure(state)
        self.contact_publisher = self.own(
            self.create_lifecycle_publisher(ContactEvent, '~/contacts', qos.COMMAND))
        self.tracker = ContactTracker()
        self.command_target: SphereTarget | None = None
        self._rotation_driven = self.params.command_dofs[0] != ''
        return result

    def after_command(self, msg: SrlCommand) -> None:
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

    def end_effector(self, pose: PoseStamped) -> None:
        position, heading = self.robot.end_effector()
        set_pose(pose, self.params.frame_id, position,
                 np.array([0.0, 0.0, np.sin(heading / 2), np.cos(heading / 2)]))

    def after_step(self, stamp: Any) -> None:
        targets = list(self.fixed_targets)
        if self.command_target is not None and all(
                t.target_id != self.command_target.target_id for t in targets):
            targets.append(self.command_target)
        position, _ = self.robot.end_effector()
        for kind, target_id in self.tracker.update(position, targets):
            event = ContactEvent()
            event.header.stamp = stamp
            event.header.frame_id = self.params.frame_id
            event.kind = ContactEvent.KIND_MAKE if kind == KIND_MAKE else ContactEvent.KIND_BREAK
            event.object_type = ContactEvent.OBJECT_TARGET
            event.object_id = target_id
            event.position.x, event.position.y, event.position.z = (float(v) for v in position)
            self.contact_publisher.publish(event)


main = main_for(PlanarXraNode)
