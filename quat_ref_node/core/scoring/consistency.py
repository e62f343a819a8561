"""
Covariance consistency of an estimate: its NEES, the chi-square intervals, their statistics.

Where the estimate carries a covariance of its rotation, the NEES of its attitude error is
computed, or the reason the covariance is not used is given (:func:`nees`, docs/model.md §14);
:class:`NeesStatistics` judges the samples and their mean against the intervals of the
chi-square distribution (:func:`chi_square_interval`).
"""

import copy
import functools
from typing import Dict, Optional, Tuple

import numpy
from numpy.typing import ArrayLike, NDArray

from ..errors import ParameterError, quoted

Array = NDArray[numpy.float64]

#: Degrees of freedom of an attitude error, of its NEES and its chi-square distribution.
NEES_DOF = 3
#: Two-sided confidence of the NEES intervals: per sample and for the mean.
NEES_CONFIDENCE = 0.95
#: Largest difference between a covariance element and its transpose, relative to the largest
#: element, taken as rounding: the symmetric part is used.
SYMMETRY_TOLERANCE = 1e-9
#: Smallest eigenvalue of a usable covariance, relative to its largest: below, float64 cannot
#: tell it from a singular one.
CONDITION_LIMIT = 1e-12

#: Why a sample with a covariance has no NEES (it is still scored for attitude): the keys of
#: the exclusion counts, and what each means. Checked in this order; the first that applies.
NEES_EXCLUSIONS = {
    'not_provided': 'rotation block with -1 in its first element ("not provided")',
    'not_finite': 'covariance with NaN or infinite elements',
    'unknown': 'covariance of all zeros ("covariance unknown" in the ROS message definitions)',
    'not_symmetric': 'covariance not symmetric (an element differs from its transpose by more '
                     f'than {SYMMETRY_TOLERANCE:g} of the largest element)',
    'not_positive_definite': 'covariance not positive definite to float64 precision (smallest '
                             f'eigenvalue not above {CONDITION_LIMIT:g} of the largest, or '
                             'e^T P^-1 e overflows)',
}
#: The rotation block of an estimate whose covariance is missing from a batch that has some.
COVARIANCE_NOT_PROVIDED = numpy.diag([-1.0, 0.0, 0.0])


def nees(vectors: ArrayLike, covariances: ArrayLike) -> Tuple[Array, NDArray[numpy.str_]]:
    """
    Return the NEES ``e^T P^-1 e`` of error vectors, and why a covariance is not used.

    Each covariance is checked in the order of :data:`NEES_EXCLUSIONS`; a usable one is
    symmetrized and inverted through its eigendecomposition.

    :param vectors: error rotation vectors ``e`` about the axes the covariances are about,
        (N, 3), rad.
    :param covariances: their covariances ``P`` as the estimates gave them, (N, 3, 3), rad^2.
    :returns: ``(values, reasons)``: the NEES (NaN where excluded) and per sample ``''`` or the
        key of :data:`NEES_EXCLUSIONS` that excludes it.
    """
    errors = numpy.asarray(vectors, dtype=float).reshape(-1, 3)
    matrices = numpy.asarray(covariances, dtype=float).reshape(-1, 3, 3)
    reasons = numpy.full(len(matrices), '', dtype=f'<U{max(map(len, NEES_EXCLUSIONS))}')
    values = numpy.full(len(matrices), numpy.nan)

    def exclude(where: NDArray[numpy.bool_], reason: str) -> None:
        reasons[where & (reasons == '')] = reason
    exclude(matrices[:, 0, 0] == -1.0, 'not_provided')
    finite = numpy.isfinite(matrices).all(axis=(1, 2))
    exclude(~finite, 'not_finite')
    matrices = numpy.where(finite[:, None, None], matrices, 0.0)
    largest = numpy.max(numpy.abs(matrices), axis=(1, 2), initial=0.0)
    exclude(largest == 0.0, 'unknown')
    with numpy.errstate(over='ignore'):  # elements near the float64 limit: asymmetric anyway
        asymmetry = numpy.max(numpy.abs(matrices - numpy.swapaxes(matrices, 1, 2)),
                              axis=(1, 2), initial=0.0)
    exclude(asymmetry > SYMMETRY_TOLERANCE * largest, 'not_symmetric')
    candidates = numpy.flatnonzero(reasons == '')
    if len(candidates):
        chosen = matrices[candidates]
        # Halved before adding, so that elements near the float64 limit cannot overflow.
        symmetric = 0.5 * chosen + 0.5 * numpy.swapaxes(chosen, 1, 2)
        eigenvalues, eigenvectors = numpy.linalg.eigh(symmetric)
        components = numpy.einsum('nij,ni->nj', eigenvectors, errors[candidates])
        with numpy.errstate(over='ignore', divide='ignore', invalid='ignore'):
            candidate_values = numpy.sum(components ** 2 / eigenvalues, axis=1)
        usable = ((eigenvalues[:, 0] > CONDITION_LIMIT * eigenvalues[:, -1])
                  & numpy.isfinite(candidate_values))
        values[candidates[usable]] = candidate_values[usable]
        reasons[candidates[~usable]] = 'not_positive_definite'
    return values, reasons


@functools.lru_cache(maxsize=64)
def chi_square_interval(dof: int, confidence: float) -> Tuple[float, float]:
    """
    Return the two-sided ``confidence`` interval of the chi-square distribution with ``dof``.

    :param dof: the degrees of freedom, >= 1.
    :param confidence: the probability inside the interval, in (0, 1).
    """
    # Imported when first needed: building the quat_ref parser must not load scipy.
    from scipy.stats import chi2

    tail = 0.5 * (1.0 - confidence)
    return float(chi2.ppf(tail, dof)), float(chi2.ppf(1.0 - tail, dof))


class NeesStatistics:
    """
    Running NEES statistics of the samples whose estimate carries a usable covariance.

    Counts and one sum, so :meth:`merged` is associative (up to the rounding of the sum). The
    per-sample interval is the two-sided ``confidence`` interval of chi-square(3); the mean
    NEES of N consistent samples, times N, is chi-square(3 N) if they are independent.
    """

    def __init__(self, confidence: float = NEES_CONFIDENCE) -> None:
        """
        Start with no samples.

        :param confidence: the probability inside the intervals, in (0, 1).
        :raises ParameterError: for a confidence outside (0, 1).
        """
        if not 0.0 < confidence < 1.0:
            raise ParameterError('confidence', confidence, 'a probability in (0, 1)')
        self.confidence = float(confidence)
        self.sample_bounds = chi_square_interval(NEES_DOF, self.confidence)
        self.count = 0
        self.total = 0.0
        self.below = 0
        self.above = 0
        self.excluded: Dict[str, int] = dict.fromkeys(NEES_EXCLUSIONS, 0)

    def add(self, values: Array, reasons: NDArray[numpy.str_]) -> None:
        """
        Add samples: the results of :func:`nees`.

        :param values: their NEES, NaN where excluded.
        :param reasons: ``''`` or the key of :data:`NEES_EXCLUSIONS` that excludes each.
        """
        reasons = numpy.asarray(reasons)
        used = numpy.asarray(values)[reasons == '']
        self.count += len(used)
        self.total += float(numpy.sum(used))
        self.below += int(numpy.count_nonzero(used < self.sample_bounds[0]))
        self.above += int(numpy.count_nonzero(used > self.sample_bounds[1]))
        for reason, count in zip(*numpy.unique(reasons[reasons != ''], return_counts=True)):
            self.excluded[str(reason)] += int(count)

    def merged(self, other: 'NeesStatistics') -> 'NeesStatistics':
        """
        Return the statistics of both sets of samples; neither is changed.

        :param other: the other statistics, of the same confidence.
        :raises ParameterError: if the confidences differ.
        """
        if other.confidence != self.confidence:
            raise ParameterError('confidence', other.confidence,
                                 f'{quoted(self.confidence)}, the confidence of the statistics it '
                                 'merges with')
        result = copy.deepcopy(self)
        result.count += other.count
        result.total += other.total
        result.below += other.below
        result.above += other.above
        for reason, count in other.excluded.items():
            result.excluded[reason] += count
        return result

    def summary(self) -> Optional[Dict[str, object]]:
        """
        Return the count, mean and verdict, intervals and exclusions (JSON-ready).

        :returns: None when no sample carried a covariance (nothing to say).
        """
        excluded_total = sum(self.excluded.values())
        if self.count == 0 and excluded_total == 0:
            return None
        mean = mean_bounds = verdict = fraction = None
        if self.count:
            low, high = chi_square_interval(NEES_DOF * self.count, self.confidence)
            mean, mean_bounds = self.total / self.count, [low / self.count, high / self.count]
            # The errors exceed what the covariance claims (above), or fall short of it.
            verdict = ('overconfident' if self.total > high else
                       'underconfident' if self.total < low else 'consistent')
            fraction = (self.count - self.below - self.above) / self.count
        return {'count': self.count, 'mean': mean, 'mean_bounds': mean_bounds,
                'verdict': verdict, 'fraction_inside': fraction,
                'sample_bounds': list(self.sample_bounds), 'samples_below': self.below,
                'samples_above': self.above, 'dof': NEES_DOF, 'confidence': self.confidence,
                'excluded': dict(self.excluded), 'excluded_total': excluded_total}
