"""One arm sample (q, q-dot) from a JointState, live (rclpy) or from a bag (rosbags).

Joints are matched by name; velocities come from the message's ``velocity`` field or from
the constant-velocity Kalman filter, by ``velocity_source``: ``auto`` (the message when it
fills the field), ``message`` (required) or ``kalman``. The filter is updated with every
sample either way, so switching source never starts it cold.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ikns_node.core.velocity import JointVelocityEstimator
from srl_common.conversions import (
    PLAUSIBLE_JOINT_POSITION_RAD,
    PLAUSIBLE_JOINT_VELOCITY_RAD_S,
    InvalidMessage,
    JointNameMap,
)

VELOCITY_SOURCES = ('auto', 'message', 'kalman')


def read_arm_sample(joint_map: JointNameMap, estimator: JointVelocityEstimator, msg: Any,
                    stamp_ns: int, velocity_source: str) -> tuple[np.ndarray, np.ndarray]:
    """(q, q-dot) in ``joint_map`` order, rad and rad/s.

    Raises ``InvalidMessage`` (causes of ``JointNameMap.read``; velocity causes prefixed
    ``velocity_``).
    """
    q = joint_map.read(msg, 'position', limit=PLAUSIBLE_JOINT_POSITION_RAD)
    estimate = estimator.update(stamp_ns * 1e-9, q)
    if velocity_source == 'kalman' or (velocity_source == 'auto' and len(msg.velocity) == 0):
        return q, estimate
    try:
        qdot = joint_map.read(msg, 'velocity', required=velocity_source == 'message',
                              limit=PLAUSIBLE_JOINT_VELOCITY_RAD_S)
    except InvalidMessage as error:
        raise InvalidMessage('velocity_' + error.cause, str(error)) from None
    return q, (estimate if qdot is None else qdot)
