"""Offline adapters of the cores that exist: the Panda simulator and the feedback session.

Each adapter does what its node does between messages and timer ticks, on the bag's time
base (as the node does with ``use_sim_time``): ``PandaCore`` mirrors
``sim_robots.robot_node.RobotNode`` + ``PandaNode`` (command checks, safety layer, command
map, whole internal steps with the remainder carried); ``FeedbackCore`` mirrors
``vibrotactile_node``'s subscriptions and timer around ``FeedbackSession``. Parameters come
from the packages' installed parameter files, with overrides as options.
"""

from __future__ import annotations

import abc
import copy
import functools
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pinocchio as pin
import yaml
from rosbags.typesys.store import Typestore

from sim_robots.command_checks import checked_command
from sim_robots.core.command_map import AxisCommand, CommandMap, bindings_from_parameters
from sim_robots.core.contacts import KIND_MAKE, ContactTracker, SphereTarget, targets_from_parameters
from sim_robots.core.extra_finger import ExtraFinger, FingerParameters
from sim_robots.core.panda import PandaParameters, PandaSimulator
from sim_robots.core.planar_xra import PlanarXra, XraParameters
from sim_robots.core.safety import SafetyLayer, SafetyState
from sim_robots.core.singularity import DlsParameters
from srl_bringup.offline import Output, register_core
from srl_common.conversions import InvalidMessage, stamp_to_nanoseconds
from srl_common.robot_models import PANDA_ARM_JOINTS, panda_arm_model


@functools.lru_cache(maxsize=32)
def _parameter_file(package: str, file: str) -> dict[str, Any]:
    """An installed parameter file, parsed once per process (libyaml's loader when built in:
    the pure-Python one takes ~10 ms, as long as a 5 s IKNS stretch takes to decode)."""
    from ament_index_python.packages import get_package_share_directory

    path = Path(get_package_share_directory(package)) / 'config' / file
    return yaml.load(path.read_text(), Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))


def package_parameters(package: str, file: str, node: str, overrides: dict[str, Any]) -> SimpleNamespace:
    """A node's ``ros__parameters`` from a package's installed parameter file, overridden."""
    parameters = copy.deepcopy(_parameter_file(package, file)[node]['ros__parameters'])
    parameters.update(overrides)
    return SimpleNamespace(**{k.replace('.', '_'): v for k, v in parameters.items()})


class MessageFactory:
    """Builds rosbags messages of the typestore (headers stamped in ns)."""

    def __init__(self, typestore: Typestore) -> None:
        self.types = typestore.types

    def time(self, time_ns: int) -> Any:
        sec, nanosec = divmod(int(time_ns), 1_000_000_000)
        return self.types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec)

    def header(self, time_ns: int, frame_id: str = '') -> Any:
        return self.types['std_msgs/msg/Header'](stamp=self.time(time_ns), frame_id=frame_id)


class RobotCore(abc.ABC):
    """What ``RobotNode`` does around a simulator: command checks (incl. ``stale``), the safety
    layer, the command map, a control step at ``control_rate``; ``<robot>/joint_states`` and
    ``<robot>/end_effector`` out. Subclasses build the simulator and read its state."""

    name = ''
    node = ''
    joint_names: tuple[str, ...] = ()

    def __init__(
        self,
        typestore: Typestore,
        command_topic: str = '/srl/command',
        robot_topic: str = '',
        **overrides: Any,
    ) -> None:
        self.make = MessageFactory(typestore)
        if 'command_dofs' in overrides:  # one scale and sign per axis unless given
            axes = len(overrides['command_dofs'])
            overrides = {'command_scales': [1.0] * axes, 'command_signs': [1.0] * axes, **overrides}
        p = self.params = package_parameters('sim_robots', 'sim_robots.yaml', self.node, overrides)
        self.robot = r = self.make_robot(p)
        bindings = bindings_from_parameters(
            p.command_dofs, p.command_scales, p.command_signs, len(self.robot.axis_names)
        )
        self.command_map = CommandMap(bindings, r.lower, r.upper, r.max_speed)
        self.safety = SafetyLayer(p.watchdog_timeout)
        self.axis_command = AxisCommand.empty(len(r.axis_names))
        robot_topic = robot_topic or f'/{self.node}'
        self.joint_topic, self.pose_topic = f'{robot_topic}/joint_states', f'{robot_topic}/end_effector'
        self.contact_topic = f'{robot_topic}/contacts'
        self.inputs = {command_topic: 'srl_interfaces/msg/SrlCommand'}
        self.outputs = {
            self.joint_topic: 'sensor_msgs/msg/JointState',
            self.pose_topic: 'geometry_msgs/msg/PoseStamped',
            self.contact_topic: 'srl_interfaces/msg/ContactEvent',
        }
        self.period_ns = round(1e9 / p.control_rate)
        self.rejected: dict[str, int] = {}
        self._last_s: float | None = None

    # Hooks ---------------------------------------------------------------------------
    @abc.abstractmethod
    def make_robot(self, p: SimpleNamespace) -> Any:
        ...

    def advance(self, dt: float) -> None:
        self.robot.step(dt)

    @abc.abstractmethod
    def joint_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ...

    @abc.abstractmethod
    def tool(self) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position (m) and orientation quaternion (x, y, z, w)."""

    def after_command(self, msg: Any) -> None:
        """Robot-specific use of a valid command (e.g. its target)."""

    def contacts(self, time_ns: int) -> list[Output]:
        return []

    # Engine interface ------------------------------------------------------------------
    def receive(self, topic: str, time_ns: int, msg: Any) -> list[Output]:
        try:
            modes, values = checked_command(msg, time_ns, self.params.max_command_age)
        except InvalidMessage as error:
            self.rejected[error.cause] = self.rejected.get(error.cause, 0) + 1
            return []
        self.safety.command_received(time_ns * 1e-9, msg.valid)
        if msg.valid:
            self.axis_command = self.command_map.map(list(msg.dof_names), modes, values)
            self.after_command(msg)
        return []

    def tick(self, time_ns: int) -> list[Output]:
        now = time_ns * 1e-9
        if self._last_s is None or now <= self._last_s:
            self._last_s = now  # first tick: the node only starts its timing
            return []
        dt = min(now - self._last_s, 5.0 / self.params.control_rate)
        self._last_s = now
        if self.safety.state(now) is SafetyState.ACTIVE:
            self.robot.command(self.axis_command, dt)
        else:
            self.robot.hold()
        self.advance(dt)
        return self.state_messages(time_ns) + self.contacts(time_ns)

    def state_messages(self, time_ns: int) -> list[Output]:
        t = self.make.types
        position, velocity, effort = (np.array(a, dtype=float) for a in self.joint_arrays())
        joints = t['sensor_msgs/msg/JointState'](
            header=self.make.header(time_ns),
            name=list(self.joint_names),
            position=position,
            velocity=velocity,
            effort=effort,
        )
        (x, y, z), (qx, qy, qz, qw) = (tuple(float(v) for v in a) for a in self.tool())
        pose = t['geometry_msgs/msg/PoseStamped'](
            header=self.make.header(time_ns, self.params.frame_id),
            pose=t['geometry_msgs/msg/Pose'](
                position=t['geometry_msgs/msg/Point'](x=x, y=y, z=z),
                orientation=t['geometry_msgs/msg/Quaternion'](x=qx, y=qy, z=qz, w=qw),
            ),
        )
        return [(self.joint_topic, joints), (self.pose_topic, pose)]

    def contact_message(
        self, time_ns: int, make: bool, object_type: int, object_id: str, position: np.ndarray
    ) -> Output:
        t = self.make.types
        x, y, z = (float(v) for v in position)
        return (
            self.contact_topic,
            t['srl_interfaces/msg/ContactEvent'](
                header=self.make.header(time_ns, self.params.frame_id),
                kind=0 if make else 1,
                object_type=object_type,
                object_id=object_id,
                position=t['geometry_msgs/msg/Point'](x=x, y=y, z=z),
            ),
        )


class PandaCore(RobotCore):
    """``panda`` offline (``PandaNode``: whole internal steps, the remainder carried over)."""

    name = node = 'panda'
    joint_names = PANDA_ARM_JOINTS

    def make_robot(self, p: SimpleNamespace) -> PandaSimulator:
        self._carry = 0.0
        return PandaSimulator(
            panda_arm_model(),
            PandaParameters(
                mode=p.mode,
                rate=p.internal_rate,
                single_joint=p.single_joint,
                single_joint_speed=np.deg2rad(p.single_joint_speed),
                planar_speed=p.planar_speed,
                move_duration=p.move_duration,
                linear_speed=p.linear_speed,
                angular_speed=p.angular_speed,
                joint_limit_margin=p.joint_limit_margin,
                initial_positions=tuple(p.initial_positions),
                dls=DlsParameters(
                    max_damping=p.damping,
                    damping_threshold=p.damping_threshold,
                    slow_condition=p.slow_condition,
                    halt_condition=p.halt_condition,
                ),
            ),
        )

    def advance(self, dt: float) -> None:
        self._carry += dt
        self._carry -= self.robot.advance(self._carry) * self.robot.dt

    def joint_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.robot.q, self.robot.dq, self.robot.effort

    def tool(self) -> tuple[np.ndarray, np.ndarray]:
        placement = self.robot.tool_pose()
        q = pin.Quaternion(placement.rotation)
        return placement.translation, np.array([q.x, q.y, q.z, q.w])


class ExtraFingerCore(RobotCore):
    """``extra_finger`` offline (``ExtraFingerNode``: grasp make/break on ``contacts``)."""

    name = node = 'extra_finger'
    joint_names = ('extra_finger_closure',)

    def make_robot(self, p: SimpleNamespace) -> ExtraFinger:
        self._grasping = False
        return ExtraFinger(
            FingerParameters(
                max_speed=p.max_speed,
                time_constant=p.time_constant,
                max_aperture=p.max_aperture,
                object_width=p.object_width,
                grasp_tolerance=p.grasp_tolerance,
                finger_length=p.finger_length,
            )
        )

    def joint_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        f = self.robot
        return np.array([f.closure]), np.array([f.velocity]), np.array([f.grip_force])

    def tool(self) -> tuple[np.ndarray, np.ndarray]:
        tip, angle = self.robot.fingertip()
        return tip, np.array([0.0, np.sin(angle / 2), 0.0, np.cos(angle / 2)])

    def contacts(self, time_ns: int) -> list[Output]:
        grasping = self.robot.grasping
        if grasping == self._grasping:
            return []
        self._grasping = grasping
        return [self.contact_message(time_ns, grasping, 2, 'object', self.robot.fingertip()[0])]


class FeedbackCore:
    """``vibrotactile_node`` offline: ``feedback/vibrotactile`` and ``feedback/haptic_display``."""

    name = 'feedback'

    def __init__(
        self,
        typestore: Typestore,
        robot_topic: str = '/panda',
        feedback_topic: str = '/feedback',
        **overrides: Any,
    ) -> None:
        from vibrotactile_node.session import FeedbackSession, check_settings, ranges_from_settings

        self.make = MessageFactory(typestore)
        s = self.settings = package_parameters(
            'vibrotactile_node', 'vibrotactile.yaml', 'vibrotactile_node', overrides
        )
        check_settings(s)
        self.session = FeedbackSession(s, ranges_from_settings(s))
        self.topics = {
            f'{robot_topic}/joint_states': 'joint_state',
            f'{robot_topic}/end_effector': 'end_effector',
            f'{robot_topic}/contacts': 'contact',
        }
        self.inputs = dict(
            zip(
                self.topics,
                (
                    'sensor_msgs/msg/JointState',
                    'geometry_msgs/msg/PoseStamped',
                    'srl_interfaces/msg/ContactEvent',
                ),
                strict=True,
            )
        )
        self.vibrotactile_topic = f'{feedback_topic}/vibrotactile'
        self.display_topic = f'{feedback_topic}/haptic_display'
        self.outputs = {
            self.vibrotactile_topic: 'srl_interfaces/msg/VibrotactileCommand',
            self.display_topic: 'srl_interfaces/msg/HapticDisplayCommand',
        }
        self.period_ns = round(1e9 / s.publish_rate)
        self.invalid = 0
        self._last_stamp: dict[str, int] = {}

    def receive(self, topic: str, time_ns: int, msg: Any) -> list[Output]:
        kind, now = self.topics[topic], time_ns * 1e-9
        stamp_ns = stamp_to_nanoseconds(msg.header.stamp)
        try:
            if kind == 'contact':
                self.session.contact(msg.kind, stamp_ns * 1e-9, now)
                return []
            if stamp_ns < self._last_stamp.get(kind, -1):
                return []  # stamps going backwards: the node drops the message
            self._last_stamp[kind] = stamp_ns
            (self.session.joint_state if kind == 'joint_state' else self.session.end_effector)(msg, now)
        except ValueError:
            self.invalid += 1
        return []

    def tick(self, time_ns: int) -> list[Output]:
        s, t = self.settings, self.make.types
        out = self.session.tick(time_ns * 1e-9)
        vibrotactile = t['srl_interfaces/msg/VibrotactileCommand'](
            header=self.make.header(time_ns),
            motor_ids=list(s.motor_ids),
            duty_cycles=np.asarray(out.duty_cycles, dtype=float),
            pwm_period=s.pwm_period,
            supply_voltage=s.supply_voltage,
            catch_trial=bool(out.catch_trial),
        )
        events = [
            t['srl_interfaces/msg/VibrationEvent'](
                motor=p.motor,
                intensity=p.intensity,
                start=self.make.time(round(p.start_s * 1e9)),
                duration=p.duration_s,
            )
            for p in out.pulses
        ]
        display = t['srl_interfaces/msg/HapticDisplayCommand'](
            header=self.make.header(time_ns),
            tactor_angle=out.tactor_angle,
            left_intensity=out.left_intensity,
            right_intensity=out.right_intensity,
            events=events,
        )
        return [(self.vibrotactile_topic, vibrotactile), (self.display_topic, display)]


class PlanarXraCore(RobotCore):
    """``planar_xra`` offline (``PlanarXraNode``: fixed and command targets, contacts, aiming)."""

    name = node = 'planar_xra'
    joint_names = ('xra_rotation', 'xra_extension')

    def make_robot(self, p: SimpleNamespace) -> PlanarXra:
        ids = [i for i in p.target_ids if i]
        self.fixed_targets = targets_from_parameters(
            ids, p.target_positions if ids else [], p.target_radii if ids else []
        )
        self.tracker = ContactTracker()
        self.command_target: SphereTarget | None = None
        return PlanarXra(
            XraParameters(
                rotation_span=np.deg2rad(p.rotation_span),
                rotation_speed=np.deg2rad(p.rotation_speed),
                extension_range=p.extension_range,
                extension_speed=p.extension_speed,
                extension_resolution=p.extension_resolution,
                base_position=tuple(p.base_position),
                reach_offset=p.reach_offset,
            )
        )

    def after_command(self, msg: Any) -> None:
        if not msg.has_target:
            return
        point = (msg.target.x, msg.target.y, msg.target.z)
        if self.params.command_target_radius > 0:
            self.command_target = SphereTarget(
                msg.target_id or 'command_target', point, self.params.command_target_radius
            )
        rotation_commanded = np.isfinite(self.axis_command.position[0]) or np.isfinite(
            self.axis_command.velocity[0]
        )
        if self.params.aim_at_command_target and not rotation_commanded:
            self.robot.aim_at(np.array(point))

    def joint_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.robot.position, self.robot.velocity, np.zeros(2)

    def tool(self) -> tuple[np.ndarray, np.ndarray]:
        position, heading = self.robot.end_effector()
        return position, np.array([0.0, 0.0, np.sin(heading / 2), np.cos(heading / 2)])

    def contacts(self, time_ns: int) -> list[Output]:
        targets = list(self.fixed_targets)
        if self.command_target is not None and all(
            t.target_id != self.command_target.target_id for t in targets
        ):
            targets.append(self.command_target)
        position, _ = self.robot.end_effector()
        return [
            self.contact_message(time_ns, kind == KIND_MAKE, 0, target_id, position)
            for kind, target_id in self.tracker.update(position, targets)
        ]


register_core('panda', PandaCore)
register_core('extra_finger', ExtraFingerCore)
register_core('planar_xra', PlanarXraCore)
register_core('feedback', FeedbackCore)
