"""The workspace's numba configuration keeps IEEE arithmetic as written."""

import math
from fractions import Fraction

import numpy as np

from srl_common.compiled import kernel


@kernel
def _multiply_add(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    out = np.empty_like(a)
    for i in range(a.size):
        out[i] = a[i] * b[i] + c[i]
    return out


@kernel
def _sum_in_order(values: np.ndarray) -> float:
    total = 0.0
    for value in values:
        total += value
    return total


@kernel
def _divide(a: float, b: float) -> float:
    return a / b


def test_a_multiply_add_is_rounded_twice_not_fused():
    # 1 + 2^-30 squared minus (1 + 2^-29): the exact product's 2^-60 is lost when the product is
    # rounded first (what the source says) and kept by a fused multiply-add.
    a = np.full(64, 1.0 + 2.0**-30)
    c = np.full(64, -(1.0 + 2.0**-29))
    out = _multiply_add(a, a, c)
    assert (out == a[0] * a[0] + c[0]).all()
    assert (out == 0.0).all()
    exact = Fraction(a[0]) * Fraction(a[0]) + Fraction(c[0])
    assert exact == Fraction(2)**-60  # what contraction (one rounding of the exact value) gives


def test_a_sum_is_added_in_source_order():
    # Reassociated (pairwise or vectorised) sums of these give 1.0 or 2.0; in order, 0.0.
    values = np.array([1.0, 1e100, 1.0, -1e100] * 16)
    python_total = 0.0
    for value in values:
        python_total += value
    assert _sum_in_order(values) == python_total == 0.0


def test_division_by_zero_gives_numpys_values_not_an_exception():
    assert _divide(1.0, 0.0) == math.inf
    assert _divide(-1.0, 0.0) == -math.inf
    assert math.isnan(_divide(0.0, 0.0))
