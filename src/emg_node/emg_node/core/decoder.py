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
from srl_common.compiled import kernel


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


@kernel
def _speed(c: float, c_min: float, c_max: float, v_max: float) -> float:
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
    if c > 0:
        sign = 1.0
    elif c < 0:
        sign = -1.0
    elif c == 0:
        sign = 0.0
    else:
        sign = c  # NaN (np.sign: +0 for both zeros)
    return sign * speed


@kernel
def latest_velocity(components: np.ndarray, tau: np.ndarray, history: np.ndarray, seen: int, k: int,
                    c_min: np.ndarray, c_max: np.ndarray, calibrated: np.ndarray, v_max: float,
                    velocity: np.ndarray, new_history: np.ndarray) -> int:
    """Eqs. 6.6-6.8 of a block's pseudo-inverse products ``components`` (``F x 2M``, F >= 1), as
    ``SynergyDecoder.decode``: c_i = tau_i1 p_i - tau_i2 n_i per frame after the ``k - 1`` kept
    values ``history``; the running sum from 0 (the cumsum: s_0 = 0, s_r+1 = s_r + c_r); c_M =
    (s_k+j - s_j) / min(seen + j + 1, k); the number of frames with a calibrated DoF at
    |c_M| >= c_max returned, the last frame's velocity into ``velocity`` and the last ``k - 1``
    values of c into ``new_history``."""
    frames = components.shape[0]
    dofs = tau.shape[0]
    before = history.shape[0]
    rows = np.empty((before + frames, dofs))
    rows[:before] = history
    for r in range(frames):
        for i in range(dofs):
            rows[before + r, i] = tau[i, 0] * components[r, 2 * i] - tau[i, 1] * components[r, 2 * i + 1]
    cumulative = np.empty((before + frames + 1, dofs))
    for i in range(dofs):
        cumulative[0, i] = 0.0
    for r in range(before + frames):
        for i in range(dofs):
            cumulative[r + 1, i] = cumulative[r, i] + rows[r, i]
    saturated = 0
    c_mean = np.empty(dofs)
    for j in range(frames):
        divisor = min(seen + j + 1, k)  # until k frames were seen, the frames that exist
        any_saturated = False
        for i in range(dofs):
            c_mean[i] = (cumulative[k + j, i] - cumulative[j, i]) / divisor
            if calibrated[i] and abs(c_mean[i]) >= c_max[i]:
                any_saturated = True
        saturated += any_saturated
    for i in range(dofs):
        velocity[i] = _speed(c_mean[i], c_min[i], c_max[i], v_max) if calibrated[i] else 0.0
    new_history[:] = rows[before + frames - (k - 1):]
    return saturated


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
        # decode_latest's operands, one per DoF, in the kernel's types.
        def per_dof(values, dtype) -> np.ndarray:
            return np.array(np.broadcast_to(np.asarray(values, dtype=dtype), (self.dof_count,)))

        self._tau = np.ascontiguousarray(self.tau, dtype=np.float64)
        self._c_min, self._c_max = per_dof(self.c_min, np.float64), per_dof(self.c_max, np.float64)
        self._calibrated = per_dof(self.calibrated, bool)
        self.reset()
        # Compiled (or loaded from numba's cache) here, where the decoder is built, not at a block
        # (silently: an absurd calibration's overflow is the runner's to report, on real frames).
        with np.errstate(all='ignore'):
            self.decode_latest(np.zeros((1, calibration.synergy_matrix.shape[0])))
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
        same IEEE double operation on the same operands, in ``latest_velocity`` (compiled: a few
        dozen values per block, where numpy's per-call cost, not arithmetic, is what 4 frames
        spend), with the velocity law evaluated on the last frame only.
        """
        if frames.shape[0] == 0:  # no frame: nothing decoded, the state as it was
            return np.empty(0), 0
        activity = frames - self.rest_level
        np.maximum(activity, 0.0, out=activity)
        components = np.ascontiguousarray(activity @ self.pseudo_inverse.T)
        velocity = np.empty(self.dof_count)
        history = np.empty_like(self._history)
        saturated = latest_velocity(components, self._tau, self._history, self._frames_seen, self.mean_frames,
                                    self._c_min, self._c_max, self._calibrated, self.v_max, velocity, history)
        self._frames_seen += frames.shape[0]
        self._history = history
        return velocity, int(saturated)

    def saturated(self, c_mean: np.ndarray) -> np.ndarray:
        """Per frame and calibrated DoF: |c_M| at or above c_max (the velocity is v_max)."""
        return (np.abs(c_mean) >= self.c_max) & self.calibrated
