"""The compiled Kalman step (``velocity._kalman_step``) against the Python float loop
it replaced (``_FloatLoopEstimator``, kept here verbatim): the same IEEE operations in the same
order, so the estimates are equal bit for bit over streams with steady steps, jitter, gaps that
restart the filter and time going back. filterpy's reference is ``test_ikns_velocity_filter``."""

from __future__ import annotations

import numpy as np
import pytest

from ikns_node.core.velocity import JointVelocityEstimator


class _FloatLoopEstimator(JointVelocityEstimator):
    """The earlier ``update``: the per-joint step on Python floats."""

    def update(self, time_s, q):
        q = np.asarray(q, dtype=float)
        dt = None if self._time is None else time_s - self._time
        self._time = time_s
        if dt is None or dt <= 0.0 or dt > self.max_gap:
            self._position = q.copy()
            self._velocity = np.zeros(self.joints)
            self._covariance = (self.position_noise ** 2, 0.0, 0.0, 1.0)
            return np.zeros(self.joints)
        p00, p01, p10, p11 = self._covariance
        q_acc = self.acceleration_noise ** 2
        f00, f01 = p00 + dt * p10, p01 + dt * p11
        p00, p01 = f00 + f01 * dt + dt ** 3 / 3 * q_acc, f01 + dt ** 2 / 2 * q_acc
        p10, p11 = p10 + p11 * dt + dt ** 2 / 2 * q_acc, p11 + dt * q_acc
        r = self.position_noise ** 2
        inverse = 1.0 / (p00 + r)
        k0, k1 = p00 * inverse, p10 * inverse
        position, velocity = [], []
        for measured, x, v in zip(q.tolist(), self._position.tolist(), self._velocity.tolist(), strict=True):
            predicted = x + dt * v
            residual = measured - predicted
            position.append(predicted + k0 * residual)
            velocity.append(v + k1 * residual)
        self._position, self._velocity = np.array(position), np.array(velocity)
        a, c = 1.0 - k0, -k1
        m00, m01 = a * p00, a * p01
        m10, m11 = c * p00 + p10, c * p01 + p11
        self._covariance = (m00 * a + k0 * r * k0, m00 * c + m01 + k0 * r * k1,
                            m10 * a + k1 * r * k0, m10 * c + m11 + k1 * r * k1)
        return self._velocity.copy()


@pytest.mark.parametrize('seed', range(4))
def test_compiled_step_equals_the_float_loop_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    joints = 7 if seed else 1
    compiled = JointVelocityEstimator(joints, 0.004, 3.0)
    reference = _FloatLoopEstimator(joints, 0.004, 3.0)
    time_s = 100.0
    q = rng.uniform(-1.0, 1.0, joints)
    for step in range(2000):
        time_s += 0.01 + rng.normal(0.0, 0.001)
        if step % 400 == 399:
            time_s += 1.0  # a gap: the filter restarts
        if step % 500 == 250:
            time_s -= 0.05  # time back: restarts too
        q = q + rng.normal(0.0, 0.01, joints)
        np.testing.assert_array_equal(compiled.update(time_s, q), reference.update(time_s, q))
        assert tuple(compiled._covariance.tolist()) == reference._covariance
    np.testing.assert_array_equal(compiled._position, reference._position)


def test_a_sample_of_the_wrong_length_is_refused():
    estimator = JointVelocityEstimator(7)
    estimator.update(0.0, np.zeros(7))
    with pytest.raises(ValueError, match='6 joint angles for a filter of 7 joints'):
        estimator.update(0.01, np.zeros(6))
