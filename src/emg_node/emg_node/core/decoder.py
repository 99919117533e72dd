"""Online synergy decoder: envelope frames to proportional 2-DoF velocity (no rclpy).

Seed 001, section 6.2.3: C = W^+ Z (eqs. 6.4-6.5, the pseudo-inverse precomputed once),
c_i = tau_i1 c_i^p - tau_i2 c_i^n (eq. 6.6), c_M the mean of c over 62.5 ms, and the
proportional velocity with dead zone and saturation (eqs. 6.7-6.8). W's all-zero columns
(directions a ``dof_directions`` calibration did not record) are left out of the
pseudo-inverse, and a DoF that was not calibrated commands 0.
"""

from __future__ import annotations

import numpy as np

from emg_node.core.synergies import EmgCalibration


def proportional_velocity(c_mean: np.ndarray, c_min: np.ndarray, c_max: np.ndarray,
                          v_max: float = 1.0) -> np.ndarray:
    """Eqs. 6.7-6.8 applied to ``|c_M|`` with the sign of ``c_M``.

    v = c_M / c_max * v_max for c_min < |c_M| < c_max; 0 for |c_M| <= c_min; v_max for
    |c_M| >= c_max. ``c_min``/``c_max`` broadcast over the last (DoF) axis.
    """
    c_mean = np.asarray(c_mean, dtype=float)
    magnitude = np.abs(c_mean)
    with np.errstate(divide='ignore', invalid='ignore'):  # c_max 0: an uncalibrated DoF (masked later)
        speed = np.where(magnitude >= c_max, v_max, magnitude / c_max * v_max)
    speed = np.where(magnitude <= c_min, 0.0, speed)
    return np.sign(c_mean) * speed


class SynergyDecoder:
    """Stateful decoder of envelope frames (``F x C``) into velocities (``F x M``) in [-1, 1].

    Keeps the last ``mean_frames - 1`` control values so the 62.5 ms mean runs across calls.
    """

    def __init__(self, calibration: EmgCalibration, v_max: float = 1.0) -> None:
        self.calibration = calibration
        self.v_max = float(v_max)
        included = ~calibration.excluded
        used = np.linalg.norm(calibration.synergy_matrix, axis=0) > 0
        W = calibration.synergy_matrix[included][:, used]
        # Eq. 6.5; excluded channels and unrecorded directions get zero weight, so frames keep
        # all C channels and C all 2M components.
        channels, columns = calibration.synergy_matrix.shape
        self.pseudo_inverse = np.zeros((columns, channels))
        self.pseudo_inverse[np.ix_(used, included)] = np.linalg.pinv(W)
        self.calibrated = calibration.calibrated_dofs
        self.rest_level = calibration.rest_level
        self.tau = calibration.tau
        self.c_min, self.c_max = calibration.c_min, calibration.c_max
        self.mean_frames = calibration.mean_frames
        self._zero_row = np.zeros((1, self.dof_count))  # the running sum's start (decode's vstack)
        self.reset()

    @property
    def dof_count(self) -> int:
        return self.tau.shape[0]

    def reset(self) -> None:
        self._history = np.zeros((self.mean_frames - 1, self.dof_count))
        self._frames_seen = 0

    def control(self, frames: np.ndarray) -> np.ndarray:
        """c_i per frame (eqs. 6.4-6.6), ``F x M``, without averaging."""
        activity = frames - self.rest_level
        np.maximum(activity, 0.0, out=activity)
        components = activity @ self.pseudo_inverse.T
        return self.tau[:, 0] * components[:, 0::2] - self.tau[:, 1] * components[:, 1::2]

    def decode(self, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Velocities (``F x M``, eqs. 6.7-6.8) and c_M (``F x M``) for envelope frames."""
        control = self.control(np.atleast_2d(frames))
        extended = np.concatenate([self._history, control])
        cumulative = np.cumsum(np.vstack([np.zeros(self.dof_count), extended]), axis=0)
        k = self.mean_frames
        sums = cumulative[k:] - cumulative[:-k]
        # Until mean_frames frames were seen, average over the frames that exist.
        seen = np.minimum(self._frames_seen + np.arange(1, control.shape[0] + 1), k)
        c_mean = sums / seen[:, None]
        self._frames_seen += control.shape[0]
        self._history = extended[extended.shape[0] - (k - 1):]
        velocity = proportional_velocity(c_mean, self.c_min, self.c_max, self.v_max)
        return np.where(self.calibrated, velocity, 0.0), c_mean

    def decode_latest(self, frames: np.ndarray) -> tuple[np.ndarray, int]:
        """What the runner publishes of ``decode(frames)``: the last frame's velocity (``M``) and
        the number of frames with a saturated DoF, with the same state afterwards.

        The same floats as ``decode`` (the same operations on the same operands: the running sum
        from a zero row, differences of it, the division by the frames seen), with the velocity
        law evaluated on the last frame only and the constant work done once.
        """
        control = self.control(frames)
        count, k = control.shape[0], self.mean_frames
        padded = np.concatenate((self._zero_row, self._history, control))  # [0, history, control]
        cumulative = np.cumsum(padded, axis=0)
        sums = cumulative[k:] - cumulative[:-k]
        seen = self._frames_seen
        if seen + 1 >= k:
            c_mean = sums / float(k)  # every frame averages k values (the division decode does)
        else:
            c_mean = sums / np.minimum(seen + np.arange(1, count + 1), k)[:, None]
        self._frames_seen = seen + count
        self._history = padded[padded.shape[0] - (k - 1):]
        last = c_mean[-1]
        speed = proportional_velocity(last, self.c_min, self.c_max, self.v_max)
        velocity = np.where(self.calibrated, speed, 0.0)
        saturated = int(((np.abs(c_mean) >= self.c_max) & self.calibrated).any(axis=1).sum())
        return velocity, saturated

    def saturated(self, c_mean: np.ndarray) -> np.ndarray:
        """Per frame and calibrated DoF: |c_M| at or above c_max (the velocity is v_max)."""
        return (np.abs(c_mean) >= self.c_max) & self.calibrated
