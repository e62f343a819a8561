"""Tick arithmetic: integer-ns stamps, block contents, and independence of the block size."""

import numpy
import pytest
from quat_ref_node.core import (compute_block, iter_blocks, make_model, ParameterError,
                                seconds_to_ns, Timebase)
from quat_ref_node.core.algebra.trig_series import tick_phasors
from reference import random_parameters, resolution, ThreeFrequencyReference, tick_time

EPS = numpy.finfo(float).eps
PARAMETERS = random_parameters(numpy.random.default_rng(201))
GRAVITY = 9.80665
#: The last tick of 10 s that ends before 2**62 ns of model time.
LAST_TICK_AT_10_S = (2**62 - 1) // 10**10


def model():
    """Return a three-frequency model with general eta, xi."""
    return make_model('three_frequency', PARAMETERS)


def test_stamps_are_exact_int64_nanoseconds():
    """Stamps are t0 + n dt_ns in int64, exact even near the epoch's 1.7e18 ns."""
    t0_ns, dt_ns, first, count = 1_700_000_000_123_456_789, 2_500_001, 10**9 + 3, 1000
    block = compute_block(model(), Timebase(dt_ns, t0_ns), first, count)
    assert block.stamps_ns.dtype == numpy.int64
    assert block.stamps_ns.tolist() == [t0_ns + n * dt_ns for n in range(first, first + count)]
    assert block.first == first and block.count == count


def test_rates_are_increments_over_dt_and_quaternions_are_at_tick_ends():
    """Rates are increments / dt; quaternions are Lambda(n dt) from the tick index."""
    dt_ns, first, count = 10_000_000, 1, 1000  # t up to 10 s
    m = model()
    block = compute_block(m, Timebase(dt_ns), first, count, GRAVITY)
    numpy.testing.assert_array_equal(block.rates, block.increments / (dt_ns / 1e9))
    numpy.testing.assert_array_equal(block.increments, m.increments(first, count, dt_ns))
    numpy.testing.assert_array_equal(block.specific_force,
                                     m.mean_specific_force(first, count, dt_ns, GRAVITY))
    numpy.testing.assert_array_equal(block.quaternions,
                                     m.quaternion_at_ticks(first, count, dt_ns))
    times = numpy.arange(first, first + count) * dt_ns / 1e9
    bound = resolution(PARAMETERS, times[-1])  # 1.1e-14 here (measured: 1.3e-15)
    assert numpy.max(numpy.abs(block.quaternions - m.quaternion(times))) < bound


def test_quaternion_at_ticks_equals_quaternion_at_n_dt_at_later_times():
    """At later times the two routes agree within float64 phase resolution."""
    dt_ns, count = 1_000_000, 500
    m = model()
    for first in (10**5, 10**7, 10**9):
        ticks = m.quaternion_at_ticks(first, count, dt_ns)
        times = numpy.arange(first, first + count) * dt_ns / 1e9
        bound = resolution(PARAMETERS, times[-1])
        assert numpy.max(numpy.abs(ticks - m.quaternion(times))) < bound


@pytest.mark.parametrize('first', [123_456, 10**9])
@pytest.mark.parametrize('block_size', [1, 7, 1000, 65536])
def test_blocks_concatenate_to_one_big_block(block_size, first):
    """iter_blocks gives what one compute_block gives, bit for bit, even at t = 1e6 s."""
    m = model()
    timebase = Timebase(1_000_000, 1_000)
    count = {1: 3_001, 7: 7_001}.get(block_size, 70_001)  # all but 65536 end in one row
    whole = compute_block(m, timebase, first, count, GRAVITY)
    blocks = list(iter_blocks(m, timebase, first, count, GRAVITY, block_size=block_size))
    assert [b.first for b in blocks] == list(range(first, first + count, block_size))
    assert all(b.count == block_size for b in blocks[:-1]) and 1 <= blocks[-1].count
    joined = {field: numpy.concatenate([getattr(b, field) for b in blocks])
              for field in ('stamps_ns', 'increments', 'rates', 'quaternions', 'specific_force')}
    numpy.testing.assert_array_equal(joined['stamps_ns'], whole.stamps_ns)
    for field in ('increments', 'rates', 'quaternions', 'specific_force'):
        numpy.testing.assert_array_equal(joined[field], getattr(whole, field), err_msg=field)


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_any_partition_into_blocks_gives_the_same_bits(seed):
    """Random block boundaries change no bit of any field (bags and nodes stay reproducible)."""
    rng = numpy.random.default_rng(seed)
    m = model()
    timebase = Timebase(1_000_000, 0)
    first, count = int(rng.integers(1, 10**9)), 2_000
    whole = compute_block(m, timebase, first, count, GRAVITY)
    cuts = sorted(rng.choice(numpy.arange(1, count), size=25, replace=False).tolist())
    edges = [0] + cuts + [count]
    parts = [compute_block(m, timebase, first + a, b - a, GRAVITY)
             for a, b in zip(edges[:-1], edges[1:])]
    for field in ('increments', 'rates', 'quaternions', 'specific_force'):
        joined = numpy.concatenate([getattr(p, field) for p in parts])
        numpy.testing.assert_array_equal(joined, getattr(whole, field), err_msg=field)


@pytest.mark.parametrize('first_half_tick', [-5, 0, 1, 2 * 10**9 - 1, 2 * 10**9 + 510])
def test_tick_phasors_do_not_depend_on_the_block(first_half_tick):
    """Each phasor is the same bit for bit whichever block it is computed in."""
    frequencies = numpy.array([0.0, 0.017, 0.31, 1.9])
    count = 1500
    whole = tick_phasors(frequencies, first_half_tick, count, 1_000_000)
    for size in (1, 3, 255, 256, 257, 1000):
        parts = [tick_phasors(frequencies, first_half_tick + 2 * start,
                              min(size, count - start), 1_000_000)
                 for start in range(0, count, size)]
        numpy.testing.assert_array_equal(numpy.concatenate(parts), whole)
    times = (first_half_tick + 2 * numpy.arange(count)) * 0.5e-3
    direct = numpy.exp(1j * numpy.multiply.outer(times, frequencies))
    bound = 8 * EPS * (1 + frequencies.max() * numpy.abs(times).max())
    assert numpy.max(numpy.abs(whole - direct)) < bound
    assert tick_phasors(frequencies, first_half_tick, 0, 1_000_000).shape == (0, 4)


def test_empty_block_has_shaped_arrays_and_zero_count_yields_nothing():
    """A count of 0 gives arrays with no rows; iter_blocks over no ticks yields nothing."""
    block = compute_block(model(), Timebase(1000), 1, 0, GRAVITY)
    assert block.count == 0
    assert block.increments.shape == (0, 3) and block.quaternions.shape == (0, 4)
    assert block.specific_force.shape == (0, 3)
    assert list(iter_blocks(model(), Timebase(1000), 1, 0)) == []


def test_no_gravity_leaves_the_specific_force_out():
    """Without gravity the block carries no specific force."""
    assert compute_block(model(), Timebase(1000), 1, 3).specific_force is None


@pytest.mark.parametrize('call, name', [
    (lambda: compute_block(model(), Timebase(1000), 0, 3), 'first tick'),
    (lambda: compute_block(model(), Timebase(1000), 1, -1), 'count'),
    (lambda: compute_block(model(), Timebase(1000), 1, 3, -9.8), 'gravity'),
    (lambda: compute_block(model(), Timebase(1000), 1, 3, float('nan')), 'gravity'),
    (lambda: compute_block(model(), Timebase(1000), 1.0, 3), 'first tick'),
    (lambda: list(iter_blocks(model(), Timebase(1000), 1, 3, block_size=0)), 'block_size'),
    (lambda: compute_block(model(), Timebase(10**10), LAST_TICK_AT_10_S, 2), 'last tick'),
    (lambda: next(iter_blocks(model(), Timebase(10**10), 1, LAST_TICK_AT_10_S + 1)),
     'last tick'),
    (lambda: Timebase(0), 'dt_ns'),
    (lambda: Timebase(-5), 'dt_ns'),
    (lambda: Timebase(1.5), 'dt_ns'),
    (lambda: Timebase(True), 'dt_ns'),
    (lambda: Timebase(1000, -1), 't0_ns'),
    (lambda: seconds_to_ns('dt', 0.0), 'dt'),
    (lambda: seconds_to_ns('dt', -0.1), 'dt'),
    (lambda: seconds_to_ns('dt', 1e-10), 'dt'),
    (lambda: seconds_to_ns('dt', float('inf')), 'dt'),
    (lambda: seconds_to_ns('dt', '0.1'), 'dt'),
])
def test_bad_tick_arguments_raise_parameter_error(call, name):
    """Bad tick arguments raise ParameterError naming the parameter."""
    with pytest.raises(ParameterError) as error:
        call()
    assert error.value.name == name
    assert repr(name) in str(error.value) and 'expected' in str(error.value)


def test_last_tick_before_the_model_time_limit_is_still_exact():
    """
    At the largest allowed tick (t = 4.6e9 s) the values are eq. 4's to a few ulp.

    The reference is 30-digit mpmath at the exact tick times: quaternions, quadrature of the
    differentiated rate and of the rotated gravity (a float64 phase f t would be off by 1e-6
    rad there).
    """
    m = model()
    reference = ThreeFrequencyReference(**PARAMETERS)
    dt_ns = 10**10
    assert (LAST_TICK_AT_10_S + 1) * dt_ns >= 2**62 > LAST_TICK_AT_10_S * dt_ns
    first = LAST_TICK_AT_10_S - 99
    block = compute_block(m, Timebase(dt_ns), first, 100, GRAVITY)
    for row in (0, 98, 99):
        n = first + row
        quaternion = [float(x) for x in reference.quaternion(tick_time(n, dt_ns))]
        increment = numpy.array([float(x) for x in reference.increment(n, dt_ns)])
        force = [float(x) for x in reference.mean_specific_force(n, dt_ns, GRAVITY)]
        numpy.testing.assert_allclose(block.quaternions[row], quaternion, rtol=0, atol=4 * EPS)
        numpy.testing.assert_allclose(block.increments[row], increment, rtol=0,
                                      atol=4 * EPS * numpy.max(numpy.abs(increment)))
        numpy.testing.assert_allclose(block.specific_force[row], force, rtol=0,
                                      atol=4 * EPS * GRAVITY)


def test_seconds_to_ns_rounds_to_nearest_and_model_time_inverts_stamps():
    """0.1 s is 100000000 ns; model time is (stamp - t0) / 1e9."""
    assert seconds_to_ns('dt', 0.1) == 100_000_000
    assert seconds_to_ns('dt', 1e-9) == 1
    assert seconds_to_ns('dt', 0.0100000004) == 10_000_000
    timebase = Timebase(2_500_000, 1_700_000_000_000_000_000)
    stamps = timebase.stamps_ns(10**6, 4)
    numpy.testing.assert_array_equal(timebase.model_time(stamps),
                                     numpy.arange(10**6, 10**6 + 4) * 2_500_000 / 1e9)
    assert timebase.dt == 0.0025


@pytest.mark.parametrize('first', [1, 999_000, 10**9 + 3])
def test_quaternion_at_stamps_on_the_grid_is_the_tick_value_bit_for_bit(first):
    """Truth regenerated at published stamps (any order) equals the published truth exactly."""
    m = model()
    dt_ns, t0_ns = 1_000_000, 1_700_000_000_123_456_789
    published = m.quaternion_at_ticks(first, 3_000, dt_ns)
    stamps = t0_ns + dt_ns * numpy.arange(first, first + 3_000, dtype=numpy.int64)
    order = numpy.random.default_rng(first).permutation(len(stamps))
    numpy.testing.assert_array_equal(m.quaternion_at_stamps(stamps[order], t0_ns, dt_ns),
                                     published[order])


def test_quaternion_at_stamps_between_ticks_uses_their_own_time():
    """Off-grid stamps are evaluated at (stamp - t0) ns, not snapped: 30-digit eq. 4 agrees."""
    m = model()
    reference = ThreeFrequencyReference(**PARAMETERS)
    dt_ns, t0_ns = 10_000_000, 5_000
    offsets = [1, 12_345_678, 10**15 + 7]  # up to 11.6 days
    got = m.quaternion_at_stamps(numpy.array(offsets, dtype=numpy.int64) + t0_ns, t0_ns, dt_ns)
    for row, offset in zip(got, offsets):
        expected = [float(x) for x in reference.quaternion(tick_time(offset, 1))]
        numpy.testing.assert_allclose(row, expected, rtol=0, atol=4 * EPS)
    assert not numpy.array_equal(got[0], m.quaternion_at_ticks(0, 1, dt_ns)[0])
