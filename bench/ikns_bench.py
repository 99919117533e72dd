"""IKNS decoder step (N = 10 and 30 clusters) and calibration time (10 points x 5 s x 100 Hz);
the runner's whole per-message path and the name matching it starts with.

Targets (issue 3): a decoder step well under 1 ms; a calibration under 2 s on this machine.
The runner's step (time-jump rule, name matching through the bounded cache, plausibility,
Kalman filter, decoder; issue 18) must stay under the same 1 ms; the bounded (LRU) name cache
is compared with the unbounded dict it replaced, on a cached name list.
The N = 10 decoder runs on a calibration of the simulated arm; N = 30 on random centroids
in the same box (the step's cost depends on N and the triangulation, not on the values).
"""

from __future__ import annotations

import numpy as np
from stats import summary, time_calls

from ikns_node.core import simulation as sim
from ikns_node.core.arm_model import HumanArmModel
from ikns_node.core.calibration import IknsCalibration, calibrate
from ikns_node.core.decoder import IknsDecoder
from ikns_node.core.runner import IknsRunner
from ikns_node.parameters import parameter_specs
from srl_common.conversions import JointNameMap
from srl_common.parameters import resolve_parameters

DECODER_TARGET_S = 1e-3
CALIBRATION_TARGET_S = 2.0


def _random_calibration(count: int, rng: np.random.Generator) -> IknsCalibration:
    centroids = sim.BOX_CENTRE + rng.uniform(-1, 1, size=(count, 3)) * sim.BOX_HALF_EXTENTS
    directions = rng.normal(size=(count, 7))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return IknsCalibration(tuple(f'j{i}' for i in range(7)), centroids, directions,
                           np.full(count, -0.5), np.full(count, 0.5), np.ones(count),
                           np.full(count, 100), 0.05)


def _decoder_step(decoder: IknsDecoder, q: np.ndarray, hands: np.ndarray):
    index = [0]

    def step():
        index[0] = (index[0] + 1) % len(hands)
        decoder.decode(q, hands[index[0]])

    return step


def main() -> None:
    rng = np.random.default_rng(0)
    arm = HumanArmModel()
    recording = sim.simulate_calibration(arm, duration=5.0, rate=100.0, seed=1)
    samples = len(recording.time)
    times = time_calls(lambda: calibrate(recording.positions, recording.velocities,
                                         recording.hand_positions, arm.joint_names), repeats=5, warmup=1)
    print(summary(f'calibration, 10 points x 5 s x 100 Hz ({samples} samples)', times, CALIBRATION_TARGET_S))
    calibration = calibrate(recording.positions, recording.velocities, recording.hand_positions,
                            arm.joint_names)
    hands = sim.BOX_CENTRE + rng.uniform(-0.9, 0.9, size=(500, 3)) * sim.BOX_HALF_EXTENTS
    q = recording.positions[0]
    for label, chosen in (('N = 10 (simulated arm)', calibration),
                          ('N = 30 (random centroids)', _random_calibration(30, rng))):
        decoder = IknsDecoder(chosen)
        times = time_calls(_decoder_step(decoder, q, hands), repeats=2000)
        print(summary(f'decoder step, {label}', times, DECODER_TARGET_S))
    runner_main()


class _UnboundedNameMap(JointNameMap):
    """The name matching before issue 18: an unbounded dict, no recency bookkeeping."""

    def indices(self, names):
        key = tuple(names)
        index = self._cache.get(key)
        if index is None:
            position = {name: i for i, name in enumerate(key)}
            index = np.array([position[name] for name in self.joint_names], dtype=np.intp)
            dict.__setitem__(self._cache, key, index)
        return index


def _joint_state(stamp_ns: int, names, q):
    from types import SimpleNamespace

    stamp = SimpleNamespace(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp), name=list(names), position=np.asarray(q),
                           velocity=np.zeros(len(q)))


def runner_main() -> None:
    arm = HumanArmModel()
    recording = sim.simulate_calibration(arm, duration=1.0, rate=100.0, seed=1)
    runner = IknsRunner(resolve_parameters(parameter_specs('ikns'), 'ikns_node', (), {}))
    runner.calibration = calibrate(recording.positions, recording.velocities, recording.hand_positions,
                                   arm.joint_names)
    names, rows = list(reversed(arm.joint_names)), recording.positions[:, ::-1]
    clock = [10**12]

    def step():
        clock[0] += 10**7
        runner.joint_state(_joint_state(clock[0], names, rows[clock[0] // 10**7 % len(rows)]), clock[0])

    print(summary('runner joint_state step, N = 10', time_calls(step, repeats=2000), DECODER_TARGET_S))
    message = _joint_state(0, names, rows[0])
    bounded, unbounded = JointNameMap(arm.joint_names), _UnboundedNameMap(arm.joint_names)
    times = {}
    for label, names_map in (('bounded LRU', bounded), ('unbounded dict', unbounded)):
        times[label] = time_calls(lambda m=names_map: m.read(message, 'position'), repeats=20000)
        print(summary(f'JointNameMap.read, cached list, {label}', times[label]))
    ratio = np.median(times['bounded LRU']) / np.median(times['unbounded dict'])
    print(f'{"bounded / unbounded name matching (median ratio)":<48} {ratio:.3f}')

