"""The voluntary criterion: held steps count; sighs, tugs, speech, deep breaths, rebounds do not; the
rest level does not learn from manoeuvres (issue 15 items 1-3). The seed criterion on the same
signals shows what the criterion fixes."""

import numpy as np
import pytest

from gaze_breath_node.core.belt_quality import QUALITY_ARTIFACT
from gaze_breath_node.core.respiration import (
    STATE_BACKWARD,
    STATE_FORWARD,
    STATE_REST,
    RespirationConfig,
    RespirationDecoder,
)
from gaze_breath_node.core.voluntary import VoluntaryConfig

FS = 512.0
BASELINE_S = 20.0


def raised(x):
    return 0.5 * (1 - np.cos(np.pi * np.clip(x, 0.0, 1.0)))


class Signal:
    """Normal breathing (0.25 Hz, tidal amplitude 1 about 5 belt units) and what is added to it."""

    def __init__(self, seconds):
        self.t = np.arange(round(seconds * FS)) / FS
        self.x = np.sin(2 * np.pi * 0.25 * self.t)
        self.x += np.random.default_rng(0).normal(scale=0.005, size=self.t.size)

    def held(self, begin, level, hold=2.5, edge=0.4, release=0.5, residual=0.05):
        """Reach ``level`` within ``edge``, hold it with the breath held, release."""
        end = begin + edge + hold
        w = raised((self.t - begin) / edge) * (1 - raised((self.t - end) / release))
        self.x = (1 - w) * self.x + w * (level + residual * self.x)
        return self

    def add(self, shape):
        self.x = self.x + shape(self.t)
        return self

    @property
    def belt(self):
        return 5.0 + self.x


def decode(belt, chunk=32, **config):
    decoder = RespirationDecoder(RespirationConfig(**config))
    if decoder.voluntary is not None:
        decoder.voluntary.trace = []
    outs = []
    for start in range(0, belt.size, chunk):
        mask = np.arange(start, min(start + chunk, belt.size)) / FS < BASELINE_S
        outs.append(decoder.process(belt[start:start + chunk], mask))
        if decoder.baseline is None and (start + chunk) / FS >= BASELINE_S:
            decoder.finish_baseline()
    result = {name: np.concatenate([getattr(o, name) for o in outs]) for name in ('states', 'upper', 'lower')}
    result['quality'] = np.array([o.quality for o in outs])
    return decoder, result


def onsets(states, state):
    runs = np.flatnonzero(np.diff(np.concatenate(([0], (states == state).astype(int)))) == 1)
    return runs / FS


def reasons(decoder):
    return [name for _, name in decoder.voluntary.trace]


@pytest.mark.parametrize('level, state', [(2.0, STATE_FORWARD), (-2.0, STATE_BACKWARD), (4.0, STATE_FORWARD)])
def test_a_held_step_is_detected_within_the_latency_target(level, state):
    """Half depth (+-2 tidal amplitudes) and nominal depth, from each phase of a breath."""
    for begin in (24.0, 25.0, 26.0, 27.0):  # the breath's peak, mid-exhale, trough, mid-inhale
        _, out = decode(Signal(40.0).held(begin, level).belt)
        [onset] = onsets(out['states'], state)
        assert 0.3 < onset - begin <= 0.6, (begin, onset - begin)
        ended = onset + np.argmax(out['states'][round(onset * FS):] != state) / FS
        assert begin + 2.9 - 0.1 < ended <= begin + 2.9 + 0.3  # released at begin + 0.4 + 2.5 s
        assert len(onsets(out['states'], STATE_FORWARD)) + len(onsets(out['states'], STATE_BACKWARD)) == 1


def test_a_sigh_is_not_a_command_but_the_seed_formula_takes_it_for_one():
    """One breath to 4 tidal amplitudes (inspiration 2 s), not held: still rising long after it
    crosses the threshold."""
    def sigh(t):
        up, down = raised((t - 27.0) / 2.0), raised((t - 29.0) / 3.0)
        return 4.0 * up * (1 - down)

    belt = Signal(40.0).add(sigh).belt
    decoder, out = decode(belt)
    assert np.all(out['states'] == STATE_REST)
    assert '+ no plateau' in reasons(decoder)
    _, seed = decode(belt, criterion='seed')
    assert STATE_FORWARD in seed['states'][round(27 * FS):round(33 * FS)]


def test_a_tug_is_an_artifact_and_so_is_the_belt_springing_back():
    def tug(t):  # +3 tidal amplitudes within 30 ms, held 150 ms, back within 50 ms
        return 3.0 * raised((t - 30.0) / 0.03) * (1 - raised((t - 30.18) / 0.05))

    decoder, out = decode(Signal(40.0).add(tug).belt)
    assert np.all(out['states'] == STATE_REST)
    assert '+ artifact' in reasons(decoder) and decoder.voluntary.artifacts >= 1
    chunks = np.arange(out['quality'].size) * 32 / FS
    flagged = chunks[(out['quality'] & QUALITY_ARTIFACT) > 0]
    assert flagged.size and flagged.min() > 29.9 and flagged.max() < 30.6


@pytest.mark.parametrize('depth', [1.6, 2.0])
def test_a_deep_breath_at_the_usual_pace_is_rest(depth):
    """1.6 times deeper: it reaches its top at 2.5 A/s, slower than a step (3 A/s). Twice as
    deep (3.1 A/s at its fastest) it can pass for a step, and its rounded top for a plateau: it
    is seen not to be held within 0.15 s (1.3 cm of the XRA at full speed)."""
    def deep(t):  # the breath at 25-29 s deeper, fading in and out over its troughs
        envelope = raised((t - 24.5) / 1.0) * (1 - raised((t - 28.5) / 1.0))
        return (depth - 1.0) * envelope * np.sin(2 * np.pi * 0.25 * t)

    decoder, out = decode(Signal(40.0).add(deep).belt)
    if depth < 2.0:
        assert np.all(out['states'] == STATE_REST) and '+ active' not in reasons(decoder)
    else:
        assert np.count_nonzero(out['states'] != STATE_REST) / FS <= 0.15
        assert any(r.endswith('not held') for r in reasons(decoder))


def test_speech_inhalation_then_exhalation_is_rest():
    """A quick inhale to 2 tidal amplitudes, then a steady speech exhalation (1 A/s)."""
    def speech(t):
        inhale = (t >= 27.0) & (t < 27.4)
        fall = (t >= 27.4) & (t < 31.0)
        out = np.zeros(t.size)
        out[inhale] = -1.0 + 3.0 * raised((t[inhale] - 27.0) / 0.4)
        out[fall] = 2.0 - 1.0 * (t[fall] - 27.4)
        return out

    signal = Signal(40.0)
    window = (signal.t >= 27.0) & (signal.t < 31.0)
    signal.x[window] = 0.0
    _, out = decode(signal.add(speech).belt)
    # At most one block (62.5 ms) of FORWARD: it is seen not to be held within 0.3 s.
    assert np.count_nonzero(out['states'] == STATE_FORWARD) <= 32
    assert np.count_nonzero(out['states'] == STATE_BACKWARD) == 0


def test_after_a_held_deep_breath_no_exhale_reads_as_contraction_and_the_thresholds_stay():
    """Issue 15 item 1: the seed's window learns the held breath and exhales read as BACKWARD."""
    signal = Signal(70.0).held(25.0, 4.0, hold=6.0)
    # After the release a deeper exhale, below the lower threshold.
    signal.add(lambda t: -0.8 * raised((t - 31.9) / 0.6) * (1 - raised((t - 32.8) / 1.2)))
    _, out = decode(signal.belt)
    assert onsets(out['states'], STATE_FORWARD).size == 1
    assert STATE_BACKWARD not in out['states']
    before, after = round(24.0 * FS), round(40.0 * FS)
    assert abs(out['lower'][after] - out['lower'][before]) < 0.2  # tidal amplitudes
    assert abs(out['upper'][after] - out['upper'][before]) < 0.2
    _, seed = decode(signal.belt, criterion='seed')
    assert STATE_BACKWARD in seed['states'][round(32.5 * FS):round(52 * FS)]


def test_a_new_belt_level_is_learnt_after_the_maximum_hold():
    """The belt repositioned 3 tidal amplitudes higher for good: FORWARD at most max_hold, then
    the rest level follows it."""
    signal = Signal(90.0)
    signal.add(lambda t: 3.0 * raised((t - 25.0) / 0.4))
    _, out = decode(signal.belt, voluntary=VoluntaryConfig(max_hold_s=10.0))
    # Breathing goes on at the new level (no plateau): never FORWARD, and at most max_hold anyway.
    assert np.count_nonzero(out['states'] == STATE_FORWARD) / FS <= 10.0 + 0.1
    assert np.all(out['states'][round(60 * FS):] == STATE_REST)
    centre = 0.5 * (out['upper'][-1] + out['lower'][-1])
    assert centre == pytest.approx(5.0 + 3.0, abs=0.3)


def test_a_contraction_right_after_a_release_is_its_rebound_but_a_later_one_counts():
    signal = Signal(50.0).held(25.0, 3.0, hold=2.0)
    # The release lands below the lower threshold at once, then later a held contraction.
    signal.add(lambda t: -2.5 * raised((t - 27.9) / 0.5) * (1 - raised((t - 28.6) / 0.5)))
    signal.held(33.0, -2.0, hold=2.0)
    decoder, out = decode(signal.belt)
    backward = onsets(out['states'], STATE_BACKWARD)
    assert onsets(out['states'], STATE_FORWARD).size == 1 and backward.size == 1 and backward[0] > 33.0
    assert '- rebound' in reasons(decoder)


def test_neurokit_breathing_with_manoeuvres_a_sigh_and_a_tug():
    """On a breathing signal the project did not make (neurokit2's simulator)."""
    pytest.importorskip('neurokit2')
    from srl_bringup.subjects.breathing import BreathingSubject

    subject = BreathingSubject(110.0, seed=3)
    subject.held(45.0, 2.0, 2.5)
    subject.sigh(60.0, 4.0)
    subject.tug(75.0, 3.0)
    subject.held(90.0, -2.0, 2.5)
    session = subject.build(gain=200.0, offset=1500.0)  # belt units: scale and offset do not matter
    _, out = decode(session.belt)
    forward, backward = onsets(out['states'], STATE_FORWARD), onsets(out['states'], STATE_BACKWARD)
    assert forward.size == 1 and 45.0 < forward[0] <= 45.6
    assert backward.size == 1 and 90.0 < backward[0] <= 90.6
