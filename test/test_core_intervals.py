"""
Exact means over arbitrary integer-ns intervals (docs/model.md §8) against 30-digit quadrature.

The references are test/reference.py's: each model's quaternion written in mpmath, its rate
from ``mpmath.diff`` and ``2 conj(L) o dL/dt``, integrated by Gauss-Legendre quadrature over the
interval's exact ends. The intervals are irregular (1 ns to three ticks long, on and off the
tick grid, odd sums of ends: midpoints on half nanoseconds), at small times and near 1e6 s,
where a float64 time is rounded to 1.2e-10 s: the naive float-time routes are shown to miss
the bound the package meets.
"""

import math

import numpy
import pytest
from quat_ref_node.core import make_model, ParameterError
from quat_ref_node.core.imu.clock import SensorClock
from quat_ref_node.core.motion.navigation import NavigationMotion
from quat_ref_node.core.motion.translation import circle
from reference import (closed_form_angle, ConingReference, PrecessionReference,
                       random_parameters, rate_terms, ThreeFrequencyReference)

EPS = numpy.finfo(float).eps
#: Increments relative to their norm, mean forces relative to g: a few ulp (measured at most
#: 2.2 eps and 2.5 eps from 0 to 1e7 s).
FULL_PRECISION = 8 * EPS
DT_NS = 10_000_000  # the nominal tick, 10 ms
GRAVITY = 9.80665
#: Near 1e6 s, where float64 times are rounded to 1.2e-10 s.
LATE_NS = 10**15 + 123_456_789

CASES = [
    ('three_frequency', random_parameters(numpy.random.default_rng(301)),
     ThreeFrequencyReference),
    ('coning', {'alpha': 2.9, 'omega': -35.0}, ConingReference),
    ('precession', {'omega_p': 0.7, 'omega_s': -1.3, 'theta': 1.1}, PrecessionReference),
]


def irregular_intervals(rng: numpy.random.Generator, start_ns: int,
                        count: int) -> numpy.ndarray:
    """
    Return ``count`` intervals (rows ``[a, b]``, int64 ns) from about ``start_ns``.

    Lengths are uniform in [1, 3 DT_NS] ns, starts scattered over 100 ticks; the first two are
    1 ns and 2 ns long and the third is a tick of the grid.

    :param rng: the seeded generator.
    :param start_ns: the earliest start, ns.
    :param count: the number of intervals, at least 3.
    """
    lengths = rng.integers(1, 3 * DT_NS + 1, count)
    lengths[:2] = (1, 2)
    starts = start_ns + rng.integers(0, 100 * DT_NS, count)
    starts[2], lengths[2] = -(-start_ns // DT_NS) * DT_NS, DT_NS
    return numpy.stack([starts, starts + lengths], axis=1).astype(numpy.int64)


def clock_chain(rng: numpy.random.Generator, start_ns: int, count: int) -> numpy.ndarray:
    """
    Return the intervals between consecutive instants of a jittered, 40 ppm fast clock.

    :param rng: the seeded generator.
    :param start_ns: the first instant, ns.
    :param count: the number of intervals.
    """
    ticks = numpy.arange(count + 1)
    instants = start_ns + (ticks * DT_NS * 1_000_040) // 1_000_000 \
        + rng.integers(-20_000, 20_001, count + 1)
    return numpy.stack([instants[:-1], instants[1:]], axis=1).astype(numpy.int64)


def relative_error(got: numpy.ndarray, expected, scale: float) -> float:
    """
    Return the largest component error over ``scale``.

    :param got: the package's vector.
    :param expected: the reference (mpmath numbers).
    :param scale: what the error is relative to.
    """
    return float(numpy.max(numpy.abs(got - numpy.array([float(x) for x in expected])))
                 / scale)


@pytest.mark.parametrize('start_ns', [0, 98_765_432_109, LATE_NS, 10**16 + 7])
@pytest.mark.parametrize('name, parameters, reference_class', CASES)
def test_means_over_irregular_intervals_equal_quadrature(name, parameters, reference_class,
                                                         start_ns):
    """Increments and mean force over 1 ns to 3 ticks, from 0 s to 1e7 s: a few ulp."""
    model = make_model(name, parameters)
    reference = reference_class(**parameters)
    rng = numpy.random.default_rng(start_ns % 1000)
    intervals = numpy.concatenate([irregular_intervals(rng, start_ns, 5),
                                   clock_chain(rng, start_ns, 2)])
    increments, forces = model.means_between(intervals[:, 0], intervals[:, 1], DT_NS, GRAVITY)
    for (start, end), increment, force in zip(intervals.tolist(), increments, forces):
        expected = reference.increment_between(start, end)
        scale = float(numpy.linalg.norm([float(x) for x in expected]))
        assert relative_error(increment, expected, scale) < FULL_PRECISION
        expected_force = reference.mean_specific_force_between(start, end, GRAVITY)
        assert relative_error(force, expected_force, GRAVITY) < FULL_PRECISION


@pytest.mark.parametrize('offset_ns', [3_000_000, LATE_NS])
def test_the_true_intervals_of_a_sensor_clock_give_the_exact_means(offset_ns):
    """A skewed, drifting, jittered sensor clock's own intervals: the same few ulp."""
    clock = SensorClock(dt_ns=DT_NS, offset_ns=offset_ns, frequency_error_ppm=-87.5,
                        drift_density=0.01, jitter_ns=2_000.0, seed=11)
    starts, ends, _ = clock.intervals(1, 6, clock.initial_state())
    assert len(set((ends - starts).tolist())) > 1  # lengths differ: off the grid
    name, parameters, reference_class = CASES[0]
    reference = reference_class(**parameters)
    increments, forces = make_model(name, parameters).means_between(starts, ends, DT_NS,
                                                                    GRAVITY)
    for start, end, increment, force in zip(starts.tolist(), ends.tolist(), increments, forces):
        expected = reference.increment_between(start, end)
        scale = float(numpy.linalg.norm([float(x) for x in expected]))
        assert relative_error(increment, expected, scale) < FULL_PRECISION
        expected_force = reference.mean_specific_force_between(start, end, GRAVITY)
        assert relative_error(force, expected_force, GRAVITY) < FULL_PRECISION


def float_time_increment(terms, start_ns: int, end_ns: int) -> float:
    """
    Return the sinc form of one rate component with a float64 midpoint time: the naive route.

    :param terms: the component's ``(f, A, B)`` triples (test/reference.py's term table).
    :param start_ns: the start, ns.
    :param end_ns: the end, ns.
    """
    length, midpoint = (end_ns - start_ns) * 1e-9, (start_ns + end_ns) * 0.5e-9
    return math.fsum(length * numpy.sinc(f * length / (2 * math.pi))
                     * (a * math.cos(f * midpoint) + b * math.sin(f * midpoint))
                     for f, a, b in terms)


def test_float_time_routes_miss_the_bound_near_1e6_s():
    """With float64 times the sinc form is off by 1e-11, the antiderivatives' difference more."""
    name, parameters, reference_class = CASES[0]
    model = make_model(name, parameters)
    reference = reference_class(**parameters)
    terms = rate_terms(**parameters)
    intervals = irregular_intervals(numpy.random.default_rng(311), LATE_NS, 5)
    increments = model.means_between(intervals[:, 0], intervals[:, 1], DT_NS, GRAVITY)[0]
    exact, float_midpoint, difference = [], [], []
    for (start, end), increment in zip(intervals.tolist(), increments):
        expected = reference.increment_between(start, end)
        scale = float(numpy.linalg.norm([float(x) for x in expected]))
        exact.append(relative_error(increment, expected, scale))
        naive = [float_time_increment(component, start, end) for component in terms]
        float_midpoint.append(relative_error(numpy.array(naive), expected, scale))
        naive = [closed_form_angle(component, end * 1e-9)
                 - closed_form_angle(component, start * 1e-9) for component in terms]
        difference.append(relative_error(numpy.array(naive), expected, scale))
    assert max(exact) < FULL_PRECISION
    assert max(float_midpoint) > 100 * FULL_PRECISION
    assert max(difference) > 100 * FULL_PRECISION


def navigation_motion() -> NavigationMotion:
    """Return coning on a circle with Earth rate, a lever arm and a mounting: every column."""
    return NavigationMotion(make_model('coning', {'alpha': 0.3, 'omega': 2.0}),
                            circle(25.0, 6.0, (1200.0, -800.0, 30.0)), earth_rate=True,
                            latitude=0.9, lever_arm=(0.4, -0.25, 0.15),
                            mounting=(0.5, 0.5, -0.5, 0.5))


def navigation_means(motion: NavigationMotion, intervals: numpy.ndarray,
                     dt_ns: int) -> numpy.ndarray:
    """
    Return the motion's four means over the intervals side by side, (N, 12).

    :param motion: the motion.
    :param intervals: rows ``[a, b]``, ns.
    :param dt_ns: the grid's tick.
    """
    means = motion.means_between(intervals[:, 0], intervals[:, 1], dt_ns)
    return numpy.hstack([means.increments, means.delta_velocity, means.mean_specific_force,
                         means.mean_magnetic_field])


@pytest.mark.parametrize('dt_ns, first', [(7, 1), (1_000_000, 200), (DT_NS, 10**8 - 3),
                                          (999_999_937, 10**6 + 255)])
def test_the_tick_grid_gives_the_bits_of_the_tick_form(dt_ns, first):
    """Intervals [(n-1) dt, n dt] give increments_and_mean_force's and block's values exactly."""
    count = 600  # across two coarse phasor factors (core/algebra/trig_series.py)
    ends = dt_ns * numpy.arange(first, first + count, dtype=numpy.int64)
    for name, parameters, _ in CASES:
        model = make_model(name, parameters)
        expected = model.increments_and_mean_force(first, count, dt_ns, GRAVITY)
        got = model.means_between(ends - dt_ns, ends, dt_ns, GRAVITY)
        for a, b in zip(got, expected):
            numpy.testing.assert_array_equal(a, b)
    motion = navigation_motion()
    block = motion.block(first, count, dt_ns)
    expected = numpy.hstack([block.increments, block.delta_velocity, block.mean_specific_force,
                             block.mean_magnetic_field])
    got = navigation_means(motion, numpy.stack([ends - dt_ns, ends], axis=1), dt_ns)
    numpy.testing.assert_array_equal(got, expected)


def test_any_block_partition_and_order_gives_the_same_bits():
    """Irregular intervals near 1e6 s cut into random blocks, or shuffled: the same values."""
    rng = numpy.random.default_rng(321)
    intervals = numpy.concatenate([clock_chain(rng, LATE_NS, 6000),
                                   irregular_intervals(rng, LATE_NS, 3000)])
    cuts = numpy.sort(rng.choice(numpy.arange(1, len(intervals)), 12, replace=False))
    order = rng.permutation(len(intervals))
    model = make_model(*CASES[0][:2])
    motion = navigation_motion()
    computations = [
        lambda part: numpy.hstack(model.means_between(part[:, 0], part[:, 1], DT_NS, GRAVITY)),
        lambda part: navigation_means(motion, part, DT_NS)]
    for compute in computations:
        whole = compute(intervals)
        pieces = numpy.concatenate([compute(part) for part in numpy.split(intervals, cuts)])
        numpy.testing.assert_array_equal(pieces, whole)
        numpy.testing.assert_array_equal(compute(intervals[order]), whole[order])
        numpy.testing.assert_array_equal(compute(intervals[5:6])[0], whole[5])


LIMIT = 2**62 - 1


@pytest.mark.parametrize('starts, ends, dt_ns, gravity, message', [
    ([0, 5], [5, 5], DT_NS, GRAVITY,
     "'ends_ns[1]' = 5 is invalid; expected an end after its start starts_ns[1] = 5"),
    ([9], [3], DT_NS, GRAVITY, "'ends_ns[0]' = 3 is invalid; expected an end after its start"),
    ([-1], [3], DT_NS, GRAVITY,
     f"'starts_ns[0]' = -1 is invalid; expected integer ns of model time in [0, {LIMIT}]"),
    ([0], [LIMIT + 1], DT_NS, GRAVITY, f"'ends_ns[0]' = {LIMIT + 1} is invalid"),
    ([0.5], [1], DT_NS, GRAVITY,
     "'starts_ns' = [0.5] is invalid; expected a one-dimensional array of integer ns"),
    ([[0]], [[1]], DT_NS, GRAVITY, "'starts_ns' = [[0]] is invalid"),
    ([0], [True], DT_NS, GRAVITY, "'ends_ns' = [True] is invalid"),
    ([0, 1], [2], DT_NS, GRAVITY,
     "'ends_ns' = [2] is invalid; expected as many ends as starts (2)"),
    ([0], [1], 0, GRAVITY, "'dt_ns' = 0 is invalid; expected an integer in [1, inf] ns"),
    ([0], [1], DT_NS, -1.0, "'gravity' = -1.0 is invalid"),
])
def test_bad_intervals_are_refused_naming_the_value(starts, ends, dt_ns, gravity, message):
    """One line naming the array or element, quoting the value and the allowed range."""
    model = make_model(*CASES[0][:2])
    with pytest.raises(ParameterError) as raised:
        model.means_between(starts, ends, dt_ns, gravity)
    assert message in str(raised.value) and '\n' not in str(raised.value)
    if gravity == GRAVITY:  # the motion has its own gravity
        with pytest.raises(ParameterError) as navigation_raised:
            navigation_motion().means_between(starts, ends, dt_ns)
        assert str(navigation_raised.value) == str(raised.value)


def test_no_intervals_give_empty_means():
    """Empty arrays are no error: (0, 3) each."""
    increments, forces = make_model(*CASES[0][:2]).means_between([], [], DT_NS, GRAVITY)
    assert increments.shape == forces.shape == (0, 3)
    assert navigation_means(navigation_motion(), numpy.zeros((0, 2), numpy.int64),
                            DT_NS).shape == (0, 12)
