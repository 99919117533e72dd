"""Validation of incoming SrlCommand messages shared by the robots and the mux (no rclpy)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from srl_common.conversions import InvalidMessage, command_arrays, stamp_to_nanoseconds


def checked_command(msg: Any, now_ns: int, max_age: float) -> tuple[np.ndarray, np.ndarray]:
    """``(modes, values)`` of a command that may be acted on, else ``InvalidMessage``.

    Adds to ``command_arrays`` (causes length, mode, non_finite, range) the causes
    ``duplicate_dof`` (a DoF named twice: which value would count?), ``non_finite`` for a
    target that is not finite, and ``stale``: a stamp more than ``max_age`` s older than
    ``now_ns`` (0 disables) or in the future by more than that.
    """
    modes, values = command_arrays(msg)
    if len(set(msg.dof_names)) != len(msg.dof_names):
        raise InvalidMessage('duplicate_dof', f'command names a DoF twice: {list(msg.dof_names)}')
    if msg.has_target and not all(math.isfinite(v) for v in (msg.target.x, msg.target.y, msg.target.z)):
        raise InvalidMessage('non_finite', 'command target contains NaN or infinity')
    if max_age > 0:
        age = (now_ns - stamp_to_nanoseconds(msg.header.stamp)) * 1e-9
        if abs(age) > max_age:
            raise InvalidMessage(
                'stale', f'command stamp is {age:.3f} s from the node clock (limit {max_age} s); '
                'check use_sim_time and the decoder clock')
    return modes, values
