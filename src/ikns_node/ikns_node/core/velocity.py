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
def _kalman_step(q, position, velocity, covariance, dt, dt2, dt3, r, q_acc):
    """One predict + update of every joint in place (module docstring), the covariance
    [P00, P01, P10, P11] shared, with dt2 = dt^2, dt3 = dt^3, r = position noise^2 and q_acc =
    acceleration noise^2 from the caller (Python's pow: LLVM turns x ** 2.0 into x * x, which
    differs from libm's pow in the last bit). Written as the float loop it replaced, operation
    for operation, so the results are its bits."""
    p00, p01, p10, p11 = covariance[0], covariance[1], covariance[2], covariance[3]
    # Predict: P = F P F' + Q (rows of F P first).
    f00, f01 = p00 + dt * p10, p01 + dt * p11
    p00, p01 = f00 + f01 * dt + dt3 / 3 * q_acc, f01 + dt2 / 2 * q_acc
    p10, p11 = p10 + p11 * dt + dt2 / 2 * q_acc, p11 + dt * q_acc
    # Update with the position measurement.
    inverse = 1.0 / (p00 + r)
    k0, k1 = p00 * inverse, p10 * inverse
    for j in range(q.shape[0]):
        predicted = position[j] + dt * velocity[j]
        residual = q[j] - predicted
        position[j] = predicted + k0 * residual
        velocity[j] = velocity[j] + k1 * residual
    # Joseph form with I - K H = [[1 - k0, 0], [-k1, 1]] (rows of (I - K H) P first).
    a, c = 1.0 - k0, -k1
    m00, m01 = a * p00, a * p01
    m10, m11 = c * p00 + p10, c * p01 + p11
    covariance[0] = m00 * a + k0 * r * k0
    covariance[1] = m00 * c + m01 + k0 * r * k1
    covariance[2] = m10 * a + k1 * r * k0
    covariance[3] = m10 * c + m11 + k1 * r * k1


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
        self._covariance = np.zeros(4)   # P00, P01, P10, P11 of every joint

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) the kernel now, not in a callback."""
        _kalman_step(np.zeros(1), np.zeros(1), np.zeros(1), np.ones(4), 0.01, 1e-4, 1e-6, 2.5e-5, 4.0)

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
            self._covariance = np.array([self.position_noise ** 2, 0.0, 0.0, 1.0])
            return np.zeros(self.joints)
        if q.shape != self._position.shape:
            raise ValueError(f'{q.size} joint angles for a filter of {self.joints} joints')
        _kalman_step(q, self._position, self._velocity, self._covariance, dt, dt ** 2, dt ** 3,
                     self.position_noise ** 2, self.acceleration_noise ** 2)
        return self._velocity.copy()
