"""ViPro duty cycles (seed 001, chapter 7): one motor pair per encoded quantity (no rclpy).

Each pair encodes one quantity q (an end-effector coordinate or a joint torque). Motor A
vibrates for values above the pair's centre, motor B for values below it; the active
motor's duty cycle grows linearly with |q - centre| over the calibrated half-range on that
side, from ``duty_cycle_min`` just off the centre to ``duty_cycle_max`` at the range end
(saturating beyond it). At the centre (within ``dead_band`` of the half-range) both motors
are off. The board turns a duty cycle into a mean motor voltage by eq. 7.1.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: PWM period T of the ViPro board (seed 001, section 7.2): 1 ms.
PWM_PERIOD_S = 1e-3
#: Maximal motor supply voltage V_A (seed 001, section 7.2): 3.6 V.
SUPPLY_VOLTAGE_V = 3.6
#: The board drives up to eight motor pairs (seed 001, section 7.2).
MAX_MOTOR_PAIRS = 8


def motor_voltage(on_time_s: np.ndarray | float, pwm_period_s: float = PWM_PERIOD_S,
                  supply_voltage_v: float = SUPPLY_VOLTAGE_V) -> np.ndarray:
    """Mean motor voltage V_i = delta_i / T * V_A in V (eq. 7.1).

    ``on_time_s`` is delta_i, the PWM on-time in s per period T = ``pwm_period_s``.
    """
    return np.asarray(on_time_s, dtype=np.float64) / pwm_period_s * supply_voltage_v


def pwm_on_time(duty_cycle: np.ndarray | float, pwm_period_s: float = PWM_PERIOD_S) -> np.ndarray:
    """PWM on-time delta in s of a duty cycle given as a fraction of the period T."""
    return np.asarray(duty_cycle, dtype=np.float64) * pwm_period_s


@dataclass(frozen=True)
class EncodingRanges:
    """Per-pair range of the encoded quantities (SI units of the quantity: m or N m).

    ``minimum < centre < maximum`` element-wise; the pair's B motor spans
    [minimum, centre], its A motor [centre, maximum].
    """

    minimum: np.ndarray
    centre: np.ndarray
    maximum: np.ndarray

    @classmethod
    def from_sequences(cls, minimum: Sequence[float], centre: Sequence[float] | None,
                       maximum: Sequence[float]) -> EncodingRanges:
        """Ranges from lists; ``centre`` None or empty: the midpoint of each range."""
        low = np.asarray(minimum, dtype=np.float64)
        high = np.asarray(maximum, dtype=np.float64)
        mid = (low + high) / 2.0 if centre is None or len(centre) == 0 else np.asarray(
            centre, dtype=np.float64)
        ranges = cls(low, mid, high)
        ranges.check()
        return ranges

    @property
    def pair_count(self) -> int:
        return int(self.centre.size)

    def check(self) -> None:
        """Raise ``ValueError`` saying which pair's range is unusable."""
        sizes = {self.minimum.size, self.centre.size, self.maximum.size}
        if len(sizes) != 1:
            raise ValueError(f'range minimum, centre and maximum have different lengths '
                             f'{self.minimum.size}, {self.centre.size}, {self.maximum.size}')
        if not 1 <= self.pair_count <= MAX_MOTOR_PAIRS:
            raise ValueError(f'{self.pair_count} motor pairs; the board drives 1 to {MAX_MOTOR_PAIRS}')
        values = np.concatenate([self.minimum, self.centre, self.maximum])
        if not np.isfinite(values).all():
            raise ValueError('ranges must be finite')
        bad = np.flatnonzero(~((self.minimum < self.centre) & (self.centre < self.maximum)))
        if bad.size:
            raise ValueError(f'pairs {bad.tolist()} need minimum < centre < maximum, got minimum '
                             f'{self.minimum[bad]}, centre {self.centre[bad]}, maximum '
                             f'{self.maximum[bad]}')


class ViProEncoder:
    """Quantities (one per pair) to duty cycles of motors ``[1A, 1B, 2A, 2B, ...]``.

    ``duty_cycle_min``/``duty_cycle_max`` are fractions of the PWM period (the seed's delta
    range divided by T); the seed adjusts that range to the feedback in use.
    """

    def __init__(self, ranges: EncodingRanges, duty_cycle_min: float, duty_cycle_max: float,
                 dead_band: float = 0.0) -> None:
        if not 0.0 <= duty_cycle_min <= duty_cycle_max <= 1.0:
            raise ValueError(f'need 0 <= duty_cycle_min ({duty_cycle_min}) <= duty_cycle_max '
                             f'({duty_cycle_max}) <= 1')
        if not 0.0 <= dead_band < 1.0:
            raise ValueError(f'dead_band {dead_band} must be in [0, 1)')
        ranges.check()
        self.ranges = ranges
        self.duty_cycle_min = float(duty_cycle_min)
        self.duty_cycle_max = float(duty_cycle_max)
        self.dead_band = float(dead_band)
        self._upper_span = ranges.maximum - ranges.centre
        self._lower_span = ranges.centre - ranges.minimum
        self._out = np.zeros(2 * ranges.pair_count)
        self._centre = np.asarray(ranges.centre, dtype=np.float64).tolist()
        self._upper_values = np.asarray(self._upper_span, dtype=np.float64).tolist()
        self._lower_values = np.asarray(self._lower_span, dtype=np.float64).tolist()

    @property
    def pair_count(self) -> int:
        return self.ranges.pair_count

    def normalise(self, quantities: np.ndarray) -> np.ndarray:
        """Signed position of each quantity in its range: -1 at minimum, 0 at centre, +1 at
        maximum, clipped to [-1, 1]."""
        return np.array(self._normalised_values(quantities))

    def _normalised_values(self, quantities: np.ndarray) -> list[float]:
        return self._normalised_from_values(np.asarray(quantities, dtype=np.float64).tolist())

    def _normalised_from_values(self, quantities: list[float]) -> list[float]:
        # On floats (one value per pair): the same operations as the array form
        # clip((q - centre) / span, -1, 1), span by the side of the centre.
        out = []
        for value, centre, upper, lower in zip(quantities, self._centre, self._upper_values,
                                               self._lower_values, strict=True):
            offset = value - centre
            # min(max(x, -1.0), 1.0) as the builtins decide it (see ``OutputStage.step_floats``).
            x = offset / (upper if offset >= 0.0 else lower)
            x = -1.0 if x < -1.0 else x
            out.append(1.0 if x > 1.0 else x)
        return out

    def duty_cycles_from_normalised(self, normalised: np.ndarray) -> np.ndarray:
        """Duty cycles ``[A0, B0, A1, B1, ...]`` of signed normalised values in [-1, 1]."""
        out = self.duty_values(np.asarray(normalised, dtype=np.float64).tolist())
        return np.array(out) if out else self._out.copy()

    def duty_values(self, normalised: list[float]) -> list[float]:
        """``duty_cycles_from_normalised`` on Python floats, in and out."""
        low, width, dead_band = self.duty_cycle_min, self.duty_cycle_max - self.duty_cycle_min, self.dead_band
        out = []
        for value in normalised:
            magnitude = abs(value)
            duty = low + width * magnitude if magnitude > dead_band else 0.0
            out += (duty if value > 0.0 else 0.0, duty if value < 0.0 else 0.0)
        return out

    def encode(self, quantities: np.ndarray) -> np.ndarray:
        """Duty cycles ``[A0, B0, A1, B1, ...]`` (fractions of T) of one value per pair."""
        return self.duty_cycles_from_normalised(self._normalised_values(quantities))

    def encode_values(self, quantities: list[float]) -> list[float]:
        """``encode`` on Python floats, in and out."""
        return self.duty_values(self._normalised_from_values(quantities))



def pair_motor_ids(motor_ids: Sequence[str]) -> list[tuple[str, str]]:
    """``[(A, B), ...]`` from the flat motor id list ``[1A, 1B, 2A, 2B, ...]``."""
    if len(motor_ids) % 2 or not motor_ids:
        raise ValueError(f'motor_ids must list A and B of each pair, got {list(motor_ids)}')
    return [(motor_ids[i], motor_ids[i + 1]) for i in range(0, len(motor_ids), 2)]
