"""The EMG calibration file: schema 'emg', versioned, atomic (no rclpy).

Written with ``srl_common.calibration_files``. The header holds the channel layout, the
preprocessing (filter and envelope) settings, the excluded channels and the calibration
settings; the arrays hold W, the rest level, tau and the thresholds. A file made for
another channel layout or other preprocessing is refused with a message saying what to do,
and so is one whose arrays could not give a finite velocity in [-1, 1]: NaN or infinity
anywhere (``srl_common.calibration_files``), negative W or tau, or dead zones that are not
0 <= c_min < c_max (eqs. 6.6-6.8).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from emg_node.core.preprocessing import GridLayout, PreprocessingSettings
from emg_node.core.synergies import CalibrationSettings, EmgCalibration
from srl_common.calibration_files import CalibrationFileError, load_calibration, save_calibration

SCHEMA = 'emg'
VERSION = 2  # 2: layouts as channel maps, bad-channel limits and dof_directions
ARRAYS = ('synergy_matrix', 'rest_level', 'tau', 'c_min', 'c_max', 'calibration_max',
          'excluded', 'auto_excluded')


def preprocessing_parameters(preprocessing: PreprocessingSettings) -> dict[str, float | int]:
    """The emg_node parameters that give ``preprocessing`` (window and hop in seconds)."""
    rate = preprocessing.sample_rate_hz
    return {'sample_rate': rate, 'filter_order': preprocessing.filter_order,
            'band_low_hz': preprocessing.band_low_hz, 'band_high_hz': preprocessing.band_high_hz,
            'rms_window_s': preprocessing.rms_window / rate, 'rms_hop_s': preprocessing.rms_hop / rate}


def save_emg_calibration(path: Path | str, calibration: EmgCalibration) -> Path:
    metadata = {
        'layout': calibration.layout.as_dict(),
        'preprocessing': calibration.preprocessing.as_dict(),
        'settings': calibration.settings.as_dict(),
        'excluded_channels': calibration.excluded_channels,
        'activity_threshold_volts': float(calibration.activity_threshold),
        'mean_frames': int(calibration.mean_frames),
        'source': calibration.session_label,
        'quality': calibration.quality,
    }
    arrays = {name: np.asarray(getattr(calibration, name)) for name in ARRAYS}
    return save_calibration(path, SCHEMA, VERSION, metadata, arrays)


def load_emg_calibration(path: Path | str, layout: GridLayout,
                         preprocessing: PreprocessingSettings) -> EmgCalibration:
    """Load a calibration for ``layout`` and ``preprocessing``; refuse any other."""
    loaded = load_calibration(path, SCHEMA, VERSION)
    meta = loaded.metadata
    try:
        file_layout = GridLayout(**meta['layout'])
        file_preprocessing = PreprocessingSettings(**meta['preprocessing'])
        settings_values = dict(meta['settings'])
        settings_values['exclude_channels'] = tuple(settings_values['exclude_channels'])
        settings = CalibrationSettings(**settings_values)
        arrays = {name: loaded.arrays[name] for name in ARRAYS}
    except (KeyError, TypeError, ValueError) as error:
        raise CalibrationFileError(
            f'calibration file {path} lacks or garbles {error}: re-run the calibration') from None
    if file_layout != layout:
        raise CalibrationFileError(
            f'calibration file {path} was made for {file_layout.describe()}, this node has '
            f'{layout.describe()}: recalibrate with this channel layout or set electrode_grids '
            '(and electrode_grid_file) to match the file')
    if file_preprocessing != preprocessing:
        differing = {name: (value, ours) for (name, value), ours in zip(
            preprocessing_parameters(file_preprocessing).items(),
            preprocessing_parameters(preprocessing).values(), strict=True) if value != ours}
        wanted = ', '.join(f'{name} = {value} (here {ours})' for name, (value, ours) in differing.items())
        example = ' '.join(f'{name}:={value}' for name, (value, _) in differing.items())
        raise CalibrationFileError(
            f'calibration file {path} was made with {wanted}: recalibrate with these parameters, or '
            f'set them to the file\'s values (node: --ros-args -p {example}; offline and calibrate: '
            f'--set emg.{example.replace(" ", " emg.")})')
    channels, columns, dofs = layout.channels, 2 * settings.dof_count, settings.dof_count
    expected = {'synergy_matrix': (channels, columns), 'rest_level': (channels,),
                'tau': (dofs, 2), 'c_min': (dofs,), 'c_max': (dofs,), 'calibration_max': (dofs,),
                'excluded': (channels,), 'auto_excluded': (channels,)}
    for name, shape in expected.items():
        if arrays[name].shape != shape:
            raise CalibrationFileError(f'calibration file {path}: {name} has shape {arrays[name].shape}, '
                                       f'expected {shape}: re-run the calibration')
    for name in ('synergy_matrix', 'tau'):
        if (arrays[name] < 0).any():
            raise CalibrationFileError(f'calibration file {path}: {name} has negative entries (NMF gives '
                                       'non-negative ones): re-run the calibration')
    c_min, c_max = arrays['c_min'], arrays['c_max']
    # A DoF calibrated in no direction (dof_directions 'none') has tau = 0 and c_min = c_max = 0.
    uncalibrated = (c_min == 0) & (c_max == 0) & (arrays['tau'] == 0).all(axis=1)
    if not ((c_min >= 0).all() and ((c_min < c_max) | uncalibrated).all()):
        raise CalibrationFileError(f'calibration file {path}: dead zone c_min {c_min.tolist()} and '
                                   f'saturation c_max {c_max.tolist()} must satisfy 0 <= c_min < c_max per '
                                   'calibrated DoF (eq. 6.8): re-run the calibration')
    return EmgCalibration(
        layout=file_layout, preprocessing=file_preprocessing,
        synergy_matrix=arrays['synergy_matrix'].astype(float), rest_level=arrays['rest_level'],
        activity_threshold=float(meta['activity_threshold_volts']), tau=arrays['tau'],
        c_min=arrays['c_min'], c_max=arrays['c_max'], calibration_max=arrays['calibration_max'],
        excluded=arrays['excluded'].astype(bool), auto_excluded=arrays['auto_excluded'].astype(bool),
        mean_frames=int(meta['mean_frames']), settings=settings, session_label=str(meta['source']),
        quality=dict(meta.get('quality', {})))
