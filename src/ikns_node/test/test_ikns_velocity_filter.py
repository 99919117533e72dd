"""The shared-covariance joint velocity filter against filterpy's KalmanFilter over the
block-diagonal 2J state (the earlier implementation, kept here as the reference)."""

from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter

from ikns_node.core.velocity import JointVelocityEstimator


class _FilterpyEstimator:
    """The earlier ``JointVelocityEstimator``: one filterpy filter over [q, q-dot]."""

    def __init__(self, joints, position_noise, acceleration_noise, max_gap=0.5):
        self.joints, self.position_noise, self.acceleration_noise = joints, position_noise, acceleration_noise
        self.max_gap = max_gap
        self._filter = KalmanFilter(dim_x=2 * joints, dim_z=joints)
        self._filter.H = np.hstack([np.eye(joints), np.zeros((joints, joints))])
        self._filter.R = np.eye(joints) * position_noise ** 2
        self._time = None

    def update(self, time_s, q):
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


def test_velocity_filter_equals_the_filterpy_reference_with_gaps_and_time_going_back():
    rng = np.random.default_rng(4)
    fast, reference = JointVelocityEstimator(7, 0.003, 1.5), _FilterpyEstimator(7, 0.003, 1.5)
    time_s, moved = 0.0, 0.0
    for _ in range(600):
        # Mostly 50 Hz with jitter; a few repeated stamps, steps back and gaps (restarts).
        time_s += rng.choice([0.02, 0.013, 0.0, -0.01, 0.8], p=[0.9, 0.05, 0.02, 0.02, 0.01])
        q = np.sin(np.arange(7) + 2.0 * time_s) + rng.normal(0.0, 0.003, 7)
        expected, got = reference.update(time_s, q), fast.update(time_s, q)
        assert np.allclose(got, expected, rtol=1e-12, atol=1e-12)
        moved = max(moved, np.abs(expected).max())
    assert moved > 1.0  # the filter tracked real motion, not only restarts


def test_velocity_filter_reset_restarts_at_zero():
    estimator = JointVelocityEstimator(2)
    estimator.update(0.0, np.zeros(2))
    assert np.abs(estimator.update(0.02, np.array([0.02, -0.02]))).max() > 0
    estimator.reset()
    assert np.array_equal(estimator.update(0.04, np.array([0.5, 0.5])), np.zeros(2))
