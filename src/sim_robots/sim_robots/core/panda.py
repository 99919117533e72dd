"""Kinematic simulator of the Franka Panda arm (7 joints) with Pinocchio (no rclpy).

The model is ``srl_common.robot_models.panda_arm_model()`` (URDF from example-robot-data,
fingers locked); position, velocity and effort limits are the URDF's. Joint velocities are
integrated at an internal rate (default 1 kHz): q_{k+1} = q_k + dq_k dt. Efforts are the
gravity torques tau = RNEA(q, 0, 0). Three modes:

* ``joint_velocity`` (pouring task): one joint (default the last), +-30 deg/s from [-1, 1];
* ``planar`` (ViPro task): joints 2 and 4; a position command starts a minimum-jerk move of
  ``move_duration`` s to the target (a move in progress finishes first, then the latest
  target is taken); a velocity command drives the joints directly;
* ``cartesian``: a tool twist (linear, angular; base-frame axes) by damped least squares
  with MoveIt Servo's singularity slow-down (``singularity``), its steps compiled
  (``cartesian_kernel``: the Jacobian from the model's joint placements, a Jacobi SVD, the
  limits below), many internal steps per call.

In every mode a joint brakes (at its max acceleration) to stop at ``joint_limit_margin``
(0.1 rad, as MoveIt Servo) from a limit, a joint inside that margin and moving towards the
limit is stopped, joint speeds are scaled into the URDF velocity limits (keeping the
direction), accelerations stay within Franka's datasheet limits and positions never leave
the URDF range. In the joint modes each commanded joint is an axis of its own, limited on
its own. A Cartesian twist is one command: it is followed exactly or scaled as a whole
(dq = sigma J^DLS v with the largest sigma in [0, 1] that keeps every joint inside its
braking, speed and acceleration limits), so the tool stays on the commanded line; a joint
at its margin halts the whole motion, as MoveIt Servo does. Only a change of the command's
direction, which no bounded acceleration can follow at once, blends from the old joint
velocity to the new one (``rate_limit_whole``).

``hold()`` is a controlled stop (as a category 1 stop): targets and twist are dropped and
the joint velocity vector decelerates as a whole, the joint with the least time to spare at
its max acceleration, so the tool keeps its path and every joint reaches zero velocity
after t_stop = max_i |dq_i| / a_i (at most max_i dq_max_i / a_i = 2.175 / 7.5 = 0.29 s from
the URDF top speeds); then the arm holds the position where it stopped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from sim_robots.core.cartesian_kernel import (
    BLENDING,
    CONDITION,
    DAMPING_THRESHOLD,
    DT,
    HALT_CONDITION,
    LOOK_AHEAD,
    MAX_DAMPING,
    SLOW_CONDITION,
    SPEED_SCALE,
    TWIST_SCALE,
    KinematicChain,
    cartesian_steps,
    cartesian_velocity,
)
from sim_robots.core.command_map import AxisCommand
from sim_robots.core.joint_kernel import planar_free_moves, single_axis_free_steps
from sim_robots.core.minimum_jerk import MinimumJerkMove
from sim_robots.core.safety import rate_limit_whole
from sim_robots.core.singularity import DlsParameters
from srl_common.robot_models import ArmModel

MODES = ('joint_velocity', 'planar', 'cartesian')
#: Franka's "ready" pose (rad).
READY_POSE = (0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4)
#: Franka Panda datasheet joint acceleration limits (rad/s^2); the URDF has none.
MAX_ACCELERATION = (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)
CARTESIAN_AXES = ('linear_x', 'linear_y', 'linear_z', 'angular_x', 'angular_y', 'angular_z')


@dataclass(frozen=True)
class PandaParameters:
    mode: str = 'joint_velocity'
    rate: float = 1000.0                         # Hz, internal integration rate
    single_joint: int = 7                        # 1-based joint of joint_velocity mode
    single_joint_speed: float = np.deg2rad(30.0)  # rad/s at command 1
    planar_joints: tuple[int, int] = (2, 4)      # 1-based
    planar_speed: float = 0.5                    # rad/s at velocity command 1
    move_duration: float = 4.0                   # s, minimum-jerk move
    position_gain: float = 5.0                   # 1/s, joint position tracking
    linear_speed: float = 0.10                   # m/s at command 1
    angular_speed: float = 0.5                   # rad/s at command 1
    joint_limit_margin: float = 0.1              # rad
    max_acceleration: tuple[float, ...] = MAX_ACCELERATION
    initial_positions: tuple[float, ...] = READY_POSE
    dls: DlsParameters = field(default_factory=DlsParameters)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f'mode must be one of {MODES}, got {self.mode!r}')
        if self.rate <= 0 or self.move_duration <= 0:
            raise ValueError('rate and move_duration must be positive')
        joints = [self.single_joint, *self.planar_joints]
        if any(not 1 <= j <= 7 for j in joints) or self.planar_joints[0] == self.planar_joints[1]:
            raise ValueError(f'joints must be distinct numbers 1..7, got {joints}')
        if len(self.max_acceleration) != 7 or len(self.initial_positions) != 7:
            raise ValueError('max_acceleration and initial_positions need 7 values')


class PandaSimulator:
    """State (q, dq, efforts, tool pose) and one internal step ``step()`` of 1 / rate s."""

    def __init__(self, arm: ArmModel, parameters: PandaParameters = PandaParameters()) -> None:
        self.arm = arm
        self.parameters = p = parameters
        self.model = arm.model
        self.data = self.model.createData()
        self.joint_names = arm.joint_names
        self.q_lower, self.q_upper = arm.lower_position_limit, arm.upper_position_limit
        self.dq_limit = arm.velocity_limit
        self.dt = 1.0 / p.rate
        self.tool_frame = arm.tool_frame_id
        self.q = np.clip(np.array(p.initial_positions, dtype=float), self.q_lower, self.q_upper)
        self.dq = np.zeros(7)
        self.condition = 1.0
        self.speed_scale = 1.0    # MoveIt Servo's singularity slow-down of the twist
        self.twist_scale = 1.0    # sigma: the fraction of the commanded twist followed (on line)
        self.blending = False     # the twist changed direction: blending joint velocities
        self.stopping = False     # a hold is in progress (controlled stop, then hold)
        self._zero = np.zeros(7)
        self._zero_bytes = self._zero.tobytes()
        self._target_position = np.full(7, np.nan)   # per joint, joint-space position targets
        self._joint_velocity = np.zeros(7)           # per joint, direct velocity commands
        self._twist = np.zeros(6)
        self._command_values: bytes | None = None  # the command the twist was taken from
        self._move: MinimumJerkMove | None = None
        self._set_axes()
        self._joint_step_constants()
        self._kernel_constants()
        self._kinematics_q: list[float] | None = None  # q of the tool pose and efforts computed
        self._effort = np.zeros(7)
        self.update_kinematics()

    def _joint_step_constants(self) -> None:
        """Per-joint constants of ``_joint_step`` as Python floats, each computed by the same
        operation as the array expressions of ``limit_velocity``, ``braking_bounds`` and
        ``rate_limit`` (so the scalar step gives the same bits)."""
        margin = self.parameters.joint_limit_margin
        accel = np.asarray(self.parameters.max_acceleration, dtype=float)
        half_step = accel * self.dt / 2
        self._lower_edge = (self.q_lower + margin).tolist()
        self._upper_edge = (self.q_upper - margin).tolist()
        self._q_lower_list, self._q_upper_list = self.q_lower.tolist(), self.q_upper.tolist()
        self._dq_limit_list = np.asarray(self.dq_limit, dtype=float).tolist()
        self._half_step = half_step.tolist()
        self._half_step2 = (half_step**2).tolist()
        self._two_accel = (2 * accel).tolist()
        self._accel_step = (accel * self.dt).tolist()
        self._max_accel_list = accel.tolist()
        # Beyond D = v_max (v_max + a dt) / (2 a) from a margin's edge the braking bound
        # sqrt((a dt / 2)^2 + 2 a d) - a dt / 2 exceeds the URDF speed v_max; 1 % and 1 urad
        # more keep the rounding of the bound far from deciding it.
        dq_limit = np.asarray(self.dq_limit, dtype=float)
        free = dq_limit * (dq_limit + 2 * half_step) / (2 * accel) * 1.01 + 1e-6
        self._free_lower = (self.q_lower + margin + free).tolist()
        self._free_upper = (self.q_upper - margin - free).tolist()

    def _kernel_constants(self) -> None:
        """The Cartesian kernel's arrays (``cartesian_kernel``): the kinematic chain read from
        the model, the per-joint limits (the values of ``_joint_step_constants``), the settings
        and the state it leaves. The mode's kernel (Cartesian steps, or the planar move's free
        steps) is compiled (or loaded from numba's cache) here, at construction (the node's
        configure), not in a control step."""
        p, dls = self.parameters, self.parameters.dls
        self._chain = KinematicChain(self.model, self.tool_frame)
        self._limits = np.array([self._q_lower_list, self._q_upper_list, self._lower_edge, self._upper_edge,
                                 self._dq_limit_list, self._max_accel_list, self._accel_step], dtype=float)
        settings = [0.0] * 6
        settings[DT], settings[MAX_DAMPING], settings[DAMPING_THRESHOLD] = \
            self.dt, dls.max_damping, dls.damping_threshold
        settings[SLOW_CONDITION], settings[HALT_CONDITION], settings[LOOK_AHEAD] = \
            dls.slow_condition, dls.halt_condition, dls.look_ahead
        self._settings = np.array(settings)
        self._state = np.array([self.condition, self.speed_scale, self.twist_scale, 0.0])
        self._kernel_arguments = (*self._chain.arguments(), self._limits, self._settings, self._state)
        if p.mode == 'cartesian':  # zero steps: compiles every function the steps call
            cartesian_steps(self.q.copy(), self.dq.copy(), self._twist, 0, *self._chain.arguments(),
                            self._limits, self._settings, self._state.copy())
        elif p.mode == 'planar':
            planar_free_moves(np.zeros(5), np.ones(19), 0, False)
        else:
            single_axis_free_steps(np.zeros(2), np.ones(11), 0)

    def _set_axes(self) -> None:
        """Axes the command map addresses in this mode: names, ranges and max speeds."""
        p, margin = self.parameters, self.parameters.joint_limit_margin
        if p.mode == 'cartesian':
            self.axis_joints = ()
            self.axis_names = CARTESIAN_AXES
            speed = np.array([p.linear_speed] * 3 + [p.angular_speed] * 3)
            self.lower, self.upper, self.max_speed = -speed, speed, speed
            return
        joints = (p.single_joint,) if p.mode == 'joint_velocity' else p.planar_joints
        self.axis_joints = tuple(j - 1 for j in joints)
        index = list(self.axis_joints)
        self.axis_names = tuple(self.joint_names[i] for i in index)
        self.lower = self.q_lower[index] + margin
        self.upper = self.q_upper[index] - margin
        speed = p.single_joint_speed if p.mode == 'joint_velocity' else p.planar_speed
        self.max_speed = np.full(len(index), speed)

    # ----------------------------------------------------------------------- commands
    def command(self, command: AxisCommand, dt: float = 0.0) -> None:
        """Take a mapped command; axes it leaves out hold (zero velocity)."""
        self.stopping = False
        if self.parameters.mode == 'cartesian':
            # The runner gives the same command every control tick until a new one: the same
            # values give the same twist (hold() zeroes the twist and forgets the values).
            values = command.velocity.tobytes() + command.position.tobytes()
            if values == self._command_values:
                return
            # A Cartesian axis is a velocity: a position command p in [0, 1] was mapped
            # across [-max, max] by the command map, so both modes give a velocity.
            twist = np.where(np.isfinite(command.velocity), command.velocity, command.position)
            self._twist = np.where(np.isfinite(twist), twist, 0.0)
            self._command_values = values
            return
        positions, velocities = command.position.tolist(), command.velocity.tolist()
        for axis, joint in enumerate(self.axis_joints):
            if math.isfinite(positions[axis]):
                self._target_position[joint] = positions[axis]
                self._joint_velocity[joint] = 0.0
            else:
                self._target_position[joint] = np.nan
                self._joint_velocity[joint] = velocities[axis] if math.isfinite(velocities[axis]) else 0.0
        if self.parameters.mode == 'planar' and not any(map(math.isfinite, self._target_position.tolist())):
            self._move = None

    def hold(self) -> None:
        """Controlled stop, then hold: no targets, no twist, no move in progress; the joint
        velocity decelerates as a whole within the datasheet accelerations (``step``)."""
        self._target_position[:] = np.nan
        self._joint_velocity[:] = 0.0
        self._twist[:] = 0.0
        self._command_values = None
        self._move = None
        self.stopping = True

    @property
    def position_targets(self) -> np.ndarray:
        """Per-joint position targets (rad; NaN: none), e.g. the ViPro move's goal joints."""
        return self._target_position.copy()

    def stop_time(self) -> float:
        """Seconds until a stop begun now reaches zero velocity: max_i |dq_i| / a_i."""
        return float(np.max(np.abs(self.dq) / np.asarray(self.parameters.max_acceleration)))

    # ----------------------------------------------------------------------- stepping
    def desired_velocity(self) -> np.ndarray:
        """Joint velocity the current mode asks for, before limits (rad/s)."""
        p = self.parameters
        if p.mode == 'cartesian':
            return self._cartesian_velocity()
        desired = self._joint_velocity.copy()
        targets = np.isfinite(self._target_position)
        if p.mode == 'planar' and targets.any():
            return self._minimum_jerk_velocity(desired, targets)
        if targets.any():
            error = np.where(targets, self._target_position - self.q, 0.0)
            speed = p.single_joint_speed
            desired = np.where(targets, np.clip(p.position_gain * error, -speed, speed), desired)
        return desired

    def _minimum_jerk_velocity(self, desired: np.ndarray, targets: np.ndarray) -> np.ndarray:
        joints = list(self.axis_joints)
        goal = np.where(np.isfinite(self._target_position[joints]), self._target_position[joints],
                        self.q[joints])
        if self._move is None or (self._move.finished and np.abs(goal - self._move.goal).max() > 1e-6):
            self._move = MinimumJerkMove(self.q[joints], goal, self.parameters.move_duration)
        position, velocity = self._move.advance(self.dt)
        # Follow the profile's velocity, correcting any drift from its position.
        desired[joints] = velocity + self.parameters.position_gain * (position - self.q[joints])
        return desired

    def _cartesian_velocity(self) -> np.ndarray:
        """w = J^DLS v, the twist's joint velocity with the singularity slow-down (the
        kernel's; ``condition`` and ``speed_scale`` updated)."""
        w = np.empty(7)
        cartesian_velocity(self.q, self._twist, *self._chain.arguments(), self._settings, self._state, w)
        self.condition, self.speed_scale = float(self._state[CONDITION]), float(self._state[SPEED_SCALE])
        return w

    def limit_velocity(self, desired: np.ndarray, braking: bool = True) -> np.ndarray:
        """Joint limits on a joint velocity: braking, the margin stop and the URDF speeds.

        Towards a limit the speed is bounded by the discrete braking curve
        v <= sqrt((a dt / 2)^2 + 2 a d) - a dt / 2 (d: distance to the margin's edge, a: the
        joint's max acceleration) so the joint brakes in time; a joint inside
        the margin moving towards its limit is stopped; the vector is then scaled into the
        URDF velocity limits, keeping its direction.
        """
        margin = self.parameters.joint_limit_margin
        limited = np.clip(desired, *self.braking_bounds()) if braking else desired
        near_lower = (self.q <= self.q_lower + margin) & (limited < 0)
        near_upper = (self.q >= self.q_upper - margin) & (limited > 0)
        limited = np.where(near_lower | near_upper, 0.0, limited)
        ratio = np.max(np.abs(limited) / self.dq_limit)
        return limited / ratio if ratio > 1.0 else limited

    def braking_bounds(self, accel: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Per-joint velocity bounds (lower <= 0 <= upper) of the braking curves:
        |v| <= sqrt((a dt / 2)^2 + 2 a d) - a dt / 2 towards the margin's edge at distance d,
        with a the joint's deceleration (default its max acceleration)."""
        margin = self.parameters.joint_limit_margin
        accel = np.asarray(self.parameters.max_acceleration) if accel is None else accel
        half_step = accel * self.dt / 2
        to_lower = np.maximum(self.q - (self.q_lower + margin), 0.0)
        to_upper = np.maximum((self.q_upper - margin) - self.q, 0.0)
        return (half_step - np.sqrt(half_step**2 + 2 * accel * to_lower),
                np.sqrt(half_step**2 + 2 * accel * to_upper) - half_step)

    def _stop_velocity(self) -> np.ndarray:
        """Next joint velocity of a controlled stop: the vector shrinks as a whole at the
        tightest joint's max acceleration (joints nearer a limit brake harder if need be)."""
        accel = np.asarray(self.parameters.max_acceleration)
        return self.limit_velocity(rate_limit_whole(self.dq, self._zero, accel, self.dt))

    def _cartesian_steps(self, count: int) -> None:
        """``count`` Cartesian steps in the kernel (``cartesian_kernel.cartesian_steps``: the
        Jacobian, its SVD, the DLS with the slow-down, sigma on the line or the blend, the safety
        net and the integration), stopping early at a fixed point as ``advance`` does."""
        q, dq = self.q.copy(), self.dq.copy()  # new arrays, as every step made them
        cartesian_steps(q, dq, self._twist, count, *self._kernel_arguments)
        self.q, self.dq = q, dq
        state = self._state.tolist()
        self.condition, self.speed_scale, self.twist_scale = state[CONDITION], state[SPEED_SCALE], \
            state[TWIST_SCALE]
        self.blending = state[BLENDING] != 0.0

    def step(self) -> None:
        """One internal step of 1 / rate s: command -> limits -> integration (the tool pose and
        gravity torques of the new q are computed when read: ``tool_pose``, ``effort``)."""
        if self.stopping:
            dq = self._stop_velocity()
        elif self.parameters.mode == 'cartesian':
            self._cartesian_steps(1)
            return
        else:
            self._joint_steps(1)
            return
        # Safety net: nothing moves further into a margin or beyond the URDF speeds.
        self.dq = self.limit_velocity(dq, braking=False)
        self.q = np.clip(self.q + self.dq * self.dt, self.q_lower, self.q_upper)

    def _joint_steps(self, count: int) -> None:
        """``count`` steps in the joint modes, on Python floats: per joint the same IEEE
        operations, in the same order, as the array form (``limit_velocity(desired_velocity())``,
        ``rate_limit`` at the max accelerations, ``limit_velocity(braking=False)``, the clipped
        integration), without numpy's per-call cost on 7-element arrays (tested equal, bit for
        bit, with the array form). A joint with no desired velocity and at rest stays exactly
        where it is (every bound lets 0 through), so it is skipped.

        A step whose moving joints are all far from their limits (``_free_lower`` < q <
        ``_free_upper``: there every braking bound exceeds the URDF speed, and no margin stop
        applies) and asked for no more than their URDF speeds is the rate limit and the
        integration alone: the bounds it skips would let every value through unchanged, so
        the result is the same bits."""
        q, dq = self.q.tolist(), self.dq.tolist()
        limit, accel_step, dt = self._dq_limit_list, self._accel_step, self.dt
        low, high = self._q_lower_list, self._q_upper_list
        free_lower, free_upper = self._free_lower, self._free_upper
        desired_velocity, free_moves = self._desired_function()
        joints = range(7)
        done = 0
        while done < count:
            if free_moves is not None:
                done += free_moves(q, dq, count - done)
                if done == count:
                    break
            done += 1
            desired = desired_velocity(q)
            active = [i for i in joints if desired[i] != 0.0 or dq[i] != 0.0]
            if not active:
                dq = [0.0] * 7  # -0.0 velocities become 0.0, as the array form gives
                continue
            for i in active:
                if not (free_lower[i] < q[i] < free_upper[i] and -limit[i] <= desired[i] <= limit[i]):
                    break
            else:  # far from every limit: the rate limit, then the integration
                stepped = []
                for i in active:
                    v = dq[i] + min(max(desired[i] - dq[i], -accel_step[i]), accel_step[i])
                    if abs(v) > limit[i]:
                        break
                    stepped.append(v)
                else:
                    dq = [0.0] * 7
                    for i, v in zip(active, stepped, strict=True):
                        dq[i] = v
                        q[i] = min(max(q[i] + v * dt, low[i]), high[i])
                    continue
            dq = self._limited_step(q, dq, desired, active)
        self.dq = np.array(dq)
        self.q = np.array(q)

    def _limited_step(self, q: list[float], dq: list[float], desired: list[float], active: list[int]
                      ) -> list[float]:
        """One step of ``_joint_steps`` with every limit evaluated: q updated in place, the new
        joint velocities returned."""
        lower_edge, upper_edge, limit = self._lower_edge, self._upper_edge, self._dq_limit_list
        half, half2, two_accel = self._half_step, self._half_step2, self._two_accel
        accel_step, dt, low, high = self._accel_step, self.dt, self._q_lower_list, self._q_upper_list
        sqrt = math.sqrt
        limited = []
        for i in active:  # braking curves, then the margin stop
            qi = q[i]
            v = max(desired[i], half[i] - sqrt(half2[i] + two_accel[i] * max(qi - lower_edge[i], 0.0)))
            v = min(v, sqrt(half2[i] + two_accel[i] * max(upper_edge[i] - qi, 0.0)) - half[i])
            if (qi <= lower_edge[i] and v < 0) or (qi >= upper_edge[i] and v > 0):
                v = 0.0
            limited.append(v)
        ratio = max([abs(v) / limit[i] for i, v in zip(active, limited, strict=True)])
        stepped = []
        for i, v in zip(active, limited, strict=True):  # URDF speeds, then the acceleration limit
            if ratio > 1.0:
                v = v / ratio
            v = dq[i] + min(max(v - dq[i], -accel_step[i]), accel_step[i])
            qi = q[i]  # the safety net's margin stop
            if (qi <= lower_edge[i] and v < 0) or (qi >= upper_edge[i] and v > 0):
                v = 0.0
            stepped.append(v)
        ratio = max([abs(v) / limit[i] for i, v in zip(active, stepped, strict=True)])
        dq = [0.0] * 7
        for i, v in zip(active, stepped, strict=True):
            if ratio > 1.0:
                v = v / ratio
            dq[i] = v
            q[i] = min(max(q[i] + v * dt, low[i]), high[i])
        return dq

    def _desired_function(self):
        """``desired_velocity()`` as a function of q (floats) for ``_joint_steps``: the same
        operations; what does not change between internal steps is read once."""
        p = self.parameters
        base = self._joint_velocity.tolist()
        targets = self._target_position.tolist()
        finite = [math.isfinite(t) for t in targets]
        if not any(finite):
            return (lambda q: base), self._single_axis_free_steps(base, None)
        if p.mode != 'planar':
            speed, gain = p.single_joint_speed, p.position_gain
            held = [j for j in range(7) if finite[j]]

            def position_tracking(q: list[float]) -> list[float]:
                desired = list(base)
                for j in held:
                    desired[j] = min(max(gain * (targets[j] - q[j]), -speed), speed)
                return desired
            axis_target = targets[self.axis_joints[0]] if held == list(self.axis_joints) else None
            free = self._single_axis_free_steps(base, axis_target) if held == list(self.axis_joints) else None
            return position_tracking, free
        joints, gain, dt = self.axis_joints, p.position_gain, self.dt
        # With every axis's target set the goal is the same all along this run of steps, so a
        # finished move compared with it once needs no second comparison.
        goal_fixed = all(finite[j] for j in joints)
        compared: list[MinimumJerkMove | None] = [None]

        def minimum_jerk(q: list[float]) -> list[float]:
            move = self._move
            if move is None or (move.finished and move is not compared[0]):
                goal = [targets[j] if finite[j] else q[j] for j in joints]
                if move is None or max(abs(g - m) for g, m in zip(goal, move.goal.tolist(),
                                                                      strict=True)) > 1e-6:
                    move = self._move = MinimumJerkMove(np.array([q[j] for j in joints]), np.array(goal),
                                                        p.move_duration)
                elif goal_fixed:
                    compared[0] = move
            shape, rate = move.advance_shape(dt)
            desired = list(base)
            for j, start, span in zip(joints, move.start_values, move.span_values, strict=True):
                # velocity + gain (position - q), as ``advance_values`` gives them
                desired[j] = span * rate + gain * ((start + span * shape) - q[j])
            return desired

        others = [j for j in range(7) if j not in joints]
        (j1, j2), duration = joints, p.move_duration
        lower1, lower2 = self._free_lower[j1], self._free_lower[j2]
        upper1, upper2 = self._free_upper[j1], self._free_upper[j2]
        limit1, limit2 = self._dq_limit_list[j1], self._dq_limit_list[j2]
        step1, step2 = self._accel_step[j1], self._accel_step[j2]
        low1, low2, high1, high2 = self._q_lower_list[j1], self._q_lower_list[j2], \
            self._q_upper_list[j1], self._q_upper_list[j2]

        def free_moves(q: list[float], dq: list[float], count: int) -> int:
            """Up to ``count`` steps of the move in progress while both axes stay free (see
            ``_joint_steps``) and the other joints rest: ``minimum_jerk`` and the free step
            written out for the two axes, the same operations, compiled
            (``joint_kernel.planar_free_moves``). Returns how many ran (q, dq and the move
            advanced by them); the step it stopped at is left to the general one."""
            move = self._move
            if (move is None or (move.finished and move is not compared[0]) or not goal_fixed
                    or any(dq[j] != 0.0 or base[j] != 0.0 for j in others)):
                return 0
            a1, a2 = move.start_values
            s1, s2 = move.span_values
            constants = [a1, a2, s1, s2, duration, dt, gain, lower1, lower2, upper1, upper2, limit1, limit2,
                         step1, step2, low1, low2, high1, high2]
            state = np.array([q[j1], q[j2], dq[j1], dq[j2], move.elapsed])
            done = planar_free_moves(state, np.array(constants), count, move is compared[0])
            q[j1], q[j2], dq[j1], dq[j2], move.elapsed = state.tolist()
            return done
        return minimum_jerk, (free_moves if len(joints) == 2 else None)

    def _single_axis_free_steps(self, base: list[float], target: float | None):
        """For one axis (``joint_velocity`` mode): the free steps of ``_joint_steps`` written
        out for the axis's joint while it stays free and the other joints rest, its desired
        velocity the commanded one (``target`` None) or the position tracking of
        ``position_tracking``, the same operations, compiled
        (``joint_kernel.single_axis_free_steps``). None with more than one axis."""
        if len(self.axis_joints) != 1:
            return None
        p, (j,), dt = self.parameters, self.axis_joints, self.dt
        others = [i for i in range(7) if i != j]
        lower, upper, limit = self._free_lower[j], self._free_upper[j], self._dq_limit_list[j]
        step, low, high = self._accel_step[j], self._q_lower_list[j], self._q_upper_list[j]
        speed, gain, velocity = p.single_joint_speed, p.position_gain, base[j]
        # as ``joint_kernel.single_axis_free_steps`` reads them (a NaN target: velocity mode)
        constants = np.array([velocity, math.nan if target is None else target, speed, gain, lower, upper,
                              limit, step, dt, low, high])

        def free_steps(q: list[float], dq: list[float], count: int) -> int:
            if any(dq[i] != 0.0 or base[i] != 0.0 for i in others):
                return 0
            state = np.array([q[j], dq[j]])
            done = single_axis_free_steps(state, constants, count)
            q[j], dq[j] = state.tolist()
            return done
        return free_steps

    @property
    def effort(self) -> np.ndarray:
        """Gravity torques at q (N m; RNEA with zero dq, ddq), computed once per new q."""
        self.update_kinematics()
        return self._effort

    def update_kinematics(self) -> None:
        """Tool pose (forward kinematics) and gravity torques (RNEA with zero dq, ddq) at q,
        unless they are those of this q already."""
        q = self.q.tolist()  # a list compares faster than an array (the same == per joint)
        if q == self._kinematics_q:
            return
        pin.forwardKinematics(self.model, self.data, self.q)
        pin.updateFramePlacement(self.model, self.data, self.tool_frame)
        self._effort = pin.rnea(self.model, self.data, self.q, self._zero, self._zero).copy()
        self._kinematics_q = q

    def advance(self, seconds: float) -> int:
        """Run as many internal steps as fit in ``seconds``; return how many ran.

        In a stop and in the Cartesian mode a step is a function of q and dq alone (the twist
        is fixed between commands; the values it leaves in ``condition``, ``speed_scale``,
        ``twist_scale`` and ``blending`` depend on q, dq and the twist only), so a step that
        leaves q and dq bit for bit as they were (a finished stop, a zero twist at rest, a
        halt) would do so again: the remaining steps are skipped, with the same result as
        running them (tested against running every step)."""
        steps = round(seconds / self.dt)
        if not self.stopping and self.parameters.mode != 'cartesian':
            self._joint_steps(steps)  # the steps of ``step``, on floats throughout
            return steps
        if not self.stopping:
            self._cartesian_steps(steps)  # the kernel stops at a fixed point itself
            return steps
        if self.dq.tobytes() == self._zero_bytes:
            return steps  # stopped: a stop step from dq = +0.0 at rest gives dq = +0.0, q as it is
        for _ in range(steps):
            before = self.q.tobytes() + self.dq.tobytes()
            self.step()
            if self.q.tobytes() + self.dq.tobytes() == before:
                break  # a fixed point of the step
        return steps

    def tool_pose(self) -> pin.SE3:
        """Tool frame (``panda_hand_tcp``) in the base frame."""
        self.update_kinematics()
        return self.data.oMf[self.tool_frame]
