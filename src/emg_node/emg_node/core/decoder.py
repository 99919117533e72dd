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


def _proportional_speed(c: float, c_min: float, c_max: float, v_max: float) -> float:
    """``proportional_velocity`` of one value, the same float (numpy's operations one by one:
    sign(c) * where(|c| <= c_min, 0, where(|c| >= c_max, v_max, |c| / c_max * v_max)))."""
    magnitude = abs(c)
    if magnitude >= c_max:
        speed = v_max
    elif magnitude != magnitude:
        speed = magnitude  # NaN
    else:
        speed = magnitude / c_max * v_max  # c_max > |c| >= 0 here: no division by zero
    if magnitude <= c_min:
        speed = 0.0
    sign = 1.0 if c > 0 else -1.0 if c < 0 else 0.0 if c == 0 else c  # np.sign: +0 for both zeros
    return sign * speed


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
        # decode_latest's operands as Python floats (exact conversions).
        self._tau_p, self._tau_n = self.tau[:, 0].tolist(), self.tau[:, 1].tolist()
        dofs = self.dof_count
        self._c_min = np.broadcast_to(np.asarray(self.c_min, dtype=np.float64), (dofs,)).tolist()
        self._c_max = np.broadcast_to(np.asarray(self.c_max, dtype=np.float64), (dofs,)).tolist()
        self._calibrated = np.broadcast_to(np.asarray(self.calibrated, dtype=bool), (dofs,)).tolist()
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

        The same floats as ``decode``: after the pseudo-inverse product (numpy's, as ``control``),
        each of ``control``'s, the running sum's, the mean's and eqs. 6.7-6.8's operations is the
        same IEEE double operation on the same operands, done on Python floats (a few dozen values
        per block: numpy's per-call cost, not arithmetic, is what a block of 4 frames spends), with
        the velocity law evaluated on the last frame only.
        """
        activity = frames - self.rest_level
        np.maximum(activity, 0.0, out=activity)
        components = (activity @ self.pseudo_inverse.T).tolist()
        k, tau_p, tau_n = self.mean_frames, self._tau_p, self._tau_n
        dofs = range(len(tau_p))
        rows = self._history.tolist()
        history_rows = len(rows)
        rows += [[tau_p[i] * row[2 * i] - tau_n[i] * row[2 * i + 1] for i in dofs] for row in components]
        # decode's cumsum from its zero row: cumulative[0] = 0, cumulative[r + 1] = cumulative[r] + rows[r].
        cumulative = [[0.0] * len(tau_p)]
        for row in rows:
            previous = cumulative[-1]
            cumulative.append([previous[i] + row[i] for i in dofs])
        seen, c_max, calibrated = self._frames_seen, self._c_max, self._calibrated
        saturated, c_mean = 0, []
        for j in range(len(rows) - history_rows):
            divisor = min(seen + j + 1, k)  # until k frames were seen, the frames that exist
            c_mean = [(cumulative[k + j][i] - cumulative[j][i]) / divisor for i in dofs]
            saturated += any(calibrated[i] and abs(c_mean[i]) >= c_max[i] for i in dofs)
        self._frames_seen = seen + len(rows) - history_rows
        self._history = np.array(rows[len(rows) - (k - 1):], dtype=np.float64).reshape(k - 1, len(tau_p))
        velocity = [_proportional_speed(c, self._c_min[i], c_max[i], self.v_max) if calibrated[i] else 0.0
                    for i, c in enumerate(c_mean)]
        return np.array(velocity, dtype=np.float64), saturated

    def saturated(self, c_mean: np.ndarray) -> np.ndarray:
        """Per frame and calibrated DoF: |c_M| at or above c_max (the velocity is v_max)."""
        return (np.abs(c_mean) >= self.c_max) & self.calibrated
