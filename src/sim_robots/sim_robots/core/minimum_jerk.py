"""Minimum-jerk point-to-point moves (Flash and Hogan 1985), used for the ViPro task (no rclpy).

x(t) = x0 + (xf - x0) (10 s^3 - 15 s^4 + 6 s^5),  s = t / T in [0, 1]
v(t) = (xf - x0) / T (30 s^2 - 60 s^3 + 30 s^4)   (peak 1.875 (xf - x0) / T at s = 1/2)
"""

from __future__ import annotations

import numpy as np


class MinimumJerkMove:
    """A move from ``start`` to ``goal`` (arrays) lasting ``duration`` seconds."""

    def __init__(self, start: np.ndarray, goal: np.ndarray, duration: float) -> None:
        if duration <= 0:
            raise ValueError('duration must be positive')
        self.start = np.asarray(start, dtype=float).copy()
        self.goal = np.asarray(goal, dtype=float).copy()
        self.duration = float(duration)
        self.elapsed = 0.0
        self.start_values = self.start.tolist()
        self.span_values = (self.goal - self.start).tolist()

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity ``t`` seconds after the start (held at the goal after T)."""
        s = min(max(t / self.duration, 0.0), 1.0)
        shape = s**3 * (10.0 - 15.0 * s + 6.0 * s * s)
        rate = 30.0 * s * s * (1.0 - s) ** 2 / self.duration
        span = self.goal - self.start
        return self.start + span * shape, span * rate

    def advance(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Advance by ``dt`` and return position and velocity at the new time."""
        self.elapsed += dt
        return self.sample(self.elapsed)

    def advance_values(self, dt: float) -> tuple[list[float], list[float]]:
        """``advance`` on Python floats (the same operations per element, no array overhead)."""
        self.elapsed += dt
        s = min(max(self.elapsed / self.duration, 0.0), 1.0)
        shape = s**3 * (10.0 - 15.0 * s + 6.0 * s * s)
        rate = 30.0 * s * s * (1.0 - s) ** 2 / self.duration
        return ([a + span * shape for a, span in zip(self.start_values, self.span_values, strict=True)],
                [span * rate for span in self.span_values])

    def advance_shape(self, dt: float) -> tuple[float, float]:
        """Advance by ``dt`` and return the profile's (shape, rate) at the new time: per axis
        position = start + span shape and velocity = span rate (``advance_values``'s operations)."""
        self.elapsed += dt
        s = min(max(self.elapsed / self.duration, 0.0), 1.0)
        return s**3 * (10.0 - 15.0 * s + 6.0 * s * s), 30.0 * s * s * (1.0 - s) ** 2 / self.duration

    @property
    def finished(self) -> bool:
        return self.elapsed >= self.duration
