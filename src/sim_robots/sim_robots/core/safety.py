"""The safety layer every simulated robot runs before acting on a command (no rclpy).

* Watchdog: no new valid command for ``watchdog_timeout`` seconds of the node's clock (so
  it follows /clock in replay) -> hold (the simulator's controlled stop: velocity to zero
  within its acceleration limits, then the position where it stopped; a grasp is kept).
* E-stop: while set, hold; after release, hold until a command *received after* the release.
* A command with ``valid == false`` means hold.
* A valid command that repeats the previous one's stamp (a republished, not a new command)
  is executed but does not count as fresh: it neither feeds the watchdog nor ends the wait
  after an e-stop release, so a node that repeats stale input cannot keep the robot going.
* Clamping of targets to the axis range and of velocities to the axis speed, and rate limits
  (max acceleration) on a velocity: ``clamp``, ``rate_limit`` (each element on its own) and
  ``rate_limit_whole`` (the vector as a whole, keeping the direction of the change: a stop
  decelerates every joint in proportion, so the path is not bent).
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

    def command_received(self, now: float, valid: bool, fresh: bool = True) -> None:
        """A well-formed command arrived at ``now``; ``valid`` as in the message; ``fresh``
        False for a repeat of the previous command (same stamp), which does not feed the
        watchdog."""
        self._latest_valid = valid
        if valid and fresh:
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

    @property
    def last_fresh_command_time(self) -> float | None:
        """When the watchdog was last fed (the ``now`` of the last fresh valid command), or None."""
        return self._last_valid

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


def rate_limit_whole(previous: np.ndarray, desired: np.ndarray, max_rate: np.ndarray,
                     dt: float) -> np.ndarray:
    """Move ``previous`` towards ``desired`` along the straight line between them, as far as
    the tightest element allows: previous + s (desired - previous) with
    s = min(1, min_i max_rate_i dt / |desired_i - previous_i|)."""
    change = np.asarray(desired, dtype=float) - previous
    size = np.abs(change)
    moving = size > 0.0
    if not moving.any():
        return previous + change
    step = np.broadcast_to(np.asarray(max_rate, dtype=float) * dt, change.shape)
    fraction = min(1.0, float(np.min(step[moving] / size[moving])))
    return previous + fraction * change
