"""
Running statistics of errors that merge: least-squares slopes, an error angle's statistics.

:class:`LinearFit` fits several series against time, block by block (Chan);
:class:`ErrorStatistics` keeps the count, RMS, max, final value and drift rate of an error angle
in bounded memory, and merges with the statistics of other samples in any order of pairs.
"""

import copy
import math
from typing import Dict, Optional

import numpy
from numpy.typing import NDArray

from ..algebra.timebase import ns_to_seconds

Array = NDArray[numpy.float64]
Stamps = NDArray[numpy.int64]


class LinearFit:
    """Least-squares slopes of several series against time, merged block by block (Chan)."""

    def __init__(self, columns: int) -> None:
        """
        Start with no samples.

        :param columns: the number of series fitted at once.
        """
        self.count = 0
        self.mean_t = 0.0
        self.mean_y = numpy.zeros(columns)
        self.spread_t = 0.0
        self.spread_ty = numpy.zeros(columns)

    def add(self, t: Array, y: Array) -> None:
        """
        Add samples.

        :param t: times, (N,).
        :param y: values, (N, columns).
        """
        if len(t) == 0:
            return
        mean_t, mean_y = float(numpy.mean(t)), numpy.mean(y, axis=0)
        self._combine(len(t), mean_t, mean_y, float(numpy.sum((t - mean_t) ** 2)),
                      (t - mean_t) @ (y - mean_y))

    def shift(self, offset: float) -> None:
        """
        Move the time origin: every time so far becomes ``t + offset``.

        :param offset: added to the times, in their unit.
        """
        self.mean_t += offset

    def merge(self, other: 'LinearFit') -> None:
        """
        Add the samples of another fit of as many series, times on the same origin.

        :param other: the other fit, unchanged.
        """
        if other.count:
            self._combine(other.count, other.mean_t, other.mean_y, other.spread_t,
                          other.spread_ty)

    def _combine(self, count: int, mean_t: float, mean_y: Array, spread_t: float,
                 spread_ty: Array) -> None:
        """Add a block of ``count`` samples given by its means and centred sums (Chan)."""
        total = self.count + count
        weight = self.count * count / total
        delta_t, delta_y = mean_t - self.mean_t, mean_y - self.mean_y
        self.spread_t += spread_t + delta_t * delta_t * weight
        self.spread_ty = self.spread_ty + spread_ty + delta_t * delta_y * weight
        self.mean_t += delta_t * count / total
        self.mean_y = self.mean_y + delta_y * count / total
        self.count = total

    def slopes(self) -> Array:
        """Return the slope of each series (NaN with fewer than two distinct times)."""
        if self.count < 2 or self.spread_t == 0.0:
            return numpy.full(len(self.mean_y), numpy.nan)
        return self.spread_ty / self.spread_t


class ErrorStatistics:
    """
    Running statistics of an error angle, merged batch by batch (bounded memory).

    The angle may be signed (the yaw error): the RMS and the drift rate are those of the
    values, the max is the largest magnitude and the final value keeps its sign. The drift
    rate is the least-squares slope of the angle against time, from the same centred,
    mergeable fit the algorithm benchmarks use, so long runs lose no digits. Statistics of
    separate runs combine with :meth:`merged`, associatively (up to rounding), so that many
    can be reduced in any order of pairs; adding batches in stamp order is merging them.
    """

    def __init__(self) -> None:
        """Start with no samples."""
        self.count = 0
        self.sum_squares = 0.0
        self.max_angle = 0.0
        self.max_stamp_ns = 0
        self.final_angle = 0.0
        self.final_stamp_ns = 0
        self.first_stamp_ns = 0
        self._fit = LinearFit(1)

    def add(self, stamps_ns: Stamps, angles: Array) -> None:
        """
        Add samples, in stamp order.

        :param stamps_ns: their stamps, int64 ns, non-decreasing.
        :param angles: their error angles, rad.
        """
        if len(angles) == 0:
            return
        angles = numpy.asarray(angles, dtype=float)
        stamps = numpy.asarray(stamps_ns, dtype=numpy.int64)
        if self.count == 0:
            self.first_stamp_ns = int(stamps[0])
            self.max_angle = -1.0
        # Seconds since the first sample, from an exact integer difference.
        self._fit.add(ns_to_seconds(stamps - self.first_stamp_ns), angles[:, None])
        self.count += len(angles)
        self.sum_squares += float(numpy.dot(angles, angles))
        magnitudes = numpy.abs(angles)
        worst = int(numpy.argmax(magnitudes))
        if magnitudes[worst] > self.max_angle:
            self.max_angle, self.max_stamp_ns = float(magnitudes[worst]), int(stamps[worst])
        self.final_angle, self.final_stamp_ns = float(angles[-1]), int(stamps[-1])

    def merged(self, other: 'ErrorStatistics') -> 'ErrorStatistics':
        """
        Return the statistics of both sets of samples, ``self``'s taken as the earlier ones.

        The max is the first of equal ones, the final value the one of the later final stamp
        (``other``'s on a tie), the drift rate the fit to all samples; neither is changed.

        :param other: the other statistics.
        """
        result = copy.deepcopy(self)
        result._absorb(copy.deepcopy(other))
        return result

    def _absorb(self, other: 'ErrorStatistics') -> None:
        """Take the samples of ``other`` (owned: its fit is reused); what add does in order."""
        if other.count == 0:
            return
        if self.count == 0:
            self.__dict__.update(other.__dict__)
            return
        first = min(self.first_stamp_ns, other.first_stamp_ns)
        self._fit.shift(ns_to_seconds(self.first_stamp_ns - first))
        other._fit.shift(ns_to_seconds(other.first_stamp_ns - first))
        self._fit.merge(other._fit)
        self.first_stamp_ns = first
        self.count += other.count
        self.sum_squares += other.sum_squares
        if other.max_angle > self.max_angle:
            self.max_angle, self.max_stamp_ns = other.max_angle, other.max_stamp_ns
        if other.final_stamp_ns >= self.final_stamp_ns:
            self.final_angle, self.final_stamp_ns = other.final_angle, other.final_stamp_ns

    def summary(self, unit: str = 'rad') -> Dict[str, Optional[float]]:
        """
        Return count, RMS, max, final (with stamps) and drift rate (per second, or None).

        :param unit: the values' unit in the keys: ``rms_rad``, ``drift_rate_rad_per_s``, ...
        """
        if self.count == 0:
            return {'count': 0, f'rms_{unit}': None, f'max_{unit}': None, 'max_stamp_ns': None,
                    f'final_{unit}': None, 'final_stamp_ns': None, 'first_stamp_ns': None,
                    f'drift_rate_{unit}_per_s': None}
        drift = float(self._fit.slopes()[0])
        return {'count': self.count, f'rms_{unit}': math.sqrt(self.sum_squares / self.count),
                f'max_{unit}': self.max_angle, 'max_stamp_ns': self.max_stamp_ns,
                f'final_{unit}': self.final_angle, 'final_stamp_ns': self.final_stamp_ns,
                'first_stamp_ns': self.first_stamp_ns,
                f'drift_rate_{unit}_per_s': drift if math.isfinite(drift) else None}

    def split_summary(self, unit: str = 'rad') -> Optional[Dict[str, Optional[float]]]:
        """
        Return RMS, max, its stamp, final and drift rate (a part of the error), or None.

        :param unit: the values' unit in the keys, as in :meth:`summary`.
        """
        if self.count == 0:
            return None
        summary = self.summary(unit)
        return {key: summary[key] for key in (f'rms_{unit}', f'max_{unit}', 'max_stamp_ns',
                                              f'final_{unit}', f'drift_rate_{unit}_per_s')}
