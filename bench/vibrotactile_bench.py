"""vibrotactile_node: encoding cost per update for 8 motor pairs (target: median under 50 us).

Times one node tick's core work: set 8 quantities, encode them (ViPro, eq. 7.1 duty cycles),
clamp and rate limit them in the output stage; also the catch-trial path, the haptic display
update, the buffer copy into the message field and a whole ``FeedbackRunner`` message + tick.
"""

from __future__ import annotations

import math

import numpy as np
from stats import summary, time_calls

from srl_common.conversions import to_float64_sequence
from vibrotactile_node.core.feedback import HapticDisplay, VibrotactileFeedback
from vibrotactile_node.core.haptic_display import ContactPulses
from vibrotactile_node.core.output_stage import OutputStage
from vibrotactile_node.core.vipro import EncodingRanges, ViProEncoder

PAIRS = 8
TARGET_S = 50e-6
REPEATS = 20000


def main() -> None:
    ranges = EncodingRanges.from_sequences([-1.0] * PAIRS, None, [1.0] * PAIRS)
    feedback = VibrotactileFeedback(
        ViProEncoder(ranges, 0.25, 0.85),
        OutputStage(2 * PAIRS, 0.0, 1.0, 10.0, ramp_time_s=0.5))
    rng = np.random.default_rng(0)
    samples = rng.uniform(-1.2, 1.2, size=(1024, PAIRS))
    clock = {'k': 0}

    def update() -> None:
        k = clock['k'] = clock['k'] + 1
        feedback.set_quantities(samples[k % 1024])
        feedback.update(10_000_000 * k, None)

    print(summary(f'encode + output stage, {PAIRS} pairs', time_calls(update, REPEATS), TARGET_S))

    def update_and_fill() -> None:
        update()
        to_float64_sequence(feedback.output.output)

    print(summary('  same + duty_cycles message field', time_calls(update_and_fill, REPEATS),
                  TARGET_S))
    feedback.start_catch_trial(0)
    print(summary(f'catch trial pattern, {PAIRS} pairs', time_calls(update, REPEATS), TARGET_S))
    display = HapticDisplay(0.4, np.zeros(3), math.radians(10), math.radians(80), ContactPulses(),
                            OutputStage(1, 0.0, 1.0, 5.0, 0.5))
    position = np.array([0.1, 0.2, 0.0])

    def display_update() -> None:
        k = clock['k'] = clock['k'] + 1
        display.set_position(position)
        display.update(10_000_000 * k, None)

    print(summary('haptic display update', time_calls(display_update, REPEATS)))
    bench_runner()


def bench_runner() -> None:
    """One end-effector message and one tick of the node's runner (default parameters)."""
    from types import SimpleNamespace

    from srl_common.parameters import resolve_parameters
    from vibrotactile_node.core.runner import FeedbackRunner
    from vibrotactile_node.parameters import NODE_NAME, SPECS

    medians = {}
    # Default parameters, then with the motors stopping when the robot stops (the task's config:
    # a still detector per pose; the pose moves 2 mm per message, so it reads as moving).
    for label, overrides in (('runner: pose message + tick (2 pairs)', {}),
                             ('  with stop_when_still (moving pose)', {'stop_when_still': True})):
        runner = FeedbackRunner(resolve_parameters(SPECS, NODE_NAME, overrides=overrides))
        stamp = SimpleNamespace(sec=0, nanosec=0)
        position = SimpleNamespace(x=0.6, y=0.1, z=0.3)
        pose = SimpleNamespace(header=SimpleNamespace(stamp=stamp), pose=SimpleNamespace(position=position))
        clock = {'ns': 0}

        def message_and_tick(runner=runner, stamp=stamp, position=position, pose=pose, clock=clock) -> None:
            clock['ns'] += 10_000_000
            stamp.sec, stamp.nanosec = divmod(clock['ns'], 1_000_000_000)
            position.x = 0.6 + 0.002 * ((clock['ns'] // 10_000_000) % 2)
            runner.end_effector(pose, clock['ns'])
            runner.tick(clock['ns'])

        seconds = time_calls(message_and_tick, REPEATS)
        medians[label] = float(np.median(seconds))
        print(summary(label, seconds))
    first, second = medians.values()
    print(f'{"":<48} stop_when_still / default: {second / first:.2f}')


if __name__ == '__main__':
    main()
