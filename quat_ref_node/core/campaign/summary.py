"""Summaries of a campaign's results that merge in any order: means, intervals, percentiles."""

import math
from typing import Any, Callable, Dict, Iterable, List, Tuple

import numpy
from numpy.typing import NDArray

from .runs import RunResult, TIMING_FIELD
from ..scoring.consistency import NEES_CONFIDENCE, NEES_DOF

Array = NDArray[numpy.float64]

#: Percentiles of the summaries.
PERCENTILES = (5.0, 50.0, 95.0)
#: Two-sided confidence of the intervals of the means.
MEAN_CONFIDENCE = 0.95

#: What a summary groups runs by (and their timing, in a campaign with timings).
GROUP_FIELDS = ('estimator', 'grade', 'motion', 'duration_s')
#: The metrics a summary describes.
SUMMARY_METRICS = ('rms_rad', 'max_rad', 'final_rad', 'drift_rad_per_s', 'tilt_rms_rad',
                   'yaw_rms_rad', 'nees_mean')


def group_fields(timed: bool) -> Tuple[str, ...]:
    """
    Return the fields a summary groups runs by: :data:`GROUP_FIELDS`, the timing after grade.

    :param timed: the campaign sweeps timings (its rows have :data:`TIMING_FIELD`).
    """
    if not timed:
        return GROUP_FIELDS
    after = GROUP_FIELDS.index('grade') + 1
    return GROUP_FIELDS[:after] + (TIMING_FIELD,) + GROUP_FIELDS[after:]


def student_quantile() -> Callable[[Any, Any], Any]:
    """
    Return scipy's Student quantile ``stdtrit(dof, p)``, imported on first use (0.25 s).

    A command calls this early to pay the import while its workers start.
    """
    # Student's quantile alone: scipy.stats would add seconds to every command's start.
    from scipy.special import stdtrit

    return stdtrit


class CampaignSummary:
    """
    Partial results of a campaign, merged in any grouping and order.

    It holds each completed run's scalars and checkpoints by key (a few kB per run, nothing
    per tick). :meth:`merge` is a union: associative, commutative, and a run counted twice (a
    retried task reported twice) counts once; the statistics are computed in key order, so
    they are bit-identical however the partial results were reduced.
    """

    def __init__(self, results: Iterable[RunResult] = ()) -> None:
        """
        Start from some results (failed ones are left out).

        :param results: run results.
        """
        self.runs: Dict[str, RunResult] = {}
        for result in results:
            if result.ok:
                self.runs[result.key] = result

    def merge(self, other: 'CampaignSummary') -> 'CampaignSummary':
        """
        Return the summary of both; neither is changed.

        :param other: the other partial summary.
        """
        merged = CampaignSummary()
        merged.runs = {**self.runs, **other.runs}
        return merged

    def group_fields(self) -> Tuple[str, ...]:
        """Return the fields the runs are grouped by (:func:`group_fields`)."""
        return group_fields(any(TIMING_FIELD in result.row for result in self.runs.values()))

    def groups(self) -> Dict[Tuple[Any, ...], List[RunResult]]:
        """Return the runs of each group of :meth:`group_fields`, in key order."""
        fields = self.group_fields()
        grouped: Dict[Tuple[Any, ...], List[RunResult]] = {}
        for key in sorted(self.runs):
            result = self.runs[key]
            grouped.setdefault(tuple(result.row[f] for f in fields), []).append(result)
        return dict(sorted(grouped.items(), key=lambda item: tuple(map(str, item[0]))))

    def table(self) -> List[Dict[str, Any]]:
        """
        Return one row per group: the runs, and per metric its mean, interval, std, percentiles.

        The interval is that of the mean; the percentiles :data:`PERCENTILES`; NaN where no
        run of the group has the metric.
        """
        stdtrit = student_quantile()
        rows = []
        fields = self.group_fields()
        for group, results in self.groups().items():
            row: Dict[str, Any] = dict(zip(fields, group))
            row['runs'] = len(results)
            for metric in SUMMARY_METRICS:
                values = numpy.array([r.row[metric] for r in results], dtype=float)
                values = values[numpy.isfinite(values)]
                described = describe(values, stdtrit)
                row.update({f'{metric}_{name}': value for name, value in described.items()})
            rows.append(row)
        return rows

    def bands(self, group: Tuple[Any, ...]) -> Dict[str, Array]:
        """
        Return the checkpoint times, the error-angle percentiles and the mean NEES of a group.

        :param group: a key of :meth:`groups`.
        :returns: ``times``, ``p5``/``p50``/``p95`` (rad), ``nees_mean`` and ``nees_runs``
            (the runs with a NEES at each checkpoint).
        """
        results = self.groups()[group]
        angles = numpy.array([r.checkpoint_angles for r in results], dtype=float)
        values = numpy.array([r.checkpoint_nees for r in results], dtype=float)
        bands = {'times': numpy.array(results[0].checkpoint_times)}
        with numpy.errstate(all='ignore'):
            for level in PERCENTILES:
                bands[f'p{level:g}'] = numpy.nanpercentile(angles, level, axis=0)
            counts = numpy.isfinite(values).sum(axis=0)
            bands['nees_runs'] = counts
            bands['nees_mean'] = numpy.where(counts > 0, numpy.nansum(values, axis=0)
                                             / numpy.maximum(counts, 1), numpy.nan)
        return bands


def describe(values: Array, t_quantile: Callable[[float, float], Any]) -> Dict[str, float]:
    """
    Return mean, the bounds of its two-sided confidence interval, std and percentiles.

    The interval is Student's t with n - 1 degrees of freedom at :data:`MEAN_CONFIDENCE`
    (NaN bounds with fewer than two values).

    :param values: finite values.
    :param t_quantile: Student's t quantile of (degrees of freedom, probability),
        ``scipy.special.stdtrit`` (as ``scipy.stats.t.ppf`` computes it).
    """
    count = len(values)
    nan = math.nan
    if count == 0:
        return {'mean': nan, 'ci_low': nan, 'ci_high': nan, 'std': nan,
                **{f'p{level:g}': nan for level in PERCENTILES}}
    mean = float(numpy.mean(values))
    std = float(numpy.std(values, ddof=1)) if count > 1 else nan
    half = (float(t_quantile(count - 1, 0.5 + 0.5 * MEAN_CONFIDENCE)) * std / math.sqrt(count)
            if count > 1 else nan)
    result = {'mean': mean, 'ci_low': mean - half, 'ci_high': mean + half, 'std': std}
    result.update({f'p{level:g}': float(numpy.percentile(values, level))
                   for level in PERCENTILES})
    return result


def nees_mean_bounds(runs: int, confidence: float = NEES_CONFIDENCE) -> Tuple[float, float]:
    """
    Return the two-sided bounds of the mean NEES over ``runs`` independent consistent runs.

    ``runs`` times the mean of chi-square(3) values is chi-square(3 runs).

    :param runs: the number of runs averaged, >= 1.
    :param confidence: the probability inside the bounds.
    """
    from ..scoring.consistency import chi_square_interval

    low, high = chi_square_interval(NEES_DOF * runs, confidence)
    return low / runs, high / runs
