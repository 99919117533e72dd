"""srl_bringup: offline speed vs real time over the ViPro Panda session.

Runs the offline cores (Panda planar simulator at 1 kHz internal rate + the ViPro feedback)
over the bundled session's commands, without DDS, and reports the time per second of bag
time (median, p99 over repeats of a 9 s stretch: two trials) and the real-time factor. The
issue states speed targets for the decoders' sessions (IKNS and gaze/breath over 200x, EMG
over 30x); none for this robot-only session, so the ratio is given against 30x.
"""

from __future__ import annotations

import numpy as np
from stats import summary, time_calls

from srl_bringup.generate import session_messages, virtual_session
from srl_bringup.offline import run_cores
from srl_bringup.offline_cores import FeedbackCore, PandaCore
from srl_common.bag_types import srl_typestore

TARGET_FACTOR = 30.0
REPEATS = 2


def main() -> None:
    typestore = srl_typestore()
    session = virtual_session(seed=0, trials=1)
    inputs = session_messages(session, typestore)
    bag_seconds = (inputs[-1][1] - inputs[0][1]) * 1e-9
    commands = [m for m in inputs if m[0] == '/srl/command']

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
