"""Offline speed of every core over the bundled bags, and the ``offline`` command end to end.

Issue 17's targets: each decoder / feedback core >= 300x real time (IKNS, EKNS, EMG,
gaze/breath with the planar XRA closing the loop, feedback), the Panda >= 100x, and the
``offline`` command (reading and writing the bags included) >= 150x on the IKNS session.

Each core runs over its session's messages, deserialised once before timing (the engine
``srl_common.offline.run_cores``, no DDS, the core built inside the timed call as ``offline``
builds it); the end-to-end figure is ``run_offline`` (open, read, decode, write the MCAP bag).
Every figure is a median over repeats, as wall-clock real-time factor and CPU-time factor
(``time.process_time``: the machine is shared, and the CPU time of this process is the better
estimate of what a quiet machine does; both are printed, compare figures of one run).
"""

from __future__ import annotations

import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from srl_common.bag_types import srl_typestore
from srl_common.bags import SessionBag
from srl_common.offline import run_cores, run_offline

ROOT = Path(__file__).resolve().parents[1]
BAGS = ROOT / 'bags'
REPEATS = 3


def timed(function: Callable[[], object], repeats: int = REPEATS) -> tuple[np.ndarray, np.ndarray]:
    """Wall and CPU seconds of each of ``repeats`` calls (after one warm-up call)."""
    function()
    wall, cpu = np.empty(repeats), np.empty(repeats)
    for i in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        function()
        wall[i], cpu[i] = time.perf_counter() - start, time.process_time() - start_cpu
    return wall, cpu


def report(label: str, bag_seconds: float, target: float, function: Callable[[], object]) -> float:
    wall, cpu = timed(function)
    factor, cpu_factor = bag_seconds / np.median(wall), bag_seconds / np.median(cpu)
    verdict = 'meets' if cpu_factor >= target else 'BELOW'
    print(f'{label:<40} {bag_seconds:6.1f} s of bag: wall {np.median(wall) * 1e3:8.1f} ms = {factor:7.1f}x, '
          f'cpu {np.median(cpu) * 1e3:8.1f} ms = {cpu_factor:7.1f}x  (target {target:.0f}x: '
          f'ratio {cpu_factor / target:.2f}, {verdict})')
    return cpu_factor


def bag_messages(bag: Path, topics: list[str]) -> tuple[list, float]:
    """``(topic, time_ns, msg)`` of ``topics`` in the bag, and the bag time they cover (s)."""
    with SessionBag(bag, topics=topics) as reader:
        messages = list(reader.messages())
    return messages, (messages[-1][1] - messages[0][1]) * 1e-9


def calibration_file(hmi: str, bag: Path, folder: Path) -> str:
    """A calibration of the bundled session (``srl calibrate``'s own tool)."""
    from ikns_node.offline_calibration import main

    output = folder / f'{hmi}.npz'
    arguments = [str(bag), str(output)] + (['--mode', 'ekns'] if hmi == 'ekns' else [])
    if main(arguments) != 0:
        raise RuntimeError(f'the {hmi} calibration of {bag} was refused')
    return str(output)


def bench_ikns(typestore, folder: Path) -> None:
    from ikns_node.offline import EknsCore, IknsCore

    bag = BAGS / 'ikns_session'
    messages, seconds = bag_messages(bag, ['/human/joint_states', '/srl/calibration/phase'])
    # Calibration from the bag's own phase markers (auto_compute), then the decoding trial.
    report('ikns (session: calibrate + decode)', seconds, 300.0,
           lambda: run_cores(messages, [IknsCore(typestore)], typestore, copy_inputs=False))
    path = calibration_file('ikns', bag, folder)
    report('ikns (calibration file, decode all)', seconds, 300.0,
           lambda: run_cores(messages, [IknsCore(typestore, calibration_file=path)], typestore,
                             copy_inputs=False))
    bag = BAGS / 'ekns_pouring_session'
    messages, seconds = bag_messages(bag, ['/human/foot_joint_states', '/srl/calibration/phase'])
    path = calibration_file('ekns', bag, folder)
    report('ekns (calibration file)', seconds, 300.0,
           lambda: run_cores(messages, [EknsCore(typestore, calibration_file=path)], typestore,
                             copy_inputs=False))


def bench_gaze_breath(typestore) -> None:
    from gaze_breath_node.offline import GazeBreathCore
    from sim_robots.offline import PlanarXraCore

    with SessionBag(BAGS / 'gaze_breath_session') as reader:
        topics = [t.name for t in reader.topics]
    messages, seconds = bag_messages(BAGS / 'gaze_breath_session', topics)
    report('gaze_breath', seconds, 300.0,
           lambda: run_cores(messages, [GazeBreathCore(typestore)], typestore, copy_inputs=False))
    report('gaze_breath + planar_xra', seconds, 300.0,
           lambda: run_cores(messages, [GazeBreathCore(typestore), PlanarXraCore(typestore)], typestore,
                             copy_inputs=False))


def bench_emg(typestore, folder: Path) -> None:
    """The EMG core over the whole short session (all its /emg/raw blocks, ~21 s), with the core
    built inside the timed call as ``offline`` builds it. Until issue 17's second round it ran the
    first 64 blocks only (4 s): building the core (loading and checking the calibration, ~4 ms)
    was then spread over 64 blocks, ~5x what a real session spreads it over; the whole session
    amortises it as ``offline`` does, and measures every block of it (none left out)."""
    from emg_node.core.calibration_io import save_emg_calibration
    from emg_node.offline import EmgCore, calibrate_bag
    from emg_node.parameters import resolve
    from srl_bringup.subjects.emg import generate_emg_session

    bag = folder / 'emg'
    generate_emg_session(bag, short=True)  # too large to bundle
    calibration, _ = calibrate_bag(bag, resolve())
    path = str(save_emg_calibration(folder / 'emg.npz', calibration))
    messages, _ = bag_messages(bag, ['/emg/raw'])
    seconds = sum(int(m.sample_count) for _, _, m in messages) / 2048.0
    report(f'emg (short session, {len(messages)} blocks)', seconds, 300.0,
           lambda: run_cores(messages, [EmgCore(typestore, calibration_file=path)], typestore,
                             copy_inputs=False))


def vipro_options() -> tuple[dict, dict]:
    panda = {'mode': 'planar', 'command_dofs': ['dof1', 'dof2'], 'control_rate': 100.0}
    feedback = {'kinematic.axes': ['x', 'z'], 'kinematic.minimum': [0.35, 0.15],
                'kinematic.centre': [0.5, 0.4], 'kinematic.maximum': [0.65, 0.65]}
    return panda, feedback


def bench_robots(typestore) -> None:
    from sim_robots.offline import PandaCore
    from srl_bringup.subjects.vipro import run_session
    from vibrotactile_node.offline import FeedbackCore

    generated, _ = run_session(seed=0, trials=1, typestore=typestore)
    centre = [float(v) for v in generated.session.centre_joints]
    panda_options, feedback_options = vipro_options()
    bag = BAGS / 'vipro_panda_session'
    commands, seconds = bag_messages(bag, ['/srl/command'])
    stretch = [m for m in commands if m[1] - commands[0][1] <= 30e9]  # 30 s of the session
    seconds = (stretch[-1][1] - stretch[0][1]) * 1e-9
    report('panda (planar, 30 s of the ViPro session)', seconds, 100.0,
           lambda: run_cores(stretch, [PandaCore(typestore, initial_positions=centre, **panda_options)],
                             typestore, copy_inputs=False))
    # The other modes on the same commands (dof1, dof2 driving the last joint / the tool's x, z);
    # the Cartesian mode (a Jacobian and an SVD per internal step, compiled) over 5 s of them.
    report('panda (joint_velocity, the same 30 s)', seconds, 100.0,
           lambda: run_cores(stretch, [PandaCore(typestore, initial_positions=centre, mode='joint_velocity',
                                                 command_dofs=['dof1'], control_rate=100.0)],
                             typestore, copy_inputs=False))
    short = [m for m in stretch if m[1] - stretch[0][1] <= 5e9]
    report('panda (cartesian, 5 s of the session)', (short[-1][1] - short[0][1]) * 1e-9, 100.0,
           lambda: run_cores(short, [PandaCore(typestore, initial_positions=centre, mode='cartesian',
                                               command_dofs=['dof1', '', 'dof2', '', '', ''],
                                               control_rate=100.0)],
                             typestore, copy_inputs=False))
    # The whole 30 s as the other modes (compiled, it no longer needs a short window): the
    # construction (the URDF published at the first tick) amortised as in real use, but the arm
    # halts at a joint margin for ~17 % of it (fixed points: steps skipped), so the 5 s line
    # above, every step computed, is the figure against the target.
    report('panda (cartesian, the same 30 s)', seconds, 100.0,
           lambda: run_cores(stretch, [PandaCore(typestore, initial_positions=centre, mode='cartesian',
                                                 command_dofs=['dof1', '', 'dof2', '', '', ''],
                                                 control_rate=100.0)],
                             typestore, copy_inputs=False))
    states, state_seconds = bag_messages(bag, ['/panda/joint_states', '/panda/end_effector'])
    states = [m for m in states if m[1] - states[0][1] <= 30e9]
    state_seconds = (states[-1][1] - states[0][1]) * 1e-9
    report('feedback (recorded Panda state, 30 s)', state_seconds, 300.0,
           lambda: run_cores(states, [FeedbackCore(typestore, **feedback_options)], typestore,
                             copy_inputs=False))
    report('panda + feedback (30 s)', seconds, 100.0,
           lambda: run_cores(stretch, [PandaCore(typestore, initial_positions=centre, **panda_options),
                                       FeedbackCore(typestore, **feedback_options)],
                             typestore, copy_inputs=False))


def bench_offline_command(folder: Path) -> None:
    """``srl offline bags/ikns_session OUT --cores ikns``: open, read, run, write (inputs copied)."""
    from ikns_node.offline import IknsCore  # noqa: F401 -- imported before timing, as the CLI does

    bag = BAGS / 'ikns_session'
    with SessionBag(bag) as reader:
        seconds = (reader.end_ns - reader.start_ns) * 1e-9
    output = folder / 'offline_out'

    def run() -> None:
        shutil.rmtree(output, ignore_errors=True)
        run_offline(bag, output, ['ikns'])

    report('offline command (ikns session, end to end)', seconds, 150.0, run)


def main() -> None:
    typestore = srl_typestore()
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        bench_ikns(typestore, folder)
        bench_gaze_breath(typestore)
        bench_emg(typestore, folder)
        bench_robots(typestore)
        bench_offline_command(folder)


if __name__ == '__main__':
    main()
