"""Whether the robot has stopped moving, from its end-effector poses (no rclpy).

ViPro vibrates while the robot moves and stops with it: "at the end of each robot movement
(when the motors stop vibrating) the subject has to reach the point" (seed 001, 7.3.2), and
the task time starts "when the robot and the vibrotactile feedback stopped" (7.3.3).

The robot counts as still once its end effector has stayed within ``still_distance`` of one
point for ``still_time`` of stamp time: the point is re-anchored at every pose farther than
``still_distance`` from it. Once still, the anchor moves to where the robot stands, so the
last fraction of a millimetre of a decelerating move (a minimum-jerk tail) does not read as
a new motion: moving again takes ``still_distance`` from where it stopped. Until the first pose
leaves the first one by ``still_distance`` the robot has not been seen moving: it counts as
still (the motors start with its motion). A distance over a duration, not a finite-difference speed, so
pose noise below ``still_distance`` never reads as motion, at any pose rate; the slowest
motion that reads as moving is about ``still_distance / still_time`` (5 mm/s by default).
Times are the poses' stamps (integer ns), so live and offline agree exactly.
"""

from __future__ import annotations

import numpy as np

#: Defaults of ``still_distance`` (m) and ``still_time`` (s): 1 mm for 0.2 s.
STILL_DISTANCE_M = 0.001
STILL_TIME_S = 0.2


class StillDetector:
    """``still`` once the position stayed within ``distance_m`` of its anchor for ``time_s``."""

    def __init__(self, distance_m: float = STILL_DISTANCE_M, time_s: float = STILL_TIME_S) -> None:
        if distance_m <= 0.0 or time_s <= 0.0:
            raise ValueError(f'still detection needs a positive distance ({distance_m} m) and time '
                             f'({time_s} s)')
        self.distance_m = float(distance_m)
        self.time_ns = round(time_s * 1e9)
        self._anchor: np.ndarray | None = None
        self._anchor_ns = 0
        self.still = False
        self.still_since_ns: int | None = None  # stamp at which the robot became still

    def update(self, position_m: np.ndarray, stamp_ns: int) -> bool:
        """Take one position (m) at its stamp; return ``still``."""
        position = np.asarray(position_m, dtype=np.float64)
        if self._anchor is None:
            self._anchor, self._anchor_ns = position.copy(), int(stamp_ns)
            self.still, self.still_since_ns = True, int(stamp_ns)
        elif stamp_ns < self._anchor_ns:  # time restarted (a bag loop): restart the wait, keep the state
            self._anchor, self._anchor_ns = position.copy(), int(stamp_ns)
            self.still_since_ns = int(stamp_ns) if self.still else None
        elif float(np.linalg.norm(position - self._anchor)) > self.distance_m:
            self._anchor, self._anchor_ns = position.copy(), int(stamp_ns)
            self.still, self.still_since_ns = False, None
        elif not self.still and stamp_ns - self._anchor_ns >= self.time_ns:
            self.still, self.still_since_ns = True, int(stamp_ns)
            self._anchor, self._anchor_ns = position.copy(), int(stamp_ns)
        return self.still

    @property
    def anchor_ns(self) -> int | None:
        """Stamp of the pose the current anchor was taken from (the motion's last change)."""
        return None if self._anchor is None else self._anchor_ns


def still_onsets(times_ns: np.ndarray, positions_m: np.ndarray, distance_m: float = STILL_DISTANCE_M,
                 time_s: float = STILL_TIME_S) -> list[tuple[int, int]]:
    """Each stop of a track (rows of positions at ``times_ns``) after it was seen moving:
    ``(index of the pose it stopped at, the anchor; index at which it reads still)``."""
    detector, onsets, anchor = StillDetector(distance_m, time_s), [], 0
    for index, (time_ns, position) in enumerate(zip(times_ns, positions_m, strict=True)):
        was_still = detector.still or index == 0
        previous = detector.anchor_ns
        if detector.update(position, int(time_ns)) and not was_still:
            onsets.append((anchor, index))
        if detector.anchor_ns != previous:
            anchor = index
    return onsets
