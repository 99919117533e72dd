"""Executable ``gaze_breath_node``: gaze selection + diaphragmatic-respiration decoder (seed 002).

A lifecycle node over the core in ``gaze_breath_node.core``: belt chunks -> breathing state,
gaze rays -> target selection, both -> the shared command for the planar XRA (rotation
towards the selected target, extension velocity from the breathing state).
"""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from std_msgs.msg import Empty

from gaze_breath_node.core.belt_stream import BeltStream
from gaze_breath_node.core.command import DOF_EXTENSION, DOF_ROTATION, XraGeometry, xra_command
from gaze_breath_node.core.gaze_selection import GazeSelector, Target, check_targets
from gaze_breath_node.core.respiration import STATE_NAMES, BaselineError, BaselineStats, RespirationConfig
from gaze_breath_node.parameters import SPECS
from srl_common import qos
from srl_common.calibration_phases import PhaseError
from srl_common.conversions import (
    MODE_POSITION,
    MODE_VELOCITY,
    InvalidMessage,
    fill_command,
    set_stamp,
    stamp_to_nanoseconds,
)
from srl_common.diagnostics import ERROR, OK, WARN, DiagnosticsReporter
from srl_common.lifecycle import ManagedNode, declare_autostart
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

HMI = SrlCommand.SOURCE_GAZE_BREATH
DOF_NAMES = (DOF_ROTATION, DOF_EXTENSION)
DOF_MODES = (MODE_POSITION, MODE_VELOCITY)


def _vector(msg) -> np.ndarray:
    return np.array([msg.x, msg.y, msg.z], dtype=float)


def targets_from_parameters(ids, positions, radii) -> list[Target]:
    """Targets from the ``targets.*`` parameters; ConfigurationError if they disagree."""
    if len(positions) != 3 * len(ids) or len(radii) != len(ids):
        raise ConfigurationError(
            f'gaze_breath_node: targets.ids has {len(ids)} entries, so targets.positions needs '
            f'{3 * len(ids)} values (x, y, z each) and targets.radii {len(ids)}; got '
            f'{len(positions)} and {len(radii)}')
    targets = [Target(i, np.array(positions[3 * k:3 * k + 3], dtype=float), float(r))
               for k, (i, r) in enumerate(zip(ids, radii, strict=True))]
    try:
        check_targets(targets)
    except InvalidMessage as error:
        raise ConfigurationError(f'gaze_breath_node: targets parameters: {error}') from None
    return targets


class GazeBreathNode(ManagedNode):
    """Lifecycle node: entities made in ``on_configure`` are owned and destroyed at cleanup."""

    def __init__(self, **kwargs) -> None:
        super().__init__('gaze_breath_node', **kwargs)
        self.params = p = declare_parameters(self, SPECS)
        try:
            self.respiration_config = RespirationConfig(
                sample_rate_hz=p.belt_sample_rate, filter_type=p.filter_type,
                cutoff_hz=tuple(p.filter_cutoff), filter_order=p.filter_order,
                window_s=p.thresholds_window, update_period_s=p.thresholds_update_period,
                hysteresis=p.thresholds_hysteresis,
                min_state_duration_s=p.thresholds_min_state_duration,
                baseline_margin=p.thresholds_baseline_margin,
                baseline_min_duration_s=p.baseline_min_duration, require_baseline=p.baseline_required)
            self.respiration_config.sos()
        except ValueError as error:
            raise ConfigurationError(f'gaze_breath_node: filter / threshold parameters: {error}') from None
        if len(p.xra_base_position) != 3:
            raise ConfigurationError('gaze_breath_node: xra.base_position needs 3 values (x, y, z)')
        self.initial_targets = targets_from_parameters(p.targets_ids, p.targets_positions, p.targets_radii)
        self.geometry = XraGeometry(np.array(p.xra_base_position, dtype=float),
                                    math.radians(p.xra_heading), math.radians(p.xra_rotation_span))
        self.diagnostics = DiagnosticsReporter(self)
        self.diagnostics.set_summary(WARN, 'not configured')
        self.chunks_processed = 0
        self.gaze_samples = 0
        self.add_post_set_parameters_callback(self._on_parameters_set)
        declare_autostart(self)

    def _on_parameters_set(self, parameters) -> None:
        """Run-time changes (already checked against their ranges) take effect at once."""
        for parameter in parameters:
            setattr(self.params, parameter.name.replace('.', '_'), parameter.value)
        if hasattr(self, 'selector'):
            p = self.params
            self.selector.dwell_time_s = p.gaze_dwell_time
            self.selector.tolerance_m = p.gaze_tolerance
            self.selector.min_confidence = p.gaze_min_confidence
            self.stream.rate_tolerance = p.belt_rate_tolerance

    # -- lifecycle ---------------------------------------------------------------------

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        p = self.params
        self.stream = BeltStream(self.respiration_config, p.belt_rate_tolerance)
        self.decoder = self.stream.decoder
        self.selector = GazeSelector(p.gaze_dwell_time, p.gaze_tolerance, p.gaze_min_confidence)
        self._belt_receipt_ns: int | None = None
        self._end_effector: tuple[np.ndarray, int] | None = None
        self._samples_since_report = 0
        self._report_start_ns = self.get_clock().now().nanoseconds
        self.late_chunks = 0
        self._set_targets(self.initial_targets)

        self.state_publisher = self.own(
            self.create_lifecycle_publisher(BreathingState, 'breath/state', qos.COMMAND))
        self.selection_publisher = self.own(
            self.create_lifecycle_publisher(GazeSelection, 'gaze/selection', qos.LATCHED))
        self.command_publisher = self.own(
            self.create_lifecycle_publisher(SrlCommand, 'srl/command', qos.COMMAND))
        subscriptions = [
            (SampleBlock, 'breath/belt', self._on_belt, qos.SENSOR_SUBSCRIPTION),
            (GazeTargetArray, 'gaze/targets', self._on_targets, qos.LATCHED),
            (CalibrationPhase, 'srl/calibration/phase', self._on_phase, qos.CALIBRATION_PHASE),
            (PoseStamped, 'robot/end_effector', self._on_end_effector, qos.SENSOR_SUBSCRIPTION),
            (Empty, '~/clear_selection', self._on_clear, qos.COMMAND),
        ]
        if not p.auto_target:
            subscriptions.append((GazeRay, 'gaze/ray', self._on_gaze, qos.SENSOR_SUBSCRIPTION))
        for msg_type, topic, callback, profile in subscriptions:
            self.own(self.create_subscription(msg_type, topic, callback, profile))
        self.own(self.create_timer(p.watchdog_period, self._watchdog))
        self.diagnostics.set_summary(WARN, 'configured, inactive')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        result = super().on_activate(state)
        self.diagnostics.set_summary(OK, 'active')
        self._publish_selection(self.get_clock().now().nanoseconds, '', 0.0)
        return result

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.diagnostics.set_summary(WARN, 'inactive')
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.diagnostics.set_summary(WARN, 'not configured')
        return super().on_cleanup(state)

    # -- belt --------------------------------------------------------------------------

    def _on_belt(self, msg: SampleBlock) -> None:
        # Gaps in the source's counter are blocks lost on the way (refused blocks are not).
        if self.stream.note_sequence(msg.sequence):
            self.diagnostics.problem('belt.dropped', f'belt blocks lost before sequence {msg.sequence}')
        try:
            result = self.stream.process(msg)
        except InvalidMessage as error:
            self.diagnostics.problem(f'belt.{error.cause}', f'belt block dropped: {error}')
            return
        for baseline in result.baselines:
            self._report_baseline(baseline)
        now_ns = self.get_clock().now().nanoseconds
        self._belt_receipt_ns = now_ns
        if (now_ns - result.last_ns) * 1e-9 > self.params.input_timeout:
            self.late_chunks += 1
            self.diagnostics.problem('belt.late', 'belt blocks arrive later than input_timeout')
        self.chunks_processed += 1
        self._samples_since_report += result.times_ns.size
        self._publish_state(msg.header.frame_id, result.last_ns, result.output)
        self._publish_command(result.last_ns, result.output.state)

    def _report_baseline(self, baseline: BaselineStats | BaselineError) -> None:
        if isinstance(baseline, BaselineError):
            self.diagnostics.problem('baseline', f'baseline refused: {baseline}', ERROR)
            return
        self.diagnostics.resolve('baseline')
        self.get_logger().info(
            f'baseline of {baseline.duration_s:.1f} s: mean {baseline.mean:.4g}, '
            f'max {baseline.maximum:.4g}, min {baseline.minimum:.4g} (belt units)')

    def _on_phase(self, msg: CalibrationPhase) -> None:
        try:
            baseline_marker = self.stream.add_marker(msg)
        except PhaseError as error:
            self.diagnostics.problem('calibration.phase', f'calibration marker ignored: {error}')
            return
        if baseline_marker and msg.event == CalibrationPhase.EVENT_BEGIN:
            self.get_logger().info('baseline phase: breathe normally')

    # -- gaze, targets, end effector -------------------------------------------------------

    def _frame_ok(self, frame_id: str, what: str) -> bool:
        if frame_id == self.params.frame_id:
            return True
        self.diagnostics.problem(f'{what}.frame', (
            f'{what} in frame {frame_id!r}, this node works in {self.params.frame_id!r} '
            f'(no tf here): ignored'))
        return False

    def _on_gaze(self, msg: GazeRay) -> None:
        if not self._frame_ok(msg.header.frame_id, 'gaze'):
            return
        stamp_ns = stamp_to_nanoseconds(msg.header.stamp)
        confidence = float(msg.confidence)
        try:
            if not math.isfinite(confidence):
                raise InvalidMessage('non_finite', 'gaze confidence is not finite')
            state = self.selector.update(stamp_ns * 1e-9, _vector(msg.origin), _vector(msg.direction),
                                         confidence)
        except InvalidMessage as error:
            self.diagnostics.problem(f'gaze.{error.cause}', f'gaze sample dropped: {error}')
            return
        self.gaze_samples += 1
        if state.changed or state.candidate_id != self._last_candidate:
            self._publish_selection(stamp_ns, state.candidate_id, state.dwell_time)
        self._last_candidate = state.candidate_id

    def _on_targets(self, msg: GazeTargetArray) -> None:
        if not self._frame_ok(msg.header.frame_id, 'targets'):
            return
        targets = [Target(t.id, _vector(t.position), float(t.radius)) for t in msg.targets]
        try:
            self._set_targets(targets)
        except InvalidMessage as error:
            self.diagnostics.problem(f'targets.{error.cause}', f'target set ignored: {error}')
            return
        self.diagnostics.resolve('targets.target_ids')
        self._publish_selection(stamp_to_nanoseconds(msg.header.stamp), '', 0.0)

    def _set_targets(self, targets: list[Target]) -> None:
        self.selector.set_targets(targets)
        self._last_candidate = ''
        if self.params.auto_target and targets:
            self.selector.select(targets[0].id)

    def _on_clear(self, msg: Empty) -> None:
        if self.selector.clear():
            self.get_logger().info('selection cleared by the operator')
        self._publish_selection(self.get_clock().now().nanoseconds, '', 0.0)

    def _on_end_effector(self, msg: PoseStamped) -> None:
        if not self._frame_ok(msg.header.frame_id, 'end_effector'):
            return
        position = _vector(msg.pose.position)
        if not np.isfinite(position).all():
            self.diagnostics.problem('end_effector.non_finite', 'end-effector position is not finite')
            return
        self._end_effector = (position, self.get_clock().now().nanoseconds)

    # -- outputs -----------------------------------------------------------------------

    def _fresh_end_effector(self) -> np.ndarray | None:
        if self._end_effector is None:
            return None
        position, received_ns = self._end_effector
        age = (self.get_clock().now().nanoseconds - received_ns) * 1e-9
        return position if age <= self.params.input_timeout else None

    def _publish_state(self, frame_id: str, stamp_ns: int, output) -> None:
        msg = BreathingState()
        set_stamp(msg.header.stamp, stamp_ns)
        msg.header.frame_id = frame_id
        ready = self.decoder.thresholds_ready
        msg.filtered_signal = float(output.filtered[-1])
        msg.upper_threshold = float(output.upper[-1]) if ready else 0.0
        msg.lower_threshold = float(output.lower[-1]) if ready else 0.0
        msg.state = output.state
        msg.calibrated = self.decoder.calibrated and ready
        self.state_publisher.publish(msg)
        d = self.diagnostics
        d.set_value('state', STATE_NAMES[output.state])
        d.set_value('calibrated', msg.calibrated)
        d.set_value('upper_threshold', f'{msg.upper_threshold:.6g}')
        d.set_value('lower_threshold', f'{msg.lower_threshold:.6g}')
        d.set_value('dropped_chunks', self.stream.lost_blocks)
        d.set_value('late_chunks', self.late_chunks)

    def _publish_selection(self, stamp_ns: int, candidate_id: str, dwell_time: float) -> None:
        msg = GazeSelection()
        set_stamp(msg.header.stamp, stamp_ns)
        msg.header.frame_id = self.params.frame_id
        target = self.selector.selected
        msg.selected = target is not None
        if target is not None:
            msg.target_id = target.id
            msg.target_position.x, msg.target_position.y, msg.target_position.z = (
                float(v) for v in target.position)
        msg.candidate_id, msg.dwell_time = candidate_id, float(dwell_time)
        self.selection_publisher.publish(msg)
        self.diagnostics.set_value('selection', target.id if target is not None else '(none)')

    def _hold_reason(self, end_effector: np.ndarray | None) -> str | None:
        if not self.decoder.calibrated:
            return 'no baseline recorded yet'
        if self.selector.selected is None:
            return 'no target selected'
        if end_effector is None and self.params.command_require_end_effector:
            return 'no fresh end-effector pose'
        return None

    def _publish_command(self, stamp_ns: int, state: int, stale: str | None = None) -> None:
        end_effector = self._fresh_end_effector()
        reason = stale or self._hold_reason(end_effector)
        target = self.selector.selected
        rotation, extension = 0.5, 0.0
        if reason is None:
            command = xra_command(state, end_effector, target.position, self.geometry,
                                  self.params.command_speed, self.params.command_arrival_tolerance,
                                  self.params.command_approach_distance)
            rotation, extension = command.rotation, command.extension
            if command.rotation_clipped:
                self.diagnostics.problem('target_outside_span', (
                    f'target {target.id} lies outside the XRA rotation span: rotation clipped'))
        msg = SrlCommand()
        set_stamp(msg.header.stamp, stamp_ns)
        msg.header.frame_id = self.params.frame_id
        fill_command(msg, source=HMI, dof_names=DOF_NAMES, dof_modes=DOF_MODES,
                     values=np.array([rotation, extension]), valid=reason is None)
        if target is not None:
            msg.has_target, msg.target_id = True, target.id
            msg.target.x, msg.target.y, msg.target.z = (float(v) for v in target.position)
        self.command_publisher.publish(msg)
        self.diagnostics.set_value('command', 'valid' if reason is None else f'hold: {reason}')

    def _watchdog(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        elapsed = (now_ns - self._report_start_ns) * 1e-9
        if elapsed >= 1.0:
            self.diagnostics.set_value('belt_rate_hz', f'{self._samples_since_report / elapsed:.1f}')
            self._samples_since_report, self._report_start_ns = 0, now_ns
        if self._belt_receipt_ns is not None and (
                now_ns - self._belt_receipt_ns) * 1e-9 <= self.params.input_timeout:
            self.diagnostics.resolve('belt.stale')
            return
        if self._belt_receipt_ns is not None:
            self.diagnostics.problem('belt.stale', 'no belt block within input_timeout: holding')
        self._publish_command(now_ns, 0, stale='belt input stale')


main = main_for(GazeBreathNode)
