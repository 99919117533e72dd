"""EKNS foot control signal and its calibration (seed 000, experiment 4, eq. 4).

f = theta / theta-hat if theta <= theta-hat, else 1, where theta is the foot dorsiflexion
angle (between the ground and the sole, radians) and theta-hat the mean of the maximal
angles of the calibration's repetitions (10 in the seed). Plantar flexion (theta < 0) is
outside eq. 4's intended range; it is clipped to 0 so that f stays in [0, 1].
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: Repetitions of maximal dorsiflexion in the seed's calibration.
SEED_REPETITIONS = 10


class EknsCalibrationError(ValueError):
    """EKNS calibration data the decoder refuses; the message says what to do."""


@dataclass(frozen=True)
class EknsCalibration:
    """theta-hat (radians), the per-repetition maxima, and the foot joint's name."""

    mean_maximum: float
    maxima: np.ndarray
    joint_name: str
    source: str = ''

    def summary(self) -> dict:
        return {'theta_hat_rad': round(self.mean_maximum, 4), 'repetitions': len(self.maxima),
                'maxima_rad': [round(float(v), 4) for v in self.maxima], 'joint': self.joint_name}


def calibrate_ekns(repetitions: Sequence[np.ndarray], joint_name: str, *,
                   required: int = SEED_REPETITIONS, min_angle: float = np.deg2rad(2.0),
                   source: str = '') -> EknsCalibration:
    """theta-hat from the angle samples of each maximal-dorsiflexion repetition.

    Raises ``EknsCalibrationError`` for fewer than ``required`` repetitions, an empty or
    non-finite repetition, or a mean maximum below ``min_angle`` (no dorsiflexion).
    """
    if len(repetitions) < required:
        raise EknsCalibrationError(
            f'{len(repetitions)} maximal dorsiflexion repetitions recorded, {required} are needed: '
            'repeat the max_dorsiflexion phase until all repetitions are recorded')
    maxima = []
    for index, samples in enumerate(repetitions):
        samples = np.asarray(samples, dtype=float)
        if samples.size == 0 or not np.isfinite(samples).all():
            raise EknsCalibrationError(
                f'repetition {index} holds no valid foot angle samples: check that '
                f'{joint_name!r} is published during the phase, then repeat it')
        maxima.append(float(samples.max()))
    mean_maximum = float(np.mean(maxima))
    if mean_maximum < min_angle:
        raise EknsCalibrationError(
            f'mean maximal dorsiflexion {np.rad2deg(mean_maximum):.1f} deg is below '
            f'{np.rad2deg(min_angle):.1f} deg: lift the toes as far as possible in each repetition '
            'and check the sign of the foot angle')
    return EknsCalibration(mean_maximum, np.array(maxima), joint_name, source)


def foot_signal(theta: float, mean_maximum: float) -> float:
    """Eq. 4: f = theta / theta-hat, capped at 1 (and at 0 below, see the module docstring)."""
    return min(max(theta / mean_maximum, 0.0), 1.0)
