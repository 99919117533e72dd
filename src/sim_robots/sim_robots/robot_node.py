"""The lifecycle node shared by the simulated robots: command, e-stop, safety, publishing.

A subclass supplies its parameters, builds its core and publishes its end effector; this
class subscribes ``srl/command`` and ``srl/estop``, validates and maps commands onto the
core's axes (parameters ``command_dofs``, ``command_scales``, ``command_signs``), runs the
safety layer on the node clock and steps the core at ``control_rate``.
"""

from __future__ import annotations

import abc
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from sim_robots.command_checks import checked_command
from sim_robots.core.command_map import AxisCommand, CommandMap, bindings_from_parameters
from sim_robots.core.safety import SafetyLayer, SafetyState
from srl_common import qos
from srl_common.conversions import InvalidMessage, to_float64_sequence
from srl_common.diagnostics import OK, WARN, DiagnosticsReporter
from srl_common.lifecycle import ManagedNode, declare_autostart
from srl_common.node_main import ConfigurationError
from srl_common.parameters import ParameterSpec, declare_parameters
from srl_interfaces.msg import SrlCommand


def common_specs(axis_names: tuple[str, ...], default_dofs: tuple[str, ...]) -> list[ParameterSpec]:
    axes = ', '.join(axis_names)
    return [
        ParameterSpec('control_rate', 100.0, 'control loop and publishing rate', 'Hz', 1.0, 1000.0),
        ParameterSpec('watchdog_timeout', 0.2, 'hold when no valid command arrived for this long '
                      '(node clock)', 's', 0.001, 10.0),
        ParameterSpec('max_command_age', 0.5, 'reject commands whose stamp is further than this '
                      'from the node clock (0: no check)', 's', 0.0, 60.0),
        ParameterSpec('command_dofs', list(default_dofs), f'command DoF name driving each axis ({axes}); '
                      'empty string: axis not driven'),
        ParameterSpec('command_scales', [1.0] * len(axis_names), f'scale of each axis ({axes})',
                      minimum=0.0, maximum=100.0),
        ParameterSpec('command_signs', [1.0] * len(axis_names), f'sign (+1/-1) of each axis ({axes})',
                      minimum=-1.0, maximum=1.0),
    ]


class RobotNode(ManagedNode, abc.ABC):
    """Base of the robot nodes; subclasses set ``joint_names`` and implement the hooks."""

    joint_names: tuple[str, ...] = ()

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.params = declare_parameters(self, self.robot_specs())
        self.robot: Any = None
        self._build()  # refuse a bad configuration at start (exit code 2), not at configure
        self.robot = None
        declare_autostart(self)

    # Hooks ------------------------------------------------------------------------------
    @abc.abstractmethod
    def robot_specs(self) -> list[ParameterSpec]:
        ...

    @abc.abstractmethod
    def make_robot(self, params: Any) -> Any:
        ...

    def advance(self, dt: float) -> None:
        self.robot.step(dt)

    @abc.abstractmethod
    def joint_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ...

    @abc.abstractmethod
    def end_effector(self, pose: PoseStamped) -> None:
        ...

    def after_command(self, msg: SrlCommand) -> None:
        """Robot-specific use of a valid command (e.g. its target)."""

    def after_step(self, stamp: Any) -> None:
        """Robot-specific publishing after a control step (e.g. contacts)."""

    # Lifecycle --------------------------------------------------------------------------
    def _build(self) -> None:
        p = self.params
        try:
            self.robot = self.make_robot(p)
            bindings = bindings_from_parameters(p.command_dofs, p.command_scales, p.command_signs,
                                                len(self.robot.axis_names))
        except ValueError as error:
            raise ConfigurationError(f'{self.get_name()}: {error}') from None
        self.command_map = CommandMap(bindings, self.robot.lower, self.robot.upper, self.robot.max_speed)

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        p = self.params
        self._build()
        self.safety = SafetyLayer(p.watchdog_timeout)
        self.axis_command = AxisCommand.empty(len(self.robot.axis_names))
        self.diagnostics = self.own(DiagnosticsReporter(self))
        self.joint_publisher = self.own(self.create_lifecycle_publisher(
            JointState, '~/joint_states', qos.SENSOR_PUBLICATION))
        self.pose_publisher = self.own(self.create_lifecycle_publisher(
            PoseStamped, '~/end_effector', qos.SENSOR_PUBLICATION))
        self.own(self.create_subscription(SrlCommand, 'srl/command', self._on_command, qos.COMMAND))
        self.own(self.create_subscription(Bool, 'srl/estop', self._on_estop, qos.ESTOP))
        self._last_time: float | None = None
        self._state = SafetyState.NO_COMMAND
        self.timer = self.own(self.create_timer(1.0 / p.control_rate, self._on_timer))
        self.timer.cancel()
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._last_time = None
        self.timer.reset()
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.timer.cancel()
        self.robot.hold()
        return super().on_deactivate(state)

    # Callbacks --------------------------------------------------------------------------
    def now_seconds(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_command(self, msg: SrlCommand) -> None:
        now = self.get_clock().now().nanoseconds
        try:
            modes, values = checked_command(msg, now, self.params.max_command_age)
        except InvalidMessage as error:
            self.diagnostics.problem(error.cause, f'rejected command from {msg.source!r}: {error}')
            return
        self.safety.command_received(now * 1e-9, msg.valid)
        if msg.valid:
            if not self.command_map.pairs(msg.dof_names):
                self.diagnostics.problem(
                    'no_bound_dof', f'command from {msg.source!r} has DoFs {list(msg.dof_names)}, none of '
                    f'command_dofs {self.params.command_dofs}: holding (remap or set command_dofs)')
            self.axis_command = self.command_map.map(msg.dof_names, modes, values)
            self.after_command(msg)

    def _on_estop(self, msg: Bool) -> None:
        self.safety.estop(self.now_seconds(), bool(msg.data))
        if msg.data:
            self.robot.hold()
            self.publish_state(self.get_clock().now().to_msg())

    def _on_timer(self) -> None:
        now = self.now_seconds()
        if self._last_time is None or now <= self._last_time:
            # First tick, or the clock went back (bag loop): restart timing, hold still.
            self._last_time = now
            return
        dt = min(now - self._last_time, 5.0 / self.params.control_rate)
        self._last_time = now
        state = self.safety.state(now)
        if state is SafetyState.ACTIVE:
            self.robot.command(self.axis_command, dt)
        else:
            self.robot.hold()
        if state is not self._state:
            self._state = state
            self.diagnostics.set_value('safety_state', state.value)
            self.diagnostics.set_summary(OK if state is SafetyState.ACTIVE else WARN,
                                         f'safety state: {state.value}')
        self.advance(dt)
        stamp = self.get_clock().now().to_msg()
        self.publish_state(stamp)
        self.after_step(stamp)

    def publish_state(self, stamp: Any) -> None:
        position, velocity, effort = self.joint_arrays()
        joints = JointState()
        joints.header.stamp = stamp
        joints.name = list(self.joint_names)
        joints.position = to_float64_sequence(position)
        joints.velocity = to_float64_sequence(velocity)
        joints.effort = to_float64_sequence(effort)
        self.joint_publisher.publish(joints)
        pose = PoseStamped()
        pose.header.stamp = stamp
        self.end_effector(pose)
        self.pose_publisher.publish(pose)


def set_pose(pose: PoseStamped, frame: str, position: np.ndarray, quaternion_xyzw: np.ndarray) -> None:
    pose.header.frame_id = frame
    pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(v) for v in position)
    o = pose.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in quaternion_xyzw)
