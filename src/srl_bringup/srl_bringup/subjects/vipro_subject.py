"""The ViPro virtual subject's perception and decisions (seed 001 ch. 7; no rclpy, no bags).

What the subject does in one test trial (seed 001 7.3.2): it feels the ViPro motors while the
robot moves; when they stop it takes the vibration it felt last (the duty cycles of the last
tick before the robot stood still), decides where the robot is, and reaches there blindfolded.
The seed gives the protocol, not a model of its subjects; this model is chosen here:

- **Percept**: per motor pair the signed duty cycle s = delta_A - delta_B (which motor of the
  pair vibrates, and how strongly: eq. 7.1's V is proportional to delta), felt with Gaussian
  noise of sd ``WEBER_FRACTION |s| + PERCEPT_FLOOR`` (vibrotactile amplitude discrimination
  follows Weber's law; 0.2 is a typical Weber fraction, a model choice).
- **Learned map**: the learning phases (2a, 2b: 120 moves with feedback) taught the subject
  the vibration at each of the 20 targets: the encoder's output at the robot's pose there
  (``learned_percepts``, the same ``ViProEncoder`` and ranges as the node).
- **Decision**: the posterior over the 20 targets given the percept (uniform prior, the noise
  model above); the subject aims at the posterior mean. Its uncertainty is the posterior's
  entropy H (bits): the decision time grows with it by the Hick-Hyman law,
  ``DECISION_BASE_S + DECISION_S_PER_BIT H``.
- **Reach**: a minimum-jerk move from the start to the aim plus blindfolded motor scatter
  (isotropic, sd ``MOTOR_SD_M``; the seed notes the error "is partially due to the
  inaccuracies of human beings in identifying the position of their own arm when
  blind-folded"), lasting ``MOVEMENT_BASE_S + MOVEMENT_S_PER_M * distance``. Both times vary
  by a log-normal factor of sd ``TIME_SPREAD``.

A catch trial's vibration carries no robot state, so the same decoder lands anywhere; a
coarse encoding (torques that barely change over the area) leaves the posterior wide.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

WEBER_FRACTION = 0.2
PERCEPT_FLOOR = 0.02  # duty cycle (fraction of T)
MOTOR_SD_M = 0.02
DECISION_BASE_S, DECISION_S_PER_BIT = 1.5, 0.6
MOVEMENT_BASE_S, MOVEMENT_S_PER_M = 1.0, 5.0
TIME_SPREAD = 0.15


def signed_duty(duty_cycles: np.ndarray) -> np.ndarray:
    """Per pair delta_A - delta_B of duty cycles ``[A0, B0, A1, B1, ...]``."""
    duty = np.asarray(duty_cycles, dtype=np.float64)
    return duty[0::2] - duty[1::2]


def percept_sd(signed: np.ndarray) -> np.ndarray:
    """Sd of the felt signed duty cycle (Weber's law with a floor)."""
    return WEBER_FRACTION * np.abs(signed) + PERCEPT_FLOOR


@dataclass(frozen=True)
class Decision:
    """What the subject makes of one percept."""

    felt: np.ndarray  # signed duty per pair, with perception noise
    posterior: np.ndarray  # over the learned targets
    aim_m: np.ndarray  # posterior mean (x, z)
    entropy_bits: float
    final_m: np.ndarray  # where the hand ends: the aim plus motor scatter
    decision_s: float
    movement_s: float


class ViProSubject:
    """Decodes percepts with the map learned over ``targets`` (rows x, z in m), whose
    signed duty cycles are ``learned`` (rows per target, one column per pair)."""

    def __init__(self, targets: np.ndarray, learned: np.ndarray, start_m: np.ndarray) -> None:
        self.targets = np.asarray(targets, dtype=np.float64)
        self.learned = np.asarray(learned, dtype=np.float64)
        self.start_m = np.asarray(start_m, dtype=np.float64)
        self._sd = percept_sd(self.learned)

    def posterior(self, felt: np.ndarray) -> np.ndarray:
        """P(target | felt) with a uniform prior and Gaussian felt noise around each target's
        learned vibration."""
        z = (np.asarray(felt)[None, :] - self.learned) / self._sd
        log_likelihood = -0.5 * np.sum(z**2, axis=1) - np.sum(np.log(self._sd), axis=1)
        weights = np.exp(log_likelihood - log_likelihood.max())
        return weights / weights.sum()

    def decide(self, duty_cycles: np.ndarray, rng: np.random.Generator) -> Decision:
        """The trial's decision from the last duty cycles felt; draws from ``rng`` in a fixed order."""
        signed = signed_duty(duty_cycles)
        felt = signed + rng.normal(0.0, 1.0, signed.size) * percept_sd(signed)
        posterior = self.posterior(felt)
        aim = posterior @ self.targets
        nonzero = posterior[posterior > 0]
        entropy = float(-np.sum(nonzero * np.log2(nonzero)))
        final = aim + rng.normal(0.0, MOTOR_SD_M, 2)
        spread = np.exp(rng.normal(0.0, TIME_SPREAD, 2))
        decision_s = (DECISION_BASE_S + DECISION_S_PER_BIT * entropy) * spread[0]
        distance = float(np.linalg.norm(final - self.start_m))
        movement_s = (MOVEMENT_BASE_S + MOVEMENT_S_PER_M * distance) * spread[1]
        return Decision(felt, posterior, aim, entropy, final, float(decision_s), float(movement_s))
