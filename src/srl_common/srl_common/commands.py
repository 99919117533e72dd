"""What a decoder publishes on ``srl/command``, as plain data (no rclpy, no rosbags).

A runner returns ``CommandOutput``; the live node writes it into an rclpy ``SrlCommand``
(``fill_command_message``) and the offline core into a rosbags one (the same function: it
sets fields by name, with the sequence type each message class takes), so both publish the
same command from the same decision.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from srl_common.conversions import set_stamp, to_float64_sequence, to_uint8_sequence


@dataclass(frozen=True)
class CommandOutput:
    """One ``SrlCommand``: stamp of the newest sample it was decoded from, values per DoF."""

    stamp_ns: int
    source: str
    dof_names: tuple[str, ...]
    dof_modes: tuple[int, ...]
    values: np.ndarray
    valid: bool
    confidence: float = 1.0
    frame_id: str = ''
    target_id: str = ''
    target: np.ndarray | None = field(default=None)  # m, in frame_id; None: no target

    @classmethod
    def make(cls, stamp_ns: int, source: str, dof_names: Sequence[str], dof_modes: Sequence[int],
             values: Any, valid: bool, confidence: float | None = None, **extra: Any) -> CommandOutput:
        return cls(int(stamp_ns), source, tuple(dof_names), tuple(int(m) for m in dof_modes),
                   np.asarray(values, dtype=np.float64).reshape(-1), bool(valid),
                   (1.0 if valid else 0.0) if confidence is None else float(confidence), **extra)


def fill_command_message(msg: Any, command: CommandOutput, numpy_sequences: bool = False) -> Any:
    """Write ``command`` into an ``SrlCommand`` (rclpy, or rosbags with ``numpy_sequences``).

    Every field is written (a command without a target zeroes ``target``), so a node may fill
    and publish one message over and over (publishing copies it): constructing an rclpy
    ``SrlCommand`` per command costs more than filling it.
    """
    set_stamp(msg.header.stamp, command.stamp_ns)
    msg.header.frame_id = command.frame_id
    msg.source = command.source
    msg.dof_names = list(command.dof_names)
    if numpy_sequences:
        msg.dof_modes = np.array(command.dof_modes, dtype=np.uint8)
        msg.values = np.array(command.values, dtype=np.float64)
    else:
        msg.dof_modes = to_uint8_sequence(command.dof_modes)
        msg.values = to_float64_sequence(command.values)
    msg.valid = command.valid
    msg.confidence = np.float32(command.confidence) if numpy_sequences else float(command.confidence)
    msg.has_target = command.target is not None
    msg.target_id = command.target_id
    if command.target is not None:
        msg.target.x, msg.target.y, msg.target.z = (float(v) for v in command.target)
    else:
        msg.target.x = msg.target.y = msg.target.z = 0.0
    return msg
