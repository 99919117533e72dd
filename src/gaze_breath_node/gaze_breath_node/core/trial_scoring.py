"""Unimanual reaching (UR) trial scoring for offline evaluation (seed 002).

Seed 002, "UR and BR tasks" / "XRA control assessment": a UR trial succeeds if the end
effector reaches the target (a sphere of 5 cm radius) and stops inside it for 500 ms; the
time-out is 5 s (XVA) or 7.6 s (XRA, targets 20 cm away). "Motor performance outcome
measures": failed trials are NE (the extra arm did not exit the rest position), TE (the
timing constraints were not met) or WE (all remaining errors: the extra arm did not stop at
all or did not stop inside the target, or a biological arm left its rest position, or
combinations).

Operational rules used here (the seed gives the classes in words), checked in this order
over the samples up to the time-out:

1. SUCCESS: the end effector stays stopped (speed at most ``stop_speed``) inside the
   target for ``hold_time_s``, that hold completes by the time-out, and the biological arms
   are at rest until then.
2. NE: the end effector never leaves the rest sphere (``rest_radius`` around the rest
   position, by default the first sample).
3. WE: a biological arm left its rest position; or the end effector entered the target and
   left it again (did not stop inside it, e.g. passed through); or it stopped outside the
   target after leaving rest (speed at most ``stop_speed`` for ``hold_time_s``).
4. TE: otherwise: the end effector was still on its way, or its hold inside the target
   was still running, when the time ran out.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np


class TrialOutcome(enum.StrEnum):
    SUCCESS = 'success'
    NE = 'NE'   # no execution
    TE = 'TE'   # timing error
    WE = 'WE'   # wrong execution


#: Time-outs of seed 002 (s).
TIMEOUT_XVA_S = 5.0
TIMEOUT_XRA_S = 7.6


@dataclass(frozen=True)
class UrTrialSpec:
    """One UR trial: target sphere, hold time, time-out and rest sphere (metres, seconds)."""

    target_position: np.ndarray
    target_radius: float = 0.05
    hold_time_s: float = 0.5
    timeout_s: float = TIMEOUT_XRA_S
    rest_position: np.ndarray | None = None
    rest_radius: float = 0.05
    stop_speed: float = 0.01


@dataclass(frozen=True)
class TrialScore:
    """Outcome, execution time (s from trial start, successes only) and why."""

    outcome: TrialOutcome
    execution_time_s: float | None
    reason: str


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, end)`` index ranges where ``mask`` is true."""
    padded = np.concatenate(([False], mask, [False]))
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def score_ur_trial(times_s: np.ndarray, positions: np.ndarray, spec: UrTrialSpec,
                   natural_arms_at_rest: np.ndarray | None = None) -> TrialScore:
    """Score one UR trial from end-effector ``positions`` (N x 3, m) at ``times_s`` (N, s).

    ``natural_arms_at_rest`` (N booleans, optional): whether both biological arms are in
    their rest positions at each sample. Raises ValueError for malformed input.
    """
    times = np.asarray(times_s, dtype=float)
    points = np.asarray(positions, dtype=float).reshape(-1, 3)
    if times.ndim != 1 or times.size != points.shape[0] or times.size < 2:
        raise ValueError(f'need matching times ({times.shape}) and positions ({points.shape}), >= 2 samples')
    if not (np.isfinite(times).all() and np.isfinite(points).all()) or (np.diff(times) <= 0).any():
        raise ValueError('times must be finite and increasing and positions finite')
    elapsed = times - times[0]
    keep = elapsed <= spec.timeout_s + 1e-9
    elapsed, points = elapsed[keep], points[keep]
    at_rest = (np.ones(elapsed.size, dtype=bool) if natural_arms_at_rest is None
               else np.asarray(natural_arms_at_rest, dtype=bool)[keep])
    target = np.asarray(spec.target_position, dtype=float)
    rest = points[0] if spec.rest_position is None else np.asarray(spec.rest_position, dtype=float)
    inside = np.linalg.norm(points - target, axis=1) <= spec.target_radius
    speed = np.linalg.norm(np.diff(points, axis=0), axis=1) / np.diff(elapsed)
    stopped = speed <= spec.stop_speed
    hold_slack = spec.hold_time_s - 1e-9

    # Interval i (sample i -> i + 1) counts towards the hold when stopped inside the target.
    for start, end in _runs(stopped & inside[:-1] & inside[1:]):
        if elapsed[end] - elapsed[start] >= hold_slack:
            done = elapsed[start] + spec.hold_time_s
            if at_rest[elapsed <= done + 1e-9].all():
                return TrialScore(TrialOutcome.SUCCESS, float(done), 'stopped inside the target')
            return TrialScore(TrialOutcome.WE, None, 'reached the target but a biological arm left rest')

    outside_rest = np.linalg.norm(points - rest, axis=1) > spec.rest_radius
    if not outside_rest.any():
        return TrialScore(TrialOutcome.NE, None, 'the extra arm never left the rest position')
    if not at_rest.all():
        return TrialScore(TrialOutcome.WE, None, 'a biological arm left its rest position')
    if any(end < inside.size for _, end in _runs(inside)):
        return TrialScore(TrialOutcome.WE, None, 'entered the target and left it (did not stop inside)')
    left = int(np.argmax(outside_rest))
    stopped_outside = stopped & ~inside[1:] & (np.arange(speed.size) >= left)
    for start, end in _runs(stopped_outside):
        if elapsed[end] - elapsed[start] >= hold_slack:
            return TrialScore(TrialOutcome.WE, None,
                              f'stopped outside the target at {elapsed[start]:.2f} s')
    return TrialScore(TrialOutcome.TE, None, 'the time-out came before the hold inside the target')
