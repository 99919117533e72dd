"""srl_bringup: offline speed vs real time over the ViPro Panda session.

Runs the offline cores (Panda planar simulator at 1 kHz internal rate + the ViPro feedback)
over a generated session's commands, without DDS, and reports the time per second of bag
time (median, p99 over repeats of a two-trial session: one per encoding) and the real-time
factor. The
issue states speed targets for the decoders' sessions (IKNS and gaze/breath over 200x, EMG
over 30x); none for this robot-only session, so the ratio is given against 30x.

Then the decoders' sessions: the ``ikns`` core over 5 s of the IKNS trial and over the
whole IKNS session, the
``gaze_breath`` core over the whole gaze + belt session (alone, and with the planar XRA
closing the loop), the ``emg`` core over 4 s of the HD-EMG session.
"""

from __future__ import annotations

import numpy as np
from stats import summary, time_calls

from sim_robots.offline import PandaCore
from srl_bringup.subjects.vipro import run_session
from srl_common.bag_types import srl_typestore
from srl_common.offline import run_cores
from vibrotactile_node.offline import FeedbackCore

TARGET_FACTOR = 30.0
REPEATS = 2


def main() -> None:
    typestore = srl_typestore()
    generated, result = run_session(seed=0, trials=1, typestore=typestore)
    session = generated.session
    commands = [(topic, t, m) for topic, _, t, m in result.messages if topic == '/srl/command']
    bag_seconds = (commands[-1][1] - commands[0][1]) * 1e-9

    def run(with_feedback: bool) -> None:
        panda = PandaCore(
            typestore,
            mode='planar',
            command_dofs=['dof1', 'dof2'],
            control_rate=100.0,
            initial_positions=[float(v) for v in session.centre_joints],
        )
        cores = (
            [
                panda,
                FeedbackCore(
                    typestore,
                    **{
                        'kinematic.axes': ['x', 'z'],
                        'kinematic.minimum': [0.35, 0.15],
                        'kinematic.centre': [0.5, 0.4],
                        'kinematic.maximum': [0.65, 0.65],
                    },
                ),
            ]
            if with_feedback
            else [panda]
        )
        run_cores(commands, cores, typestore, copy_inputs=False)

    for label, feedback in (('panda', False), ('panda + feedback', True)):
        seconds = time_calls(lambda f=feedback: run(f), REPEATS, warmup=0) / bag_seconds
        factor = 1.0 / np.median(seconds)
        print(summary(f'offline {label}, per second of bag time', seconds, 1.0 / TARGET_FACTOR))
        print(
            f'{"":<48} real-time factor {factor:.1f}x (target {TARGET_FACTOR:.0f}x: '
            f'ratio {factor / TARGET_FACTOR:.2f})'
        )
    bench_ikns(typestore)
    bench_gaze_breath(typestore)
    bench_emg(typestore)


def _factor_line(label: str, seconds: np.ndarray, target: float) -> None:
    factor = 1.0 / np.median(seconds)
    print(summary(f'offline {label}, per second of bag time', seconds, 1.0 / target))
    print(f'{"":<48} real-time factor {factor:.1f}x (target {target:.0f}x: ratio {factor / target:.2f})')


def bench_ikns(typestore) -> None:
    """The ikns core over 5 s of the IKNS session's decoding trial (250 joint states; the core
    is built inside the timed call, as ``offline`` builds it), then over the whole session
    (calibration phases and trials, 80 s)."""
    import tempfile
    from pathlib import Path

    from ikns_node.core.arm_model import HumanArmModel
    from ikns_node.core.calibration import CalibrationSettings, calibrate
    from ikns_node.core.calibration_io import save_ikns
    from ikns_node.core.simulation import simulate_calibration
    from ikns_node.offline import IknsCore
    from srl_bringup.subjects.ikns import JOINT_TOPIC, RATE, SWIVEL_TOPIC, ikns_session_messages

    messages = ikns_session_messages(seed=0)
    trial_begin = next(t for topic, _, t, _ in messages if topic == SWIVEL_TOPIC)
    session = [(topic, t, m) for topic, _, t, m in messages if topic == JOINT_TOPIC]
    joints = [item for item in session if item[1] >= trial_begin][:250]
    arm = HumanArmModel()
    recording = simulate_calibration(arm, rate=RATE)
    calibration = calibrate(recording.positions, recording.velocities, recording.hand_positions,
                            arm.joint_names, CalibrationSettings(), arm_parameters=arm.parameters.as_dict())
    with tempfile.TemporaryDirectory() as folder:
        path = save_ikns(Path(folder) / 'ikns.npz', calibration)

        def run(stretch):
            core = IknsCore(typestore, calibration_file=str(path))
            run_cores(stretch, [core], typestore, copy_inputs=False)

        seconds = time_calls(lambda: run(joints), 5, warmup=1) / (len(joints) / RATE)
        _factor_line('ikns (decoder, eq. 2), 5 s of a trial', seconds, 200.0)
        session_seconds = (session[-1][1] - session[0][1]) * 1e-9
        seconds = time_calls(lambda: run(session), REPEATS, warmup=0) / session_seconds
        _factor_line(f'ikns, whole session ({session_seconds:.0f} s)', seconds, 200.0)


def bench_gaze_breath(typestore) -> None:
    """The gaze_breath core over the whole gaze + belt session (65 s; no robot pose, so the
    commands hold), and with the planar XRA core closing the loop."""
    from gaze_breath_node.offline import GazeBreathCore
    from sim_robots.offline import PlanarXraCore
    from srl_bringup.subjects.gaze_breath import gaze_breath_session_messages

    messages = [(topic, t, m) for topic, _, t, m in gaze_breath_session_messages(seed=0)]
    bag_seconds = (messages[-1][1] - messages[0][1]) * 1e-9
    seconds = time_calls(lambda: run_cores(messages, [GazeBreathCore(typestore)], typestore,
                                           copy_inputs=False), REPEATS, warmup=0) / bag_seconds
    _factor_line('gaze_breath (belt, gaze, command)', seconds, 200.0)
    seconds = time_calls(lambda: run_cores(messages, [GazeBreathCore(typestore), PlanarXraCore(typestore)],
                                           typestore, copy_inputs=False), REPEATS, warmup=0) / bag_seconds
    _factor_line('gaze_breath + planar_xra', seconds, 200.0)


def bench_emg(typestore) -> None:
    """The emg core over 4 s of the short HD-EMG session (192 ch, 2048 Hz)."""
    import itertools
    import tempfile
    from pathlib import Path

    from emg_node.core.calibration_io import save_emg_calibration
    from emg_node.offline import EmgCore, calibrate_bag
    from emg_node.parameters import resolve
    from srl_bringup.subjects.emg import RAW_TOPIC, emg_session_messages, generate_emg_session

    with tempfile.TemporaryDirectory() as folder:
        bag = Path(folder) / 'emg'
        generate_emg_session(bag, short=True)
        calibration, _ = calibrate_bag(bag, resolve())
        path = save_emg_calibration(Path(folder) / 'emg.npz', calibration)
        blocks = [(topic, t, m) for topic, _, t, m in itertools.islice(emg_session_messages(short=True), 80)
                  if topic == RAW_TOPIC][:64]
        bag_seconds = 64 * 128 / 2048.0
        seconds = time_calls(lambda: run_cores(blocks, [EmgCore(typestore, calibration_file=str(path))],
                                               typestore, copy_inputs=False), REPEATS, warmup=0) / bag_seconds
    _factor_line('emg (envelope + synergy decoder)', seconds, 30.0)
