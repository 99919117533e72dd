"""IKNS outside the calibrated box: gain and saturation, the earlier radial fallback against
the nearest-hull-point one, and the decoder step inside and outside the hull.

A virtual subject (``ikns_node.core.simulation``, seed 0) calibrates on the seed's box, then
holds the hand at the box centre and 8 cm beyond its faces while the elbow sweeps its swivel
+-0.4 rad and +-0.5 rad (the calibration's range). Gain: the median dc/dpsi (1/rad) over the
unclipped samples, and its ratio to the gain at the box centre; saturated: the fraction of
samples with c clipped to 0 or 1. The test with stated bounds is
src/ikns_node/test/test_ikns_outside_hull.py.
"""

from __future__ import annotations

import numpy as np
from stats import summary, time_calls

from ikns_node.core import simulation as sim
from ikns_node.core.arm_model import HumanArmModel
from ikns_node.core.calibration import calibrate
from ikns_node.core.decoder import IknsDecoder

OUTSIDE = 0.08  # m beyond the faces
PLACES = {
    'box centre': np.zeros(3),
    'above': np.array([0.0, 0.0, sim.BOX_HALF_EXTENTS[2] + OUTSIDE]),
    'in front': np.array([sim.BOX_HALF_EXTENTS[0] + OUTSIDE, 0.0, 0.0]),
    'above + in front': np.array([sim.BOX_HALF_EXTENTS[0] + OUTSIDE, 0.0, sim.BOX_HALF_EXTENTS[2] + OUTSIDE]),
    'left': np.array([0.0, sim.BOX_HALF_EXTENTS[1] + OUTSIDE, 0.0]),
    'above + left': np.array([0.0, sim.BOX_HALF_EXTENTS[1] + OUTSIDE, sim.BOX_HALF_EXTENTS[2] + OUTSIDE]),
}


def main() -> None:
    arm = HumanArmModel()
    recording = sim.simulate_calibration(arm, seed=0)
    calibration = calibrate(recording.positions, recording.velocities, recording.hand_positions,
                            arm.joint_names, arm_parameters=arm.parameters.as_dict())
    decoders = {name: IknsDecoder(calibration, fallback=name) for name in ('radial', 'nearest')}
    for amplitude in (0.4, 0.5):
        print(f'   swivel sweep +-{amplitude} rad: gain 1/rad (ratio to the box centre), saturated fraction')
        sweeps = {place: sim.swivel_sweep(arm, sim.BOX_CENTRE + offset, amplitude=amplitude)
                  for place, offset in PLACES.items()}
        for name, decoder in decoders.items():
            responses = {place: sim.swivel_response(lambda q, p, d=decoder: d.decode(q, p).raw, sweep)
                         for place, sweep in sweeps.items()}
            centre = responses['box centre'].gain
            cells = [f'{place} {r.gain:+.3f} ({r.gain / centre:.2f}) {r.saturated:.1%}'
                     for place, r in responses.items()]
            print(f'     {name:8s}: ' + '; '.join(cells))
    decoder = decoders['nearest']
    q = recording.positions[0]
    for place in ('box centre', 'above + in front'):
        hand = sim.BOX_CENTRE + PLACES[place]
        decoder.decode(q, hand)
        times = time_calls(lambda h=hand: decoder.decode(q, h), 2000)
        print('   ' + summary(f'decoder step, hand at {place}', times))
