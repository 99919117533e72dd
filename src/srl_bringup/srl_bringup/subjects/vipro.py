"""A deterministic virtual-subject session of the ViPro Panda task's test phase (seed 001, 7.3).

Task plane: the Panda moves only joints 2 and 4, so its tool stays in the vertical x-z plane
of ``panda_link0`` (y = 0); the 30 x 50 cm area is x in [0.35, 0.65] m by z in [0.15, 0.65] m,
centre (0.5, 0.4), the robot's start. The 20 targets are "equally spaced" (fig. 7.4): the
centres of the area divided into 4 x 5 cells of 7.5 x 10 cm (``grid_targets``).

Protocol: both feedback conditions (the kinematic and the dynamic encoding of
``config/vibrotactile.yaml``), one block each in a random order (the seed's two days); a block
is 25 moves in a random order, 20 informative (each target once) and 5 catch trials (a random
target, the non-informative sinusoid). Trial k: the robot makes a minimum-jerk move of 4 s from
the centre to the target (a position command on dof1/dof2: the target's J2/J4 by inverse
kinematics, normalised over the joints' commandable ranges); the ViPro motors vibrate while it
moves and stop when it stops; the subject (``vipro_subject.ViProSubject``) then decides and
reaches with the hand, holds it ``HOLD_S``, and both return to the centre (the robot in 4 s).
The next trial starts ``REST_S`` after the robot is back.

The session is a closed loop: the offline Panda core moves the robot from the commands, two
offline ``feedback`` cores (``vibrotactile_node``'s runner with the node's own parameter file,
one per encoding) turn its state into duty cycles, and the subject reacts to the block's
encoding as it is produced; the feedback itself is not written to the bag (replay it with
``offline --cores feedback``: the catch-trial markers are in the bag).

Topics: ``/vipro/trial`` (std_msgs/String at each trial start: the condition, ``kinematic``,
``dynamic``, ``kinematic catch`` or ``dynamic catch``), ``/vipro/target`` (PointStamped, at the
same time), ``/feedback/catch_trial`` (std_msgs/Bool: true at a catch trial's start, false when
it returns; ``vibrotactile_node`` plays the pattern in between), ``/srl/command`` (SrlCommand,
source emg, 10 Hz), ``/vipro/hand`` (PointStamped, 10 Hz), ``/panda/joint_states`` and
``/panda/end_effector`` (the Panda core at 25 Hz).
"""

from __future__ import annotations

import bisect
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from sim_robots.core.minimum_jerk import MinimumJerkMove
from sim_robots.core.panda import READY_POSE
from sim_robots.offline import PandaCore
from srl_bringup.subjects import START_NS
from srl_bringup.subjects.vipro_subject import Decision, ViProSubject, signed_duty
from srl_common.bag_types import srl_typestore
from srl_common.bags import MessageFactory, write_bag
from srl_common.conversions import MODE_POSITION
from srl_common.offline import run_cores
from srl_common.parameters import resolve_parameters
from srl_common.robot_models import panda_arm_model
from vibrotactile_node.core.catch_trials import catch_trial_schedule
from vibrotactile_node.core.settings import parameter_ranges
from vibrotactile_node.core.vipro import ViProEncoder
from vibrotactile_node.offline import FeedbackCore
from vibrotactile_node.parameters import NODE_NAME, SPECS

AREA_X = (0.35, 0.65)  # m, 30 cm
AREA_Z = (0.15, 0.65)  # m, 50 cm
GRID = (4, 5)  # targets along x, along z
CENTRE = np.array([0.5, 0.4])
ENCODINGS = ('kinematic', 'dynamic')
TRIALS_PER_BLOCK, CATCH_PER_BLOCK = 25, 5  # seed 001 7.3.2, test phase
MOVE_S = 4.0  # seed 001: minimum-jerk moves of 4 s
COMMAND_RATE = 10.0  # Hz
HOLD_S = 0.8  # the hand holds the reached point before both return
HAND_RETURN_S = 2.0
RETURN_S = MOVE_S + 0.4  # the robot's return and its first command period
REST_S = 0.6
MAX_WAIT_S = 8.0  # the motors must have stopped this long after a trial starts
JOINT_MARGIN = 0.1  # rad, the Panda's joint_limit_margin
#: The Panda core of the session (the integration at 100 Hz, the node's control rate, keeps a
#: 15-minute session quick to generate; the tool is within 1 mm of the 1 kHz integration).
PANDA_OPTIONS = {'mode': 'planar', 'command_dofs': ['dof1', 'dof2'], 'control_rate': 25.0,
                 'internal_rate': 100.0}
TRIAL_TOPIC, TARGET_TOPIC, HAND_TOPIC = '/vipro/trial', '/vipro/target', '/vipro/hand'
CATCH_TOPIC = '/feedback/catch_trial'


def grid_targets() -> np.ndarray:
    """The 20 equally spaced targets (x, z) in m: cell centres of the area in 4 x 5 cells."""
    xs = AREA_X[0] + (np.arange(GRID[0]) + 0.5) * (AREA_X[1] - AREA_X[0]) / GRID[0]
    zs = AREA_Z[0] + (np.arange(GRID[1]) + 0.5) * (AREA_Z[1] - AREA_Z[0]) / GRID[1]
    return np.array([(x, z) for x in xs for z in zs])


def feedback_params_file() -> Path:
    """``vibrotactile_node``'s installed parameter file: the node as the task runs it."""
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory('vibrotactile_node')) / 'config' / 'vibrotactile.yaml'


class PlanarIk:
    """J2/J4 inverse kinematics of the tool position in the x-z plane (Gauss-Newton)."""

    def __init__(self) -> None:
        self.arm = panda_arm_model()
        self.model, self.frame = self.arm.model, self.arm.tool_frame_id
        self.data = self.model.createData()

    def position(self, q: np.ndarray) -> np.ndarray:
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacement(self.model, self.data, self.frame)
        return self.data.oMf[self.frame].translation[[0, 2]].copy()

    def solve(self, target: np.ndarray, q: np.ndarray) -> np.ndarray:
        q = q.copy()
        for _ in range(100):
            error = target - self.position(q)
            if np.linalg.norm(error) < 1e-9:
                return q
            jacobian = pin.computeFrameJacobian(
                self.model, self.data, q, self.frame, pin.LOCAL_WORLD_ALIGNED
            )[[0, 2]][:, [1, 3]]
            q[[1, 3]] += np.linalg.solve(jacobian.T @ jacobian + 1e-9 * np.eye(2), jacobian.T @ error)
        raise ValueError(f"target {target} is out of the Panda's J2/J4 reach")

    def command(self, q: np.ndarray) -> np.ndarray:
        """dof1, dof2 in [0, 1] whose position command sets joints 2 and 4 to ``q``."""
        lower = self.arm.lower_position_limit[[1, 3]] + JOINT_MARGIN
        upper = self.arm.upper_position_limit[[1, 3]] - JOINT_MARGIN
        return (q[[1, 3]] - lower) / (upper - lower)

    def gravity_torques(self, q: np.ndarray) -> np.ndarray:
        """J2 and J4 gravity torques (N m) at ``q``: the Panda's joint efforts at rest there."""
        return pin.computeGeneralizedGravity(self.model, self.data, q)[[1, 3]].copy()


@dataclass(frozen=True)
class Trial:
    block: int
    encoding: str
    catch: bool
    target: np.ndarray  # (x, z) m
    command: np.ndarray  # dof1, dof2

    @property
    def condition(self) -> str:
        return f'{self.encoding} catch' if self.catch else self.encoding


@dataclass(frozen=True)
class VirtualSession:
    trials: tuple[Trial, ...]
    targets: np.ndarray  # the 20 grid targets
    learned: dict[str, np.ndarray]  # encoding -> signed duty per target (the learned map)
    centre_command: np.ndarray
    centre_joints: np.ndarray

    @property
    def trial_targets(self) -> np.ndarray:
        return np.array([t.target for t in self.trials])


def learned_percepts(targets: np.ndarray, joints: list[np.ndarray], ik: PlanarIk,
                     params: Any) -> np.ndarray:
    """Signed duty per target and pair that the node's encoder gives with the robot at rest
    there (what the learning phases taught; ``params``: the node's settings)."""
    encoder = ViProEncoder(parameter_ranges(params), params.duty_cycle_min, params.duty_cycle_max,
                           params.dead_band)
    if params.encoding == 'kinematic':
        quantities = list(targets)  # axes x, z of the task plane
    else:
        quantities = [ik.gravity_torques(q) for q in joints]
    return np.array([signed_duty(encoder.encode(np.asarray(q))) for q in quantities])


def feedback_settings(encoding: str) -> Any:
    return resolve_parameters(SPECS, NODE_NAME, [str(feedback_params_file())], {'encoding': encoding})


def virtual_session(seed: int = 0, trials: int = TRIALS_PER_BLOCK) -> VirtualSession:
    """The trial plan and the subject's learned map; ``trials`` per block, a fifth of them catch."""
    rng = np.random.default_rng(seed)
    targets = grid_targets()
    ik = PlanarIk()
    centre_joints = ik.solve(CENTRE, np.array(READY_POSE))
    joints = [ik.solve(t, centre_joints) for t in targets]
    commands = np.array([ik.command(q) for q in joints])
    catch_count = round(trials * CATCH_PER_BLOCK / TRIALS_PER_BLOCK)
    plan = []
    for block, encoding in enumerate(rng.permutation(ENCODINGS)):
        informative = np.concatenate([rng.permutation(len(targets))
                                      for _ in range(-(-(trials - catch_count) // len(targets)))])
        informative = iter(informative[:trials - catch_count])
        catch = iter(rng.choice(len(targets), size=catch_count, replace=False))
        mask = catch_trial_schedule(trials, catch_count, int(rng.integers(2**31)))
        for is_catch in mask:
            index = int(next(catch) if is_catch else next(informative))
            plan.append(Trial(block, str(encoding), bool(is_catch), targets[index], commands[index]))
    learned = {e: learned_percepts(targets, joints, ik, feedback_settings(e)) for e in ENCODINGS}
    return VirtualSession(tuple(plan), targets, learned, ik.command(centre_joints), centre_joints)


class FeltFeedback:
    """One encoding's ``feedback`` core as the subject feels it: every tick's duty cycles and
    whether the robot stood still, recorded (nothing written to the bag)."""

    def __init__(self, typestore, encoding: str) -> None:
        self.core = FeedbackCore(typestore, params_files=[str(feedback_params_file())], encoding=encoding)
        self.name, self.inputs, self.outputs = f'felt_{encoding}', self.core.inputs, {}
        self.period_ns = self.core.period_ns
        self.times: list[int] = []
        self.duty: list[np.ndarray] = []
        self.still: list[bool] = []

    def receive(self, topic: str, time_ns: int, msg: Any) -> list:
        self.core.receive(topic, time_ns, msg)
        return []

    def tick(self, time_ns: int) -> list:
        tick = self.core.runner.tick(time_ns)
        self.times.append(time_ns)
        self.duty.append(tick.vibrotactile.duty_cycles)
        self.still.append(self.core.runner.robot_still)
        return []

    def stopped(self, since_ns: int) -> tuple[int, np.ndarray] | None:
        """(when the motors went off, the duty cycles of the last tick before the robot stood
        still) for the first on -> still -> off after ``since_ns``; None while not yet so."""
        start = bisect.bisect_left(self.times, since_ns)
        on = next((i for i in range(start, len(self.times)) if self.duty[i].any()), None)
        if on is None:
            return None
        still = next((i for i in range(on, len(self.times)) if self.still[i]), None)
        if still is None:
            return None
        off = next((i for i in range(still, len(self.times)) if not self.duty[i].any()), None)
        return None if off is None else (self.times[off], self.duty[still - 1])


@dataclass
class TrialRecord:
    """What happened in one trial (the generator's ground truth)."""

    trial: Trial
    begin_ns: int
    motors_off_ns: int = 0
    decision: Decision | None = None
    move_start_ns: int = 0
    move_end_ns: int = 0
    return_ns: int = 0


@dataclass
class SessionRun:
    """The inputs of a generated session, filled while the closed loop runs."""

    session: VirtualSession
    records: list[TrialRecord] = field(default_factory=list)


def _closed_loop(run: SessionRun, felt: dict[str, FeltFeedback], typestore,
                 rng: np.random.Generator) -> Iterator[tuple[str, int, Any]]:
    """The HMI side ``(topic, time ns, msg)`` in time order, trial after trial; the subject's
    hand waits for the block's motors to stop (read from ``felt`` as the cores produce it)."""
    session, make, t = run.session, MessageFactory(typestore), typestore.types
    subjects = {e: ViProSubject(session.targets, session.learned[e], CENTRE) for e in ENCODINGS}
    period_ns = round(1e9 / COMMAND_RATE)

    def point(time_ns: int, xz: np.ndarray):
        return t['geometry_msgs/msg/PointStamped'](
            header=make.header(time_ns, 'panda_link0'),
            point=t['geometry_msgs/msg/Point'](x=float(xz[0]), y=0.0, z=float(xz[1])))

    def command(time_ns: int, values: np.ndarray):
        return t['srl_interfaces/msg/SrlCommand'](
            header=make.header(time_ns), source='emg', dof_names=['dof1', 'dof2'],
            dof_modes=np.array([MODE_POSITION] * 2, dtype=np.uint8), values=np.clip(values, 0.0, 1.0),
            valid=True, confidence=np.float32(1.0), has_target=False, target_id='',
            target=t['geometry_msgs/msg/Point'](x=0.0, y=0.0, z=0.0))

    now = START_NS
    for trial in session.trials:
        record = TrialRecord(trial, now)
        run.records.append(record)
        yield TRIAL_TOPIC, now, t['std_msgs/msg/String'](data=trial.condition)
        yield TARGET_TOPIC, now, point(now, trial.target)
        if trial.catch:
            yield CATCH_TOPIC, now, t['std_msgs/msg/Bool'](data=True)
        reach = None
        while reach is None or now < record.return_ns:
            if reach is None and (stopped := felt[trial.encoding].stopped(record.begin_ns)) is not None:
                record.motors_off_ns, duty = stopped
                record.decision = decision = subjects[trial.encoding].decide(duty, rng)
                record.move_start_ns = record.motors_off_ns + round(decision.decision_s * 1e9)
                record.move_end_ns = record.move_start_ns + round(decision.movement_s * 1e9)
                record.return_ns = -(-(record.move_end_ns + round(HOLD_S * 1e9) - START_NS) // period_ns) \
                    * period_ns + START_NS  # on the command grid
                reach = MinimumJerkMove(CENTRE, decision.final_m, decision.movement_s)
            if now - record.begin_ns > MAX_WAIT_S * 1e9 and reach is None:
                raise RuntimeError(f'trial {len(run.records) - 1}: the {trial.encoding} motors did not stop '
                                   f'within {MAX_WAIT_S} s of the start')
            hand = CENTRE if reach is None else reach.sample((now - record.move_start_ns) * 1e-9)[0]
            yield '/srl/command', now, command(now, trial.command)
            yield HAND_TOPIC, now + 1, point(now + 1, hand)
            now += period_ns
        if trial.catch:
            yield CATCH_TOPIC, now, t['std_msgs/msg/Bool'](data=False)
        back = MinimumJerkMove(reach.goal, CENTRE, HAND_RETURN_S)
        end = now + round((RETURN_S + REST_S) * 1e9)
        while now < end:
            yield '/srl/command', now, command(now, session.centre_command)
            yield HAND_TOPIC, now + 1, point(now + 1, back.sample((now - record.return_ns) * 1e-9)[0])
            now += period_ns


def run_session(seed: int = 0, trials: int = TRIALS_PER_BLOCK, typestore=None):
    """The closed-loop session: ``(SessionRun, the run_cores result: HMI side and Panda)``."""
    typestore = typestore or srl_typestore()
    run = SessionRun(virtual_session(seed, trials))
    panda = PandaCore(typestore, **PANDA_OPTIONS,
                      initial_positions=[float(v) for v in run.session.centre_joints])
    felt = {e: FeltFeedback(typestore, e) for e in ENCODINGS}
    rng = np.random.default_rng([seed, 7])
    result = run_cores(_closed_loop(run, felt, typestore, rng), [panda, *felt.values()], typestore,
                       copy_inputs=True)
    return run, result


def session_messages(seed: int = 0, trials: int = TRIALS_PER_BLOCK) -> list[tuple[str, str, int, Any]]:
    """Every message of the session ``(topic, type, log time ns, msg)`` in time order."""
    return run_session(seed, trials)[1].messages


def generate_vipro_session(path: Path | str, seed: int = 0, trials: int = TRIALS_PER_BLOCK,
                           overwrite: bool = False) -> dict[str, int]:
    """Write the session (HMI side + the Panda's response) as an MCAP bag; counts per topic."""
    typestore = srl_typestore()
    _, result = run_session(seed, trials, typestore)
    return write_bag(path, result.messages, typestore, overwrite=overwrite)
