"""
Position and velocity errors of an estimate against the true motion of a body point.

Where the estimate carries a position (and a body-frame velocity), their errors against the
point's true position and velocity are scored in the reference frame
(:func:`translation_errors`, docs/model.md §14); :class:`VectorErrorStatistics` keeps the
statistics of an error's norm and of its horizontal and vertical parts.
"""

import copy
from typing import Dict, Optional, Tuple

import numpy
from numpy.typing import ArrayLike, NDArray

from .error_statistics import ErrorStatistics
from ..algebra.rotation import conjugate, multiply, normalize, rotate
from ..errors import ParameterError

Array = NDArray[numpy.float64]
Stamps = NDArray[numpy.int64]


def translation_errors(offset: ArrayLike, estimate: ArrayLike, positions: ArrayLike,
                       velocities: ArrayLike, true_positions: ArrayLike,
                       true_velocities: ArrayLike) -> Tuple[Array, Array]:
    """
    Return the position and velocity errors, estimate minus truth, reference frame.

    The estimated position is in the estimator's reference frame and is carried into the
    reference frame by the alignment offset ``R`` (``C(R)^T p``); the estimated velocity is in
    the body frame (REP-105 twist) and is carried into the reference frame by the aligned
    estimated attitude ``conj(R) o e`` (docs/model.md §14): ``C(conj(R) o e) v_b``.

    :param offset: the alignment offset R, (4,), unit.
    :param estimate: the estimated attitudes as given, (N, 4), any nonzero norm.
    :param positions: the estimated positions, (N, 3), m; NaN rows where there is none.
    :param velocities: the estimated body-frame velocities, (N, 3), m/s; NaN rows where none.
    :param true_positions: the body point's true positions, reference frame, (N, 3), m.
    :param true_velocities: its true velocities, reference frame, (N, 3), m/s.
    :returns: ``(position errors m, velocity errors m/s)``, each (N, 3).
    """
    inverse = conjugate(offset)
    aligned = normalize(multiply(inverse, estimate))
    position_errors = rotate(inverse, numpy.asarray(positions, dtype=float)) - true_positions
    velocity_errors = rotate(aligned, numpy.asarray(velocities, dtype=float)) - true_velocities
    return position_errors, velocity_errors


class VectorErrorStatistics:
    """
    Running statistics of an error vector's norm (and of its horizontal and vertical parts).

    The vectors are in the reference frame, z up (ENU): with ``split`` the horizontal part is
    ``hypot(x, y)`` and the vertical part the signed z (up positive). Vectors with a NaN or
    infinite component are counted as ``not_finite`` and left out. Each part is an
    :class:`ErrorStatistics`, so :meth:`merged` is associative as its merge is.
    """

    def __init__(self, unit: str, split: bool = False) -> None:
        """
        Start with no samples.

        :param unit: the unit in the summary's keys (``m``, ``m_per_s``).
        :param split: also keep the horizontal and vertical parts.
        """
        self.unit = unit
        self.norm = ErrorStatistics()
        self.horizontal: Optional[ErrorStatistics] = ErrorStatistics() if split else None
        self.vertical: Optional[ErrorStatistics] = ErrorStatistics() if split else None
        self.not_finite = 0

    def add(self, stamps_ns: Stamps, errors: Array) -> None:
        """
        Add error vectors, in stamp order.

        :param stamps_ns: their stamps, int64 ns, non-decreasing.
        :param errors: the vectors, (N, 3), reference frame.
        """
        errors = numpy.asarray(errors, dtype=float).reshape(-1, 3)
        finite = numpy.isfinite(errors).all(axis=1)
        self.not_finite += int(numpy.count_nonzero(~finite))
        stamps, errors = numpy.asarray(stamps_ns, dtype=numpy.int64)[finite], errors[finite]
        self.norm.add(stamps, numpy.linalg.norm(errors, axis=1))
        if self.horizontal is not None and self.vertical is not None:
            self.horizontal.add(stamps, numpy.hypot(errors[:, 0], errors[:, 1]))
            self.vertical.add(stamps, errors[:, 2])

    def merged(self, other: 'VectorErrorStatistics') -> 'VectorErrorStatistics':
        """
        Return the statistics of both sets of samples, ``self``'s taken as the earlier ones.

        :param other: the other statistics, of the same unit and split; neither is changed.
        :raises ParameterError: if the unit or the split differ.
        """
        if (other.unit, other.horizontal is None) != (self.unit, self.horizontal is None):
            raise ParameterError('statistics', f'{other.unit} (split: '
                                 f'{other.horizontal is not None})', f'{self.unit} (split: '
                                 f'{self.horizontal is not None}), as the ones merged with')
        result = copy.deepcopy(self)
        result.norm = self.norm.merged(other.norm)
        if self.horizontal is not None and other.horizontal is not None:
            result.horizontal = self.horizontal.merged(other.horizontal)
        if self.vertical is not None and other.vertical is not None:
            result.vertical = self.vertical.merged(other.vertical)
        result.not_finite += other.not_finite
        return result

    def summary(self) -> Dict[str, object]:
        """Return the norm's statistics, the parts' (None before a sample) and not_finite."""
        result: Dict[str, object] = dict(self.norm.summary(self.unit))
        if self.horizontal is not None and self.vertical is not None:
            result['horizontal'] = self.horizontal.split_summary(self.unit)
            result['vertical'] = self.vertical.split_summary(self.unit)
        result['not_finite'] = self.not_finite
        return result
