"""Executables ``ikns_node`` (the IKNS decoder of the task arm, or with ``mode:=ekns`` the foot)
and ``ekns_node`` (the foot): thin adapters over ``ikns_node.core.runner``.

Managed nodes. Configure creates the subscriptions, the command publisher, the calibration
services (``srl_common.calibration_service``) and the stale-input timer, and loads
``calibration_file`` when it exists (a file of another schema, joint set or arm model fails
the transition with a message saying what to do; no file leaves the node uncalibrated,
publishing ``valid = false`` until a calibration is computed or loaded; a damaged file, or
one of another schema, joint set or arm model, leaves the node unconfigured with the reason in
the log and on ``/diagnostics``). Activate starts
publishing; deactivate publishes a final hold command first. Every decision (refusals,
holds, collection, auto compute) is the runner's; the node maps messages, its clock, its
timer and its services onto it, and the runner's reports onto the log and ``/diagnostics``.
"""

from __future__ import annotations

import time
from typing import Any

from geometry_msgs.msg import PoseStamped
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from rclpy.node import Node
from sensor_msgs.msg import JointState

from ikns_node.core.runner import DecoderRunner, EknsRunner, IknsRunner, Step
from ikns_node.parameters import NODE_NAMES, parameter_specs
from srl_common import qos
from srl_common.calibration_service import configure_failure_diagnostics, create_calibration_services
from srl_common.commands import fill_command_message
from srl_common.diagnostics import ERROR, OK, DiagnosticsReporter
from srl_common.lifecycle import ManagedNode, declare_autostart
from srl_common.node_log import NodeLog
from srl_common.node_main import ConfigurationError, main_for
from srl_common.parameters import declare_parameters
from srl_interfaces.msg import CalibrationPhase, SrlCommand


class DecoderNode(ManagedNode):
    """One decoder (``runner_class``): ``input_topic`` and phase markers in, ``srl/command`` out."""

    mode = ''
    runner_class: type[DecoderRunner]
    input_topic = ''

    def __init__(self, node_name: str = '', **kwargs: Any) -> None:
        super().__init__(node_name or NODE_NAMES[self.mode], **kwargs)
        self.params = declare_parameters(self, parameter_specs(self.mode),
                                         on_change=lambda names: self.runner.parameters_changed())
        if self.params.mode != self.mode:
            raise ConfigurationError(
                f'{self.get_name()}: mode is {self.params.mode!r} but this is the {self.mode} node: start '
                f"the ikns_node executable (it picks the node by mode) or set mode to '{self.mode}'")
        try:
            self.runner = self.runner_class(self.params)
        except ValueError as error:
            raise ConfigurationError(f'{self.get_name()}: {error}') from None
        self.samples_received = 0
        self.commands_published = 0
        self._active = False
        self.command_publisher = self.tick_timer = self.diagnostics = None
        self.configure_failure = None  # why the last configure failed, on /diagnostics
        self.log = NodeLog(self)  # the per-message path's log lines (rclpy's logger costs ms)
        self._command_msg = SrlCommand()  # filled and published per command (publish copies it)
        declare_autostart(self)

    # ------------------------------------------------------------------ lifecycle

    def input_subscriptions(self) -> list[Any]:
        return [self.create_subscription(JointState, self.input_topic, self._on_joint_state,
                                         qos.SENSOR_SUBSCRIPTION),
                self.create_subscription(CalibrationPhase, 'srl/calibration/phase', self._on_phase,
                                         qos.CALIBRATION_PHASE)]

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.configure_failure is not None:
            self.configure_failure.destroy()
            self.configure_failure = None
        # The kernels compiled (or loaded from numba's cache: seconds after a rebuild) before the
        # subscriptions exist, so a publisher that sees them matched is not read by a node still
        # compiling.
        self.runner.warm_up()
        self.diagnostics = self.own(DiagnosticsReporter(self))
        self.command_publisher = self.own(
            self.create_lifecycle_publisher(SrlCommand, 'srl/command', qos.COMMAND))
        for entity in [*self.input_subscriptions(), *create_calibration_services(self, self)]:
            self.own(entity)
        self.tick_timer = self.own(self.create_timer(self.runner.tick_period_ns * 1e-9, self._on_tick))
        try:
            self._apply(self.runner.load_configured())
        except ValueError as error:
            self.get_logger().error(f'cannot configure: {error}')
            self.release()
            self.configure_failure = configure_failure_diagnostics(
                self, 'calibration_file', self.params.calibration_file, error)
            return TransitionCallbackReturn.FAILURE
        self._update_summary()
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = True
        self.runner.reset_input()
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        # The publisher is still active here: the robot holds on this last command.
        self._publish(self.runner.hold())
        self._active = False
        return super().on_deactivate(state)

    def release(self) -> None:
        super().release()
        self.command_publisher = self.tick_timer = self.diagnostics = None

    # ------------------------------------------------------------------ runner glue

    def now_ns(self) -> int:
        # The node clock, so a paused bag replay with use_sim_time is not stale input.
        return self.clock_ns()

    def _on_joint_state(self, msg: JointState) -> None:
        self.samples_received += 1
        self._apply(self.runner.joint_state(msg, self.now_ns()))

    def _on_phase(self, msg: CalibrationPhase) -> None:
        self._apply(self.runner.phase(msg))

    def _on_tick(self) -> None:
        if self._active:
            self._apply(self.runner.tick(self.now_ns()))
        self._update_summary()

    def _apply(self, step: Step) -> None:
        for command in step.commands:
            self._publish(command)
        if self.diagnostics is not None:
            for error in step.refused:
                self.diagnostics.problem(error.cause, f'human input refused: {error}')
            for problem in step.problems:
                self.diagnostics.problem(problem.cause, problem.message, problem.level)
            for cause in step.resolved:
                self.diagnostics.resolve(cause)
        for level, text in step.logs:
            self.log.log(level, text)
        if step.calibration is not None:
            self._update_summary()

    def _publish(self, command) -> None:
        if not self._active or self.command_publisher is None:
            return
        self.command_publisher.publish(fill_command_message(self._command_msg, command))
        self.commands_published += 1

    def _update_summary(self) -> None:
        if self.diagnostics is None:
            return
        if self.runner.calibrated:
            self.diagnostics.set_summary(OK, 'calibrated' + (', collecting calibration samples'
                                                             if self.runner.collecting else ''))
        else:
            self.diagnostics.set_summary(ERROR, 'no calibration loaded: run StartCalibration (or replay '
                                         'a session with phase markers) and ComputeCalibration, or '
                                         'LoadCalibration')
        for key, value in self.runner.status().items():
            self.diagnostics.set_value(key, value)

    # ------------------------------------------------------------------ calibration services

    def start_calibration(self, session_label: str) -> tuple[str, dict[str, Any]]:
        started = time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())
        reply = self.runner.start_calibration(session_label or f'{self.get_name()} {started}')
        self._update_summary()
        return reply

    def stop_calibration(self) -> tuple[str, dict[str, Any]]:
        return self.runner.stop_calibration()

    def compute_calibration(self, output_path: str) -> tuple[str, dict[str, Any], str]:
        step = self.runner.compute_calibration(output_path)
        self._apply(step)
        outcome = step.calibration
        if not outcome.ok:
            raise ValueError(outcome.message)
        return outcome.message, outcome.summary, outcome.path

    def load_calibration(self, path: str) -> tuple[str, dict[str, Any]]:
        reply = self.runner.load_calibration(path)
        self.get_logger().info(reply[0])
        self._update_summary()
        return reply


class IknsNode(DecoderNode):
    """IKNS decoder: ``human/joint_states`` (and ``human/hand_pose`` with ``use_hand_pose``) in."""

    mode = 'ikns'
    runner_class = IknsRunner
    input_topic = 'human/joint_states'

    def input_subscriptions(self) -> list[Any]:
        entities = super().input_subscriptions()
        if self.params.use_hand_pose:
            entities.append(self.create_subscription(PoseStamped, 'human/hand_pose', self._on_hand_pose,
                                                     qos.SENSOR_SUBSCRIPTION))
        return entities

    def _on_hand_pose(self, msg: PoseStamped) -> None:
        self._apply(self.runner.hand_pose(msg))


class EknsNode(DecoderNode):
    """EKNS decoder (eq. 4): ``human/foot_joint_states`` in."""

    mode = 'ekns'
    runner_class = EknsRunner
    input_topic = 'human/foot_joint_states'


NODES: dict[str, type[DecoderNode]] = {'ikns': IknsNode, 'ekns': EknsNode}


def decoder_node(**kwargs: Any) -> DecoderNode:
    """The ``ikns_node`` executable's node: IknsNode, or EknsNode with ``mode:=ekns``.

    ``mode`` is read before the node exists by a short-lived probe node of the same name and
    arguments (so remappings, parameter files and ``-p mode:=..`` resolve as for the node).
    """
    probe = Node(NODE_NAMES['ikns'], start_parameter_services=False, enable_rosout=False, **kwargs)
    try:
        mode = probe.declare_parameter('mode', 'ikns').value
    finally:
        probe.destroy_node()
    # An unknown mode is refused by IknsNode's declared choices, with the usual message.
    return NODES.get(mode, IknsNode)(NODE_NAMES['ikns'], **kwargs)


main = main_for(decoder_node)
ekns_main = main_for(EknsNode)
