"""Compiled numeric kernels: the workspace's one numba configuration (no rclpy).

A hot loop that numpy cannot vectorise (a recursion over samples, a 1 kHz joint step) is
written once as a plain Python function over floats and arrays and compiled with ``kernel``.
The same compiled function runs in the node and in the offline core, so live and offline
stay one path.

The configuration keeps IEEE semantics, so a kernel computes what its source says on every CPU:
- no ``fastmath``: no reassociation, no fused multiply-add contraction, NaN and infinities kept;
  numba may vectorise a loop over independent elements, never reorder one element's operations;
- ``error_model='numpy'``: a division by zero gives inf or NaN as numpy does, not an exception;
- ``cache=True``: the machine code is kept next to the module (or in numba's user cache when that
  folder is read-only), so a node compiles a kernel once per machine, not at every start.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import numba

__all__ = ['kernel']

Function = TypeVar('Function', bound=Callable)


def kernel(function: Function) -> Function:
    """``function`` compiled to machine code on its first call (per argument types)."""
    return numba.njit(cache=True, nogil=True, error_model='numpy', fastmath=False)(function)
