"""
The estimate's own time offset: the lag at which its attitudes best match the truth.

Conventions are those of :mod:`quat_ref_node.core.algebra.rotation` (scalar first, Hamilton,
body to reference, body-frame rates). An estimate ``q_i`` stamped ``t_i`` is compared with the
truth at ``t_i - delta``; its error is the body-frame rotation vector of :func:`.attitude_error`,

    e_i(delta) = log(conj(q_true(t_i - delta)) * q_i),

and the lag is the ``delta`` minimizing ``sum_i |e_i(delta)|^2`` (docs/timing.md §10): an
estimate that reports the truth ``L`` late, ``q_i = q_true(t_i - L)``, has lag ``L``. Since
``q_true(t - delta - h) = q_true(t - delta) exp(-omega h / 2)`` to first order in ``h``, the
error's derivative is the true body rate ``omega_i`` at ``t_i - delta`` (for small errors), so
Gauss-Newton steps ``h = -sum omega_i . e_i / sum |omega_i|^2`` from 0. :class:`LagSamples`
keeps the estimates of a run for it in bounded memory, :func:`lag_summary` and :func:`lag_lines`
give both evaluators' figures and lines.
"""

from dataclasses import dataclass
import math
from statistics import NormalDist
from typing import Any, Callable, Dict, List, Tuple

import numpy
from numpy.typing import ArrayLike, NDArray

from .attitude_errors import attitude_error
from ..errors import ParameterError, require_int, require_real

Array = NDArray[numpy.float64]
Stamps = NDArray[numpy.int64]
#: The exact truth at integer-ns instants of model time: quaternions (N, 4) and body rates
#: (N, 3), rad/s.
LagTruth = Callable[[Stamps], Tuple[Array, Array]]

#: The largest stamp or lag magnitude, ns: every instant ``t - delta`` stays an int64.
MAX_INSTANT_NS = 2**61
#: The probability that the lag's bound (:meth:`LagEstimate.bound_ns`) misses, by default.
FALSE_ALARM = 1e-3
#: The estimates :class:`LagSamples` keeps by default (48 bytes each).
DEFAULT_CAPACITY = 2**18


@dataclass(frozen=True)
class LagEstimate:
    """
    The lag of an estimate against the truth (:func:`estimate_lag`).

    :param lag_ns: delta, ns: the estimate matches the truth ``delta`` earlier than its stamp.
    :param lag_se_ns: its standard error from the residuals, ns (independent isotropic errors
        of one variance: ``sigma^2 / sum |omega_i|^2``, ``sigma^2 = RSS / (3 N - 1)``).
    :param rms_at_stamp: the RMS error angle at delta = 0, rad.
    :param rms_at_lag: the RMS error angle at the lag (the truth at the nearest ns), rad.
    :param iterations: the Gauss-Newton iterations taken.
    :param count: the estimates, N.
    """

    lag_ns: float
    lag_se_ns: float
    rms_at_stamp: float
    rms_at_lag: float
    iterations: int
    count: int

    def bound_ns(self, false_alarm: float = FALSE_ALARM) -> float:
        """
        Return the bound on the lag's error, ns: the two-sided normal quantile times its SE.

        Like the standard error, it assumes independent isotropic errors of one variance.

        :param false_alarm: the probability that it misses the true lag, in [1e-12, 0.5].
        """
        false_alarm = require_real('false_alarm', false_alarm, 1e-12, 0.5)
        return NormalDist().inv_cdf(1.0 - false_alarm / 2.0) * self.lag_se_ns


class LagSamples:
    """
    The estimates of a run kept for its lag, in bounded memory: a decimated history.

    The estimates are taken in the order they were accepted, numbered from 0. All are kept
    until there are ``capacity`` of them; then the kept ones are those whose number is a
    multiple of a stride ``k``, which doubles each time they would exceed ``capacity``
    (dropping every other one kept). So they always cover the whole run, uniformly in number,
    between ``capacity / 2`` and ``capacity`` of them once it is reached.
    """

    def __init__(self, capacity: int = DEFAULT_CAPACITY) -> None:
        """
        Start with none.

        :param capacity: the most estimates kept, in [2, 2**32] (its arrays are allocated at
            once: 48 bytes an estimate).
        """
        self.capacity = require_int('capacity', capacity, 2, 2**32)
        self.stride = 1
        self.seen = 0
        self._count = 0
        # Preallocated: each add costs its own estimates, and each doubling of the stride the
        # ones kept.
        self._numbers = numpy.empty(self.capacity, dtype=numpy.int64)
        self._stamps = numpy.empty(self.capacity, dtype=numpy.int64)
        self._quaternions = numpy.empty((self.capacity, 4))

    @property
    def kept(self) -> int:
        """Return the number of estimates kept."""
        return self._count

    def add(self, stamps_ns: ArrayLike, quaternions: ArrayLike) -> None:
        """
        Take accepted estimates, in order.

        :param stamps_ns: their stamps, int64 ns, (N,).
        :param quaternions: their attitudes, (N, 4), scalar first.
        :raises ParameterError: for arrays of other shapes.
        """
        stamps = numpy.asarray(stamps_ns, dtype=numpy.int64).reshape(-1)
        attitudes = numpy.asarray(quaternions, dtype=float)
        if attitudes.shape != (stamps.size, 4):
            raise ParameterError('quaternions', attitudes.shape,
                                 f'shape ({stamps.size}, 4): one per stamp')
        numbers = self.seen + numpy.arange(stamps.size, dtype=numpy.int64)
        self.seen += stamps.size
        while True:
            taken = numbers % self.stride == 0
            numbers, stamps, attitudes = numbers[taken], stamps[taken], attitudes[taken]
            if self._count + numbers.size <= self.capacity:
                break
            self.stride *= 2
            kept = self._numbers[:self._count] % self.stride == 0
            count = int(kept.sum())
            for stored in (self._numbers, self._stamps, self._quaternions):
                stored[:count] = stored[:self._count][kept]
            self._count = count
        end = self._count + numbers.size
        self._numbers[self._count:end] = numbers
        self._stamps[self._count:end] = stamps
        self._quaternions[self._count:end] = attitudes
        self._count = end

    def estimate(self, truth: LagTruth, max_lag_ns: int = 10**9) -> LagEstimate:
        """
        Return the lag of the kept estimates (:func:`estimate_lag`).

        :param truth: the exact truth at integer-ns instants.
        :param max_lag_ns: the bracket, ns.
        :raises ParameterError: as :func:`estimate_lag` does (fewer than 2 kept: ``q_est``).
        """
        return estimate_lag(self._quaternions[:self._count], self._stamps[:self._count], truth,
                            max_lag_ns)


def _checked_estimate(q_est: ArrayLike, stamps_ns: ArrayLike) -> Tuple[Array, Stamps]:
    """Return the estimate's attitudes and stamps checked, or raise naming the bad one."""
    quaternions = numpy.asarray(q_est)
    if (quaternions.ndim != 2 or quaternions.shape[1] != 4 or quaternions.shape[0] < 2
            or quaternions.dtype.kind not in 'iuf'):
        raise ParameterError('q_est', q_est, 'an (N, 4) real array of N >= 2 quaternions')
    quaternions = quaternions.astype(float)
    bad = ~numpy.isfinite(quaternions).all(axis=1) | ~(numpy.abs(quaternions) > 0).any(axis=1)
    if bad.any():
        index = int(numpy.argmax(bad))
        raise ParameterError(f'q_est[{index}]', quaternions[index].tolist(),
                             'a finite nonzero quaternion (w, x, y, z)')
    stamps = numpy.asarray(stamps_ns)
    count = quaternions.shape[0]
    if stamps.shape != (count,) or stamps.dtype.kind not in 'iu':
        raise ParameterError('stamps_ns', stamps_ns, f'a 1-D integer array of {count} stamps')
    if numpy.abs(stamps.astype(float)).max() > MAX_INSTANT_NS:
        raise ParameterError('stamps_ns', stamps_ns, 'stamps within +-2**61 ns')
    return quaternions, stamps.astype(numpy.int64)


def _errors(quaternions: Array, stamps: Stamps, truth: LagTruth,
            shift_ns: int) -> Tuple[Array, Array, float]:
    """Return the errors, the true rates and ``sum |omega|^2`` with the truth at ``t - shift``."""
    true_quaternions, rates = truth(stamps - numpy.int64(shift_ns))
    true_quaternions, rates = numpy.asarray(true_quaternions), numpy.asarray(rates)
    count = stamps.size
    if (true_quaternions.shape != (count, 4) or rates.shape != (count, 3)
            or not numpy.isfinite(true_quaternions).all() or not numpy.isfinite(rates).all()):
        raise ParameterError('truth', truth, f'a function of {count} stamps returning finite '
                             f'quaternions ({count}, 4) and body rates ({count}, 3)')
    rates = rates.astype(float)
    information = float(numpy.sum(rates * rates))
    if information == 0.0:
        raise ParameterError('truth', truth, 'a truth that rotates at some stamp: with zero '
                             f'body rates at {shift_ns} ns before every stamp the lag is not '
                             'observable')
    return attitude_error(true_quaternions, quaternions), rates, information


def _rms_angle(errors: Array) -> float:
    """Return the RMS of the error vectors' norms."""
    return math.sqrt(float(numpy.mean(numpy.sum(errors * errors, axis=1))))


def estimate_lag(q_est: ArrayLike, stamps_ns: ArrayLike, truth: LagTruth,
                 max_lag_ns: int = 10**9, tolerance_ns: float = 1.0,
                 max_iterations: int = 20) -> LagEstimate:
    """
    Return the lag delta minimizing the estimate's squared attitude errors against the truth.

    Gauss-Newton from delta = 0: each iteration evaluates the truth at ``t_i - round(delta)``
    (the truth is exact at integer ns) and steps by ``h = -sum omega_i . e_i / sum
    |omega_i|^2`` from there; it stops when a step moves delta by at most ``tolerance_ns``.

    :param q_est: the estimate's attitudes, (N, 4), scalar first, body to reference, N >= 2.
    :param stamps_ns: their stamps, int64 ns of model time, (N,).
    :param truth: the exact truth at integer-ns instants: ``(quaternions (N, 4), body rates
        (N, 3) rad/s)``.
    :param max_lag_ns: the bracket: an iterate beyond ``+-max_lag_ns`` is refused, in [1,
        2**61] ns.
    :param tolerance_ns: the step that ends the iteration, ns, in [1e-6, 1e9].
    :param max_iterations: the iterations allowed, in [1, 1000].
    :raises ParameterError: for bad inputs, a truth of no rotation at any stamp (no lag is
        observable), an iterate beyond ``max_lag_ns`` (naming it) or no convergence within
        ``max_iterations`` (naming it).
    """
    quaternions, stamps = _checked_estimate(q_est, stamps_ns)
    max_lag_ns = require_int('max_lag_ns', max_lag_ns, 1, MAX_INSTANT_NS, 'ns')
    tolerance_ns = require_real('tolerance_ns', tolerance_ns, 1e-6, 1e9, 'ns')
    max_iterations = require_int('max_iterations', max_iterations, 1, 1000)
    lag, shift = 0.0, 0
    errors, rates, information = _errors(quaternions, stamps, truth, shift)
    rms_at_stamp = _rms_angle(errors)
    for iteration in range(1, max_iterations + 1):
        # Body rates in rad/s, lags in ns.
        step = -float(numpy.sum(rates * errors)) / information * 1e9
        updated = shift + step
        if abs(updated) > max_lag_ns:
            raise ParameterError('max_lag_ns', max_lag_ns, 'a bracket holding the lag: '
                                 f'Gauss-Newton iterate {iteration} reached {updated:.6g} ns')
        converged = abs(updated - lag) <= tolerance_ns
        lag = updated
        if round(lag) != shift:
            shift = round(lag)
            errors, rates, information = _errors(quaternions, stamps, truth, shift)
        if converged:
            break
    else:
        raise ParameterError('max_iterations', max_iterations, 'enough iterations: the last '
                             f'Gauss-Newton step moved the lag to {lag:.6g} ns by more than '
                             f'tolerance_ns = {tolerance_ns} ns')
    # The residuals at the lag itself, to first order from the nearest ns.
    residuals = errors + rates * ((lag - shift) * 1e-9)
    variance = float(numpy.sum(residuals * residuals)) / (3 * stamps.size - 1)
    return LagEstimate(lag_ns=lag, lag_se_ns=math.sqrt(variance / information) * 1e9,
                       rms_at_stamp=rms_at_stamp, rms_at_lag=_rms_angle(errors),
                       iterations=iteration, count=int(stamps.size))


def lag_summary(samples: LagSamples, truth: LagTruth, max_lag_ns: int = 10**9,
                bracket: str = 'max_lag_ns') -> Dict[str, Any]:
    """
    Return the lag of the kept estimates as JSON-ready figures, or why it was not estimated.

    Always ``estimates`` (seen), ``used`` (kept) and ``max_lag_ns``; then either ``lag_ns``,
    ``lag_se_ns``, ``lag_bound_ns`` (at ``false_alarm``, :meth:`LagEstimate.bound_ns`),
    ``rms_at_stamp_rad``, ``rms_at_lag_rad`` and ``iterations``, or ``not_estimated``: the
    parameter that stopped it and what it needed.

    :param samples: the estimates kept.
    :param truth: the exact truth at integer-ns instants.
    :param max_lag_ns: the bracket, ns.
    :param bracket: the bracket's name as the user sets it, for ``not_estimated``.
    """
    figures: Dict[str, Any] = {'estimates': samples.seen, 'used': samples.kept,
                               'max_lag_ns': max_lag_ns}
    if samples.kept < 2:
        return {**figures, 'not_estimated': 'fewer than 2 estimates scored'}
    try:
        found = samples.estimate(truth, max_lag_ns)
    except ParameterError as error:
        name = bracket if error.name == 'max_lag_ns' else error.name
        return {**figures, 'not_estimated': f'{name}: expected {error.allowed}'}
    return {**figures, 'lag_ns': found.lag_ns, 'lag_se_ns': found.lag_se_ns,
            'lag_bound_ns': found.bound_ns(), 'false_alarm': FALSE_ALARM,
            'rms_at_stamp_rad': found.rms_at_stamp, 'rms_at_lag_rad': found.rms_at_lag,
            'iterations': found.iterations}


def lag_lines(summary: Dict[str, Any]) -> List[str]:
    """
    Return the lines that say the lag (ms) and the RMS errors (deg) at the stamps and at it.

    :param summary: what :func:`lag_summary` returned.
    """
    if 'not_estimated' in summary:
        return [f'lag: not estimated: {summary["not_estimated"]}']
    over = (f'{summary["used"]} estimates' if summary['used'] == summary['estimates'] else
            f'{summary["used"]} of {summary["estimates"]} estimates, evenly decimated')
    level = f'{100.0 * (1.0 - summary["false_alarm"]):g} %'
    late = summary['lag_ns'] >= 0.0
    return [f'lag: {summary["lag_ns"] * 1e-6:.6g} ms +- {summary["lag_bound_ns"] * 1e-6:.3g} '
            f'ms ({level} bound; standard error {summary["lag_se_ns"] * 1e-6:.3g} ms; over '
            f'{over}): the estimate {"is late" if late else "leads"}, it best matches the '
            f'truth that long {"before" if late else "after"} its stamps',
            f'error at the lag: RMS {math.degrees(summary["rms_at_lag_rad"]):.6g} deg (at the '
            f'stamps: RMS {math.degrees(summary["rms_at_stamp_rad"]):.6g} deg)']
