"""vibrotactile_node: encoding cost per update for 8 motor pairs (target: median under 50 us).

Times one node tick's core work: set 8 quantities, encode them (ViPro, eq. 7.1 duty cycles),
clamp, rate limit and stale-check them in the output stage; also the catch-trial path, the
haptic display update and the buffer copy into the message field.
"""

from __future__ import annotations

import math

import numpy as np
from stats import summary, time_calls

from srl_common.conversions import to_float64_sequence
from vibrotactile_node.feedback import HapticDisplay, VibrotactileFeedback
from vibrotactile_node.haptic_display import ContactPulses
from vibrotactile_node.output_stage import OutputStage
from vibrotactile_node.vipro import EncodingRanges, ViProEncoder

PAIRS = 8
TARGET_S = 50e-6
REPEATS = 20000


def main() -> None:
    ranges = EncodingRanges.from_sequences([-1.0] * PAIRS, None, [1.0] * PAIRS)
    feedback = VibrotactileFeedback(
        ViProEncoder(ranges, 0.25, 0.85),
        OutputStage(2 * PAIRS, 0.0, 1.0, 10.0, stale_timeout_s=0.2, ramp_time_s=0.5))
    rng = np.random.default_rng(0)
    samples = rng.uniform(-1.2, 1.2, size=(1024, PAIRS))
    clock = {'k': 0}

    def update() -> None:
        k = clock['k'] = clock['k'] + 1
        t = 0.01 * k
        feedback.set_quantities(samples[k % 1024], t)
        feedback.update(t)

    print(summary(f'encode + output stage, {PAIRS} pairs', time_calls(update, REPEATS), TARGET_S))

    def update_and_fill() -> None:
        update()
        to_float64_sequence(feedback.output.output)

    print(summary('  same + duty_cycles message field', time_calls(update_and_fill, REPEATS),
                  TARGET_S))
    feedback.start_catch_trial(0.0)
    print(summary(f'catch trial pattern, {PAIRS} pairs', time_calls(update, REPEATS), TARGET_S))
    display = HapticDisplay(0.4, np.zeros(3), math.radians(10), math.radians(80), ContactPulses(),
                            OutputStage(1, 0.0, 1.0, 5.0, 0.2, 0.5))
    position = np.array([0.1, 0.2, 0.0])

    def display_update() -> None:
        k = clock['k'] = clock['k'] + 1
        display.set_position(position, 0.01 * k)
        display.update(0.01 * k)

    print(summary('haptic display update', time_calls(display_update, REPEATS)))


if __name__ == '__main__':
    main()
