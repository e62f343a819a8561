"""
Independent references for the core tests, written from docs/model.md, never from the package.

* :class:`ThreeFrequencyReference`: the paper's eq. 4 in mpmath (docs/model.md §3); its body
  rate comes from numerical differentiation (``mpmath.diff``) and ``2 conj(L) o dL/dt``, its
  increments and mean specific force from Gauss-Legendre quadrature at 30 digits, over ticks
  or any integer-ns interval.
* :class:`ConingReference`, :class:`PrecessionReference`: docs/model.md §4 and §5's
  quaternions in mpmath, with the rates and quadratures of the above.
* :func:`hamilton`: the product in its vector form, for mpmath numbers, floats or sympy.
* :func:`rate_terms` and :func:`closed_form_angle`: docs/model.md §7's term table and the
  antiderivative rule of §8, in float64 (the naive route the core avoids).
* :func:`tilt_and_yaw_by_geometry`: the tilt / yaw split of docs/model.md §14 built from the
  moved z axis with scipy's rotations (not from quaternion components, as the core does).
"""

import functools
import math
from typing import ContextManager, List, Sequence, Tuple

import mpmath
import numpy
from scipy.spatial.transform import Rotation

DPS = 30

Term = Tuple[float, float, float]


def precision(t) -> ContextManager[None]:
    """
    Return a context with DPS digits left after the integer digits of a phase ~ ``t``.

    Never lowers the current precision (``mpmath.diff`` and ``mpmath.quad`` raise it).

    :param t: the largest time involved, s.
    """
    digits = DPS + max(0, int(mpmath.log10(1 + abs(mpmath.mpf(t)))))
    return mpmath.workdps(max(digits, mpmath.mp.dps))


def hamilton(a: Sequence, b: Sequence) -> list:
    """
    Return ``(a0 b0 - a.b, a0 b + b0 a + a x b)``, the Hamilton product of docs/model.md §2.

    :param a: four numbers of any type, scalar first.
    :param b: four numbers of any type, scalar first.
    """
    a0, (ax, ay, az) = a[0], a[1:]
    b0, (bx, by, bz) = b[0], b[1:]
    dot = ax * bx + ay * by + az * bz
    cross = (ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx)
    return [a0 * b0 - dot] + [a0 * bv + b0 * av + c
                              for av, bv, c in zip((ax, ay, az), (bx, by, bz), cross)]


def conj(q: Sequence) -> list:
    """
    Return ``(q0, -q1, -q2, -q3)``.

    :param q: four numbers, scalar first.
    """
    return [q[0], -q[1], -q[2], -q[3]]


def tick_time(n: int, dt_ns: int) -> mpmath.mpf:
    """
    Return ``n dt`` exactly, s.

    :param n: the tick index.
    :param dt_ns: the tick length, ns.
    """
    with mpmath.workdps(DPS + 20):
        return mpmath.mpf(int(n) * int(dt_ns)) / 10**9


class ThreeFrequencyReference:
    """The paper's eq. 4 at 30 digits; the float parameters are taken exactly."""

    def __init__(self, k1: float, k2: float, k3: float, eta: float = 1.0,
                 xi: float = 0.0) -> None:
        """
        Store the parameters as exact mpmath numbers.

        :param k1: rate of phi, rad/s.
        :param k2: rate of psi, rad/s.
        :param k3: rate of chi, rad/s.
        :param eta: mixing coefficient.
        :param xi: mixing coefficient.
        """
        self.k = [mpmath.mpf(k) for k in (k1, k2, k3)]
        self.eta = mpmath.mpf(eta)
        self.xi = mpmath.mpf(xi)

    def quaternion(self, t: mpmath.mpf) -> List[mpmath.mpf]:
        """
        Return Lambda(t) of docs/model.md §3, scalar first.

        :param t: time, s.
        """
        with precision(t):
            return self._quaternion(t)

    def _quaternion(self, t: mpmath.mpf) -> List[mpmath.mpf]:
        # At the caller's working precision, which mpmath.diff raises for its differences.
        c1, c2, c3 = (mpmath.cos(k * t) for k in self.k)
        s1, s2, s3 = (mpmath.sin(k * t) for k in self.k)
        return [c1 * c2 * c3 + s1 * s2 * s3,
                self.eta * c2 * s3 - self.xi * s2 * c3,
                self.eta * s2 * c3 + self.xi * c2 * s3,
                s1 * c2 * c3 - c1 * s2 * s3]

    def quaternion_derivative(self, t: mpmath.mpf) -> List[mpmath.mpf]:
        """
        Return dLambda/dt by numerical differentiation (``mpmath.diff``).

        :param t: time, s.
        """
        with precision(t):
            return [mpmath.diff(lambda s, i=i: self._quaternion(s)[i], t) for i in range(4)]

    @functools.lru_cache(maxsize=4096)
    def angular_velocity(self, t: mpmath.mpf) -> Tuple[mpmath.mpf, ...]:
        """
        Return the body rate from ``(0, omega) = 2 conj(L) o dL/dt``, rad/s.

        :param t: time, s.
        """
        with precision(t):
            product = hamilton(conj(self.quaternion(t)), self.quaternion_derivative(t))
            return tuple(2 * p for p in product[1:])

    def specific_force(self, t: mpmath.mpf, gravity: float) -> List[mpmath.mpf]:
        """
        Return ``conj(L) o (0, 0, 0, g) o L``, the accelerometer reading at the pivot, m/s^2.

        :param t: time, s.
        :param gravity: g, m/s^2.
        """
        with precision(t):
            q = self.quaternion(t)
            return hamilton(hamilton(conj(q), [0, 0, 0, mpmath.mpf(gravity)]), q)[1:]

    def increment(self, n: int, dt_ns: int) -> List[mpmath.mpf]:
        """
        Return the integral of the body rate over tick ``n``, ``[(n-1) dt, n dt]``, rad.

        :param n: the tick index.
        :param dt_ns: the tick length, ns.
        """
        return self.increment_between((n - 1) * dt_ns, n * dt_ns)

    def increment_between(self, start_ns: int, end_ns: int) -> List[mpmath.mpf]:
        """
        Return the integral of the body rate over ``[start, end]``, rad.

        :param start_ns: the start, integer ns (taken exactly).
        :param end_ns: the end, integer ns.
        """
        return self._integral(self.angular_velocity, tick_time(start_ns, 1),
                              tick_time(end_ns, 1), 1)

    def angle(self, t: mpmath.mpf, pieces: int) -> List[mpmath.mpf]:
        """
        Return the integral of the body rate over ``[0, t]``, rad.

        :param t: the end time, s.
        :param pieces: the number of equal subintervals of the quadrature.
        """
        return self._integral(self.angular_velocity, mpmath.mpf(0), t, pieces)

    def mean_specific_force(self, n: int, dt_ns: int, gravity: float) -> List[mpmath.mpf]:
        """
        Return the mean specific force over tick ``n``, m/s^2.

        :param n: the tick index.
        :param dt_ns: the tick length, ns.
        :param gravity: g, m/s^2.
        """
        return self.mean_specific_force_between((n - 1) * dt_ns, n * dt_ns, gravity)

    def mean_specific_force_between(self, start_ns: int, end_ns: int,
                                    gravity: float) -> List[mpmath.mpf]:
        """
        Return the mean specific force over ``[start, end]``, m/s^2.

        :param start_ns: the start, integer ns (taken exactly).
        :param end_ns: the end, integer ns.
        :param gravity: g, m/s^2.
        """
        start, end = tick_time(start_ns, 1), tick_time(end_ns, 1)
        integral = self._integral(lambda t: self.specific_force(t, gravity), start, end, 1)
        with precision(end):
            return [value / (end - start) for value in integral]

    @staticmethod
    def _integral(function, start: mpmath.mpf, end: mpmath.mpf,
                  pieces: int) -> List[mpmath.mpf]:
        with precision(end):
            points = mpmath.linspace(start, end, pieces + 1)
            return [mpmath.quad(lambda t, i=i: function(t)[i], points, method='gauss-legendre')
                    for i in range(3)]


class ConingReference(ThreeFrequencyReference):
    """docs/model.md §4's coning quaternion in mpmath; rate and increments as inherited."""

    def __init__(self, alpha: float, omega: float) -> None:
        """
        Store the parameters exactly.

        :param alpha: the half-angle, rad.
        :param omega: the coning frequency, rad/s.
        """
        self.alpha = mpmath.mpf(alpha)
        self.omega = mpmath.mpf(omega)

    def _quaternion(self, t):
        half = self.alpha / 2
        return [mpmath.cos(half), mpmath.mpf(0), mpmath.sin(half) * mpmath.cos(self.omega * t),
                mpmath.sin(half) * mpmath.sin(self.omega * t)]


class PrecessionReference(ThreeFrequencyReference):
    """``q_x(omega_p t) o q_y(theta) o q_x(omega_s t)`` in mpmath, multiplied out numerically."""

    def __init__(self, omega_p: float, omega_s: float, theta: float) -> None:
        """
        Store the parameters exactly.

        :param omega_p: the precession rate, rad/s.
        :param omega_s: the spin rate, rad/s.
        :param theta: the nutation angle, rad.
        """
        self.omega_p = mpmath.mpf(omega_p)
        self.omega_s = mpmath.mpf(omega_s)
        self.theta = mpmath.mpf(theta)

    @staticmethod
    def _axis(axis: int, angle):
        q = [mpmath.cos(angle / 2), mpmath.mpf(0), mpmath.mpf(0), mpmath.mpf(0)]
        q[axis + 1] = mpmath.sin(angle / 2)
        return q

    def _quaternion(self, t):
        return hamilton(hamilton(self._axis(0, self.omega_p * t), self._axis(1, self.theta)),
                        self._axis(0, self.omega_s * t))


def rate_terms(k1: float, k2: float, k3: float, eta: float,
               xi: float) -> Tuple[List[Term], List[Term], List[Term]]:
    """
    Return docs/model.md §7's term table as ``(f, A, B)`` lists for omega 1, 2 and 3.

    Each component is ``sum A cos(f t) + B sin(f t)``.

    :param k1: rate of phi, rad/s.
    :param k2: rate of psi, rad/s.
    :param k3: rate of chi, rad/s.
    :param eta: mixing coefficient.
    :param xi: mixing coefficient.
    """
    # (f, omega1 A, omega1 B, omega2 A, omega2 B), row by row as in the table.
    rows = [
        (k1, 2 * eta * k3, 2 * xi * k3, 2 * xi * k3, -2 * eta * k3),
        (k1 - 2 * k2, -xi * k1 / 2, eta * k1 / 2, eta * k1 / 2, xi * k1 / 2),
        (k1 - 2 * k3, -xi * k2, eta * k2, eta * k2, xi * k2),
        (k1 + 2 * k3, -xi * k2, eta * k2, eta * k2, xi * k2),
        (k1 + 2 * k2, xi * k1 / 2, -eta * k1 / 2, -eta * k1 / 2, -xi * k1 / 2),
        (k1 - 2 * k2 - 2 * k3, eta * k1 / 4, xi * k1 / 4, xi * k1 / 4, -eta * k1 / 4),
        (k1 - 2 * k2 + 2 * k3, -eta * k1 / 4, -xi * k1 / 4, -xi * k1 / 4, eta * k1 / 4),
        (k1 + 2 * k2 - 2 * k3, eta * k1 / 4, xi * k1 / 4, xi * k1 / 4, -eta * k1 / 4),
        (k1 + 2 * k2 + 2 * k3, -eta * k1 / 4, -xi * k1 / 4, -xi * k1 / 4, eta * k1 / 4),
    ]
    omega1 = [(f, a, b) for f, a, b, _, _ in rows]
    omega2 = [(f, a, b) for f, _, _, a, b in rows]
    omega3 = [(0.0, k1, 0.0), (2 * k2 - 2 * k3, k1 / 2, 0.0), (2 * k2 + 2 * k3, k1 / 2, 0.0),
              (2 * k3, 0.0, -2 * k2)]
    return omega1, omega2, omega3


def evaluate_terms(terms: Sequence[Term], t: numpy.ndarray) -> numpy.ndarray:
    """
    Return ``sum A cos(f t) + B sin(f t)`` at times ``t``.

    :param terms: ``(f, A, B)`` triples.
    :param t: times, s.
    """
    return sum(a * numpy.cos(f * t) + b * numpy.sin(f * t) for f, a, b in terms)


def closed_form_angle(terms: Sequence[Term], t: float) -> float:
    """
    Return the integral over ``[0, t]`` by docs/model.md §8's antiderivatives, in float64.

    ``A cos(f t)`` gives ``A sin(f t) / f`` and ``B sin(f t)`` gives ``B (1 - cos f t) / f``,
    with the resonant limits ``A t`` and 0 when ``f = 0``.

    :param terms: ``(f, A, B)`` triples.
    :param t: the end time, s.
    """
    total = 0.0
    for f, a, b in terms:
        if f == 0.0:
            total += a * t
        else:
            total += a * math.sin(f * t) / f + b * (1.0 - math.cos(f * t)) / f
    return total


def resolution(parameters: dict, t) -> numpy.ndarray:
    """
    Return the float64 resolution of values at a float time ``t``: 4 eps (1 + f_max t).

    A float t carries a rounding of eps t, so values at it are uncertain by eps f t (values at
    integer tick or ns times have no such limit: their phases are reduced exactly).

    :param parameters: three-frequency parameters.
    :param t: the time or times, s.
    """
    times = numpy.asarray(t, dtype=float)
    return 4 * numpy.finfo(float).eps * (1.0 + highest_frequency(parameters) * times)


def random_parameters(rng: numpy.random.Generator, scale: float = 0.5) -> dict:
    """
    Return random three-frequency parameters: k uniform in [-scale, scale], eta^2 + xi^2 = 1.

    :param rng: the seeded generator.
    :param scale: the largest |k|, rad/s.
    """
    k1, k2, k3 = rng.uniform(-scale, scale, 3)
    mixing = rng.uniform(0.0, 2.0 * math.pi)
    return {'k1': k1, 'k2': k2, 'k3': k3, 'eta': math.cos(mixing), 'xi': math.sin(mixing)}


def highest_frequency(parameters: dict) -> float:
    """
    Return a bound on every frequency in Lambda and omega, rad/s.

    :param parameters: three-frequency parameters.
    """
    return abs(parameters['k1']) + 2.0 * abs(parameters['k2']) + 2.0 * abs(parameters['k3'])


def tilt_and_yaw_by_geometry(errors: Rotation) -> Tuple[numpy.ndarray, numpy.ndarray]:
    """
    Return the tilt and yaw of reference-frame error rotations, rad (docs/model.md §14).

    The tilt is the angle between z and the error's image of z; the swing is the shortest
    rotation doing that move; what remains, ``swing^-1 * error``, turns about z only, by the
    yaw.

    :param errors: rotations ``estimate * truth^-1``, several; none turning z upside down.
    :returns: ``(tilt, yaw)``, tilt in [0, pi), yaw in [-pi, pi].
    """
    z = numpy.array([0.0, 0.0, 1.0])
    moved = errors.apply(z)
    cross = numpy.cross(z, moved)
    sine = numpy.linalg.norm(cross, axis=1)
    tilt = numpy.arctan2(sine, moved[:, 2])
    axes = numpy.where(sine[:, None] > 0.0, cross / numpy.where(sine > 0.0, sine, 1.0)[:, None],
                       [1.0, 0.0, 0.0])
    twist = Rotation.from_rotvec(axes * tilt[:, None]).inv() * errors
    rotation_vectors = twist.as_rotvec()
    assert numpy.allclose(rotation_vectors[:, :2], 0.0, atol=1e-12), 'the rest is not about z'
    return tilt, rotation_vectors[:, 2]
