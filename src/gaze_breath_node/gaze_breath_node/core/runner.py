"""The per-message glue of the gaze + respiration HMI, live and offline (seed 002; no rclpy).

``gaze_breath_node`` and the offline core ``gaze_breath_node.offline`` are thin adapters over
one ``GazeBreathRunner``: they hand it each message (an rclpy message live, a rosbags one
offline; fields are read by name) with the node's clock time in integer ns, and publish what
it returns. Nothing the node publishes is decided anywhere else.

- ``belt``: a ``SampleBlock`` (stamp = its FIRST sample's time; sample k at stamp + k / rate)
  through ``BeltStream`` (checks, baseline labelling from the phase markers, the decoder:
  filter, adaptive thresholds ``upper = mean + 0.5 (max - mean)``, ``lower = mean - 0.5
  (mean - min)``); one ``breath/state`` and one ``srl/command`` per accepted block, both
  stamped with the block's NEWEST sample time.
- ``gaze``: a ``GazeRay`` through the dwell-time ``GazeSelector``; a ``gaze/selection`` when
  the selection or the candidate under the gaze changes. Its stamp follows the time-jump rule
  (``srl_common.input_monitor.check_stamp``, tolerance ``time_jump_tolerance``): a ray stamped
  ahead of the node clock, or a little before the previous one, is refused (``time_future``,
  ``time_backwards``); one far before it restarts the dwell timer (warned, ``gaze.time_jump``,
  the selection kept), so no stamp locks the gaze.
- ``targets`` (``GazeTargetArray``), ``ur_target`` (``PointStamped``, with ``auto_target``:
  the trial's target is selected), ``clear`` (the operator) and ``activate``: the selection,
  stamped with the message (the node clock for one stamped beyond ``time_jump_tolerance`` ahead).
- ``end_effector``: the ``PoseStamped`` the extension command is computed from (fresh within
  ``input_timeout`` of the node's clock).
- ``phase``: ``CalibrationPhase`` markers (hmi ``gaze_breath``, phase ``baseline``).
- ``tick(now_ns)``: the node's timer (``watchdog_period``): while the belt is stale (none
  within ``input_timeout``, or none yet) a hold command stamped ``now_ns``; stale belt and
  end-effector inputs are reported once per episode (``srl_common.input_monitor``).

Each call returns an ``Outputs``: the messages' contents, the refusal (``InvalidMessage``:
``cause``, ``str()``) when the message was not used, and the problems to report once per cause.
A command is always emitted for an accepted block, valid or a hold (rotation 0.5, extension 0,
``valid`` false): no baseline, no selected target, no fresh end-effector pose
(``command.require_end_effector``), or a stale belt.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np

from gaze_breath_node.core.baseline import BaselineStats
from gaze_breath_node.core.belt_quality import (
    QUALITY_CLIPPED,
    QUALITY_FLAT,
    QUALITY_NAMES,
    QUALITY_SATURATED,
    quality_names,
)
from gaze_breath_node.core.belt_stream import BeltStream
from gaze_breath_node.core.command import DOF_EXTENSION, DOF_ROTATION, XraGeometry, xra_command
from gaze_breath_node.core.gaze_selection import GazeSelector, Target, check_targets
from gaze_breath_node.core.respiration import STATE_NAMES, STATE_REST, BaselineError, RespirationConfig
from gaze_breath_node.core.voluntary import VoluntaryConfig
from srl_common.calibration_phases import EVENT_BEGIN, PhaseError
from srl_common.commands import CommandOutput
from srl_common.conversions import (
    MODE_POSITION,
    MODE_VELOCITY,
    InvalidMessage,
    set_stamp,
    stamp_to_nanoseconds,
)
from srl_common.input_monitor import InputMonitor, check_stamp, time_jump_message

#: SrlCommand.SOURCE_GAZE_BREATH, the command's DoFs and their modes.
SOURCE = 'gaze_breath'
DOF_NAMES = (DOF_ROTATION, DOF_EXTENSION)
DOF_MODES = (MODE_POSITION, MODE_VELOCITY)
#: The hold: rotation at the span's centre, no extension.
HOLD_VALUES = (0.5, 0.0)
#: Problem levels (diagnostic_msgs/DiagnosticStatus WARN and ERROR).
WARN, ERROR = 1, 2


@dataclass(frozen=True)
class BreathingStateOutput:
    """One ``BreathingState``: stamp of the block's newest sample, the belt's frame."""

    stamp_ns: int
    frame_id: str
    filtered_signal: float
    upper_threshold: float
    lower_threshold: float
    state: int
    calibrated: bool
    breathing_rate: float = 0.0
    tidal_amplitude: float = 0.0
    quality: int = 0


@dataclass(frozen=True)
class SelectionOutput:
    """One ``GazeSelection``: the selected target (None: none) and the gaze's candidate."""

    stamp_ns: int
    frame_id: str
    target: Target | None
    candidate_id: str
    dwell_time: float


@dataclass(frozen=True)
class Problem:
    """A problem the node reports once per ``cause`` (diagnostics)."""

    cause: str
    message: str
    level: int = WARN


@dataclass
class Outputs:
    """What one message or tick produced."""

    states: list[BreathingStateOutput] = field(default_factory=list)
    selections: list[SelectionOutput] = field(default_factory=list)
    commands: list[CommandOutput] = field(default_factory=list)
    problems: list[Problem] = field(default_factory=list)
    resolved: list[str] = field(default_factory=list)  # causes that no longer apply
    notes: list[str] = field(default_factory=list)  # information for the log
    refusal: InvalidMessage | None = None  # the message was not used
    refused_input: str = ''  # which input refused it (belt, gaze, targets, ...)

    @property
    def refusal_key(self) -> str:
        """``<input>.<cause>`` of the refusal, as reported in diagnostics ('' if none)."""
        return f'{self.refused_input}.{self.refusal.cause}' if self.refusal is not None else ''


def _vector(msg: Any) -> np.ndarray:
    return np.array([msg.x, msg.y, msg.z], dtype=float)


def _limits(values: list[float]) -> tuple[float, float] | None:
    if not len(values):
        return None
    if len(values) != 2:
        raise ValueError(f'belt.limits needs (low, high) or nothing, got {list(values)}')
    return float(values[0]), float(values[1])


def respiration_config(p: SimpleNamespace) -> RespirationConfig:
    """The decoder's settings from the node's parameters; ValueError naming the parameters."""
    try:
        config = RespirationConfig(
            sample_rate_hz=p.belt_sample_rate, filter_type=p.filter_type, cutoff_hz=tuple(p.filter_cutoff),
            filter_order=p.filter_order, window_s=p.thresholds_window,
            update_period_s=p.thresholds_update_period, hysteresis=p.thresholds_hysteresis,
            min_state_duration_s=p.thresholds_min_state_duration,
            baseline_margin=p.thresholds_baseline_margin,
            baseline_min_duration_s=p.baseline_min_duration, require_baseline=p.baseline_required,
            criterion=p.thresholds_criterion, baseline_statistics=p.baseline_statistics,
            baseline_min_breaths=p.baseline_min_breaths, voluntary=VoluntaryConfig(
                margin=p.voluntary_margin, step_speed=p.voluntary_step_speed,
                plateau_window_s=p.voluntary_plateau_window, plateau_band=p.voluntary_plateau_band,
                settle_time_s=p.voluntary_settle_time, release=p.voluntary_release,
                slew_limit=p.voluntary_slew_limit, refractory_s=p.voluntary_refractory,
                max_hold_s=p.voluntary_max_hold),
            quality_window_s=p.quality_window, clip_fraction=p.quality_clip_fraction,
            clip_run=p.quality_clip_run, flat_window_s=p.quality_flat_window, flat_level=p.quality_flat_level,
            belt_limits=_limits(p.belt_limits))
        config.sos()
    except ValueError as error:
        raise ValueError(f'filter / threshold parameters: {error}') from None
    return config


def baseline_note(b: BaselineStats) -> str:
    """One line on a baseline: what the thresholds are set from."""
    text = (f'baseline of {b.duration_s:.1f} s: {b.breaths} breaths at {b.rate_per_min:.1f} /min, '
            f'tidal amplitude {b.tidal_amplitude:.4g}, excursions +{b.expansion:.4g} / -{b.contraction:.4g}, '
            f'max {b.maximum:.4g}, min {b.minimum:.4g} (belt units)')
    return text + (f'; {b.sighs} sigh{"s" * (b.sighs > 1)} ignored' if b.sighs else '')


def targets_from_parameters(ids: list[str], positions: list[float], radii: list[float]) -> list[Target]:
    """Targets from the ``targets.*`` parameters; ValueError if they disagree."""
    if len(positions) != 3 * len(ids) or len(radii) != len(ids):
        raise ValueError(
            f'targets.ids has {len(ids)} entries, so targets.positions needs {3 * len(ids)} values '
            f'(x, y, z each) and targets.radii {len(ids)}; got {len(positions)} and {len(radii)}')
    targets = [Target(i, np.array(positions[3 * k:3 * k + 3], dtype=float), float(r))
               for k, (i, r) in enumerate(zip(ids, radii, strict=True))]
    try:
        check_targets(targets)
    except InvalidMessage as error:
        raise ValueError(f'targets parameters: {error}') from None
    return targets


def fill_breathing_state(msg: Any, out: BreathingStateOutput) -> Any:
    """Write ``out`` into a ``BreathingState`` (rclpy or rosbags)."""
    set_stamp(msg.header.stamp, out.stamp_ns)
    msg.header.frame_id = out.frame_id
    msg.filtered_signal, msg.upper_threshold, msg.lower_threshold = (
        out.filtered_signal, out.upper_threshold, out.lower_threshold)
    msg.state, msg.calibrated = out.state, out.calibrated
    msg.breathing_rate, msg.tidal_amplitude = out.breathing_rate, out.tidal_amplitude
    msg.quality = out.quality
    return msg


def fill_selection(msg: Any, out: SelectionOutput) -> Any:
    """Write ``out`` into a ``GazeSelection`` (rclpy or rosbags; a fresh one: position 0)."""
    set_stamp(msg.header.stamp, out.stamp_ns)
    msg.header.frame_id = out.frame_id
    msg.selected = out.target is not None
    if out.target is not None:
        msg.target_id = out.target.id
        msg.target_position.x, msg.target_position.y, msg.target_position.z = (
            float(v) for v in out.target.position)
    msg.candidate_id, msg.dwell_time = out.candidate_id, float(out.dwell_time)
    return msg


def static_transform(values: Any) -> tuple[np.ndarray, np.ndarray]:
    """Rotation matrix R and translation t of ``end_effector.transform`` (x, y, z, qx, qy, qz,
    qw): a point p in the end-effector frame is R p + t in frame_id. ValueError for a wrong
    length or a quaternion far from unit norm."""
    values = np.asarray(values, dtype=float)
    if values.shape != (7,):
        raise ValueError(f'end_effector.transform needs 7 values (x, y, z, qx, qy, qz, qw), '
                         f'got {values.size}')
    norm = np.linalg.norm(values[3:])
    if not 0.9 < norm < 1.1:
        raise ValueError(f'end_effector.transform quaternion {values[3:].tolist()} is not a unit quaternion')
    x, y, z, w = values[3:] / norm
    rotation = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    return rotation, values[:3].copy()


class GazeBreathRunner:
    """Belt, gaze, targets, UR target, end effector and markers in; states, selections and
    commands out (see the module docstring). ``params``: the node's parameter namespace
    (``declare_parameters`` live, ``resolve_parameters`` offline); ValueError for a bad one."""

    def __init__(self, params: SimpleNamespace) -> None:
        p = self.params = params
        config = respiration_config(p)
        if len(p.xra_base_position) != 3:
            raise ValueError('xra.base_position needs 3 values (x, y, z)')
        self.geometry = XraGeometry(np.array(p.xra_base_position, dtype=float),
                                    math.radians(p.xra_heading), math.radians(p.xra_rotation_span))
        initial_targets = targets_from_parameters(p.targets_ids, p.targets_positions, p.targets_radii)
        self.stream = BeltStream(config, p.belt_rate_tolerance)
        self.selector = GazeSelector(p.gaze_dwell_time, p.gaze_tolerance, p.gaze_min_confidence)
        self.belt_monitor = InputMonitor(p.input_timeout)
        self._last_belt_ns: int | None = None
        self.end_effector_monitor = InputMonitor(p.input_timeout)
        self.end_effector_frame = p.end_effector_frame or p.frame_id
        self._mounting = static_transform(p.end_effector_transform)
        self.end_effector_position: np.ndarray | None = None
        self.blocks_processed = 0
        self.gaze_samples = 0
        self.late_blocks = 0
        self.last_block_size = 0
        self.last_state: BreathingStateOutput | None = None
        self._last_gaze_ns: int | None = None  # stamp of the latest accepted gaze ray
        self.command_status = 'hold: no belt block yet'
        self._last_candidate = ''
        self._quality_flags = 0
        self._time_reset = False
        self._moving = False  # the last command moved the extension (the gaze selection is locked)
        self._ur_point: np.ndarray | None = None  # the last UR trial's target point (auto_target)
        self._set_targets(initial_targets)

    @property
    def decoder(self) -> Any:
        return self.stream.decoder

    def apply_parameters(self) -> None:
        """Run-time parameter changes (already range-checked, set on ``params``) take effect."""
        p = self.params
        self.selector.dwell_time_s = float(p.gaze_dwell_time)
        self.selector.tolerance_m = float(p.gaze_tolerance)
        self.selector.min_confidence = float(p.gaze_min_confidence)
        self.stream.rate_tolerance = p.belt_rate_tolerance
        for monitor in (self.belt_monitor, self.end_effector_monitor):
            monitor.timeout_ns = round(p.input_timeout * 1e9)

    # -- inputs ------------------------------------------------------------------------

    def belt(self, msg: Any, now_ns: int) -> Outputs:
        out = Outputs()
        # A gap in the source's counter: blocks lost on the way (refused blocks are not).
        if self.stream.note_sequence(msg.sequence):
            out.problems.append(Problem('belt.dropped', f'belt blocks lost before sequence {msg.sequence}'))
        stamp_ns = stamp_to_nanoseconds(msg.header.stamp)
        tolerance_ns = round(self.params.time_jump_tolerance * 1e9)
        try:
            # A clock glitch (far future) is dropped without touching the stream; a far jump back
            # (a restarted bag or belt) restarts the stream's timing instead of locking it.
            if check_stamp(stamp_ns, self._last_belt_ns, now_ns, tolerance_ns, 'belt block'):
                out.problems.append(Problem('belt.time_jump', time_jump_message(
                    'belt block', stamp_ns, self._last_belt_ns, tolerance_ns, 'block timing restarted')))
                self.stream.restart_timing()
            result = self.stream.process(msg)
        except InvalidMessage as error:
            return self._refuse(out, 'belt', error, 'belt block dropped')
        self._last_belt_ns = stamp_ns
        if result.jumped_s is not None:
            self._time_reset = True
            out.problems.append(Problem('belt.time_reset', (
                f'belt time base jumped by {result.jumped_s:+.3f} s and stayed there: belt stream reset'
                + (' (the baseline recording under way was dropped: record it again)'
                   if result.baseline_abandoned else ''))))
        elif self._time_reset:  # decoding on the new time base: the next jump is reported again
            self._time_reset = False
            out.resolved.append('belt.time_reset')
        for baseline in result.baselines:
            if isinstance(baseline, BaselineError):
                out.problems.append(Problem('baseline', f'baseline refused: {baseline}', ERROR))
            else:
                out.resolved.append('baseline')
                out.notes.append(baseline_note(baseline))
        if self.belt_monitor.received(now_ns, result.last_ns):
            out.resolved.append('belt.stale')
        if now_ns - result.last_ns > self.belt_monitor.timeout_ns:
            self.late_blocks += 1
            out.problems.append(Problem('belt.late', 'belt blocks arrive later than input_timeout'))
        self.blocks_processed += 1
        self.last_block_size = result.times_ns.size
        decoded = result.output
        # The thresholds that applied to the newest sample (none yet: 0, not calibrated).
        ready = math.isfinite(decoded.upper[-1]) and math.isfinite(decoded.lower[-1])
        self._quality(out, decoded.quality)
        state = BreathingStateOutput(
            result.last_ns, str(msg.header.frame_id), float(decoded.filtered[-1]),
            float(decoded.upper[-1]) if ready else 0.0, float(decoded.lower[-1]) if ready else 0.0,
            decoded.state, self.decoder.calibrated and ready, float(decoded.breathing_rate),
            float(decoded.tidal_amplitude), int(decoded.quality))
        self.last_state = state
        out.states.append(state)
        self._command(out, result.last_ns, decoded.state, now_ns)
        return out

    def gaze(self, msg: Any, now_ns: int) -> Outputs:
        out = Outputs()
        stamp_ns = stamp_to_nanoseconds(msg.header.stamp)
        confidence = float(msg.confidence)
        try:
            self._check_frame(msg, 'gaze ray')
            if not math.isfinite(confidence):
                raise InvalidMessage('non_finite', 'gaze confidence is not finite')
            locked = self._moving and self.params.gaze_lock_while_moving
            tolerance_ns = round(self.params.time_jump_tolerance * 1e9)
            jumped = check_stamp(stamp_ns, self._last_gaze_ns, now_ns, tolerance_ns, 'gaze ray')
            if jumped:  # a new time base: the old dwell timer means nothing in it
                self.selector.restart_timing()
            state = self.selector.update(stamp_ns * 1e-9, _vector(msg.origin), _vector(msg.direction),
                                         confidence, locked=locked)
        except InvalidMessage as error:
            return self._refuse(out, 'gaze', error, 'gaze sample dropped')
        if jumped:
            out.problems.append(Problem('gaze.time_jump', time_jump_message(
                'gaze ray', stamp_ns, self._last_gaze_ns, tolerance_ns,
                'dwell timer restarted, selection kept')))
        self._last_gaze_ns = stamp_ns
        self.gaze_samples += 1
        if state.changed or state.candidate_id != self._last_candidate:
            out.selections.append(self._selection(stamp_ns, state.candidate_id, state.dwell_time))
        self._last_candidate = state.candidate_id
        return out

    def targets(self, msg: Any, now_ns: int) -> Outputs:
        out = Outputs()
        try:
            self._check_frame(msg, 'target set')
            self._set_targets([Target(str(t.id), _vector(t.position), float(t.radius)) for t in msg.targets])
        except InvalidMessage as error:
            return self._refuse(out, 'targets', error, 'target set ignored')
        out.resolved.append('targets.target_ids')
        out.selections.append(self._selection(self._echo_stamp(msg, now_ns), '', 0.0))
        return out

    def ur_target(self, msg: Any, now_ns: int) -> Outputs:
        """The UR trial's target point: with ``auto_target`` the target that contains it is
        selected (the simplified planar XRA, seed 002: orientation set to the trial's target)."""
        out = Outputs()
        try:
            self._check_frame(msg, 'UR target')
            point = _vector(msg.point)
            if not np.isfinite(point).all():
                raise InvalidMessage('non_finite', 'UR target point is not finite')
            inside = [(float(np.linalg.norm(t.position - point)), t) for t in self.selector.targets
                      if np.linalg.norm(t.position - point) <= t.radius]
            if not inside:
                raise InvalidMessage('unknown_target', (
                    f'UR target {point.tolist()} lies in none of the targets '
                    f'{[t.id for t in self.selector.targets]}'))
        except InvalidMessage as error:
            return self._refuse(out, 'ur_target', error, 'UR target ignored')
        self._ur_point = point
        self.selector.select(min(inside, key=lambda item: item[0])[1].id)
        out.selections.append(self._selection(self._echo_stamp(msg, now_ns), '', 0.0))
        return out

    def end_effector(self, msg: Any, now_ns: int) -> Outputs:
        out = Outputs()
        p = msg.pose.position
        # On floats (100 Hz from the robot: numpy's per-call cost would be most of the work).
        x, y, z = float(p.x), float(p.y), float(p.z)
        try:
            frame = str(msg.header.frame_id)
            if frame != self.end_effector_frame and frame != self.params.frame_id:
                raise InvalidMessage('frame', (
                    f'end-effector pose in frame {frame!r}, expected {self.end_effector_frame!r} '
                    f'(end_effector.frame, with end_effector.transform into {self.params.frame_id!r}) or '
                    f'{self.params.frame_id!r}: set end_effector.frame and end_effector.transform'))
            if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
                raise InvalidMessage('non_finite', 'end-effector position is not finite')
        except InvalidMessage as error:
            return self._refuse(out, 'end_effector', error, 'end-effector pose ignored')
        position = np.array([x, y, z])
        if frame != self.params.frame_id:  # the robot's pose frame, mounted on the body
            rotation, translation = self._mounting
            position = rotation @ position + translation
        self.end_effector_position = position
        if self.end_effector_monitor.received(now_ns, stamp_to_nanoseconds(msg.header.stamp)):
            out.resolved.append('end_effector.stale')
        return out

    def phase(self, msg: Any, now_ns: int) -> Outputs:
        out = Outputs()
        try:
            baseline_marker = self.stream.add_marker(msg)
        except PhaseError as error:
            return self._refuse(out, 'calibration', InvalidMessage('phase', str(error)),
                                'calibration marker ignored')
        if baseline_marker and int(msg.event) == EVENT_BEGIN:
            out.notes.append('baseline phase: breathe normally')
        return out

    def clear(self, now_ns: int) -> Outputs:
        """The operator clears the selection."""
        out = Outputs()
        if self.selector.clear():
            out.notes.append('selection cleared by the operator')
        self._last_candidate = ''
        out.selections.append(self._selection(now_ns, '', 0.0))
        return out

    def activate(self, now_ns: int) -> Outputs:
        """The node went active: it states its selection (latched)."""
        return Outputs(selections=[self._selection(now_ns, '', 0.0)])

    def tick(self, now_ns: int) -> Outputs:
        out = Outputs()
        if self.end_effector_monitor.check(now_ns):
            out.problems.append(Problem('end_effector.stale', 'no end-effector pose within input_timeout'))
        if self._fresh(self.belt_monitor, now_ns):
            return out
        if self.belt_monitor.check(now_ns):
            out.problems.append(Problem('belt.stale', 'no belt block within input_timeout: holding'))
        self._command(out, now_ns, STATE_REST, now_ns, stale='belt input stale')
        return out

    # -- decisions ---------------------------------------------------------------------

    def _quality(self, out: Outputs, flags: int) -> None:
        """Clipping, saturation and a flat belt: reported while they last (once per episode)."""
        if not (flags or self._quality_flags):  # nothing raised nor to resolve (most blocks)
            self._quality_flags = flags
            return
        q = self.decoder.quality
        texts = {
            QUALITY_CLIPPED: f'belt clipped: {100 * q.clipped_share:.0f} % of the last '
                             f'{q.config.window_s:g} s at the ADC limits (loosen the belt or lower the gain)',
            QUALITY_SATURATED: f'belt saturated: {100 * q.saturated_share:.0f} % of the last '
                               f'{q.config.window_s:g} s at or beyond belt.limits',
            QUALITY_FLAT: f'belt flat: no movement for {q.config.flat_window_s:g} s (belt off, loose or '
                          f'disconnected?)',
        }
        for bit, text in texts.items():
            cause = f'belt.{QUALITY_NAMES[bit]}'
            if flags & bit:
                out.problems.append(Problem(cause, text))
            elif self._quality_flags & bit:
                out.resolved.append(cause)
        self._quality_flags = flags

    def _refuse(self, out: Outputs, what: str, error: InvalidMessage, text: str) -> Outputs:
        out.refusal, out.refused_input = error, what
        out.problems.append(Problem(f'{what}.{error.cause}', f'{text}: {error}'))
        return out

    def _check_frame(self, msg: Any, what: str) -> None:
        frame_id = str(msg.header.frame_id)
        if frame_id != self.params.frame_id:
            raise InvalidMessage('frame', f'{what} in frame {frame_id!r}, this node works in '
                                 f'{self.params.frame_id!r} (no tf here)')

    def _set_targets(self, targets: list[Target]) -> None:
        self.selector.set_targets(targets)
        self._last_candidate = ''
        if self.params.auto_target and targets:
            # The UR trial's target when one was named and the new set still contains it.
            inside = [] if self._ur_point is None else [
                t for t in targets if np.linalg.norm(t.position - self._ur_point) <= t.radius]
            chosen = min(inside, key=lambda t: np.linalg.norm(t.position - self._ur_point)) if inside else (
                self.selector.selected or targets[0])
            self.selector.select(chosen.id)

    def _echo_stamp(self, msg: Any, now_ns: int) -> int:
        """The stamp of a selection a target set or UR target caused: the message's, or the node
        clock for one stamped more than time_jump_tolerance ahead of it (a clock glitch: a
        selection stamped 2038 would outlive every later one, and one past 2038 fits no Time)."""
        stamp_ns = stamp_to_nanoseconds(msg.header.stamp)
        ahead = now_ns > 0 and stamp_ns > now_ns + round(self.params.time_jump_tolerance * 1e9)
        return now_ns if ahead else stamp_ns

    def _selection(self, stamp_ns: int, candidate_id: str, dwell_time: float) -> SelectionOutput:
        return SelectionOutput(int(stamp_ns), self.params.frame_id, self.selector.selected, candidate_id,
                               float(dwell_time))

    @staticmethod
    def _fresh(monitor: InputMonitor, now_ns: int) -> bool:
        return monitor.last_ns is not None and now_ns - monitor.last_ns <= monitor.timeout_ns

    def _hold_reason(self, end_effector: np.ndarray | None) -> str | None:
        if not self.decoder.calibrated:
            return 'no baseline recorded yet'
        if self.selector.selected is None:
            return 'no target selected'
        if end_effector is None and self.params.command_require_end_effector:
            return 'no fresh end-effector pose'
        return None

    def _command(self, out: Outputs, stamp_ns: int, state: int, now_ns: int,
                 stale: str | None = None) -> None:
        p, target = self.params, self.selector.selected
        end_effector = (self.end_effector_position if self._fresh(self.end_effector_monitor, now_ns)
                        else None)
        reason = stale or self._hold_reason(end_effector)
        values = HOLD_VALUES
        if reason is None:
            command = xra_command(state, end_effector, target.position, self.geometry, p.command_speed,
                                  p.command_arrival_tolerance, p.command_approach_distance)
            values = (command.rotation, command.extension)
            if command.rotation_clipped:
                out.problems.append(Problem('target_outside_span', (
                    f'target {target.id} lies outside the XRA rotation span: rotation clipped')))
        self.command_status = 'valid' if reason is None else f'hold: {reason}'
        self._moving = reason is None and values[1] != 0.0
        out.commands.append(CommandOutput.make(
            stamp_ns, SOURCE, DOF_NAMES, DOF_MODES, values, reason is None, frame_id=p.frame_id,
            target_id=target.id if target is not None else '',
            target=None if target is None else np.array(target.position, dtype=float)))

    def status(self) -> dict[str, str]:
        """The node's key figures for /diagnostics."""
        state, selected = self.last_state, self.selector.selected
        values = {
            'state': STATE_NAMES[state.state] if state else '(no block yet)',
            'calibrated': str(bool(state and state.calibrated)),
            'upper_threshold': f'{state.upper_threshold:.6g}' if state else '',
            'lower_threshold': f'{state.lower_threshold:.6g}' if state else '',
            'selection': selected.id if selected is not None else '(none)',
            'command': self.command_status,
            'dropped_chunks': str(self.stream.lost_blocks),
            'late_chunks': str(self.late_blocks),
            'belt_rate_hz': f'{self.belt_monitor.rate_hz * self.last_block_size:.1f}',
            'criterion': self.params.thresholds_criterion,
            'breathing_rate_per_min': f'{state.breathing_rate:.1f}' if state else '',
            'tidal_amplitude': f'{state.tidal_amplitude:.4g}' if state else '',
            'quality': ', '.join(quality_names(state.quality)) or 'good' if state else '',
            'clipped_share': f'{self.decoder.quality.clipped_share:.3f}',
            'belt_time_resets': str(self.stream.resets),
            'baseline': baseline_note(self.decoder.baseline) if self.decoder.baseline else '(none)',
        }
        voluntary = self.decoder.voluntary
        if voluntary is not None:
            values['manoeuvres'] = str(voluntary.activations)
            values['rejected'] = ', '.join(f'{k} {n}' for k, n in sorted(voluntary.rejections.items())) or '0'
        return values
