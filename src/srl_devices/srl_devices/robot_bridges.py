"""Bridges of the robots: the extra finger and the planar XRA (executables
``extra_finger_bridge`` and ``planar_xra_bridge``).

Both subscribe ``srl/command`` (validated as the simulators do, ``sim_robots.command_checks``)
or, with ``input:=joint_target``, ``joint_target`` (JointState with the simulator's joint
names: remap it to ``/extra_finger/joint_states`` and the device mirrors the simulator, whose
safety layer and mux then decide), and ``srl/estop`` (latched, holds at once); they publish the
device's state on ``~/joint_states`` with the simulators' joint names, so the rest of the
graph cannot tell a real robot from a simulated one.
"""

from __future__ import annotations

import abc
from typing import Any

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from sim_robots.command_checks import checked_command
from sim_robots.core.descriptions import FINGER_JOINT
from sim_robots.core.extra_finger import FingerParameters
from srl_common import qos
from srl_common.conversions import (
    MODE_POSITION,
    MODE_VELOCITY,
    InvalidMessage,
    JointNameMap,
    to_float64_sequence,
)
from srl_common.node_main import main_for
from srl_common.parameters import ParameterSpec
from srl_devices.bridge_node import BridgeNode
from srl_devices.device_models import XRA_EXTENSION_SPEED, XRA_HALF_RANGE, XRA_MAX_EXTENSION
from srl_devices.messages import FLAG_HOLD, FingerCommand, FingerState, XraCommand, XraState
from srl_interfaces.msg import SrlCommand


class RobotBridge(BridgeNode, abc.ABC):
    """Shared command handling: ``dof_targets`` maps the command's DoFs (name -> (mode, value))."""

    joint_names: tuple[str, ...] = ()

    def robot_specs(self) -> list[ParameterSpec]:
        return []

    def bridge_specs(self) -> list[ParameterSpec]:
        return [ParameterSpec('max_command_age', 0.5, 'reject commands whose stamp is further than this '
                              'from the node clock (0: no check)', 's', 0.0, 60.0),
                ParameterSpec('input', 'command', 'what drives the device: the shared command, or the '
                              "joint positions on 'joint_target' (e.g. a simulator's joint states)",
                              choices=('command', 'joint_target'), read_only=True),
                *self.robot_specs()]

    def configure_io(self) -> None:
        self.joint_publisher = self.own(self.create_lifecycle_publisher(
            JointState, '~/joint_states', qos.SENSOR_PUBLICATION))
        if self.params.input == 'command':
            self.own(self.create_subscription(SrlCommand, 'srl/command', self._on_command, qos.COMMAND))
        else:
            self.joint_map = JointNameMap(self.joint_names)
            self.own(self.create_subscription(JointState, 'joint_target', self._on_joint_target,
                                              qos.SENSOR_SUBSCRIPTION))
        self.own(self.create_subscription(Bool, 'srl/estop', self._on_estop, qos.ESTOP))

    def _on_command(self, msg: SrlCommand) -> None:
        now = self.get_clock().now().nanoseconds
        try:
            modes, values = checked_command(msg, now, self.params.max_command_age)
            dofs = {name: (int(mode), float(value))
                    for name, mode, value in zip(msg.dof_names, modes, values, strict=True)}
            if msg.valid:
                self.take_command(dofs)
        except InvalidMessage as error:
            self.diagnostics.problem(error.cause, f'rejected command from {msg.source!r}: {error}')
            return
        self.input_received(msg.valid)

    def _on_joint_target(self, msg: JointState) -> None:
        try:
            positions = self.joint_map.read(msg)
        except InvalidMessage as error:
            self.diagnostics.problem(error.cause, f'rejected joint target: {error}')
            return
        self.take_joint_target(positions)
        self.input_received(True)

    @abc.abstractmethod
    def take_command(self, dofs: dict[str, tuple[int, float]]) -> None:
        ...

    @abc.abstractmethod
    def take_joint_target(self, positions: np.ndarray) -> None:
        """Joint positions in ``joint_names`` order (the simulator's units)."""
        ...

    def _on_estop(self, msg: Bool) -> None:
        now = self.now_seconds()
        self.safety.estop(now, bool(msg.data))
        if msg.data and self.link.port is not None:
            self.link.send(self.command_frame(True, now), now)  # hold at once, not at the next poll

    def publish_joints(self, position: list[float], velocity: list[float], effort: list[float]) -> None:
        """Stamped on arrival of the state frame (the device has no clock of ours)."""
        joints = JointState()
        joints.header.stamp = self.get_clock().now().to_msg()
        joints.name = list(self.joint_names)
        joints.position = to_float64_sequence(position)
        joints.velocity = to_float64_sequence(velocity)
        joints.effort = to_float64_sequence(effort)
        self.joint_publisher.publish(joints)


def bound_dof(dofs: dict[str, tuple[int, float]], name: str, modes: tuple[int, ...]) -> float | None:
    """The value of DoF ``name`` if present; ``InvalidMessage`` if its mode is not in ``modes``."""
    if name not in dofs:
        return None
    mode, value = dofs[name]
    if mode not in modes:
        raise InvalidMessage('unsupported_mode', f'DoF {name!r} in mode {mode}; this device takes {modes}')
    return value


#: The device's geometry is the simulator's default (flexion pi/2 at closure 1, 9 cm finger).
FINGER = FingerParameters()


class ExtraFingerBridge(RobotBridge):
    """Closure target 0 (open) .. 1 (closed) from one MODE_POSITION DoF (``command_dof``). The
    joint state is the simulator's: ``extra_finger_flexion`` q = closure * pi/2 (rad), its rate
    (rad/s) and the grip torque, grip force * finger length (N m); a ``joint_target`` is read
    back as closure = q / (pi/2)."""

    STATE = FingerState
    joint_names = (FINGER_JOINT,)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('extra_finger_bridge', **kwargs)

    def robot_specs(self) -> list[ParameterSpec]:
        return [ParameterSpec('command_dof', 'closure',
                              'command DoF that carries the closure (MODE_POSITION)')]

    def configure_io(self) -> None:
        super().configure_io()
        self.closure_target: float | None = None
        self.closure = 0.0
        self.grip_force = 0.0

    def take_command(self, dofs: dict[str, tuple[int, float]]) -> None:
        value = bound_dof(dofs, self.params.command_dof, (MODE_POSITION,))
        if value is None:
            raise InvalidMessage('no_bound_dof',
                                 f'no DoF {self.params.command_dof!r} in {list(dofs)}: holding')
        self.closure_target = value

    def take_joint_target(self, positions: np.ndarray) -> None:
        self.closure_target = float(np.clip(FINGER.closure(positions[0]), 0.0, 1.0))

    def command_frame(self, hold: bool, now: float) -> FingerCommand:
        if hold or self.closure_target is None:
            return FingerCommand(FLAG_HOLD, self.closure)
        return FingerCommand(0, self.closure_target)

    def publish_state(self, msg: FingerState) -> None:
        # The device reports closure units and newtons; the joint state is the simulator's.
        self.closure, self.grip_force = msg.closure, msg.grip_force
        self.publish_joints([FINGER.flexion(msg.closure)], [FINGER.flexion(msg.velocity)],
                            [FINGER.grip_torque(msg.grip_force)])


class PlanarXraBridge(RobotBridge):
    """Rotation: MODE_POSITION p -> (p - 0.5) * 36 deg. Extension: MODE_POSITION p -> p * 0.40 m,
    or MODE_VELOCITY v -> the bridge moves the extension target at v * ``extension_speed``
    from the measured extension (the Arduino takes position targets only)."""

    STATE = XraState
    joint_names = ('xra_rotation', 'xra_extension')

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('planar_xra_bridge', **kwargs)

    def robot_specs(self) -> list[ParameterSpec]:
        return [
            ParameterSpec('rotation_dof', 'rotation', 'command DoF of the base rotation (MODE_POSITION)'),
            ParameterSpec('extension_dof', 'extension', 'command DoF of the band extension '
                          '(MODE_POSITION or MODE_VELOCITY)'),
            ParameterSpec('extension_speed', XRA_EXTENSION_SPEED, 'band speed at velocity command 1',
                          'm/s', 0.001, 1.0),
        ]

    def configure_io(self) -> None:
        super().configure_io()
        self.rotation = self.extension = 0.0
        self.rotation_target: float | None = None
        self.extension_target: float | None = None
        self.extension_velocity = 0.0
        self._last_frame_time: float | None = None

    def take_command(self, dofs: dict[str, tuple[int, float]]) -> None:
        rotation = bound_dof(dofs, self.params.rotation_dof, (MODE_POSITION,))
        extension = bound_dof(dofs, self.params.extension_dof, (MODE_POSITION, MODE_VELOCITY))
        if rotation is None and extension is None:
            raise InvalidMessage('no_bound_dof', f'none of {self.params.rotation_dof!r}, '
                                 f'{self.params.extension_dof!r} in {list(dofs)}: holding')
        if rotation is not None:
            self.rotation_target = (rotation - 0.5) * 2.0 * XRA_HALF_RANGE
        if extension is not None:
            if dofs[self.params.extension_dof][0] == MODE_POSITION:
                self.extension_target, self.extension_velocity = extension * XRA_MAX_EXTENSION, 0.0
            else:
                if self.extension_velocity == 0.0 or self.extension_target is None:
                    self.extension_target = self.extension
                self.extension_velocity = extension * self.params.extension_speed

    def take_joint_target(self, positions: np.ndarray) -> None:
        self.rotation_target = float(np.clip(positions[0], -XRA_HALF_RANGE, XRA_HALF_RANGE))
        self.extension_target = float(np.clip(positions[1], 0.0, XRA_MAX_EXTENSION))
        self.extension_velocity = 0.0

    def command_frame(self, hold: bool, now: float) -> XraCommand:
        dt = 0.0 if self._last_frame_time is None else now - self._last_frame_time
        self._last_frame_time = now
        if hold:
            self.rotation_target = self.extension_target = None
            self.extension_velocity = 0.0
            return XraCommand(FLAG_HOLD, self.rotation, self.extension)
        if self.extension_velocity and self.extension_target is not None:
            self.extension_target = min(max(self.extension_target + self.extension_velocity * dt, 0.0),
                                        XRA_MAX_EXTENSION)
        rotation = self.rotation if self.rotation_target is None else self.rotation_target
        extension = self.extension if self.extension_target is None else self.extension_target
        return XraCommand(0, rotation, extension)

    def publish_state(self, msg: XraState) -> None:
        self.rotation, self.extension = msg.rotation, msg.extension
        self.publish_joints([msg.rotation, msg.extension], [], [])


extra_finger_main = main_for(ExtraFingerBridge)
planar_xra_main = main_for(PlanarXraBridge)
