"""
The timing read back from a delivered stream, against independent computations.

The fits against the normal equations solved in Python fractions; the intervals' statistics
and histograms against Python's statistics module and loops; the counts against the delivery
plans and Python loops over the messages; the drop count's variance against its sum written
out in fractions. Streams come from the sensor clock, the driver's stamps and the delivery
plan. The bounds' coverage over seeds and the rate checks are statistical families at the
false-alarm rate of statistics_bounds.py, with their base seed + ``seed_offset``.
"""

import bisect
from fractions import Fraction
import math
import statistics

import numpy
import pytest
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.core.imu.clock import SensorClock
from quat_ref_node.core.imu.delivery import Delivery
from quat_ref_node.core.imu.stamps import DriverStamps
from quat_ref_node.core.scoring.timing_analysis import (
    analyse_timing, check_rates, drop_count_variance, PERCENTILES, TimingAnalysis)
from scipy import stats
from statistics_bounds import check_confidence

DT_NS = 10_000_000


def delivered(clock: SensorClock, driver: DriverStamps, delivery: Delivery, count: int,
              blocks: int = 1) -> dict:
    """
    Return the record of every message of ``count`` samples, as analyse_timing takes it.

    :param clock: the sensor's clock.
    :param driver: the driver's stamps.
    :param delivery: the delivery.
    :param count: the samples.
    :param blocks: the blocks the samples are generated in.
    """
    clock_state, stamp_state = clock.initial_state(), driver.initial_state()
    delivery_state = delivery.initial_state()
    parts = {name: [] for name in ('samples', 'stamps_ns', 'true_instants_ns', 'true_starts_ns',
                                   'delivery_ns', 'duplicate', 'dropped_before',
                                   'burst_position')}
    plans = []
    edges = numpy.linspace(1, count + 1, blocks + 1).astype(int)
    for first, end in zip(edges[:-1], edges[1:]):
        starts, instants, clock_state = clock.intervals(int(first), int(end - first),
                                                        clock_state)
        block, stamp_state = driver.stamps(int(first), instants, stamp_state)
        plan, delivery_state = delivery.plan(int(first), instants, delivery_state)
        plans.append(plan)
        held = plan.samples - first
        for name, values in (('samples', plan.samples), ('stamps_ns', block.stamps_ns[held]),
                             ('true_instants_ns', instants[held]),
                             ('true_starts_ns', starts[held]),
                             ('delivery_ns', plan.delivery_ns), ('duplicate', plan.duplicate),
                             ('dropped_before', plan.dropped_before),
                             ('burst_position', plan.burst_position)):
            parts[name].append(values)
    record = {name: numpy.concatenate(values) for name, values in parts.items()}
    record['plans'] = plans
    return record


def analysed(record: dict, false_alarm: float = 1e-3) -> TimingAnalysis:
    """
    Return analyse_timing of a record from :func:`delivered`.

    :param record: the record.
    :param false_alarm: the bounds' false-alarm rate.
    """
    arrays = {name: value for name, value in record.items() if name != 'plans'}
    return analyse_timing(dt_ns=DT_NS, false_alarm=false_alarm, **arrays)


def exact_line(x: list, y: list) -> tuple:
    """
    Return the least-squares offset, slope and residual sum of squares, in fractions.

    The normal equations ``[[N, Sx], [Sx, Sxx]] (a, b) = (Sy, Sxy)`` solved by Cramer's rule.

    :param x: the abscissae, integers.
    :param y: the ordinates, integers.
    """
    n, sx, sy = len(x), sum(x), sum(y)
    sxx = sum(v * v for v in x)
    sxy = sum(u * v for u, v in zip(x, y))
    determinant = Fraction(n * sxx - sx * sx)
    offset = (sy * sxx - sx * sxy) / determinant
    slope = (n * sxy - sx * sy) / determinant
    squares = sum((v - offset - slope * u) ** 2 for u, v in zip(x, y))
    return offset, slope, squares, Fraction(sxx) - Fraction(sx * sx, n)


def plain_record(samples: numpy.ndarray, instants: numpy.ndarray,
                 stamps: numpy.ndarray) -> dict:
    """
    Return a record of one message per sample, each delivered at its instant.

    :param samples: the samples, increasing, consecutive.
    :param instants: their true instants.
    :param stamps: their stamps.
    """
    count = samples.size
    starts = numpy.concatenate([[instants[0] - DT_NS], instants[:-1]])
    return {'samples': samples, 'stamps_ns': stamps, 'true_instants_ns': instants,
            'true_starts_ns': starts, 'delivery_ns': instants,
            'duplicate': numpy.zeros(count, dtype=bool),
            'dropped_before': numpy.zeros(count, dtype=numpy.int64),
            'burst_position': numpy.zeros(count, dtype=numpy.int64)}


def test_both_lines_are_the_normal_equations_solved_in_fractions():
    """Instants near 10**12 ns: offsets, slopes, errors and RMS as the exact solution's."""
    rng = numpy.random.default_rng(5)
    samples = numpy.arange(100_000, 100_400, dtype=numpy.int64)
    instants = (samples * (DT_NS - 1_234) + 777_000
                + rng.integers(-300_000, 300_000, samples.size))
    stamps = instants + samples * 321 + rng.integers(0, 2_000_000, samples.size) - 5_000_000
    analysis = analysed(plain_record(samples, instants, stamps), false_alarm=0.01)
    nominal = [int(n) * DT_NS for n in samples]
    cases = ((analysis.stamp_fit, [int(v) for v in instants],
              [int(s - t) for s, t in zip(stamps, instants)]),
             (analysis.clock_fit, nominal, [int(t) - x for t, x in zip(instants, nominal)]))
    quantile = stats.t.ppf(1 - 0.005, samples.size - 2)
    for fit, x, y in cases:
        offset, slope, squares, spread = exact_line(x, y)
        n = len(x)
        variance = squares / (n - 2)
        mean = Fraction(sum(x), n)
        assert fit.count == n
        assert fit.slope == pytest.approx(float(slope), rel=1e-11)
        assert fit.offset_ns == pytest.approx(float(offset), rel=1e-9, abs=1e-3)
        assert fit.slope_se == pytest.approx(math.sqrt(variance / spread), rel=1e-9)
        assert fit.offset_se_ns == pytest.approx(
            math.sqrt(variance * (Fraction(1, n) + mean * mean / spread)), rel=1e-9)
        assert fit.residual_rms_ns == pytest.approx(math.sqrt(squares / n), rel=1e-9)
        assert fit.slope_bound == pytest.approx(quantile * fit.slope_se, rel=1e-9)
        assert fit.offset_bound_ns == pytest.approx(quantile * fit.offset_se_ns, rel=1e-9)
    stamp_slope = exact_line(*cases[0][1:])[1]
    assert analysis.skew_ppm == pytest.approx(float(stamp_slope) * 1e6, rel=1e-11)
    clock_slope = exact_line(*cases[1][1:])[1]
    assert analysis.frequency_error_ppm == pytest.approx(-float(clock_slope) * 1e6, rel=1e-11)


def test_intervals_summaries_and_histograms_are_those_of_python_loops():
    """Stamp intervals of the originals (across drops), true intervals, statistics, bins."""
    clock = SensorClock(DT_NS, frequency_error_ppm=-37.5, jitter_ns=50_000.0, seed=2)
    driver = DriverStamps(DT_NS, policy='arrival', latency_ns=1_000_000,
                          random_latency_ns=300_000.0, seed=2)
    delivery = Delivery(drop_probability=0.05, drop_run_mean=2.0, duplicate_probability=0.05,
                        seed=2)
    record = delivered(clock, driver, delivery, 3_000)
    analysis = analysed(record)
    originals = [i for i, copy in enumerate(record['duplicate']) if not copy]
    stamps = [int(record['stamps_ns'][i]) for i in originals]
    stamp_intervals = [b - a for a, b in zip(stamps, stamps[1:])]
    true_intervals = [int(record['true_instants_ns'][i]) - int(record['true_starts_ns'][i])
                      for i in originals]
    assert analysis.stamp_intervals_ns.tolist() == stamp_intervals
    assert analysis.true_intervals_ns.tolist() == true_intervals
    edges = analysis.histogram_edges_ns
    low = min(stamp_intervals + true_intervals)
    high = max(stamp_intervals + true_intervals)
    assert edges[0] == low and edges[-1] == high and edges.size == 65
    assert numpy.allclose(numpy.diff(edges), (high - low) / 64, rtol=1e-9)
    for values, summary, counts in (
            (stamp_intervals, analysis.stamp_interval_summary,
             analysis.stamp_interval_histogram),
            (true_intervals, analysis.true_interval_summary, analysis.true_interval_histogram)):
        assert summary.count == len(values)
        assert summary.mean_ns == pytest.approx(statistics.fmean(values), rel=1e-12)
        assert summary.std_ns == pytest.approx(statistics.stdev(values), rel=1e-9)
        assert (summary.min_ns, summary.max_ns) == (min(values), max(values))
        ordered = sorted(values)
        for level, value in zip(summary.percentiles, summary.percentile_values_ns):
            rank = level / 100 * (len(ordered) - 1)
            below = int(math.floor(rank))
            above = min(below + 1, len(ordered) - 1)
            exact = ordered[below] + (rank - below) * (ordered[above] - ordered[below])
            assert value == pytest.approx(exact, rel=1e-12)
        assert summary.percentiles == PERCENTILES
        binned = [0] * 64
        for value in values:
            binned[min(bisect.bisect_right(list(edges), value) - 1, 63)] += 1
        assert counts.tolist() == binned


def test_counts_are_the_injected_plans_exactly():
    """Drops, duplicates, missing samples, bursts and their sizes, runs and the read period."""
    clock = SensorClock(DT_NS, offset_ns=-2_000_000, frequency_error_ppm=80.0,
                        jitter_ns=100_000.0, seed=9)
    driver = DriverStamps(DT_NS, policy='sensor')
    for read_period, phase in ((0, 0), (40_000_000, 3_000_000), (25_000_000, 0)):
        delivery = Delivery(drop_probability=0.03, drop_run_mean=3.0,
                            duplicate_probability=0.02, read_period_ns=read_period,
                            read_phase_ns=phase, seed=9)
        record = delivered(clock, driver, delivery, 20_000, blocks=7)
        counts = analysed(record).counts
        plans = record['plans']
        assert counts.messages == sum(plan.samples.size for plan in plans)
        assert counts.drops == sum(plan.drops for plan in plans)
        assert counts.duplicates == sum(plan.duplicates for plan in plans)
        dropped = [int(n) for plan in plans for n in plan.dropped_samples]
        kept = sorted({int(n) for n in record['samples']})
        assert counts.samples == len(kept) == 20_000 - len(dropped)
        assert counts.missing_samples == sum(1 for n in dropped if kept[0] < n < kept[-1])
        assert counts.chain_samples == 20_000 - sum(1 for n in dropped if n > kept[-1])
        runs, previous = [], None
        for n in dropped:
            if previous is not None and n == previous + 1:
                runs[-1] += 1
            else:
                runs.append(1)
            previous = n
        if dropped and dropped[-1] == 20_000:
            runs.pop()  # the run after the last message: no message reports it
        assert counts.drop_runs.tolist() == runs
        groups = {}
        for time in record['delivery_ns'].tolist():
            groups[time] = groups.get(time, 0) + 1
        sizes = list(groups.values())
        assert counts.delivery_groups == len(groups)
        assert counts.bursts == sum(1 for size in sizes if size > 1)
        assert counts.burst_sizes.tolist() == [sizes.count(k) for k in range(max(sizes) + 1)]
        if read_period:
            assert counts.delivery_groups == sum(plan.bursts for plan in plans)
            assert counts.bursts > 0 and counts.read_period_ns == read_period
        else:
            # Only duplicates share a delivery time: no FIFO, no read period.
            assert counts.bursts == counts.duplicates and counts.read_period_ns is None


def test_drop_count_variance_is_its_sum_written_out():
    """The variance p (1 - p) (N + 2 sum (N - k) lambda^k) in fractions, lambda of any sign."""
    for p, run in ((0.01, 3.0), (0.3, 1.0), (0.5, 1.0), (0.2, 1.25), (0.1, 50.0),
                   (0.05, 1e6), (0.0, 4.0)):
        fraction_p = Fraction(p)
        correlation = 1 - 1 / (Fraction(run) * (1 - fraction_p))
        for count in (0, 1, 2, 3, 17, 400):
            pairs = sum((count - k) * correlation ** k for k in range(1, count))
            exact = fraction_p * (1 - fraction_p) * (count + 2 * pairs)
            assert drop_count_variance(count, p, run) == pytest.approx(
                float(exact), rel=1e-9, abs=1e-300), (p, run, count)
    assert drop_count_variance(1000, 0.1, 1 / 0.9) == pytest.approx(90.0, rel=1e-12)


def test_a_100_ppm_skew_over_1000_s_is_recovered_within_the_printed_bound(seed_offset):
    """Sensor-count stamps of a jittery clock 100 ppm fast; arrival stamps with latency."""
    confidence = check_confidence(6)
    e = Fraction(100, 10**6)
    offset = 4_321
    clock = SensorClock(DT_NS, offset_ns=offset, frequency_error_ppm=100.0,
                        jitter_ns=100_000.0, seed=11 + seed_offset)
    sensor = analysed(delivered(clock, DriverStamps(DT_NS, policy='sensor'), Delivery(),
                                100_000, blocks=3), false_alarm=1 - confidence)
    # sigma = n dt, tau = offset + n dt (1 - e) + J: sigma - tau = (e tau - offset - J)/(1 - e).
    assert sensor.stamp_fit.slope_bound_ppm < 0.01
    assert abs(sensor.skew_ppm - float(e / (1 - e)) * 1e6) <= sensor.stamp_fit.slope_bound_ppm
    assert abs(sensor.stamp_fit.offset_ns + float(offset / (1 - e))) <= (
        sensor.stamp_fit.offset_bound_ns)
    assert abs(sensor.frequency_error_ppm - 100.0) <= sensor.clock_fit.slope_bound_ppm
    assert abs(sensor.clock_fit.offset_ns - offset) <= sensor.clock_fit.offset_bound_ns
    arrival = DriverStamps(DT_NS, policy='arrival', latency_ns=2_000_000,
                           random_latency_ns=200_000.0, seed=12 + seed_offset)
    late = analysed(delivered(clock, arrival, Delivery(), 100_000), false_alarm=1 - confidence)
    # Arrival stamps keep true time: no skew, the mean latency L + s as the offset.
    assert abs(late.skew_ppm) <= late.stamp_fit.slope_bound_ppm < 0.05
    assert abs(late.stamp_fit.offset_ns - 2_200_000) <= late.stamp_fit.offset_bound_ns


def test_the_bounds_cover_the_true_coefficients_at_their_rate_over_seeds(seed_offset):
    """400 seeds: each of the four bounds at 5 % misses a binomial count of them."""
    seeds, false_alarm = 400, 0.05
    missed = numpy.zeros(4, dtype=int)
    for seed in range(seeds):
        clock = SensorClock(DT_NS, offset_ns=-700, frequency_error_ppm=-250.0,
                            jitter_ns=200_000.0, seed=20_000 + 10 * seed_offset + seed)
        driver = DriverStamps(DT_NS, policy='arrival', latency_ns=500_000,
                              random_latency_ns=100_000.0, seed=30_000 + 10 * seed_offset + seed)
        analysis = analysed(delivered(clock, driver, Delivery(), 2_000),
                            false_alarm=false_alarm)
        stamp, sensor = analysis.stamp_fit, analysis.clock_fit
        missed += [abs(stamp.slope) > stamp.slope_bound,
                   abs(stamp.offset_ns - 600_000) > stamp.offset_bound_ns,
                   abs(sensor.slope - 250e-6) > sensor.slope_bound,
                   abs(sensor.offset_ns + 700) > sensor.offset_bound_ns]
    low, high = stats.binom.interval(check_confidence(4), seeds, false_alarm)
    assert all(low <= count <= high for count in missed), (missed, low, high)


def test_the_counts_pass_the_configured_rates_and_fail_wrong_ones(seed_offset):
    """200,000 samples: drops, duplicates and runs pass their rates; 1.5 times them fail."""
    false_alarm = 1 - check_confidence(3)
    clock = SensorClock(DT_NS, frequency_error_ppm=12.5, seed=4)
    p, run, q = 0.02, 4.0, 0.01
    delivery = Delivery(drop_probability=p, drop_run_mean=run, duplicate_probability=q,
                        read_period_ns=30_000_000, seed=40 + seed_offset)
    counts = analysed(delivered(clock, DriverStamps(DT_NS), delivery, 200_000)).counts
    checks = check_rates(counts, p, run, q, false_alarm)
    assert checks.passed, checks
    assert checks.drop_runs.degrees_of_freedom >= 10
    assert checks.drops.expected == counts.chain_samples * p
    assert checks.duplicates.expected == counts.samples * q
    for wrong in (check_rates(counts, 1.5 * p, run, q, false_alarm),
                  check_rates(counts, p, 1.5 * run, q, false_alarm),
                  check_rates(counts, p, run, 1.5 * q, false_alarm)):
        assert not wrong.passed
    assert not check_rates(counts, 1.5 * p, run, q, false_alarm).drops.passed
    assert not check_rates(counts, p, 1.5 * run, q, false_alarm).drop_runs.passed
    assert not check_rates(counts, p, run, 1.5 * q, false_alarm).duplicates.passed


def test_degenerate_rates_are_exact():
    """No drops configured: one drop fails; L = 1: a run of two fails; no runs: untested."""
    clock = SensorClock(DT_NS)
    driver = DriverStamps(DT_NS)
    record = delivered(clock, driver, Delivery(), 100)
    counts = analysed(record).counts
    checks = check_rates(counts, 0.0, 1.0, 0.0)
    assert checks.passed and math.isnan(checks.drop_runs.p_value)
    record = delivered(clock, driver, Delivery(drop_probability=0.5, drop_run_mean=1.0,
                                               seed=1), 2_000)
    counts = analysed(record).counts
    assert counts.drop_runs.tolist() == [1] * counts.drops
    assert check_rates(counts, 0.5, 1.0, 0.0).drop_runs.passed
    assert not check_rates(counts, 0.0, 1.0, 0.0).drops.passed
    keep = numpy.ones(record['samples'].size, dtype=bool)
    # Merge two runs of one drop: remove the message between them.
    runs_at = numpy.flatnonzero(record['dropped_before'] == 1)
    pair = next(i for i, j in zip(runs_at, runs_at[1:]) if j == i + 1)
    keep[pair] = False
    merged = {name: value[keep] for name, value in record.items() if name != 'plans'}
    merged['dropped_before'] = merged['dropped_before'].copy()
    merged['dropped_before'][pair] = 3
    checks = check_rates(analyse_timing(dt_ns=DT_NS, **merged).counts, 0.5, 1.0, 0.0)
    assert not checks.drop_runs.passed and checks.drop_runs.statistic == 1.0


def bad_records():
    """Yield (name, record changes, message part) of inconsistent records."""
    yield 'samples', {'samples': [1.0, 2.0, 3.0, 4.0]}, 'integer array'
    yield 'stamps_ns', {'stamps_ns': [1, 2, 3]}, '4 entries'
    yield 'duplicate', {'duplicate': [True, False, False, False]}, 'duplicate\\[0\\]'
    yield 'duplicate', {'duplicate': [0, 1, 0, 0]}, 'bool'
    yield 'samples', {'samples': [1, 3, 2, 4], 'dropped_before': [0, 1, 0, 1]}, 'samples\\[2\\]'
    yield 'dropped_before', {'dropped_before': [0, 1, 0, 0]}, 'dropped_before\\[1\\]'
    yield 'dropped_before', {'dropped_before': [-1, 0, 0, 0]}, 'dropped_before\\[0\\]'
    yield 'delivery_ns', {'delivery_ns': [10, 30, 20, 40]}, 'delivery_ns\\[2\\]'
    yield 'burst_position', {'burst_position': [0, 1, 0, 0]}, 'burst_position\\[1\\]'
    yield 'true_starts_ns', {'true_starts_ns': [0, 10, 21, 30]}, 'true_starts_ns\\[2\\]'
    yield 'true_starts_ns', {'true_starts_ns': [10, 10, 20, 30]}, 'true_starts_ns\\[0\\]'
    yield 'samples', {'samples': [0, 1, 2, 3]}, 'samples\\[0\\]'


@pytest.mark.parametrize('name, changes, message', list(bad_records()))
def test_inconsistent_records_are_refused_by_name(name, changes, message):
    """Each array's type, length and consistency with the others, at the first bad message."""
    record = {'samples': [1, 2, 3, 4], 'stamps_ns': [11, 21, 31, 41],
              'true_instants_ns': [10, 20, 30, 40], 'true_starts_ns': [0, 10, 20, 30],
              'delivery_ns': [10, 20, 30, 40], 'duplicate': [False] * 4,
              'dropped_before': [0] * 4, 'burst_position': [0] * 4}
    record = {key: numpy.asarray(value) for key, value in {**record, **changes}.items()}
    with pytest.raises(ParameterError, match=message) as raised:
        analyse_timing(dt_ns=10, **record)
    assert raised.value.name.startswith(name)


def test_bad_values_are_refused_by_name():
    """dt_ns, false_alarm, bins and the configured rates, by name."""
    record = plain_record(numpy.arange(1, 5), numpy.arange(1, 5) * DT_NS,
                          numpy.arange(1, 5) * DT_NS)
    for name, value in (('dt_ns', 0), ('false_alarm', 0.0), ('bins', 0), ('false_alarm', 0.7)):
        arguments = {'dt_ns': DT_NS, name: value}
        with pytest.raises(ParameterError, match=f"'{name}'"):
            analyse_timing(**record, **arguments)
    three = {key: value[:2] for key, value in record.items()}
    with pytest.raises(ParameterError, match="'samples'"):
        analyse_timing(dt_ns=DT_NS, **three)
    counts = analyse_timing(dt_ns=DT_NS, **record).counts
    for name, arguments in (('drop_probability', (0.6, 1.0, 0.0)),
                            ('drop_run_mean', (0.1, 0.5, 0.0)),
                            ('duplicate_probability', (0.1, 2.0, -0.1))):
        with pytest.raises(ParameterError, match=f"'{name}'"):
            check_rates(counts, *arguments)
