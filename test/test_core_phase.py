"""Exact phase reduction (core/algebra/phase.py) against 50-digit mpmath."""

import math

import mpmath
import numpy
from quat_ref_node.core.algebra.phase import phases_of_ratio, phases_of_time

EPS = numpy.finfo(float).eps


def reduced(exact: mpmath.mpf) -> float:
    """Return ``exact`` modulo 2 pi in [-pi, pi], rounded once."""
    return float(exact - 2 * mpmath.pi * mpmath.nint(exact / (2 * mpmath.pi)))


def angular_distance(a: float, b: float) -> float:
    """Return |a - b| modulo 2 pi."""
    return abs(math.remainder(a - b, 2 * math.pi))


def test_integer_times_keep_full_precision_at_any_magnitude():
    """Phases f n / d for n up to 2**62 are within 2 ulp of pi of the 50-digit value."""
    rng = numpy.random.default_rng(5)
    frequencies = numpy.concatenate([rng.uniform(-100.0, 100.0, 6), [0.0, 1e-9, 1e4]])
    numerators = numpy.concatenate([rng.integers(-2**62, 2**62, 20, dtype=numpy.int64),
                                    numpy.array([0, 1, 2**62 - 1], dtype=numpy.int64)])
    denominator = 2_000_000_000
    got = phases_of_ratio(frequencies, numerators, denominator)
    worst = naive_worst = 0.0
    with mpmath.workdps(50):
        for i, n in enumerate(numerators.tolist()):
            for j, f in enumerate(frequencies.tolist()):
                exact = reduced(mpmath.mpf(f) * n / denominator)
                worst = max(worst, angular_distance(got[i, j], exact))
                naive_worst = max(naive_worst, angular_distance(f * (n / denominator), exact))
    assert worst <= 2 * EPS * math.pi
    assert naive_worst > 1e-6  # a float64 product f t loses that much at these times


def test_float_times_are_taken_exactly():
    """Phases f t for float t up to 1e9 s are within 2 ulp of pi of the 50-digit value."""
    rng = numpy.random.default_rng(6)
    frequencies = rng.uniform(-50.0, 50.0, 5)
    times = numpy.concatenate([rng.uniform(0.0, 1e9, 20), [0.0, 1e-300]])
    got = phases_of_time(frequencies, times)
    with mpmath.workdps(50):
        for i, t in enumerate(times.tolist()):
            for j, f in enumerate(frequencies.tolist()):
                exact = reduced(mpmath.mpf(f) * mpmath.mpf(t))
                assert angular_distance(got[i, j], exact) <= 2 * EPS * math.pi
