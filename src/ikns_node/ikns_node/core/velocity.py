"""Joint velocities from joint angles: a constant-velocity Kalman filter per joint (filterpy).

Used when the JointState source leaves ``velocity`` empty. Raw finite differences amplify
marker noise (noise / dt); the filter's white-acceleration model (process noise density
``acceleration_noise`` rad/s^2 per sqrt(Hz)) and measurement noise ``position_noise`` rad
trade lag for noise. The J joints are independent, so one filter over the 2J state
[q, q-dot] with block-diagonal matrices is used, rebuilt for each sample's time step.
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter


class JointVelocityEstimator:
    """Streaming q-dot estimate; ``update(t, q)`` returns the filtered velocity (J,) rad/s."""

    def __init__(self, joints: int, position_noise: float = 0.005,
                 acceleration_noise: float = 2.0, max_gap: float = 0.5) -> None:
        self.joints = joints
        self.position_noise = position_noise
        self.acceleration_noise = acceleration_noise
        self.max_gap = max_gap
        self._filter = KalmanFilter(dim_x=2 * joints, dim_z=joints)
        self._filter.H = np.hstack([np.eye(joints), np.zeros((joints, joints))])
        self._filter.R = np.eye(joints) * position_noise ** 2
        self._time: float | None = None

    def reset(self) -> None:
        self._time = None

    def update(self, time_s: float, q: np.ndarray) -> np.ndarray:
        """Filter one sample at ``time_s`` seconds; restart after a gap or a time step <= 0."""
        q = np.asarray(q, dtype=float)
        dt = None if self._time is None else time_s - self._time
        if dt is None or dt <= 0.0 or dt > self.max_gap:
            self._filter.x = np.concatenate([q, np.zeros(self.joints)])[:, None]
            self._filter.P = np.diag(np.concatenate([np.full(self.joints, self.position_noise ** 2),
                                                     np.full(self.joints, 1.0)]))
            self._time = time_s
            return np.zeros(self.joints)
        eye = np.eye(self.joints)
        self._filter.F = np.block([[eye, dt * eye], [np.zeros_like(eye), eye]])
        q_acc = self.acceleration_noise ** 2
        self._filter.Q = np.block([[dt ** 3 / 3 * q_acc * eye, dt ** 2 / 2 * q_acc * eye],
                                   [dt ** 2 / 2 * q_acc * eye, dt * q_acc * eye]])
        self._filter.predict()
        self._filter.update(q[:, None])
        self._time = time_s
        return self._filter.x[self.joints:, 0].copy()
