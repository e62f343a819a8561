"""
Test helper: the local error of each attitude update as an exact power series in its interval T.

The body rate is a generic polynomial ``omega(t) = sum_j w_j t^j`` with seeded rational
vectors w_j. Everything an update uses (the increments over parts of ``[0, T]`` or of the
interval before it, rate samples at ``s T``) is then a polynomial in T with rational
coefficients, and so are the exact attitude (``dq/dt = q o (0, omega) / 2`` solved term by term
from ``q(0) = 1``) and the step quaternions, written here from docs/model.md §12 and the
textbooks, never from the package. The lowest power of T in the vector part of
``conj(exact) o step`` is the order L of the local attitude error (its norm ignored, as the
attitude is). Fixed-length updates over a fixed time add ``1 / T`` such errors, so the global
order is ``L - 1``. Not a test module itself.
"""

from fractions import Fraction
import math
from typing import Callable, Dict, List, Sequence, Tuple

import numpy
from reference import conj, hamilton

#: Powers T^0 ... T^(TERMS - 1) are kept: enough to see local orders up to 7.
TERMS = 8

#: Coning-compensation coefficients c_1 .. c_{N-1} of the N-sample rotation vector (§12).
ROTATION_VECTOR_COEFFICIENTS: Dict[str, Tuple[Fraction, ...]] = {
    'rotvec1': (),
    'rotvec2': (Fraction(2, 3),),
    'rotvec3': (Fraction(9, 20), Fraction(27, 20)),
    'rotvec4': (Fraction(54, 105), Fraction(92, 105), Fraction(214, 105)),
    'rotvec5': (Fraction(250, 504), Fraction(525, 504), Fraction(650, 504),
                Fraction(1375, 504)),
}


class Series:
    """A power series in T truncated after T^(TERMS - 1), with exact rational coefficients."""

    def __init__(self, coefficients: Sequence) -> None:
        """
        Store the coefficients, padded or cut to TERMS.

        :param coefficients: the coefficients of T^0, T^1, ..., as Fractions or ints.
        """
        padded = list(coefficients)[:TERMS] + [Fraction(0)] * (TERMS - len(coefficients))
        self.coefficients = [Fraction(c) for c in padded]

    @staticmethod
    def _lift(value) -> 'Series':
        return value if isinstance(value, Series) else Series([value])

    def __add__(self, other) -> 'Series':
        other = Series._lift(other)
        return Series([a + b for a, b in zip(self.coefficients, other.coefficients)])

    __radd__ = __add__

    def __neg__(self) -> 'Series':
        return Series([-a for a in self.coefficients])

    def __sub__(self, other) -> 'Series':
        return self + (-Series._lift(other))

    def __rsub__(self, other) -> 'Series':
        return Series._lift(other) - self

    def __mul__(self, other) -> 'Series':
        other = Series._lift(other)
        product = [Fraction(0)] * TERMS
        for i, a in enumerate(self.coefficients):
            if a:
                for j in range(TERMS - i):
                    product[i + j] += a * other.coefficients[j]
        return Series(product)

    __rmul__ = __mul__

    def lowest_power(self) -> int:
        """Return the lowest power of T with a nonzero coefficient (TERMS if none)."""
        return next((k for k, c in enumerate(self.coefficients) if c), TERMS)


#: T itself.
T = Series([0, 1])

Vector = List[Series]
Quaternion = List[Series]


def generic_rate(seed: int) -> numpy.ndarray:
    """
    Return the coefficients w_j (TERMS, 3) of a generic polynomial body rate, as Fractions.

    :param seed: the seed of the small random integers they are made of.
    """
    rng = numpy.random.default_rng(seed)
    numerators = rng.integers(-9, 10, size=(TERMS, 3))
    denominators = rng.integers(1, 8, size=(TERMS, 3))
    return numpy.array([[Fraction(int(n), int(d)) for n, d in zip(row, column)]
                        for row, column in zip(numerators, denominators)], dtype=object)


def rate_at(rate: numpy.ndarray, s: Fraction) -> Vector:
    """
    Return omega(s T) as a series in T.

    :param rate: the coefficients w_j.
    :param s: the sample time as a fraction of T.
    """
    return [Series([rate[j, axis] * s**j for j in range(TERMS)]) for axis in range(3)]


def increment(rate: numpy.ndarray, start: Fraction, end: Fraction) -> Vector:
    """
    Return the integral of omega over ``[start T, end T]`` as a series in T.

    :param rate: the coefficients w_j.
    :param start: the start as a fraction of T.
    :param end: the end as a fraction of T.
    """
    return [Series([0] + [rate[j, axis] * (end**(j + 1) - start**(j + 1)) / (j + 1)
                          for j in range(TERMS - 1)]) for axis in range(3)]


def exact_attitude(rate: numpy.ndarray) -> Quaternion:
    """
    Return q(T) solving ``dq/dt = q o (0, omega) / 2`` with q(0) = 1, term by term.

    ``(k + 1) q_(k+1) = 1/2 sum_(i+j=k) q_i o (0, w_j)`` for ``q = sum_k q_k t^k``.

    :param rate: the coefficients w_j.
    """
    terms = [[Fraction(1), Fraction(0), Fraction(0), Fraction(0)]]
    for k in range(TERMS - 1):
        total = [Fraction(0)] * 4
        for i in range(k + 1):
            product = hamilton(terms[i], [Fraction(0)] + list(rate[k - i]))
            total = [a + b for a, b in zip(total, product)]
        terms.append([c / (2 * (k + 1)) for c in total])
    return [Series([term[component] for term in terms]) for component in range(4)]


def pure(vector: Vector) -> Quaternion:
    """
    Return ``(0, v)``.

    :param vector: three series.
    """
    return [Series([0])] + list(vector)


def scaled(quaternion: Sequence, factor) -> Quaternion:
    """
    Return ``factor q`` componentwise.

    :param quaternion: four series.
    :param factor: a number or a series.
    """
    return [factor * c for c in quaternion]


def added(*quaternions: Sequence) -> Quaternion:
    """
    Return the componentwise sum of quaternions.

    :param quaternions: quaternions of four series each.
    """
    return [sum(parts, Series([0])) for parts in zip(*quaternions)]


def one() -> Quaternion:
    """Return the quaternion 1."""
    return [Series([1]), Series([0]), Series([0]), Series([0])]


def truncated_exponential(x: Quaternion, order: int) -> Quaternion:
    """
    Return ``sum_(j<=order) x^j / j!``; the full exponential for order >= TERMS.

    :param x: a quaternion without constant term (so x^j starts at T^j).
    :param order: the last power kept.
    """
    total, power = one(), one()
    for j in range(1, min(order, TERMS - 1) + 1):
        power = hamilton(power, x)
        total = added(total, scaled(power, Fraction(1, math.factorial(j))))
    return total


def cross(a: Vector, b: Vector) -> Vector:
    """
    Return ``a x b``.

    :param a: three series.
    :param b: three series.
    """
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _rotation_vector_step(coefficients: Sequence[Fraction]) -> Callable:
    samples = len(coefficients) + 1

    def step(rate: numpy.ndarray) -> Quaternion:
        parts = [increment(rate, Fraction(i, samples), Fraction(i + 1, samples))
                 for i in range(samples)]
        phi = [sum(components, Series([0])) for components in zip(*parts)]
        weighted = [sum((c * part[axis] for c, part in zip(coefficients, parts)), Series([0]))
                    for axis in range(3)]
        phi = [a + b for a, b in zip(phi, cross(weighted, parts[-1]))]
        return truncated_exponential(pure(scaled(phi, Fraction(1, 2))), TERMS)

    return step


def _one_plus_previous_step(rate: numpy.ndarray) -> Quaternion:
    current = increment(rate, Fraction(0), Fraction(1))
    previous = increment(rate, Fraction(-1), Fraction(0))
    phi = [a + b for a, b in zip(current, scaled(cross(previous, current), Fraction(1, 12)))]
    return truncated_exponential(pure(scaled(phi, Fraction(1, 2))), TERMS)


def _taylor_step(order: int) -> Callable:
    def step(rate: numpy.ndarray) -> Quaternion:
        theta = increment(rate, Fraction(0), Fraction(1))
        return truncated_exponential(pure(scaled(theta, Fraction(1, 2))), order)

    return step


def _derivative(rate: numpy.ndarray, s: Fraction, q: Quaternion) -> Quaternion:
    """Return ``q o (0, omega(s T)) / 2``."""
    return scaled(hamilton(q, pure(rate_at(rate, s))), Fraction(1, 2))


def _euler_step(rate: numpy.ndarray) -> Quaternion:
    return added(one(), scaled(_derivative(rate, Fraction(0), one()), T))


def _rk4_step(rate: numpy.ndarray) -> Quaternion:
    half = Fraction(1, 2)
    k1 = _derivative(rate, Fraction(0), one())
    k2 = _derivative(rate, half, added(one(), scaled(k1, half * T)))
    k3 = _derivative(rate, half, added(one(), scaled(k2, half * T)))
    k4 = _derivative(rate, Fraction(1), added(one(), scaled(k3, T)))
    return added(one(), scaled(added(k1, scaled(k2, 2), scaled(k3, 2), k4), Fraction(1, 6) * T))


#: Each algorithm's step over one update interval ``[0, T]``, from the rate's coefficients.
STEPS: Dict[str, Callable[[numpy.ndarray], Quaternion]] = {
    **{name: _rotation_vector_step(c) for name, c in ROTATION_VECTOR_COEFFICIENTS.items()},
    'rotvec_prev': _one_plus_previous_step,
    **{f'taylor{order}': _taylor_step(order) for order in range(1, 5)},
    'euler_rate': _euler_step,
    'rk4_rate': _rk4_step,
}


def fixed_axis_rate(seed: int) -> numpy.ndarray:
    """
    Return the coefficients of a rate of fixed direction and generic magnitude.

    :param seed: the seed of :func:`generic_rate`, whose x components give the magnitude.
    """
    rate = generic_rate(seed)
    axis = [Fraction(2, 7), Fraction(-3, 7), Fraction(6, 7)]
    return numpy.array([[w[0] * a for a in axis] for w in rate], dtype=object)


def local_order(name: str, rate: numpy.ndarray) -> int:
    """
    Return the lowest power of T in the attitude error of one update of algorithm ``name``.

    :param name: an algorithm of :data:`STEPS`.
    :param rate: the coefficients w_j of the body rate.
    :returns: the local order L, or TERMS if the error vanishes to the powers kept.
    """
    error = hamilton(conj(exact_attitude(rate)), STEPS[name](rate))
    return min(component.lowest_power() for component in error[1:])
