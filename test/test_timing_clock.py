"""
The sensor's clock: its true sample instants, against integer arithmetic and closed forms.

The deterministic parts are checked exactly, with Python integers and fractions; the jitter
and the drift against the laws they are configured with (chi-square variance tests and a
Fisher correlation bound, each family at the false-alarm rate of statistics_bounds.py, with
its base seed + ``seed_offset``).
"""

from fractions import Fraction
import math

import mpmath
import numpy
import pytest
from quat_ref_node.core.algebra.timebase import Timebase
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.core.imu import clock as clock_module
from quat_ref_node.core.imu.clock import ClockState, SensorClock
from scipy import stats
from scipy.special import ndtri
from statistics_bounds import check_confidence, correlation_bound

DT_NS = 10_000_000


def all_instants(clock: SensorClock, count: int, block_sizes=None) -> numpy.ndarray:
    """
    Return tau_0 ... tau_count, computed in blocks of the given sizes (one block by default).

    :param clock: the clock.
    :param count: the last sample.
    :param block_sizes: sizes summing to ``count``, or None.
    """
    return instants_and_state(clock, count, block_sizes)[0]


def instants_and_state(clock: SensorClock, count: int, block_sizes=None):
    """
    Return tau_0 ... tau_count and the state after them, computed in blocks of the given sizes.

    :param clock: the clock.
    :param count: the last sample.
    :param block_sizes: sizes summing to ``count``, or None.
    """
    state = clock.initial_state()
    found = [state.last_instant_ns]
    first = 1
    for size in block_sizes or [count]:
        instants, state = clock.instants(first, size, state)
        found += instants.tolist()
        first += size
    assert first == count + 1
    return numpy.array(found, dtype=numpy.int64), state


def chi_square_inside(statistic: float, dof: int, confidence: float) -> bool:
    """
    Return whether a chi-square statistic lies in its two-sided ``confidence`` interval.

    :param statistic: the value.
    :param dof: its degrees of freedom.
    :param confidence: the probability of the interval.
    """
    tail = (1.0 - confidence) / 2.0
    return stats.chi2.ppf(tail, dof) < statistic < stats.chi2.ppf(1.0 - tail, dof)


@pytest.mark.parametrize('ppm, shift_ns', [(100.0, -100_000_000), (-100.0, 100_000_000)])
def test_a_100_ppm_skew_over_1000_s_shifts_the_instants_by_exactly_100_ms(ppm, shift_ns):
    """Fast by 100 ppm: sample 100 000 (1000 s) comes 0.1 s early, each sample 1 us earlier."""
    count = 100_000
    instants = all_instants(SensorClock(DT_NS, frequency_error_ppm=ppm), count)
    nominal = DT_NS * numpy.arange(count + 1, dtype=numpy.int64)
    assert int(instants[-1] - nominal[-1]) == shift_ns
    assert numpy.array_equal(instants - nominal, numpy.arange(count + 1) * (shift_ns // count))


@pytest.mark.parametrize('dt_ns, ppm, first', [(3_333_333, '12.3', 1),
                                               (3_333_333, '-0.000007', 10**9),
                                               (1_000_000, '9999.999999', 4_611_686_016_000),
                                               (7, '-3.5', 1)])
def test_the_skew_is_n_dt_e_rounded_to_nearest_halves_up(dt_ns, ppm, first):
    """tau_n = n dt - round(n dt e), e the decimal given, over any block, at any sample."""
    clock = SensorClock(dt_ns, frequency_error_ppm=float(ppm))
    count = 2000
    state = clock.initial_state()
    if first > 1:  # a state as if the samples before had run: no drift, no jitter
        state = ClockState(next_sample=first, last_instant_ns=0, frequency_drift=0.0,
                           drift_whole_ns=0, drift_fraction=0)
    instants, _ = clock.instants(first, count, state)
    e = Fraction(ppm) / 10**6
    expected = [n * dt_ns - math.floor(n * dt_ns * e + Fraction(1, 2))
                for n in range(first, first + count)]
    assert instants.tolist() == expected


def test_halves_round_up():
    """0.5 ppm of 1 ms is 0.5 ns: sample 1 comes 1 ns early; at -0.5 ppm it is on time."""
    for ppm, expected in ((0.5, [999_999, 1_999_999]), (-0.5, [1_000_000, 2_000_001])):
        clock = SensorClock(1_000_000, frequency_error_ppm=ppm)
        assert clock.instants(1, 2, clock.initial_state())[0].tolist() == expected


def test_the_offset_shifts_every_instant_exactly():
    """offset_ns moves tau_0 ... tau_n by exactly itself, negative too."""
    for offset in (123_456_789, -4_999_999, 2**61):
        instants = all_instants(SensorClock(DT_NS, offset_ns=offset), 1000)
        assert instants.tolist() == [offset + n * DT_NS for n in range(1001)]


def test_the_ideal_clock_is_the_tick_grid():
    """All zero: tau_n = n dt, and sample n covers the tick's [(n - 1) dt, n dt], any dt."""
    for dt_ns in (1, 3_333_333, DT_NS):
        clock = SensorClock(dt_ns)
        assert clock.ideal
        starts, ends, state = clock.intervals(1, 5000, clock.initial_state())
        assert numpy.array_equal(ends, Timebase(dt_ns).stamps_ns(1, 5000))
        assert starts.tolist() == [(n - 1) * dt_ns for n in range(1, 5001)]
        assert ends.dtype == starts.dtype == numpy.int64
        assert state.next_sample == 5001
    assert not SensorClock(DT_NS, frequency_error_ppm=1e-6).ideal
    assert SensorClock(DT_NS, frequency_error_ppm=4e-7).ideal  # below 1e-6 ppm: none


def full_clock(seed: int = 3) -> SensorClock:
    """Return a clock with every part on."""
    return SensorClock(DT_NS, offset_ns=-2_500_000, frequency_error_ppm=-37.25,
                       drift_density=0.5, jitter_ns=20_000.0, seed=seed)


def test_any_block_partition_gives_the_same_bits(monkeypatch):
    """Random partitions, one sample per block, and a small internal chunk: the same int64s."""
    clock = full_clock()
    count = 6000
    reference, final = instants_and_state(clock, count)
    random = numpy.random.default_rng(20)
    for _ in range(5):
        cuts = numpy.sort(random.choice(numpy.arange(1, count), 12, replace=False))
        sizes = numpy.diff(numpy.concatenate(([0], cuts, [count]))).tolist()
        instants, state = instants_and_state(clock, count, sizes)
        assert numpy.array_equal(instants, reference) and state == final
    assert numpy.array_equal(all_instants(clock, 300, [1] * 300), reference[:301])
    monkeypatch.setattr(clock_module, 'CHUNK', 7)
    instants, state = instants_and_state(clock, count)
    assert numpy.array_equal(instants, reference) and state == final


def test_intervals_are_the_neighbouring_instants_and_increase():
    """Sample n covers [tau_(n-1), tau_n], across blocks, and every interval is positive."""
    clock = full_clock()
    instants = all_instants(clock, 3000)
    state = clock.initial_state()
    starts, ends = [], []
    for first, size in ((1, 1000), (1001, 1), (1002, 1999)):
        block_starts, block_ends, state = clock.intervals(first, size, state)
        starts += block_starts.tolist()
        ends += block_ends.tolist()
    assert starts == instants[:-1].tolist() and ends == instants[1:].tolist()
    assert numpy.all(numpy.diff(instants) > 0)


def stream_normals(seed: int, term: int, count: int, per_sample: int) -> numpy.ndarray:
    """
    Return the normals of samples 0 ... count-1 of a clock stream, from the documented layout.

    Philox4x64-10 keyed by (seed, 4 << 32 | term << 16), word w to ndtri(((w >> 12) + 1/2)
    2**-52), sample n owning words n W ... n W + W - 1.

    :param seed: the clock's seed.
    :param term: the term's code (11 jitter, 12 drift).
    :param count: the number of samples.
    :param per_sample: the words each sample owns.
    """
    key = numpy.array([seed, 4 << 32 | term << 16], dtype=numpy.uint64)
    words = numpy.random.Philox(key=key).random_raw(count * per_sample)
    uniform = [((int(word) >> 12) + 0.5) / 2**52 for word in words]
    return ndtri(numpy.array(uniform)).reshape(count, per_sample)


def test_the_jitter_is_each_samples_normal_times_its_rms_rounded():
    """J_n = rint(sigma z_n), z_n the jitter stream's normal of sample n, tau_0 included."""
    sigma, count = 777.7, 3000
    z = stream_normals(9, 11, count + 1, 1)[:, 0]
    expected = [n * DT_NS + round(sigma * value) for n, value in enumerate(z)]
    assert all_instants(SensorClock(DT_NS, jitter_ns=sigma, seed=9), count).tolist() == expected


def test_the_drift_is_the_exact_integrated_random_walk_of_its_draws():
    """
    tau_n = n dt - x_n to 1 ns, x_n summed in 40 digits from the drift stream's normals.

    The pair over one period is (w, v) with covariance q**2 [[dt, dt**2/2], [dt**2/2,
    dt**3/3]]: w = q sqrt(dt) z1, v = q dt**1.5 (z1 / 2 + z2 / sqrt(12)); y_n = y_(n-1) + w_n,
    x_n = x_(n-1) + dt y_(n-1) + v_n.
    """
    density, count, dt_ns = 1.0, 2000, 100_000_000
    instants = all_instants(SensorClock(dt_ns, drift_density=density, seed=4), count)
    z = stream_normals(4, 12, count + 1, 2)
    with mpmath.workdps(40):
        q, dt = mpmath.mpf(density) / 10**6, mpmath.mpf(dt_ns) / 10**9
        y = x = mpmath.mpf(0)
        misses = []
        for n in range(1, count + 1):
            z1, z2 = mpmath.mpf(z[n, 0]), mpmath.mpf(z[n, 1])
            x += dt * y + q * dt**1.5 * (z1 / 2 + z2 / mpmath.sqrt(12))
            y += q * mpmath.sqrt(dt) * z1
            misses.append(abs(n * dt_ns - x * 10**9 - int(instants[n])))
    assert max(misses) <= 0.5 + 1e-6, max(misses)


def test_sampling_jitter_has_the_configured_rms(seed_offset):
    """J_n = tau_n - n dt: sum J**2 / (sigma**2 + 1/12) is chi-square(N), lag-1 uncorrelated."""
    sigma, count, seeds = 1234.5, 100_000, (31, 32, 33)
    confidence = check_confidence(2 * len(seeds))
    for seed in seeds:
        clock = SensorClock(DT_NS, jitter_ns=sigma, seed=seed + seed_offset)
        jitter = (all_instants(clock, count) - DT_NS * numpy.arange(count + 1))[1:]
        # rint adds a uniform rounding error of variance 1/12 ns**2 (Sheppard)
        statistic = float(numpy.sum(jitter.astype(float)**2)) / (sigma**2 + 1.0 / 12.0)
        assert chi_square_inside(statistic, count, confidence), (seed, statistic)
        lag = numpy.corrcoef(jitter[:-1], jitter[1:])[0, 1]
        assert abs(lag) < correlation_bound(count - 1, confidence), (seed, lag)


def test_the_drift_variance_grows_as_configured(seed_offset):
    """
    Over 500 seeds the drift's frequency y(T) and time gained x(T) are the random walk's.

    Closed forms of y = q W, x = integral of y, at T = 5 s and 10 s: Var y = q**2 T,
    Var x = q**2 T**3 / 3, correlation sqrt(3) / 2. The time gained is n dt - tau_n (to 1/2 ns).
    """
    density, runs = 0.8, 500
    q = density * 1e-6
    checks = {500: None, 1000: None}
    confidence = check_confidence(2 * len(checks) + 1)
    frequency = {n: [] for n in checks}
    gained = {n: [] for n in checks}
    for seed in range(41 + seed_offset, 41 + seed_offset + runs):
        clock = SensorClock(DT_NS, drift_density=density, seed=seed)
        state = clock.initial_state()
        first = 1
        for n in checks:
            instants, state = clock.instants(first, n - first + 1, state)
            first = n + 1
            frequency[n].append(state.frequency_drift)
            gained[n].append((n * DT_NS - int(instants[-1])) * 1e-9)
    for n in checks:
        t = n * DT_NS * 1e-9
        y_statistic = numpy.sum(numpy.square(frequency[n])) / (q * q * t)
        x_statistic = numpy.sum(numpy.square(gained[n])) / (q * q * t**3 / 3.0)
        assert chi_square_inside(y_statistic, runs, confidence), (n, y_statistic)
        assert chi_square_inside(x_statistic, runs, confidence), (n, x_statistic)
    # Fisher's z of r against sqrt(3)/2 at the last time
    r = numpy.corrcoef(frequency[1000], gained[1000])[0, 1]
    bound = correlation_bound(runs, confidence)
    assert abs(math.atanh(r) - math.atanh(math.sqrt(3.0) / 2.0)) < math.atanh(bound), r


@pytest.mark.parametrize('fields, name, allowed', [
    ({'dt_ns': 0}, 'dt_ns', r'an integer in \[1, 1000000000000000\] ns'),
    ({'dt_ns': 1.0e7}, 'dt_ns', 'an integer'),
    ({'offset_ns': 2**61 + 1}, 'offset_ns',
     r'an integer in \[-2305843009213693952, 2305843009213693952\] ns'),
    ({'frequency_error_ppm': 10_000.5}, 'frequency_error_ppm',
     r'a finite real number in \[-10000.0, 10000.0\] ppm'),
    ({'frequency_error_ppm': math.nan}, 'frequency_error_ppm', 'a finite real number'),
    ({'drift_density': -1e-3}, 'drift_density',
     r'a finite real number in \[0.0, 1.0\] ppm/sqrt\(s\)'),
    ({'jitter_ns': 500_001.0}, 'jitter_ns',
     r'a finite real number in \[0.0, 500000.0\] ns \(dt_ns / 20 at dt_ns = 10000000\)'),
    ({'seed': -1}, 'seed', r'an integer in \[0, 9223372036854775807\]'),
])
def test_bad_parameters_are_refused_by_name_and_range(fields, name, allowed):
    """Each field's bad value: one line naming it, quoting the value, stating the range."""
    arguments = {'dt_ns': DT_NS, **fields}
    with pytest.raises(ParameterError, match=rf"^parameter '{name}' = .* is invalid; "
                       rf'expected {allowed}') as raised:
        SensorClock(**arguments)
    assert repr(fields[name]) in str(raised.value)


def test_a_block_that_does_not_continue_the_state_is_refused():
    """The state belongs to sample 1; a block from sample 2 is refused, naming the sample."""
    clock = full_clock()
    with pytest.raises(ParameterError, match=r"^parameter 'first sample' = 2 is invalid; "
                       'expected 1: the sample after the last block'):
        clock.instants(2, 10, clock.initial_state())


def test_instants_that_would_not_increase_are_refused():
    """A jitter past its bound (forced, as validation refuses it) is caught at the sample."""
    clock = SensorClock(DT_NS, jitter_ns=1.0, seed=5)
    object.__setattr__(clock, 'jitter_ns', 2.0 * DT_NS)
    with pytest.raises(ParameterError, match=r"^parameter 'jitter_ns' = 20000000.0 is "
                       'invalid; expected a clock whose instants increase: sample [0-9]+ came '
                       'at '):
        clock.instants(1, 1000, clock.initial_state())
