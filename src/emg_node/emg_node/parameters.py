"""emg_node's parameters: the one ``ParameterSpec`` table, for the node and without it.

The node declares ``PARAMETERS`` (``srl_common.parameters.declare_parameters``); the offline
core and ``emg_calibrate`` build the same values with ``resolve`` (spec defaults, ROS 2
parameter files with ``emg_node`` or ``/**`` keys, then ``--set`` overrides; unknown names
refused), and all three derive their ``EmgSettings`` with ``settings``. ROS-light: this
module needs rclpy's parameter types, never a node.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from rclpy.parameter import Parameter

from emg_node.core.layout import DEFAULT_GRIDS
from emg_node.core.settings import EmgSettings, SettingsError
from srl_common.input_monitor import TIME_JUMP_TOLERANCE_S
from srl_common.lifecycle import AUTOSTART
from srl_common.parameters import ParameterError, ParameterSpec, resolve_parameters

NODE_NAME = 'emg_node'

PARAMETERS = [
    ParameterSpec('electrode_grids', list(DEFAULT_GRIDS), 'the electrode grids in channel order '
                  '(grid-major): a preset (GR10MM0808, GR08MM1305, GR04MM1305, HD08MM1305, ...), a grid of '
                  'electrode_grid_file, or ROWSxCOLS (every position an electrode, row by row)',
                  read_only=True),
    ParameterSpec('electrode_grid_file', '', 'YAML of electrode grid channel tables (format: '
                  'config/electrode_grids.yaml); its grids replace presets of the same name', read_only=True),
    ParameterSpec('sample_rate', 2048.0, 'sample rate of emg/raw', unit='Hz', minimum=100.0,
                  maximum=100000.0, read_only=True),
    ParameterSpec('filter_order', 4, 'Butterworth band-pass order (seed: 4)', minimum=1, maximum=8,
                  read_only=True),
    ParameterSpec('band_low_hz', 20.0, 'band-pass lower edge (seed: 20 Hz)', unit='Hz', minimum=0.1,
                  maximum=10000.0, read_only=True),
    ParameterSpec('band_high_hz', 500.0, 'band-pass upper edge (seed: 500 Hz)', unit='Hz', minimum=1.0,
                  maximum=50000.0, read_only=True),
    ParameterSpec('rms_window_s', 0.125, 'RMS envelope window (seed: 125 ms)', unit='s', minimum=0.001,
                  maximum=2.0, read_only=True),
    ParameterSpec('rms_hop_s', 0.015625, 'time between envelope frames (a divisor of the window)',
                  unit='s', minimum=0.0005, maximum=2.0, read_only=True),
    ParameterSpec('mean_window_s', 0.0625, 'averaging of c before the velocity law (seed: 62.5 ms)',
                  unit='s', minimum=0.0005, maximum=2.0, read_only=True),
    ParameterSpec('exclude_channels', [], 'channels always excluded (0-based, grid-major)', minimum=0,
                  type=Parameter.Type.INTEGER_ARRAY, read_only=True),
    ParameterSpec('bad_channel_ratio', 2.0, 'a channel is bad only beyond this factor from the typical '
                  'ratio of a channel to its grid neighbours\' median amplitude', minimum=1.0, maximum=1e6,
                  read_only=True),
    ParameterSpec('bad_channel_robust_z', 3.5, 'and beyond this many robust SDs (1.4826 MAD) of all '
                  'channels\' log neighbour ratios', minimum=0.0, maximum=100.0, read_only=True),
    ParameterSpec('bad_channel_dead_ratio', 0.1, 'a channel at or below this fraction of the typical '
                  'neighbour ratio is dead', minimum=0.0, maximum=1.0, read_only=True),
    ParameterSpec('bad_channel_line_fraction', 0.3, 'a channel with more of its band power at 50/60 Hz '
                  'lines (and twice its neighbours\' share) is bad', minimum=0.0, maximum=1.0,
                  read_only=True),
    ParameterSpec('bad_channel_spectrum_ratio', 1.3, 'a loud channel whose median frequency differs from '
                  'its neighbours\' by more than this factor is noise, else a gain fault', minimum=1.0,
                  maximum=100.0, read_only=True),
    ParameterSpec('dof_directions', ['both', 'both'], 'per DoF (dof1, dof2) what the calibration records: '
                  'both, positive, negative (one direction) or none (not calibrated, commands 0)',
                  read_only=True),
    ParameterSpec('nmf_layers', 100, 'layers of the multilayer NMF (seed: 100)', minimum=1, maximum=1000,
                  read_only=True),
    ParameterSpec('nmf_max_iter', 400, 'iterations per NMF layer', minimum=10, maximum=10000, read_only=True),
    ParameterSpec('nmf_seed', 0, 'random state of the NMF', minimum=0, read_only=True),
    ParameterSpec('rest_threshold_sigma', 3.0, 'activity threshold: rest mean + sigma * rest std',
                  minimum=0.0, maximum=100.0, read_only=True),
    ParameterSpec('min_active_fraction', 0.2, 'fraction of each hold that must be above rest',
                  minimum=0.0, maximum=1.0, read_only=True),
    ParameterSpec('extreme_percentile', 95.0, 'percentile of a hold taken as the DoF extreme (c = 1)',
                  minimum=50.0, maximum=100.0, read_only=True),
    ParameterSpec('c_min_fraction', 0.1, 'dead zone c_min as a fraction of the calibration maximum '
                  '(seed: 0.1)', minimum=0.0, maximum=1.0, read_only=True),
    ParameterSpec('c_max_fraction', 0.9, 'saturation c_max as a fraction of the calibration maximum '
                  '(seed: 0.9)', minimum=0.01, maximum=1.0, read_only=True),
    ParameterSpec('max_synergy_condition', 100.0, 'refuse a synergy matrix with a larger condition number',
                  minimum=1.0, maximum=1e12, read_only=True),
    ParameterSpec('min_direction_selectivity', 2 / 3, 'refuse a DoF whose positive (negative) synergy '
                  'carries less than this share of its activation in the positive (negative) holds',
                  minimum=0.5, maximum=1.0, read_only=True),
    ParameterSpec('v_max', 1.0, 'normalised velocity at saturation (1 = the robot\'s full speed)',
                  minimum=0.0, maximum=1.0, read_only=True),
    ParameterSpec('calibration_file', '', 'calibration loaded at configure and written by '
                  'compute_calibration (empty: none)', read_only=True),
    ParameterSpec('publish_envelope', True, 'publish the RMS envelope on emg/envelope', read_only=True),
    ParameterSpec('input_timeout', 0.25, 'command invalid when no good EMG block came for this long',
                  unit='s', minimum=0.01, maximum=60.0, read_only=True),
    ParameterSpec('time_jump_tolerance', TIME_JUMP_TOLERANCE_S, 'a block stamped more than this ahead of '
                  'the node clock is dropped (a source clock glitch)', unit='s', minimum=0.001,
                  maximum=3600.0, read_only=True),
    ParameterSpec('calibrate_from_markers', True, 'start collecting on the first emg phase marker '
                  '(replayed sessions) when no calibration was started', read_only=True),
    ParameterSpec('max_calibration_s', 600.0, 'longest calibration session kept', unit='s', minimum=1.0,
                  maximum=3600.0, read_only=True),
]


def settings(p: Any) -> EmgSettings:
    """The runner's settings from parameter values; ``ParameterError`` (exit code 2) if refused."""
    try:
        return EmgSettings.from_parameters(p)
    except SettingsError as error:
        raise ParameterError(str(error)) from None


def resolve(params_files: Sequence[str] = (), overrides: dict[str, Any] | None = None,
            node_name: str = NODE_NAME) -> EmgSettings:
    """The settings the node would run with, given its parameter files and ``-p`` overrides."""
    # autostart is declared by every managed node (srl_common.lifecycle): accepted, unused here.
    return settings(resolve_parameters([*PARAMETERS, AUTOSTART], node_name, params_files, overrides))
