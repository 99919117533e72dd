"""Deterministic synthetic HD-EMG from known non-negative synergies (no rclpy).

Ground truth for tests and benchmarks: each synergy is a smooth spatial pattern on one grid
of the layout (placed by the electrodes' positions, so any channel map works); the seed's
calibration protocol (per DoF, holds at the positive then the negative extreme, then rest)
drives the synergy activations; each channel's raw signal is Gaussian noise whose standard
deviation is its synergy-weighted activation plus a rest level, so the band-passed RMS
envelope follows Z = W C (eq. 6.1). Optionally the noise has a surface-EMG-like spectrum,
and electrodes have faults (a gain, added white noise, line hum).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import butter, sosfilt

from emg_node.core.preprocessing import GridLayout
from emg_node.core.synergies import PHASE_DOF_NEGATIVE, PHASE_DOF_POSITIVE, PHASE_REST
from srl_common.calibration_phases import EVENT_BEGIN, EVENT_END


@dataclass(frozen=True)
class Marker:
    """A calibration phase marker with the fields of srl_interfaces/CalibrationPhase."""

    time_s: float
    phase: str
    index: int
    repetition: int
    event: int
    hmi: str = 'emg'


@dataclass(frozen=True)
class CalibrationProtocol:
    """Seed 001, section 6.2.2: 5 holds of 3 s per direction and DoF, then 5 s of rest."""

    dof_count: int = 2
    repetitions: int = 5
    hold_s: float = 3.0
    ramp_s: float = 0.3
    pause_s: float = 1.5
    rest_s: float = 5.0
    level: float = 1.0
    #: Per DoF: 'both' (the seed), 'positive', 'negative' (holds of that direction only) or 'none'.
    directions: tuple[str, ...] | None = None


def synthetic_synergies(layout: GridLayout, dof_count: int = 2, seed: int = 0,
                        width: float = 1.5, floor: float = 0.02) -> np.ndarray:
    """True W (``C x 2M``, unit columns): a Gaussian patch per synergy on a grid.

    Synergy k lies on grid ``k % grid_count`` at a random centre; patches sharing a grid
    are kept apart so the synergies are distinct, as muscles under different grid areas.
    """
    rng = np.random.default_rng(seed)
    W = np.full((layout.channels, 2 * dof_count), floor)
    centres: dict[int, list[np.ndarray]] = {}
    for k in range(2 * dof_count):
        grid = k % layout.grid_count
        on_grid = layout.grid_of_channel == grid
        rows, cols = layout.grids[grid].shape
        taken = centres.setdefault(grid, [])
        for _ in range(1000):
            centre = rng.uniform([0, 0], [rows - 1, cols - 1])
            if all(np.linalg.norm(centre - other) > 3 * width for other in taken):
                break
        taken.append(centre)
        distance2 = np.sum((layout.positions[on_grid] - centre) ** 2, axis=1)
        W[on_grid, k] += np.exp(-distance2 / (2 * width ** 2))
    return W / np.linalg.norm(W, axis=0)


def protocol_activations(protocol: CalibrationProtocol, sample_rate_hz: float,
                         lead_s: float = 1.0) -> tuple[np.ndarray, list[Marker]]:
    """Synergy activations (``S x 2M``) of the protocol and its phase markers.

    A hold ramps up over ``ramp_s``, holds ``level`` for ``hold_s`` and ramps down; its phase
    spans ramps and hold. Rest ends the session.
    """
    ramp, hold, pause = protocol.ramp_s, protocol.hold_s, protocol.pause_s
    hold_total = 2 * ramp + hold
    total_s = (lead_s + protocol.dof_count * 2 * protocol.repetitions * (hold_total + pause)
               + protocol.rest_s + pause)
    count = round(total_s * sample_rate_hz)
    times = np.arange(count) / sample_rate_hz
    activations = np.zeros((count, 2 * protocol.dof_count))
    markers = []
    start = lead_s
    directions = protocol.directions or ('both',) * protocol.dof_count
    for dof in range(protocol.dof_count):
        for direction, phase in enumerate((PHASE_DOF_POSITIVE, PHASE_DOF_NEGATIVE)):
            if directions[dof] not in ('both', ('positive', 'negative')[direction]):
                continue
            for repetition in range(protocol.repetitions):
                profile = np.clip(np.minimum(times - start, start + hold_total - times) / ramp, 0, 1)
                activations[:, 2 * dof + direction] += protocol.level * profile
                markers += [Marker(start, phase, dof, repetition, EVENT_BEGIN),
                            Marker(start + hold_total, phase, dof, repetition, EVENT_END)]
                start += hold_total + pause
    markers += [Marker(start, PHASE_REST, 0, 0, EVENT_BEGIN),
                Marker(start + protocol.rest_s, PHASE_REST, 0, 0, EVENT_END)]
    return activations, markers


@dataclass
class SyntheticEmg:
    """Raw HD-EMG (volts) for synergy activations; deterministic for a given ``seed``.

    Channel c has standard deviation ``amplitude_volts * gain_c * (W C + rest_fraction)``
    plus a ``noise_volts`` floor; ``flat_channels`` are zero and ``noisy_channels`` are
    multiplied by ``noisy_gain`` (bad electrodes). Faults of single electrodes:
    ``channel_gains`` multiplies a channel's gain (0.03: a dead electrode, 5: a gain fault),
    ``white_noise_volts`` adds white noise of that SD, ``line_hum`` adds a sine of
    (amplitude V, frequency Hz). With ``emg_spectrum`` the unit noise is band-limited by a
    2nd-order Butterworth band-pass 40-160 Hz (variance kept 1): a spectrum like surface EMG's
    (most power 20-250 Hz, median frequency near 90 Hz), unlike white noise's.
    """

    layout: GridLayout
    synergies: np.ndarray
    amplitude_volts: float = 100e-6
    rest_fraction: float = 0.05
    noise_volts: float = 1e-6
    seed: int = 0
    flat_channels: tuple[int, ...] = ()
    noisy_channels: tuple[int, ...] = ()
    noisy_gain: float = 1000.0
    channel_gains: Mapping[int, float] = field(default_factory=dict)
    white_noise_volts: Mapping[int, float] = field(default_factory=dict)
    line_hum: Mapping[int, tuple[float, float]] = field(default_factory=dict)
    emg_spectrum: bool = False
    sample_rate_hz: float = 2048.0
    gains: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(self.seed)
        self.gains = self._rng.uniform(0.7, 1.3, self.layout.channels)
        self.gains[list(self.flat_channels)] = 0.0
        self.gains[list(self.noisy_channels)] *= self.noisy_gain
        for channel, gain in self.channel_gains.items():
            self.gains[channel] *= gain
        self._sample = 0
        if self.emg_spectrum:
            self._shape = butter(2, (40.0, 160.0), 'bandpass', fs=self.sample_rate_hz, output='sos')
            impulse = sosfilt(self._shape, np.r_[1.0, np.zeros(round(self.sample_rate_hz))])
            self._shape_gain = 1.0 / np.sqrt(np.sum(impulse ** 2))  # unit variance for unit white input
            self._state = np.zeros((self._shape.shape[0], 2, self.layout.channels))  # at rest

    def generate(self, activations: np.ndarray) -> np.ndarray:
        """Raw samples (``S x C``) for activations (``S x 2M``); successive calls continue."""
        drive = activations @ self.synergies.T + self.rest_fraction
        std = np.hypot(self.amplitude_volts * drive, self.noise_volts) * self.gains
        noise = self._rng.standard_normal(std.shape)
        if self.emg_spectrum:
            noise, self._state = sosfilt(self._shape, noise, axis=0, zi=self._state)
            noise = noise * self._shape_gain
        raw = std * noise
        for channel, volts in self.white_noise_volts.items():
            raw[:, channel] += volts * self._rng.standard_normal(raw.shape[0])
        t = (self._sample + np.arange(raw.shape[0])) / self.sample_rate_hz
        for channel, (volts, hz) in self.line_hum.items():
            raw[:, channel] += volts * np.sin(2 * np.pi * hz * t)
        self._sample += raw.shape[0]
        return raw
