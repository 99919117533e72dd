"""A simulated user of the human arm model, for tests, benchmarks and demonstrations.

``track`` integrates the arm (explicit Euler, 100 Hz by default) so that the hand follows a
pose trajectory (6D task, resolved-rate with error feedback) while the elbow swivel follows
its own trajectory through the Jacobian's null space: the ground truth of seed 000's IKNS.
``simulate_calibration`` records the seed's protocol: at each calibration point the hand
holds still (with marker noise and a little tremor) while the swivel sweeps its range.
``swivel_sweep`` holds the hand anywhere (inside or outside the calibrated box) while the
elbow sweeps its swivel, and ``swivel_response`` measures what a decoder makes of it: its
gain dc/dpsi (c per radian of swivel) and how often c saturates. Everything is
deterministic for a given seed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ikns_node.core.arm_model import HumanArmModel

#: A comfortable posture: arm forwards and a little out, elbow bent (radians).
NOMINAL_POSTURE = np.array([0.6, 0.35, 0.2, 1.5, 0.3, 0.1, 0.0])
#: Centre and half-extents (m) of the seed's calibration box in the shoulder frame.
BOX_CENTRE = np.array([0.30, -0.05, -0.20])
BOX_HALF_EXTENTS = np.array([0.06, 0.08, 0.06])


def calibration_points(centre: np.ndarray = BOX_CENTRE,
                       half_extents: np.ndarray = BOX_HALF_EXTENTS) -> np.ndarray:
    """The seed's 10 points (10, 3): the box's 8 corners, then bottom and top face centres."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    faces = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])
    return centre + np.vstack([signs, faces]) * half_extents


def solve_pose(arm: HumanArmModel, target: pin.SE3, q0: np.ndarray, iterations: int = 200,
               tolerance: float = 1e-8, damping: float = 1e-6) -> np.ndarray:
    """Damped least-squares IK of the hand pose from q0; raises RuntimeError if it fails."""
    q = np.array(q0, dtype=float)
    for _ in range(iterations):
        pin.forwardKinematics(arm.model, arm.data, q)
        pin.updateFramePlacements(arm.model, arm.data)
        error = pin.log6(arm.data.oMf[arm.hand_frame_id].actInv(target)).vector
        if np.linalg.norm(error) < tolerance:
            return q
        J = pin.computeFrameJacobian(arm.model, arm.data, q, arm.hand_frame_id, pin.ReferenceFrame.LOCAL)
        q = q + J.T @ np.linalg.solve(J @ J.T + damping * np.eye(6), error)
    raise RuntimeError(f'IK did not converge to {target.translation} m')


@dataclass
class Recording:
    """Samples of a simulated session: times (S,) s, q and q-dot (S, J), hand (S, 3),
    the true swivel angle (S,) rad and the calibration point of each sample (-1: none)."""

    time: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    hand_positions: np.ndarray
    swivel: np.ndarray
    point: np.ndarray


def track(arm: HumanArmModel, q0: np.ndarray, hand_target: Callable[[float], pin.SE3],
          swivel_target: Callable[[float], float], duration: float, rate: float = 100.0,
          gain: float = 20.0, swivel_gain: float = 10.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integrate q so the hand follows ``hand_target(t)`` and the swivel ``swivel_target(t)``.

    Returns the true (q, q-dot, swivel) sampled at ``rate``; q-dot is the commanded velocity.
    """
    steps = round(duration * rate)
    dt = 1.0 / rate
    q = np.array(q0, dtype=float)
    qs, qdots, swivels = np.empty((steps, 7)), np.empty((steps, 7)), np.empty(steps)
    previous_direction = None
    for i in range(steps):
        t = i * dt
        target = hand_target(t)
        pose = arm.hand_pose(q)
        error = np.concatenate([target.translation - pose.translation,
                                pin.log3(target.rotation @ pose.rotation.T)])
        J = arm.jacobian(q)
        feedforward = (hand_target(t + dt).translation - target.translation) / dt
        task = np.linalg.pinv(J) @ (np.concatenate([feedforward, np.zeros(3)]) + gain * error)
        direction = arm.null_space_direction(q)
        if previous_direction is not None and direction @ previous_direction < 0:
            direction = -direction
        previous_direction = direction
        swivel = arm.swivel_angle(q)
        slope = (arm.swivel_angle(q + 1e-6 * direction) - swivel) / 1e-6
        wanted = (swivel_target(t + dt) - swivel_target(t)) / dt + swivel_gain * (swivel_target(t) - swivel)
        qdot = task + direction * (wanted / slope if abs(slope) > 1e-6 else 0.0)
        qs[i], qdots[i], swivels[i] = q, qdot, swivel
        q = q + qdot * dt
    return qs, qdots, swivels


def hand_orientation(arm: HumanArmModel) -> np.ndarray:
    """The hand orientation held at every calibration point (that of NOMINAL_POSTURE)."""
    return arm.hand_pose(NOMINAL_POSTURE).rotation.copy()


def simulate_calibration(arm: HumanArmModel, points: np.ndarray | None = None, *,
                         duration: float = 5.0, rate: float = 100.0, swivel_amplitude: float = 0.5,
                         marker_noise: float = 0.002, tremor: float = 0.003,
                         joint_noise: float = 0.002, velocity_noise: float = 0.01,
                         seed: int = 0) -> Recording:
    """The seed's calibration: hold the hand at each point, sweep the swivel (+-amplitude rad).

    ``tremor`` (m) is a slow random wander of the held hand position; ``marker_noise`` (m),
    ``joint_noise`` (rad) and ``velocity_noise`` (rad/s) are white measurement noise.
    """
    rng = np.random.default_rng(seed)
    points = calibration_points() if points is None else np.asarray(points, dtype=float)
    rotation = hand_orientation(arm)
    parts = []
    for index, point in enumerate(points):
        q_start = solve_pose(arm, pin.SE3(rotation, point), NOMINAL_POSTURE)
        centre_swivel = arm.swivel_angle(q_start)
        frequency = rng.uniform(0.35, 0.5)
        phase = rng.uniform(0, 2 * np.pi)
        wander = rng.normal(size=(3, 3)) * tremor

        def hand_target(t, point=point, wander=wander):
            drift = wander @ np.array([np.sin(0.7 * t), np.sin(1.1 * t + 1.0), np.sin(1.7 * t + 2.0)])
            return pin.SE3(rotation, point + drift)

        def swivel_target(t, centre=centre_swivel, frequency=frequency, phase=phase):
            return centre + swivel_amplitude * np.sin(2 * np.pi * frequency * t + phase)

        # Start on the sweep, so the recording holds no transient from q_start.
        settle = 1.0
        q_settled, _, _ = track(arm, q_start, lambda t: hand_target(0.0),
                                lambda t: swivel_target(0.0), settle, rate)
        q, qdot, swivel = track(arm, q_settled[-1], hand_target, swivel_target, duration, rate)
        hand = np.array([arm.hand_position(row) for row in q])
        parts.append((q, qdot, hand, swivel, np.full(len(q), index)))
    q, qdot, hand, swivel, point = (np.concatenate(values) for values in zip(*parts, strict=True))
    time = np.arange(len(q)) / rate
    return Recording(time, q + rng.normal(scale=joint_noise, size=q.shape),
                     qdot + rng.normal(scale=velocity_noise, size=qdot.shape),
                     hand + rng.normal(scale=marker_noise, size=hand.shape), swivel, point)


def simulate_trial(arm: HumanArmModel, hand_path: Callable[[float], np.ndarray],
                   swivel_offset: Callable[[float], float], duration: float,
                   rate: float = 100.0) -> Recording:
    """A decoding trial: the hand follows ``hand_path(t)`` (m, orientation held) and the
    swivel follows the posture's natural swivel plus ``swivel_offset(t)`` (rad)."""
    rotation = hand_orientation(arm)
    q_start = solve_pose(arm, pin.SE3(rotation, hand_path(0.0)), NOMINAL_POSTURE)
    centre = arm.swivel_angle(q_start)
    q, qdot, swivel = track(arm, q_start, lambda t: pin.SE3(rotation, hand_path(t)),
                            lambda t: centre + swivel_offset(t), duration, rate)
    hand = np.array([arm.hand_position(row) for row in q])
    return Recording(np.arange(len(q)) / rate, q, qdot, hand, swivel, np.full(len(q), -1))


def swivel_sweep(arm: HumanArmModel, hand_position: np.ndarray, amplitude: float = 0.4,
                 duration: float = 5.0, frequency: float = 0.2, rate: float = 100.0) -> Recording:
    """The hand held at ``hand_position`` (m) while the swivel sweeps +-``amplitude`` rad
    sinusoidally around the posture's natural swivel (the IK solution from NOMINAL_POSTURE)."""
    position = np.asarray(hand_position, dtype=float)
    return simulate_trial(arm, lambda _t: position,
                          lambda t: amplitude * np.sin(2 * np.pi * frequency * t), duration, rate)


@dataclass(frozen=True)
class SwivelResponse:
    """A decoder's answer to a swivel sweep: the median gain dc/dpsi (1/rad) over the samples
    where the swivel moves and c is not clipped, the fraction of clipped samples, c's range."""

    gain: float
    saturated: float
    low: float
    high: float


def swivel_response(decode: Callable[[np.ndarray, np.ndarray], float],
                    recording: Recording) -> SwivelResponse:
    """``decode(q, hand)`` -> unclipped c over ``recording`` (e.g. ``IknsDecoder.decode(...).raw``)."""
    c = np.array([decode(q, p) for q, p in zip(recording.positions, recording.hand_positions, strict=True)])
    dc, dpsi = np.diff(c), np.diff(recording.swivel)
    free = (np.abs(dpsi) > 1e-4) & (c[1:] > 0) & (c[1:] < 1) & (c[:-1] > 0) & (c[:-1] < 1)
    gain = float(np.median(dc[free] / dpsi[free])) if free.any() else float('nan')
    return SwivelResponse(gain, float(np.mean((c <= 0) | (c >= 1))), float(c.min()), float(c.max()))
