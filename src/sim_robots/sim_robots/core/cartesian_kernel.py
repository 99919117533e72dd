"""The Panda's Cartesian mode compiled: N internal steps of 1 / rate s in one call (no rclpy).

One step is what ``PandaSimulator`` documents for the Cartesian mode, as its Python form did it
(kept as the reference in ``test_sim_robots_panda_cartesian_kernel``):

1. the tool frame's Jacobian J (6 x n, LOCAL_WORLD_ALIGNED: linear rows first) by forward
   kinematics over the model's own joint placements and axes,
   oM_i = oM_parent(i) M_i R_axis(q_i), oM_tool = oM_joint M_tool, and for a revolute joint i with
   world axis z_i at p_i the column [z_i x (p_tool - p_i); z_i] (Siciliano et al. eq. 3.30);
2. its SVD J = U S V^T by one-sided (Hestenes) Jacobi (``jacobi_svd``), the condition
   c = s_max / s_min, and above ``slow_condition`` look-ahead probes q +- v_min look_ahead / s_min
   (MoveIt Servo's step, both ways): towards the singularity is +-u_min on the side of the
   larger condition number, so the decision does not depend on the sign an SVD gives the
   pair (u_min, v_min) (a one-sided probe does, where the step is not small: near a singularity);
3. the slow-down scale and dq = V diag(s_i / (s_i^2 + k^2)) U^T v (``singularity``, eq. 2.9),
   U^T v carried through the SVD's rotations (U itself is not formed: a step needs no more);
4. sigma in [0, 1] on the commanded line within the braking, URDF speed and acceleration
   bounds, else the blend (``rate_limit_whole`` then ``limit_velocity``), then the safety net
   and the clipped integration q += dq dt.

Steps stop early at a fixed point (q and dq bit for bit unchanged), as ``PandaSimulator.advance``.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from srl_common.compiled import kernel

#: rows of the ``limits`` array the kernels take (each one value per joint)
Q_LOWER, Q_UPPER, LOWER_EDGE, UPPER_EDGE, DQ_LIMIT, MAX_ACCEL, ACCEL_STEP = range(7)
#: entries of ``settings``: dt (s), k_max, eps, c_slow, c_halt, look-ahead
DT, MAX_DAMPING, DAMPING_THRESHOLD, SLOW_CONDITION, HALT_CONDITION, LOOK_AHEAD = range(6)
#: entries of ``state``: condition, speed scale, twist scale (sigma), blending (0.0 / 1.0)
CONDITION, SPEED_SCALE, TWIST_SCALE, BLENDING = range(4)
#: pinocchio's revolute joints about a coordinate axis, by axis index
REVOLUTE_AXES = {'JointModelRX': 0, 'JointModelRY': 1, 'JointModelRZ': 2}


class KinematicChain:
    """The arm's kinematics as arrays for the kernels, read once from a Pinocchio model: per
    joint its placement in its parent (``rotations`` n x 3 x 3, ``translations`` n x 3), its
    axis index (``axes``: 0 x, 1 y, 2 z) and its parent joint (``parents``, -1 for the base);
    the tool frame's placement in its joint (``tool_rotation``, ``tool_translation``,
    ``tool_joint``). Joint k drives q[k]: a chain of revolute joints about coordinate axes,
    as the Panda's URDF (anything else is refused)."""

    def __init__(self, model: pin.Model, tool_frame: int) -> None:
        joints = list(model.joints)[1:]
        kinds = [joint.shortname() for joint in joints]
        if any(kind not in REVOLUTE_AXES for kind in kinds) or model.nq != len(joints):
            raise ValueError(f'the kernel needs revolute joints about a coordinate axis, got {kinds}')
        if [joint.idx_q for joint in joints] != list(range(model.nq)):
            raise ValueError('the kernel needs joint k to drive q[k]')
        self.axes = np.array([REVOLUTE_AXES[kind] for kind in kinds], dtype=np.int64)
        self.parents = np.array([model.parents[k + 1] - 1 for k in range(model.nq)], dtype=np.int64)
        if any(parent >= k for k, parent in enumerate(self.parents)):
            raise ValueError('the kernel needs each joint after its parent')
        placements = [model.jointPlacements[k + 1] for k in range(model.nq)]
        self.rotations = np.ascontiguousarray([m.rotation for m in placements], dtype=float)
        self.translations = np.ascontiguousarray([m.translation for m in placements], dtype=float)
        frame = model.frames[tool_frame]
        self.tool_joint = int(frame.parentJoint) - 1
        self.tool_rotation = np.ascontiguousarray(frame.placement.rotation, dtype=float)
        self.tool_translation = np.ascontiguousarray(frame.placement.translation, dtype=float)

    def arguments(self) -> tuple:
        """The chain's arguments of ``tool_jacobian`` and ``cartesian_steps``, in order."""
        return (self.rotations, self.translations, self.axes, self.parents, self.tool_rotation,
                self.tool_translation, self.tool_joint)


@kernel
def tool_jacobian(q, rotations, translations, axes, parents, tool_rotation, tool_translation, tool_joint,
                  jacobian, tool_r, tool_p):
    """Forward kinematics and the tool frame's Jacobian at q: ``jacobian`` (6 x n, linear rows
    first, base-frame axes at the tool's origin), ``tool_r`` (3 x 3) and ``tool_p`` (3) written."""
    n = q.shape[0]
    _forward(q, rotations, translations, axes, parents, tool_rotation, tool_translation, tool_joint,
             jacobian, tool_r, tool_p, np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((3, 3)))


@kernel
def _forward(q, rotations, translations, axes, parents, tool_rotation, tool_translation, tool_joint,
             jacobian, tool_r, tool_p, world_r, world_p, local):
    """``tool_jacobian`` with its work arrays given (joint rotations n x 3 x 3, positions n x 3,
    one 3 x 3), so that a step allocates nothing."""
    n = q.shape[0]
    for k in range(n):
        a = axes[k]
        b, d = (a + 1) % 3, (a + 2) % 3
        c, s = math.cos(q[k]), math.sin(q[k])
        for r in range(3):  # local = M_k R_axis(q_k): columns b, d turn by q_k about column a
            local[r, a] = rotations[k, r, a]
            local[r, b] = c * rotations[k, r, b] + s * rotations[k, r, d]
            local[r, d] = c * rotations[k, r, d] - s * rotations[k, r, b]
        parent = parents[k]
        if parent < 0:
            for r in range(3):
                world_p[k, r] = translations[k, r]
                for col in range(3):
                    world_r[k, r, col] = local[r, col]
        else:
            for r in range(3):
                world_p[k, r] = (world_r[parent, r, 0] * translations[k, 0]
                                 + world_r[parent, r, 1] * translations[k, 1]
                                 + world_r[parent, r, 2] * translations[k, 2]) + world_p[parent, r]
                for col in range(3):
                    world_r[k, r, col] = (world_r[parent, r, 0] * local[0, col]
                                          + world_r[parent, r, 1] * local[1, col]
                                          + world_r[parent, r, 2] * local[2, col])
    j = tool_joint
    for r in range(3):
        tool_p[r] = (world_r[j, r, 0] * tool_translation[0] + world_r[j, r, 1] * tool_translation[1]
                     + world_r[j, r, 2] * tool_translation[2]) + world_p[j, r]
        for col in range(3):
            tool_r[r, col] = (world_r[j, r, 0] * tool_rotation[0, col]
                              + world_r[j, r, 1] * tool_rotation[1, col]
                              + world_r[j, r, 2] * tool_rotation[2, col])
    for k in range(n):
        for r in range(6):
            jacobian[r, k] = 0.0
    k = j
    while k >= 0:  # the joints that carry the tool
        a = axes[k]
        zx, zy, zz = world_r[k, 0, a], world_r[k, 1, a], world_r[k, 2, a]
        dx, dy, dz = tool_p[0] - world_p[k, 0], tool_p[1] - world_p[k, 1], tool_p[2] - world_p[k, 2]
        jacobian[0, k] = zy * dz - zz * dy
        jacobian[1, k] = zz * dx - zx * dz
        jacobian[2, k] = zx * dy - zy * dx
        jacobian[3, k], jacobian[4, k], jacobian[5, k] = zx, zy, zz
        k = parents[k]


@kernel
def jacobi_svd(jacobian, u, s, vt):
    """Thin SVD J = U diag(s) V^T of an m x n J (m <= n): ``u`` m x m, ``s`` m (descending),
    ``vt`` m x n written.

    One-sided Jacobi (Hestenes; Demmel and Veselic 1992): plane rotations G_ij make the rows of
    B = G J pairwise orthogonal (|b_i . b_j| <= m eps |b_i| |b_j|), accumulating U = G^T, so
    J = U B with the rows of B = s_i v_i^T: s_i = |b_i|, v_i = b_i / s_i (a zero row left as it
    is). Each rotation is exact in exact arithmetic; the singular values come out to a
    relative accuracy of a few eps times the condition number, as LAPACK's."""
    m, n = jacobian.shape
    rows = np.empty((m, m))
    _jacobi(jacobian, s, vt, np.eye(m), rows, np.empty((m, n)), np.empty(m))
    for out in range(m):
        for r in range(m):
            u[r, out] = rows[out, r]


@kernel
def _jacobi(jacobian, s, vt, carried, carried_out, b, squares):
    """``jacobi_svd``'s s and vt, with its work arrays given (b m x n, squares m), and G X of an
    m x p ``carried`` X (its rows rotated as those of B), rows in the order of s, in
    ``carried_out``: X = I gives U^T; X = a twist v (m x 1) gives U^T v alone, without U."""
    m, n = jacobian.shape
    p = carried.shape[1]
    for i in range(m):
        for col in range(n):
            b[i, col] = jacobian[i, col]
    tolerance = m * 2.220446049250313e-16
    for i in range(m):  # |b_i|^2, updated by each rotation (exact in exact arithmetic)
        total = 0.0
        for col in range(n):
            total += b[i, col] * b[i, col]
        squares[i] = total
    for _ in range(60):
        rotated = False
        for i in range(m - 1):
            for k in range(i + 1, m):
                gamma = 0.0
                for col in range(n):
                    gamma += b[i, col] * b[k, col]
                alpha, beta = squares[i], squares[k]
                if gamma == 0.0 or abs(gamma) <= tolerance * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = math.copysign(1.0, zeta) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                sn = c * t
                # the rotated rows' squared norms: alpha - t gamma, beta + t gamma
                squares[i], squares[k] = alpha - t * gamma, beta + t * gamma
                for col in range(n):
                    bi, bk = b[i, col], b[k, col]
                    b[i, col] = c * bi - sn * bk
                    b[k, col] = sn * bi + c * bk
                for r in range(p):
                    xi, xk = carried[i, r], carried[k, r]
                    carried[i, r] = c * xi - sn * xk
                    carried[k, r] = sn * xi + c * xk
        if not rotated:
            break
    norms = squares  # now the rows' norms, recomputed
    for i in range(m):
        total = 0.0
        for col in range(n):
            total += b[i, col] * b[i, col]
        norms[i] = math.sqrt(total)
    for out in range(m):  # in descending order (the first of equal ones first)
        i = 0
        for k in range(1, m):
            if norms[k] > norms[i]:
                i = k
        s[out] = norms[i]
        norms[i] = -1.0
        scale = 1.0 / s[out] if s[out] > 0.0 else 1.0
        for col in range(n):
            vt[out, col] = b[i, col] * scale
        for r in range(p):
            carried_out[out, r] = carried[i, r]


@kernel
def _probe_condition(q, direction, step, chain_r, chain_t, axes, parents, tool_r0, tool_t0, tool_joint):
    """s_max / max(s_min, 1e-12) of the Jacobian at q + step direction (the look-ahead probe)."""
    n = q.shape[0]
    jacobian, tool_r, tool_p = np.empty((6, n)), np.empty((3, 3)), np.empty(3)
    s, vt = np.empty(6), np.empty((6, n))
    tool_jacobian(q + direction * step, chain_r, chain_t, axes, parents, tool_r0, tool_t0, tool_joint,
                  jacobian, tool_r, tool_p)
    _jacobi(jacobian, s, vt, np.zeros((6, 1)), np.empty((6, 1)), np.empty((6, n)), np.empty(6))
    return s[0] / max(s[5], 1e-12)


@kernel
def _same_bits(a, b):
    """a and b the same float, zeros' signs included (what comparing their bytes decides)."""
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


@kernel
def _workspace(n):
    """The work arrays of ``_velocity``, made once per call of ``cartesian_steps``: the Jacobian,
    the tool pose, the SVD, and those of ``_forward`` and ``_jacobi``."""
    return (np.empty((6, n)), np.empty((3, 3)), np.empty(3), np.empty((6, 1)), np.empty(6), np.empty((6, n)),
            np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((3, 3)), np.empty((6, n)), np.empty((6, 1)),
            np.empty(6))


@kernel
def cartesian_velocity(q, twist, chain_r, chain_t, axes, parents, tool_r0, tool_t0, tool_joint,
                       settings, state, w):
    """``w`` = the DLS joint velocity of the twist with the singularity slow-down (steps 1-3);
    condition and speed scale written to ``state``. A zero twist: w = 0, speed scale 1, the
    condition left as it was (no Jacobian needed)."""
    _velocity(q, twist, chain_r, chain_t, axes, parents, tool_r0, tool_t0, tool_joint, settings, state, w,
              _workspace(q.shape[0]))


@kernel
def _velocity(q, twist, chain_r, chain_t, axes, parents, tool_r0, tool_t0, tool_joint, settings, state, w,
              work):
    """``cartesian_velocity`` in the work arrays ``work`` (``_workspace``)."""
    n = q.shape[0]
    if not np.any(twist != 0.0):
        state[SPEED_SCALE] = 1.0
        w[:] = 0.0
        return
    jacobian, tool_r, tool_p, projected, s, vt, world_r, world_p, local, b, carried, squares = work
    _forward(q, chain_r, chain_t, axes, parents, tool_r0, tool_t0, tool_joint, jacobian, tool_r, tool_p,
             world_r, world_p, local)
    for r in range(6):
        carried[r, 0] = twist[r]
    _jacobi(jacobian, s, vt, carried, projected, b, squares)  # projected = U^T v
    last = s[5]
    condition = s[0] / last if last > 0 else np.inf
    state[CONDITION] = condition
    towards = False
    if condition > settings[SLOW_CONDITION]:
        # Look ahead both ways along v_min: towards the singularity is the side of the larger
        # condition number (the sign of the pair u_min, v_min, which any SVD may flip, drops out).
        step = settings[LOOK_AHEAD] / max(last, 1e-9)
        plus = _probe_condition(q, vt[5], step, chain_r, chain_t, axes, parents, tool_r0, tool_t0, tool_joint)
        minus = _probe_condition(q, vt[5], -step, chain_r, chain_t, axes, parents, tool_r0, tool_t0,
                                 tool_joint)
        dot = projected[5, 0]  # u_min . v
        towards = dot > 0.0 if plus > minus else (dot < 0.0 if minus > plus else False)
    slow, halt = settings[SLOW_CONDITION], settings[HALT_CONDITION]
    if not towards or condition <= slow:
        scale = 1.0
    elif condition >= halt:
        scale = 0.0
    else:
        scale = 1.0 - (condition - slow) / (halt - slow)
    state[SPEED_SCALE] = scale
    eps, k_max = settings[DAMPING_THRESHOLD], settings[MAX_DAMPING]
    damping = (1.0 - (last / eps) ** 2) * k_max**2 if last < eps else 0.0
    for col in range(n):
        w[col] = 0.0
    for i in range(6):  # (u_i . v) scale = u_i . (scale v), to rounding
        gain = (s[i] / (s[i] * s[i] + damping)) * (projected[i, 0] * scale)
        for col in range(n):
            w[col] += vt[i, col] * gain


@kernel
def cartesian_steps(q, dq, twist, count, chain_r, chain_t, axes, parents, tool_r0, tool_t0, tool_joint,
                    limits, settings, state):
    """Up to ``count`` Cartesian steps (q, dq and ``state`` updated in place); returns how many
    ran before a fixed point (all of them without one).

    Per step: w = J^DLS v (slow-down included); sigma is the largest value in [0, 1] with
    sigma w inside every joint's braking and URDF speed bounds and within a_i dt of the current
    joint velocity; without one (the command changed direction) the joint velocity moves as a
    whole towards the bounded sigma w. The braking curves use each joint's deceleration in a
    whole-vector stop, a_i' = |w_i| / max_j(|w_j| / a_j) (<= a_i), so the motion can always
    halt on its line before any joint's margin."""
    n = q.shape[0]
    q_lower, q_upper = limits[Q_LOWER], limits[Q_UPPER]
    lower_edge, upper_edge, limit = limits[LOWER_EDGE], limits[UPPER_EDGE], limits[DQ_LIMIT]
    max_accel, accel = limits[MAX_ACCEL], limits[ACCEL_STEP]
    dt = settings[DT]
    w, new = np.empty(n), np.empty(n)
    work = _workspace(n)
    for done in range(count):
        _velocity(q, twist, chain_r, chain_t, axes, parents, tool_r0, tool_t0, tool_joint, settings, state, w,
                  work)
        stop_time = 0.0
        for i in range(n):
            stop_time = max(stop_time, abs(w[i]) / max_accel[i])
        bound, feasible, moving_any = np.inf, True, False
        low, second_min = 0.0, np.inf
        for i in range(n):
            wi = w[i]
            acc = max(abs(wi) / stop_time if stop_time > 0 else max_accel[i], 1e-9)
            half = acc * dt / 2
            if wi > 0:
                to_upper = max(upper_edge[i] - q[i], 0.0)
                upper = min(math.sqrt(half * half + 2 * acc * to_upper) - half, limit[i])
                bound = min(bound, upper / wi)
            elif wi < 0:
                to_lower = max(q[i] - lower_edge[i], 0.0)
                lower = max(half - math.sqrt(half * half + 2 * acc * to_lower), -limit[i])
                bound = min(bound, lower / wi)
            if wi != 0:
                moving_any = True
                first, second = (dq[i] - accel[i]) / wi, (dq[i] + accel[i]) / wi
                low = max(low, min(first, second))
                second_min = min(second_min, max(first, second))
            elif not abs(dq[i]) <= accel[i]:
                feasible = False
        sigma_max = min(max(bound, 0.0), 1.0)
        high = min(sigma_max, second_min)
        blending = not (feasible and low <= high) or not (moving_any or not np.any(dq != 0.0))
        state[BLENDING] = 1.0 if blending else 0.0
        if not blending:
            state[TWIST_SCALE] = high * state[SPEED_SCALE]
            for i in range(n):
                new[i] = high * w[i]
        else:
            state[TWIST_SCALE] = sigma_max * state[SPEED_SCALE]
            # rate_limit_whole(dq, sigma_max w, (a dt) / dt, dt): along the line to the target
            fraction, moving = 1.0, False
            for i in range(n):
                size = abs(sigma_max * w[i] - dq[i])
                if size > 0.0:
                    moving = True
                    fraction = min(fraction, ((max_accel[i] * dt) / dt) * dt / size)
            for i in range(n):
                change = sigma_max * w[i] - dq[i]
                new[i] = dq[i] + (fraction * change if moving else change)
            # limit_velocity: the braking curves at the max accelerations, the margin stop, the speeds
            ratio = 0.0
            for i in range(n):
                half = max_accel[i] * dt / 2
                lower = half - math.sqrt(half**2 + 2 * max_accel[i] * max(q[i] - lower_edge[i], 0.0))
                upper = math.sqrt(half**2 + 2 * max_accel[i] * max(upper_edge[i] - q[i], 0.0)) - half
                v = min(max(new[i], lower), upper)
                if (q[i] <= lower_edge[i] and v < 0) or (q[i] >= upper_edge[i] and v > 0):
                    v = 0.0
                new[i] = v
                ratio = max(ratio, abs(v) / limit[i])
            if ratio > 1.0:
                for i in range(n):
                    new[i] = new[i] / ratio
        # The safety net and the clipped integration.
        ratio = 0.0
        for i in range(n):
            if (q[i] <= lower_edge[i] and new[i] < 0) or (q[i] >= upper_edge[i] and new[i] > 0):
                new[i] = 0.0
            ratio = max(ratio, abs(new[i]) / limit[i])
        fixed = True
        for i in range(n):
            v = new[i] / ratio if ratio > 1.0 else new[i]
            position = min(max(q[i] + v * dt, q_lower[i]), q_upper[i])
            if not (_same_bits(v, dq[i]) and _same_bits(position, q[i])):
                fixed = False
            dq[i], q[i] = v, position
        if fixed:
            return done + 1
    return count

