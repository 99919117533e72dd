"""The decoder's settings from its parameters (no rclpy): one derivation for node, offline, calibrate.

``EmgSettings.from_parameters`` takes any namespace holding the node's parameter names (the
node's declared values, or ``emg_node.parameters.resolve`` offline) and applies the node's
cross-checks: band edges below Nyquist, window and hop whole numbers of samples with the
window a multiple of the hop (frames every hop, seed 001 section 6.3), c_min below c_max
(eq. 6.8), excluded channels inside the layout, the electrode grids known (presets,
``electrode_grid_file``, ROWSxCOLS) and one ``dof_directions`` entry per DoF. A refusal is a
``SettingsError`` naming the parameter and the fix.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from emg_node.core.electrode_grids import layout_from_names
from emg_node.core.layout import LayoutError
from emg_node.core.preprocessing import GridLayout, PreprocessingSettings
from emg_node.core.synergies import DIRECTIONS, CalibrationSettings

#: The commanded DoFs (index 0 of the phase markers is dof1).
DOF_NAMES = ('dof1', 'dof2')


class SettingsError(ValueError):
    """Parameters that do not make a decoder; the message names the parameter and the fix."""


def _samples(seconds: float, rate: float, name: str) -> int:
    count = round(seconds * rate)
    if count < 1 or abs(count - seconds * rate) > 1e-6 * max(1.0, seconds * rate):
        raise SettingsError(f"emg_node: parameter '{name}' = {seconds} s is not a whole number of "
                            f'samples at {rate} Hz: choose a multiple of {1.0 / rate} s')
    return count


@dataclass(frozen=True)
class EmgSettings:
    """What the runner needs, derived once from the parameters."""

    layout: GridLayout
    preprocessing: PreprocessingSettings
    calibration: CalibrationSettings
    v_max: float = 1.0
    input_timeout: float = 0.25  # s without a good block before the command goes invalid
    time_jump_tolerance: float = 1.0  # s a block's stamp may lead the node clock
    publish_envelope: bool = True
    calibrate_from_markers: bool = True
    max_calibration_s: float = 600.0
    calibration_file: str = ''

    @property
    def sample_rate(self) -> float:
        return self.preprocessing.sample_rate_hz

    @property
    def frame_rate(self) -> float:
        return self.preprocessing.sample_rate_hz / self.preprocessing.rms_hop

    @property
    def tick_period_s(self) -> float:
        """The stale-input check period (half the timeout, so staleness is seen within 1.5 x)."""
        return self.input_timeout / 2

    @classmethod
    def from_parameters(cls, p: Any) -> EmgSettings:
        try:
            layout = layout_from_names(list(p.electrode_grids), p.electrode_grid_file)
        except LayoutError as error:
            raise SettingsError(f'emg_node: electrode_grids {list(p.electrode_grids)}: {error}') from None
        directions = tuple(p.dof_directions)
        if len(directions) != len(DOF_NAMES) or any(d not in DIRECTIONS for d in directions) or all(
                d == 'none' for d in directions):
            raise SettingsError(f'emg_node: dof_directions {list(directions)} must list one of '
                                f'{list(DIRECTIONS)} for each of {list(DOF_NAMES)}, not all none')
        if not p.band_low_hz < p.band_high_hz < p.sample_rate / 2:
            raise SettingsError(f'emg_node: band edges {p.band_low_hz}-{p.band_high_hz} Hz must increase '
                                f'and stay below Nyquist ({p.sample_rate / 2} Hz): '
                                'fix band_low_hz/band_high_hz')
        window = _samples(p.rms_window_s, p.sample_rate, 'rms_window_s')
        hop = _samples(p.rms_hop_s, p.sample_rate, 'rms_hop_s')
        if window % hop:
            raise SettingsError(f'emg_node: rms_window_s ({window} samples) must be a multiple of '
                                f'rms_hop_s ({hop} samples)')
        if not p.c_min_fraction < p.c_max_fraction:
            raise SettingsError('emg_node: c_min_fraction must be below c_max_fraction')
        bad = [c for c in p.exclude_channels if c >= layout.channels]
        if bad:
            raise SettingsError(f'emg_node: exclude_channels {bad} are not channels of {layout.describe()}')
        preprocessing = PreprocessingSettings(float(p.sample_rate), p.filter_order, float(p.band_low_hz),
                                              float(p.band_high_hz), window, hop)
        frame_rate = p.sample_rate / hop
        calibration = CalibrationSettings(
            dof_count=len(DOF_NAMES), nmf_layers=p.nmf_layers, nmf_max_iter=p.nmf_max_iter,
            nmf_seed=p.nmf_seed, rest_threshold_sigma=p.rest_threshold_sigma,
            min_active_fraction=p.min_active_fraction, extreme_percentile=p.extreme_percentile,
            c_min_fraction=p.c_min_fraction, c_max_fraction=p.c_max_fraction,
            mean_frames=max(1, round(p.mean_window_s * frame_rate)),
            max_synergy_condition=p.max_synergy_condition,
            min_direction_selectivity=p.min_direction_selectivity,
            bad_channel_ratio=p.bad_channel_ratio, bad_channel_robust_z=p.bad_channel_robust_z,
            bad_channel_dead_ratio=p.bad_channel_dead_ratio,
            bad_channel_line_fraction=p.bad_channel_line_fraction,
            bad_channel_spectrum_ratio=p.bad_channel_spectrum_ratio,
            exclude_channels=tuple(p.exclude_channels), dof_directions=directions)
        return cls(layout, preprocessing, calibration, v_max=float(p.v_max),
                   input_timeout=float(p.input_timeout), time_jump_tolerance=float(p.time_jump_tolerance),
                   publish_envelope=bool(p.publish_envelope),
                   calibrate_from_markers=bool(p.calibrate_from_markers),
                   max_calibration_s=float(p.max_calibration_s), calibration_file=str(p.calibration_file))
