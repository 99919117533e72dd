"""Robot-state messages to the quantities the encoders use (no rclpy).

Reads fields by name, so a live rclpy message and a rosbags dataclass work alike.
Kinematic encoding: end-effector coordinates (``x``, ``y``, ``z`` of a
``geometry_msgs/PoseStamped`` position, in m, in the pose's frame). Dynamic encoding: joint
efforts (N m) of a ``sensor_msgs/JointState``, matched by joint name. Values no robot arm can
have are implausible (cause ``implausible``): a position beyond 1 km of the frame's origin,
an effort beyond 10 kN m, and for the encoded joints an angle beyond 4 pi rad or a velocity
beyond 100 rad/s (``srl_common.conversions``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from srl_common.conversions import (
    PLAUSIBLE_JOINT_POSITION_RAD,
    PLAUSIBLE_JOINT_VELOCITY_RAD_S,
    InvalidMessage,
    JointNameMap,
)

AXES = ('x', 'y', 'z')
#: Plausibility limits: 1 km from the pose frame's origin (a workspace is metres), 10 kN m (the
#: Panda's largest joint torque is 87 N m, industrial arms' a few kN m).
PLAUSIBLE_POSITION_M = 1000.0
PLAUSIBLE_EFFORT_NM = 10_000.0


def end_effector_position(pose_stamped: Any) -> np.ndarray:
    """Position (m) of a ``PoseStamped``; ``InvalidMessage`` (``non_finite``) on NaN."""
    return np.array(end_effector_values(pose_stamped))


def end_effector_values(pose_stamped: Any) -> list[float]:
    """``end_effector_position`` as three Python floats (the checks on floats: numpy's per-call
    cost would be most of the work on three values; ``math.isfinite`` and ``abs`` are exact)."""
    point = pose_stamped.pose.position
    x, y, z = float(point.x), float(point.y), float(point.z)
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        raise InvalidMessage('non_finite_pose', 'end-effector pose contains NaN or infinity')
    if max(abs(x), abs(y), abs(z)) > PLAUSIBLE_POSITION_M:
        raise InvalidMessage('implausible', f'end-effector position {[x, y, z]} m is beyond the '
                             f'plausible {PLAUSIBLE_POSITION_M:g} m from its frame\'s origin: dropped')
    return [x, y, z]


def axis_indices(axes: Sequence[str]) -> np.ndarray:
    """Indices into (x, y, z) of the kinematic encoding's axes, one per motor pair."""
    unknown = [axis for axis in axes if axis not in AXES]
    if unknown:
        raise ValueError(f'unknown end-effector axes {unknown}; use x, y or z')
    return np.array([AXES.index(axis) for axis in axes], dtype=np.intp)


class JointEfforts:
    """Efforts (N m) of the named joints from a ``JointState``, in the configured order."""

    def __init__(self, joint_names: Sequence[str]) -> None:
        self.names = JointNameMap(joint_names)

    def read(self, joint_state: Any) -> np.ndarray:
        """Raises ``InvalidMessage`` (``missing_effort``, ``missing_joint``, ``length``,
        ``non_finite``, ``implausible``) when the efforts cannot be used; the encoded joints'
        positions and velocities, when the message has them, must be plausible too."""
        if len(joint_state.effort) == 0:
            raise InvalidMessage('missing_effort', 'joint state carries no efforts; the dynamic '
                                 'encoding needs the joint torques')
        efforts = self.names.read(joint_state, 'effort', limit=PLAUSIBLE_EFFORT_NM)
        # A source whose angles are absurd is broken: its torques are not to be trusted either.
        self.names.read(joint_state, 'position', required=False, limit=PLAUSIBLE_JOINT_POSITION_RAD)
        self.names.read(joint_state, 'velocity', required=False, limit=PLAUSIBLE_JOINT_VELOCITY_RAD_S)
        return efforts
