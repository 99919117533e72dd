"""The lifecycle node shared by the simulated robots: command, e-stop, safety, publishing.

A subclass supplies its parameters and its ``RobotRunner`` (``sim_robots.core.runners``);
this class subscribes ``srl/command`` and ``srl/estop`` and hands them to the runner (which
validates and maps commands onto the robot's axes with ``command_dofs``, ``command_scales``,
``command_signs`` and runs the safety layer, on the node clock), ticks the runner at
``control_rate`` and publishes what it reports: ``~/joint_states``, ``~/end_effector`` and,
for robots with contacts, ``~/contacts``; for viewers ``~/robot_description`` (the URDF,
std_msgs/String, transient local as robot_state_publisher publishes it, on every activation)
and ``~/markers`` (visualization_msgs/MarkerArray every 1 / ``marker_rate`` s, while a viewer
subscribes). The offline cores drive the same runners.

A robot has one commander: more than one publisher matched on ``srl/command`` (counted from
the subscription's matched events) or commands from two ``source``s within the watchdog
time are reported (``multiple_publishers``, ``multiple_sources``), since the last message
would win (use ``command_mux`` to combine HMIs).
"""

from __future__ import annotations

import abc
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from rclpy.event_handler import QoSSubscriptionMatchedInfo, SubscriptionEventCallbacks
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, String
from visualization_msgs.msg import MarkerArray

from sim_robots.core.command_map import bindings_from_parameters
from sim_robots.core.robot_runner import CommandOutcome, RobotRunner
from sim_robots.core.safety import SafetyState
from srl_common import qos
from srl_common.conversions import InvalidMessage, set_stamp, stamp_to_nanoseconds, to_float64_sequence
from srl_common.diagnostics import OK, WARN, DiagnosticsReporter
from srl_common.lifecycle import ManagedNode, declare_autostart
from srl_common.markers import marker_array
from srl_common.node_main import ConfigurationError
from srl_common.parameters import ParameterSpec, declare_parameters
from srl_interfaces.msg import ContactEvent, SrlCommand


class RobotNode(ManagedNode, abc.ABC):
    """Base of the robot nodes; subclasses declare their parameters and build their runner."""

    #: Whether the robot reports contacts on ``~/contacts``.
    publishes_contacts = False

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.params = declare_parameters(self, self.robot_specs(), on_change=self._on_parameters_changed,
                                         validate=self._check_parameters)
        # Refuse a bad configuration at start (exit code 2), not at configure; the axis count
        # checks run-time bindings.
        self._axis_count = len(self._build().robot.axis_names)
        self.runner: RobotRunner | None = None
        declare_autostart(self)

    # Hooks ------------------------------------------------------------------------------
    @abc.abstractmethod
    def robot_specs(self) -> list[ParameterSpec]:
        ...

    @abc.abstractmethod
    def make_runner(self, params: Any) -> RobotRunner:
        ...

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.runner.joint_names

    # Parameters -------------------------------------------------------------------------
    def _check_parameters(self, candidate: Any) -> None:
        bindings_from_parameters(candidate.command_dofs, candidate.command_scales, candidate.command_signs,
                                 self._axis_count)

    def _on_parameters_changed(self, names: set[str]) -> None:
        # The rest of the table is read-only; a configured runner takes the new binding,
        # watchdog and marker rate now (an unconfigured node builds its runner from them).
        if self.runner is not None:
            self.runner.apply_parameters(self.params)

    # Lifecycle --------------------------------------------------------------------------
    def _build(self) -> RobotRunner:
        try:
            return self.make_runner(self.params)
        except ValueError as error:
            raise ConfigurationError(f'{self.get_name()}: {error}') from None

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        p = self.params
        self.runner = self._build()
        # Filled and published every control tick (publishing copies them; every field is
        # written each time, the joint names once: they are the runner's).
        self._joints, self._pose = JointState(), PoseStamped()
        self._joints.name = list(self.joint_names)
        self.diagnostics = self.own(DiagnosticsReporter(self))
        # What a watchdog hold is measured from: when this node last received a fresh valid
        # command (node clock, s), read once per diagnostics publication.
        self.diagnostics.add_value_source(lambda: {'last_fresh_command_s': self._last_fresh_command()})
        self.joint_publisher = self.own(self.create_lifecycle_publisher(
            JointState, '~/joint_states', qos.SENSOR_PUBLICATION))
        self.pose_publisher = self.own(self.create_lifecycle_publisher(
            PoseStamped, '~/end_effector', qos.SENSOR_PUBLICATION))
        self.contact_publisher = (self.own(self.create_lifecycle_publisher(
            ContactEvent, '~/contacts', qos.COMMAND)) if self.publishes_contacts else None)
        self.description_publisher = self.own(self.create_lifecycle_publisher(
            String, '~/robot_description', qos.LATCHED))
        self.marker_publisher = self.own(self.create_lifecycle_publisher(
            MarkerArray, '~/markers', qos.SENSOR_PUBLICATION))
        self.command_subscription = self.own(self.create_subscription(
            SrlCommand, 'srl/command', self._on_command, qos.COMMAND,
            event_callbacks=SubscriptionEventCallbacks(matched=self._on_command_matched)))
        self.own(self.create_subscription(Bool, 'srl/estop', self._on_estop, qos.ESTOP))
        self._state = SafetyState.NO_COMMAND
        self.timer = self.own(self.create_timer(1.0 / p.control_rate, self._on_timer))
        self.timer.cancel()
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.runner.restart_timing()
        self.timer.reset()
        result = super().on_activate(state)
        # Latched: a viewer or robot_state_publisher started later still gets it.
        self.description_publisher.publish(String(data=self.runner.description()))
        return result

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.timer.cancel()
        self.runner.hold()
        return super().on_deactivate(state)

    # Callbacks --------------------------------------------------------------------------
    def now_seconds(self) -> float:
        return self.clock_ns() * 1e-9

    def _on_command(self, msg: SrlCommand) -> None:
        try:
            outcome = self.runner.command(msg, self.clock_ns())
        except InvalidMessage as error:
            self.diagnostics.problem(error.cause, f'rejected command from {msg.source!r}: {error}')
            return
        finally:
            if self.runner.source_conflict is not None:
                first, second = self.runner.source_conflict
                self.runner.source_conflict = None
                self.diagnostics.problem(
                    'multiple_sources', f'commands from {first!r} and {second!r} within '
                    f'input_timeout: two commanders on one robot, the last message wins (use '
                    'command_mux to combine HMIs)')
        if outcome is CommandOutcome.UNBOUND:
            self.diagnostics.problem(
                'no_bound_dof', f'command from {msg.source!r} has DoFs {list(msg.dof_names)}, none of '
                f'command_dofs {self.params.command_dofs}: holding (remap or set command_dofs)')

    def _last_fresh_command(self) -> str:
        time_s = self.runner.safety.last_fresh_command_time
        return '' if time_s is None else f'{time_s:.9f}'

    def _on_command_matched(self, info: QoSSubscriptionMatchedInfo) -> None:
        if info.current_count <= 1:
            self.diagnostics.resolve('multiple_publishers')
            return
        topic = self.command_subscription.topic_name
        nodes = sorted({f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                        for i in self.get_publishers_info_by_topic(topic)})
        self.diagnostics.problem(
            'multiple_publishers', f'{info.current_count} publishers on {topic} (nodes {nodes}): the '
            'last message wins; remap one of them or use command_mux')

    def _on_estop(self, msg: Bool) -> None:
        self.runner.estop(self.now_seconds(), bool(msg.data))
        if msg.data:
            self.publish_state(self.get_clock().now().to_msg())

    def _on_timer(self) -> None:
        # One clock reading for the step and the stamp: the state published is the robot's at
        # the time it was stepped to (and the watchdog decided at), however late the stamp
        # would otherwise be read on a loaded machine.
        now_ns = self.clock_ns()
        now_s = now_ns * 1e-9
        state = self.runner.step(now_s)
        if state is None:
            return  # first tick, or the clock went back (bag loop): timing restarted, still
        if state is not self._state:
            self._state = state
            self.diagnostics.set_value('safety_state', state.value)
            self.diagnostics.set_summary(OK if state is SafetyState.ACTIVE else WARN,
                                         f'safety state: {state.value}')
        stamp = Time()
        set_stamp(stamp, now_ns)
        self.publish_state(stamp)
        if self.contact_publisher is not None:
            self.publish_contacts(stamp)
        # Built only for a viewer that listens (~0.1-0.4 ms a time); the marker clock keeps its
        # ticks either way, so a viewer that subscribes later gets the same ones.
        if self.runner.markers_due(now_s) and self.marker_publisher.get_subscription_count() > 0:
            self.marker_publisher.publish(marker_array(self.runner.markers(), stamp_to_nanoseconds(stamp)))

    def publish_state(self, stamp: Any) -> None:
        position, velocity, effort = self.runner.joint_arrays()
        joints = self._joints
        joints.header.stamp = stamp
        joints.position = to_float64_sequence(position)
        joints.velocity = to_float64_sequence(velocity)
        joints.effort = to_float64_sequence(effort)
        self.joint_publisher.publish(joints)
        pose = self._pose
        pose.header.stamp = stamp
        set_pose(pose, self.params.frame_id, *self.runner.tool())
        self.pose_publisher.publish(pose)

    def publish_contacts(self, stamp: Any) -> None:
        for change in self.runner.contact_changes():
            event = ContactEvent()
            event.header.stamp = stamp
            event.header.frame_id = self.params.frame_id
            event.kind = ContactEvent.KIND_MAKE if change.make else ContactEvent.KIND_BREAK
            event.object_type = change.object_type
            event.object_id = change.object_id
            event.position.x, event.position.y, event.position.z = (float(v) for v in change.position)
            self.contact_publisher.publish(event)


def set_pose(pose: PoseStamped, frame: str, position: np.ndarray, quaternion_xyzw: np.ndarray) -> None:
    pose.header.frame_id = frame
    pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(v) for v in position)
    o = pose.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in quaternion_xyzw)
