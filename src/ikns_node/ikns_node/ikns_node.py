"""Executable ``ikns_node``: the IKNS decoder of the task arm, or (``mode:=ekns``) the foot.

A managed node. Configure declares the subscriptions, the command publisher, the
calibration services and loads ``calibration_file`` when it exists (a file of another schema
or joint set fails the transition with a message saying what to do; no file leaves the node
uncalibrated, publishing ``valid = false`` until a calibration is computed or loaded).
Activate starts publishing; deactivate publishes a final invalid (hold) command first.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import yaml
from geometry_msgs.msg import PoseStamped
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from sensor_msgs.msg import JointState

from ikns_node.core.arm_model import HUMAN_ARM_JOINTS, ArmParameters, HumanArmModel
from ikns_node.core.calibration import CalibrationError, CalibrationSettings
from ikns_node.core.calibration_io import load_ekns, load_ikns, save_ekns, save_ikns
from ikns_node.core.decoder import IknsDecoder
from ikns_node.core.ekns import EknsCalibration, EknsCalibrationError, foot_signal
from ikns_node.core.mappings import MAPPINGS, OutputMapping
from ikns_node.core.samples import VELOCITY_SOURCES, read_arm_sample
from ikns_node.core.sessions import EknsSession, IknsSession
from ikns_node.core.velocity import JointVelocityEstimator
from srl_common import qos
from srl_common.calibration_files import CalibrationFileError
from srl_common.calibration_phases import PhaseError
from srl_common.conversions import InvalidMessage, JointNameMap, fill_command, set_stamp, stamp_to_nanoseconds
from srl_common.diagnostics import ERROR, OK, WARN, DiagnosticsReporter
from srl_common.lifecycle import ManagedNode, declare_autostart
from srl_common.node_main import ConfigurationError, main_for
from srl_common.parameters import ParameterSpec, declare_parameters
from srl_interfaces.msg import CalibrationPhase, SrlCommand
from srl_interfaces.srv import ComputeCalibration, LoadCalibration, StartCalibration, StopCalibration

PARAMETERS = [
    ParameterSpec('mode', 'ikns', 'ikns: null space of the task arm; ekns: foot dorsiflexion (eq. 4)',
                  choices=('ikns', 'ekns'), read_only=True),
    ParameterSpec('joint_names', list(HUMAN_ARM_JOINTS),
                  'names of the 7 arm joints in human/joint_states, in the model\'s chain order',
                  read_only=True),
    ParameterSpec('upper_arm_length', 0.30, 'shoulder to elbow', 'm', 0.05, 0.8, read_only=True),
    ParameterSpec('forearm_length', 0.27, 'elbow to wrist', 'm', 0.05, 0.8, read_only=True),
    ParameterSpec('hand_length', 0.08, 'wrist to the hand point', 'm', 0.01, 0.4, read_only=True),
    ParameterSpec('use_hand_pose', False,
                  'hand position from human/hand_pose (true) or the arm model\'s kinematics (false)',
                  read_only=True),
    ParameterSpec('hand_pose_timeout', 0.1, 'oldest usable hand pose, relative to the joint state',
                  's', 0.001, 5.0),
    ParameterSpec('calibration_file', '', 'calibration to load at configure and write after '
                  'ComputeCalibration (empty: keep computed calibrations in memory only)'),
    ParameterSpec('n_clusters', 10, 'k-means clusters N (calibration points, seed: 10)', '', 4, 64),
    ParameterSpec('rho', 0.05, 'eq. 1 neighbourhood radius around each centroid', 'm', 0.001, 1.0),
    ParameterSpec('pca_threshold', 0.8, 'PC1 explained-variance fraction of the 80 % rule', '', 0.5, 1.0),
    ParameterSpec('two_pc_rule', 'first', 'below pca_threshold: keep PC1, combine PC1 and PC2, or refuse',
                  choices=('first', 'combined', 'refuse')),
    ParameterSpec('max_iterations', 100, 'k-means iteration cap', '', 1, 10000),
    ParameterSpec('kmeans_restarts', 10, 'random draws of the seed\'s initialisation (best kept)',
                  '', 1, 100),
    ParameterSpec('kmeans_seed', 0, 'random seed of the k-means initialisation', '', 0, 2**31 - 1),
    ParameterSpec('min_cluster_samples', 30, 'fewest samples within rho per cluster', '', 3, 100000),
    ParameterSpec('min_velocity_rms', 0.02, 'least joint-velocity RMS that counts as motion', 'rad/s',
                  0.0, 10.0),
    ParameterSpec('range_percentile', 0.0, 'm_j, M_j as the p and 100-p percentiles (0: min and max)',
                  '%', 0.0, 49.0),
    ParameterSpec('output_mapping', 'closure', 'command DoF: closure, velocity, orientation or radius',
                  choices=MAPPINGS),
    ParameterSpec('orientation_range_fraction', 0.9,
                  'fraction of the signal range mapped to -100..100 deg (orientation mapping)', '', 0.1, 1.0),
    ParameterSpec('velocity_source', 'auto', 'joint velocities: JointState.velocity when filled (auto), '
                  'always the message, or always the Kalman filter', choices=VELOCITY_SOURCES),
    ParameterSpec('kalman_position_noise', 0.005, 'Kalman filter joint angle noise', 'rad', 1e-6, 1.0),
    ParameterSpec('kalman_acceleration_noise', 2.0, 'Kalman filter white acceleration density',
                  'rad/s^2', 1e-3, 1e4),
    ParameterSpec('input_timeout', 0.25, 'input older than this makes the command invalid', 's', 0.01, 10.0),
    ParameterSpec('foot_joint', 'ankle_dorsiflexion', 'EKNS: joint of human/foot_joint_states holding '
                  'the dorsiflexion angle (rad, positive = toes up)', read_only=True),
    ParameterSpec('ekns_repetitions', 10, 'EKNS: maximal dorsiflexions in the calibration', '', 1, 100),
    ParameterSpec('auto_compute', True, 'compute the calibration as soon as the phase markers have '
                  'closed n_clusters points (ikns) or ekns_repetitions repetitions (ekns)'),
    ParameterSpec('max_calibration_samples', 200000, 'samples kept while collecting', '', 100, 10000000),
]


class IknsNode(ManagedNode):
    """IKNS / EKNS decoder: human/joint_states (or foot) in, srl/command out."""

    def __init__(self, node_name: str = 'ikns_node', **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self.params = declare_parameters(self, PARAMETERS)
        self.ekns = self.params.mode == 'ekns'
        if not self.ekns and len(self.params.joint_names) != len(HUMAN_ARM_JOINTS):
            raise ConfigurationError(
                f'{self.get_name()}: joint_names lists {len(self.params.joint_names)} joints, the arm '
                f'model has {len(HUMAN_ARM_JOINTS)} ({", ".join(HUMAN_ARM_JOINTS)}): list one name per joint')
        self.arm = HumanArmModel(ArmParameters(self.params.upper_arm_length, self.params.forearm_length,
                                               self.params.hand_length))
        self.joint_map = JointNameMap([self.params.foot_joint] if self.ekns else self.params.joint_names)
        self.decoder: IknsDecoder | None = None
        self.ekns_calibration: EknsCalibration | None = None
        self.session = self._new_session()
        self.collecting = False
        self.session_label = ''
        self.samples_received = 0
        self.commands_published = 0
        self._active = False
        self._auto_pending_after: int | None = None
        self.command_publisher = None
        self.stale_timer = None
        self.diagnostics: DiagnosticsReporter | None = None
        self._reset_input_state()
        declare_autostart(self)

    # ------------------------------------------------------------------ lifecycle

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.diagnostics = self.own(DiagnosticsReporter(self))
        self.command_publisher = self.own(
            self.create_lifecycle_publisher(SrlCommand, 'srl/command', qos.COMMAND))
        input_topic = 'human/foot_joint_states' if self.ekns else 'human/joint_states'
        for entity in (
            self.create_subscription(JointState, input_topic, self._on_joint_state, qos.SENSOR_SUBSCRIPTION),
            self.create_subscription(CalibrationPhase, 'srl/calibration/phase', self._on_phase,
                                     qos.CALIBRATION_PHASE),
            self.create_service(StartCalibration, '~/start_calibration', self._on_start),
            self.create_service(StopCalibration, '~/stop_calibration', self._on_stop),
            self.create_service(ComputeCalibration, '~/compute_calibration', self._on_compute),
            self.create_service(LoadCalibration, '~/load_calibration', self._on_load),
        ):
            self.own(entity)
        if self.params.use_hand_pose and not self.ekns:
            self.own(self.create_subscription(
                PoseStamped, 'human/hand_pose', self._on_hand_pose, qos.SENSOR_SUBSCRIPTION))
        self.stale_timer = self.own(self.create_timer(self.params.input_timeout / 2, self._check_stale))
        self._update_summary()
        path = self.params.calibration_file
        if path and Path(path).is_file():
            try:
                self._load(path)
            except (CalibrationFileError, CalibrationError, ValueError) as error:
                self.get_logger().error(f'cannot configure: {error}')
                self.release()
                return TransitionCallbackReturn.FAILURE
        elif path:
            self.get_logger().warning(
                f'calibration file {path} does not exist yet: decoding starts once a calibration is '
                'computed (StartCalibration / phase markers, then ComputeCalibration) or loaded')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = True
        self._reset_input_state()
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        # The publisher is still active here: the robot holds on this last command.
        self._publish(self._last_stamp_ns, None)
        self._active = False
        return super().on_deactivate(state)

    def release(self) -> None:
        super().release()
        self.command_publisher = self.stale_timer = self.diagnostics = None

    # ------------------------------------------------------------------ input

    def _reset_input_state(self) -> None:
        self._last_stamp_ns = 0
        self._last_receive = None
        self._stale = False
        self._rate_hz = 0.0
        self._decoded = 0
        self._clipped = 0
        self._outside = 0
        self._hand_pose: tuple[int, np.ndarray] | None = None
        self.velocity_estimator = JointVelocityEstimator(
            len(self.joint_map.joint_names), self.params.kalman_position_noise,
            self.params.kalman_acceleration_noise)

    def _on_hand_pose(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        position = np.array([p.x, p.y, p.z])
        if not np.isfinite(position).all():
            self.diagnostics.problem('hand_pose_non_finite', 'hand pose contains NaN or infinity')
            return
        self._hand_pose = (stamp_to_nanoseconds(msg.header.stamp), position)

    def _bad_input(self, cause: str, message: str) -> None:
        self.diagnostics.problem(cause, f'human input refused: {message}')
        self._publish(self._last_stamp_ns, None)

    def _on_joint_state(self, msg: JointState) -> None:
        self.samples_received += 1
        stamp_ns = stamp_to_nanoseconds(msg.header.stamp)
        if stamp_ns < self._last_stamp_ns:
            self._bad_input('time_backwards', f'joint state stamp {stamp_ns} ns is older than the '
                            f'previous {self._last_stamp_ns} ns (restart the bag or the source)')
            return
        try:
            if self.ekns:
                q = self.joint_map.read(msg, 'position')
            else:
                q, qdot = read_arm_sample(self.joint_map, self.velocity_estimator, msg, stamp_ns,
                                          self.params_value('velocity_source'))
        except InvalidMessage as error:
            self._bad_input(error.cause, str(error))
            return
        self._track_rate(stamp_ns)
        self._last_stamp_ns = stamp_ns
        if self.ekns:
            self._handle_foot(stamp_ns, float(q[0]))
        else:
            self._handle_arm(stamp_ns, q, qdot)
        if self.collecting and self.params_value('auto_compute'):
            self._maybe_auto_compute(stamp_ns)

    def _clock_seconds(self) -> float:
        # The node clock, so a paused bag replay with use_sim_time is not stale input.
        return self.get_clock().now().nanoseconds * 1e-9

    def _track_rate(self, stamp_ns: int) -> None:
        now = self._clock_seconds()
        if self._stale:
            self.diagnostics.resolve('stale_input')
            self._stale = False
        if self._last_stamp_ns and stamp_ns > self._last_stamp_ns:
            rate = 1e9 / (stamp_ns - self._last_stamp_ns)
            self._rate_hz = rate if self._rate_hz == 0.0 else 0.95 * self._rate_hz + 0.05 * rate
        self._last_receive = now

    def _hand_position(self, stamp_ns: int, q: np.ndarray) -> np.ndarray | None:
        if not self.params.use_hand_pose:
            return self.arm.hand_position(q)
        timeout_ns = self.params_value('hand_pose_timeout') * 1e9
        if self._hand_pose is None or abs(stamp_ns - self._hand_pose[0]) > timeout_ns:
            self._bad_input('hand_pose_stale', 'no human/hand_pose within hand_pose_timeout of the joint '
                            'state: publish the hand pose or set use_hand_pose to false')
            return None
        self.diagnostics.resolve('hand_pose_stale')
        return self._hand_pose[1]

    def _handle_arm(self, stamp_ns: int, q: np.ndarray, qdot: np.ndarray) -> None:
        hand = self._hand_position(stamp_ns, q)
        if hand is None:
            return
        if self.collecting and not self.session.add(stamp_ns, q, qdot, hand):
            self.diagnostics.problem('calibration_full', 'calibration sample buffer is full '
                                     '(max_calibration_samples): compute the calibration')
        if self.decoder is None:
            self._publish(stamp_ns, None)
            return
        decoded = self.decoder.decode(q, hand)
        self._decoded += 1
        self._clipped += decoded.clipped
        self._outside += decoded.outside_hull
        self._publish(stamp_ns, decoded.control)

    def _handle_foot(self, stamp_ns: int, theta: float) -> None:
        if self.collecting:
            self.session.add(stamp_ns, theta)
        if self.ekns_calibration is None:
            self._publish(stamp_ns, None)
            return
        self._decoded += 1
        control = foot_signal(theta, self.ekns_calibration.mean_maximum)
        self._clipped += control in (0.0, 1.0)
        self._publish(stamp_ns, control)

    def _check_stale(self) -> None:
        self._update_summary()
        if not self._active or self._last_receive is None or self._stale:
            return
        timeout = self.params_value('input_timeout')
        if self._clock_seconds() - self._last_receive > timeout:
            self._stale = True
            self.diagnostics.problem('stale_input', f'no human input for more than {timeout} s: '
                                     'the command is invalid', WARN)
            self._publish(self._last_stamp_ns, None)

    # ------------------------------------------------------------------ output

    def _mapping(self) -> OutputMapping:
        return OutputMapping(self.params_value('output_mapping'),
                             self.params_value('orientation_range_fraction'))

    def params_value(self, name: str):
        return self.get_parameter(name).value

    def _publish(self, stamp_ns: int, control: float | None) -> None:
        if not self._active or self.command_publisher is None:
            return
        mapping = self._mapping()
        msg = SrlCommand()
        set_stamp(msg.header.stamp, stamp_ns)
        valid = control is not None and math.isfinite(control)
        fill_command(msg, source=SrlCommand.SOURCE_EKNS if self.ekns else SrlCommand.SOURCE_IKNS,
                     dof_names=[mapping.dof_name], dof_modes=[mapping.mode],
                     values=[mapping.value(control) if valid else mapping.hold_value()], valid=valid,
                     confidence=1.0 if valid else 0.0)
        self.command_publisher.publish(msg)
        self.commands_published += 1

    def _update_summary(self) -> None:
        if self.diagnostics is None:
            return
        calibrated = self.ekns_calibration is not None if self.ekns else self.decoder is not None
        if calibrated:
            self.diagnostics.set_summary(OK, 'calibrated' + (', collecting calibration samples'
                                                             if self.collecting else ''))
        else:
            self.diagnostics.set_summary(ERROR, 'no calibration loaded: run StartCalibration (or replay '
                                         'a session with phase markers) and ComputeCalibration, or '
                                         'LoadCalibration')
        self.diagnostics.set_value('calibration_loaded', calibrated)
        self.diagnostics.set_value('input_rate_hz', round(self._rate_hz, 1))
        self.diagnostics.set_value('stale_input', self._stale)
        decoded = max(self._decoded, 1)
        self.diagnostics.set_value('clipped_fraction', round(self._clipped / decoded, 3))
        if not self.ekns:
            self.diagnostics.set_value('outside_hull_fraction', round(self._outside / decoded, 3))
        self.diagnostics.set_value('calibration_samples', len(self.session.samples))

    # ------------------------------------------------------------------ calibration

    def _new_session(self) -> IknsSession | EknsSession:
        capacity = self.params.max_calibration_samples
        if self.ekns:
            return EknsSession(self.params.foot_joint, capacity)
        return IknsSession(tuple(self.params.joint_names), capacity)

    def _start_collecting(self, label: str) -> None:
        self.session = self._new_session()
        self.collecting = True
        started = time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())
        self.session_label = label or f'{self.get_name()} {started}'
        self._auto_pending_after = None

    def _on_phase(self, msg: CalibrationPhase) -> None:
        if msg.hmi != ('ekns' if self.ekns else 'ikns'):
            return
        if not self.collecting and msg.event == CalibrationPhase.EVENT_BEGIN:
            self._start_collecting('calibration phase markers')
            self.get_logger().info('calibration phase markers received: collecting samples')
        if not self.collecting:
            return
        try:
            segment = self.session.phases.add_marker(msg, stamp_to_nanoseconds(msg.header.stamp))
        except PhaseError as error:
            self.diagnostics.problem('phase_markers', f'calibration phase markers refused: {error}')
            return
        needed = self.params_value('ekns_repetitions' if self.ekns else 'n_clusters')
        if segment is not None and self.params_value('auto_compute') and (
                self.session.points_recorded() >= needed):
            # Samples stamped up to the END marker may still be in flight on the other topic.
            self._auto_pending_after = segment.end_ns

    def _maybe_auto_compute(self, stamp_ns: int) -> None:
        pending = self._auto_pending_after
        if pending is None or stamp_ns <= pending:
            return
        self._auto_pending_after = None
        ok, message, _, _ = self._compute('')
        (self.get_logger().info if ok else self.get_logger().error)(f'automatic calibration: {message}')

    def _on_start(self, request: StartCalibration.Request, response: StartCalibration.Response):
        self._start_collecting(request.session_label)
        response.success = True
        response.message = f'collecting calibration samples for {self.session_label!r}'
        if self.ekns:
            expected = {'hmi': 'ekns', 'phase': 'max_dorsiflexion',
                        'repetitions': self.params_value('ekns_repetitions'), 'joint': self.params.foot_joint}
        else:
            expected = {'hmi': 'ikns', 'phase': 'point', 'points': self.params_value('n_clusters'),
                        'seconds_per_point': 5, 'joints': list(self.params.joint_names)}
        response.summary = yaml.safe_dump(expected, sort_keys=False)
        self._update_summary()
        return response

    def _on_stop(self, request: StopCalibration.Request, response: StopCalibration.Response):
        was = self.collecting
        self.collecting = False
        response.success = True
        response.message = 'stopped collecting' if was else 'was not collecting'
        response.summary = yaml.safe_dump({'samples': len(self.session.samples),
                                           'phases_closed': len(self.session.phases.segments),
                                           'points_or_repetitions': self.session.points_recorded()})
        return response

    def _on_compute(self, request: ComputeCalibration.Request, response: ComputeCalibration.Response):
        response.success, response.message, response.summary, response.calibration_path = \
            self._compute(request.output_path)
        return response

    def _compute(self, output_path: str) -> tuple[bool, str, str, str]:
        """Compute, save and use a calibration: (success, message, summary YAML, path)."""
        self.collecting = False
        try:
            if self.ekns:
                calibration = self.session.compute(self.params_value('ekns_repetitions'), self.session_label)
            else:
                calibration = self.session.compute(self._settings(), self.arm.parameters.as_dict(),
                                                   self.session_label)
        except (CalibrationError, EknsCalibrationError) as error:
            self.diagnostics.problem('calibration_refused', f'calibration refused: {error}', WARN)
            return False, str(error), '', ''
        self.diagnostics.resolve('calibration_refused')
        path = output_path or self.params_value('calibration_file')
        written = ''
        if path:
            written = str((save_ekns if self.ekns else save_ikns)(path, calibration))
        self._use(calibration)
        message = f'calibration computed and in use; saved to {written}' if written else (
            'calibration computed and in use; not saved (set calibration_file or output_path)')
        return True, message, yaml.safe_dump(calibration.summary(), sort_keys=False), written

    def _settings(self) -> CalibrationSettings:
        value = self.params_value
        return CalibrationSettings(
            n_clusters=value('n_clusters'), rho=value('rho'), pca_threshold=value('pca_threshold'),
            two_pc_rule=value('two_pc_rule'), max_iterations=value('max_iterations'),
            min_cluster_samples=value('min_cluster_samples'), min_velocity_rms=value('min_velocity_rms'),
            range_percentile=value('range_percentile'), seed=value('kmeans_seed'),
            restarts=value('kmeans_restarts'))

    def _use(self, calibration) -> None:
        if self.ekns:
            self.ekns_calibration = calibration
        else:
            self.decoder = IknsDecoder(calibration)
        self._update_summary()

    def _load(self, path: str):
        if self.ekns:
            calibration = load_ekns(path, self.params.foot_joint)
        else:
            calibration = load_ikns(path, tuple(self.params.joint_names))
            if calibration.arm_parameters and not self.params.use_hand_pose and (
                    calibration.arm_parameters != self.arm.parameters.as_dict()):
                raise CalibrationFileError(
                    f'calibration file {path} was made with arm segments {calibration.arm_parameters}, '
                    f'the node models {self.arm.parameters.as_dict()}: set the segment lengths to the '
                    'file\'s or re-run the calibration')
        self._use(calibration)
        self.get_logger().info(f'calibration loaded from {path}')
        return calibration

    def _on_load(self, request: LoadCalibration.Request, response: LoadCalibration.Response):
        path = request.path or self.params_value('calibration_file')
        if not path:
            response.success = False
            response.message = 'no path given and calibration_file is empty: pass the file to load'
            return response
        try:
            calibration = self._load(path)
        except (CalibrationFileError, CalibrationError, ValueError) as error:
            response.success = False
            response.message = str(error)
            return response
        response.success = True
        response.message = f'loaded {path}'
        response.summary = yaml.safe_dump(calibration.summary(), sort_keys=False)
        return response


main = main_for(IknsNode)
