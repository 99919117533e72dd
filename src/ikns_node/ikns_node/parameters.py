"""The parameters of ``ikns_node`` / ``ekns_node``: one ``ParameterSpec`` table (no node here).

The live nodes declare these rows; the offline cores and ``ikns_calibrate`` build the same
values with ``srl_common.parameters.resolve_parameters`` (defaults, ROS 2 parameter files
incl. ``/**``, then ``--set``), so every parameter the node honours is honoured offline too.
Both decoders share the table, so one parameter file section configures either mode;
``mode`` picks the node class (``ikns`` arm, ``ekns`` foot).
"""

from __future__ import annotations

import dataclasses

from ikns_node.core.arm_model import HUMAN_ARM_JOINTS
from ikns_node.core.mappings import MAPPINGS
from ikns_node.core.samples import VELOCITY_SOURCES
from srl_common.input_monitor import TIME_JUMP_TOLERANCE_S
from srl_common.parameters import ParameterSpec

MODES = ('ikns', 'ekns')
#: Default node names (the parameter file sections they read).
NODE_NAMES = {'ikns': 'ikns_node', 'ekns': 'ekns_node'}

PARAMETERS = [
    ParameterSpec('mode', 'ikns', 'ikns: null space of the task arm; ekns: foot dorsiflexion (eq. 4)',
                  choices=MODES, read_only=True),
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
    ParameterSpec('input_timeout', 0.25, 'input older than this makes the command invalid (the node\'s '
                  'tick period is half of it)', 's', 0.01, 10.0, read_only=True),
    ParameterSpec('time_jump_tolerance', TIME_JUMP_TOLERANCE_S,
                  'a joint state stamped more than this ahead of the node clock is dropped; one more than '
                  'this before the previous restarts the stream (a restarted source), one less is dropped',
                  's', 0.001, 3600.0),
    ParameterSpec('foot_joint', 'ankle_dorsiflexion', 'EKNS: joint of human/foot_joint_states holding '
                  'the dorsiflexion angle (rad, positive = toes up)', read_only=True),
    ParameterSpec('ekns_repetitions', 10, 'EKNS: maximal dorsiflexions in the calibration', '', 1, 100),
    ParameterSpec('auto_compute', True, 'compute the calibration as soon as the phase markers have '
                  'closed n_clusters points (ikns) or ekns_repetitions repetitions (ekns)'),
    ParameterSpec('max_calibration_samples', 200000, 'samples kept while collecting (the session is '
                  'sized at start)', '', 100, 10000000, read_only=True),
]


#: Rows only one mode's runner reads; in the other mode they are read-only (settable at start,
#: as one parameter file serves both, but a run-time set would change nothing).
MODE_ONLY = {
    'ikns': frozenset({'hand_pose_timeout', 'n_clusters', 'rho', 'pca_threshold', 'two_pc_rule',
                       'max_iterations', 'kmeans_restarts', 'kmeans_seed', 'min_cluster_samples',
                       'min_velocity_rms', 'range_percentile', 'velocity_source', 'kalman_position_noise',
                       'kalman_acceleration_noise'}),
    'ekns': frozenset({'ekns_repetitions'}),
}


def parameter_specs(mode: str) -> list[ParameterSpec]:
    """The table with ``mode`` defaulting to ``mode`` (an EKNS node needs no ``-p mode:=ekns``)
    and the other mode's rows read-only."""
    other = set().union(*(names for m, names in MODE_ONLY.items() if m != mode))
    return [dataclasses.replace(spec, default=mode) if spec.name == 'mode' else
            dataclasses.replace(spec, read_only=True) if spec.name in other else spec for spec in PARAMETERS]
