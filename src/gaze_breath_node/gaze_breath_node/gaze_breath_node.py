"""Executable ``gaze_breath_node``: gaze selection + diaphragmatic-respiration decoder (seed 002).

A lifecycle node over ``core.runner.GazeBreathRunner``: belt blocks -> breathing state,
gaze rays -> target selection, both -> the shared command for the planar XRA (rotation
towards the selected target, extension velocity from the breathing state). The runner
decides everything published; this module maps topics, the timer and diagnostics onto it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from geometry_msgs.msg import PointStamped, PoseStamped
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from std_msgs.msg import Empty

from gaze_breath_node.core.runner import (
    GazeBreathRunner,
    Outputs,
    fill_breathing_state,
    fill_selection,
)
from gaze_breath_node.parameters import SPECS
from srl_common import qos
from srl_common.commands import fill_command_message
from srl_common.diagnostics import OK, WARN, DiagnosticsReporter
from srl_common.lifecycle import ManagedNode, declare_autostart
from srl_common.node_log import NodeLog
from srl_common.node_main import ConfigurationError, main_for
from srl_common.parameters import declare_parameters
from srl_interfaces.msg import (
    BreathingState,
    CalibrationPhase,
    GazeRay,
    GazeSelection,
    GazeTargetArray,
    SampleBlock,
    SrlCommand,
)


class GazeBreathNode(ManagedNode):
    """Lifecycle node: entities made in ``on_configure`` are owned and destroyed at cleanup;
    each configure starts a new runner (uncalibrated, no selection)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('gaze_breath_node', **kwargs)
        self.params = declare_parameters(self, SPECS, on_change=self._on_parameters_changed)
        self.runner = self._new_runner()  # refuses bad parameters at start
        self.diagnostics = DiagnosticsReporter(self)
        self.log = NodeLog(self)  # the per-message path's log lines (rclpy's logger costs ms)
        # Filled and published per belt block (publishing copies them; every field is written).
        self._state_msg, self._command_msg = BreathingState(), SrlCommand()
        self.diagnostics.set_summary(WARN, 'not configured')
        # The runner's key figures, formatted when /diagnostics is published, not per message.
        self.diagnostics.add_value_source(lambda: self.runner.status())
        #: Messages handled per input (and timer ticks), used or refused.
        self.handled: dict[str, int] = {}
        declare_autostart(self)

    def _new_runner(self) -> GazeBreathRunner:
        try:
            return GazeBreathRunner(self.params)
        except ValueError as error:
            raise ConfigurationError(f'gaze_breath_node: {error}') from None

    def _on_parameters_changed(self, names: set[str]) -> None:
        """Run-time changes (range-checked, already in ``params``) take effect at once."""
        self.runner.apply_parameters()

    # -- lifecycle ---------------------------------------------------------------------

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.runner = self._new_runner()
        runner = self.runner
        self.state_publisher = self.own(
            self.create_lifecycle_publisher(BreathingState, 'breath/state', qos.COMMAND))
        self.selection_publisher = self.own(
            self.create_lifecycle_publisher(GazeSelection, 'gaze/selection', qos.LATCHED))
        self.command_publisher = self.own(
            self.create_lifecycle_publisher(SrlCommand, 'srl/command', qos.COMMAND))
        subscriptions = [
            (SampleBlock, 'breath/belt', runner.belt, qos.SENSOR_SUBSCRIPTION),
            (GazeTargetArray, 'gaze/targets', runner.targets, qos.LATCHED),
            (CalibrationPhase, 'srl/calibration/phase', runner.phase, qos.CALIBRATION_PHASE),
            (PoseStamped, 'robot/end_effector', runner.end_effector, qos.SENSOR_SUBSCRIPTION),
            (Empty, '~/clear_selection', lambda msg, now_ns: runner.clear(now_ns), qos.COMMAND),
        ]
        if self.params.auto_target:
            subscriptions.append((PointStamped, 'ur/target', runner.ur_target, qos.COMMAND))
        else:
            subscriptions.append((GazeRay, 'gaze/ray', runner.gaze, qos.SENSOR_SUBSCRIPTION))
        for msg_type, topic, handler, profile in subscriptions:
            self.own(self.create_subscription(msg_type, topic, self._callback(topic, handler), profile))
        self.own(self.create_timer(self.params.watchdog_period, self._on_tick))
        self.diagnostics.set_summary(WARN, 'configured, inactive')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        result = super().on_activate(state)
        self.diagnostics.set_summary(OK, 'active')
        self._publish(self.runner.activate(self._now()))
        return result

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.diagnostics.set_summary(WARN, 'inactive')
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.diagnostics.set_summary(WARN, 'not configured')
        # The runner's key figures, formatted when /diagnostics is published, not per message.
        self.diagnostics.add_value_source(lambda: self.runner.status())
        return super().on_cleanup(state)

    # -- runner <-> topics -------------------------------------------------------------

    def _now(self) -> int:
        return self.clock_ns()

    def _callback(self, name: str, handler: Callable[[Any, int], Outputs]) -> Callable[[Any], None]:
        def callback(msg: Any) -> None:
            self.handled[name] = self.handled.get(name, 0) + 1
            self._publish(handler(msg, self._now()))

        return callback

    def _on_tick(self) -> None:
        self.handled['tick'] = self.handled.get('tick', 0) + 1
        self._publish(self.runner.tick(self._now()))

    def _publish(self, out: Outputs) -> None:
        # States before commands: a subscriber that has a block's command has its state too.
        for state in out.states:
            self.state_publisher.publish(fill_breathing_state(self._state_msg, state))
        for selection in out.selections:
            self.selection_publisher.publish(fill_selection(GazeSelection(), selection))
        for command in out.commands:
            self.command_publisher.publish(fill_command_message(self._command_msg, command))
        d = self.diagnostics
        for problem in out.problems:
            d.problem(problem.cause, problem.message, problem.level)
        for cause in out.resolved:
            d.resolve(cause)
        for note in out.notes:
            self.log.info(note)


main = main_for(GazeBreathNode)
