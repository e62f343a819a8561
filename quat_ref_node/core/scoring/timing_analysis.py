"""
Reading the timing of a delivered IMU stream back: intervals, stamp and clock fits, counts.

The input is one record per delivered message, in delivery order, with its truth
(docs/timing.md §2, §7, §8): the sample ``n`` it holds, its stamp ``sigma`` (model time), the
sample's true instant ``tau_n`` and the start of its interval ``tau_(n-1)``, its delivery time,
whether it is a duplicate, the drops just before it and its position in its burst.
:func:`analyse_timing` gives (docs/timing.md §10):

- the stamp intervals (the stamp differences of consecutive originals, duplicates left out)
  and the true intervals ``tau_n - tau_(n-1)`` of the delivered samples, summarized and
  histogrammed on common bin edges;
- the stamps' line: ordinary least squares of ``sigma - tau`` against ``tau`` over the
  originals, ``a + b tau``: ``a`` the stamps' offset (ns, at model time 0), ``b`` their skew;
- the sensor clock's line: ``tau - n dt`` against ``n dt`` over the originals: its offset
  (``offset_ns``) and minus the sensor's frequency error ``e`` (``tau_n = offset + n dt (1 -
  e)``, positive ``e`` early);
- the counts: messages, samples, drops, duplicates, bursts, the runs of drops, the read period.

Each line comes with the standard errors of its two coefficients from the residuals and a
two-sided Student t bound at a stated false-alarm rate. :func:`check_rates` tests the counts
against the configured drop rate, mean drop run and duplicate probability.
"""

from dataclasses import dataclass
import math
from typing import Optional, Tuple

import numpy
from numpy.typing import ArrayLike, NDArray

from ..errors import ParameterError, require_int, require_real

IntArray = NDArray[numpy.int64]
FloatArray = NDArray[numpy.float64]

#: The percentiles each interval summary reports, percent.
PERCENTILES = (0.0, 1.0, 5.0, 25.0, 50.0, 75.0, 95.0, 99.0, 100.0)
#: The bins of the interval histograms.
HISTOGRAM_BINS = 64
#: The default two-sided false-alarm rate of the fits' bounds and of each rate check.
FALSE_ALARM = 1e-3
#: The smallest expected count of a bin of the drop runs' chi-square (bins are pooled to it).
MIN_EXPECTED = 5.0
#: The largest ``n dt`` of a sample: model time stays below 2**62 ns.
MAX_MODEL_TIME_NS = 2**62


@dataclass(frozen=True)
class IntervalSummary:
    """
    Summary statistics of a series of intervals, ns.

    :param count: the number of intervals.
    :param mean_ns: their mean.
    :param std_ns: their standard deviation (divisor ``count - 1``; 0 for one interval).
    :param min_ns: the shortest.
    :param max_ns: the longest.
    :param percentiles: the percentiles reported, percent (:data:`PERCENTILES`).
    :param percentile_values_ns: the intervals at those percentiles (linear interpolation).
    """

    count: int
    mean_ns: float
    std_ns: float
    min_ns: int
    max_ns: int
    percentiles: Tuple[float, ...]
    percentile_values_ns: Tuple[float, ...]


@dataclass(frozen=True)
class LineFit:
    """
    An ordinary least-squares line ``y = offset + slope x`` (x and y in ns) and its bounds.

    The standard errors assume independent residuals of one variance, estimated as ``RSS /
    (count - 2)``; each bound is ``t_quantile`` standard errors, the two-sided Student t
    quantile with ``count - 2`` degrees of freedom at ``false_alarm``.

    :param count: the number of points.
    :param offset_ns: the line at x = 0, ns.
    :param slope: its slope, ns per ns.
    :param offset_se_ns: the offset's standard error, ns.
    :param slope_se: the slope's standard error.
    :param residual_rms_ns: the RMS of the residuals about the line, ``sqrt(RSS / count)``.
    :param false_alarm: the probability that a bound misses the true coefficient.
    :param t_quantile: the bounds' multiple of the standard errors.
    """

    count: int
    offset_ns: float
    slope: float
    offset_se_ns: float
    slope_se: float
    residual_rms_ns: float
    false_alarm: float
    t_quantile: float

    @property
    def offset_bound_ns(self) -> float:
        """Return the bound on the offset's error at :attr:`false_alarm`, ns."""
        return self.t_quantile * self.offset_se_ns

    @property
    def slope_bound(self) -> float:
        """Return the bound on the slope's error at :attr:`false_alarm`."""
        return self.t_quantile * self.slope_se

    @property
    def slope_ppm(self) -> float:
        """Return the slope, ppm."""
        return self.slope * 1e6

    @property
    def slope_bound_ppm(self) -> float:
        """Return the slope's bound, ppm."""
        return self.slope_bound * 1e6


@dataclass(frozen=True)
class TimingCounts:
    """
    What was delivered: messages, samples, drops, duplicates and bursts.

    :param messages: the messages.
    :param samples: the distinct samples delivered (the originals).
    :param drops: the samples dropped before the messages: the sum of ``dropped_before``.
    :param missing_samples: the sample indices between the first and the last delivered that
        none holds (``drops`` less the first message's ``dropped_before``).
    :param duplicates: the duplicate messages.
    :param delivery_groups: the distinct delivery times (FIFO reads with a message).
    :param bursts: the delivery times with more than one message.
    :param burst_sizes: ``burst_sizes[k]``, the delivery times with k messages (k from 0).
    :param drop_runs: the length of each run of drops before a message, in order.
    :param read_period_ns: with a burst of two samples or more, the greatest common divisor
        of the gaps between consecutive delivery times (exact for reads on a timer of an
        integer period); else None.
    """

    messages: int
    samples: int
    drops: int
    missing_samples: int
    duplicates: int
    delivery_groups: int
    bursts: int
    burst_sizes: IntArray
    drop_runs: IntArray
    read_period_ns: Optional[int]

    @property
    def chain_samples(self) -> int:
        """Return the samples the drop chain ran over: the delivered and the dropped ones."""
        return self.samples + self.drops


@dataclass(frozen=True)
class TimingAnalysis:
    """
    The timing of a delivered stream read back (:func:`analyse_timing`).

    :param dt_ns: the nominal sample period, ns.
    :param stamp_intervals_ns: the stamp differences of consecutive originals, int64.
    :param true_intervals_ns: ``tau_n - tau_(n-1)`` of each delivered sample, int64.
    :param stamp_interval_summary: the stamp intervals' statistics.
    :param true_interval_summary: the true intervals' statistics.
    :param histogram_edges_ns: the common bin edges of both histograms, ns.
    :param stamp_interval_histogram: the stamp intervals per bin.
    :param true_interval_histogram: the true intervals per bin.
    :param stamp_fit: ``sigma - tau`` against ``tau``: the stamps' offset and skew.
    :param clock_fit: ``tau - n dt`` against ``n dt``: the sensor's offset and ``-e``.
    :param counts: the counts.
    """

    dt_ns: int
    stamp_intervals_ns: IntArray
    true_intervals_ns: IntArray
    stamp_interval_summary: IntervalSummary
    true_interval_summary: IntervalSummary
    histogram_edges_ns: FloatArray
    stamp_interval_histogram: IntArray
    true_interval_histogram: IntArray
    stamp_fit: LineFit
    clock_fit: LineFit
    counts: TimingCounts

    @property
    def skew_ppm(self) -> float:
        """Return the stamps' skew, ppm: positive when the stamps run fast of true time."""
        return self.stamp_fit.slope_ppm

    @property
    def frequency_error_ppm(self) -> float:
        """Return the sensor's frequency error e, ppm (docs/timing.md §2: positive early)."""
        return -self.clock_fit.slope_ppm


@dataclass(frozen=True)
class RateTest:
    """
    One count tested against its configured law.

    :param observed: what was counted (for the runs, their mean length).
    :param expected: its expectation under the configured law.
    :param statistic: the test's statistic (a chi-square's value).
    :param degrees_of_freedom: its degrees of freedom; 0 where no chi-square applies.
    :param p_value: the probability of a statistic at least as extreme; NaN if untestable.
    :param passed: ``p_value >= false_alarm``, or untestable.
    """

    observed: float
    expected: float
    statistic: float
    degrees_of_freedom: int
    p_value: float
    passed: bool


@dataclass(frozen=True)
class RateChecks:
    """
    The counts against the configured rates (:func:`check_rates`), each at ``false_alarm``.

    :param false_alarm: each test's false-alarm rate (the three together at most 3 times it).
    :param drops: the drop count against ``N p`` with the Gilbert-Elliott chain's variance.
    :param duplicates: the duplicate count, exact binomial over the delivered samples.
    :param drop_runs: the runs' lengths against the geometric law of mean L.
    """

    false_alarm: float
    drops: RateTest
    duplicates: RateTest
    drop_runs: RateTest

    @property
    def passed(self) -> bool:
        """Return whether every test passed."""
        return self.drops.passed and self.duplicates.passed and self.drop_runs.passed


def _int_series(name: str, value: ArrayLike, count: Optional[int]) -> IntArray:
    """Return ``value`` as a 1-D int64 array (of ``count`` entries if given), or raise."""
    array = numpy.asarray(value)
    if array.ndim != 1 or array.dtype.kind not in 'iu' or (
            count is not None and array.size != count):
        length = 'any length' if count is None else f'{count} entries'
        raise ParameterError(name, value, f'a 1-D integer array of {length}')
    if array.dtype.kind == 'u' and array.size and int(array.max()) > numpy.iinfo('int64').max:
        raise ParameterError(name, value, 'integers below 2**63')
    return array.astype(numpy.int64)


def _refuse(name: str, array: NDArray, bad: NDArray[numpy.bool_], allowed: str) -> None:
    """Raise for the first message where ``bad`` holds, naming it, if any does."""
    if bad.any():
        index = int(numpy.argmax(bad))
        raise ParameterError(f'{name}[{index}]', array[index].item(), allowed)


def summarize_intervals(intervals_ns: IntArray) -> IntervalSummary:
    """
    Return the summary statistics of int64 intervals.

    :param intervals_ns: at least one interval, ns.
    """
    values = intervals_ns.astype(float)
    return IntervalSummary(
        count=int(values.size), mean_ns=float(values.mean()),
        std_ns=float(values.std(ddof=1)) if values.size > 1 else 0.0,
        min_ns=int(intervals_ns.min()), max_ns=int(intervals_ns.max()),
        percentiles=PERCENTILES,
        percentile_values_ns=tuple(float(v) for v in numpy.percentile(values, PERCENTILES)))


def fit_line(x_ns: IntArray, y_ns: IntArray, false_alarm: float = FALSE_ALARM) -> LineFit:
    """
    Return the least-squares line of int64 ``y`` against int64 ``x`` with its bounds.

    Both are shifted by their first value in exact int64 arithmetic, then centred in float64,
    so that instants of 10**12 ns and more lose no digits to the fit.

    :param x_ns: the abscissae, ns, at least 3 and not all equal.
    :param y_ns: the ordinates, ns, as many.
    :param false_alarm: the bounds' two-sided false-alarm rate, in [1e-15, 0.5].
    :raises ParameterError: for fewer than 3 points or a single abscissa.
    """
    false_alarm = require_real('false_alarm', false_alarm, 1e-15, 0.5)
    count = int(x_ns.size)
    if count < 3:
        raise ParameterError('samples', count, 'at least 3 delivered samples for a line')
    x0, y0 = int(x_ns[0]), int(y_ns[0])
    x = (x_ns - x0).astype(float)
    y = (y_ns - y0).astype(float)
    x_mean, y_mean = float(x.mean()), float(y.mean())
    dx, dy = x - x_mean, y - y_mean
    spread = float(dx @ dx)
    if spread == 0.0:
        raise ParameterError('samples', count, 'samples at more than one instant')
    slope = float(dx @ dy) / spread
    residuals = dy - slope * dx
    squares = float(residuals @ residuals)
    variance = squares / (count - 2)
    centre = x0 + x_mean
    # Imported when first needed: building the quat_ref parser must not load scipy.
    from scipy.stats import t as student

    return LineFit(
        count=count, offset_ns=y0 + y_mean - slope * centre, slope=slope,
        offset_se_ns=math.sqrt(variance * (1.0 / count + centre * centre / spread)),
        slope_se=math.sqrt(variance / spread), residual_rms_ns=math.sqrt(squares / count),
        false_alarm=false_alarm,
        t_quantile=float(student.ppf(1.0 - false_alarm / 2.0, count - 2)))


def _checked_record(samples: ArrayLike, stamps_ns: ArrayLike, true_instants_ns: ArrayLike,
                    true_starts_ns: ArrayLike, delivery_ns: ArrayLike, duplicate: ArrayLike,
                    dropped_before: ArrayLike, burst_position: ArrayLike) -> Tuple[NDArray, ...]:
    """Return the record's arrays checked for shape, type and consistency, or raise."""
    samples = _int_series('samples', samples, None)
    count = samples.size
    if count < 3:
        raise ParameterError('samples', samples, 'at least 3 messages')
    stamps = _int_series('stamps_ns', stamps_ns, count)
    instants = _int_series('true_instants_ns', true_instants_ns, count)
    starts = _int_series('true_starts_ns', true_starts_ns, count)
    delivery = _int_series('delivery_ns', delivery_ns, count)
    drops = _int_series('dropped_before', dropped_before, count)
    positions = _int_series('burst_position', burst_position, count)
    copies = numpy.asarray(duplicate)
    if copies.shape != (count,) or copies.dtype != bool:
        raise ParameterError('duplicate', duplicate, f'a 1-D bool array of {count} entries')
    _refuse('duplicate', copies, copies[:1], 'False: the first message is no copy')
    # A duplicate repeats the message before it, sample, instants and all (the first message
    # is none, so the roll's wrap-around never counts).
    for name, array in (('samples', samples), ('true_instants_ns', instants),
                        ('true_starts_ns', starts)):
        _refuse(name, array, copies & (array != numpy.roll(array, 1)),
                'the value of the message before it, which it duplicates')
    _refuse('dropped_before', drops, copies & (drops != 0), '0 for a duplicate')
    originals = ~copies
    kept = samples[originals]
    gaps = numpy.diff(kept) - 1
    bad_order = numpy.zeros(count, dtype=bool)
    bad_order[numpy.flatnonzero(originals)[1:]] = gaps < 0
    _refuse('samples', samples, bad_order, 'samples increasing over the originals')
    bad_drops = numpy.zeros(count, dtype=bool)
    bad_drops[numpy.flatnonzero(originals)[1:]] = drops[originals][1:] != gaps
    _refuse('dropped_before', drops, bad_drops | (drops < 0),
            'the samples missing since the message before (>= 0)')
    _refuse('true_starts_ns', starts, starts >= instants, 'a start before the true instant')
    bad_chain = numpy.zeros(count, dtype=bool)
    adjacent = gaps == 0
    bad_chain[numpy.flatnonzero(originals)[1:]] = adjacent & (
        starts[originals][1:] != instants[originals][:-1])
    _refuse('true_starts_ns', starts, bad_chain,
            'the true instant of the sample before, when it was delivered')
    late = numpy.concatenate([[False], numpy.diff(delivery) < 0])
    _refuse('delivery_ns', delivery, late, 'delivery times in non-decreasing order')
    same = numpy.concatenate([[False], delivery[1:] == delivery[:-1]])
    expected = numpy.where(same, numpy.roll(positions, 1) + 1, 0)
    bad_positions = (positions != expected)
    bad_positions[0] = positions[0] < 0
    _refuse('burst_position', positions, bad_positions,
            'the count of the earlier messages at the same delivery time')
    return samples, stamps, instants, starts, delivery, copies, drops


def _counts(samples: IntArray, delivery: IntArray, copies: NDArray[numpy.bool_],
            drops: IntArray) -> TimingCounts:
    """Return the counts of a checked record."""
    originals = ~copies
    kept = samples[originals]
    group_starts = numpy.flatnonzero(numpy.concatenate([[True], numpy.diff(delivery) != 0]))
    sizes = numpy.diff(numpy.append(group_starts, samples.size))
    distinct = numpy.add.reduceat(originals.astype(numpy.int64), group_starts)
    read_period = None
    if group_starts.size > 1 and bool((distinct > 1).any()):
        read_period = int(numpy.gcd.reduce(numpy.diff(delivery[group_starts])))
    runs = drops[originals]
    return TimingCounts(
        messages=int(samples.size), samples=int(kept.size), drops=int(drops.sum()),
        missing_samples=int(kept[-1] - kept[0] + 1 - kept.size), duplicates=int(copies.sum()),
        delivery_groups=int(group_starts.size), bursts=int((sizes > 1).sum()),
        burst_sizes=numpy.bincount(sizes).astype(numpy.int64), drop_runs=runs[runs > 0],
        read_period_ns=read_period)


def analyse_timing(samples: ArrayLike, stamps_ns: ArrayLike, true_instants_ns: ArrayLike,
                   true_starts_ns: ArrayLike, delivery_ns: ArrayLike, duplicate: ArrayLike,
                   dropped_before: ArrayLike, burst_position: ArrayLike, dt_ns: int,
                   false_alarm: float = FALSE_ALARM,
                   bins: int = HISTOGRAM_BINS) -> TimingAnalysis:
    """
    Return the timing of a delivered stream read back from its messages and their truth.

    Every array has one entry per message, in delivery order (docs/timing.md §8). The fits
    and the stamp intervals take the originals only: a duplicate repeats its original's sample
    and says nothing new of the clock or the stamps.

    :param samples: the sample n each message holds, int64, from 1.
    :param stamps_ns: the stamp sigma the driver wrote, int64 ns of model time.
    :param true_instants_ns: tau_n, int64 ns.
    :param true_starts_ns: tau_(n-1), the start of the sample's interval, int64 ns.
    :param delivery_ns: when it was handed over, int64 ns, non-decreasing.
    :param duplicate: whether it is the second copy of the message before it, bool.
    :param dropped_before: the samples dropped just before it, int64 (0 for a duplicate).
    :param burst_position: its position among the messages handed over at its time, int64.
    :param dt_ns: the nominal sample period, ns, in [1, 10**15].
    :param false_alarm: the fits' bounds' two-sided false-alarm rate, in [1e-15, 0.5].
    :param bins: the bins of the interval histograms, in [1, 10**6].
    :raises ParameterError: naming the first inconsistent array and message, or a bad value.
    """
    dt_ns = require_int('dt_ns', dt_ns, 1, 10**15, 'ns')
    bins = require_int('bins', bins, 1, 10**6)
    samples, stamps, instants, starts, delivery, copies, drops = _checked_record(
        samples, stamps_ns, true_instants_ns, true_starts_ns, delivery_ns, duplicate,
        dropped_before, burst_position)
    _refuse('samples', samples, (samples < 1) | (samples > MAX_MODEL_TIME_NS // dt_ns),
            f'a sample in [1, {MAX_MODEL_TIME_NS // dt_ns}] (n dt below 2**62 ns)')
    originals = ~copies
    kept, kept_instants = samples[originals], instants[originals]
    if kept.size < 3:
        raise ParameterError('duplicate', duplicate, 'at least 3 originals (not duplicates)')
    stamp_intervals = numpy.diff(stamps[originals])
    true_intervals = kept_instants - starts[originals]
    edges = numpy.histogram_bin_edges(
        numpy.concatenate([stamp_intervals, true_intervals]).astype(float), bins)
    nominal = kept * dt_ns
    return TimingAnalysis(
        dt_ns=dt_ns, stamp_intervals_ns=stamp_intervals, true_intervals_ns=true_intervals,
        stamp_interval_summary=summarize_intervals(stamp_intervals),
        true_interval_summary=summarize_intervals(true_intervals), histogram_edges_ns=edges,
        stamp_interval_histogram=numpy.histogram(stamp_intervals, edges)[0].astype(numpy.int64),
        true_interval_histogram=numpy.histogram(true_intervals, edges)[0].astype(numpy.int64),
        stamp_fit=fit_line(kept_instants, stamps[originals] - kept_instants, false_alarm),
        clock_fit=fit_line(nominal, kept_instants - nominal, false_alarm),
        counts=_counts(samples, delivery, copies, drops))


def drop_count_variance(samples: int, drop_probability: float, drop_run_mean: float) -> float:
    """
    Return the variance of the drops among ``samples`` consecutive samples of the chain.

    ``p (1 - p) (N + 2 S)``, ``S = sum_(k=1)^(N-1) (N - k) lambda^k = lambda (N u - (1 -
    lambda^N)) / u^2``, ``u = 1 - lambda = 1 / (L (1 - p))`` (docs/timing.md §8), with
    ``1 - lambda^N = -expm1(N log1p(-u))`` for ``0 < lambda < 1``: relative error below
    ``2 eps / (N u)``, 10**-10 at the longest runs.

    :param samples: N, >= 0.
    :param drop_probability: p, in [0, 0.5].
    :param drop_run_mean: L, in [1, 10**6].
    """
    count = require_int('samples', samples, 0)
    p = require_real('drop_probability', drop_probability, 0.0, 0.5)
    run = require_real('drop_run_mean', drop_run_mean, 1.0, 1e6, 'samples')
    u = 1.0 / (run * (1.0 - p))
    correlation = 1.0 - u
    if correlation > 0.0:
        unreached = -math.expm1(count * math.log1p(-u))
    else:
        unreached = 1.0 - correlation ** count
    pairs = correlation * (count * u - unreached) / (u * u)
    return p * (1.0 - p) * (count + 2.0 * pairs)


def _drop_count_test(counts: TimingCounts, p: float, run: float, false_alarm: float
                     ) -> RateTest:
    """Return the drop count's test against ``N p`` (chi-square of 1 dof of its z-score)."""
    from scipy.stats import chi2

    expected = counts.chain_samples * p
    variance = drop_count_variance(counts.chain_samples, p, run)
    if variance == 0.0:
        # No drops configured: any drop refutes it.
        fits = counts.drops == 0
        return RateTest(float(counts.drops), expected, 0.0 if fits else math.inf, 1,
                        1.0 if fits else 0.0, fits)
    statistic = (counts.drops - expected) ** 2 / variance
    p_value = float(chi2.sf(statistic, 1))
    return RateTest(float(counts.drops), expected, statistic, 1, p_value,
                    p_value >= false_alarm)


def _duplicate_test(counts: TimingCounts, q: float, false_alarm: float) -> RateTest:
    """Return the duplicate count's exact binomial test over the delivered samples."""
    from scipy.stats import binomtest

    expected = counts.samples * q
    spread = expected * (1.0 - q)
    deviation = (counts.duplicates - expected) ** 2
    statistic = deviation / spread if spread > 0.0 else (0.0 if deviation == 0.0 else math.inf)
    p_value = float(binomtest(counts.duplicates, counts.samples, q).pvalue)
    return RateTest(float(counts.duplicates), expected, statistic, 1, p_value,
                    p_value >= false_alarm)


def _run_test(counts: TimingCounts, run: float, false_alarm: float) -> RateTest:
    """Return the drop runs' chi-square against the geometric law of mean ``run``."""
    from scipy.stats import chi2

    runs = counts.drop_runs
    if runs.size == 0:
        return RateTest(math.nan, run, math.nan, 0, math.nan, True)
    mean = float(runs.mean())
    stay = 1.0 - 1.0 / run
    if stay == 0.0:
        # L = 1: every run is a single drop, exactly.
        longer = int((runs > 1).sum())
        return RateTest(mean, run, float(longer), 0, 0.0 if longer else 1.0, longer == 0)
    total = runs.size
    # Single lengths 1, 2, ... while both that bin and the tail after it expect enough runs.
    singles = 0
    while (total * (1.0 - stay) * stay ** singles >= MIN_EXPECTED
           and total * stay ** (singles + 1) >= MIN_EXPECTED):
        singles += 1
    if singles == 0:
        return RateTest(mean, run, math.nan, 0, math.nan, True)
    lengths = numpy.arange(1, singles + 1)
    expected = total * numpy.append((1.0 - stay) * stay ** (lengths - 1), stay ** singles)
    observed = numpy.append(numpy.bincount(runs, minlength=singles + 1)[1:singles + 1],
                            int((runs > singles).sum()))
    statistic = float(((observed - expected) ** 2 / expected).sum())
    p_value = float(chi2.sf(statistic, singles))
    return RateTest(mean, run, statistic, singles, p_value, p_value >= false_alarm)


def check_rates(counts: TimingCounts, drop_probability: float, drop_run_mean: float,
                duplicate_probability: float, false_alarm: float = FALSE_ALARM) -> RateChecks:
    """
    Return the counts tested against the configured delivery (docs/timing.md §8, §10).

    - drops: ``(D - N p)^2 / Var D``, chi-square of 1 degree of freedom (normal
      approximation), N the samples the chain ran over (:attr:`TimingCounts.chain_samples`),
      ``Var D`` :func:`drop_count_variance`;
    - duplicates: the exact two-sided binomial test of their count over the delivered samples
      at ``q`` (its statistic is Pearson's, for reading);
    - drop runs: Pearson's chi-square of the runs' lengths against ``P(k) = b^(k-1) (1 -
      b)``, ``b = 1 - 1/L``, the lengths 1, 2, ... each a bin while it and the tail after it
      expect :data:`MIN_EXPECTED` runs, the rest pooled; untestable (NaN, passed) with too
      few runs; with ``L = 1`` exact: a run longer than 1 fails.

    :param counts: the counts (:attr:`TimingAnalysis.counts`).
    :param drop_probability: p, the configured stationary drop rate, in [0, 0.5].
    :param drop_run_mean: L, the configured mean drop run, samples, in [1, 10**6].
    :param duplicate_probability: q, in [0, 1].
    :param false_alarm: each test's false-alarm rate, in [1e-15, 0.5].
    """
    p = require_real('drop_probability', drop_probability, 0.0, 0.5)
    run = require_real('drop_run_mean', drop_run_mean, 1.0, 1e6, 'samples')
    q = require_real('duplicate_probability', duplicate_probability, 0.0, 1.0)
    false_alarm = require_real('false_alarm', false_alarm, 1e-15, 0.5)
    return RateChecks(false_alarm=false_alarm, drops=_drop_count_test(counts, p, run, false_alarm),
                      duplicates=_duplicate_test(counts, q, false_alarm),
                      drop_runs=_run_test(counts, run, false_alarm))
