"""
Phases ``f t`` reduced modulo 2 pi with double-double arithmetic, for phasors at any time.

A float64 phase ``f t`` is rounded to the spacing of floats near ``f t``: about 1e-11 rad at
``f t = 1e5``, which caps the accuracy of any value at large times. Here ``f t`` is formed as an
unevaluated sum of two floats (Dekker's exact products and Knuth's exact sums, no fused
multiply-add needed) and reduced modulo 2 pi before it is rounded, so the phase keeps an
absolute accuracy of about 1e-16 rad whatever ``t`` is. The frequency ``f`` is taken as the
exact binary value of its float; times are exact integers over an integer denominator (tick
indices and nanoseconds) or exact floats.
"""

from typing import Tuple

import numpy
from numpy.typing import ArrayLike, NDArray

Array = NDArray[numpy.float64]

_SPLITTER = 134217729.0  # 2**27 + 1: splits a float into two 26-bit halves
#: 2 pi as an unevaluated sum of two floats (error below 1e-32).
_TWO_PI_HIGH = 6.283185307179586
_TWO_PI_LOW = 2.4492935982947064e-16
#: Integers up to 2**63 are split at 2**31 so each part, and its products, stay exact.
_INTEGER_SPLIT = 2 ** 31


def _split(a: Array) -> Tuple[Array, Array]:
    scaled = _SPLITTER * a
    high = scaled - (scaled - a)
    return high, a - high


def _two_product(a: Array, b: Array) -> Tuple[Array, Array]:
    """Return ``(p, e)`` with ``p = fl(a b)`` and ``p + e = a b`` exactly."""
    product = a * b
    a_high, a_low = _split(a)
    b_high, b_low = _split(b)
    error = ((a_high * b_high - product) + a_high * b_low + a_low * b_high) + a_low * b_low
    return product, error


def _two_sum(a: Array, b: Array) -> Tuple[Array, Array]:
    """Return ``(s, e)`` with ``s = fl(a + b)`` and ``s + e = a + b`` exactly."""
    total = a + b
    part = total - a
    return total, (a - (total - part)) + (b - part)


def _reduce(high: Array, low: Array) -> Array:
    """Return ``high + low`` modulo 2 pi, in [-pi, pi] up to rounding, as one float."""
    turns = numpy.round(high / _TWO_PI_HIGH)
    turns_high, turns_low = _two_product(turns, numpy.full_like(turns, _TWO_PI_HIGH))
    # high and turns_high are within pi of each other: the difference is exact (Sterbenz).
    return ((high - turns_high) - turns_low) + (low - turns * _TWO_PI_LOW)


def phases_of_ratio(frequencies: ArrayLike, numerators: ArrayLike, denominator: int) -> Array:
    """
    Return ``f n / d`` modulo 2 pi for integer times ``n / d`` (e.g. ``h dt_ns / 2e9`` s).

    :param frequencies: f, shape (T,), rad/s.
    :param numerators: n, integers with ``|n| < 2**63``, shape (N,).
    :param denominator: d, a positive integer below 2**53.
    :returns: phases, shape (N, T), rad.
    """
    frequencies = numpy.asarray(frequencies, dtype=float)[None, :]
    numerators = numpy.asarray(numerators, dtype=numpy.int64)
    upper, lower = numpy.divmod(numerators, _INTEGER_SPLIT)  # both exact as floats
    upper_part = (upper.astype(float) * float(_INTEGER_SPLIT))[:, None]
    lower_part = lower.astype(float)[:, None]
    high_1, error_1 = _two_product(frequencies, upper_part)
    high_0, error_0 = _two_product(frequencies, lower_part)
    high, error = _two_sum(high_1, high_0)
    low = error + (error_1 + error_0)
    divisor = float(denominator)
    quotient = high / divisor
    back_high, back_low = _two_product(quotient, numpy.full_like(quotient, divisor))
    remainder = ((high - back_high) - back_low) + low
    return _reduce(quotient, remainder / divisor)


def phases_of_time(frequencies: ArrayLike, times: ArrayLike) -> Array:
    """
    Return ``f t`` modulo 2 pi for float times, each taken as its exact binary value.

    :param frequencies: f, shape (T,), rad/s.
    :param times: t, shape (N,), s.
    :returns: phases, shape (N, T), rad.
    """
    frequencies = numpy.asarray(frequencies, dtype=float)[None, :]
    times = numpy.asarray(times, dtype=float)[:, None]
    high, low = _two_product(frequencies, times)
    return _reduce(high, low)
