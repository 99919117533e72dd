"""The safety layer every simulated robot runs before acting on a command (no rclpy).

* Watchdog: no valid command for ``watchdog_timeout`` seconds of the node's clock (so it
  follows /clock in replay) -> hold (zero velocity, target = current position).
* E-stop: while set, hold; after release, hold until a command *received after* the release.
* A command with ``valid == false`` means hold.
* Clamping of targets to the axis range and of velocities to the axis speed, and a rate
  limit (max acceleration) on the commanded velocity: ``clamp`` and ``rate_limit``.
"""

from __future__ import annotations

import enum

import numpy as np


class SafetyState(enum.Enum):
    """Why the robot acts or holds."""

    ACTIVE = 'active'
    NO_COMMAND = 'no_command'          # nothing valid received yet
    INVALID = 'invalid'                # the latest command says valid = false
    WATCHDOG = 'watchdog'              # the latest valid command is older than the timeout
    ESTOP = 'estop'                    # e-stop set
    ESTOP_RELEASED = 'estop_released'  # released, waiting for a fresh command


class SafetyLayer:
    """Decides, at each control step, whether the latest command may be executed.

    Times are seconds on the node's clock (``get_clock().now()``), which is sim time when
    ``use_sim_time`` is set.
    """

    def __init__(self, watchdog_timeout: float) -> None:
        if watchdog_timeout <= 0.0:
            raise ValueError('watchdog_timeout must be positive')
        self.watchdog_timeout = watchdog_timeout
        self._last_valid: float | None = None
        self._latest_valid = False
        self._estop = False
        self._released_at: float | None = None

    def command_received(self, now: float, valid: bool) -> None:
        """A well-formed command arrived at ``now``; ``valid`` as in the message."""
        self._latest_valid = valid
        if valid:
            self._last_valid = now
            if self._released_at is not None and now >= self._released_at:
                self._released_at = None

    def estop(self, now: float, active: bool) -> None:
        """The e-stop changed (or was repeated) at ``now``."""
        if active:
            self._estop = True
            self._released_at = None
        elif self._estop:
            self._estop = False
            self._released_at = now
            self._last_valid = None  # the command before the e-stop is not fresh

    @property
    def estop_active(self) -> bool:
        return self._estop

    def state(self, now: float) -> SafetyState:
        if self._estop:
            return SafetyState.ESTOP
        if self._released_at is not None:
            return SafetyState.ESTOP_RELEASED
        if self._last_valid is None:
            return SafetyState.NO_COMMAND
        if not self._latest_valid:
            return SafetyState.INVALID
        if now - self._last_valid > self.watchdog_timeout:
            return SafetyState.WATCHDOG
        return SafetyState.ACTIVE

    def may_act(self, now: float) -> bool:
        return self.state(now) is SafetyState.ACTIVE


def clamp(values: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Element-wise clip to [lower, upper]; NaN (no command) stays NaN."""
    return np.where(np.isnan(values), values, np.clip(values, lower, upper))


def rate_limit(previous: np.ndarray, desired: np.ndarray, max_rate: np.ndarray, dt: float) -> np.ndarray:
    """Move ``previous`` towards ``desired`` by at most ``max_rate * dt`` per element."""
    step = np.asarray(max_rate) * dt
    return previous + np.clip(desired - previous, -step, step)
