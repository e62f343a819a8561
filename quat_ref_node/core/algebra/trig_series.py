"""
A small exact algebra of finite trigonometric series, and their exact evaluation.

A reference model's quaternion is a finite sum of products of ``cos(b_j t)`` and ``sin(b_j t)``
for a few base frequencies ``b``. Such a function is written exactly as

    f(t) = sum over integer vectors v of  c_v * exp(i (v . b) t)

with complex coefficients ``c_v``. Sums, products and time derivatives stay in that form, so the
body rate ``2 conj(q) * dq/dt`` and the specific force ``conj(q) * (0, g) * q`` are derived with
no approximation and no hand-copied formulas. :class:`Harmonics` then holds the real form
``sum_k A_k cos(f_k t) + B_k sin(f_k t)`` of several such functions and evaluates values and
exact interval integrals over ticks.
"""

import math
from typing import Dict, Iterable, Mapping, Optional, Sequence, Tuple, Union

import numpy
from numpy.typing import NDArray

from .phase import phases_of_ratio, phases_of_time
from .timebase import NS_PER_S, ns_to_seconds

FrequencyVector = Tuple[int, ...]
Scalar = Union[int, float, complex]


class TrigSeries:
    """A real function ``sum_v c_v exp(i (v . b) t)``, v integer vectors over base frequencies."""

    __slots__ = ('terms', 'dimension')

    def __init__(self, terms: Mapping[FrequencyVector, complex], dimension: int) -> None:
        """
        Build a series from its coefficients.

        :param terms: coefficient ``c_v`` for each integer vector ``v`` of length ``dimension``.
        :param dimension: the number of base frequencies.
        """
        self.terms: Dict[FrequencyVector, complex] = {v: c for v, c in terms.items() if c != 0}
        self.dimension = dimension

    @classmethod
    def constant(cls, value: float, dimension: int) -> 'TrigSeries':
        """
        Return the constant function ``value``.

        :param value: the constant.
        :param dimension: the number of base frequencies.
        """
        return cls({(0,) * dimension: complex(value)}, dimension)

    @classmethod
    def cos(cls, index: int, dimension: int) -> 'TrigSeries':
        """
        Return the series of the cosine of base frequency ``index`` times t.

        :param index: which base frequency.
        :param dimension: the number of base frequencies.
        """
        return cls._conjugate_pair(index, dimension, 0.5)

    @classmethod
    def sin(cls, index: int, dimension: int) -> 'TrigSeries':
        """
        Return the series of the sine of base frequency ``index`` times t.

        :param index: which base frequency.
        :param dimension: the number of base frequencies.
        """
        return cls._conjugate_pair(index, dimension, -0.5j)

    @classmethod
    def _conjugate_pair(cls, index: int, dimension: int, coefficient: complex) -> 'TrigSeries':
        """Return ``c exp(i b_index t) + conj(c) exp(-i b_index t)``: cos for c = 1/2, sin -i/2."""
        up = tuple(int(j == index) for j in range(dimension))
        down = tuple(-u for u in up)
        return cls({up: coefficient, down: complex(coefficient).conjugate()}, dimension)

    def _coerce(self, other: Union['TrigSeries', Scalar]) -> 'TrigSeries':
        if isinstance(other, TrigSeries):
            if other.dimension != self.dimension:
                raise ValueError('series over different base frequencies cannot be combined')
            return other
        return TrigSeries.constant(other, self.dimension)

    def __add__(self, other: Union['TrigSeries', Scalar]) -> 'TrigSeries':
        other = self._coerce(other)
        terms = dict(self.terms)
        for v, c in other.terms.items():
            terms[v] = terms.get(v, 0.0) + c
        return TrigSeries(terms, self.dimension)

    __radd__ = __add__

    def __neg__(self) -> 'TrigSeries':
        return TrigSeries({v: -c for v, c in self.terms.items()}, self.dimension)

    def __sub__(self, other: Union['TrigSeries', Scalar]) -> 'TrigSeries':
        return self + (-self._coerce(other))

    def __rsub__(self, other: Scalar) -> 'TrigSeries':
        return self._coerce(other) + (-self)

    def __mul__(self, other: Union['TrigSeries', Scalar]) -> 'TrigSeries':
        if not isinstance(other, TrigSeries):
            return TrigSeries({v: c * other for v, c in self.terms.items()}, self.dimension)
        other = self._coerce(other)
        terms: Dict[FrequencyVector, complex] = {}
        for v, c in self.terms.items():
            for w, d in other.terms.items():
                key = tuple(a + b for a, b in zip(v, w))
                terms[key] = terms.get(key, 0.0) + c * d
        return TrigSeries(terms, self.dimension)

    __rmul__ = __mul__

    def derivative(self, base: Sequence[float]) -> 'TrigSeries':
        """
        Return the time derivative, each term multiplied by ``i (v . b)``.

        :param base: the base frequencies b, rad/s.
        """
        return TrigSeries({v: c * 1j * _dot(v, base) for v, c in self.terms.items()},
                          self.dimension)

    def embedded(self, offset: int, dimension: int) -> 'TrigSeries':
        """
        Return the same function over a larger set of base frequencies.

        Each vector ``v`` becomes ``(0,) * offset + v + (0,) * (dimension - offset - len(v))``:
        the base frequencies are placed at ``offset`` among ``dimension`` merged ones. The
        coefficients and their order are unchanged.

        :param offset: where this series' base frequencies start among the merged ones.
        :param dimension: the number of merged base frequencies.
        """
        after = dimension - offset - self.dimension
        if offset < 0 or after < 0:
            raise ValueError('the merged base frequencies must contain those of the series')
        before_zeros, after_zeros = (0,) * offset, (0,) * after
        return TrigSeries({before_zeros + v + after_zeros: c for v, c in self.terms.items()},
                          dimension)


def _dot(v: FrequencyVector, base: Sequence[float]) -> float:
    return math.fsum(a * b for a, b in zip(v, base))


class QuaternionSeries:
    """A quaternion whose four components (scalar first) are :class:`TrigSeries`."""

    __slots__ = ('components',)

    def __init__(self, components: Sequence[Union[TrigSeries, Scalar]], dimension: int) -> None:
        """
        Build a quaternion series.

        :param components: four series or constants, scalar first.
        :param dimension: the number of base frequencies.
        """
        if len(components) != 4:
            raise ValueError('a quaternion has four components')
        zero = TrigSeries.constant(0.0, dimension)
        self.components = tuple(zero + c for c in components)

    @property
    def dimension(self) -> int:
        """Return the number of base frequencies."""
        return self.components[0].dimension

    def __mul__(self, other: 'QuaternionSeries') -> 'QuaternionSeries':
        """Return the Hamilton product."""
        a0, a1, a2, a3 = self.components
        b0, b1, b2, b3 = other.components
        return QuaternionSeries([
            a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
        ], self.dimension)

    def conjugate(self) -> 'QuaternionSeries':
        """Return ``(q0, -q1, -q2, -q3)``."""
        q0, q1, q2, q3 = self.components
        return QuaternionSeries([q0, -q1, -q2, -q3], self.dimension)

    def derivative(self, base: Sequence[float]) -> 'QuaternionSeries':
        """
        Return the componentwise time derivative.

        :param base: the base frequencies, rad/s.
        """
        return QuaternionSeries([c.derivative(base) for c in self.components], self.dimension)

    def embedded(self, offset: int, dimension: int) -> 'QuaternionSeries':
        """
        Return the same quaternion over a larger set of base frequencies (see TrigSeries).

        :param offset: where this series' base frequencies start among the merged ones.
        :param dimension: the number of merged base frequencies.
        """
        return QuaternionSeries([c.embedded(offset, dimension) for c in self.components],
                                dimension)

    def vector(self) -> Tuple[TrigSeries, TrigSeries, TrigSeries]:
        """Return the vector part (components 1 to 3)."""
        return self.components[1], self.components[2], self.components[3]

    @classmethod
    def pure(cls, vector: Sequence[Union[TrigSeries, Scalar]],
             dimension: int) -> 'QuaternionSeries':
        """
        Return the pure quaternion ``(0, vector)``.

        :param vector: three series or constants.
        :param dimension: the number of base frequencies.
        """
        return cls([0.0, *vector], dimension)

    @classmethod
    def axis_rotation(cls, axis: int, half_angle_cos: TrigSeries,
                      half_angle_sin: TrigSeries) -> 'QuaternionSeries':
        """
        Return a rotation about a body axis from the cosine and sine of its half angle.

        :param axis: 0, 1 or 2 for x, y, z.
        :param half_angle_cos: ``cos(angle / 2)`` as a series.
        :param half_angle_sin: ``sin(angle / 2)`` as a series.
        """
        dimension = half_angle_cos.dimension
        parts: list = [half_angle_cos, 0.0, 0.0, 0.0]
        parts[axis + 1] = half_angle_sin
        return cls(parts, dimension)


def _canonical(v: FrequencyVector, base: Sequence[float]) -> Tuple[FrequencyVector, int]:
    """
    Return ``(w, s)`` with ``v = s w`` and ``w . b >= 0``.

    Ties (``w . b = 0``) are broken by making the first nonzero entry of ``w`` positive.
    """
    frequency = _dot(v, base)
    first = next((a for a in v if a != 0), 0)
    if frequency < 0.0 or (frequency == 0.0 and first < 0):
        return tuple(-a for a in v), -1
    return v, 1


class Harmonics:
    """
    The real form ``sum_k A_k cos(v_k . b t) + B_k sin(v_k . b t)`` of several functions.

    Each term keeps its integer vector ``v_k``, and its phasor ``exp(i v_k . b t)`` is built as
    a product of powers of the base phasors ``exp(i b_j t)``. Every term therefore sees the
    same rounded base phases: the values are the exact functions at (imperceptibly) rounded
    angles, so identities such as ``|q| = 1`` hold to rounding at any time, however large.
    Resonant parameter sets (a frequency ``v . b`` of exactly zero, or two vectors with the
    same frequency) need no special case.
    """

    def __init__(self, vectors: NDArray[numpy.int64], base: Sequence[float],
                 cos_coefficients: NDArray, sin_coefficients: NDArray) -> None:
        """
        Hold the terms.

        :param vectors: the integer vectors v_k, shape (T, D).
        :param base: the base frequencies b, shape (D,), rad/s.
        :param cos_coefficients: A, shape (T, C): one column per function.
        :param sin_coefficients: B, shape (T, C).
        """
        self.vectors = numpy.asarray(vectors, dtype=numpy.int64)
        self.base = numpy.asarray(base, dtype=float)
        self.cos_coefficients = numpy.asarray(cos_coefficients, dtype=float)
        self.sin_coefficients = numpy.asarray(sin_coefficients, dtype=float)
        #: f_k = v_k . b >= 0, rad/s (exactly rounded).
        self.frequencies = numpy.array([_dot(v, self.base) for v in self.vectors.tolist()])
        self._complex_coefficients = self.cos_coefficients - 1j * self.sin_coefficients

    @classmethod
    def from_series(cls, series: Iterable[TrigSeries], base: Sequence[float]) -> 'Harmonics':
        """
        Convert complex-exponential series into real harmonics, one term per vector pair.

        :param series: the functions, one column each.
        :param base: the base frequencies, rad/s.
        """
        series = list(series)
        dimension = len(base)
        by_vector: Dict[FrequencyVector, Tuple[list, list]] = {}
        for column, s in enumerate(series):
            for v, c in s.terms.items():
                w, sign = _canonical(v, base)
                # c exp(i s w.b t) = Re(c) cos(w.b t) - s Im(c) sin(w.b t) + (an imaginary part
                # that the conjugate term cancels, since the function is real)
                cos_column, sin_column = by_vector.setdefault(
                    w, ([0.0] * len(series), [0.0] * len(series)))
                cos_column[column] += c.real
                if any(w):
                    sin_column[column] -= sign * c.imag
        vectors = sorted(by_vector) or [(0,) * dimension]
        empty = ([0.0] * len(series), [0.0] * len(series))
        return cls(numpy.array(vectors, dtype=numpy.int64).reshape(-1, dimension), base,
                   numpy.array([by_vector.get(v, empty)[0] for v in vectors]),
                   numpy.array([by_vector.get(v, empty)[1] for v in vectors]))

    def _term_phasors(self, base_phasors: NDArray[numpy.complex128]) -> NDArray:
        """Return ``exp(i v_k . b t)`` (T, N) from the base phasors ``exp(i b_j t)`` (N, D)."""
        vectors = [tuple(v) for v in self.vectors.tolist()]
        dimension = self.vectors.shape[1]
        row_of = {v: k for k, v in enumerate(vectors)}
        phasors = numpy.empty((len(vectors), len(base_phasors)), dtype=complex)
        # Products over a common prefix (v_0 .. v_j) are shared by all terms that have it;
        # None stands for the constant 1. Rows are contiguous in time, so every step is a
        # whole-vector multiplication.
        prefixes: Dict[FrequencyVector, Optional[NDArray]] = {(): None}
        for j in range(dimension):
            powers = _powers(base_phasors[:, j], {v[j] for v in vectors})
            last = j == dimension - 1
            level: Dict[FrequencyVector, Optional[NDArray]] = {}
            for prefix in dict.fromkeys(v[:j + 1] for v in vectors):
                parent, factor = prefixes[prefix[:-1]], powers.get(prefix[-1])
                out = phasors[row_of[prefix]] if last else None
                if parent is None or factor is None:
                    value = factor if parent is None else parent
                    if out is not None:
                        out[...] = 1.0 if value is None else value
                        value = out
                else:
                    value = numpy.multiply(parent, factor, out=out)
                level[prefix] = value
            prefixes = level
        return phasors

    def evaluate(self, t: NDArray[numpy.float64]) -> NDArray[numpy.float64]:
        """
        Return the functions' values at arbitrary times.

        :param t: times, shape (N,), s.
        :returns: values, shape (N, C).
        """
        base_phasors = numpy.exp(1j * phases_of_time(self.base, t))
        return _contract(self._complex_coefficients, self._term_phasors(base_phasors))

    def evaluate_ticks(self, first: int, count: int, dt_ns: int) -> NDArray[numpy.float64]:
        """
        Return the values at tick instants ``t_n = n dt`` for ``n = first ... first+count-1``.

        :param first: the first tick index.
        :param count: the number of ticks.
        :param dt_ns: the tick length, integer nanoseconds.
        :returns: values, shape (count, C).
        """
        base_phasors = tick_phasors(self.base, 2 * first, count, dt_ns)
        return _contract(self._complex_coefficients, self._term_phasors(base_phasors))

    def evaluate_ns(self, times_ns: NDArray[numpy.int64]) -> NDArray[numpy.float64]:
        """
        Return the values at integer-nanosecond times, phases exact from the integers.

        :param times_ns: t, int64 ns, shape (N,).
        :returns: values, shape (N, C).
        """
        base_phasors = numpy.exp(1j * phases_of_ratio(self.base, times_ns, NS_PER_S))
        return _contract(self._complex_coefficients, self._term_phasors(base_phasors))

    def evaluate_half_ticks(self, half_ticks: NDArray[numpy.int64],
                            dt_ns: int) -> NDArray[numpy.float64]:
        """
        Return the values at ``t = h dt / 2`` for any integer array ``h``.

        At ``h = 2 n`` the values equal :meth:`evaluate_ticks` bit for bit.

        :param half_ticks: h, int64, shape (N,).
        :param dt_ns: the tick length, integer nanoseconds.
        :returns: values, shape (N, C).
        """
        base_phasors = half_tick_phasors(self.base, half_ticks, dt_ns)
        return _contract(self._complex_coefficients, self._term_phasors(base_phasors))

    def interval_integrals(self, first: int, count: int, dt_ns: int) -> NDArray[numpy.float64]:
        """
        Return the exact integrals over ``[(n-1) dt, n dt]`` for each tick n.

        Uses ``integral = dt sinc(f dt / 2) (A cos(f t_m) + B sin(f t_m))`` with ``t_m`` the
        interval's midpoint: no division by f (resonance-safe) and no difference of two large
        antiderivatives (cancellation-free).

        :param first: the first tick index n.
        :param count: the number of ticks.
        :param dt_ns: the tick length, integer nanoseconds.
        :returns: integrals, shape (count, C).
        """
        weights = _interval_weights(self.frequencies, ns_to_seconds(dt_ns))
        base_phasors = tick_phasors(self.base, 2 * first - 1, count, dt_ns)
        coefficients = self._complex_coefficients * weights[:, None]
        return _contract(coefficients, self._term_phasors(base_phasors))

    def integrals_between(self, starts_ns: NDArray[numpy.int64], ends_ns: NDArray[numpy.int64],
                          dt_ns: int) -> NDArray[numpy.float64]:
        """
        Return the exact integrals over ``[a_n, b_n]`` for integer-ns instants ``a_n < b_n``.

        The form of :meth:`interval_integrals` with each interval's own length ``L = b - a``
        and midpoint ``m = (a + b) / 2``: ``integral = L sinc(f L / 2) (A cos(f m) + B sin(f
        m))``. The midpoint's phases are exact from the integer ``a + b`` (half nanoseconds),
        no float time is formed. A midpoint on the half-tick grid of ``dt_ns`` (``a + b`` a
        multiple of ``dt_ns``) takes that grid's phasors, so intervals ``[(n-1) dt, n dt]``
        give :meth:`interval_integrals`' values bit for bit; any other midpoint is evaluated
        directly from its own integer. Each value depends only on its own interval, so the
        same intervals give the same bits whatever arrays, blocks or order they come in.
        The caller validates (``0 <= a < b``, ``a + b < 2**63``).

        :param starts_ns: a, int64 ns, shape (N,).
        :param ends_ns: b, int64 ns, shape (N,).
        :param dt_ns: the tick length of the grid the intervals lie on or near, ns (>= 1).
        :returns: integrals, shape (N, C).
        """
        starts = numpy.asarray(starts_ns, dtype=numpy.int64)
        ends = numpy.asarray(ends_ns, dtype=numpy.int64)
        # Once per distinct length: a tick grid has one, a drifting clock without jitter two.
        lengths, length_of = numpy.unique(ends - starts, return_inverse=True)
        weights = _interval_weights(self.frequencies[:, None], ns_to_seconds(lengths))
        base_phasors = midpoint_phasors(self.base, starts + ends, dt_ns)
        return _contract(self._complex_coefficients, self._term_phasors(base_phasors),
                         (weights, length_of.reshape(-1)))


def _interval_weights(frequencies: NDArray[numpy.float64],
                      lengths: Union[float, NDArray[numpy.float64]]) -> NDArray[numpy.float64]:
    """Return ``L sinc(f L / 2)``: the integral of ``exp(i f t)`` over L, per midpoint value."""
    return lengths * numpy.sinc(frequencies * lengths / (2.0 * numpy.pi))


#: Columns summed at once by :func:`_contract`: its arrays stay in the cache.
_CONTRACT_COLUMNS = 4096


def _contract(coefficients: NDArray[numpy.complex128], phasors: NDArray[numpy.complex128],
              weights: Optional[Tuple[NDArray[numpy.float64], NDArray[numpy.intp]]] = None
              ) -> NDArray[numpy.float64]:
    """
    Return ``Re(sum_k coefficients[k, c] w[k, n] phasors[k, n])`` as (N, C), bit-stable across N.

    Elementwise products and sums in a fixed order over k: every value gets the same roundings
    whatever block it is computed in. A BLAS product would not: it picks kernels by CPU and
    computes edge columns with other ones, so a tick's value would depend on its block.
    ``weights``, if given, is a table (T, U) and the column of each n (N,): ``w[k, n] =
    table[k, column[n]]``, taken chunk by chunk (no (T, N) array). It multiplies the
    coefficients first: ``(c w) p``, the roundings of coefficients weighted beforehand, as the
    tick grid's are; without it w = 1.
    """
    real, imaginary = coefficients.real, coefficients.imag
    count = phasors.shape[1]
    result = numpy.empty((count, coefficients.shape[1]))
    width = min(_CONTRACT_COLUMNS, count)
    total = numpy.empty((coefficients.shape[1], width))
    product = numpy.empty_like(total)
    weighted = numpy.empty_like(total)
    chunk_weights = numpy.empty((len(coefficients), width))
    phasors_real = numpy.empty((len(coefficients), width))
    phasors_imaginary = numpy.empty_like(phasors_real)
    for start in range(0, count, _CONTRACT_COLUMNS):
        stop = min(start + _CONTRACT_COLUMNS, count)
        columns = slice(0, stop - start)
        numpy.copyto(phasors_real[:, columns], phasors[:, start:stop].real)
        numpy.copyto(phasors_imaginary[:, columns], phasors[:, start:stop].imag)
        chunk, scratch = total[:, columns], product[:, columns]
        chunk[...] = 0.0
        if weights is not None:
            table, column_of = weights
            numpy.take(table, column_of[start:stop], axis=1, out=chunk_weights[:, columns])
        for k in range(len(coefficients)):
            real_k, imaginary_k = real[k][:, None], imaginary[k][:, None]
            if weights is not None:
                real_k = numpy.multiply(real_k, chunk_weights[k, columns],
                                        out=weighted[:, columns])
            chunk += numpy.multiply(real_k, phasors_real[k, columns], out=scratch)
            if weights is not None:
                imaginary_k = numpy.multiply(imaginary_k, chunk_weights[k, columns],
                                             out=weighted[:, columns])
            chunk -= numpy.multiply(imaginary_k, phasors_imaginary[k, columns], out=scratch)
        result[start:stop] = chunk.T
    return result


def _powers(z: NDArray[numpy.complex128], exponents: Iterable[int]) -> Dict[int, NDArray]:
    """Return ``{m: z**m}`` for the nonzero exponents asked for (``z**0`` is left out)."""
    exponents = set(exponents)
    largest = max(map(abs, exponents), default=0)
    powers = {1: z} if largest else {}
    for m in range(2, largest + 1):
        powers[m] = powers[m - 1] * z
    for m in range(1, largest + 1):
        if -m in exponents:
            powers[-m] = powers[m].conj()  # z^-m = conj(z^m): |z| = 1 to rounding
    return {m: powers[m] for m in exponents if m != 0}


#: Values per coarse factor in :func:`tick_phasors`.
PHASOR_FINE_COUNT = 256


def tick_phasors(frequencies: NDArray[numpy.float64], first_half_tick: int, count: int,
                 dt_ns: int) -> NDArray[numpy.complex128]:
    """
    Return ``exp(i f t)`` at ``t = h dt / 2`` for ``h = first_half_tick + 2 j``, j < count.

    Times come from integers, never from accumulated floats. ``exp(i f t)`` is a product of a
    coarse and a fine factor, each evaluated directly from its own integer time, so the cost is
    one complex multiplication per value plus about ``count / PHASOR_FINE_COUNT +
    PHASOR_FINE_COUNT`` complex exponentials, and the result carries only two more roundings
    than a direct evaluation. The split depends only on ``h`` itself, never on ``count``, so a
    tick's value is the same bit for bit whatever block it is computed in.

    :param frequencies: f, shape (T,), rad/s.
    :param first_half_tick: h of the first value (2n for tick instants, 2n - 1 for midpoints).
    :param count: the number of values.
    :param dt_ns: the tick length, integer nanoseconds.
    :returns: phasors, shape (count, T).
    """
    if count <= 0:
        return numpy.zeros((0, len(frequencies)), dtype=complex)
    # h = parity + 2 (coarse PHASOR_FINE_COUNT + fine), coarse and fine from h alone.
    parity = first_half_tick % 2
    first_coarse, offset = divmod((first_half_tick - parity) // 2, PHASOR_FINE_COUNT)
    coarse_count = -(-(offset + count) // PHASOR_FINE_COUNT)
    fine_start = offset if coarse_count == 1 else 0
    coarse_h = parity + 2 * PHASOR_FINE_COUNT * numpy.arange(
        first_coarse, first_coarse + coarse_count, dtype=numpy.int64)
    fine_h = 2 * numpy.arange(fine_start, min(PHASOR_FINE_COUNT, offset + count),
                              dtype=numpy.int64)
    coarse = _half_tick_exp(frequencies, coarse_h, dt_ns)
    fine = _half_tick_exp(frequencies, fine_h, dt_ns)
    product = coarse[:, None, :] * fine[None, :, :]
    return product.reshape(-1, len(frequencies))[offset - fine_start:][:count]


def half_tick_phasors(frequencies: NDArray[numpy.float64], half_ticks: NDArray[numpy.int64],
                      dt_ns: int) -> NDArray[numpy.complex128]:
    """
    Return ``exp(i f t)`` at ``t = h dt / 2`` for any integer array ``h``.

    The same coarse and fine factors as :func:`tick_phasors`, so the values are the same bit
    for bit wherever both are asked for.

    :param frequencies: f, shape (T,), rad/s.
    :param half_ticks: h, int64, shape (N,).
    :param dt_ns: the tick length, integer nanoseconds.
    :returns: phasors, shape (N, T).
    """
    half_ticks = numpy.asarray(half_ticks, dtype=numpy.int64)
    parity = half_ticks % 2
    coarse_index, fine_index = numpy.divmod((half_ticks - parity) // 2, PHASOR_FINE_COUNT)
    coarse_h, coarse_of = numpy.unique(parity + 2 * PHASOR_FINE_COUNT * coarse_index,
                                       return_inverse=True)
    fine_h, fine_of = numpy.unique(2 * fine_index, return_inverse=True)
    coarse = _half_tick_exp(frequencies, coarse_h, dt_ns)
    fine = _half_tick_exp(frequencies, fine_h, dt_ns)
    return coarse[coarse_of.reshape(-1)] * fine[fine_of.reshape(-1)]


def midpoint_phasors(frequencies: NDArray[numpy.float64], doubled_ns: NDArray[numpy.int64],
                     dt_ns: int) -> NDArray[numpy.complex128]:
    """
    Return ``exp(i f m)`` at midpoints ``m = d / 2`` ns for integers ``d`` (``a + b``).

    A ``d`` that is a multiple of ``dt_ns`` is the half tick ``h = d / dt_ns`` and takes
    :func:`half_tick_phasors`' value (the tick grid's, bit for bit); any other is evaluated
    directly, its phase exact from ``d``. Either way the value depends on ``d`` alone.

    :param frequencies: f, shape (T,), rad/s.
    :param doubled_ns: d, twice the midpoints, int64 ns, shape (N,).
    :param dt_ns: the tick length of the grid, ns (>= 1).
    :returns: phasors, shape (N, T).
    """
    doubled_ns = numpy.asarray(doubled_ns, dtype=numpy.int64)
    half_ticks, off_grid = numpy.divmod(doubled_ns, dt_ns)
    on_grid = off_grid == 0
    phasors = numpy.empty((len(doubled_ns), len(frequencies)), dtype=complex)
    phasors[on_grid] = half_tick_phasors(frequencies, half_ticks[on_grid], dt_ns)
    phasors[~on_grid] = numpy.exp(1j * phases_of_ratio(frequencies, doubled_ns[~on_grid],
                                                       2 * NS_PER_S))
    return phasors


def _half_tick_exp(frequencies: NDArray[numpy.float64], half_ticks: NDArray[numpy.int64],
                   dt_ns: int) -> NDArray[numpy.complex128]:
    """Return ``exp(i f h dt / 2)`` directly, the phase exact from the integer ``h dt_ns``."""
    return numpy.exp(1j * phases_of_ratio(frequencies, half_ticks * dt_ns, 2 * NS_PER_S))
