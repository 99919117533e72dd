"""The decoder's fast paths equal, bit for bit, the references kept verbatim below: the voluntary
criterion's per-sample state machine, compiled (``VoluntaryCriterion.classify`` through
``core.voluntary_kernel``, against the Python loop as it was on numpy arrays, with its event
methods), compared over held steps, sighs, tugs, deep breaths, drifts, noise and several
chunk sizes, on every output and on the criterion's whole state (events, rejections, activations);
the runner's end-effector pose check on floats; the gaze ray's distances."""

from types import SimpleNamespace

import numpy as np
import pytest
from numpy.lib.stride_tricks import sliding_window_view

from gaze_breath_node.core import voluntary, voluntary_kernel
from gaze_breath_node.core.belt_quality import (
    QUALITY_CLIPPED,
    QUALITY_FLAT,
    QUALITY_SATURATED,
    BeltQuality,
    QualityConfig,
)
from gaze_breath_node.core.breath_tracker import BreathTracker
from gaze_breath_node.core.gaze_selection import GazeSelector, Target, ray_distances
from gaze_breath_node.core.respiration import RespirationConfig, RespirationDecoder
from gaze_breath_node.core.runner import GazeBreathRunner, InvalidMessage, Outputs
from gaze_breath_node.core.voluntary import (
    ACTIVE,
    CANDIDATE,
    HOLD_DROP,
    HOLD_SPEED,
    IDLE,
    REARM,
    REJECTED,
    STATE_BACKWARD,
    STATE_FORWARD,
    VoluntaryCriterion,
)
from gaze_breath_node.parameters import SPECS
from srl_common.conversions import stamp_to_nanoseconds
from srl_common.parameters import resolve_parameters

FS = 512.0
BASELINE_S = 20.0


class ReferenceCriterion(VoluntaryCriterion):
    """``classify`` as it was (numpy arrays indexed sample by sample)."""

    def classify(self, filtered: np.ndarray, smooth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States and frozen mask of one segment (filtered samples and their ``smooth``), with
        the thresholds of its start."""
        size = filtered.size
        extended = np.concatenate((self._smooth_tail, smooth))
        lagged = np.concatenate((self._filtered_tail, filtered))
        self._smooth_tail = extended[-self._smooth_tail.size:]
        self._filtered_tail = lagged[-self._slew_lag:]
        states = np.zeros(size, dtype=np.uint8)
        frozen = np.zeros(size, dtype=bool)
        self.artifact_seen = self.artifact
        start = self.samples_seen
        self.samples_seen += size
        if not self.ready:
            return states, frozen
        tidal, c = self.tidal_amplitude, self.config
        upper, lower = self.upper, self.lower
        too_fast = np.abs(filtered - lagged[:size]) * (self.fs / self._slew_lag) > c.slew_limit * tidal
        if self.phase == IDLE and not (smooth.max() > upper or smooth.min() < lower):
            # Rest breathing (most segments): only the slew memory and the refractory period.
            if too_fast.any():
                self._last_fast = start + int(np.flatnonzero(too_fast)[-1])
            if self._refractory_until > start:
                frozen[:] = start + np.arange(size) < self._refractory_until
            return states, frozen
        index = start + np.arange(size)
        last_fast = np.maximum.accumulate(np.where(too_fast, index, self._last_fast))
        self._last_fast = int(last_fast[-1])
        fast = index - last_fast <= self._holdoff_n
        windows = sliding_window_view(extended[-(size + self._plateau_n - 1):], self._plateau_n)
        flat = windows.max(axis=1) - windows.min(axis=1) <= c.plateau_band * tidal  # NaN: not flat
        lag, quick = self._step_lag, self._quick_n
        speeds = (extended[lag:] - extended[:-lag]) * (self.fs / lag)
        speed = speeds[-size:]
        # Only the way out counts: moving away from the centre on its far side (the release
        # of an expansion falls fast too, but above the centre).
        side = extended[lag:][-(size + quick - 1):] - self.centre
        recent = speeds[-(size + quick - 1):]
        rising = sliding_window_view(np.where(side > 0, recent, -np.inf), quick).max(axis=1)
        falling = sliding_window_view(np.where(side < 0, recent, np.inf), quick).min(axis=1)
        step = c.step_speed * tidal
        release_up = self.centre + c.release * (upper - self.centre)
        release_down = self.centre - c.release * (self.centre - lower)
        for i in range(size):
            value, k = smooth[i], start + i
            self._k = k
            reached = rising[i] if self.direction > 0 else -falling[i]
            if self.phase == IDLE:
                self.direction = 1 if value > upper else -1 if value < lower else 0
                if self.direction:
                    self._excursion, self._was_active = k, False
                    reached = rising[i] if self.direction > 0 else -falling[i]
                    self._arm(k, bool(fast[i]), reached)
                    if self._ended[0] == -self.direction and k - self._ended[1] <= self._rebound_n:
                        self._reject('rebound')
            elif self.phase == CANDIDATE:
                beyond = value > upper if self.direction > 0 else value < lower
                self._fastest = max(self._fastest, reached)
                moving = self.direction * speed[i]
                if moving < 0.5 * step:
                    self._calm = True
                elif self._calm and moving >= REARM * step:
                    # A new step from a pause of the excursion (a breath's top): its own clock.
                    self._crossing, self._calm, self._fastest = k, False, max(self._fastest, step)
                if not beyond:
                    self._end(k)
                elif fast[i]:
                    self._reject('artifact', artifact=True)
                elif flat[i] or k - self._crossing > self._settle_n:
                    if self._fastest < step:
                        # Reached slowly: a deep breath or a drift, which the rest level follows.
                        self._reject('slow')
                        self._learn = True
                    elif not flat[i]:
                        self._reject('no plateau')
                    else:
                        self.phase, self._was_active = ACTIVE, True
                        self._activated, self._activation_level = k, value
                        self.activations += 1
                        self._note('active')
            else:
                inside = value < release_up if self.direction > 0 else value > release_down
                beyond = value > upper if self.direction > 0 else value < lower
                if inside:
                    self._end(k)
                elif self.phase == ACTIVE and -self.direction * speed[i] >= step:
                    # On its way back as fast as a step: released; REST (frozen) until back inside.
                    self.phase = REJECTED
                    self._note('released')
                elif self.phase == ACTIVE:
                    if k - self._activated <= self._confirm_n and (
                            self.direction * (value - self._activation_level) < -HOLD_DROP * tidal
                            or self.direction * speed[i] < -HOLD_SPEED * tidal):
                        self._reject('not held')
                    elif k - self._excursion > self._max_hold_n:
                        self._reject('held too long')  # a new belt level: learnt below
                elif not self.artifact:
                    # A new deliberate step on top of a rejected excursion (a breath's top): the
                    # excursion first stops rising, then moves fast again (a sigh never stops).
                    moving = self.direction * speed[i]
                    if moving < 0.5 * step:
                        self._calm = True
                    elif beyond and self._calm and moving >= REARM * step and not fast[i]:
                        self._arm(k, False, step)
            if self.phase == ACTIVE:
                states[i] = STATE_FORWARD if self.direction > 0 else STATE_BACKWARD
            # A candidate is not frozen yet: most are the tops of deep breaths, rejected as slow.
            frozen[i] = ((self.phase in (ACTIVE, REJECTED) and not self._learn
                          and k - self._excursion <= self._max_hold_n) or k < self._refractory_until)
        return states, frozen

    def _arm(self, k: int, fast: bool, reached: float) -> None:
        """An excursion begins (or a new step on a rejected one): a candidate, ``reached`` its
        fastest way out so far."""
        self._crossing, self.phase, self._learn, self._calm = k, CANDIDATE, False, False
        self._fastest = reached
        self._note('candidate')
        if fast:
            self._reject('artifact', artifact=True)

    def _reject(self, reason: str, artifact: bool = False) -> None:
        self.phase = REJECTED
        self.rejections[reason] = self.rejections.get(reason, 0) + 1
        self._note(reason)
        if artifact:
            self.artifact = self.artifact_seen = True
            self.artifacts += 1

    def _note(self, event: str) -> None:
        if self.trace is not None:
            self.trace.append((self._k, f'{"+" if self.direction > 0 else "-"} {event}'))

    def _end(self, k: int) -> None:
        self._note('end')
        if self._was_active:
            self._ended = (self.direction, k)
        if self.phase == ACTIVE:
            self._refractory_until = k + self._refractory_n
        self.phase, self.artifact, self._learn = IDLE, False, False


class ReferenceTracker(BreathTracker):
    """``process`` and ``_account`` as they were (numpy per chunk)."""

    def process(self, filtered, centre, frozen):
        if not np.isfinite(self.hysteresis):
            self.samples_seen += filtered.size
            return
        offset = filtered - centre
        low, high = offset < -self.hysteresis, offset > self.hysteresis
        events = np.flatnonzero(low | high)
        begin = 0
        if events.size:
            above = high[events]
            # A breath starts at the first sample above after one below (carried across chunks).
            previous = np.concatenate(([not self._armed], above[:-1]))
            for index in events[above & ~previous]:
                self._account(filtered[begin:index], frozen[begin:index])
                begin = int(index)
                self._cross(self.samples_seen + begin)
            self._armed = not bool(above[-1])
        self._account(filtered[begin:], frozen[begin:])
        self.samples_seen += filtered.size

    def _account(self, filtered, frozen):
        if filtered.size:
            self._peak = max(self._peak, float(filtered.max()))
            self._trough = min(self._trough, float(filtered.min()))
            self._clean &= not bool(frozen.any())


TRACKER_STATE = ('_periods', '_amplitudes', '_troughs', '_depths', '_armed', '_start', '_peak', '_trough',
                 '_clean', '_last_breath', 'samples_seen', 'breaths', 'rate_per_min', 'tidal_amplitude',
                 'recent_depth', 'end_expiratory_level')


def tracker_state(tracker):
    """The tracker's state and outputs; NaN as None (== compares them; signed zeros compare equal:
    a chunk extreme's sign of zero reaches no output)."""
    return [[None if isinstance(v, float) and np.isnan(v) else v for v in value] if hasattr(value, 'maxlen')
            else None if isinstance(value, float) and np.isnan(value) else value
            for value in (getattr(tracker, name) for name in TRACKER_STATE)]


def raised(x):
    return 0.5 * (1 - np.cos(np.pi * np.clip(x, 0.0, 1.0)))


def session(seed):
    """Breathing with held steps both ways, a sigh, a tug, a deep breath, speech-like wobble,
    a drift and noise, varied by ``seed``: every branch of the loop is taken."""
    rng = np.random.default_rng(seed)
    t = np.arange(round(80.0 * FS)) / FS
    noise = rng.normal(scale=rng.uniform(0.002, 0.05), size=t.size)
    x = np.sin(2 * np.pi * rng.uniform(0.2, 0.3) * t) + noise
    for begin, level in [(25.0, 2.0), (33.0, -1.8), (41.0, 2.4), (44.5, -2.0), (60.0, 1.7), (70.0, 3.0)]:
        begin += rng.uniform(-0.5, 0.5)
        edge, hold = rng.uniform(0.15, 1.5), rng.uniform(0.3, 16.0 if level == 3.0 else 3.0)
        w = raised((t - begin) / edge) * (1 - raised((t - begin - edge - hold) / rng.uniform(0.1, 0.8)))
        x = (1 - w) * x + w * level
    x += 1.8 * np.exp(-0.5 * ((t - 37.0) / 0.4) ** 2)                       # a sigh
    x += 3.0 * ((t > 50.0) & (t < 50.15))                                    # a tug
    x += 2.2 * np.sin(np.pi * np.clip((t - 54.0) / 4.0, 0, 1)) ** 2          # a deep breath
    x += 0.4 * np.sin(2 * np.pi * 3.0 * t) * ((t > 57.0) & (t < 59.0))        # speech
    x += rng.uniform(-0.02, 0.02) * np.clip(t - 62.0, 0, None)              # a drift
    return 5.0 + x


def decode(decoder, belt, chunk, resets=()):
    decoder.voluntary.trace = []
    outs = []
    for start in range(0, belt.size, chunk):
        if any(start <= round(t * FS) < start + chunk for t in resets):
            decoder.reset_stream()  # the tails are NaN again mid-stream (a time jump)
        mask = np.arange(start, min(start + chunk, belt.size)) / FS < BASELINE_S
        outs.append(decoder.process(belt[start:start + chunk], mask))
        if decoder.baseline is None and (start + chunk) / FS >= BASELINE_S:
            decoder.finish_baseline()
    return outs


RESETS = (25.3, 34.0, 50.1)  # s: mid-manoeuvre and mid-sigh


@pytest.mark.parametrize(('chunk', 'resets'), [(1, ()), (32, ()), (77, ()), (512, ()), (32, RESETS)])
@pytest.mark.parametrize('seed', range(4))
def test_classify_equals_the_reference_loop(seed, chunk, resets, monkeypatch):
    belt = session(seed)[:round(60.0 * FS)] if chunk == 1 else session(seed)
    fast = RespirationDecoder(RespirationConfig(require_baseline=seed != 3))
    with monkeypatch.context() as patch:
        patch.setattr(voluntary, 'VoluntaryCriterion', ReferenceCriterion)
        import gaze_breath_node.core.respiration as respiration
        patch.setattr(respiration, 'VoluntaryCriterion', ReferenceCriterion)
        patch.setattr(respiration, 'BreathTracker', ReferenceTracker)
        reference = RespirationDecoder(RespirationConfig(require_baseline=seed != 3))
    assert type(reference.voluntary) is ReferenceCriterion and type(fast.voluntary) is VoluntaryCriterion
    assert type(reference.tracker) is ReferenceTracker and type(fast.tracker) is BreathTracker
    got, expected = decode(fast, belt, chunk, resets), decode(reference, belt, chunk, resets)
    for a, b in zip(got, expected, strict=True):
        for name in ('filtered', 'upper', 'lower', 'states'):
            assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True)
        assert (a.quality, a.breathing_rate, a.tidal_amplitude) == (
            b.quality, b.breathing_rate, b.tidal_amplitude)
    f, r = fast.voluntary, reference.voluntary
    assert f.trace == r.trace and f.rejections == r.rejections
    state = ('activations', 'artifacts', 'phase', 'direction', 'artifact', 'artifact_seen', '_excursion',
             '_crossing', '_learn', '_calm', '_fastest', '_was_active', '_activated', '_activation_level',
             '_ended', '_refractory_until', '_last_fast', '_k', 'samples_seen')
    assert [getattr(f, name) for name in state] == [getattr(r, name) for name in state]
    # Counters, phases, flags and samples are Python ints and bools, as the loop kept them (the
    # reference holds numpy scalars for its float state).
    exact = [name for name in state if name not in ('_fastest', '_activation_level')]
    assert [type(getattr(f, name)) for name in exact] == [type(getattr(r, name)) for name in exact]
    assert tracker_state(fast.tracker) == tracker_state(reference.tracker)
    # The signals exercise the loop: steps detected and excursions rejected for several reasons;
    # breaths cut.
    assert f.activations >= 2 and len(f.rejections) >= 2 and fast.tracker.breaths >= 3


@pytest.mark.parametrize('chunk', [1, 32, 77])
def test_tracker_equals_the_reference_with_the_seed_criterion(chunk, monkeypatch):
    """The breath cutter with the seed criterion's per-sample rest level (an array), NaN belt
    samples at the end (chunk extremes NaN: left out, as numpy's max made them) and a time jump."""
    belt = session(5)
    belt[round(76.0 * FS):round(76.0 * FS) + 3] = np.nan  # the filter stays NaN from here on
    fast = RespirationDecoder(RespirationConfig(criterion='seed'))
    with monkeypatch.context() as patch:
        import gaze_breath_node.core.respiration as respiration
        patch.setattr(respiration, 'BreathTracker', ReferenceTracker)
        reference = RespirationDecoder(RespirationConfig(criterion='seed'))
    assert fast.voluntary is None and reference.voluntary is None
    got = decode_seed(fast, belt, chunk)
    expected = decode_seed(reference, belt, chunk)
    for a, b in zip(got, expected, strict=True):
        assert (a.breathing_rate, a.tidal_amplitude) == (b.breathing_rate, b.tidal_amplitude)
    assert tracker_state(fast.tracker) == tracker_state(reference.tracker) and fast.tracker.breaths >= 3


def decode_seed(decoder, belt, chunk):
    outs = []
    for start in range(0, belt.size, chunk):
        if start <= round(30.0 * FS) < start + chunk:
            decoder.reset_stream()
        mask = np.arange(start, min(start + chunk, belt.size)) / FS < BASELINE_S
        outs.append(decoder.process(belt[start:start + chunk], mask))
        if decoder.baseline is None and (start + chunk) / FS >= BASELINE_S:
            decoder.finish_baseline()
    return outs


def reference_end_effector(self, msg, now_ns):
    """``GazeBreathRunner.end_effector`` as it was (numpy on the three coordinates)."""
    out = Outputs()
    position = np.array([msg.pose.position.x, msg.pose.position.y, msg.pose.position.z], dtype=float)
    try:
        frame = str(msg.header.frame_id)
        if frame != self.end_effector_frame and frame != self.params.frame_id:
            raise InvalidMessage('frame', (
                f'end-effector pose in frame {frame!r}, expected {self.end_effector_frame!r} '
                f'(end_effector.frame, with end_effector.transform into {self.params.frame_id!r}) or '
                f'{self.params.frame_id!r}: set end_effector.frame and end_effector.transform'))
        if not np.isfinite(position).all():
            raise InvalidMessage('non_finite', 'end-effector position is not finite')
        if frame != self.params.frame_id:
            rotation, translation = self._mounting
            position = rotation @ position + translation
    except InvalidMessage as error:
        return self._refuse(out, 'end_effector', error, 'end-effector pose ignored')
    self.end_effector_position = position
    if self.end_effector_monitor.received(now_ns, stamp_to_nanoseconds(msg.header.stamp)):
        out.resolved.append('end_effector.stale')
    return out


def test_end_effector_equals_the_reference():
    rng = np.random.default_rng(5)
    values = [0.0, -0.0, 1e-300, -2.5, np.nan, np.inf, -np.inf, np.float32(0.1), 3]
    poses = [(rng.choice(len(values), 3), rng.integers(0, 4) == 0) for _ in range(300)]
    runners = [GazeBreathRunner(resolve_parameters(SPECS, 'gaze_breath_node', (), {})) for _ in range(2)]
    ns = 10**9
    seen = set()
    for indices, wrong_frame in poses:
        ns += int(rng.integers(1, 4)) * 10**8  # a stale gap now and then
        stamp = SimpleNamespace(sec=ns // 10**9, nanosec=ns % 10**9)
        frame = 'world' if wrong_frame else runners[0].params.frame_id
        x, y, z = (values[i] for i in indices)
        msg = SimpleNamespace(header=SimpleNamespace(stamp=stamp, frame_id=frame),
                              pose=SimpleNamespace(position=SimpleNamespace(x=x, y=y, z=z)))
        runners[0].tick(ns)
        runners[1].tick(ns)
        got, expected = runners[0].end_effector(msg, ns), reference_end_effector(runners[1], msg, ns)
        assert got.refusal_key == expected.refusal_key and got.resolved == expected.resolved
        seen.update([got.refusal_key, *got.resolved])
        problems = [[(p.cause, p.message) for p in o.problems] for o in (got, expected)]
        assert problems[0] == problems[1]
        a, b = runners[0].end_effector_position, runners[1].end_effector_position
        assert (a is None) == (b is None)
        if a is not None:
            assert a.dtype == b.dtype and np.array_equal(a, b)
            assert np.array_equal(np.signbit(a), np.signbit(b))
    assert {'', 'end_effector.non_finite', 'end_effector.frame', 'end_effector.stale'} <= seen


def reference_ray_distances(origin, direction, centres):
    """``gaze_selection.ray_distances`` as it was (``numpy.linalg.norm``)."""
    unit = direction / np.linalg.norm(direction)
    offsets = centres - origin
    depth = offsets @ unit
    perpendicular = offsets - depth[:, None] * unit
    return np.linalg.norm(perpendicular, axis=1), depth


def reference_ray_checks(origin, direction, stamp_s):
    """The refusals of ``GazeSelector.update`` as they were (numpy checks); None: accepted."""
    origin, direction = np.asarray(origin, dtype=float), np.asarray(direction, dtype=float)
    if not (np.isfinite(origin).all() and np.isfinite(direction).all() and np.isfinite(stamp_s)):
        return 'non_finite'
    if not np.linalg.norm(direction) > 1e-9:
        return 'zero_direction'
    return None


def test_ray_distances_equal_the_reference():
    """The gaze ray's distances and depths bit for bit (so the same hits and selections), and the
    same refusals, over random rays and target sets (huge, tiny, subnormal, NaN components)."""
    rng = np.random.default_rng(7)
    specials = [0.0, -0.0, 1e-300, 5e-324, 1e-10, 1e150, np.nan, np.inf, -np.inf]
    for _ in range(3000):
        centres = rng.normal(scale=rng.choice([0.01, 1.0, 100.0]), size=(int(rng.integers(1, 8)), 3))
        origin = rng.normal(size=3) * rng.choice([0.0, 0.1, 10.0])
        direction = rng.normal(size=3) * rng.choice([1e-12, 1e-6, 1.0, 1e6])
        if rng.random() < 0.2:
            (origin if rng.random() < 0.5 else direction)[rng.integers(0, 3)] = rng.choice(specials)
        stamp = float(rng.choice([1.0, np.nan])) if rng.random() < 0.05 else 1.0
        cause = reference_ray_checks(origin, direction, stamp)
        selector = GazeSelector()
        selector.set_targets([Target(f't{i}', c, 0.05) for i, c in enumerate(centres)])
        if cause is not None:
            with pytest.raises(InvalidMessage) as error:
                selector.update(stamp, origin, direction)
            assert error.value.cause == cause
            continue
        selector.update(stamp, origin, direction)
        for got, expected in zip(ray_distances(origin, direction, centres),
                                 reference_ray_distances(origin, direction, centres), strict=True):
            assert got.dtype == expected.dtype and np.array_equal(got, expected, equal_nan=True)
            assert np.array_equal(np.signbit(got), np.signbit(expected))


def test_kernel_extremes_are_numpys():
    """The kernel's window maximum and minimum are numpy's ``max`` / ``min``: NaN as soon as one
    element is NaN, infinities and signed zeros kept."""
    rng = np.random.default_rng(11)
    for _ in range(2000):
        values = rng.choice([rng.normal(), np.nan, np.inf, -np.inf, 0.0, -0.0], size=int(rng.integers(1, 12)),
                            p=[0.7, 0.1, 0.05, 0.05, 0.05, 0.05])
        begin = int(rng.integers(0, values.size))
        end = int(rng.integers(begin + 1, values.size + 1))
        for got, expected in ((voluntary_kernel._maximum(values, begin, end), values[begin:end].max()),
                              (voluntary_kernel._minimum(values, begin, end), values[begin:end].min())):
            assert got == expected or (np.isnan(got) and np.isnan(expected))


def test_belt_block_checks_equal_the_reference():
    """The belt block's finiteness and plausibility from its two extremes refuse exactly the blocks
    the per-sample checks refused (``np.isfinite(block).all()``, then ``(abs(block) <= limit).all()``),
    with the same cause, and decode the others."""
    from gaze_breath_node.core.belt_stream import PLAUSIBLE_MAGNITUDE, BeltStream

    rng = np.random.default_rng(3)
    specials = [np.nan, np.inf, -np.inf, PLAUSIBLE_MAGNITUDE, -PLAUSIBLE_MAGNITUDE, 1.0000001e12,
                -1.0000001e12, 1.7976931348623157e308, -0.0]
    stream = BeltStream(RespirationConfig())
    ns = 10**9
    causes = set()
    for _ in range(600):
        block = rng.normal(size=32)
        for _ in range(int(rng.integers(0, 3))):
            block[rng.integers(0, 32)] = rng.choice(specials)
        if not np.isfinite(block).all():
            expected = 'non_finite'
        elif not (np.abs(block) <= PLAUSIBLE_MAGNITUDE).all():
            expected = 'implausible'
        else:
            expected = None
        stamp = SimpleNamespace(sec=ns // 10**9, nanosec=ns % 10**9)
        msg = SimpleNamespace(header=SimpleNamespace(stamp=stamp, frame_id='belt'), channel_count=1,
                              sample_count=32, sample_rate=FS, data=block.tolist())
        try:
            stream.process(msg)
            cause = None
            ns += round(32 * 1e9 / FS)
        except InvalidMessage as error:
            cause = error.cause
        assert cause == expected
        causes.add(cause)
    assert causes == {None, 'non_finite', 'implausible'}


class ReferenceQuality(BeltQuality):
    """``process`` and ``_is_flat`` as they were (each chunk's extremes taken twice)."""

    def process(self, raw):
        c = self.config
        clipped = self.last_clipped = self.clipped_mask(raw)
        self.clipped_samples += int(np.count_nonzero(clipped))
        self.clipped_share = self._clipped.push(raw.size, int(np.count_nonzero(clipped)))
        flags = QUALITY_CLIPPED if self.clipped_share > c.max_fraction else 0
        if c.limits is not None:
            beyond = int(np.count_nonzero((raw <= c.limits[0]) | (raw >= c.limits[1])))
            self.saturated_share = self._saturated.push(raw.size, beyond)
            flags |= QUALITY_SATURATED if self.saturated_share > c.max_fraction else 0
        if self._is_flat(raw):
            flags |= QUALITY_FLAT
        self.flags = flags
        return flags

    def _is_flat(self, raw):
        index = self._chunks_seen
        self._chunks_seen += 1
        self._flat_blocks.append((index, raw.size))
        self._flat_samples += raw.size
        blocks = self._flat_blocks
        while len(blocks) > 1 and self._flat_samples - blocks[0][1] >= self._flat_length:
            self._flat_samples -= self._flat_blocks.popleft()[1]
        oldest = self._flat_blocks[0][0]
        for extremes, value, keep in ((self._highs, float(raw.max()), float.__gt__),
                                      (self._lows, float(raw.min()), float.__lt__)):
            while extremes and not keep(extremes[-1][1], value):
                extremes.pop()
            extremes.append((index, value))
            while extremes[0][0] < oldest:
                extremes.popleft()
        if self._flat_samples < self._flat_length:
            return False
        return self._highs[0][1] - self._lows[0][1] <= self.flat_level


@pytest.mark.parametrize('limits', [None, (-0.5, 3.5)])
def test_quality_equals_the_reference(limits):
    """Flags and the whole state, chunk by chunk, over breathing that clips, saturates, goes flat and
    comes back, in chunks of varied sizes."""
    rng = np.random.default_rng(9)
    t = np.arange(round(60 * FS)) / FS
    belt = np.sin(2 * np.pi * 0.25 * t) * np.where((t > 20) & (t < 32), 0.001, 1.0) + 1.5
    belt = np.clip(np.round(belt * 200) / 200, 0.0, 3.2)  # quantised, a rail at 0 and 3.2
    belt[(t > 40) & (t < 45)] = 3.2
    config = QualityConfig(limits=limits)
    new, old = BeltQuality(config), ReferenceQuality(config)
    new.flat_level = old.flat_level = 0.05
    start, flags = 0, set()
    while start < belt.size:
        size = int(rng.choice([1, 7, 32, 77, 512]))
        chunk = belt[start:start + size]
        got, expected = new.process(chunk), old.process(chunk)
        assert got == expected and np.array_equal(new.last_clipped, old.last_clipped)
        assert (list(new._highs), list(new._lows), list(new._flat_blocks), new._flat_samples) == (
            list(old._highs), list(old._lows), list(old._flat_blocks), old._flat_samples)
        flags.add(got)
        start += size
    assert {QUALITY_FLAT, QUALITY_CLIPPED} <= {bit for f in flags for bit in (1, 2, 4) if f & bit}
