"""The per-message logic of the IKNS and EKNS decoders, once (no rclpy, no rosbags).

``ikns_node`` / ``ekns_node`` (live) and ``ikns_node.offline`` (over a bag) are thin adapters
over these runners, so they cannot drift apart. A runner takes the messages themselves
(duck-typed: an rclpy message or a rosbags dataclass, read with ``srl_common.conversions``)
and the node's clock in integer ns, and returns a ``Step``: the commands to publish (holds
included), the refused messages (``InvalidMessage``: ``.cause``, ``str()``), other problems
and resolved causes for the diagnostics, log lines, and a calibration outcome.

For each joint state (``joint_state``): the time-jump rule
(``srl_common.input_monitor.check_stamp``, tolerance ``time_jump_tolerance``) refuses a stamp
ahead of the node clock (``time_future``) or a little older than the last accepted one
(``time_backwards``), and restarts the stream (the velocity filter) on a stamp far older
(``time_jump``, warned, the joint state used), so no stamp ever locks the decoder; the sample
is read by joint name, plausible angles and velocities only (IKNS: q and q-dot, velocities from
the message or the Kalman filter; EKNS: the foot angle theta); IKNS takes the hand position
from the arm model or, with ``use_hand_pose``, from the newest ``human/hand_pose`` within
``hand_pose_timeout`` of the joint state (else refused, ``hand_pose_stale``); while
collecting the sample is stored; the command is eq. 2 (IKNS, ``IknsDecoder``) or eq. 4
(EKNS, f = theta / theta-hat capped to [0, 1]) through the output mapping, one per joint
state, with its stamp. A refused message, an uncalibrated decoder, stale input (``tick``)
and deactivation send the hold: ``valid = false`` with the hold value, stamped with the
last accepted stamp.

Calibration: a BEGIN phase marker of this HMI starts collecting (or ``start_calibration``);
with ``auto_compute`` the calibration is computed on the first sample after the END that
closes ``n_clusters`` points (IKNS) or ``ekns_repetitions`` repetitions (EKNS), since
samples up to the END may still be in flight on the other topic; it is saved to
``calibration_file`` (unless the runner is built with ``save_calibrations=False``, as
offline) and used at once.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ikns_node.core.arm_model import ArmParameters, HumanArmModel
from ikns_node.core.calibration import CalibrationError, CalibrationSettings
from ikns_node.core.calibration_io import load_ekns, load_ikns, save_ekns, save_ikns
from ikns_node.core.decoder import IknsDecoder
from ikns_node.core.decoder import warm_up as warm_up_decoder
from ikns_node.core.ekns import EknsCalibrationError, foot_signal
from ikns_node.core.mappings import OutputMapping
from ikns_node.core.samples import read_arm_sample
from ikns_node.core.samples import warm_up as warm_up_samples
from ikns_node.core.sessions import EknsSession, IknsSession
from ikns_node.core.velocity import JointVelocityEstimator
from srl_common.calibration_files import CalibrationFileError
from srl_common.calibration_phases import EVENT_BEGIN, PhaseError
from srl_common.commands import CommandOutput
from srl_common.conversions import (
    PLAUSIBLE_JOINT_POSITION_RAD,
    InvalidMessage,
    JointNameMap,
    stamp_to_nanoseconds,
)
from srl_common.input_monitor import InputMonitor, check_stamp, time_jump_message

#: Diagnostic levels (``diagnostic_msgs/DiagnosticStatus``; srl_common.diagnostics needs rclpy).
WARN, ERROR = 1, 2


@dataclass(frozen=True)
class Problem:
    """A problem for the diagnostics (reported once per cause), other than a refused message."""

    cause: str
    message: str
    level: int = WARN


@dataclass(frozen=True)
class CalibrationOutcome:
    """A computed (``ok``) or refused calibration: message, summary and the file written."""

    ok: bool
    message: str
    summary: dict[str, Any] = field(default_factory=dict)
    path: str = ''


@dataclass
class Step:
    """What the node does for one message, timer tick or request."""

    commands: list[CommandOutput] = field(default_factory=list)
    refused: list[InvalidMessage] = field(default_factory=list)
    problems: list[Problem] = field(default_factory=list)
    resolved: list[str] = field(default_factory=list)
    logs: list[tuple[str, str]] = field(default_factory=list)  # ('info' | 'warning' | 'error', text)
    calibration: CalibrationOutcome | None = None


class DecoderRunner(abc.ABC):
    """Stamp checks, stale input, output mapping and the calibration workflow of one decoder.

    ``params`` is any namespace with the node's parameter names (the declared values live,
    ``resolve_parameters`` offline); call ``parameters_changed`` after changing one.
    """

    mode = ''  # 'ikns' or 'ekns': the command source and the phase markers' hmi
    needed_parameter = ''  # closed phases that complete a calibration

    def __init__(self, params: Any, save_calibrations: bool = True) -> None:
        self.params = params
        self.save_calibrations = save_calibrations
        self.calibration: Any = None
        self.collecting = False
        self.session_label = ''
        self._auto_after: int | None = None
        self.session = self.new_session()
        self.monitor = InputMonitor(params.input_timeout)
        self.parameters_changed()
        self.reset_input()

    # Hooks ------------------------------------------------------------------------------
    @abc.abstractmethod
    def new_session(self) -> Any: ...

    @abc.abstractmethod
    def read(self, msg: Any, stamp_ns: int) -> tuple:
        """The sample of a joint state; raises ``InvalidMessage``."""

    def complete(self, stamp_ns: int, sample: tuple) -> tuple:
        """The session row of an accepted sample; may raise ``InvalidMessage``."""
        return sample

    @abc.abstractmethod
    def decode(self, row: tuple) -> float:
        """The control signal in [0, 1] of a row (counts clipped samples)."""

    @abc.abstractmethod
    def compute(self, label: str) -> Any: ...

    @abc.abstractmethod
    def load(self, path: str) -> Any: ...

    @abc.abstractmethod
    def save(self, path: str, calibration: Any) -> Path: ...

    @abc.abstractmethod
    def expected(self) -> dict[str, Any]:
        """What a calibration session must hold (the StartCalibration summary)."""

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) the decoder's kernels: at configure, so that no
        message callback pays for it."""

    def reset_stream(self) -> None:
        """Forget per-stream state (filters, the last hand pose)."""

    def restart_filters(self) -> None:
        """The joint states' clock jumped back: restart what integrates over their stamps."""

    # State ------------------------------------------------------------------------------
    def parameters_changed(self) -> None:
        """Re-derive what the writable parameters feed (the rest are read at use time)."""
        self.mapping = OutputMapping(self.params.output_mapping, self.params.orientation_range_fraction)
        self._dof_names, self._dof_modes = (self.mapping.dof_name,), (int(self.mapping.mode),)
        self.monitor.timeout_ns = round(self.params.input_timeout * 1e9)
        estimator = getattr(self, 'estimator', None)
        if estimator is not None:  # the Kalman filter reads its noise at each update
            estimator.position_noise = self.params.kalman_position_noise
            estimator.acceleration_noise = self.params.kalman_acceleration_noise

    def reset_input(self) -> None:
        """A fresh input stream (activation): stamps, rate, stale state and counters."""
        self.last_stamp_ns = 0
        self.monitor.reset()
        self.decoded = self.clipped = self.outside = 0
        self.reset_stream()

    @property
    def tick_period_ns(self) -> int:
        """The node's timer period, input_timeout / 2: stale input is seen within 1.5 timeouts."""
        return round(self.params.input_timeout / 2 * 1e9)

    @property
    def calibrated(self) -> bool:
        return self.calibration is not None

    def status(self) -> dict[str, Any]:
        """The diagnostics' key values."""
        decoded = max(self.decoded, 1)
        return {'calibration_loaded': self.calibrated, 'input_rate_hz': round(self.monitor.rate_hz, 1),
                'stale_input': self.monitor.stale, 'clipped_fraction': round(self.clipped / decoded, 3),
                'calibration_samples': len(self.session.samples)}

    # Commands ---------------------------------------------------------------------------
    def command(self, stamp_ns: int, control: float | None) -> CommandOutput:
        """``CommandOutput.make(stamp_ns, mode, [dof_name], [dof mode], [value], valid)``, built
        from the mapping's tuples at once (one command per joint state)."""
        valid = control is not None and math.isfinite(control)
        value = self.mapping.value(control) if valid else self.mapping.hold_value()
        return CommandOutput(int(stamp_ns), self.mode, self._dof_names, self._dof_modes,
                             np.array([value], dtype=np.float64), valid, 1.0 if valid else 0.0)

    def hold(self) -> CommandOutput:
        """The hold command (valid = false) at the last accepted stamp."""
        return self.command(self.last_stamp_ns, None)

    # Messages ---------------------------------------------------------------------------
    def joint_state(self, msg: Any, now_ns: int) -> Step:
        """One joint state (``human/joint_states`` or ``human/foot_joint_states``) at ``now_ns``."""
        step = Step()
        stamp_ns = stamp_to_nanoseconds(msg.header.stamp)
        tolerance_ns = round(self.params.time_jump_tolerance * 1e9)
        try:
            if check_stamp(stamp_ns, self.last_stamp_ns or None, now_ns, tolerance_ns, 'joint state'):
                # Before the sample enters the filter: its state belongs to the old time base.
                step.problems.append(Problem('time_jump', time_jump_message(
                    'joint state', stamp_ns, self.last_stamp_ns, tolerance_ns, 'velocity filter reset')))
                self.restart_filters()
            sample = self.read(msg, stamp_ns)
        except InvalidMessage as error:
            return self._refuse(step, error)
        if self.monitor.received(now_ns, stamp_ns):
            step.resolved.append('stale_input')
        self.last_stamp_ns = stamp_ns
        try:
            row = self.complete(stamp_ns, sample)
        except InvalidMessage as error:
            self._refuse(step, error)
        else:
            self._use_row(step, stamp_ns, row)
        if self.collecting and self.params.auto_compute:
            self._maybe_auto_compute(step, stamp_ns)
        return step

    def _refuse(self, step: Step, error: InvalidMessage) -> Step:
        step.refused.append(error)
        step.commands.append(self.hold())
        return step

    def _use_row(self, step: Step, stamp_ns: int, row: tuple) -> None:
        if self.collecting and not self.session.add(stamp_ns, *row):
            step.problems.append(Problem('calibration_full', 'calibration sample buffer is full '
                                         '(max_calibration_samples): compute the calibration'))
        control = None
        if self.calibrated:
            self.decoded += 1
            control = self.decode(row)
        step.commands.append(self.command(stamp_ns, control))

    def tick(self, now_ns: int) -> Step:
        """The node's timer (every input_timeout / 2): one hold when the input goes stale."""
        step = Step()
        if self.monitor.check(now_ns):
            step.problems.append(Problem('stale_input', f'no human input for more than '
                                         f'{self.params.input_timeout} s: the command is invalid'))
            step.commands.append(self.hold())
        return step

    def phase(self, msg: Any) -> Step:
        """One ``srl/calibration/phase`` marker."""
        step = Step()
        if msg.hmi != self.mode:
            return step
        if not self.collecting and int(msg.event) == EVENT_BEGIN:
            self.start_calibration('calibration phase markers')
            step.logs.append(('info', 'calibration phase markers received: collecting samples'))
        if not self.collecting:
            return step
        try:
            segment = self.session.phases.add_marker(msg, stamp_to_nanoseconds(msg.header.stamp))
        except PhaseError as error:
            step.problems.append(Problem('phase_markers', f'calibration phase markers refused: {error}'))
            return step
        if segment is not None and self.params.auto_compute and (
                self.session.points_recorded() >= getattr(self.params, self.needed_parameter)):
            self._auto_after = segment.end_ns
        return step

    # Calibration ------------------------------------------------------------------------
    def start_calibration(self, label: str) -> tuple[str, dict[str, Any]]:
        self.session = self.new_session()
        self.collecting = True
        self.session_label = label
        self._auto_after = None
        return f'collecting calibration samples for {label!r}', self.expected()

    def stop_calibration(self) -> tuple[str, dict[str, Any]]:
        was, self.collecting = self.collecting, False
        return ('stopped collecting' if was else 'was not collecting',
                {'samples': len(self.session.samples), 'phases_closed': len(self.session.phases.segments),
                 'points_or_repetitions': self.session.points_recorded()})

    def _maybe_auto_compute(self, step: Step, stamp_ns: int) -> None:
        if self._auto_after is None or stamp_ns <= self._auto_after:
            return
        self._auto_after = None
        computed = self.compute_calibration('')
        outcome = computed.calibration
        step.problems += computed.problems
        step.resolved += computed.resolved
        step.logs.append(('info' if outcome.ok else 'error', f'automatic calibration: {outcome.message}'))
        step.calibration = outcome

    def compute_calibration(self, output_path: str = '') -> Step:
        """Compute from the session, save (``output_path`` or ``calibration_file``) and use."""
        step = Step()
        self.collecting = False
        try:
            calibration = self.compute(self.session_label)
        except (CalibrationError, EknsCalibrationError) as error:
            step.problems.append(Problem('calibration_refused', f'calibration refused: {error}'))
            step.calibration = CalibrationOutcome(False, str(error))
            return step
        step.resolved.append('calibration_refused')
        path = output_path or self.params.calibration_file
        written = str(self.save(path, calibration)) if path and self.save_calibrations else ''
        self.calibration = calibration
        message = f'calibration computed and in use; saved to {written}' if written else (
            'calibration computed and in use; not saved (set calibration_file or output_path)'
            if self.save_calibrations else 'calibration computed and in use (offline: not saved)')
        step.calibration = CalibrationOutcome(True, message, calibration.summary(), written)
        return step

    def load_calibration(self, path: str = '') -> tuple[str, dict[str, Any]]:
        """Load and use ``path`` (default ``calibration_file``); raises ``ValueError`` to refuse."""
        path = path or self.params.calibration_file
        if not path:
            raise ValueError('no path given and calibration_file is empty: pass the file to load')
        self.calibration = self.load(path)
        return f'loaded {path}', self.calibration.summary()

    def load_configured(self) -> Step:
        """Configure: load ``calibration_file`` if it exists (raises ``ValueError`` for an unusable
        one); a path without a file leaves the decoder uncalibrated until a calibration runs."""
        step, path = Step(), self.params.calibration_file
        if path and Path(path).is_file():
            self.load_calibration(path)
            step.logs.append(('info', f'calibration loaded from {path}'))
        elif path:
            step.logs.append(('warning', f'calibration file {path} does not exist yet: decoding starts once '
                              'a calibration is computed (StartCalibration / phase markers, then '
                              'ComputeCalibration) or loaded'))
        return step


class IknsRunner(DecoderRunner):
    """IKNS (seed 000, section 4, eq. 2): the 7 arm joints and the hand position."""

    mode = 'ikns'
    needed_parameter = 'n_clusters'

    def __init__(self, params: Any, save_calibrations: bool = True) -> None:
        if len(params.joint_names) != 7:
            raise ValueError(f'joint_names lists {len(params.joint_names)} joints, the arm model has 7: '
                             'list one name per joint')
        self.arm = HumanArmModel(ArmParameters(params.upper_arm_length, params.forearm_length,
                                               params.hand_length))
        self.joint_map = JointNameMap(list(params.joint_names))
        self.decoder: IknsDecoder | None = None
        super().__init__(params, save_calibrations)

    def warm_up(self) -> None:
        self.estimator.warm_up()
        warm_up_samples()
        warm_up_decoder()

    def new_session(self) -> IknsSession:
        return IknsSession(tuple(self.params.joint_names), self.params.max_calibration_samples)

    def reset_stream(self) -> None:
        self.hand: tuple[int, np.ndarray] | None = None  # stamp and position of the last hand pose
        self.restart_filters()

    def restart_filters(self) -> None:
        # The hand pose stays: its own stamp decides whether it is fresh for the next joint state.
        p = self.params
        self.estimator = JointVelocityEstimator(len(p.joint_names), p.kalman_position_noise,
                                                p.kalman_acceleration_noise)

    def hand_pose(self, msg: Any) -> Step:
        """One ``human/hand_pose`` (used with ``use_hand_pose``)."""
        step = Step()
        p = msg.pose.position
        position = np.array([p.x, p.y, p.z], dtype=float)
        if not np.isfinite(position).all():
            step.refused.append(InvalidMessage('hand_pose_non_finite', 'hand pose contains NaN or infinity'))
            return step
        self.hand = (stamp_to_nanoseconds(msg.header.stamp), position)
        return step

    def read(self, msg: Any, stamp_ns: int) -> tuple:
        return read_arm_sample(self.joint_map, self.estimator, msg, stamp_ns, self.params.velocity_source)

    def complete(self, stamp_ns: int, sample: tuple) -> tuple:
        q, qdot = sample
        if not self.params.use_hand_pose:
            return q, qdot, self.arm.hand_position(q)
        if self.hand is None or abs(stamp_ns - self.hand[0]) > self.params.hand_pose_timeout * 1e9:
            raise InvalidMessage('hand_pose_stale', 'no human/hand_pose within hand_pose_timeout of the '
                                 'joint state: publish the hand pose or set use_hand_pose to false')
        return q, qdot, self.hand[1]

    def _use_row(self, step: Step, stamp_ns: int, row: tuple) -> None:
        if self.params.use_hand_pose:
            step.resolved.append('hand_pose_stale')
        super()._use_row(step, stamp_ns, row)

    def decode(self, row: tuple) -> float:
        q, _, hand = row
        decoded = self.decoder.decode(q, hand)
        self.clipped += decoded.clipped
        self.outside += decoded.outside_hull
        return decoded.control

    def status(self) -> dict[str, Any]:
        return {**super().status(), 'outside_hull_fraction': round(self.outside / max(self.decoded, 1), 3)}

    @property
    def calibration(self) -> Any:
        return None if self.decoder is None else self.decoder.calibration

    @calibration.setter
    def calibration(self, calibration: Any) -> None:
        self.decoder = None if calibration is None else IknsDecoder(calibration)

    def settings(self) -> CalibrationSettings:
        p = self.params
        return CalibrationSettings(
            n_clusters=p.n_clusters, rho=p.rho, pca_threshold=p.pca_threshold, two_pc_rule=p.two_pc_rule,
            max_iterations=p.max_iterations, min_cluster_samples=p.min_cluster_samples,
            min_velocity_rms=p.min_velocity_rms, range_percentile=p.range_percentile, seed=p.kmeans_seed,
            restarts=p.kmeans_restarts)

    def compute(self, label: str) -> Any:
        return self.session.compute(self.settings(), self.arm.parameters.as_dict(), label)

    def load(self, path: str) -> Any:
        calibration = load_ikns(path, tuple(self.params.joint_names))
        # The hand positions of the file came from its arm model unless the hand pose is measured.
        if calibration.arm_parameters and not self.params.use_hand_pose and (
                calibration.arm_parameters != self.arm.parameters.as_dict()):
            raise CalibrationFileError(
                f'calibration file {path} was made with arm segments {calibration.arm_parameters}, '
                f'the node models {self.arm.parameters.as_dict()}: set the segment lengths to the '
                'file\'s or re-run the calibration')
        return calibration

    def save(self, path: str, calibration: Any) -> Path:
        return save_ikns(path, calibration)

    def expected(self) -> dict[str, Any]:
        return {'hmi': 'ikns', 'phase': 'point', 'points': self.params.n_clusters, 'seconds_per_point': 5,
                'joints': list(self.params.joint_names)}


class EknsRunner(DecoderRunner):
    """EKNS (seed 000, experiment 4, eq. 4): the foot dorsiflexion angle."""

    mode = 'ekns'
    needed_parameter = 'ekns_repetitions'

    def __init__(self, params: Any, save_calibrations: bool = True) -> None:
        self.joint_map = JointNameMap([params.foot_joint])
        super().__init__(params, save_calibrations)

    def new_session(self) -> EknsSession:
        return EknsSession(self.params.foot_joint, self.params.max_calibration_samples)

    def read(self, msg: Any, stamp_ns: int) -> tuple:
        return (float(self.joint_map.read(msg, 'position', limit=PLAUSIBLE_JOINT_POSITION_RAD)[0]),)

    def decode(self, row: tuple) -> float:
        control = foot_signal(row[0], self.calibration.mean_maximum)
        self.clipped += control in (0.0, 1.0)
        return control

    def compute(self, label: str) -> Any:
        return self.session.compute(self.params.ekns_repetitions, label)

    def load(self, path: str) -> Any:
        return load_ekns(path, self.params.foot_joint)

    def save(self, path: str, calibration: Any) -> Path:
        return save_ekns(path, calibration)

    def expected(self) -> dict[str, Any]:
        return {'hmi': 'ekns', 'phase': 'max_dorsiflexion', 'repetitions': self.params.ekns_repetitions,
                'joint': self.params.foot_joint}


RUNNERS: dict[str, type[DecoderRunner]] = {'ikns': IknsRunner, 'ekns': EknsRunner}
