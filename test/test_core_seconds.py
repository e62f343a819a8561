"""
One conversion from integer nanoseconds to seconds: rates, increments and force share one dt.

At 300 Hz (dt = 3333333 ns) ``dt_ns * 1e-9`` and ``dt_ns / 1e9`` are different floats, so a
rate computed with one and an increment or mean force computed with the other disagree by an
ulp. The references are exact: Python's ``Fraction`` for the seconds, the mean of a constant
for a uniform rotation, and :mod:`reference`'s 30-digit quadrature for a general motion.
"""

from fractions import Fraction

import numpy
import pytest
from quat_ref_node.core import compute_block, make_model, Timebase
from quat_ref_node.core.algebra.timebase import NS_PER_S, ns_to_seconds
from reference import random_parameters, ThreeFrequencyReference, tick_time

EPS = numpy.finfo(float).eps
#: 300 Hz: one of the 42 % of integer tick lengths where ns * 1e-9 is not ns / 1e9.
DT_NS = 3_333_333
GRAVITY = 9.80665


def exact_seconds(ns: int) -> float:
    """
    Return ``ns / 10**9`` rounded once to the nearest float, from exact rational arithmetic.

    :param ns: nanoseconds.
    """
    return float(Fraction(ns, 10**9))


def test_ns_to_seconds_is_correctly_rounded_for_ints_and_arrays():
    """Python ints of any size and int64 arrays below 2**53 ns round once to the nearest."""
    rng = numpy.random.default_rng(7)
    values = [1, 7, 1000, DT_NS, 10_000_000, 10**9, 2**53 - 1, 2**62, 3**40, 10**25 + 1]
    values += rng.integers(1, 2**53, 1000).tolist()
    for ns in values:
        assert ns_to_seconds(ns) == exact_seconds(ns), ns
    array = rng.integers(-2**53 + 1, 2**53, 1000)
    assert numpy.array_equal(ns_to_seconds(array), [exact_seconds(int(ns)) for ns in array])
    assert DT_NS * 1e-9 != exact_seconds(DT_NS)  # the other route is off by an ulp here
    timebase = Timebase(DT_NS, 5)
    assert timebase.dt == exact_seconds(DT_NS)
    assert numpy.array_equal(timebase.model_time(numpy.array([5, 5 + DT_NS, 10**15 + 5])),
                             [0.0, exact_seconds(DT_NS), exact_seconds(10**15)])
    assert NS_PER_S == 10**9


def test_a_uniform_rotation_at_300_hz_reads_its_rate_and_gravity_exactly():
    """
    Spin about the vertical at 1 rad/s: each tick reads rate 1.0 and force g, bit for bit.

    three_frequency with k2 = k3 = 0 is Lambda = (cos k1 t, 0, 0, sin k1 t), the rotation by
    2 k1 t about z. The exact increment is 1 rad/s times dt, and the mean of the constant body
    force (0, 0, g) is g: the rate is increment / dt and the force integral / dt only if all
    three use the same float dt.
    """
    model = make_model('three_frequency', {'k1': 0.5, 'k2': 0.0, 'k3': 0.0})
    block = compute_block(model, Timebase(DT_NS, 1_700_000_000_123_456_789), 1, 3000, GRAVITY)
    assert numpy.all(block.rates[:, 2] == 1.0)
    assert numpy.all(block.increments[:, 2] == exact_seconds(DT_NS))
    assert numpy.all(block.specific_force[:, 2] == GRAVITY)
    assert numpy.max(numpy.abs(block.rates[:, :2])) < 4 * EPS
    assert numpy.max(numpy.abs(block.specific_force[:, :2])) < 4 * EPS * GRAVITY


def test_a_spin_about_the_reference_x_axis_at_300_hz_reads_its_rate_exactly():
    """A precession with omega_s = theta = 0 turns at omega_p about x: each rate is omega_p."""
    model = make_model('precession', {'omega_p': 0.3, 'omega_s': 0.0, 'theta': 0.0})
    block = compute_block(model, Timebase(DT_NS), 1, 3000, GRAVITY)
    assert numpy.all(block.rates == [0.3, 0.0, 0.0])


@pytest.mark.parametrize('seed', [301, 302])
def test_rates_and_mean_force_at_300_hz_equal_quadrature_over_the_exact_dt(seed):
    """A general motion: rate and force are 30-digit integrals divided by the exact dt."""
    rng = numpy.random.default_rng(seed)
    parameters = random_parameters(rng)
    model = make_model('three_frequency', parameters)
    reference = ThreeFrequencyReference(**parameters)
    for n in (1, int(rng.integers(2, 10**6))):
        block = compute_block(model, Timebase(DT_NS), n, 1, GRAVITY)
        dt = tick_time(n, DT_NS) - tick_time(n - 1, DT_NS)
        rate = [float(x / dt) for x in reference.increment(n, DT_NS)]
        force = [float(x) for x in reference.mean_specific_force(n, DT_NS, GRAVITY)]
        scale = numpy.linalg.norm(rate)
        numpy.testing.assert_allclose(block.rates[0], rate, rtol=0, atol=16 * EPS * scale)
        numpy.testing.assert_allclose(block.specific_force[0], force, rtol=0,
                                      atol=16 * EPS * GRAVITY)
