"""One arm sample (q, q-dot) from a JointState, live (rclpy) or from a bag (rosbags).

Joints are matched by name; velocities come from the message's ``velocity`` field or from
the constant-velocity Kalman filter, by ``velocity_source``: ``auto`` (the message when it
fills the field), ``message`` (required) or ``kalman``. The filter is updated with every
sample either way, so switching source never starts it cold.

rosbags' float64 arrays are read directly with one compiled pass over the values (gather,
finite and plausible), the same values ``JointNameMap.read`` returns; a message it would refuse
(or of another type) goes through ``JointNameMap.read``, so the refusals are its own
(``test_ikns_samples``).
"""

from __future__ import annotations

from array import array
from typing import Any

import numpy as np

from ikns_node.core.velocity import JointVelocityEstimator
from srl_common.compiled import kernel
from srl_common.conversions import (
    PLAUSIBLE_JOINT_POSITION_RAD,
    PLAUSIBLE_JOINT_VELOCITY_RAD_S,
    InvalidMessage,
    JointNameMap,
)

VELOCITY_SOURCES = ('auto', 'message', 'kalman')


@kernel
def _within(values: np.ndarray, index: np.ndarray, limit: float, out: np.ndarray) -> bool:
    """out = values[index]; True when every value is finite and |value| <= limit."""
    good = True
    for i in range(index.shape[0]):
        value = values[index[i]]
        out[i] = value
        good = good and abs(value) <= limit  # False for NaN and infinity
    return good


def _read(joint_map: JointNameMap, msg: Any, field: str, limit: float, required: bool) -> np.ndarray | None:
    """``joint_map.read(msg, field, required=required, limit=limit)``: a float64 array of one
    value per name (rosbags' messages; rclpy's ``array('d')`` as a view) read directly, the
    checks compiled; anything else, or a value that fails a check, through ``JointNameMap.read``
    itself (its result, or its error)."""
    values = getattr(msg, field, None)
    if type(values) is array and values.typecode == 'd' and len(values):  # rclpy's float64[]
        values = np.frombuffer(values, dtype=np.float64)
    if type(values) is np.ndarray and values.dtype == np.float64 and values.ndim == 1 and (
            values.size == len(msg.name) and values.size):
        index = joint_map.indices(msg.name)
        out = np.empty(index.size)
        if _within(values, index, limit, out):
            return out
    return joint_map.read(msg, field, required=required, limit=limit)


def warm_up() -> None:
    """Compile (or load from numba's cache) the reading kernel (at configure)."""
    _within(np.zeros(1), np.zeros(1, dtype=np.intp), 1.0, np.empty(1))


def read_arm_sample(joint_map: JointNameMap, estimator: JointVelocityEstimator, msg: Any,
                    stamp_ns: int, velocity_source: str) -> tuple[np.ndarray, np.ndarray]:
    """(q, q-dot) in ``joint_map`` order, rad and rad/s.

    Raises ``InvalidMessage`` (causes of ``JointNameMap.read``; velocity causes prefixed
    ``velocity_``).
    """
    q = _read(joint_map, msg, 'position', PLAUSIBLE_JOINT_POSITION_RAD, True)
    estimate = estimator.update(stamp_ns * 1e-9, q)
    if velocity_source == 'kalman' or (velocity_source == 'auto' and len(msg.velocity) == 0):
        return q, estimate
    try:
        qdot = _read(joint_map, msg, 'velocity', PLAUSIBLE_JOINT_VELOCITY_RAD_S, velocity_source == 'message')
    except InvalidMessage as error:
        raise InvalidMessage('velocity_' + error.cause, str(error)) from None
    return q, (estimate if qdot is None else qdot)
