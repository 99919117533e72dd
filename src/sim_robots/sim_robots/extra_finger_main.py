"""Executable ``extra_finger``: the wearable extra finger simulator (lifecycle node)."""

from __future__ import annotations

from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped

from sim_robots.core.extra_finger import ExtraFinger, FingerParameters
from sim_robots.robot_node import RobotNode, common_specs, set_pose
from srl_common import qos
from srl_common.node_main import main_for
from srl_common.parameters import ParameterSpec
from srl_interfaces.msg import ContactEvent

DEFAULTS = FingerParameters()


class ExtraFingerNode(RobotNode):
    """Closure 0 (open) .. 1 (closed); joint state position = closure, effort = grip force (N)."""

    joint_names = ('extra_finger_closure',)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('extra_finger', **kwargs)

    def robot_specs(self) -> list[ParameterSpec]:
        return [
            *common_specs(ExtraFinger.axis_names, ('closure',)),
            ParameterSpec('max_speed', DEFAULTS.max_speed, 'actuator speed limit', 'closure/s', 0.01, 100.0),
            ParameterSpec('time_constant', DEFAULTS.time_constant, 'first-order response time constant',
                          's', 0.001, 10.0),
            ParameterSpec('max_aperture', DEFAULTS.max_aperture, 'fingertip-palm distance when open',
                          'm', 0.001, 1.0),
            ParameterSpec('object_width', DEFAULTS.object_width, 'width of the object to grasp (0: none)',
                          'm', 0.0, 1.0),
            ParameterSpec('grasp_tolerance', DEFAULTS.grasp_tolerance,
                          'setpoint past contact that counts as a grasp', 'closure', 0.0, 1.0),
            ParameterSpec('finger_length', DEFAULTS.finger_length, 'base to fingertip', 'm', 0.001, 1.0),
            ParameterSpec('frame_id', 'extra_finger_base', 'frame of the fingertip pose'),
        ]

    def make_robot(self, p: Any) -> ExtraFinger:
        return ExtraFinger(FingerParameters(
            max_speed=p.max_speed, time_constant=p.time_constant, max_aperture=p.max_aperture,
            object_width=p.object_width, grasp_tolerance=p.grasp_tolerance, finger_length=p.finger_length))

    def on_configure(self, state: Any) -> Any:
        result = super().on_configure(state)
        self.contact_publisher = self.own(
            self.create_lifecycle_publisher(ContactEvent, '~/contacts', qos.COMMAND))
        self._grasping = False
        return result

    def joint_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        f = self.robot
        return np.array([f.closure]), np.array([f.velocity]), np.array([f.grip_force])

    def end_effector(self, pose: PoseStamped) -> None:
        tip, angle = self.robot.fingertip()
        # Flexion is a rotation by +angle about y: the fingertip curls down towards -z.
        set_pose(pose, self.params.frame_id, tip, np.array([0.0, np.sin(angle / 2), 0.0, np.cos(angle / 2)]))

    def after_step(self, stamp: Any) -> None:
        grasping = self.robot.grasping
        if grasping == self._grasping:
            return
        self._grasping = grasping
        event = ContactEvent()
        event.header.stamp = stamp
        event.header.frame_id = self.params.frame_id
        event.kind = ContactEvent.KIND_MAKE if grasping else ContactEvent.KIND_BREAK
        event.object_type = ContactEvent.OBJECT_OTHER
        event.object_id = 'object'
        tip, _ = self.robot.fingertip()
        event.position.x, event.position.y, event.position.z = (float(v) for v in tip)
        self.contact_publisher.publish(event)


main = main_for(ExtraFingerNode)
