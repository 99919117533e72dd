"""GazeBreathRunner on duck-typed messages: outputs, holds, refusals and the timer (no rclpy)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from gaze_breath_node.core.respiration import STATE_BACKWARD, STATE_FORWARD, STATE_REST
from gaze_breath_node.core.runner import ERROR, GazeBreathRunner
from gaze_breath_node.parameters import SPECS
from srl_common.conversions import MODE_POSITION, MODE_VELOCITY
from srl_common.parameters import resolve_parameters

FS = 512.0
PERIOD_NS = 1_953_125  # 1 / 512 s, exact in ns
T0_NS = 1_000_000_000_000
BASE = np.array([0.10, 0.0, 0.0])  # the default xra.base_position
BAND = np.array([math.cos(math.radians(9.0)), math.sin(math.radians(9.0)), 0.0])  # 9 deg left
TARGET = BASE + 0.2 * BAND


def stamp(ns):
    return SimpleNamespace(sec=ns // 10**9, nanosec=ns % 10**9)


def header(ns, frame='chest'):
    return SimpleNamespace(stamp=stamp(ns), frame_id=frame)


def point(p):
    return SimpleNamespace(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def block(first_ns, values, sequence, rate=FS, channels=1):
    data = np.asarray(values, dtype=float).reshape(-1)
    return SimpleNamespace(header=header(first_ns, 'belt'), sample_rate=rate, channel_count=channels,
                           sample_count=data.size // channels, sequence=sequence, channel_names=[], data=data)


def marker(ns, event, hmi='gaze_breath'):
    return SimpleNamespace(header=header(ns), hmi=hmi, phase='baseline', index=0, repetition=0, event=event)


def target_set(*targets, frame='chest'):
    return SimpleNamespace(header=header(T0_NS, frame), targets=[
        SimpleNamespace(id=i, position=point(p), radius=r) for i, p, r in targets])


def pose(position, ns=T0_NS, frame='chest'):
    return SimpleNamespace(header=header(ns, frame), pose=SimpleNamespace(position=point(position)))


def ray(ns, direction, origin=(0.0, 0.0, 0.4), confidence=1.0, frame='chest'):
    return SimpleNamespace(header=header(ns, frame), origin=point(origin), direction=point(direction),
                           confidence=confidence)


def runner(**overrides):
    return GazeBreathRunner(resolve_parameters(SPECS, 'gaze_breath_node', (), {
        'baseline.min_duration': 2.0, **overrides}))


class Belt:
    """Feeds consecutive 256-sample blocks to a runner, the node's clock at the newest sample."""

    def __init__(self, r, chunk=256):
        self.r, self.chunk, self.sample, self.sequence = r, chunk, 0, 0

    @property
    def next_ns(self):
        return T0_NS + self.sample * PERIOD_NS

    def send(self, values, now_ns=None, **kwargs):
        msg = block(self.next_ns, values, self.sequence, **kwargs)
        last_ns = self.next_ns + (len(values) - 1) * PERIOD_NS
        self.sequence += 1
        self.sample += len(values)
        if len(values):
            self.last = float(np.asarray(values)[-1])
        return self.r.belt(msg, last_ns if now_ns is None else now_ns)

    def tidal(self, seconds):
        t = (self.sample + np.arange(round(seconds * FS))) / FS
        return 5.0 + np.sin(2 * np.pi * 0.25 * t)

    def hold(self, level, seconds=0.5, edge=0.4):
        """A held manoeuvre: from the last value to ``level`` within ``edge`` s (raised cosine),
        with a residual ripple of 0.005 (a held chest is not an ADC rail)."""
        t = np.arange(round(seconds * FS)) / FS
        start = self.last - 0.005 * np.sin(2 * np.pi * 3.0 * self.sample / FS)
        ripple = 0.005 * np.sin(2 * np.pi * 3.0 * (self.sample + np.arange(t.size)) / FS)
        return start + (level - start) * 0.5 * (1 - np.cos(np.pi * np.clip(t / edge, 0.0, 1.0))) + ripple


def calibrate(belt, seconds=18.0):
    """A baseline phase whose END overtakes its last second of belt data, as live."""
    assert belt.r.phase(marker(T0_NS, 0), T0_NS).notes == ['baseline phase: breathe normally']
    signal = belt.tidal(seconds + 1.0)
    outs = []
    for start in range(0, round(seconds * FS), belt.chunk):
        if start == round((seconds - 1.0) * FS):
            assert belt.r.phase(marker(T0_NS + round(seconds * 1e9) - 1, 1), belt.next_ns).problems == []
        outs.append(belt.send(signal[start:start + belt.chunk]))
    outs.append(belt.send(belt.tidal(belt.chunk / FS)))
    return outs


def ready(r, **overrides):
    """Calibrated, target t1 selected (auto_target), end effector 5 cm out along the band."""
    belt = Belt(r)
    calibrate(belt)
    r.targets(target_set(('t1', TARGET, 0.05), ('t2', (0.2, -0.1, 0.0), 0.05)), belt.next_ns)
    r.selector.select('t1')
    r.end_effector(pose(BASE + 0.05 * BAND), belt.next_ns)
    return belt


def test_one_state_and_one_hold_per_block_stamped_with_the_newest_sample():
    r = runner()
    out = Belt(r).send(np.full(128, 5.0))
    newest = T0_NS + 127 * PERIOD_NS  # the stamp is the FIRST sample's time
    [state], [command] = out.states, out.commands
    assert (state.stamp_ns, state.frame_id, state.state) == (newest, 'belt', STATE_REST)
    assert not state.calibrated
    assert state.upper_threshold == state.lower_threshold == 0.0  # thresholds not ready yet
    assert command.stamp_ns == newest and command.source == 'gaze_breath' and command.frame_id == 'chest'
    assert command.dof_names == ('rotation', 'extension')
    assert command.dof_modes == (MODE_POSITION, MODE_VELOCITY)
    assert not command.valid and command.confidence == 0.0 and command.target is None
    assert command.values.tolist() == [0.5, 0.0]
    assert r.command_status == 'hold: no baseline recorded yet'
    assert out.refusal is None and out.selections == []


def test_baseline_from_the_markers_then_forward_and_backward():
    r = runner()
    belt = Belt(r)
    outs = calibrate(belt)
    notes = [n for o in outs for n in o.notes]
    # 18 s minus 0.2 s settling: 3 whole breaths at 15 /min, tidal amplitude 1 (the sine's).
    assert len(notes) == 1
    assert notes[0].startswith('baseline of 17.8 s: 3 breaths at 15.0 /min, tidal amplitude 1,')
    assert r.decoder.baseline.duration_s == pytest.approx(18.0 - 0.2, abs=2 / FS)
    assert all(o.resolved == [] for o in outs[:-1]) and outs[-1].resolved == ['baseline']
    # The block that completed the baseline was decoded without it; the next one has thresholds.
    assert not outs[-1].states[0].calibrated
    [state] = belt.send(belt.tidal(0.5)).states
    assert state.calibrated and state.upper_threshold > 5.0 and state.lower_threshold < 5.0
    states = [belt.send(belt.hold(8.0)).states[0].state, belt.send(belt.hold(8.0)).states[0].state]
    assert states == [STATE_REST, STATE_FORWARD]  # a plateau is needed: seen in the second block
    belt.send(belt.hold(5.0, 2.0))  # released, and a pause (a contraction at once is its rebound)
    states = [belt.send(belt.hold(2.0)).states[0].state, belt.send(belt.hold(2.0)).states[0].state]
    assert states == [STATE_REST, STATE_BACKWARD]


def test_too_short_a_baseline_is_refused_as_an_error():
    r = runner(**{'baseline.min_duration': 20.0})
    outs = calibrate(Belt(r))
    problems = [p for o in outs for p in o.problems]
    assert [(p.cause, p.level) for p in problems] == [('baseline', ERROR)]
    assert 'shorter than the required 20.0 s' in problems[0].message
    assert not r.decoder.calibrated and not outs[-1].commands[0].valid


def test_the_command_points_at_the_target_and_extends_by_the_breathing_state():
    r = runner()
    belt = ready(r)
    belt.send(belt.hold(8.0))
    r.end_effector(pose(BASE + 0.05 * BAND), belt.next_ns)  # fresh: 0.5 s blocks, input_timeout 0.5 s
    out = belt.send(belt.hold(8.0))
    [command] = out.commands
    assert out.states[0].state == STATE_FORWARD and command.valid and command.confidence == 1.0
    # 0.5 + 9 deg / 36 deg; FORWARD with 15 cm to go: full speed towards the target.
    assert command.values == pytest.approx([0.75, 1.0], abs=1e-12)
    assert command.target_id == 't1' and command.target.tolist() == TARGET.tolist()
    # 5 mm before the target, inside the 10 mm approach distance: half speed.
    r.end_effector(pose(TARGET - 0.005 * BAND), belt.next_ns)
    assert belt.send(belt.hold(8.0)).commands[0].values[1] == pytest.approx(0.5)
    # BACKWARD moves away from the target at full speed.
    belt.send(belt.hold(5.0, 2.0))
    belt.send(belt.hold(2.0))
    r.end_effector(pose(TARGET - 0.005 * BAND), belt.next_ns)
    assert belt.send(belt.hold(2.0)).commands[0].values[1] == -1.0
    assert r.command_status == 'valid'


def test_holds_without_a_target_or_a_fresh_end_effector():
    r = runner()
    belt = Belt(r)
    calibrate(belt)
    out = belt.send(belt.tidal(0.5))
    assert not out.commands[0].valid and r.command_status == 'hold: no target selected'
    r.targets(target_set(('t1', TARGET, 0.05)), belt.next_ns)
    r.selector.select('t1')
    out = belt.send(belt.tidal(0.5))
    assert not out.commands[0].valid and r.command_status == 'hold: no fresh end-effector pose'
    assert out.commands[0].target_id == 't1'  # a hold still names the selection
    r.end_effector(pose(BASE), belt.next_ns)
    assert belt.send(belt.tidal(0.5)).commands[0].valid
    # The pose is 0.5 s (input_timeout) old at the block's newest sample: still fresh; 1 ns more: stale.
    received = belt.next_ns
    r.end_effector(pose(BASE), received)
    assert belt.send(belt.tidal(0.5), now_ns=received + 500_000_000).commands[0].valid
    assert not belt.send(belt.tidal(0.5), now_ns=received + 500_000_001).commands[0].valid
    # Without command.require_end_effector the end effector is assumed between base and target.
    r2 = runner(**{'command.require_end_effector': False, 'auto_target': True})
    belt2 = Belt(r2)
    calibrate(belt2)
    r2.targets(target_set(('t1', TARGET, 0.05)), belt2.next_ns)
    assert belt2.send(belt2.tidal(0.5)).commands[0].valid


@pytest.mark.parametrize('make, cause', [
    (lambda belt: block(belt.next_ns, [5.0, np.nan] * 64, belt.sequence), 'non_finite'),
    (lambda belt: block(belt.next_ns, np.full(128, 5.0), belt.sequence, rate=500.0), 'sample_rate'),
    (lambda belt: block(belt.next_ns, np.full(128, 5.0), belt.sequence, channels=2), 'channel_count'),
    (lambda belt: block(T0_NS, np.full(128, 5.0), belt.sequence), 'time_backwards'),
    (lambda belt: block(belt.next_ns, [], belt.sequence), 'empty'),
])
def test_bad_belt_blocks_are_refused_without_output(make, cause):
    r = runner()
    belt = Belt(r)
    belt.send(np.full(128, 5.0))
    out = r.belt(make(belt), belt.next_ns)
    assert out.refusal is not None and out.refusal.cause == cause and out.refusal_key == f'belt.{cause}'
    assert [p.cause for p in out.problems] == [f'belt.{cause}']
    assert 'belt block dropped' in out.problems[0].message
    assert out.states == out.commands == [] and r.blocks_processed == 1
    # The stream continues: the next good block is used (the refused one was not lost).
    out = r.belt(block(belt.next_ns, np.full(128, 5.0), belt.sequence + 1), belt.next_ns)
    assert out.refusal is None and len(out.states) == 1 and out.problems == []


def test_a_sequence_gap_is_reported_as_lost_blocks():
    r = runner()
    belt = Belt(r)
    belt.send(np.full(128, 5.0))
    belt.sequence += 3
    out = belt.send(np.full(128, 5.0))
    assert [p.cause for p in out.problems] == ['belt.dropped'] and r.stream.lost_blocks == 3
    assert len(out.states) == 1


def test_a_late_block_is_reported():
    r = runner()
    belt = Belt(r)
    out = belt.send(np.full(128, 5.0), now_ns=T0_NS + 127 * PERIOD_NS + 500_000_001)
    assert [p.cause for p in out.problems] == ['belt.late'] and r.late_blocks == 1 and out.commands


def test_dwell_selection_events():
    r = runner()
    r.targets(target_set(('t1', TARGET, 0.05), ('t2', (0.2, -0.1, 0.0), 0.05)), T0_NS)
    eye = np.array([0.0, 0.0, 0.4])
    events = []
    for k in range(30):  # 50 Hz for 0.58 s on t1
        out = r.gaze(ray(T0_NS + k * 20_000_000, TARGET - eye), 0)
        events += [(k, s.candidate_id, round(s.dwell_time, 9), s.target.id if s.target else None)
                   for s in out.selections]
    # A candidate appears (dwell 0), then the selection after 0.5 s (sample 25).
    assert events == [(0, 't1', 0.0, None), (25, 't1', 0.5, 't1')]
    out = r.gaze(ray(T0_NS + 30 * 20_000_000, (1.0, 0.0, 5.0)), 0)  # looks away: the selection stays
    [s] = out.selections
    assert (s.candidate_id, s.dwell_time, s.target.id, s.frame_id) == ('', 0.0, 't1', 'chest')
    assert r.gaze(ray(T0_NS + 31 * 20_000_000, (1.0, 0.0, 5.0)), 0).selections == []  # no change
    assert r.gaze_samples == 32
    out = r.clear(T0_NS)
    assert out.notes == ['selection cleared by the operator'] and out.selections[0].target is None


@pytest.mark.parametrize('msg, cause', [
    (ray(T0_NS, (np.nan, 0.0, 1.0)), 'gaze.non_finite'),
    (ray(T0_NS, (1.0, 0.0, 0.0), confidence=float('nan')), 'gaze.non_finite'),
    (ray(T0_NS, (0.0, 0.0, 0.0)), 'gaze.zero_direction'),
    (ray(T0_NS, (1.0, 0.0, 0.0), frame='world'), 'gaze.frame'),
])
def test_bad_gaze_rays_are_refused(msg, cause):
    r = runner()
    out = r.gaze(msg, T0_NS)
    assert out.refusal_key == cause and out.selections == [] and [p.cause for p in out.problems] == [cause]
    assert r.gaze_samples == 0


def test_gaze_time_going_backwards_is_refused():
    r = runner()
    r.gaze(ray(T0_NS + 10, (1.0, 0.0, 0.0)), 0)
    assert r.gaze(ray(T0_NS, (1.0, 0.0, 0.0)), 0).refusal_key == 'gaze.time_backwards'


Y2038_NS = 2_145_916_800 * 10**9  # 2038-01-01: the tracker's clock glitches
EYE = np.array([0.0, 0.0, 0.4])  # ray()'s default origin


def test_gaze_rays_stamped_2038_never_lock_the_selection_and_a_far_jump_back_restarts_the_dwell():
    r = runner()
    r.targets(target_set(('t1', TARGET, 0.05), ('t2', (0.2, -0.1, 0.0), 0.05)), T0_NS)
    r.gaze(ray(T0_NS, TARGET - EYE), T0_NS)
    for k in range(5):  # refused: the dwell timer and the stream are untouched
        out = r.gaze(ray(Y2038_NS + k, TARGET - EYE), T0_NS + k)
        assert out.refusal_key == 'gaze.time_future' and 'ahead of the node clock' in str(out.refusal)
    # The next rays in time are used at once: t1 is selected after the 0.5 s dwell from T0.
    selected = [r.gaze(ray(T0_NS + k * 20_000_000, TARGET - EYE), T0_NS + k * 20_000_000).refusal
                for k in range(1, 26)]
    assert selected == [None] * 25 and r.selector.selected.id == 't1'
    # Within time_jump_tolerance (1 s) back: out of order, refused; the stream goes on.
    now = T0_NS + 600_000_000
    assert r.gaze(ray(now - 900_000_000, TARGET - EYE), now).refusal_key == 'gaze.time_backwards'
    # 9.4 s before the clock, 9.9 s before the last ray (a restarted tracker): used, warned once,
    # the dwell timer restarts on t2 and the selection moves only after a full dwell in the new
    # time base.
    t2 = np.array([0.2, -0.1, 0.0]) - EYE
    jump = r.gaze(ray(now - 10 * 10**9, t2), now)
    assert jump.refusal is None and [p.cause for p in jump.problems] == ['gaze.time_jump']
    assert 'jumped back by 9.900 s' in jump.problems[0].message and r.selector.selected.id == 't1'
    for k in range(1, 26):
        r.gaze(ray(now - 10 * 10**9 + k * 20_000_000, t2), now + k * 20_000_000)
    assert r.selector.selected.id == 't2'


def test_a_selection_caused_by_a_message_stamped_past_2038_is_stamped_with_the_node_clock():
    r = runner(auto_target=True)
    glitch = SimpleNamespace(sec=2**31 - 1, nanosec=2**32 - 1)  # sec + nanosec / 1e9 fits no Time
    targets = target_set(('t1', TARGET, 0.05))
    targets.header.stamp = glitch
    [selection] = r.targets(targets, T0_NS).selections
    assert selection.stamp_ns == T0_NS and selection.target.id == 't1'
    ur = SimpleNamespace(header=SimpleNamespace(stamp=glitch, frame_id='chest'), point=point(TARGET))
    assert r.ur_target(ur, T0_NS + 5).selections[0].stamp_ns == T0_NS + 5
    # Within time_jump_tolerance (1 s) ahead, or before the clock: the message's own stamp.
    targets.header.stamp = stamp(T0_NS + 999_999_999)
    assert r.targets(targets, T0_NS).selections[0].stamp_ns == T0_NS + 999_999_999
    targets.header.stamp = stamp(5)
    assert r.targets(targets, T0_NS).selections[0].stamp_ns == 5


@pytest.mark.parametrize('msg, cause', [
    (target_set(('a', (0.2, 0.0, 0.0), 0.05), ('a', (0.3, 0.0, 0.0), 0.05)), 'targets.target_ids'),
    (target_set(('a', (0.2, 0.0, 0.0), 0.0)), 'targets.radius'),
    (target_set(('a', (np.nan, 0.0, 0.0), 0.05)), 'targets.non_finite'),
    (target_set(('a', (0.2, 0.0, 0.0), 0.05), frame='world'), 'targets.frame'),
])
def test_bad_target_sets_are_refused_and_the_old_set_kept(msg, cause):
    r = runner(**{'targets.ids': ['p'], 'targets.positions': [0.2, 0.1, 0.0], 'targets.radii': [0.05]})
    out = r.targets(msg, T0_NS)
    assert out.refusal_key == cause and out.selections == []
    assert [t.id for t in r.selector.targets] == ['p']


def test_a_good_target_set_replaces_the_selection_and_is_announced():
    r = runner()
    r.targets(target_set(('t1', TARGET, 0.05)), T0_NS)
    r.selector.select('t1')
    out = r.targets(target_set(('t2', (0.2, -0.1, 0.0), 0.05)), T0_NS)
    [s] = out.selections
    assert s.target is None and s.stamp_ns == T0_NS and out.resolved == ['targets.target_ids']


@pytest.mark.parametrize('msg, cause', [
    (pose((np.nan, 0.0, 0.0)), 'end_effector.non_finite'),
    (pose((0.1, 0.0, 0.0), frame='world'), 'end_effector.frame'),
])
def test_bad_end_effector_poses_are_refused(msg, cause):
    r = runner()
    out = r.end_effector(msg, T0_NS)
    assert out.refusal_key == cause and r.end_effector_position is None


def test_unmatched_phase_markers_are_refused():
    r = runner()
    out = r.phase(marker(T0_NS, 1), T0_NS)  # END without BEGIN
    assert out.refusal_key == 'calibration.phase'
    assert r.phase(marker(T0_NS, 0, hmi='emg'), T0_NS).refusal is None  # another HMI's marker


def test_auto_target_selects_the_first_target_and_then_the_ur_trials():
    r = runner(auto_target=True)
    r.targets(target_set(('t1', TARGET, 0.05), ('t2', (0.2, -0.1, 0.0), 0.05)), T0_NS)
    assert r.selector.selected.id == 't1'
    trial = SimpleNamespace(header=header(T0_NS + 5), point=point((0.21, -0.1, 0.0)))
    [s] = r.ur_target(trial, T0_NS).selections
    assert s.target.id == 't2' and s.stamp_ns == T0_NS + 5
    nowhere = SimpleNamespace(header=header(T0_NS), point=point((1.0, 1.0, 1.0)))
    out = r.ur_target(nowhere, T0_NS)
    assert out.refusal_key == 'ur_target.unknown_target' and r.selector.selected.id == 't2'


def test_the_timer_holds_while_the_belt_is_stale_and_reports_it_once():
    r = runner()
    out = r.tick(T0_NS)  # no belt yet: a hold stamped with the node's clock, nothing to report
    assert [(c.stamp_ns, c.valid) for c in out.commands] == [(T0_NS, False)] and out.problems == []
    assert r.command_status == 'hold: belt input stale'
    belt = Belt(r)
    belt.send(np.full(128, 5.0), now_ns=T0_NS)
    assert r.tick(T0_NS + 500_000_000).commands == []  # within input_timeout
    out = r.tick(T0_NS + 500_000_001)
    assert [p.cause for p in out.problems] == ['belt.stale']
    assert out.commands[0].stamp_ns == T0_NS + 500_000_001
    out = r.tick(T0_NS + 600_000_000)
    assert out.problems == [] and len(out.commands) == 1
    assert belt.send(np.full(128, 5.0), now_ns=T0_NS + 700_000_000).resolved == ['belt.stale']


def test_a_stale_end_effector_is_reported_once_and_a_new_timeout_applies_at_once():
    r = runner()
    r.end_effector(pose(BASE), T0_NS)
    assert r.tick(T0_NS + 500_000_000).problems == []
    assert [p.cause for p in r.tick(T0_NS + 500_000_001).problems] == ['end_effector.stale']
    assert r.tick(T0_NS + 600_000_000).problems == []
    assert r.end_effector(pose(BASE), T0_NS + 700_000_000).resolved == ['end_effector.stale']
    r.params.input_timeout = 2.0
    r.apply_parameters()
    assert r.tick(T0_NS + 2_700_000_000).problems == []
    assert r.belt_monitor.timeout_ns == r.end_effector_monitor.timeout_ns == 2_000_000_000


def test_bad_parameters_are_refused_with_their_names():
    with pytest.raises(ValueError, match=r'targets\.positions needs 3 values'):
        runner(**{'targets.ids': ['a'], 'targets.positions': [0.1, 0.2], 'targets.radii': [0.05]})
    with pytest.raises(ValueError, match='window'):
        runner(**{'thresholds.window': 0.1, 'thresholds.update_period': 0.5})
    with pytest.raises(ValueError, match='base_position'):
        runner(**{'xra.base_position': [0.1, 0.0]})


def test_breathing_rate_depth_and_quality_are_published():
    r = runner()
    belt = Belt(r)
    calibrate(belt)
    states = [belt.send(belt.tidal(0.5)).states[0] for _ in range(12)]
    # The 0.25 Hz sine of amplitude 1: 15 breaths/min, tidal amplitude 1, good quality.
    assert states[-1].breathing_rate == pytest.approx(15.0, abs=0.05)
    assert states[-1].tidal_amplitude == pytest.approx(1.0, abs=0.01)
    assert {s.quality for s in states} == {0}
    status = r.status()
    assert status['criterion'] == 'voluntary' and status['quality'] == 'good'
    assert status['breathing_rate_per_min'] == '15.0' and status['baseline'].startswith('baseline of 17.8 s')


def test_a_clipped_belt_is_reported_while_it_lasts_and_a_flat_one_too():
    r = runner()
    belt = Belt(r)
    calibrate(belt)
    problems, resolved, flags = [], [], []
    for _ in range(30):  # 15 s of deeper breathing against the ADC rails (beyond the baseline's range)
        out = belt.send(np.clip(5.0 + 2.5 * (belt.tidal(0.5) - 5.0), 3.5, 6.5))
        problems += [p.cause for p in out.problems]
        flags.append(out.states[0].quality)
    assert 'belt.clipped' in problems and flags[-1] & 1
    assert 'clipped' in r.status()['quality'] and float(r.status()['clipped_share']) > 0.02
    for _ in range(30):  # the belt comes off: flat, and the clipping ages out of the window
        out = belt.send(np.full(256, 3.0) + 1e-4 * np.arange(256) / 256)
        problems += [p.cause for p in out.problems]
        resolved += out.resolved
    assert 'belt.flat' in problems and 'belt.clipped' in resolved
    assert out.states[0].quality & 4 and 'flat' in r.status()['quality']


def test_one_stray_block_is_refused_and_the_stream_goes_on():
    r = runner()
    belt = Belt(r)
    belt.send(belt.tidal(0.5))
    stray_ns = belt.next_ns + 60 * 10**9  # one block from a clock 60 s ahead (the node's clock too)
    out = r.belt(block(stray_ns, belt.tidal(0.5), belt.sequence), stray_ns)
    assert out.refusal_key == 'belt.time_jump' and 'more than 10 s' in str(out.refusal)
    out = belt.send(belt.tidal(0.5))  # continues the old time base: no reset
    assert out.refusal is None and r.stream.resets == 0
    # A gap within the tolerance (blocks lost, a paused sensor) is no jump.
    belt.sample += round(9.0 * FS)
    assert belt.send(belt.tidal(0.5)).refusal is None and r.stream.resets == 0


def test_the_gaze_cannot_change_the_selection_while_the_arm_moves():
    """Issue 15 item 9; gaze.lock_while_moving false restores the old behaviour."""
    for locked in (True, False):
        r = runner(**{'gaze.lock_while_moving': locked})
        belt = ready(r)
        eye = np.array([0.0, 0.0, 0.4])
        other = np.array([0.2, -0.1, 0.0])
        belt.send(belt.hold(8.0))
        r.end_effector(pose(BASE + 0.05 * BAND), belt.next_ns)
        assert belt.send(belt.hold(8.0)).commands[0].values[1] == 1.0  # moving towards t1
        start = belt.next_ns
        for k in range(40):  # 0.8 s on t2 mid-movement
            r.gaze(ray(start + k * 20_000_000, other - eye), start)
        assert r.selector.selected.id == ('t1' if locked else 't2')
        if locked:  # released and at rest: the dwell on t2 completes with the next gaze sample
            belt.send(belt.hold(5.0))
            r.end_effector(pose(BASE + 0.05 * BAND), belt.next_ns)
            assert belt.send(belt.tidal(0.5)).commands[0].values[1] == 0.0
            r.gaze(ray(start + 40 * 20_000_000, other - eye), start)
            assert r.selector.selected.id == 't2'


def test_auto_target_follows_the_ur_target_across_new_target_sets():
    """Issue 15 item 8: a target set published again (latched, a new subscriber) must not undo
    the trial's target."""
    r = runner(auto_target=True)
    both = target_set(('t1', TARGET, 0.05), ('t2', (0.2, -0.1, 0.0), 0.05))
    r.targets(both, T0_NS)
    assert r.selector.selected.id == 't1'  # no trial yet: the first target
    r.ur_target(SimpleNamespace(header=header(T0_NS + 5), point=point((0.2, -0.1, 0.0))), T0_NS)
    r.targets(both, T0_NS + 10)
    assert r.selector.selected.id == 't2'
    r.targets(target_set(('t3', (0.3, 0.1, 0.0), 0.05), ('t1', TARGET, 0.05)), T0_NS + 20)
    assert r.selector.selected.id == 't3'  # t2 gone, nothing selected: the first of the new set


Y2038_NS = 2_145_916_800 * 10**9  # 2038-01-01


def test_five_belt_blocks_stamped_2038_are_dropped_and_later_blocks_decode_again():
    r = runner()
    belt = Belt(r)
    calibrate(belt)
    for k in range(5):  # the belt's clock glitches for five blocks; the node clock does not
        out = r.belt(block(Y2038_NS + k * 10**9, belt.tidal(0.5), 100 + k), belt.next_ns)
        assert out.refusal.cause == 'time_future' and 'ahead of the node clock' in str(out.refusal)
        assert not out.states and all(not c.valid for c in out.commands)
    after = [belt.send(belt.tidal(0.5)) for _ in range(3)]
    assert all(o.refusal is None and len(o.states) == 1 for o in after)
    assert after[-1].states[0].stamp_ns == belt.next_ns - PERIOD_NS  # decoded, with its own stamps


def test_a_belt_restarted_far_back_in_time_restarts_the_stream_with_one_warning():
    r = runner()
    belt = Belt(r)
    calibrate(belt)
    near = r.belt(block(belt.next_ns - 10**8, belt.tidal(0.5), belt.sequence), belt.next_ns)
    assert near.refusal.cause == 'time_backwards'  # 0.1 s back: out of order, dropped
    belt.sample -= round(30 * FS)  # the recording restarted 30 s earlier
    out = belt.send(belt.tidal(0.5), now_ns=belt.next_ns)
    assert out.refusal is None and len(out.states) == 1
    assert [p.cause for p in out.problems if p.cause == 'belt.time_jump'] == ['belt.time_jump']
    assert belt.send(belt.tidal(0.5)).refusal is None
