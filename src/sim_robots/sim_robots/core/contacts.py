"""Contact make/break events of an end effector against spherical targets (no rclpy)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

KIND_MAKE = 0
KIND_BREAK = 1


@dataclass(frozen=True)
class SphereTarget:
    """A target sphere: id, centre (m) and radius (m)."""

    target_id: str
    centre: tuple[float, float, float]
    radius: float


class ContactTracker:
    """Reports a MAKE when the end effector enters a target sphere, BREAK when it leaves."""

    def __init__(self) -> None:
        self.inside: set[str] = set()

    def update(self, position: np.ndarray, targets: list[SphereTarget]) -> list[tuple[int, str]]:
        """Events ``(kind, target_id)`` since the previous update, for ``targets`` now."""
        x, y, z = np.asarray(position, dtype=float).tolist()
        now = {t.target_id for t in targets
               if math.sqrt((x - t.centre[0]) ** 2 + (y - t.centre[1]) ** 2 + (z - t.centre[2]) ** 2)
               <= t.radius}
        events = [(KIND_MAKE, i) for i in sorted(now - self.inside)]
        events += [(KIND_BREAK, i) for i in sorted(self.inside - now)]
        self.inside = now
        return events


def targets_from_parameters(ids: list[str], centres: list[float], radii: list[float]) -> list[SphereTarget]:
    """Targets from parallel parameter lists (centres flattened x, y, z per target)."""
    if len(centres) != 3 * len(ids) or len(radii) != len(ids):
        raise ValueError(f'{len(ids)} target_ids need {3 * len(ids)} target_positions values and '
                         f'{len(ids)} target_radii, got {len(centres)} and {len(radii)}')
    return [SphereTarget(i, tuple(float(c) for c in centres[3 * k:3 * k + 3]), float(r))
            for k, (i, r) in enumerate(zip(ids, radii, strict=True))]
