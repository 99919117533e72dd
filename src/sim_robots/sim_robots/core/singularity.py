"""Damped least squares and singularity slow-down for Cartesian velocity control (no rclpy).

DLS (seed 001 eq. 2.9): J^DLS = J^T (J J^T + k^2 I)^-1, applied through the SVD
J = U S V^T as dq = V diag(s_i / (s_i^2 + k^2)) U^T v. The damping is variable
(Nakamura and Hanafusa; Maciejewski and Klein): k^2 = (1 - (s_min / eps)^2) k_max^2 when the
smallest singular value s_min is below eps, else 0, so it tracks exactly away from
singularities and bounds joint speeds near them. Defaults k_max = 0.05, eps = 0.05.

Slow-down as in MoveIt Servo: with c = s_max / s_min the Jacobian's condition number, a
command moving towards the singularity is scaled by 1 - (c - c_slow) / (c_halt - c_slow)
for c_slow < c < c_halt and by 0 above c_halt (Servo's defaults 17 and 30). The direction
towards the singularity is the last left singular vector u_min, signed by look-ahead steps
q +- v_min look_ahead / s_min both ways (the side of the larger condition number), so that the
sign an SVD gives the pair (u_min, v_min) does not decide it. The Panda's Cartesian steps run
compiled (``cartesian_kernel``); ``dls_velocity`` and ``slow_down_scale`` are the reference
forms its tests check it against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DlsParameters:
    max_damping: float = 0.05              # k_max
    damping_threshold: float = 0.05        # eps, on the smallest singular value
    slow_condition: float = 17.0           # MoveIt Servo lower_singularity_threshold
    halt_condition: float = 30.0           # MoveIt Servo hard_stop_singularity_threshold
    look_ahead: float = 0.01               # twist units of the probe steps along v_min

    def __post_init__(self) -> None:
        if not 0 < self.slow_condition < self.halt_condition:
            raise ValueError('need 0 < slow_condition < halt_condition')


def condition_number(jacobian: np.ndarray) -> float:
    singular = np.linalg.svd(jacobian, compute_uv=False)
    return float(singular[0] / singular[-1]) if singular[-1] > 0 else float('inf')


def dls_velocity(u: np.ndarray, s: np.ndarray, vt: np.ndarray, twist: np.ndarray,
                 parameters: DlsParameters) -> np.ndarray:
    """Joint velocity for ``twist`` from the SVD (u, s, vt) of the Jacobian, eq. 2.9."""
    eps, k_max = parameters.damping_threshold, parameters.max_damping
    damping = (1.0 - (s[-1] / eps) ** 2) * k_max**2 if s[-1] < eps else 0.0
    return vt.T @ ((s / (s * s + damping)) * (u.T @ twist))


def slow_down_scale(condition: float, towards: bool, parameters: DlsParameters) -> float:
    """Velocity scale in [0, 1] for a command at ``condition``; 1 when moving away."""
    if not towards or condition <= parameters.slow_condition:
        return 1.0
    if condition >= parameters.halt_condition:
        return 0.0
    span = parameters.halt_condition - parameters.slow_condition
    return 1.0 - (condition - parameters.slow_condition) / span
