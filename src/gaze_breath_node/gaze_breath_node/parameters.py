"""Declared parameters of gaze_breath_node (defaults from seed 002 and DESIGN.md)."""

from __future__ import annotations

from rclpy.parameter import Parameter

from gaze_breath_node.core.respiration import BASELINE_STATISTICS, CRITERIA
from srl_common.input_monitor import TIME_JUMP_TOLERANCE_S
from srl_common.parameters import ParameterSpec
from srl_common.signal_filters import FILTER_TYPES

SPECS = [
    ParameterSpec('frame_id', 'chest', 'frame of gaze rays, targets and the end-effector pose '
                  '(x forward, y left, z up)', read_only=True),
    ParameterSpec('end_effector.frame', '', 'frame of the robot\'s end-effector pose (robot/end_effector) '
                  'when it is not frame_id, e.g. extra_finger_base or panda_link0 (empty: frame_id)',
                  read_only=True),
    ParameterSpec('end_effector.transform', [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], 'static transform of '
                  'end_effector.frame in frame_id: x, y, z (m), then the quaternion qx, qy, qz, qw (the '
                  'robot\'s mounting on the body; tf2 is not on PyPI, so it is a parameter)',
                  minimum=-10.0, maximum=10.0, read_only=True),
    ParameterSpec('belt.sample_rate', 512.0, 'expected belt sample rate', unit='Hz',
                  minimum=1.0, maximum=100000.0, read_only=True),
    ParameterSpec('belt.rate_tolerance', 0.01, 'accepted relative deviation of the belt rate field',
                  minimum=0.0, maximum=0.5),
    ParameterSpec('filter.type', 'lowpass', 'Butterworth filter type of the belt signal',
                  choices=FILTER_TYPES, read_only=True),
    ParameterSpec('filter.cutoff', [25.6], 'cutoff frequency (two for band filters)', unit='Hz',
                  minimum=0.001, maximum=50000.0, read_only=True),
    ParameterSpec('filter.order', 2, 'Butterworth filter order (the seed uses 2)',
                  minimum=1, maximum=8, read_only=True),
    ParameterSpec('thresholds.criterion', 'voluntary', 'voluntary: held steps about a robust rest level '
                  'that does not learn from manoeuvres (sighs, talking and tugs ignored); seed: the seed\'s '
                  'two-level threshold over the window, kept for comparison', choices=CRITERIA,
                  read_only=True),
    ParameterSpec('thresholds.window', 20.0, 'sliding window of the adaptive thresholds', unit='s',
                  minimum=0.1, maximum=600.0, read_only=True),
    ParameterSpec('thresholds.update_period', 0.1, 'threshold update period', unit='s',
                  minimum=0.001, maximum=10.0, read_only=True),
    ParameterSpec('thresholds.hysteresis', 0.0, 'seed criterion: fraction of the threshold-to-mean '
                  'distance a state must fall back before it is left (0: off)', minimum=0.0, maximum=0.95,
                  read_only=True),
    ParameterSpec('thresholds.min_state_duration', 0.0, 'a new state is reported once it lasted this '
                  'long (0: off)', unit='s', minimum=0.0, maximum=5.0, read_only=True),
    ParameterSpec('thresholds.baseline_margin', 1.5, 'seed criterion: thresholds stay at least this many '
                  'baseline tidal excursions from the window mean (0: seed formula only)',
                  minimum=0.0, maximum=10.0, read_only=True),
    ParameterSpec('voluntary.margin', 1.25, 'thresholds this many baseline tidal amplitudes from the rest '
                  'level', minimum=0.1, maximum=10.0, read_only=True),
    ParameterSpec('voluntary.step_speed', 3.0, 'an excursion must cross its threshold at least this fast '
                  '(tidal amplitudes per second; slower: a breath or a drift)', minimum=0.0, maximum=100.0,
                  read_only=True),
    ParameterSpec('voluntary.plateau_window', 0.13, 'a held step stays within the plateau band this long',
                  unit='s', minimum=0.02, maximum=2.0, read_only=True),
    ParameterSpec('voluntary.plateau_band', 0.03, 'plateau band (tidal amplitudes)', minimum=0.001,
                  maximum=2.0, read_only=True),
    ParameterSpec('voluntary.settle_time', 0.6, 'the plateau must begin within this time of the crossing '
                  '(later: still rising, a sigh)', unit='s', minimum=0.05, maximum=5.0, read_only=True),
    ParameterSpec('voluntary.release', 0.5, 'a manoeuvre ends back inside this fraction of the '
                  'threshold-to-rest distance', minimum=0.0, maximum=0.95, read_only=True),
    ParameterSpec('voluntary.slew_limit', 40.0, 'faster than this is a tug on the belt, not a chest '
                  '(tidal amplitudes per second, over 10 ms)', minimum=1.0, maximum=1000.0, read_only=True),
    ParameterSpec('voluntary.refractory', 3.0, 'the rest level does not learn for this long after a '
                  'manoeuvre', unit='s', minimum=0.0, maximum=60.0, read_only=True),
    ParameterSpec('voluntary.max_hold', 15.0, 'an excursion held longer is a new belt level: the rest level '
                  'learns it', unit='s', minimum=1.0, maximum=600.0, read_only=True),
    ParameterSpec('baseline.required', True, 'hold (REST, invalid command) until a baseline phase '
                  'was recorded', read_only=True),
    ParameterSpec('baseline.min_duration', 5.0, 'shortest usable baseline recording', unit='s',
                  minimum=0.5, maximum=600.0, read_only=True),
    ParameterSpec('baseline.min_breaths', 3, 'fewest whole breaths a usable baseline holds',
                  minimum=1, maximum=100, read_only=True),
    ParameterSpec('baseline.statistics', 'robust', 'robust: breath-by-breath medians (a sigh cannot '
                  'wreck them); range: max and min, as the first build (seed criterion only, for comparison)',
                  choices=BASELINE_STATISTICS, read_only=True),
    ParameterSpec('belt.limits', [], 'ADC range (low, high) of the belt; samples at or beyond it are '
                  'saturated (empty: not checked)', type=Parameter.Type.DOUBLE_ARRAY, read_only=True),
    ParameterSpec('quality.window', 10.0, 'clipping and saturation are shares of this window', unit='s',
                  minimum=0.5, maximum=600.0, read_only=True),
    ParameterSpec('quality.clip_fraction', 0.02, 'share of clipped or saturated samples that raises the '
                  'flag (and refuses a baseline)', minimum=0.0, maximum=1.0, read_only=True),
    ParameterSpec('quality.clip_run', 4, 'equal samples in a row at the running extreme that count as '
                  'clipped', minimum=2, maximum=10000, read_only=True),
    ParameterSpec('quality.flat_window', 5.0, 'the belt is flat when it moved less than quality.flat_level '
                  'over this long', unit='s', minimum=0.5, maximum=600.0, read_only=True),
    ParameterSpec('quality.flat_level', 0.05, 'flat-belt peak-to-peak (baseline tidal amplitudes)',
                  minimum=0.0, maximum=1.0, read_only=True),
    ParameterSpec('gaze.dwell_time', 0.5, 'time the gaze must stay on a target to select it', unit='s',
                  minimum=0.0, maximum=10.0),
    ParameterSpec('gaze.tolerance', 0.0, 'extra distance beyond a target radius that still hits it',
                  unit='m', minimum=0.0, maximum=1.0),
    ParameterSpec('gaze.min_confidence', 0.5, 'gaze samples below this tracker confidence hit nothing',
                  minimum=0.0, maximum=1.0),
    ParameterSpec('gaze.lock_while_moving', True, 'the gaze does not change the selection while the '
                  'extension command is non-zero (seed 002: select only while the control signal is zero)'),
    ParameterSpec('targets.ids', [], 'target ids (used until a gaze/targets message arrives)',
                  type=Parameter.Type.STRING_ARRAY, read_only=True),
    ParameterSpec('targets.positions', [], 'target centres in frame_id, x, y, z per target, flattened',
                  unit='m', type=Parameter.Type.DOUBLE_ARRAY, read_only=True),
    ParameterSpec('targets.radii', [], 'target radii, one per target', unit='m',
                  type=Parameter.Type.DOUBLE_ARRAY, minimum=0.0, read_only=True),
    ParameterSpec('auto_target', False, 'simplified planar XRA, no gaze: select the UR trial\'s target '
                  '(ur/target); until one arrives, the first target of the target set', read_only=True),
    ParameterSpec('xra.base_position', [0.10, 0.0, 0.0], 'XRA rotation axis position in frame_id',
                  unit='m', read_only=True),
    ParameterSpec('xra.heading', 0.0, 'azimuth of the centre of the rotation span about +z from +x',
                  unit='deg', minimum=-180.0, maximum=180.0, read_only=True),
    ParameterSpec('xra.rotation_span', 36.0, 'rotation span of the planar XRA', unit='deg',
                  minimum=1.0, maximum=360.0, read_only=True),
    ParameterSpec('command.speed', 1.0, 'normalised extension speed for FORWARD / BACKWARD '
                  '(1 = the robot\'s full speed, 8.5 cm/s on the XRA)', minimum=0.0, maximum=1.0),
    ParameterSpec('command.arrival_tolerance', 0.002, 'FORWARD stops this close to the target along '
                  'the band', unit='m', minimum=0.0, maximum=0.1),
    ParameterSpec('command.approach_distance', 0.01, 'FORWARD slows linearly inside this distance '
                  'of the target (0: full speed up to the tolerance; the loop then chatters)',
                  unit='m', minimum=0.0, maximum=0.2),
    ParameterSpec('command.require_end_effector', True, 'invalid command without a fresh end-effector '
                  'pose (false: assume it lies between base and target)', read_only=True),
    ParameterSpec('input_timeout', 0.5, 'belt and end-effector inputs older than this are stale',
                  unit='s', minimum=0.01, maximum=10.0),
    ParameterSpec('time_jump_tolerance', TIME_JUMP_TOLERANCE_S,
                  'a belt block or gaze ray stamped more than this ahead of the node clock is dropped; one '
                  'more than this before the previous restarts its stream (a restarted source), one less is '
                  'dropped',
                  unit='s', minimum=0.001, maximum=3600.0),
    ParameterSpec('watchdog_period', 0.1, 'period of the stale-input check', unit='s',
                  minimum=0.01, maximum=1.0, read_only=True),
]

