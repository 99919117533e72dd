"""The chest haptic display driven by the planar XRA (seed 002, "Haptic feedback display"):
``srl offline --cores gaze_breath planar_xra feedback`` over the bundled gaze/breath session
with the full graph's chest_display node parameters, against a hand computation of the
seed's mapping: tactor angle 10 deg + 70 deg x extension / 40 cm, and one 250 ms pulse per
target contact, making contact on the left (high intensity), breaking it on the right (low)."""

import math
from pathlib import Path

import numpy as np
import pytest

from srl_bringup.__main__ import main as umbrella_main
from srl_bringup.evaluation.display import evaluate_display
from srl_bringup.graph.runner import load_graph
from srl_common.bags import SessionBag
from srl_common.conversions import stamp_to_nanoseconds

ROOT = Path(__file__).resolve().parents[3]
FULL = Path(__file__).resolve().parents[1] / 'graphs' / 'full_system.yaml'


@pytest.fixture(scope='module')
def display_run(tmp_path_factory):
    node = next(n for n in load_graph(FULL).nodes if n.label == 'chest_display')
    out = tmp_path_factory.mktemp('display') / 'out'
    settings = [f'feedback.{k}:={str(v).lower() if isinstance(v, bool) else v}'
                for k, v in node.parameters.items()]
    assert umbrella_main(['offline', str(ROOT / 'bags' / 'gaze_breath_session'), str(out),
                          '--cores', 'gaze_breath', 'planar_xra', 'feedback',
                          '--set', 'feedback.robot_topic:=/planar_xra',
                          'feedback.feedback_topic:=/chest_display', *settings]) == 0
    topics = ['/chest_display/haptic_display', '/planar_xra/joint_states', '/planar_xra/contacts']
    with SessionBag(out) as bag:
        assert '/feedback/vibrotactile' not in {t.name for t in bag.topics}  # no ViPro motors
    with SessionBag(out, topics=topics) as bag:
        rows = list(bag.messages())
    return out, rows


def test_the_tactor_angle_is_the_seeds_linear_map_of_the_extension(display_run):
    _, rows = display_run
    extension, checked = None, 0
    for topic, _, msg in rows:  # log order: a joint state at a tick's time reaches the display first
        if topic == '/planar_xra/joint_states':
            extension = msg.position[list(msg.name).index('xra_extension')]
        elif topic == '/chest_display/haptic_display' and extension is not None:
            # The XRA moves 8.5 cm/s at most: 0.2 of the range per second, below the tactor's
            # rate limit (5 /s), so each command is the mapping itself.
            expected = math.radians(10 + 70 * min(max(extension / 0.40, 0.0), 1.0))
            assert msg.tactor_angle == pytest.approx(expected, abs=1e-12)
            checked += 1
    assert checked > 6000
    angles = [m.tactor_angle for t, _, m in rows if t == '/chest_display/haptic_display']
    assert min(angles) == pytest.approx(math.radians(10)) and max(angles) > math.radians(40)  # reached out


def test_every_target_contact_gives_its_pulse_on_its_side(display_run):
    out, rows = display_run
    contacts = [(m.kind, stamp_to_nanoseconds(m.header.stamp)) for t, _, m in rows
                if t == '/planar_xra/contacts']
    assert [k for k, _ in contacts] == [0, 1] * 4  # the four UR trials: in the target, then out
    displays = [(time_ns, m) for t, time_ns, m in rows if t == '/chest_display/haptic_display']
    pulses = [(e.motor, stamp_to_nanoseconds(e.start), e.intensity, e.duration)
              for _, m in displays for e in m.events]
    # Make: left motor (0) at 1.0; break: right motor (1) at 0.4; 250 ms from the event's stamp.
    assert pulses == [(kind, stamp, 1.0 if kind == 0 else 0.4, 0.25) for kind, stamp in contacts]
    for kind, stamp in contacts:
        side = 'left_intensity' if kind == 0 else 'right_intensity'
        during = [getattr(m, side) for t, m in displays if stamp <= t < stamp + 250_000_000]
        after = [getattr(m, side) for t, m in displays if stamp + 250_000_000 <= t < stamp + 300_000_000]
        assert len(during) == 25 and set(during) == {1.0 if kind == 0 else 0.4}  # 100 Hz over 250 ms
        assert set(after) == {0.0}
    # The demo's summary of the same bag says the same.
    summary = evaluate_display(out)
    assert summary['tactor_max_deviation_deg'] == pytest.approx(0.0, abs=1e-9)
    assert summary['pulses'] == {'left': 4, 'right': 4} and summary['pulses_at_their_contact'] == 8
    assert np.isclose(summary['tactor_range_deg'][0], 10.0)
