"""Executable ``emg_node``: HD-EMG NMF decoder publishing a 2-DoF velocity command.

Subscribes ``emg/raw`` (SampleBlock, S x 192 at 2048 Hz) and ``srl/calibration/phase``;
publishes ``srl/command`` (SrlCommand, source emg, DoFs dof1/dof2 in MODE_VELOCITY) and,
optionally, ``emg/envelope``. Calibration services ``~/start_calibration``,
``~/stop_calibration``, ``~/compute_calibration``, ``~/load_calibration``
(``srl_common.calibration_service``). A thin adapter: every per-message decision is
``emg_node.core.runner.EmgRunner``'s (the offline core ``emg_node.offline`` runs the same),
times are the node's clock (``use_sim_time`` for replays); parameters in
``emg_node.parameters``.
"""

from __future__ import annotations

from pathlib import Path

from rclpy.lifecycle import TransitionCallbackReturn

from emg_node.core.channel_quality import channel_problems
from emg_node.core.runner import EmgRunner, Step, fill_envelope_message
from emg_node.parameters import PARAMETERS, settings
from srl_common import qos
from srl_common.calibration_service import configure_failure_diagnostics, create_calibration_services
from srl_common.commands import fill_command_message
from srl_common.diagnostics import OK, WARN, DiagnosticsReporter
from srl_common.lifecycle import ManagedNode, declare_autostart
from srl_common.node_log import NodeLog
from srl_common.node_main import main_for
from srl_common.parameters import declare_parameters
from srl_interfaces.msg import CalibrationPhase, SampleBlock, SrlCommand


class EmgNode(ManagedNode):
    """Lifecycle node: ``emg/raw`` and phase markers into ``EmgRunner``, its outputs published."""

    def __init__(self, **kwargs) -> None:
        super().__init__('emg_node', **kwargs)
        self.p = declare_parameters(self, PARAMETERS)
        self.settings = settings(self.p)  # ParameterError: exit code 2 with the fix
        self.runner: EmgRunner | None = None
        self._active = False
        self.commands_published = self.envelopes_published = 0
        self.configure_failure = None  # why the last configure failed, on /diagnostics
        self.log = NodeLog(self)  # the per-message path's log lines (rclpy's logger costs ms)
        # Filled and published per block (publishing copies them; every field is written).
        self._command_msg, self._envelope_msg = SrlCommand(), SampleBlock()
        declare_autostart(self)

    # -- lifecycle ------------------------------------------------------------------------

    def on_configure(self, state) -> TransitionCallbackReturn:
        if self.configure_failure is not None:
            self.configure_failure.destroy()
            self.configure_failure = None
        s = self.settings
        self.runner = EmgRunner(s, self.get_name())
        self.diagnostics = self.own(DiagnosticsReporter(self, hardware_id='hd_emg'))
        self.command_publisher = self.own(
            self.create_lifecycle_publisher(SrlCommand, 'srl/command', qos.COMMAND))
        self.envelope_publisher = (self.own(self.create_lifecycle_publisher(
            SampleBlock, 'emg/envelope', qos.SENSOR_PUBLICATION)) if s.publish_envelope else None)
        for entity in (
            self.create_subscription(SampleBlock, 'emg/raw', self._on_block, qos.SENSOR_SUBSCRIPTION),
            self.create_subscription(CalibrationPhase, 'srl/calibration/phase', self._on_phase,
                                     qos.CALIBRATION_PHASE),
            *create_calibration_services(self, self),
            self.create_timer(s.tick_period_s, self._on_tick),
            self.create_timer(1.0, self._update_statistics),
        ):
            self.own(entity)
        self._statistics = (self._now(), 0, 0, 0)
        self.diagnostics.set_value('excluded_channels', '[]')
        self.diagnostics.set_summary(WARN, 'no calibration loaded: call ~/load_calibration or calibrate')
        path = s.calibration_file
        if path and Path(path).is_file():
            try:
                self.runner.load_calibration(path)
            except ValueError as error:
                self.get_logger().error(f'cannot configure: {error}; or set calibration_file to another '
                                        'file (empty: start uncalibrated)')
                self.release()
                self.configure_failure = configure_failure_diagnostics(self, 'calibration_file', path, error,
                                                                       'hd_emg')
                return TransitionCallbackReturn.FAILURE
            self._in_use()
        elif path:
            self.get_logger().info(f'calibration_file {path} does not exist yet: uncalibrated until '
                                   '~/compute_calibration writes it or ~/load_calibration loads one')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        self._active = True
        return super().on_activate(state)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self._active = False
        return super().on_deactivate(state)

    def release(self) -> None:
        self._active = False
        super().release()

    # -- runner <-> topics ----------------------------------------------------------------

    def _now(self) -> int:
        return self.clock_ns()

    def _on_block(self, msg: SampleBlock) -> None:
        if self._active:
            self._publish(self.runner.block(msg, self._now()))

    def _on_phase(self, msg: CalibrationPhase) -> None:
        self._publish(self.runner.phase(msg, self._now()))

    def _on_tick(self) -> None:
        if self._active:
            self._publish(self.runner.tick(self._now()))

    def _publish(self, step: Step) -> None:
        for problem in step.problems:
            self.diagnostics.problem(problem.cause, problem.message)
        for cause in step.resolved:
            self.diagnostics.resolve(cause)
        for note in step.notes:
            self.log.info(note)
        # The command first: the robot waits on it; the envelope (192 channels) is for viewers.
        for command in step.commands:
            self.command_publisher.publish(fill_command_message(self._command_msg, command))
            self.commands_published += 1
        for envelope in step.envelopes:
            self.envelope_publisher.publish(fill_envelope_message(self._envelope_msg, envelope))
            self.envelopes_published += 1

    def _update_statistics(self) -> None:
        r, (then, samples, frames, saturated) = self.runner, self._statistics
        now = self._now()
        if now > then:
            rate = (r.samples_received - samples) / ((now - then) * 1e-9)
            self.diagnostics.set_value('input_rate_hz', round(rate, 1))
        decoded = r.frames_decoded - frames
        self.diagnostics.set_value('saturation_fraction',
                                   round((r.saturated_frames - saturated) / decoded, 4) if decoded else 0.0)
        self.diagnostics.set_value('dropped_blocks', r.dropped_blocks)
        self.diagnostics.set_value('collecting_frames', r.session.frame_count if r.session else 0)
        self._statistics = (now, r.samples_received, r.frames_decoded, r.saturated_frames)

    # -- calibration services (srl_common.calibration_service handler) -------------------

    def start_calibration(self, session_label: str) -> tuple[str, dict]:
        return self.runner.start_calibration(session_label, self._now())

    def stop_calibration(self) -> tuple[str, dict]:
        return self.runner.stop_calibration()

    def compute_calibration(self, output_path: str) -> tuple[str, dict, str]:
        try:
            result = self.runner.compute_calibration(output_path)
        except ValueError as error:
            self.get_logger().warning(f'calibration refused: {error}')
            raise
        self._in_use()
        return result

    def load_calibration(self, path: str) -> tuple[str, dict]:
        try:
            result = self.runner.load_calibration(path)
        except ValueError as error:
            self.get_logger().error(str(error))
            raise
        self._in_use()
        return result

    def _in_use(self) -> None:
        calibration = self.runner.calibration
        self.diagnostics.set_value('excluded_channels', calibration.excluded_channels)
        # The bad channels of the calibration in use, once per cause with where and why.
        stale = [c for c in self.diagnostics.tracker.problems if c.startswith(('bad_channel_', 'grid_'))]
        for cause in stale:
            self.diagnostics.resolve(cause)
        for cause, message in channel_problems(calibration.quality, calibration.layout):
            self.diagnostics.problem(cause, message)
        self.diagnostics.set_value('bad_channels', ', '.join(
            f'{fault["channel"]}: {fault["cause"]}' for fault in calibration.quality.get('bad_channels', [])))
        self.diagnostics.set_summary(OK, f'calibrated ({calibration.session_label})')
        self.get_logger().info(f'calibration in use; excluded channels {calibration.excluded_channels}')


main = main_for(EmgNode)
