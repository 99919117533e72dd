"""The voluntary criterion's per-sample tests and state machine, compiled (no rclpy).

``VoluntaryCriterion.classify`` hands each segment (once its thresholds exist) to
``classify_segment``: the per-sample tests numpy formed (the slew test, the holdoff's running
maximum, the plateau's window max - min, the step speeds and their windowed extremes, NaN
propagated as numpy's max and min propagate it), element by element, then the excursion state
machine one sample after the other: the same comparisons, products and negations in the same
order as the Python loop it replaces (kept verbatim in ``test/test_gaze_breath_fast_paths.py``),
so the states, frozen flags and events are the same bits (``srl_common.compiled``: IEEE
arithmetic as written, NaN compared as Python compares it). One call instead of some twenty
numpy calls a segment: the belt decoder's largest cost at 16 blocks a second.

The criterion's scalar state travels in two arrays (``INT_*`` and ``FLOAT_*`` slots, read and
written in place); the events (a candidate, an activation, an end, a release, a rejection and
its reason) come back in order as ``(sample, code, direction)`` rows, which the criterion turns
into its counters and trace.
"""

from __future__ import annotations

import numpy as np

from srl_common.compiled import kernel

#: Phases of an excursion (``voluntary.IDLE`` ...).
IDLE, CANDIDATE, ACTIVE, REJECTED = 0, 1, 2, 3
#: Event codes, and the rejection reasons among them.
EVENTS = ('candidate', 'active', 'end', 'released', 'rebound', 'artifact', 'slow', 'no plateau',
          'not held', 'held too long')
CANDIDATE_EVENT, ACTIVE_EVENT, END_EVENT, RELEASED_EVENT = 0, 1, 2, 3
REBOUND, ARTIFACT, SLOW, NO_PLATEAU, NOT_HELD, HELD_TOO_LONG = 4, 5, 6, 7, 8, 9
FIRST_REASON = REBOUND
#: At most this many events per sample (an arm, its artifact, a rebound).
EVENTS_PER_SAMPLE = 3
#: Integer state slots.
(INT_PHASE, INT_DIRECTION, INT_EXCURSION, INT_WAS_ACTIVE, INT_CROSSING, INT_LEARN, INT_CALM,
 INT_ACTIVATED, INT_ACTIVATIONS, INT_ENDED_DIRECTION, INT_ENDED_SAMPLE, INT_REFRACTORY_UNTIL,
 INT_ARTIFACT, INT_ARTIFACT_SEEN, INT_ARTIFACTS, INT_K, INT_SIZE) = range(17)
#: Float state slots.
FLOAT_FASTEST, FLOAT_ACTIVATION_LEVEL, FLOAT_SIZE = 0, 1, 2
INT_LAST_FAST = INT_SIZE
INT_SIZE += 1
#: Float constants of a segment (each computed by the criterion as its Python loop did).
(C_UPPER, C_LOWER, C_STEP, C_TIDAL, C_RELEASE_UP, C_RELEASE_DOWN, C_REARM, C_HOLD_DROP,
 C_HOLD_SPEED, C_SLEW_SCALE, C_SLEW_LIMIT, C_STEP_SCALE, C_CENTRE, C_PLATEAU_BAND, C_SIZE) = range(15)
#: Integer constants.
(N_START, N_REBOUND, N_SETTLE, N_CONFIRM, N_MAX_HOLD, N_REFRACTORY, N_HOLDOFF, N_PLATEAU, N_STEP_LAG,
 N_QUICK, N_SIZE) = range(11)


@kernel
def _event(events, count, k, code, direction):
    events[count, 0] = k
    events[count, 1] = code
    events[count, 2] = direction
    return count + 1


@kernel
def _reject(state, events, count, k, code, artifact):
    state[INT_PHASE] = REJECTED
    count = _event(events, count, k, code, state[INT_DIRECTION])
    if artifact:
        state[INT_ARTIFACT] = 1
        state[INT_ARTIFACT_SEEN] = 1
        state[INT_ARTIFACTS] += 1
    return count


@kernel
def _arm(state, floats, events, count, k, fast, reached):
    state[INT_CROSSING] = k
    state[INT_PHASE] = CANDIDATE
    state[INT_LEARN] = 0
    state[INT_CALM] = 0
    floats[FLOAT_FASTEST] = reached
    count = _event(events, count, k, CANDIDATE_EVENT, state[INT_DIRECTION])
    if fast:
        count = _reject(state, events, count, k, ARTIFACT, True)
    return count


@kernel
def _end(state, events, count, k, refractory_n):
    count = _event(events, count, k, END_EVENT, state[INT_DIRECTION])
    if state[INT_WAS_ACTIVE]:
        state[INT_ENDED_DIRECTION] = state[INT_DIRECTION]
        state[INT_ENDED_SAMPLE] = k
    if state[INT_PHASE] == ACTIVE:
        state[INT_REFRACTORY_UNTIL] = k + refractory_n
    state[INT_PHASE] = IDLE
    state[INT_ARTIFACT] = 0
    state[INT_LEARN] = 0
    return count


@kernel
def excursion_machine(smooth, rising, falling, speed, fast, flat, constants, limits, state, floats,
                      states, frozen, events):
    """Run the state machine over one segment; fills ``states`` and ``frozen``, updates ``state``
    and ``floats``; returns how many rows of ``events`` it wrote."""
    upper, lower, step, tidal = constants[C_UPPER], constants[C_LOWER], constants[C_STEP], constants[C_TIDAL]
    release_up, release_down = constants[C_RELEASE_UP], constants[C_RELEASE_DOWN]
    rearm, hold_drop, hold_speed = constants[C_REARM], constants[C_HOLD_DROP], constants[C_HOLD_SPEED]
    start, rebound_n, settle_n = limits[N_START], limits[N_REBOUND], limits[N_SETTLE]
    confirm_n, max_hold_n, refractory_n = limits[N_CONFIRM], limits[N_MAX_HOLD], limits[N_REFRACTORY]
    count = 0
    for i in range(smooth.size):
        value, k = smooth[i], start + i
        state[INT_K] = k
        reached = rising[i] if state[INT_DIRECTION] > 0 else -falling[i]
        phase = state[INT_PHASE]
        if phase == IDLE:
            direction = 1 if value > upper else -1 if value < lower else 0
            state[INT_DIRECTION] = direction
            if direction:
                state[INT_EXCURSION] = k
                state[INT_WAS_ACTIVE] = 0
                reached = rising[i] if direction > 0 else -falling[i]
                count = _arm(state, floats, events, count, k, fast[i], reached)
                if state[INT_ENDED_DIRECTION] == -direction and k - state[INT_ENDED_SAMPLE] <= rebound_n:
                    count = _reject(state, events, count, k, REBOUND, False)
        elif phase == CANDIDATE:
            direction = state[INT_DIRECTION]
            beyond = value > upper if direction > 0 else value < lower
            # max(fastest, reached) as the builtin decides it: reached only if greater.
            if reached > floats[FLOAT_FASTEST]:
                floats[FLOAT_FASTEST] = reached
            moving = direction * speed[i]
            if moving < 0.5 * step:
                state[INT_CALM] = 1
            elif state[INT_CALM] and moving >= rearm * step:
                state[INT_CROSSING] = k
                state[INT_CALM] = 0
                if step > floats[FLOAT_FASTEST]:
                    floats[FLOAT_FASTEST] = step
            if not beyond:
                count = _end(state, events, count, k, refractory_n)
            elif fast[i]:
                count = _reject(state, events, count, k, ARTIFACT, True)
            elif flat[i] or k - state[INT_CROSSING] > settle_n:
                if floats[FLOAT_FASTEST] < step:
                    count = _reject(state, events, count, k, SLOW, False)
                    state[INT_LEARN] = 1
                elif not flat[i]:
                    count = _reject(state, events, count, k, NO_PLATEAU, False)
                else:
                    state[INT_PHASE] = ACTIVE
                    state[INT_WAS_ACTIVE] = 1
                    state[INT_ACTIVATED] = k
                    floats[FLOAT_ACTIVATION_LEVEL] = value
                    state[INT_ACTIVATIONS] += 1
                    count = _event(events, count, k, ACTIVE_EVENT, direction)
        else:
            direction = state[INT_DIRECTION]
            inside = value < release_up if direction > 0 else value > release_down
            beyond = value > upper if direction > 0 else value < lower
            if inside:
                count = _end(state, events, count, k, refractory_n)
            elif phase == ACTIVE and (-direction) * speed[i] >= step:
                state[INT_PHASE] = REJECTED
                count = _event(events, count, k, RELEASED_EVENT, direction)
            elif phase == ACTIVE:
                if k - state[INT_ACTIVATED] <= confirm_n and (
                        direction * (value - floats[FLOAT_ACTIVATION_LEVEL]) < (-hold_drop) * tidal
                        or direction * speed[i] < (-hold_speed) * tidal):
                    count = _reject(state, events, count, k, NOT_HELD, False)
                elif k - state[INT_EXCURSION] > max_hold_n:
                    count = _reject(state, events, count, k, HELD_TOO_LONG, False)
            elif not state[INT_ARTIFACT]:
                moving = direction * speed[i]
                if moving < 0.5 * step:
                    state[INT_CALM] = 1
                elif beyond and state[INT_CALM] and moving >= rearm * step and not fast[i]:
                    count = _arm(state, floats, events, count, k, False, step)
        phase = state[INT_PHASE]
        if phase == ACTIVE:
            states[i] = 1 if state[INT_DIRECTION] > 0 else 2
        frozen[i] = ((phase == ACTIVE or phase == REJECTED) and not state[INT_LEARN]  # noqa: SIM109 (numba)
                     and k - state[INT_EXCURSION] <= max_hold_n) or k < state[INT_REFRACTORY_UNTIL]
    return count


@kernel
def _maximum(values, begin, end):
    """``values[begin:end].max()`` as numpy gives it: NaN if any element is NaN."""
    best = values[begin]
    if best != best:
        return best
    for j in range(begin + 1, end):
        value = values[j]
        if value != value:
            return value
        if value > best:
            best = value
    return best


@kernel
def _minimum(values, begin, end):
    """``values[begin:end].min()`` as numpy gives it: NaN if any element is NaN."""
    best = values[begin]
    if best != best:
        return best
    for j in range(begin + 1, end):
        value = values[j]
        if value != value:
            return value
        if value < best:
            best = value
    return best


@kernel
def classify_segment(filtered, lagged, extended, constants, limits, state, floats, states, frozen, events):
    """One segment of ``VoluntaryCriterion.classify`` once its thresholds exist: ``lagged`` is the
    filtered signal with the slew lag's tail before it, ``extended`` the smoothed one with the
    plateau / step windows' tail. The per-sample tests are numpy's expressions, element by
    element (``abs(f - lagged) * (fs / lag) > slew_limit * A``, the holdoff's running maximum,
    the plateau's window max - min, the step speeds' windowed extremes, NaN propagated as
    numpy's max and min propagate it); returns the number of events."""
    size = filtered.size
    start = limits[N_START]
    too_fast = np.empty(size, dtype=np.bool_)
    for i in range(size):
        too_fast[i] = np.abs(filtered[i] - lagged[i]) * constants[C_SLEW_SCALE] > constants[C_SLEW_LIMIT]
    tail = extended.size - size
    upper, lower = constants[C_UPPER], constants[C_LOWER]
    if state[INT_PHASE] == IDLE and not (_maximum(extended, tail, extended.size) > upper
                                         or _minimum(extended, tail, extended.size) < lower):
        # Rest breathing (most segments): only the slew memory and the refractory period.
        for i in range(size):
            if too_fast[i]:
                state[INT_LAST_FAST] = start + i
        refractory_until = state[INT_REFRACTORY_UNTIL]
        if refractory_until > start:
            for i in range(size):
                frozen[i] = start + i < refractory_until
        return 0
    fast = np.empty(size, dtype=np.bool_)
    running = state[INT_LAST_FAST]
    first_running = True
    for i in range(size):
        value = start + i if too_fast[i] else state[INT_LAST_FAST]
        # np.maximum.accumulate: the running maximum of the where() values.
        if first_running:
            running, first_running = value, False
        elif value > running:
            running = value
        fast[i] = (start + i) - running <= limits[N_HOLDOFF]
    state[INT_LAST_FAST] = running
    plateau_n = limits[N_PLATEAU]
    band = constants[C_PLATEAU_BAND]
    flat = np.empty(size, dtype=np.bool_)
    first = extended.size - (size + plateau_n - 1)
    for i in range(size):
        flat[i] = _maximum(extended, first + i, first + i + plateau_n) - _minimum(
            extended, first + i, first + i + plateau_n) <= band
    lag, quick = limits[N_STEP_LAG], limits[N_QUICK]
    scale, centre = constants[C_STEP_SCALE], constants[C_CENTRE]
    count = extended.size - lag
    speeds = np.empty(count)
    for m in range(count):
        speeds[m] = (extended[lag + m] - extended[m]) * scale
    width = size + quick - 1
    offset = count - width
    ups = np.empty(width)
    downs = np.empty(width)
    for j in range(width):
        side = extended[lag + offset + j] - centre
        ups[j] = speeds[offset + j] if side > 0 else -np.inf
        downs[j] = speeds[offset + j] if side < 0 else np.inf
    rising = np.empty(size)
    falling = np.empty(size)
    for i in range(size):
        rising[i] = _maximum(ups, i, i + quick)
        falling[i] = _minimum(downs, i, i + quick)
    return excursion_machine(extended[tail:], rising, falling, speeds[count - size:], fast, flat, constants,
                             limits, state, floats, states, frozen, events)


def warm_up() -> None:
    """Compile (or load from the cache) the kernels for their one signature, outside any callback."""
    n, tail = 2, 4
    limits = np.zeros(N_SIZE, dtype=np.int64)
    limits[N_PLATEAU] = limits[N_STEP_LAG] = limits[N_QUICK] = 1
    classify_segment(np.zeros(n), np.zeros(n + 1), np.zeros(n + tail), np.zeros(C_SIZE), limits,
                     np.zeros(INT_SIZE, dtype=np.int64), np.zeros(FLOAT_SIZE), np.zeros(n, dtype=np.uint8),
                     np.zeros(n, dtype=np.bool_), np.zeros((EVENTS_PER_SAMPLE * n, 3), dtype=np.int64))
