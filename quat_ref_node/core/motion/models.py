"""
Continuous reference models of rigid-body rotation.

Every model gives its attitude quaternion in closed form as a :class:`QuaternionSeries`; the
body rate, the exact increments and the specific force are derived from it by exact algebra
(:mod:`quat_ref_node.core.algebra.trig_series`), so a new model costs only its quaternion.
Conventions are those of :mod:`quat_ref_node.core.algebra.rotation`.
"""

import abc
from dataclasses import dataclass
import math
from typing import Any, Callable, Dict, List, Mapping, Sequence, Tuple, Type

import numpy
from numpy.typing import ArrayLike, NDArray

from ..algebra.timebase import checked_intervals, ns_to_seconds
from ..algebra.trig_series import Harmonics, QuaternionSeries, TrigSeries
from ..errors import ParameterError, quoted, require_int, require_real

Array = NDArray[numpy.float64]

#: Largest ``|rate|`` accepted for any model frequency, rad/s: far beyond any rigid body, and
#: small enough that phases at long times keep their digits.
MAX_RATE = 1.0e4


@dataclass(frozen=True)
class ModelParameter:
    """
    One real parameter of a model (or of the gravity around it): default, range, unit, meaning.

    The model validates its constructor's values with :meth:`check`; the node's parameter
    table is built from these rows, so each range is stated here once.

    :param name: the name in params files, descriptions and the constructor.
    :param default: the node's default value.
    :param minimum: the smallest allowed value, inclusive.
    :param maximum: the largest allowed value, inclusive.
    :param unit: the unit, e.g. ``'rad/s'``; empty for a pure number.
    :param description: what it means, without the unit.
    """

    name: str
    default: float
    minimum: float
    maximum: float
    unit: str
    description: str

    def check(self, value: Any) -> float:
        """
        Return ``value`` as a float within the range, or raise :class:`ParameterError`.

        :param value: the candidate value (an int or float; bools are refused).
        """
        return require_real(self.name, value, self.minimum, self.maximum, self.unit)

    def meaning(self) -> str:
        """Return the description followed by the unit, e.g. ``'coning frequency, rad/s'``."""
        return f'{self.description}, {self.unit}' if self.unit else self.description


#: Standard gravity g0 (CGPM 1901), m/s^2: the default g, and the g of datasheet units.
STANDARD_GRAVITY = 9.80665
#: The magnitude g of gravity for the specific force at the pivot, m/s^2.
GRAVITY = ModelParameter('gravity', STANDARD_GRAVITY, 0.0, 1000.0, 'm/s^2',
                         'Gravity for the specific force at the pivot')


class ReferenceModel(abc.ABC):
    """
    A rotation with closed-form attitude, body rate, increments and specific force.

    Model time ``t`` starts at 0 with the body aligned with the reference frame, unless a model
    states otherwise. Tick ``n`` ends at ``t_n = n dt``; its increment covers
    ``[(n-1) dt, n dt]``. All methods are vectorized over times or ticks.
    """

    #: The name used in parameters and descriptions, e.g. ``'three_frequency'``.
    name: str = ''
    #: The constructor's parameters, in its order, with their defaults, ranges and meaning.
    parameter_table: Tuple[ModelParameter, ...] = ()

    def __init__(self) -> None:
        """Derive the rate and specific-force series from the model's quaternion."""
        base = self.base_frequencies()
        q = self.quaternion_series()
        rate, force = self.rate_and_force_series()
        self._quaternion = Harmonics.from_series(q.components, base)
        self._rate = Harmonics.from_series(rate, base)
        self._force = Harmonics.from_series(force, base)
        # Increments and mean force share one pass over the tick midpoints.
        self._tick_means = Harmonics.from_series(rate + list(force), base)

    @abc.abstractmethod
    def base_frequencies(self) -> Tuple[float, ...]:
        """Return the base frequencies b (rad/s) over which the quaternion series is written."""

    @abc.abstractmethod
    def quaternion_series(self) -> QuaternionSeries:
        """Return the attitude quaternion as an exact series over the base frequencies."""

    def rate_and_force_series(self) -> Tuple[List[TrigSeries], List[TrigSeries]]:
        """Return the body rate and the specific force per unit g, as series (docs/model.md §6)."""
        return derived_series(self.quaternion_series(), self.base_frequencies())

    @abc.abstractmethod
    def parameters(self) -> Dict[str, float]:
        """Return the model's parameters, as accepted by its constructor."""

    def quaternion(self, t: ArrayLike) -> Array:
        """
        Return the attitude quaternion at times ``t`` (s), shape (N, 4), scalar first.

        :param t: times, s.
        """
        return self._quaternion.evaluate(numpy.atleast_1d(numpy.asarray(t, dtype=float)))

    def angular_velocity(self, t: ArrayLike) -> Array:
        """
        Return the body-frame angular velocity at times ``t``, shape (N, 3), rad/s.

        :param t: times, s.
        """
        return self._rate.evaluate(numpy.atleast_1d(numpy.asarray(t, dtype=float)))

    def specific_force(self, t: ArrayLike, gravity: float) -> Array:
        """
        Return the specific force at the pivot, body frame, shape (N, 3), m/s^2.

        :param t: times, s.
        :param gravity: the magnitude of gravity g, m/s^2 (reference z is up).
        """
        return gravity * self._force.evaluate(numpy.atleast_1d(numpy.asarray(t, dtype=float)))

    def quaternion_at_ticks(self, first: int, count: int, dt_ns: int) -> Array:
        """
        Return the quaternion at ``t_n = n dt`` for ``count`` ticks from ``first``, (N, 4).

        :param first: the first tick index.
        :param count: the number of ticks.
        :param dt_ns: the tick length, integer nanoseconds.
        """
        return self._quaternion.evaluate_ticks(first, count, dt_ns)

    def quaternion_at_stamps(self, stamps_ns: ArrayLike, t0_ns: int, dt_ns: int) -> Array:
        """
        Return the quaternion at integer-ns stamps, model time ``stamps - t0``, shape (N, 4).

        Stamps on the tick grid ``t0 + n dt`` give exactly (bit for bit) what
        :meth:`quaternion_at_ticks` gives; stamps between ticks are evaluated at their own
        integer-ns time. No interpolation either way.

        :param stamps_ns: the stamps, int64 ns.
        :param t0_ns: the stamp of model time 0, ns.
        :param dt_ns: the tick length, integer nanoseconds.
        """
        offsets = numpy.asarray(stamps_ns, dtype=numpy.int64).reshape(-1) - t0_ns
        ticks, remainders = numpy.divmod(offsets, dt_ns)
        on_grid = remainders == 0
        result = numpy.empty((len(offsets), 4))
        result[on_grid] = self._quaternion.evaluate_half_ticks(2 * ticks[on_grid], dt_ns)
        result[~on_grid] = self._quaternion.evaluate_ns(offsets[~on_grid])
        return result

    def increments(self, first: int, count: int, dt_ns: int) -> Array:
        """
        Return the exact angular increments over ``[(n-1) dt, n dt]``, (N, 3), rad.

        :param first: the first tick index n (tick n covers ``[(n-1) dt, n dt]``).
        :param count: the number of ticks.
        :param dt_ns: the tick length, integer nanoseconds.
        """
        return self.increments_and_mean_force(first, count, dt_ns, 0.0)[0]

    def mean_specific_force(self, first: int, count: int, dt_ns: int, gravity: float) -> Array:
        """
        Return the exact mean specific force over each tick, (N, 3), m/s^2.

        :param first: the first tick index n.
        :param count: the number of ticks.
        :param dt_ns: the tick length, integer nanoseconds.
        :param gravity: the magnitude of gravity g, m/s^2.
        """
        return self.increments_and_mean_force(first, count, dt_ns, gravity)[1]

    def increments_and_mean_force(self, first: int, count: int, dt_ns: int,
                                  gravity: float) -> Tuple[Array, Array]:
        """
        Return the increments (rad) and the mean specific force (m/s^2) over each tick.

        One pass serves both; :meth:`increments` and :meth:`mean_specific_force` give the
        same values bit for bit.

        :param first: the first tick index n.
        :param count: the number of ticks.
        :param dt_ns: the tick length, integer nanoseconds.
        :param gravity: the magnitude of gravity g, m/s^2.
        :returns: ``(increments, mean_force)``, each (N, 3).
        """
        integrals = self._tick_means.interval_integrals(first, count, dt_ns)
        return (numpy.ascontiguousarray(integrals[:, :3]),
                (gravity / ns_to_seconds(dt_ns)) * integrals[:, 3:])

    def means_between(self, starts_ns: ArrayLike, ends_ns: ArrayLike, dt_ns: int,
                      gravity: float) -> Tuple[Array, Array]:
        """
        Return the increments (rad) and the mean specific force (m/s^2) over ``[a_n, b_n]``.

        The exact integrals over any integer-ns intervals of model time, irregular, overlapping
        or apart (:meth:`~quat_ref_node.core.algebra.trig_series.Harmonics.integrals_between`):
        the intervals ``[(n-1) dt, n dt]`` give :meth:`increments_and_mean_force`' values bit
        for bit, and each interval's values are the same whatever arrays it comes in.

        :param starts_ns: a, integer ns of model time, shape (N,), ``0 <= a``.
        :param ends_ns: b, integer ns, shape (N,), ``a < b < 2**62``.
        :param dt_ns: the tick length of the grid the intervals lie on or near, ns (>= 1).
        :param gravity: the magnitude of gravity g, m/s^2.
        :returns: ``(increments, mean_force)``, each (N, 3).
        :raises ParameterError: naming the first bad interval or value.
        """
        starts, ends = checked_intervals(starts_ns, ends_ns)
        dt_ns = require_int('dt_ns', dt_ns, 1, None, 'ns')
        gravity = GRAVITY.check(gravity)
        integrals = self._tick_means.integrals_between(starts, ends, dt_ns)
        lengths = ns_to_seconds(ends - starts)
        return (numpy.ascontiguousarray(integrals[:, :3]),
                (gravity / lengths)[:, None] * integrals[:, 3:])

    @classmethod
    def _checked(cls, *values: Any) -> Tuple[float, ...]:
        """Return the constructor's values, in table order, each checked by its row."""
        rows = zip(cls.parameter_table, values, strict=True)
        return tuple(row.check(value) for row, value in rows)

    def rate_harmonics(self) -> Harmonics:
        """Return the body rate's real harmonics (frequencies, cosine and sine coefficients)."""
        return self._rate

    def force_harmonics(self) -> Harmonics:
        """Return the specific force's real harmonics per unit g (times g: m/s^2)."""
        return self._force

    def __eq__(self, other: object) -> bool:
        """Return True for a model of the same class with the same parameters."""
        if not isinstance(other, ReferenceModel):
            return NotImplemented
        return type(self) is type(other) and self.parameters() == other.parameters()

    def __hash__(self) -> int:
        """Return a hash of the class and the parameters, consistent with equality."""
        return hash((type(self), tuple(self.parameters().items())))

    def __repr__(self) -> str:
        """Return the model and its parameters."""
        arguments = ', '.join(f'{k}={v!r}' for k, v in self.parameters().items())
        return f'{type(self).__name__}({arguments})'


def derived_series(q: QuaternionSeries,
                   base: Sequence[float]) -> Tuple[List[TrigSeries], List[TrigSeries]]:
    """
    Return the body rate ``2 vec(conj(q) o dq/dt)`` and the force ``vec(conj(q) o e_z o q)``.

    :param q: the attitude quaternion as a series.
    :param base: its base frequencies, rad/s.
    """
    rate = (q.conjugate() * q.derivative(base)).components[1:]
    up = QuaternionSeries([0.0, 0.0, 0.0, 1.0], q.dimension)
    # Accelerometer at the pivot of a body at rest in gravity: C^T (0, 0, g), per unit g.
    force = (q.conjugate() * up * q).components[1:]
    return [2.0 * c for c in rate], list(force)


def _trig(dimension: int) -> Tuple[Callable[[int], TrigSeries], Callable[[int], TrigSeries]]:
    return (lambda j: TrigSeries.cos(j, dimension)), (lambda j: TrigSeries.sin(j, dimension))


class ThreeFrequencyModel(ReferenceModel):
    """
    Three-frequency trigonometric model of the second type (Plaksiy 2016, eq. 4 and 6).

    With ``phi = k1 t``, ``psi = k2 t``, ``chi = k3 t`` and ``eta^2 + xi^2 = 1``::

        l0 = cos phi cos psi cos chi + sin phi sin psi sin chi
        l1 = eta cos psi sin chi - xi sin psi cos chi
        l2 = eta sin psi cos chi + xi cos psi sin chi
        l3 = sin phi cos psi cos chi - cos phi sin psi sin chi
    """

    name = 'three_frequency'
    parameter_table = (
        ModelParameter('k1', 0.015, -MAX_RATE, MAX_RATE, 'rad/s', 'rate of the angle phi = k1 t'),
        ModelParameter('k2', 0.025, -MAX_RATE, MAX_RATE, 'rad/s', 'rate of the angle psi = k2 t'),
        ModelParameter('k3', 0.03, -MAX_RATE, MAX_RATE, 'rad/s', 'rate of the angle chi = k3 t'),
        ModelParameter('eta', 1.0, -1.0, 1.0, '', 'mixing coefficient; eta^2 + xi^2 = 1'),
        ModelParameter('xi', 0.0, -1.0, 1.0, '', 'mixing coefficient; eta^2 + xi^2 = 1'),
    )

    def __init__(self, k1: float, k2: float, k3: float, eta: float = 1.0,
                 xi: float = 0.0) -> None:
        """
        Validate and store the parameters.

        :param k1: rate of phi, rad/s, any sign, zero allowed.
        :param k2: rate of psi, rad/s.
        :param k3: rate of chi, rad/s.
        :param eta: mixing coefficient, with ``eta^2 + xi^2 = 1`` within 1e-9; the model uses
            ``(eta, xi)`` scaled onto the unit circle, so its quaternion is a unit quaternion to
            rounding even for inputs like 0.7071067812 (:meth:`parameters` keeps the inputs).
        :param xi: mixing coefficient.
        """
        self.k1, self.k2, self.k3, self.eta, self.xi = self._checked(k1, k2, k3, eta, xi)
        if abs(self.eta ** 2 + self.xi ** 2 - 1.0) > 1e-9:
            raise ParameterError(
                'eta, xi', (eta, xi), 'eta**2 + xi**2 = 1 within 1e-9 (the quaternion norm is 1 '
                f'only then; here eta**2 + xi**2 = {quoted(self.eta ** 2 + self.xi ** 2)})')
        super().__init__()

    def base_frequencies(self) -> Tuple[float, ...]:
        """Return (k1, k2, k3)."""
        return (self.k1, self.k2, self.k3)

    def quaternion_series(self) -> QuaternionSeries:
        """Return eq. 4 with eq. 6 as an exact series."""
        cos, sin = _trig(3)
        c1, c2, c3 = cos(0), cos(1), cos(2)
        s1, s2, s3 = sin(0), sin(1), sin(2)
        radius = math.hypot(self.eta, self.xi)
        eta, xi = self.eta / radius, self.xi / radius
        return QuaternionSeries([
            c1 * c2 * c3 + s1 * s2 * s3,
            eta * c2 * s3 - xi * s2 * c3,
            eta * s2 * c3 + xi * c2 * s3,
            s1 * c2 * c3 - c1 * s2 * s3,
        ], 3)

    def parameters(self) -> Dict[str, float]:
        """Return k1, k2, k3, eta, xi."""
        return {'k1': self.k1, 'k2': self.k2, 'k3': self.k3, 'eta': self.eta, 'xi': self.xi}


class ConingModel(ReferenceModel):
    """
    Classic coning: the body x axis sweeps a cone of half-angle alpha at frequency Omega.

    ``Lambda(t) = (cos(alpha/2), 0, sin(alpha/2) cos(Omega t), sin(alpha/2) sin(Omega t))``: a
    tilt by alpha about a reference axis that turns in the y-z plane. It does NOT start at
    identity: at t = 0 the body is already tilted by alpha about the y axis. The quaternion is
    periodic, yet the x gyro integrates a constant ``-Omega (1 - cos alpha)``: the classic
    coning test of attitude algorithms (docs/model.md §4).
    """

    name = 'coning'
    parameter_table = (
        ModelParameter('alpha', 0.01, 0.0, math.pi, 'rad', 'cone half-angle'),
        ModelParameter('omega', 1.0, -MAX_RATE, MAX_RATE, 'rad/s', 'coning frequency Omega'),
    )

    def __init__(self, alpha: float, omega: float) -> None:
        """
        Validate and store the parameters.

        :param alpha: the cone half-angle, rad, in [0, pi].
        :param omega: the coning frequency Omega, rad/s, any sign.
        """
        self.alpha, self.omega = self._checked(alpha, omega)
        super().__init__()

    def base_frequencies(self) -> Tuple[float, ...]:
        """Return (Omega,)."""
        return (self.omega,)

    def quaternion_series(self) -> QuaternionSeries:
        """Return the coning quaternion as an exact series."""
        cos, sin = _trig(1)
        tilt = math.sin(self.alpha / 2.0)
        return QuaternionSeries([math.cos(self.alpha / 2.0), 0.0, tilt * cos(0), tilt * sin(0)],
                                1)

    def parameters(self) -> Dict[str, float]:
        """Return alpha, omega."""
        return {'alpha': self.alpha, 'omega': self.omega}


class PrecessionModel(ReferenceModel):
    """
    Regular precession: ``Lambda(t) = q_x(omega_p t) * q_y(theta) * q_x(omega_s t)``.

    ``q_a(beta)`` is the rotation by beta about axis a: the body spins at omega_s about its x
    axis, which is tilted by the nutation angle theta and precesses at omega_p about the
    reference x axis. Body rate: ``(omega_s + omega_p cos theta, omega_p sin theta
    sin(omega_s t), omega_p sin theta cos(omega_s t))``. It does NOT start at identity unless
    theta = 0: at t = 0 the body is tilted by theta about the y axis. Coning is the case
    ``omega_p = Omega, omega_s = -Omega, theta = alpha`` (docs/model.md §5).
    """

    name = 'precession'
    parameter_table = (
        ModelParameter('omega_p', 0.1, -MAX_RATE, MAX_RATE, 'rad/s',
                       'precession rate about the reference x axis'),
        ModelParameter('omega_s', 1.0, -MAX_RATE, MAX_RATE, 'rad/s',
                       'spin rate about the body x axis'),
        ModelParameter('theta', 0.5, 0.0, math.pi, 'rad',
                       'nutation angle between spin and precession axes'),
    )

    def __init__(self, omega_p: float, omega_s: float, theta: float) -> None:
        """
        Validate and store the parameters.

        :param omega_p: the precession rate about the reference x axis, rad/s, any sign.
        :param omega_s: the spin rate about the body x axis, rad/s, any sign.
        :param theta: the nutation angle between the two axes, rad, in [0, pi].
        """
        self.omega_p, self.omega_s, self.theta = self._checked(omega_p, omega_s, theta)
        super().__init__()

    def base_frequencies(self) -> Tuple[float, ...]:
        """Return (omega_p / 2, omega_s / 2): the half angles of the two turning rotations."""
        return (0.5 * self.omega_p, 0.5 * self.omega_s)

    def quaternion_series(self) -> QuaternionSeries:
        """Return the product of the three rotations as an exact series."""
        cos, sin = _trig(2)
        precession = QuaternionSeries.axis_rotation(0, cos(0), sin(0))
        nutation = QuaternionSeries.axis_rotation(
            1, TrigSeries.constant(math.cos(self.theta / 2.0), 2),
            TrigSeries.constant(math.sin(self.theta / 2.0), 2))
        spin = QuaternionSeries.axis_rotation(0, cos(1), sin(1))
        return precession * nutation * spin

    def parameters(self) -> Dict[str, float]:
        """Return omega_p, omega_s, theta."""
        return {'omega_p': self.omega_p, 'omega_s': self.omega_s, 'theta': self.theta}


MODELS: Dict[str, Type[ReferenceModel]] = {
    ThreeFrequencyModel.name: ThreeFrequencyModel,
    ConingModel.name: ConingModel,
    PrecessionModel.name: PrecessionModel,
}


def model_parameter_names(name: str) -> Sequence[str]:
    """
    Return the constructor parameters of the model called ``name``, in its order.

    :param name: a key of :data:`MODELS`.
    """
    return [row.name for row in _model_class(name).parameter_table]


def _model_class(name: str) -> Type[ReferenceModel]:
    if name not in MODELS:
        raise ParameterError('model', name, 'one of ' + ', '.join(sorted(MODELS)))
    return MODELS[name]


def make_model(name: str, parameters: Mapping[str, Any]) -> ReferenceModel:
    """
    Build a model by name, taking only the parameters that model uses.

    :param name: a key of :data:`MODELS`.
    :param parameters: a superset of the model's parameters (others are ignored).
    :returns: the validated model.
    """
    cls = _model_class(name)
    wanted = {k: parameters[k] for k in model_parameter_names(name) if k in parameters}
    return cls(**wanted)
