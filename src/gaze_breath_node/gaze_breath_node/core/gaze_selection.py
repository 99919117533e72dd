"""Dwell-time gaze target selection (seed 002, "Gaze-diaphragmatic respiration HMI").

The eye tracker gives a ray (origin, direction) in the chest frame; a target is a sphere
(centre, radius) in the same frame. The ray *hits* a target when its perpendicular distance
from the centre is at most ``radius + tolerance`` and the centre lies in front of the eye.
A target becomes the selection once the ray has hit it without interruption for the dwell
time (500 ms by default, as the seed's bubble-popping stare); the selection is kept while
the gaze wanders, until another target is selected, the operator clears it, or the target
disappears from the target set. Selection reduces 3D reaching to one DoF along the line
end effector -> target.

**Lock** (``update(..., locked=True)``): while the arm moves, the gaze does not change the
selection (seed 002, Discussion: "allowing target selection only when the control signal is
zero"): a look at another target mid-movement would rotate the XRA. The dwell timer keeps
running, so a target still fixated once the movement stops is selected at once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from srl_common.conversions import InvalidMessage


@dataclass(frozen=True)
class Target:
    """A selectable sphere: ``position`` (3,) in metres, ``radius`` in metres."""

    id: str
    position: np.ndarray
    radius: float


@dataclass(frozen=True)
class SelectionState:
    """The selection after one gaze sample; ``changed`` when the selection changed."""

    selected: Target | None
    candidate_id: str
    dwell_time: float
    changed: bool


def check_targets(targets: Sequence[Target]) -> None:
    """Raise ``InvalidMessage`` for duplicate ids, non-finite centres or bad radii."""
    ids = [target.id for target in targets]
    if len(set(ids)) != len(ids):
        raise InvalidMessage('target_ids', f'target ids must be unique, got {ids}')
    for target in targets:
        if not target.id:
            raise InvalidMessage('target_ids', 'a target has an empty id')
        if np.shape(target.position) != (3,) or not np.isfinite(target.position).all():
            raise InvalidMessage('non_finite', f'target {target.id} has position {target.position}')
        if not (np.isfinite(target.radius) and target.radius > 0.0):
            raise InvalidMessage('radius', f'target {target.id} has radius {target.radius}, must be > 0')


def ray_distances(origin: np.ndarray, direction: np.ndarray,
                  centres: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Perpendicular distance (m) of each centre (N x 3) from the ray, and its depth along it.

    ``direction`` must be non-zero; it is normalised here. Depth < 0: behind the eye.

    The norms are ``numpy.linalg.norm``'s own arithmetic without its dispatch: a 1-D real
    vector's norm is ``sqrt(x . x)``, a row norm ``sqrt(add.reduce(x * x, axis=1))``.
    """
    unit = direction / _length(direction)
    offsets = centres - origin
    depth = offsets @ unit
    perpendicular = offsets - depth[:, None] * unit
    return np.sqrt(np.add.reduce(perpendicular * perpendicular, axis=1)), depth


def _length(vector: np.ndarray) -> np.float64:
    """``numpy.linalg.norm(vector)`` of a 1-D float64 vector (the same ``sqrt(x . x)``)."""
    return np.sqrt(vector.dot(vector))


class GazeSelector:
    """Dwell-time selection over a set of targets; feed it gaze samples in time order."""

    def __init__(self, dwell_time_s: float = 0.5, tolerance_m: float = 0.0,
                 min_confidence: float = 0.5) -> None:
        self.dwell_time_s = float(dwell_time_s)
        self.tolerance_m = float(tolerance_m)
        self.min_confidence = float(min_confidence)
        self.targets: tuple[Target, ...] = ()
        self._centres = np.empty((0, 3))
        self._radii = np.empty(0)
        self.selected: Target | None = None
        self._candidate: str = ''
        self._candidate_since = 0.0
        self._last_stamp: float | None = None

    def set_targets(self, targets: Sequence[Target]) -> bool:
        """Replace the target set; True if that dropped the selected target."""
        check_targets(targets)
        self.targets = tuple(targets)
        self._centres = np.array([t.position for t in targets], dtype=float).reshape(-1, 3)
        self._radii = np.array([t.radius for t in targets], dtype=float)
        self._candidate = ''
        if self.selected is None:
            return False
        kept = next((t for t in self.targets if t.id == self.selected.id), None)
        dropped = kept is None
        self.selected = kept
        return dropped

    def clear(self) -> bool:
        """Clear the selection (operator request); True if something was selected."""
        had = self.selected is not None
        self.selected = None
        self._candidate = ''
        return had

    def restart_timing(self) -> None:
        """The gaze stamps' time base changed (a restarted tracker or bag): the next sample
        starts the dwell timer afresh; the selection is kept."""
        self._candidate = ''
        self._last_stamp = None

    def select(self, target_id: str) -> Target:
        """Select a target directly (auto-target mode: the trial's target)."""
        target = next((t for t in self.targets if t.id == target_id), None)
        if target is None:
            raise KeyError(f'no target {target_id!r} among {[t.id for t in self.targets]}')
        self.selected = target
        return target

    def hit(self, origin: np.ndarray, direction: np.ndarray) -> str:
        """Id of the target the ray hits ('' when none); the most central when several."""
        if not self.targets:
            return ''
        distance, depth = ray_distances(origin, direction, self._centres)
        margin = distance - (self._radii + self.tolerance_m)
        margin[depth <= 0.0] = np.inf
        best = int(np.argmin(margin))
        return self.targets[best].id if margin[best] <= 0.0 else ''

    def update(self, stamp_s: float, origin: np.ndarray, direction: np.ndarray,
               confidence: float = 1.0, locked: bool = False) -> SelectionState:
        """Advance the dwell timer with one gaze sample at ``stamp_s`` seconds.

        A sample below ``min_confidence`` (blink, tracking loss) is a sample on no target;
        ``locked``: the selection stays whatever the gaze does (see the module docstring).
        Raises ``InvalidMessage`` (causes ``non_finite``, ``zero_direction``,
        ``time_backwards``) without changing the state.
        """
        origin = np.asarray(origin, dtype=float)
        direction = np.asarray(direction, dtype=float)
        # On floats (six values: numpy's per-call cost would be most of the check).
        if not (all(map(math.isfinite, origin.tolist())) and all(map(math.isfinite, direction.tolist()))
                and math.isfinite(stamp_s)):
            raise InvalidMessage('non_finite', 'gaze ray contains NaN or infinity')
        if not _length(direction) > 1e-9:
            raise InvalidMessage('zero_direction', 'gaze ray direction has zero length')
        if self._last_stamp is not None and stamp_s < self._last_stamp:
            raise InvalidMessage('time_backwards', f'gaze sample at {stamp_s:.6f} s is older than '
                                 f'the previous one at {self._last_stamp:.6f} s')
        self._last_stamp = stamp_s
        candidate = self.hit(origin, direction) if confidence >= self.min_confidence else ''
        if candidate != self._candidate:
            self._candidate, self._candidate_since = candidate, stamp_s
        dwell = stamp_s - self._candidate_since if candidate else 0.0
        changed = False
        # 1 ns slack: stamps are integer nanoseconds turned into float seconds.
        if not locked and candidate and dwell >= self.dwell_time_s - 1e-9 and (
                self.selected is None or self.selected.id != candidate):
            self.selected = next(t for t in self.targets if t.id == candidate)
            changed = True
        return SelectionState(self.selected, candidate, dwell, changed)
