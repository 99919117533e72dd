"""Joint velocities from joint angles: a constant-velocity Kalman filter per joint.

Used when the JointState source leaves ``velocity`` empty. Raw finite differences amplify
marker noise (noise / dt); the filter's white-acceleration model (process noise density
``acceleration_noise`` rad/s^2 per sqrt(Hz)) and measurement noise ``position_noise`` rad
trade lag for noise. Per joint the state is [q, q-dot] with

    F = [[1, dt], [0, 1]],  Q = a^2 [[dt^3/3, dt^2/2], [dt^2/2, dt]],  H = [1, 0],  R = r^2,

predict x = F x, P = F P F' + Q; update K = P H' / (H P H' + R), x += K (z - H x),
P = (I - K H) P (I - K H)' + K R K' (Joseph form). The joints are independent and share
F, Q, H, R and the initial P, so their covariances are equal: one 2x2 P serves all J
joints and the states update as arrays (the same equations as filterpy's KalmanFilter
over the block-diagonal 2J state, equal to it to rounding, without 2J x 2J products).
"""

from __future__ import annotations

import numpy as np

from srl_common.compiled import kernel


@kernel
def _update_states(q, position, velocity, dt, k0, k1):
    """Per joint, in place: predicted = x + dt v, residual = q - predicted, x = predicted +
    k0 residual, v += k1 residual (the float operations of the loop this replaced, in order)."""
    for j in range(q.shape[0]):
        predicted = position[j] + dt * velocity[j]
        residual = q[j] - predicted
        position[j] = predicted + k0 * residual
        velocity[j] = velocity[j] + k1 * residual


class JointVelocityEstimator:
    """Streaming q-dot estimate; ``update(t, q)`` returns the filtered velocity (J,) rad/s."""

    def __init__(self, joints: int, position_noise: float = 0.005,
                 acceleration_noise: float = 2.0, max_gap: float = 0.5) -> None:
        self.joints = joints
        self.position_noise = position_noise
        self.acceleration_noise = acceleration_noise
        self.max_gap = max_gap
        self._time: float | None = None
        self._position = np.zeros(joints)
        self._velocity = np.zeros(joints)
        self._covariance = (0.0, 0.0, 0.0, 0.0)   # P00, P01, P10, P11 of every joint

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) the per-joint kernel now, not in a callback."""
        _update_states(np.zeros(1), np.zeros(1), np.zeros(1), 0.01, 0.5, 0.5)

    def reset(self) -> None:
        self._time = None

    def update(self, time_s: float, q: np.ndarray) -> np.ndarray:
        """Filter one sample at ``time_s`` seconds; restart after a gap or a time step <= 0."""
        q = np.asarray(q, dtype=float)
        dt = None if self._time is None else time_s - self._time
        self._time = time_s
        if dt is None or dt <= 0.0 or dt > self.max_gap:
            self._position = q.copy()
            self._velocity = np.zeros(self.joints)
            self._covariance = (self.position_noise ** 2, 0.0, 0.0, 1.0)
            return np.zeros(self.joints)
        # Predict: P = F P F' + Q.
        p00, p01, p10, p11 = self._covariance
        q_acc = self.acceleration_noise ** 2
        f00, f01 = p00 + dt * p10, p01 + dt * p11          # rows of F P
        p00, p01 = f00 + f01 * dt + dt ** 3 / 3 * q_acc, f01 + dt ** 2 / 2 * q_acc
        p10, p11 = p10 + p11 * dt + dt ** 2 / 2 * q_acc, p11 + dt * q_acc
        # Update with the position measurement.
        r = self.position_noise ** 2
        inverse = 1.0 / (p00 + r)
        k0, k1 = p00 * inverse, p10 * inverse
        # Per joint, compiled (numpy's per-call cost on 7 values is most of the work).
        if q.shape != self._position.shape:
            raise ValueError(f'{q.size} joint angles for a filter of {self.joints} joints')
        _update_states(q, self._position, self._velocity, dt, k0, k1)
        # Joseph form with I - K H = [[1 - k0, 0], [-k1, 1]].
        a, c = 1.0 - k0, -k1
        m00, m01 = a * p00, a * p01                         # rows of (I - K H) P
        m10, m11 = c * p00 + p10, c * p01 + p11
        self._covariance = (m00 * a + k0 * r * k0, m00 * c + m01 + k0 * r * k1,
                            m10 * a + k1 * r * k0, m10 * c + m11 + k1 * r * k1)
        return self._velocity.copy()
