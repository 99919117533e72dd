"""The robot nodes' parameter tables (``ParameterSpec`` rows), shared by the live nodes and the
offline cores, so both accept, check and default the same parameters."""

from __future__ import annotations

import numpy as np

from sim_robots.core.extra_finger import ExtraFinger, FingerParameters
from sim_robots.core.panda import CARTESIAN_AXES, MODES, PandaParameters
from sim_robots.core.planar_xra import PlanarXra, XraParameters
from sim_robots.core.singularity import DlsParameters
from srl_common.parameters import ParameterSpec, read_only_except

#: What a robot applies at run time (``RobotRunner.apply_parameters``); every other row of a
#: robot's table builds the simulator once and is read-only.
LIVE_ROBOT_PARAMETERS = frozenset({'command_dofs', 'command_scales', 'command_signs', 'input_timeout',
                                   'max_command_age', 'marker_rate'})


def _honest(specs: list[ParameterSpec]) -> list[ParameterSpec]:
    return read_only_except(specs, LIVE_ROBOT_PARAMETERS)

FINGER = FingerParameters()
XRA = XraParameters()
PANDA = PandaParameters()
DLS = DlsParameters()
#: Default command DoF per mode: IKNS 'velocity' on the last joint, EMG 'dof1'/'dof2' on the
#: planar joints, and no Cartesian binding (set command_dofs for the Cartesian axes).
DEFAULT_DOFS = {'joint_velocity': ('velocity',), 'planar': ('dof1', 'dof2'),
                'cartesian': ('',) * len(CARTESIAN_AXES)}
PANDA_MODE = ParameterSpec('mode', PANDA.mode, 'control mode', choices=MODES, read_only=True)


def common_specs(axis_names: tuple[str, ...], default_dofs: tuple[str, ...]) -> list[ParameterSpec]:
    axes = ', '.join(axis_names)
    return [
        ParameterSpec('control_rate', 100.0, 'control loop and publishing rate', 'Hz', 1.0, 1000.0),
        ParameterSpec('input_timeout', 0.2, 'watchdog: hold when no valid command arrived for this long '
                      '(node clock)', 's', 0.001, 10.0),
        ParameterSpec('max_command_age', 0.5, 'reject commands whose stamp is further than this '
                      'from the node clock (0: no check)', 's', 0.0, 60.0),
        ParameterSpec('command_dofs', list(default_dofs), f'command DoF name driving each axis ({axes}); '
                      'empty string: axis not driven'),
        ParameterSpec('command_scales', [1.0] * len(axis_names), f'scale of each axis ({axes})',
                      minimum=0.0, maximum=100.0),
        ParameterSpec('command_signs', [1.0] * len(axis_names), f'sign (+1/-1) of each axis ({axes})',
                      minimum=-1.0, maximum=1.0),
        ParameterSpec('marker_rate', 10.0, 'rate of ~/markers (the robot and its targets for RViz and '
                      'Foxglove; 0: none), at most one per control tick', 'Hz', 0.0, 1000.0),
    ]


def extra_finger_specs() -> list[ParameterSpec]:
    return _honest([
        *common_specs(ExtraFinger.axis_names, ('closure',)),
        ParameterSpec('max_speed', FINGER.max_speed, 'actuator speed limit', 'closure/s', 0.01, 100.0),
        ParameterSpec('time_constant', FINGER.time_constant, 'first-order response time constant',
                      's', 0.001, 10.0),
        ParameterSpec('max_aperture', FINGER.max_aperture, 'fingertip-palm distance when open',
                      'm', 0.001, 1.0),
        ParameterSpec('object_width', FINGER.object_width, 'width of the object to grasp (0: none)',
                      'm', 0.0, 1.0),
        ParameterSpec('grasp_tolerance', FINGER.grasp_tolerance,
                      'setpoint past contact that counts as a grasp', 'closure', 0.0, 1.0),
        ParameterSpec('finger_length', FINGER.finger_length, 'base to fingertip', 'm', 0.001, 1.0),
        ParameterSpec('frame_id', 'extra_finger_base', 'frame of the fingertip pose'),
    ])


def planar_xra_specs() -> list[ParameterSpec]:
    return _honest([
        *common_specs(PlanarXra.axis_names, ('rotation', 'extension')),
        ParameterSpec('rotation_span', float(np.rad2deg(XRA.rotation_span)),
                      'base rotation span, centred on the chest forward axis', 'deg', 1.0, 180.0),
        ParameterSpec('rotation_speed', round(float(np.rad2deg(XRA.rotation_speed)), 9),
                      'base rotation speed limit', 'deg/s', 0.1, 360.0),
        ParameterSpec('extension_range', XRA.extension_range, 'band travel', 'm', 0.01, 2.0),
        ParameterSpec('extension_speed', XRA.extension_speed, 'band speed limit', 'm/s',
                      0.001, 1.0),
        ParameterSpec('extension_resolution', XRA.extension_resolution, 'band position grid',
                      'm', 1e-5, 0.1),
        ParameterSpec('base_position', list(XRA.base_position), 'base in the chest frame (x, y, z)',
                      'm', -2.0, 2.0),
        ParameterSpec('reach_offset', XRA.reach_offset, 'base to end effector at zero extension',
                      'm', 0.0, 1.0),
        ParameterSpec('aim_at_command_target', False, 'set the rotation to the bearing of the '
                      "command's target when no command DoF drives it (seed 002's simplified "
                      'XRA)'),
        ParameterSpec('target_ids', [''], 'ids of fixed contact targets (empty string: none)'),
        ParameterSpec('target_positions', [0.0, 0.0, 0.0],
                      'target centres, x y z per target, chest frame', 'm'),
        ParameterSpec('target_radii', [0.05], 'target sphere radii', 'm', 0.0, 1.0),
        ParameterSpec('command_target_radius', 0.05, "radius of the command's target sphere "
                      '(seed 002: 5 cm; 0: ignore command targets)', 'm', 0.0, 1.0),
        ParameterSpec('frame_id', 'chest', 'frame of the end effector and targets'),
    ])


def panda_specs(mode: str) -> list[ParameterSpec]:
    """The Panda's parameters in ``mode`` (its axes depend on it)."""
    axes = (CARTESIAN_AXES if mode == 'cartesian' else
            (f'panda_joint{PANDA.single_joint}',) if mode == 'joint_velocity' else
            ('panda_joint2', 'panda_joint4'))
    return _honest([
        *common_specs(axes, DEFAULT_DOFS[mode]),
        ParameterSpec('internal_rate', PANDA.rate, 'integration rate', 'Hz', 10.0, 20000.0),
        ParameterSpec('single_joint', PANDA.single_joint, 'joint of joint_velocity mode (1..7)',
                      minimum=1, maximum=7),
        ParameterSpec('single_joint_speed', round(float(np.rad2deg(PANDA.single_joint_speed)), 9),
                      'joint_velocity speed at command 1', 'deg/s', 0.1, 150.0),
        ParameterSpec('planar_speed', PANDA.planar_speed, 'planar joint speed at velocity command 1',
                      'rad/s', 0.01, 2.0),
        ParameterSpec('move_duration', PANDA.move_duration, 'minimum-jerk move duration', 's',
                      0.05, 60.0),
        ParameterSpec('linear_speed', PANDA.linear_speed, 'Cartesian speed at command 1', 'm/s',
                      0.001, 1.0),
        ParameterSpec('angular_speed', PANDA.angular_speed, 'Cartesian angular speed at command 1',
                      'rad/s', 0.001, 3.0),
        ParameterSpec('joint_limit_margin', PANDA.joint_limit_margin,
                      'stop a joint this close to its limit', 'rad', 0.0, 0.5),
        ParameterSpec('initial_positions', list(PANDA.initial_positions), 'start configuration',
                      'rad', -4.0, 4.0),
        ParameterSpec('damping', DLS.max_damping, 'DLS maximum damping k_max', '', 0.0, 1.0),
        ParameterSpec('damping_threshold', DLS.damping_threshold,
                      'smallest singular value below which damping starts', '', 1e-6, 1.0),
        ParameterSpec('slow_condition', DLS.slow_condition, 'Jacobian condition number where '
                      'Cartesian motion starts to slow (MoveIt Servo: 17)', '', 1.0, 1e6),
        ParameterSpec('halt_condition', DLS.halt_condition, 'Jacobian condition number where '
                      'Cartesian motion halts (MoveIt Servo: 30)', '', 1.0, 1e6),
        ParameterSpec('frame_id', 'panda_link0', 'frame of the end-effector pose'),
    ])


def command_mux_specs() -> list[ParameterSpec]:
    """``command_mux``'s parameters (``sim_robots.core.mux.mux_from_parameters`` reads them once,
    at start: all read-only)."""
    return read_only_except([
        ParameterSpec('input_names', ['gaze_breath', 'emg', 'ikns'], 'name of each command input'),
        ParameterSpec('input_topics', ['srl/mux/gaze_breath', 'srl/mux/emg', 'srl/mux/ikns'],
                      'SrlCommand topic of each input'),
        ParameterSpec('input_priorities', [30, 20, 10], 'priority of each input (higher wins)',
                      minimum=0, maximum=1000),
        ParameterSpec('input_timeouts', [0.2, 0.2, 0.2], 'an input is stale this long after its last new '
                      "valid command (<= the robots' input_timeout keeps their hold time)", 's', 0.002, 60.0),
        ParameterSpec('input_groups', ['', '', ''], 'groups each input may drive, comma-separated '
                      '(empty: all)'),
        ParameterSpec('input_renames', ['', '', ''], "DoF renames of each input, 'from:to' comma-separated"),
        ParameterSpec('group_names', ['rotation', 'extension', 'closure', 'velocity', 'position', 'emg'],
                      'DoF groups, each arbitrated separately'),
        ParameterSpec('group_dofs', ['rotation', 'extension', 'closure', 'velocity', 'orientation,radius',
                                     'dof1,dof2'], 'DoFs of each group, comma-separated'),
        ParameterSpec('lock_priority', 100, 'while locked, inputs below this priority are ignored',
                      minimum=0, maximum=1001),
        ParameterSpec('lock_timeout', 0.0, 'the lock expires this long after its last message (0: never)',
                      's', 0.0, 3600.0),
        ParameterSpec('hold_period', 0.05, 'publishing period of the hold (valid = false) while no input '
                      'is selected', 's', 0.001, 10.0),
        ParameterSpec('check_period', 0.01, 'period of the staleness checks (an input is dropped within '
                      'its timeout)', 's', 0.001, 1.0),
        ParameterSpec('max_command_age', 0.5, 'reject input commands whose stamp is further than this from '
                      'the node clock (0: no check)', 's', 0.0, 60.0),
    ])
