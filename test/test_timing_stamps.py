"""
The driver's stamps: each policy against integer closed forms, the fit against its law.

The policies are checked exactly with Python integers: the instant, the count, the arrival
from the latency stream's uniforms regenerated from the documented layout, the fit against an
alpha-beta filter written here in exact fractions. The random latency and the fit's accuracy
are checked against the laws they are configured with, each family at the false-alarm rate of
statistics_bounds.py, with its base seed + ``seed_offset``.
"""

import math
import re

import mpmath
import numpy
import pytest
from quat_ref_node.core.algebra.timebase import Timebase
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.core.imu.clock import SensorClock
from quat_ref_node.core.imu.stamps import DriverStamps
from scipy import stats
from scipy.linalg import solve_discrete_lyapunov
from statistics_bounds import check_confidence, normal_quantile

DT_NS = 5_000_000
LATENCY_NS = 1_000_000
RANDOM_NS = 200_000.0


def clock_instants(clock: SensorClock, count: int) -> numpy.ndarray:
    """
    Return the true instants of samples 1 ... count.

    :param clock: the sensor's clock.
    :param count: the number of samples.
    """
    return clock.instants(1, count, clock.initial_state())[0]


def stamped(driver: DriverStamps, instants: numpy.ndarray, block_sizes=None):
    """
    Return the stamps, instants and latencies of samples 1 ..., in blocks, and the last state.

    :param driver: the stamping policy.
    :param instants: tau_1 ... tau_N.
    :param block_sizes: sizes summing to N, or None for one block.
    """
    state = driver.initial_state()
    parts = []
    first = 1
    for size in block_sizes or [len(instants)]:
        block, state = driver.stamps(first, instants[first - 1:first - 1 + size], state)
        assert block.first == first and block.count == size
        parts.append((block.stamps_ns, block.instants_ns, block.latencies_ns))
        first += size
    return [numpy.concatenate(column) for column in zip(*parts)] + [state]


def skewed_clock() -> SensorClock:
    """Return a clock 100 ppm fast with an offset and jitter."""
    return SensorClock(DT_NS, offset_ns=-2_345_678, frequency_error_ppm=100.0,
                       jitter_ns=3_000.0, seed=8)


def test_true_and_sensor_stamps_are_the_instant_and_the_count():
    """true: tau_n, latency 0; sensor: n dt, latency n dt - tau_n; both increase."""
    count = 5000
    instants = clock_instants(skewed_clock(), count)
    stamps, truth, latencies, _ = stamped(DriverStamps(DT_NS), instants)
    assert stamps.tolist() == instants.tolist() == truth.tolist()
    assert latencies.tolist() == [0] * count
    stamps, truth, latencies, _ = stamped(DriverStamps(DT_NS, 'sensor'), instants)
    assert stamps.tolist() == [n * DT_NS for n in range(1, count + 1)]
    assert latencies.tolist() == [n * DT_NS - int(instants[n - 1]) for n in range(1, count + 1)]
    assert numpy.all(numpy.diff(instants) > 0) and numpy.all(numpy.diff(stamps) > 0)


def test_the_ideal_driver_on_the_ideal_clock_stamps_the_tick_grid():
    """Policy true, no offset, an ideal clock: stamps n dt, the tick grid's, for any dt."""
    for dt_ns in (1, 3_333_333, DT_NS):
        driver = DriverStamps(dt_ns)
        assert driver.ideal
        stamps, _, latencies, _ = stamped(driver, clock_instants(SensorClock(dt_ns), 4000))
        assert numpy.array_equal(stamps, Timebase(dt_ns).stamps_ns(1, 4000))
        assert stamps.dtype == latencies.dtype == numpy.int64 and not latencies.any()
    assert not DriverStamps(DT_NS, time_offset_ns=1).ideal
    assert not DriverStamps(DT_NS, 'sensor').ideal


def latency_uniforms(seed: int, count: int) -> list:
    """
    Return the uniforms of samples 1 ... count of the latency stream, from the layout.

    Philox4x64-10 keyed by (seed, 4 << 32 | 15 << 16), sample n owning word n, the word w
    giving ((w >> 12) + 1/2) 2**-52.

    :param seed: the driver's seed.
    :param count: the number of samples.
    """
    key = numpy.array([seed, 4 << 32 | 15 << 16], dtype=numpy.uint64)
    words = numpy.random.Philox(key=key).random_raw(count + 1)[1:]
    return [mpmath.mpf((int(word) >> 12) * 2 + 1) / 2**53 for word in words]


def test_arrival_is_the_instant_plus_the_constant_and_the_exponential_draw():
    """a_n = tau_n + L + round(-s ln u_n), u_n the stream's uniform of sample n."""
    count = 3000
    instants = clock_instants(skewed_clock(), count)
    driver = DriverStamps(DT_NS, 'arrival', latency_ns=LATENCY_NS, random_latency_ns=RANDOM_NS,
                          seed=12)
    stamps, _, latencies, _ = stamped(driver, instants)
    with mpmath.workdps(30):
        draws = [int(mpmath.nint(-RANDOM_NS * mpmath.log(u)))
                 for u in latency_uniforms(12, count)]
    assert latencies.tolist() == [LATENCY_NS + int(draw) for draw in draws]
    assert stamps.tolist() == [int(tau) + LATENCY_NS + int(draw)
                               for tau, draw in zip(instants, draws)]


@pytest.mark.parametrize('policy', ['true', 'sensor', 'arrival', 'fitted'])
def test_the_time_offset_shifts_every_stamp_exactly(policy):
    """time_offset_ns adds itself to every stamp and latency, either sign, up to 2**60."""
    instants = clock_instants(skewed_clock(), 2000)
    fields = {'policy': policy, 'latency_ns': LATENCY_NS, 'random_latency_ns': RANDOM_NS,
              'fit_time_constant_s': 0.5, 'resync_ns': 700_000_000, 'seed': 5}
    base, _, base_latencies, _ = stamped(DriverStamps(DT_NS, **fields), instants)
    for offset in (-7_654_321, 1, 2**60):
        stamps, _, latencies, _ = stamped(
            DriverStamps(DT_NS, time_offset_ns=offset, **fields), instants)
        assert (stamps - base).tolist() == [offset] * 2000
        assert (latencies - base_latencies).tolist() == [offset] * 2000


def exact_fit(driver: DriverStamps, arrivals: list) -> list:
    """
    Return the fitted stamps of samples 1 ... N by the alpha-beta filter in 40 digits.

    The host-minus-count d_n = a_n - n dt is tracked: predicted x + v, residual rho = d - x -
    v, x += alpha rho, v += beta rho, alpha = 1 - r**2, beta = (1 - r)**2, r = exp(-dt / T),
    from x = d_1, v = 0. At each re-sync sample k (sample 1 and the first count at or after
    each multiple of R, every sample for R = 0) the line (x_k, v_k) is taken; sample n is
    stamped n dt + x_k + v_k (n - k), rounded to the nearest ns.

    :param driver: the policy (its dt, T and R).
    :param arrivals: a_1 ... a_N, ns.
    """
    dt, resync = driver.dt_ns, driver.resync_ns
    stamps = []
    with mpmath.workdps(40):
        pole = mpmath.mpf(math.exp(-dt / (driver.fit_time_constant_s * 1e9)))
        alpha, beta = 1 - pole**2, (1 - pole)**2
        for n, arrival in enumerate(arrivals, start=1):
            d = mpmath.mpf(arrival - n * dt)
            if n == 1:
                x, v = d, mpmath.mpf(0)
            else:
                residual = d - x - v
                x, v = x + v + alpha * residual, v + beta * residual
            if n == 1 or resync == 0 or (n * dt) // resync != ((n - 1) * dt) // resync:
                line = (n, x, v)
            k, x_k, v_k = line
            stamps.append(n * dt + int(mpmath.nint(x_k + v_k * (n - k))))
    return stamps


@pytest.mark.parametrize('resync_ns', [0, 700_000_000])
def test_fitted_stamps_are_the_alpha_beta_filter_of_the_arrivals(resync_ns):
    """Each fitted stamp is the exact filter's, held as lines between re-syncs or not."""
    count = 1500
    instants = clock_instants(skewed_clock(), count)
    fields = {'latency_ns': LATENCY_NS, 'random_latency_ns': RANDOM_NS, 'seed': 21}
    arrivals, _, _, _ = stamped(DriverStamps(DT_NS, 'arrival', **fields), instants)
    driver = DriverStamps(DT_NS, 'fitted', fit_time_constant_s=0.4, resync_ns=resync_ns,
                          **fields)
    stamps, _, latencies, _ = stamped(driver, instants)
    assert stamps.tolist() == exact_fit(driver, arrivals.tolist())
    assert numpy.array_equal(latencies, stamps - instants)


def test_a_skewed_clock_settles_as_the_closed_form():
    """
    No random latency, 100 ppm fast: stamp_n = a_n - round(v (n - 1) r**n), v = -e dt.

    d_n = L - n dt e is a ramp of slope v per sample; the filter starts with no rate, and the
    double pole gives the transient y_n = d_n - x_n = v (n - 1) r**n (docs/timing.md §7).
    """
    count, tau_s = 4000, 0.5
    instants = clock_instants(SensorClock(DT_NS, frequency_error_ppm=100.0), count)
    driver = DriverStamps(DT_NS, 'fitted', latency_ns=LATENCY_NS, fit_time_constant_s=tau_s)
    stamps, _, latencies, _ = stamped(driver, instants)
    v = -DT_NS * 100 // 10**6
    with mpmath.workdps(30):
        pole = mpmath.exp(-mpmath.mpf(DT_NS) / (tau_s * 10**9))
        expected = [LATENCY_NS - int(mpmath.nint(v * (n - 1) * pole**n))
                    for n in range(1, count + 1)]
    assert latencies.tolist() == expected
    assert latencies[-1] == LATENCY_NS  # settled: late by the latency only


def test_resyncs_hold_the_fitted_line_between_the_configured_counts():
    """
    R = 0.7 s at dt = 3 ms: re-syncs at sample 1 and the first n with n dt >= 0.7 j s.

    Between re-syncs the stamps are a line rounded to ns (second differences -1, 0 or 1);
    at each re-sync they step onto the continuously fitted stamp, which they equal there.
    """
    dt_ns, resync_ns, count = 3_000_000, 700_000_000, 7000
    instants = clock_instants(SensorClock(dt_ns, frequency_error_ppm=-60.0), count)
    fields = {'latency_ns': LATENCY_NS, 'random_latency_ns': RANDOM_NS,
              'fit_time_constant_s': 1.0, 'seed': 2}
    driver = DriverStamps(dt_ns, 'fitted', resync_ns=resync_ns, **fields)
    multiples = range(1, count * dt_ns // resync_ns + 1)
    expected = [1] + [-(-j * resync_ns // dt_ns) for j in multiples]
    assert numpy.flatnonzero(driver.resyncs(1, count)).tolist() == [k - 1 for k in expected]
    held, _, _, _ = stamped(driver, instants)
    continuous, _, _, _ = stamped(DriverStamps(dt_ns, 'fitted', **fields), instants)
    resyncs = numpy.array(expected)
    assert numpy.array_equal(held[resyncs - 1], continuous[resyncs - 1])
    second = numpy.diff(held, 2)  # second[i] spans samples i + 1 ... i + 3
    steps = numpy.flatnonzero(numpy.abs(second) > 1) + 3  # the last sample of the three
    assert sorted(set(steps) - set(resyncs) - set(resyncs + 1)) == []
    assert set(resyncs[1:]) <= set(steps)


@pytest.mark.parametrize('policy', ['arrival', 'fitted'])
def test_any_block_partition_gives_the_same_bits(policy):
    """Random partitions and one sample per block: the same stamps and the same final state."""
    count = 5000
    instants = clock_instants(skewed_clock(), count)
    driver = DriverStamps(DT_NS, policy, latency_ns=LATENCY_NS, random_latency_ns=RANDOM_NS,
                          fit_time_constant_s=0.3, resync_ns=333_333_333, time_offset_ns=-9,
                          seed=17)
    reference = stamped(driver, instants)
    random = numpy.random.default_rng(30)
    for _ in range(5):
        cuts = numpy.sort(random.choice(numpy.arange(1, count), 15, replace=False))
        sizes = numpy.diff(numpy.concatenate(([0], cuts, [count]))).tolist()
        found = stamped(driver, instants, sizes)
        assert all(numpy.array_equal(a, b) for a, b in zip(found[:3], reference[:3]))
        assert found[3] == reference[3]
    found = stamped(driver, instants[:400], [1] * 400)
    assert numpy.array_equal(found[0], reference[0][:400])


def test_the_random_latency_is_exponential_with_the_configured_mean(seed_offset):
    """
    X_n = latency - L >= 0; its mean s, its variance s**2 and its law (Kolmogorov-Smirnov).

    For N draws of an exponential the mean has sd s / sqrt(N) and the sample variance sd
    sqrt(8 / N) s**2 (fourth central moment 9 s**4); rounding to ns adds 1/12 ns**2.
    """
    count, seeds = 100_000, (51, 52)
    confidence = check_confidence(3 * len(seeds))
    z = normal_quantile(confidence)
    instants = clock_instants(SensorClock(DT_NS), count)
    for seed in seeds:
        driver = DriverStamps(DT_NS, 'arrival', latency_ns=LATENCY_NS,
                              random_latency_ns=RANDOM_NS, seed=seed + seed_offset)
        _, _, latencies, _ = stamped(driver, instants)
        draws = (latencies - LATENCY_NS).astype(float)
        assert draws.min() >= 0.0
        assert abs(draws.mean() - RANDOM_NS) < z * RANDOM_NS / math.sqrt(count), seed
        variance = RANDOM_NS**2 + 1.0 / 12.0
        assert abs(draws.var() - variance) < z * math.sqrt(8.0 / count) * variance, seed
        assert stats.kstest(draws, 'expon', args=(0.0, RANDOM_NS)).pvalue > 1.0 - confidence


def test_arrival_stamps_cross_at_the_laplace_rate_and_fitted_ones_do_not(seed_offset):
    """
    At dt = 1 ms a sample arrives before the one before it with P = exp(-dt / s) / 2.

    X_(n-1) - X_n is Laplace with scale s; the pairs (2j - 1, 2j) are independent, so the
    crossings among them are binomial. The fitted stamps of the same arrivals increase.
    """
    dt_ns, count = 1_000_000, 200_000
    instants = clock_instants(SensorClock(dt_ns), count)
    confidence = check_confidence(2)
    fields = {'latency_ns': LATENCY_NS, 'random_latency_ns': RANDOM_NS,
              'fit_time_constant_s': 1.0, 'seed': 61 + seed_offset}
    arrivals, _, _, _ = stamped(DriverStamps(dt_ns, 'arrival', **fields), instants)
    pairs = count // 2
    crossings = int(numpy.sum(arrivals[1::2] < arrivals[0::2]))
    p = 0.5 * math.exp(-dt_ns / RANDOM_NS)
    low, high = stats.binom.interval(confidence, pairs, p)
    assert low <= crossings <= high, (crossings, p * pairs)
    fitted, _, _, _ = stamped(DriverStamps(dt_ns, 'fitted', **fields), instants)
    assert numpy.all(numpy.diff(fitted) > 0)
    assert numpy.sum(numpy.diff(arrivals) < 0) > 0


def lyapunov_variance(pole: float, held: int) -> float:
    """
    Return the settled variance of x_k + v_k m, per unit input variance, from the state form.

    The state (x, v) after an update is A (x, v) + K d, A = (I - K H) F, F = [[1, 1], [0, 1]],
    H = [1, 0], K = (alpha, beta): its covariance P solves P = A P A' + K K'.

    :param pole: r.
    :param held: m.
    """
    alpha, beta = 1.0 - pole * pole, (1.0 - pole)**2
    gain = numpy.array([[alpha], [beta]])
    update = (numpy.eye(2) - gain @ numpy.array([[1.0, 0.0]])) @ numpy.array([[1.0, 1.0],
                                                                              [0.0, 1.0]])
    covariance = solve_discrete_lyapunov(update, gain @ gain.T)
    return float(covariance[0, 0] + 2 * held * covariance[0, 1] + held**2 * covariance[1, 1])


@pytest.mark.parametrize('periods', [1, 2.5, 400, 10**5])
def test_the_stated_fit_accuracy_is_the_filters_steady_state_variance(periods):
    """fit_error_rms_ns(m) is sqrt((s**2 + 1/12) P(m) + 1/12), P from the Lyapunov equation."""
    driver = DriverStamps(DT_NS, 'fitted', random_latency_ns=RANDOM_NS,
                          fit_time_constant_s=periods * DT_NS * 1e-9)
    for held in (0, 1, 199, 10_000):
        expected = math.sqrt((RANDOM_NS**2 + 1 / 12) * lyapunov_variance(driver.fit_pole, held)
                             + 1 / 12)
        assert driver.fit_error_rms_ns(held) == pytest.approx(expected, rel=1e-9)
    with pytest.raises(ParameterError, match=r"^parameter 'held_samples' = -1 is invalid; "
                       r'expected an integer in \[0, inf\]$'):
        driver.fit_error_rms_ns(-1)


def test_fitted_stamps_recover_a_skewed_clock_within_the_stated_accuracy(seed_offset):
    """
    100 ppm fast, L = 1 ms, s = 200 us, dt = 5 ms, T = 2 s, re-syncs every 1 s (200 samples).

    Over 400 seeds, at samples past the settling time (the transient v (n - 1) r**n below
    1e-3 of the RMS), m = 0, 100 and 199 samples after a re-sync: the error stamp - tau - L -
    s has mean 0 (normal bound) and the variance of the Lyapunov equation (chi-square).
    """
    runs, tau_s, resync_ns = 400, 2.0, 1_000_000_000
    checks = {6000: 0, 6100: 100, 6199: 199, 7000: 0}
    confidence = check_confidence(2 * len(checks))
    pole = math.exp(-DT_NS / (tau_s * 1e9))
    variances = {n: (RANDOM_NS**2 + 1 / 12) * lyapunov_variance(pole, m) + 1 / 12
                 for n, m in checks.items()}
    slope = DT_NS * 100e-6
    settled = next(n for n in range(1, 10**5)
                   if slope * (n - 1) * pole**n < 1e-3 * math.sqrt(min(variances.values())))
    assert min(checks) >= settled
    instants = clock_instants(SensorClock(DT_NS, frequency_error_ppm=100.0), max(checks))
    errors = {n: [] for n in checks}
    for seed in range(71 + seed_offset, 71 + seed_offset + runs):
        driver = DriverStamps(DT_NS, 'fitted', latency_ns=LATENCY_NS,
                              random_latency_ns=RANDOM_NS, fit_time_constant_s=tau_s,
                              resync_ns=resync_ns, seed=seed)
        _, _, latencies, _ = stamped(driver, instants)
        for n in checks:
            errors[n].append(float(latencies[n - 1]) - LATENCY_NS - RANDOM_NS)
    tail = (1.0 - confidence) / 2.0
    for n, found in errors.items():
        found = numpy.array(found)
        assert abs(found.mean()) < normal_quantile(confidence) * math.sqrt(variances[n] / runs)
        statistic = float(numpy.sum(found**2)) / variances[n]
        assert stats.chi2.ppf(tail, runs) < statistic < stats.chi2.ppf(1 - tail, runs), n


@pytest.mark.parametrize('fields, name, allowed', [
    ({'dt_ns': 0}, 'dt_ns', r'an integer in \[1, 1000000000000000\] ns'),
    ({'policy': 'host'}, 'policy', 'one of true, sensor, arrival, fitted'),
    ({'policy': 3}, 'policy', 'one of true, sensor, arrival, fitted'),
    ({'latency_ns': -1}, 'latency_ns', r'an integer in \[0, 1000000000000\] ns'),
    ({'latency_ns': 1e6}, 'latency_ns', 'an integer'),
    ({'random_latency_ns': -0.5}, 'random_latency_ns',
     r'a finite real number in \[0.0, 100000000000.0\] ns'),
    ({'random_latency_ns': math.inf}, 'random_latency_ns', 'a finite real number'),
    ({'policy': 'fitted', 'fit_time_constant_s': 0.004}, 'fit_time_constant_s',
     r'a finite real number in \[0.005, 5000.0\] s \(dt_ns to 10\*\*6 dt_ns at dt_ns = '
     r'5000000\)'),
    ({'policy': 'fitted', 'fit_time_constant_s': 5000.5}, 'fit_time_constant_s',
     r'a finite real number in \[0.005, 5000.0\]'),
    ({'resync_ns': -1}, 'resync_ns', r'an integer in \[0, 4611686018427387904\] ns'),
    ({'time_offset_ns': -2**60 - 1}, 'time_offset_ns',
     r'an integer in \[-1152921504606846976, 1152921504606846976\] ns'),
    ({'seed': 2**63}, 'seed', r'an integer in \[0, 9223372036854775807\]'),
])
def test_bad_parameters_are_refused_by_name_and_range(fields, name, allowed):
    """Each field's bad value: one line naming it, quoting the value, stating the range."""
    arguments = {'dt_ns': DT_NS, **fields}
    with pytest.raises(ParameterError, match=rf"^parameter '{name}' = .* is invalid; "
                       rf'expected {allowed}') as raised:
        DriverStamps(**arguments)
    assert repr(fields[name]) in str(raised.value)


def test_the_time_constant_is_checked_only_where_it_is_used():
    """A 2 s period with the default T = 1 s is fine unless the policy is fitted."""
    assert DriverStamps(2_000_000_000, 'arrival').fit_time_constant_s == 1.0
    with pytest.raises(ParameterError, match="^parameter 'fit_time_constant_s' = 1.0 "):
        DriverStamps(2_000_000_000, 'fitted')


def test_blocks_and_instants_that_do_not_fit_are_refused():
    """A block not after the state, and instants that are not a 1-D int64 array."""
    driver = DriverStamps(DT_NS, 'fitted')
    instants = numpy.arange(1, 11, dtype=numpy.int64) * DT_NS
    with pytest.raises(ParameterError, match=r"^parameter 'first sample' = 2 is invalid; "
                       'expected 1: the sample after the last block'):
        driver.stamps(2, instants, driver.initial_state())
    for bad, shown in ((instants.astype(float), 'float64 array of shape (10,)'),
                       (instants.reshape(2, 5), 'int64 array of shape (2, 5)'),
                       (instants.astype(numpy.int32), 'int32 array of shape (10,)')):
        with pytest.raises(ParameterError, match=rf"^parameter 'instants_ns' = "
                           rf"'{re.escape(shown)}' is invalid; expected a one-dimensional "
                           'int64 array of true instants, ns$'):
            driver.stamps(1, bad, driver.initial_state())
