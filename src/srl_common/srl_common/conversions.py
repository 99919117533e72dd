"""Message <-> numpy conversion, the same for live rclpy messages and rosbags dataclasses.

Nothing here imports rclpy: functions read fields by name, so they accept a message from a
subscription, one deserialised from a bag by rosbags, or any object with the same fields.
Sequence fields are ``array.array`` in rclpy and ``numpy.ndarray`` in rosbags; both are read
through the buffer protocol without copying element by element (``tolist()`` costs ~50x more).
"""

from __future__ import annotations

import math
from array import array
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

import numpy as np

#: SrlCommand mode constants (mirrors srl_interfaces/msg/SrlCommand.msg).
MODE_POSITION = 0
MODE_VELOCITY = 1
#: The value range of each mode.
MODE_RANGES = {MODE_POSITION: (0.0, 1.0), MODE_VELOCITY: (-1.0, 1.0)}
_MAX_MODE = max(MODE_RANGES)


class InvalidMessage(ValueError):
    """A message that must not be acted on.

    ``cause`` is a short stable key (e.g. ``"non_finite"``) so that callers report each
    cause once; ``str(error)`` says what is wrong in words.
    """

    def __init__(self, cause: str, detail: str) -> None:
        super().__init__(detail)
        self.cause = cause


def stamp_to_seconds(stamp: Any) -> float:
    """Seconds since the epoch of a ``builtin_interfaces/Time`` (``sec`` + ``nanosec``)."""
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_to_nanoseconds(stamp: Any) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time``, exact for bag timestamps."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def set_stamp(stamp: Any, nanoseconds: int) -> None:
    """Write integer nanoseconds into a ``builtin_interfaces/Time`` in place."""
    stamp.sec, stamp.nanosec = divmod(int(nanoseconds), 1_000_000_000)


def as_float_array(sequence: Any) -> np.ndarray:
    """A float64 view of a message's float64 sequence field (no copy where possible)."""
    if isinstance(sequence, np.ndarray):
        return sequence.astype(np.float64, copy=False)
    if isinstance(sequence, array):
        return np.frombuffer(sequence, dtype=np.float64) if len(sequence) else np.empty(0)
    return np.asarray(sequence, dtype=np.float64)


def to_float64_sequence(values: Any) -> array:
    """An ``array('d')`` holding ``values``, for assigning to a float64[] field.

    One buffer copy (~7 us for 6144 values) instead of a per-element conversion.
    """
    contiguous = np.ascontiguousarray(values, dtype=np.float64)
    out = array('d')
    out.frombytes(contiguous.tobytes())
    return out


def to_uint8_sequence(values: Sequence[int]) -> bytes | array:
    """A value for a uint8[] field (``array('B')`` is accepted by rclpy and rosbags)."""
    return array('B', values)


def sample_block_to_array(
    msg: Any, *, expected_channels: int | None = None, expected_rate: float | None = None,
    rate_tolerance: float = 1e-6, finite: bool = True,
) -> np.ndarray:
    """Return the ``sample_count x channel_count`` samples of a ``SampleBlock``.

    Raises ``InvalidMessage`` (causes: ``empty``, ``shape``, ``channel_count``,
    ``sample_rate``, ``non_finite``) when the block must not be used. ``finite=False`` leaves
    the ``non_finite`` check to a caller that folds it into its own pass over the samples.
    """
    channels, samples = int(msg.channel_count), int(msg.sample_count)
    data = as_float_array(msg.data)
    if samples == 0 or data.size == 0:
        raise InvalidMessage('empty', 'sample block holds no samples')
    if channels == 0 or data.size != channels * samples:
        raise InvalidMessage(
            'shape',
            f'sample block has {data.size} values, expected sample_count x channel_count '
            f'= {samples} x {channels}')
    if expected_channels is not None and channels != expected_channels:
        raise InvalidMessage(
            'channel_count',
            f'sample block has {channels} channels, this node expects {expected_channels}')
    rate = float(msg.sample_rate)
    if not np.isfinite(rate) or rate <= 0.0:
        raise InvalidMessage('sample_rate', f'sample block rate {rate} Hz is not positive')
    if expected_rate is not None and abs(rate - expected_rate) > rate_tolerance * expected_rate:
        raise InvalidMessage(
            'sample_rate', f'sample block rate {rate} Hz, this node expects {expected_rate} Hz')
    block = data.reshape(samples, channels)
    if finite and not np.isfinite(block).all():
        raise InvalidMessage('non_finite', 'sample block contains NaN or infinite samples')
    return block


def fill_sample_block(msg: Any, samples: np.ndarray, sample_rate: float, sequence: int) -> Any:
    """Write an ``S x C`` array into a ``SampleBlock`` (header left to the caller)."""
    block = np.atleast_2d(samples)
    msg.sample_count, msg.channel_count = (int(n) for n in block.shape)
    msg.sample_rate = float(sample_rate)
    msg.sequence = int(sequence)
    msg.data = to_float64_sequence(block)
    return msg


#: Plausibility limits of joint states (human or robot, revolute joints): two turns either way
#: and 100 rad/s, far beyond any arm (a Panda joint turns at most 2.9 rad and 2.6 rad/s) yet
#: refusing a broken source's absurd finite values (1e300 rad) before they reach a decoder.
PLAUSIBLE_JOINT_POSITION_RAD = 4 * np.pi
PLAUSIBLE_JOINT_VELOCITY_RAD_S = 100.0


class JointNameMap:
    """Reads ``sensor_msgs/JointState`` fields in a fixed joint order, matched by name.

    Publishers may send joints in any order and include joints this node does not use;
    the index map is cached per distinct name list, so matching costs a dict look-up. The
    cache keeps the ``CACHE_SIZE`` most recently used lists (least recently used out), so a
    source that sends ever new name lists cannot grow the node's memory without bound.
    """

    CACHE_SIZE = 32

    def __init__(self, joint_names: Sequence[str]) -> None:
        if len(set(joint_names)) != len(joint_names):
            raise ValueError(f'joint names must be unique, got {list(joint_names)}')
        self.joint_names = tuple(joint_names)
        self._cache: OrderedDict[tuple[str, ...], np.ndarray] = OrderedDict()

    def indices(self, names: Sequence[str]) -> np.ndarray:
        """Index into the message arrays of each expected joint."""
        key = tuple(names)
        index = self._cache.get(key)
        if index is not None:
            self._cache.move_to_end(key)
            return index
        position = {name: i for i, name in enumerate(key)}
        missing = [name for name in self.joint_names if name not in position]
        if missing:
            raise InvalidMessage(
                'missing_joint', f'joint state lacks joints {missing} (has {list(key)})')
        index = np.array([position[name] for name in self.joint_names], dtype=np.intp)
        self._cache[key] = index
        if len(self._cache) > self.CACHE_SIZE:
            self._cache.popitem(last=False)
        return index

    def read(self, msg: Any, field: str = 'position', *, required: bool = True,
             limit: float | None = None) -> np.ndarray | None:
        """The ``field`` values (position, velocity, effort) in this map's joint order.

        Returns None for an empty (or, duck-typed, absent) optional field. With ``limit``, a value
        with |v| > limit is implausible. Raises ``InvalidMessage`` (causes: ``missing_joint``,
        ``length``, ``non_finite``, ``implausible``).
        """
        if not required and getattr(msg, field, None) is None:
            return None
        values = as_float_array(getattr(msg, field))
        if values.size == 0 and not required:
            return None
        if values.size != len(msg.name):
            raise InvalidMessage(
                'length', f'joint state has {len(msg.name)} names but {values.size} {field} values')
        out = values[self.indices(msg.name)]
        # One reduction for both checks: the largest |value| is NaN or infinite exactly when a
        # value is (max propagates NaN), else it is the figure the plausibility limit compares.
        peak = float(np.abs(out).max()) if out.size else 0.0
        if not math.isfinite(peak):
            raise InvalidMessage('non_finite', f'joint state {field} contains NaN or infinity')
        if limit is not None and peak > limit:
            raise InvalidMessage(
                'implausible', f'joint state |{field}| up to {peak:.4g} is above the '
                f'plausible {limit:.5g}: dropped (check the source\'s units and scaling)')
        return out


def command_arrays(msg: Any) -> tuple[np.ndarray, np.ndarray]:
    """Validated ``(dof_modes, values)`` of an ``SrlCommand``.

    Raises ``InvalidMessage`` (causes: ``length``, ``mode``, ``non_finite``, ``range``).
    A command with ``valid == False`` is well-formed; acting on it is the caller's choice.
    """
    values = as_float_array(msg.values)
    modes = np.frombuffer(bytes(msg.dof_modes), dtype=np.uint8) if len(msg.dof_modes) else (
        np.empty(0, dtype=np.uint8))
    if not (len(msg.dof_names) == modes.size == values.size):
        raise InvalidMessage(
            'length', f'command has {len(msg.dof_names)} dof_names, {modes.size} dof_modes and '
            f'{values.size} values; they must be equal')
    # A command holds a few DoFs: the checks run on Python numbers (numpy's per-call cost on
    # tiny arrays is ~10x the work); the modes are 0..n, so the largest one decides.
    mode_list, value_list = modes.tolist(), values.tolist()
    if mode_list and max(mode_list) > _MAX_MODE:
        raise InvalidMessage('mode', f'command has unknown dof_modes {sorted(set(mode_list))}')
    if not all(map(math.isfinite, value_list)):
        raise InvalidMessage('non_finite', 'command values contain NaN or infinity')
    for mode, value in zip(mode_list, value_list, strict=True):
        if value < (0.0 if mode == MODE_POSITION else -1.0) or value > 1.0:
            raise InvalidMessage('range', f'command values {values} outside their modes\' ranges')
    return modes, values


def fill_command(
    msg: Any, *, source: str, dof_names: Sequence[str], dof_modes: Sequence[int],
    values: Any, valid: bool = True, confidence: float = 1.0,
) -> Any:
    """Write an ``SrlCommand`` body (header and target left to the caller)."""
    msg.source = source
    msg.dof_names = list(dof_names)
    msg.dof_modes = to_uint8_sequence(dof_modes)
    msg.values = to_float64_sequence(values)
    msg.valid = bool(valid)
    msg.confidence = float(confidence)
    return msg
