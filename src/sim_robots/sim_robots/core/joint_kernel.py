"""The Panda's joint modes compiled: the free steps of a planar minimum-jerk move of two joints
and of the ``joint_velocity`` mode's one joint (no rclpy).

``PandaSimulator._joint_steps`` runs a move's steps while both axes stay far from their limits
and the other joints rest (``free_moves`` there): per step the minimum-jerk profile's velocity
plus the position correction, d = span * rate(s) + gain ((start + span * shape(s)) - q), with
s = t / T clipped to [0, 1], shape = s^3 (10 - 15 s + 6 s^2), rate = 30 s^2 (1 - s)^2 / T
(Flash and Hogan 1985), then the rate limit and the clipped integration. This kernel is that
loop, the same IEEE operations in the same order (no fastmath), so it gives the Python loop's
bits (``test_sim_robots_panda_fast_step`` checks every step against the array form).
"""

from __future__ import annotations

from srl_common.compiled import kernel

#: entries of ``state``: the two axes' positions (rad) and velocities (rad/s), the move's time (s)
Q1, Q2, V1, V2, ELAPSED = range(5)
#: entries of ``constants`` (rad, rad/s, s, 1/s): the move's start and span per axis, its
#: duration, the step, the gain, the free zone's bounds, the URDF speeds, the acceleration steps,
#: the URDF position limits
(START1, START2, SPAN1, SPAN2, DURATION, DT, GAIN, LOWER1, LOWER2, UPPER1, UPPER2, LIMIT1, LIMIT2,
 STEP1, STEP2, LOW1, LOW2, HIGH1, HIGH2) = range(19)


@kernel
def planar_free_moves(state, constants, count, past_end):
    """Up to ``count`` free steps (``state`` updated); returns how many ran. ``past_end``: the
    move may go on after its duration (its goal compared already: it holds the goal)."""
    a1, a2, s1, s2 = constants[START1], constants[START2], constants[SPAN1], constants[SPAN2]
    duration, dt, gain = constants[DURATION], constants[DT], constants[GAIN]
    lower1, lower2 = constants[LOWER1], constants[LOWER2]
    upper1, upper2 = constants[UPPER1], constants[UPPER2]
    limit1, limit2, step1, step2 = constants[LIMIT1], constants[LIMIT2], constants[STEP1], constants[STEP2]
    low1, low2, high1, high2 = constants[LOW1], constants[LOW2], constants[HIGH1], constants[HIGH2]
    q1, q2, v1, v2, elapsed = state[Q1], state[Q2], state[V1], state[V2], state[ELAPSED]
    done = 0
    while done < count and (elapsed < duration or past_end):
        # min(max(x, lo), hi) written as comparisons (the same value, signed zeros too)
        t = elapsed + dt
        s = t / duration
        s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
        shape = s**3.0 * (10.0 - 15.0 * s + 6.0 * s * s)  # pow(s, 3.0), as Python's s**3
        rate = 30.0 * s * s * (1.0 - s) ** 2.0 / duration
        d1 = s1 * rate + gain * ((a1 + s1 * shape) - q1)
        d2 = s2 * rate + gain * ((a2 + s2 * shape) - q2)
        if not (lower1 < q1 < upper1 and lower2 < q2 < upper2 and -limit1 <= d1 <= limit1
                and -limit2 <= d2 <= limit2 and (d1 != 0.0 or v1 != 0.0)
                and (d2 != 0.0 or v2 != 0.0)):
            break
        w1, w2 = d1 - v1, d2 - v2
        w1 = v1 + (-step1 if w1 < -step1 else (step1 if w1 > step1 else w1))
        w2 = v2 + (-step2 if w2 < -step2 else (step2 if w2 > step2 else w2))
        if abs(w1) > limit1 or abs(w2) > limit2:
            break
        v1, v2, elapsed = w1, w2, t
        q1, q2 = q1 + w1 * dt, q2 + w2 * dt
        q1 = low1 if q1 < low1 else (high1 if q1 > high1 else q1)
        q2 = low2 if q2 < low2 else (high2 if q2 > high2 else q2)
        done += 1
    state[Q1], state[Q2], state[V1], state[V2], state[ELAPSED] = q1, q2, v1, v2, elapsed
    return done


#: entries of ``axis_constants`` (rad, rad/s, 1/s, s): the commanded velocity, the position target
#: (NaN: velocity mode), the tracking speed limit and gain, the free zone, the URDF speed, the
#: acceleration step, the step, the URDF position limits
(VELOCITY, TARGET, SPEED, AXIS_GAIN, AXIS_LOWER, AXIS_UPPER, AXIS_LIMIT, AXIS_STEP, AXIS_DT, AXIS_LOW,
 AXIS_HIGH) = range(11)


@kernel
def single_axis_free_steps(state, constants, count):
    """Up to ``count`` free steps of one joint (``joint_velocity`` mode; ``state`` = [q (rad),
    dq (rad/s)] updated): its commanded velocity, or with a target the position tracking
    d = clip(gain (target - q), -speed, speed); then the rate limit and the clipped integration,
    the operations of ``PandaSimulator._single_axis_free_steps``. Returns how many ran."""
    velocity, target = constants[VELOCITY], constants[TARGET]
    speed, gain = constants[SPEED], constants[AXIS_GAIN]
    lower, upper, limit = constants[AXIS_LOWER], constants[AXIS_UPPER], constants[AXIS_LIMIT]
    step, dt, low, high = constants[AXIS_STEP], constants[AXIS_DT], constants[AXIS_LOW], constants[AXIS_HIGH]
    tracking = target == target  # not NaN
    qj, vj, done = state[0], state[1], 0
    while done < count:
        if not tracking:
            d = velocity
        else:  # min(max(x, lo), hi) written as comparisons (the same value)
            d = gain * (target - qj)
            d = -speed if d < -speed else (speed if d > speed else d)
        if not (lower < qj < upper and -limit <= d <= limit and (d != 0.0 or vj != 0.0)):
            break
        w = d - vj
        w = vj + (-step if w < -step else (step if w > step else w))
        if abs(w) > limit:
            break
        vj, qj = w, qj + w * dt
        qj = low if qj < low else (high if qj > high else qj)
        done += 1
    state[0], state[1] = qj, vj
    return done
