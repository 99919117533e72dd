"""The parameters of ``vibrotactile_node``, one table for the node and its offline core.

ROS-light (no node): the node declares ``SPECS``; the offline core
(``vibrotactile_node.offline``) resolves the same table with
``srl_common.parameters.resolve_parameters``, so every parameter the node honours is
honoured offline.
"""

from __future__ import annotations

import math

from srl_common.input_monitor import TIME_JUMP_TOLERANCE_S
from srl_common.parameters import ParameterSpec
from vibrotactile_node.core.motion import STILL_DISTANCE_M, STILL_TIME_S
from vibrotactile_node.core.vipro import PWM_PERIOD_S, SUPPLY_VOLTAGE_V

NODE_NAME = 'vibrotactile_node'

SPECS = [
    ParameterSpec('publish_rate', 100.0, 'rate of both feedback commands', 'Hz', 1.0, 1000.0,
                  read_only=True),
    ParameterSpec('encoding', 'kinematic', 'robot state encoded by the ViPro pairs (seed 001 7.2.2)',
                  choices=('kinematic', 'dynamic'), read_only=True),
    ParameterSpec('motor_ids', ['1A', '1B', '2A', '2B'],
                  'motor ids, A then B of each pair (A: positive, B: negative values)', read_only=True),
    ParameterSpec('motor_locations', ['vastus lateralis', 'biceps femoris', 'gastrocnemius lateralis',
                                      'gastrocnemius medialis'],
                  'skin site of each motor id (seed 001 fig. 7.3)', read_only=True),
    ParameterSpec('kinematic.axes', ['x', 'y'], 'end-effector axis encoded by each pair (x, y, z)',
                  read_only=True),
    ParameterSpec('kinematic.minimum', [0.35, -0.25], 'lower end of each axis range', 'm',
                  read_only=True),
    ParameterSpec('kinematic.centre', [0.5, 0.0], 'centre of each axis range, both motors off',
                  'm', read_only=True),
    ParameterSpec('kinematic.maximum', [0.65, 0.25], 'upper end of each axis range', 'm',
                  read_only=True),
    ParameterSpec('dynamic.joints', ['panda_joint2', 'panda_joint4'],
                  'joint whose effort each pair encodes (matched by name)', read_only=True),
    ParameterSpec('dynamic.minimum', [-55.0, -5.0], 'lower end of each joint torque range', 'N m',
                  read_only=True),
    ParameterSpec('dynamic.centre', [-30.0, 10.0], 'centre of each torque range, both motors off',
                  'N m', read_only=True),
    ParameterSpec('dynamic.maximum', [-5.0, 25.0], 'upper end of each joint torque range', 'N m',
                  read_only=True),
    ParameterSpec('range_calibration_file', '',
                  'range calibration to load at start and write by compute_calibration (empty: '
                  'ranges from the parameters)', read_only=True),
    ParameterSpec('duty_cycle_min', 0.25, 'duty cycle just off the centre (fraction of T)',
                  minimum=0.0, maximum=1.0, read_only=True),
    ParameterSpec('duty_cycle_max', 0.85, 'duty cycle at the range ends (fraction of T)',
                  minimum=0.0, maximum=1.0, read_only=True),
    ParameterSpec('dead_band', 0.0, 'fraction of each half-range around the centre with both '
                  'motors off', minimum=0.0, maximum=0.99, read_only=True),
    ParameterSpec('pwm_period', PWM_PERIOD_S, 'PWM period T of the board (eq. 7.1)', 's',
                  1e-6, 1.0, read_only=True),
    ParameterSpec('supply_voltage', SUPPLY_VOLTAGE_V, 'maximal motor supply voltage V_A (eq. 7.1)',
                  'V', 0.1, 24.0, read_only=True),
    ParameterSpec('duty_cycle_rate_limit', 10.0, 'largest change of a duty cycle per second',
                  '1/s', 0.01, 1e4, read_only=True),
    ParameterSpec('input_timeout', 0.2, 'robot state received longer ago than this (node clock) '
                  'is stale: the motors ramp off', 's', 0.001, 60.0, read_only=True),
    ParameterSpec('time_jump_tolerance', TIME_JUMP_TOLERANCE_S, 'robot state stamped more than this '
                  'ahead of the node clock is dropped; more than this before the previous restarts the '
                  'stream (a restarted robot or bag), less is dropped', 's', 0.001, 3600.0, read_only=True),
    ParameterSpec('stale_ramp_time', 0.5, 'time to ramp the motors to zero on stale or invalid '
                  'input', 's', 0.001, 60.0, read_only=True),
    ParameterSpec('stop_when_still', False, 'motors off while the robot stands still, on while it '
                  'moves (seed 001 7.3.2; config/vibrotactile.yaml: true for the ViPro task)',
                  read_only=True),
    ParameterSpec('still_distance', STILL_DISTANCE_M, 'the robot is still once its end effector '
                  'stays this close to one point for still_time', 'm', 1e-5, 0.1, read_only=True),
    ParameterSpec('still_time', STILL_TIME_S, 'how long the end effector stays within '
                  'still_distance before the motors stop', 's', 0.01, 10.0, read_only=True),
    ParameterSpec('publish_vipro', True, 'publish feedback/vibrotactile (false: the chest display '
                  'only, e.g. on the planar XRA)', read_only=True),
    ParameterSpec('catch_trial', False, 'true plays the next catch trial (non-informative '
                  'sinusoid with random phase), false returns to the encoding'),
    ParameterSpec('catch_trial_seed', 0, 'seed of the catch-trial phases', minimum=0,
                  maximum=2**31 - 1, read_only=True),
    ParameterSpec('catch_trial_frequency', 0.5, 'frequency of the catch-trial sinusoid', 'Hz',
                  0.01, 50.0, read_only=True),
    ParameterSpec('catch_trial_amplitude', 1.0, 'catch-trial amplitude as a fraction of the range',
                  minimum=0.01, maximum=1.0, read_only=True),
    ParameterSpec('tactor_angle_min', math.radians(10.0), 'tactor angle at rest (seed 002: 10 deg)',
                  'rad', 0.0, math.pi, read_only=True),
    ParameterSpec('tactor_angle_max', math.radians(80.0),
                  'tactor angle at full range of motion (seed 002: 80 deg)', 'rad', 0.0, math.pi,
                  read_only=True),
    ParameterSpec('range_of_motion', 0.4, 'end-effector distance from rest that maps to '
                  'tactor_angle_max', 'm', 1e-3, 10.0, read_only=True),
    ParameterSpec('tactor_joint', '', 'joint of robot/joint_states whose distance from '
                  'tactor_joint_rest drives the tactor, e.g. the planar XRA\'s xra_extension (empty: '
                  'the end effector\'s distance from rest_position)', read_only=True),
    ParameterSpec('tactor_joint_rest', 0.0, 'tactor_joint position at rest (m or rad)', read_only=True),
    ParameterSpec('rest_position', [0.5, 0.0, 0.3], 'end-effector rest position x, y, z', 'm',
                  read_only=True),
    ParameterSpec('rest_position_from_first_pose', False, 'use the first end-effector pose '
                  'received as the rest position instead of rest_position', read_only=True),
    ParameterSpec('tactor_rate_limit', 5.0, 'largest change of the normalised distance per second',
                  '1/s', 0.01, 1e4, read_only=True),
    ParameterSpec('make_intensity', 1.0, 'left coin motor intensity on making contact',
                  minimum=0.0, maximum=1.0, read_only=True),
    ParameterSpec('break_intensity', 0.4, 'right coin motor intensity on breaking contact',
                  minimum=0.0, maximum=1.0, read_only=True),
    ParameterSpec('pulse_duration', 0.25, 'vibration per contact event (seed 002: 250 ms)', 's',
                  0.001, 10.0, read_only=True),
]
