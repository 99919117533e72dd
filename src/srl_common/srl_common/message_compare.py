"""Compare recorded or generated messages as a contract, not as bytes (no rclpy).

Floating-point results of libm, BLAS, numpy's SIMD kernels and Pinocchio differ in their last
bits between CPUs, so a bag generated on one machine is not byte-identical to the same
generator's output on another. What is a contract is compared exactly: topics, log times,
message types, stamps, names, strings, integers and booleans, sequence lengths. Floats are
compared within a tolerance that is physically meaningless: |a - b| <= ``atol`` +
``rtol`` * |b|, with ``FLOAT64_ATOL`` = 1e-9 (rad, m, s, N or a normalised value: all the
workspace's float fields are SI or normalised) and ``FLOAT64_RTOL`` = 1e-9, and float32
fields within a few float32 ulps (``FLOAT32_RTOL``), since a float64 result that differs
in its last bit can round to a neighbouring float32.

Messages are rosbags dataclasses (a bag read with ``srl_common.bags``, or a generator's
output) or any dataclass tree with numpy arrays for sequences.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

FLOAT64_ATOL = 1e-9
FLOAT64_RTOL = 1e-9
FLOAT32_RTOL = 4 * float(np.finfo(np.float32).eps)

#: ``(topic, log time ns, message)``, as ``SessionBag.messages()`` yields them.
Row = tuple[str, int, Any]


def _float_differs(a: np.ndarray, b: np.ndarray, atol: float, rtol: float) -> np.ndarray:
    if a.dtype == np.float32 or b.dtype == np.float32:
        rtol, atol = max(rtol, FLOAT32_RTOL), max(atol, float(np.finfo(np.float32).tiny))
    a64, b64 = a.astype(np.float64), b.astype(np.float64)
    same_special = (np.isnan(a64) & np.isnan(b64)) | (np.isinf(a64) & (a64 == b64))
    with np.errstate(invalid='ignore'):
        close = np.abs(a64 - b64) <= atol + rtol * np.abs(b64)
    return ~(close | same_special)


def _is_float(value: Any) -> bool:
    return isinstance(value, (float, np.floating)) and not isinstance(value, bool)


def differences(expected: Any, actual: Any, path: str = 'msg', atol: float = FLOAT64_ATOL,
                rtol: float = FLOAT64_RTOL, limit: int = 10, types: bool = False) -> list[str]:
    """Where ``actual`` differs from ``expected`` beyond the contract (at most ``limit`` lines).

    ``types``: also the Python type of every value and the dtype of every array, for a rewrite
    that must build the very same message as the code it replaces (``float`` not ``np.float64``).
    """
    found: list[str] = []

    def walk(a: Any, b: Any, where: str) -> None:
        if len(found) >= limit:
            return
        if types and (type(a) is not type(b) or (isinstance(a, np.ndarray) and a.dtype != b.dtype)):
            found.append(f'{where}: {type(a).__name__} {getattr(a, "dtype", "")} != '
                         f'{type(b).__name__} {getattr(b, "dtype", "")}')
            return
        if dataclasses.is_dataclass(a) and not isinstance(a, type):
            if type(a).__name__ != type(b).__name__ or getattr(a, '__msgtype__', None) != getattr(
                    b, '__msgtype__', None):
                found.append(f'{where}: type {type(a).__name__} != {type(b).__name__}')
                return
            for f in dataclasses.fields(a):
                walk(getattr(a, f.name), getattr(b, f.name), f'{where}.{f.name}')
            return
        if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
            a_arr, b_arr = np.asarray(a), np.asarray(b)
            if a_arr.shape != b_arr.shape:
                found.append(f'{where}: shape {a_arr.shape} != {b_arr.shape}')
            elif a_arr.dtype.kind == 'f' or b_arr.dtype.kind == 'f':
                bad = np.flatnonzero(_float_differs(a_arr.reshape(-1), b_arr.reshape(-1), atol, rtol))
                if bad.size:
                    i = int(bad[0])
                    x, y = a_arr.reshape(-1)[i].item(), b_arr.reshape(-1)[i].item()
                    found.append(f'{where}[{i}]: {x!r} != {y!r} '
                                 f'({bad.size} elements beyond atol {atol:g} + rtol {rtol:g})')
            elif a_arr.dtype.kind == 'O' or b_arr.dtype.kind == 'O':
                walk(list(a_arr), list(b_arr), where)
            elif not np.array_equal(a_arr, b_arr):
                found.append(f'{where}: {a_arr!r} != {b_arr!r}')
            return
        if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
            if len(a) != len(b):
                found.append(f'{where}: length {len(a)} != {len(b)}')
                return
            for i, (x, y) in enumerate(zip(a, b, strict=True)):
                walk(x, y, f'{where}[{i}]')
            return
        if _is_float(a) and _is_float(b):
            if _float_differs(np.asarray([a], dtype=np.asarray(a).dtype),
                              np.asarray([b], dtype=np.asarray(b).dtype), atol, rtol)[0]:
                found.append(f'{where}: {a!r} != {b!r} (beyond atol {atol:g} + rtol {rtol:g})')
            return
        if type(a) is not type(b) and not (_is_float(a) or _is_float(b)) and not (
                isinstance(a, (int, np.integer)) and isinstance(b, (int, np.integer))):
            found.append(f'{where}: {a!r} ({type(a).__name__}) != {b!r} ({type(b).__name__})')
        elif a != b:
            found.append(f'{where}: {a!r} != {b!r}')

    walk(expected, actual, path)
    return found


def assert_built_alike(expected: Any, actual: Any, where: str = 'msg') -> None:
    """Raise ``AssertionError`` where ``actual`` was built unlike ``expected``: another type,
    dtype, length or exact value, or a float beyond the contract's tolerance (a rewrite may sum
    in another order; numpy's SIMD kernels round differently between CPUs and memory layouts)."""
    found = differences(expected, actual, where, types=True, limit=3)
    if found:
        raise AssertionError('built differently:\n  ' + '\n  '.join(found))


def assert_messages_match(expected: Sequence[Row], actual: Sequence[Row], atol: float = FLOAT64_ATOL,
                          rtol: float = FLOAT64_RTOL) -> None:
    """Raise ``AssertionError`` naming the first rows that break the contract."""
    if len(expected) != len(actual):
        counts = {}
        for topic, _, _ in expected:
            counts.setdefault(topic, [0, 0])[0] += 1
        for topic, _, _ in actual:
            counts.setdefault(topic, [0, 0])[1] += 1
        raise AssertionError(f'{len(expected)} messages expected, {len(actual)} given; per topic '
                             f'(expected, given): {counts}')
    problems: list[str] = []
    for index, ((topic_a, time_a, msg_a), (topic_b, time_b, msg_b)) in enumerate(
            zip(expected, actual, strict=True)):
        where = f'message {index} ({topic_a})'
        if (topic_a, time_a) != (topic_b, time_b):
            problems.append(f'{where}: (topic, log time) {(topic_a, time_a)} != {(topic_b, time_b)}')
        else:
            problems.extend(differences(msg_a, msg_b, where, atol, rtol, limit=3))
        if len(problems) >= 5:
            break
    if problems:
        raise AssertionError('messages differ beyond the contract:\n  ' + '\n  '.join(problems))


def map_floats(msg: Any, change: Callable[[np.ndarray], np.ndarray]) -> Any:
    """A copy of ``msg`` with every floating-point field passed through ``change`` (arrays in,
    arrays out, dtype kept): to simulate another CPU's last bits in a test."""
    if dataclasses.is_dataclass(msg) and not isinstance(msg, type):
        return dataclasses.replace(msg, **{f.name: map_floats(getattr(msg, f.name), change)
                                           for f in dataclasses.fields(msg)})
    if isinstance(msg, np.ndarray):
        if msg.dtype.kind == 'f':
            return change(msg.copy()).astype(msg.dtype)
        if msg.dtype.kind == 'O':
            return np.array([map_floats(m, change) for m in msg], dtype=object)
        return msg.copy()
    if isinstance(msg, list):
        return [map_floats(m, change) for m in msg]
    if _is_float(msg):
        dtype = np.asarray(msg).dtype
        value = change(np.asarray([msg], dtype=dtype)).astype(dtype)[0]
        return float(value) if isinstance(msg, float) else value
    return msg


def ulps_away(values: np.ndarray, ulps: int = 3) -> np.ndarray:
    """``values`` moved ``ulps`` representable floats towards +inf (``numpy.nextafter``)."""
    out = values
    for _ in range(ulps):
        out = np.nextafter(out, out.dtype.type(np.inf))
    return out
