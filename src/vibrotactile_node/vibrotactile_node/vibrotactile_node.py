"""Executable ``vibrotactile_node``: robot state to ViPro duty cycles and the chest display.

A lifecycle node (starts itself unless ``autostart:=false``), a thin adapter over
``vibrotactile_node.core.runner.FeedbackRunner`` (which the offline core runs too).
Subscribes ``robot/joint_states`` (efforts, for the dynamic encoding; ``tactor_joint``'s
position), ``robot/end_effector`` (pose, for the kinematic encoding, the tactor and whether
the robot moves), ``robot/contacts``
(contact events, for the coin motors) and ``feedback/catch_trial`` (std_msgs/Bool: true starts
the next catch trial, false ends it, as the parameter does: a session marks its catch trials);
publishes ``feedback/vibrotactile`` (unless ``publish_vipro`` is false) and
``feedback/haptic_display`` at ``publish_rate``. Range calibration: ``~/start_calibration``,
``~/stop_calibration``, ``~/compute_calibration`` (learn, save and use the ranges) and
``~/load_calibration``.
Catch trials: setting ``catch_trial`` true starts the next catch trial, false ends it.
A ``range_calibration_file`` that cannot be used (damaged, of another encoding) fails configure
with the reason in the log and on ``/diagnostics``.
"""

from __future__ import annotations

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Header

from srl_common import qos
from srl_common.calibration_files import CalibrationFileError
from srl_common.calibration_service import configure_failure_diagnostics, create_calibration_services
from srl_common.conversions import InvalidMessage
from srl_common.diagnostics import OK, WARN, DiagnosticsReporter
from srl_common.lifecycle import ManagedNode, declare_autostart
from srl_common.node_main import ConfigurationError, main_for
from srl_common.parameters import declare_parameters
from srl_interfaces.msg import ContactEvent, HapticDisplayCommand, VibrationEvent, VibrotactileCommand
from vibrotactile_node.core.messages import display_fields, header_message, vibrotactile_fields
from vibrotactile_node.core.runner import CONTACTS, END_EFFECTOR, JOINT_STATES, FeedbackRunner, FeedbackTick
from vibrotactile_node.core.settings import SettingsError
from vibrotactile_node.core.vipro import pair_motor_ids
from vibrotactile_node.parameters import NODE_NAME, SPECS


class VibrotactileNode(ManagedNode):
    """Robot state to ``VibrotactileCommand`` and ``HapticDisplayCommand`` at a fixed rate."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = declare_parameters(self, SPECS)
        self._build()  # refuse broken parameter rules at start (exit code 2), not at configure
        self.runner: FeedbackRunner | None = None
        self.configure_failure = None  # why the last configure failed, on /diagnostics
        self.add_post_set_parameters_callback(self._on_parameters_set)
        declare_autostart(self)

    def _build(self) -> FeedbackRunner:
        try:
            return FeedbackRunner(self.params)
        except SettingsError as error:
            raise ConfigurationError(f'{NODE_NAME}: {error}. Fix the parameter file '
                                     '(config/vibrotactile.yaml) or the --ros-args -p values.') from None

    # Lifecycle --------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        p = self.params
        if self.configure_failure is not None:
            self.configure_failure.destroy()
            self.configure_failure = None
        runner = self._build()
        if p.range_calibration_file:
            try:
                runner.load_calibration('')
            except CalibrationFileError as error:
                self.get_logger().error(
                    f'cannot configure: range_calibration_file: {error} (or set range_calibration_file '
                    "to '' to use the kinematic/dynamic minimum, centre and maximum parameters)")
                self.configure_failure = configure_failure_diagnostics(
                    self, 'range_calibration_file', p.range_calibration_file, error, 'vipro')
                return TransitionCallbackReturn.FAILURE
        self.runner = runner
        runner.request_catch_trial(bool(self.get_parameter('catch_trial').value))
        self.diagnostics = self.own(DiagnosticsReporter(self, hardware_id='vipro'))
        self.diagnostics.set_value('encoding', p.encoding)
        pairs = zip(pair_motor_ids(p.motor_ids), runner.quantities, strict=True)
        self.diagnostics.set_value('motors', ', '.join(f'{a}/{b}: {q}' for (a, b), q in pairs))
        # The running figures are formatted when /diagnostics goes out, not on every tick.
        self._catch_trial_now = self._ticked = False
        self.diagnostics.add_value_source(self._running_values)
        self._vibrotactile_pub = self.own(self.create_lifecycle_publisher(
            VibrotactileCommand, 'feedback/vibrotactile', qos.COMMAND)) if p.publish_vipro else None
        self._display_pub = self.own(self.create_lifecycle_publisher(
            HapticDisplayCommand, 'feedback/haptic_display', qos.COMMAND))
        self.own(self.create_subscription(JointState, 'robot/joint_states', self._on_joint_state,
                                          qos.SENSOR_SUBSCRIPTION))
        self.own(self.create_subscription(PoseStamped, 'robot/end_effector', self._on_pose,
                                          qos.SENSOR_SUBSCRIPTION))
        self.own(self.create_subscription(ContactEvent, 'robot/contacts', self._on_contact, qos.COMMAND))
        self.own(self.create_subscription(Bool, 'feedback/catch_trial', self._on_catch_trial, qos.COMMAND))
        for service in create_calibration_services(self, runner):
            self.own(service)
        self.timer = self.own(self.create_timer(1.0 / p.publish_rate, self._on_timer))
        self.timer.cancel()
        self.get_logger().info(f'{p.encoding} encoding of {runner.quantities} on motors '
                               f'{list(p.motor_ids)} at {p.publish_rate} Hz')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.timer.reset()  # first tick one period after activation
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.timer.cancel()
        return super().on_deactivate(state)

    def release(self) -> None:
        super().release()
        self.runner = None

    # Inputs -----------------------------------------------------------------------------
    def _take(self, topic: str, method, msg) -> list[tuple[str, str]]:
        try:
            return method(msg, self.clock_ns())
        except InvalidMessage as error:
            self.diagnostics.problem(f'{topic}.{error.cause}', f'{topic}: {error}')
            return []

    def _warn(self, topic: str, warnings: list[tuple[str, str]]) -> None:
        for cause, text in warnings:  # a used message's warning (a stream restarted on a time jump)
            self.diagnostics.problem(f'{topic}.{cause}', f'{topic}: {text}')

    def _on_joint_state(self, msg: JointState) -> None:
        self._warn(JOINT_STATES, self._take(JOINT_STATES, self.runner.joint_state, msg))

    def _on_pose(self, msg: PoseStamped) -> None:
        self._warn(END_EFFECTOR, self._take(END_EFFECTOR, self.runner.end_effector, msg))

    def _on_contact(self, msg: ContactEvent) -> None:
        self._take(CONTACTS, self.runner.contact, msg)

    def _on_catch_trial(self, msg: Bool) -> None:
        self._request_catch_trial(bool(msg.data))

    def _on_parameters_set(self, parameters: list[Parameter]) -> None:
        for parameter in parameters:
            if parameter.name == 'catch_trial':
                self._request_catch_trial(bool(parameter.value))

    def _request_catch_trial(self, on: bool) -> None:
        if self.runner is not None:
            index = self.runner.request_catch_trial(on)
            if index is not None:
                self.get_logger().info(f'catch trial {index} starts')

    # Output -----------------------------------------------------------------------------
    def _on_timer(self) -> None:
        tick = self.runner.tick(self.clock_ns())
        if self._vibrotactile_pub is not None:
            self._vibrotactile_pub.publish(VibrotactileCommand(
                header=header_message(Header, Time, tick.vibrotactile.stamp_ns),
                **vibrotactile_fields(tick.vibrotactile)))
        self._display_pub.publish(HapticDisplayCommand(
            header=header_message(Header, Time, tick.display.stamp_ns),
            **display_fields(tick.display, VibrationEvent, Time)))
        self._report(tick)

    def _report(self, tick: FeedbackTick) -> None:
        for stream in tick.went_stale:  # once per stale episode, not once per tick
            self.diagnostics.problem(f'stale_input.{stream}', f'no {stream} for input_timeout '
                                     f'{self.params.input_timeout} s: motors ramped off', WARN)
        for stream in tick.recovered:
            self.diagnostics.resolve(f'stale_input.{stream}')
        self._catch_trial_now = tick.vibrotactile.catch_trial
        self._ticked = True

    def _running_values(self) -> dict:
        """The diagnostics' running figures (and, once ticking, the summary), as of the last tick."""
        runner = self.runner
        if not self._ticked:
            return {}
        self.diagnostics.set_summary(OK, 'calibrating ranges' if runner.calibrator is not None else 'running')
        values = {'catch_trial': self._catch_trial_now, 'robot_still': runner.robot_still,
                  'catch_trials_played': runner.feedback.catch_trial_count,
                  'late_contact_events': runner.display.pulses.late_events}
        values.update({f'received.{topic}': count for topic, count in runner.received.items()})
        return values


main = main_for(VibrotactileNode)
