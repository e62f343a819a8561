"""Tick timing in integer nanoseconds: no float time is ever accumulated."""

from dataclasses import dataclass
from typing import overload, Tuple, Union

import numpy
from numpy.typing import ArrayLike, NDArray

from ..errors import ParameterError, require_int, require_real

NS_PER_S = 1_000_000_000
#: Model time n dt_ns of every tick end, and every interval's end, stays below this (146
#: years): the half-tick times 2 n dt_ns and the doubled midpoints a + b of the exact
#: evaluation must fit in int64.
MODEL_TIME_LIMIT_NS = 2**62
#: The latest stamp a ROS message can carry: builtin_interfaces/Time has int32 seconds.
MAX_STAMP_NS = (2**31 - 1) * NS_PER_S + NS_PER_S - 1

IntArray = NDArray[numpy.int64]


@overload
def ns_to_seconds(ns: int) -> float:
    ...


@overload
def ns_to_seconds(ns: NDArray[numpy.int64]) -> NDArray[numpy.float64]:
    ...


def ns_to_seconds(ns: Union[int, NDArray[numpy.int64]]) -> Union[float, NDArray[numpy.float64]]:
    """
    Return integer nanoseconds in seconds, ``ns / NS_PER_S`` correctly rounded.

    The package's one conversion of a tick length, duration or time from ns to s, so that
    the rates, the increments and the mean specific force all use the same float ``dt``
    (``ns * 1e-9`` differs from it by one ulp for about 42 % of integers, e.g. 3333333 ns).

    :param ns: nanoseconds: a Python int (correctly rounded at any size) or an int64 array
        (correctly rounded below 2**53 ns, 104 days; one more rounding beyond).
    :returns: the same time in seconds.
    """
    return ns / NS_PER_S


def duration_ticks(seconds: float, dt_ns: int) -> int:
    """
    Return how many ticks a duration holds, ``round(seconds / dt)``: how every run counts them.

    :param seconds: the duration, s (>= 0).
    :param dt_ns: the tick length, ns.
    """
    return round(seconds * NS_PER_S / dt_ns)


def seconds_to_ns(name: str, seconds: float) -> int:
    """
    Convert a positive duration in seconds to integer nanoseconds, rounding to nearest.

    :param name: the parameter's name, for the error message.
    :param seconds: the duration, s; it must round to at least 1 ns.
    :returns: the duration in ns.
    """
    value = require_real(name, seconds, 0.0, 1.0e6, 's')
    ns = round(value * NS_PER_S)
    if ns < 1:
        raise ParameterError(name, seconds, 'a duration of at least 1e-9 s (1 ns) and at most '
                             '1e6 s')
    return ns


def span_seconds_to_ns(name: str, seconds: float) -> int:
    """
    Convert a time span from a start (a warm-up, an instant after t0) to integer ns.

    Like :func:`seconds_to_ns`, but 0 is allowed too.

    :param name: the parameter's name, for the error message.
    :param seconds: the span, s, 0 or at least 1 ns, at most 1e6 s.
    :returns: the span in ns.
    """
    if require_real(name, seconds, 0.0, 1.0e6, 's') == 0.0:
        return 0
    return seconds_to_ns(name, seconds)


def checked_intervals(starts_ns: ArrayLike, ends_ns: ArrayLike) -> Tuple[IntArray, IntArray]:
    """
    Return intervals ``[a_n, b_n]`` of model time as int64 arrays, or raise naming the first bad.

    Each must have ``0 <= a_n < b_n < MODEL_TIME_LIMIT_NS``; the arrays hold integers, one
    dimension, the same length.

    :param starts_ns: a, integer ns.
    :param ends_ns: b, integer ns.
    :raises ParameterError: naming the array, or the element and its value.
    """
    arrays = []
    for name, values in (('starts_ns', starts_ns), ('ends_ns', ends_ns)):
        array = numpy.asarray(values)
        if array.ndim != 1 or (array.size and array.dtype.kind not in 'iu'):
            raise ParameterError(name, values, 'a one-dimensional array of integer ns')
        outside = (array < 0) | (array > MODEL_TIME_LIMIT_NS - 1)
        if outside.any():
            index = int(numpy.argmax(outside))
            raise ParameterError(f'{name}[{index}]', int(array[index]),
                                 f'integer ns of model time in [0, {MODEL_TIME_LIMIT_NS - 1}] '
                                 '(before 2**62 ns, 146 years)')
        arrays.append(array.astype(numpy.int64))
    starts, ends = arrays
    if len(ends) != len(starts):
        raise ParameterError('ends_ns', ends_ns, f'as many ends as starts ({len(starts)})')
    backwards = ends <= starts
    if backwards.any():
        index = int(numpy.argmax(backwards))
        raise ParameterError(f'ends_ns[{index}]', int(ends[index]),
                             f'an end after its start starts_ns[{index}] = {int(starts[index])}')
    return starts, ends


@dataclass(frozen=True)
class Timebase:
    """
    Tick ``n`` ends at stamp ``t0_ns + n dt_ns``; model time there is ``n dt``.

    :param dt_ns: the tick length, ns (>= 1).
    :param t0_ns: the stamp of model time 0, ns since the clock's epoch (>= 0).
    """

    dt_ns: int
    t0_ns: int = 0

    def __post_init__(self) -> None:
        """Validate the fields."""
        object.__setattr__(self, 'dt_ns',
                           require_int('dt_ns', self.dt_ns, 1, NS_PER_S * 10**6, 'ns'))
        object.__setattr__(self, 't0_ns', require_int('t0_ns', self.t0_ns, 0, 2**62, 'ns'))

    @property
    def dt(self) -> float:
        """Return the tick length in seconds (for display and rates; never accumulated)."""
        return ns_to_seconds(self.dt_ns)

    def stamps_ns(self, first: int, count: int) -> NDArray[numpy.int64]:
        """
        Return the stamps of ticks ``first ... first+count-1``, integer ns.

        :param first: the first tick index.
        :param count: the number of ticks.
        """
        return self.t0_ns + self.dt_ns * numpy.arange(first, first + count, dtype=numpy.int64)

    def model_time(self, stamps_ns: NDArray[numpy.int64]) -> NDArray[numpy.float64]:
        """
        Return model time (s) at integer-ns stamps, exact up to one rounding.

        :param stamps_ns: stamps, ns since the clock's epoch.
        """
        return ns_to_seconds(numpy.asarray(stamps_ns, dtype=numpy.int64) - self.t0_ns)
