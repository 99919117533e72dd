"""The feedback pipelines the node runs each tick, over arrays (no rclpy).

``VibrotactileFeedback``: encoded quantities (or a catch-trial pattern) to ViPro duty
cycles through the output stage. ``HapticDisplay``: end-effector position and contact
events to the tactor angle and coin-motor intensities. ``runner.FeedbackRunner`` feeds them
messages (live and offline alike); the benchmark times them. Times are integer nanoseconds of
the node's clock; whether the input is usable (``ramp_start_ns``) is decided by the runner.
"""

from __future__ import annotations

import math

import numpy as np

from vibrotactile_node.core.catch_trials import CatchTrialPattern
from vibrotactile_node.core.haptic_display import ContactPulses, normalised_distance, tactor_angle
from vibrotactile_node.core.output_stage import OutputStage
from vibrotactile_node.core.vipro import ViProEncoder


class VibrotactileFeedback:
    """Robot-state quantities to duty cycles ``[A0, B0, A1, B1, ...]``, with catch trials."""

    def __init__(self, encoder: ViProEncoder, output: OutputStage, catch_seed: int = 0,
                 catch_frequency_hz: float = 0.5, catch_amplitude: float = 1.0) -> None:
        if output.output.size != 2 * encoder.pair_count:
            raise ValueError('the output stage must have one value per motor (2 per pair)')
        self.encoder = encoder
        self.output = output
        self.catch_seed = int(catch_seed)
        self.catch_frequency_hz = float(catch_frequency_hz)
        self.catch_amplitude = float(catch_amplitude)
        self.catch_trial: CatchTrialPattern | None = None
        self.catch_trial_count = 0
        self._quantities = np.full(encoder.pair_count, np.nan)
        self._quantity_values: list[float] | None = None  # the quantities as floats once all finite

    def set_quantities(self, quantities: np.ndarray) -> bool:
        """Take one value per pair; False (kept out) if unusable."""
        values = np.asarray(quantities, dtype=np.float64)
        valid = values.shape == self._quantities.shape and bool(np.isfinite(values).all())
        if valid:
            np.copyto(self._quantities, values)
            self._quantity_values = self._quantities.tolist()
        return valid

    def set_quantity_values(self, quantities: list[float]) -> bool:
        """``set_quantities`` of Python floats (the runner's checked end-effector axes)."""
        valid = len(quantities) == self._quantities.size and all(math.isfinite(q) for q in quantities)
        if valid:
            self._quantities[:] = quantities
            self._quantity_values = list(quantities)
        return valid

    def start_catch_trial(self, now_ns: int) -> int:
        """Play the next catch trial from ``now_ns``; return its index (0, 1, ...)."""
        index = self.catch_trial_count
        self.catch_trial = CatchTrialPattern(self.catch_seed, index, self.encoder.pair_count,
                                             now_ns, self.catch_frequency_hz, self.catch_amplitude)
        self.catch_trial_count += 1
        return index

    def stop_catch_trial(self) -> None:
        self.catch_trial = None

    def wanted(self, now_ns: int) -> np.ndarray:
        """Duty cycles before the output stage: the encoding, or the catch-trial pattern."""
        return np.array(self._wanted_values(now_ns), dtype=np.float64)

    def _wanted_values(self, now_ns: int) -> list[float]:
        # On floats (a handful of motors: numpy's per-call cost would be most of the work);
        # the quantities are finite exactly when ``set_quantities`` has taken some.
        if self.catch_trial is not None:
            return self.encoder.duty_values(
                np.asarray(self.catch_trial.normalised(now_ns), dtype=np.float64).tolist())
        if self._quantity_values is None:
            return [0.0] * (2 * self.encoder.pair_count)
        return self.encoder.encode_values(self._quantity_values)

    def update(self, now_ns: int, ramp_start_ns: int | None, robot_still: bool = False) -> np.ndarray:
        """Duty cycles to send at ``now_ns`` (clamped, rate limited, ramped off since
        ``ramp_start_ns`` when the input is unusable). While ``robot_still`` the motors are
        wanted off (seed 001 7.3.2: they stop when the robot stops), down at the rate limit."""
        wanted = [0.0] * (2 * self.encoder.pair_count) if robot_still else self._wanted_values(now_ns)
        return self.output.step_values(wanted, now_ns, ramp_start_ns)


class HapticDisplay:
    """End-effector distance from rest to tactor angle; contact events to coin pulses.

    ``rest_position_m`` None: the first position received is the rest position.
    """

    def __init__(self, range_of_motion_m: float, rest_position_m: np.ndarray | None,
                 angle_min_rad: float, angle_max_rad: float, pulses: ContactPulses,
                 output: OutputStage) -> None:
        if range_of_motion_m <= 0.0 or not angle_min_rad <= angle_max_rad:
            raise ValueError('haptic display needs a positive range of motion and '
                             'angle_min <= angle_max')
        if output.output.size != 1:
            raise ValueError('the tactor output stage has one value (the normalised distance)')
        self.range_of_motion_m = float(range_of_motion_m)
        self.rest_position_m = None if rest_position_m is None else np.asarray(
            rest_position_m, dtype=np.float64)
        self.angle_min_rad, self.angle_max_rad = float(angle_min_rad), float(angle_max_rad)
        self.pulses = pulses
        self.output = output
        self._distance = 0.0

    def set_position(self, position_m: np.ndarray) -> bool:
        """Take the end-effector position (m); False (kept out) if not finite."""
        position = np.asarray(position_m, dtype=np.float64)
        valid = position.shape == (3,) and bool(np.isfinite(position).all())
        if valid:
            if self.rest_position_m is None:
                self.rest_position_m = position.copy()
            self._distance = normalised_distance(position, self.rest_position_m,
                                                 self.range_of_motion_m)
        return valid

    def set_position_values(self, position_m: list[float]) -> None:
        """``set_position`` of three finite Python floats (m; checked by the runner)."""
        if self.rest_position_m is None:
            self.rest_position_m = np.array(position_m)
        # ``normalised_distance``'s operations: the offset array and norm's sqrt(x . x).
        offset = np.array(position_m) - self.rest_position_m
        self._distance = min(max(float(np.sqrt(offset.dot(offset))) / self.range_of_motion_m, 0.0), 1.0)

    def set_joint_offset(self, offset: float) -> bool:
        """Take a joint's distance from its rest position (m or rad, e.g. the planar XRA's
        extension) instead of the end effector's; False (kept out) if not finite."""
        valid = bool(np.isfinite(offset))
        if valid:
            self._distance = min(abs(float(offset)) / self.range_of_motion_m, 1.0)
        return valid

    def update(self, now_ns: int, ramp_start_ns: int | None) -> tuple[float, float, float]:
        """(tactor angle in rad, left intensity, right intensity) at ``now_ns``; the tactor
        ramps to rest since ``ramp_start_ns`` when the pose is unusable."""
        distance = self.output.step_floats([float(self._distance)], now_ns, ramp_start_ns)[0]
        left, right = self.pulses.intensities(now_ns)
        return tactor_angle(distance, self.angle_min_rad, self.angle_max_rad), left, right
