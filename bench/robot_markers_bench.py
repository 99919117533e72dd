"""Robots' viewer output: markers built and filled per marker tick, against one control tick.

A robot node publishes markers every 1 / marker_rate s (10 Hz) on its 100 Hz control ticks.
Reported: the median of one control tick (runner.step; the Panda's is 10 internal 1 kHz steps),
of building the markers (runner.markers), of filling an rclpy and a rosbags MarkerArray, the
ratio markers+fill (rclpy) / control tick, the share of one core at 10 Hz, and the URDF build
(once per activation; the Panda's is read once and kept).
"""

from __future__ import annotations

import numpy as np
from stats import summary, time_calls

from sim_robots.core.runners import ExtraFingerRunner, PandaRunner, PlanarXraRunner
from sim_robots.parameters import PANDA_MODE, extra_finger_specs, panda_specs, planar_xra_specs
from srl_common.bag_types import srl_typestore
from srl_common.markers import RCLPY, marker_array, rosbags_kit
from srl_common.parameters import resolve_parameters

MARKER_RATE_HZ = 10.0


def runners():
    xra = {'target_ids': ['a', 'b'], 'target_positions': [0.3, 0.1, 0.0, 0.3, -0.1, 0.0],
           'target_radii': [0.05, 0.05]}
    yield 'extra_finger', ExtraFingerRunner(resolve_parameters(extra_finger_specs(), 'extra_finger', (), {}))
    yield 'planar_xra', PlanarXraRunner(resolve_parameters(planar_xra_specs(), 'planar_xra', (), xra))
    panda = resolve_parameters([PANDA_MODE, *panda_specs('planar')], 'panda', (), {'mode': 'planar'})
    yield 'panda', PandaRunner(panda)


def main() -> None:
    kit = rosbags_kit(srl_typestore())
    for name, runner in runners():
        def tick(runner=runner, clock=[0.0]) -> None:  # noqa: B006 (the tick's own clock)
            clock[0] += 0.01
            runner.step(clock[0])

        step = time_calls(tick, 500)
        build = time_calls(runner.markers, 500)
        markers = runner.markers()
        live = time_calls(lambda markers=markers: marker_array(markers, 0, RCLPY), 500)
        offline = time_calls(lambda markers=markers: marker_array(markers, 0, kit), 500)
        print(summary(f'{name} control tick (runner.step)', step))
        print(summary(f'{name} markers ({len(markers)})', build))
        print(summary(f'{name} MarkerArray fill, rclpy', live))
        print(summary(f'{name} MarkerArray fill, rosbags', offline))
        cost = np.median(build) + np.median(live)
        print(f'{name + " markers+fill / control tick":<48} {cost / np.median(step):8.3f}   '
              f'share of a core at {MARKER_RATE_HZ:.0f} Hz: {cost * MARKER_RATE_HZ:.5f}')
        print(summary(f'{name} URDF (once per activation)', time_calls(runner.description, 20, warmup=1)))


if __name__ == '__main__':
    main()
