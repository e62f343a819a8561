"""
Navigation-grade truth: Earth rotation, translation, lever arm, mounting and magnetometer.

:class:`NavigationMotion` extends any rotation model (:class:`ReferenceModel`) in an
Earth-fixed local tangent frame, ENU (x east, y north, z up), at a latitude. The body
reference point moves along a :class:`~quat_ref_node.core.motion.translation.Translation`; the IMU
sits at a lever arm from it and is turned by a fixed mounting rotation. Every signal is derived
from the quaternion and position series by the exact algebra of
:mod:`quat_ref_node.core.algebra.trig_series` (docs/model.md §15):

* gyro ``w_is = C_s^T (w_ie) + 2 vec(conj(q_s) o dq_s/dt)``, ``q_s = q o q_m``;
* specific force ``f_s = C_s^T [r'' + 2 w_ie x r' + w_ie x (w_ie x r) - g_n]`` at the IMU's
  position ``r = r_body + C r_b``, ``g_n = (0, 0, -g)``;
* magnetic field ``m_s = C_s^T m_n``.

Tick means and increments are exact interval integrals (docs/model.md §8).
"""

from dataclasses import dataclass
import math
from typing import Any, Dict, List, Mapping, Sequence, Tuple, Union

import numpy
from numpy.typing import ArrayLike, NDArray

from .models import GRAVITY, make_model, ModelParameter, ReferenceModel
from .translation import checked_vector, make_translation, static, Translation
from .vibration import vibrated, vibration_of
from ..algebra.rotation import IDENTITY as ROTATION_IDENTITY, rotate
from ..algebra.timebase import checked_intervals, ns_to_seconds
from ..algebra.trig_series import Harmonics, QuaternionSeries, TrigSeries
from ..errors import ParameterError, quoted, require_int, require_real

Array = NDArray[numpy.float64]

#: The Earth's rotation rate Omega_e, rad/s (WGS-84).
EARTH_ROTATION_RATE = 7.2921150e-5

LATITUDE = ModelParameter('latitude', math.radians(45.0), -math.pi / 2.0, math.pi / 2.0, 'rad',
                          'geodetic latitude of the local tangent frame (for the Earth rate)')
FIELD_INTENSITY = ModelParameter('intensity', 50.0e-6, 0.0, 1.0e-3, 'T',
                                 'magnetic field intensity F')
DECLINATION = ModelParameter('declination', 0.0, -math.pi, math.pi, 'rad',
                             'magnetic declination D, east of north positive')
INCLINATION = ModelParameter('inclination', math.radians(60.0), -math.pi / 2.0, math.pi / 2.0,
                             'rad', 'magnetic inclination I, below the horizontal positive')
#: Largest lever-arm component accepted, m.
MAX_LEVER_ARM = 1.0e3
#: How far from 1 the mounting quaternion's norm may be (it is then scaled to 1).
MOUNTING_NORM_TOLERANCE = 1e-9

#: The identity rotation as a plain tuple, as a mounting is stored and compared.
IDENTITY = tuple(ROTATION_IDENTITY.tolist())


@dataclass(frozen=True)
class MagneticField:
    """
    The local geomagnetic field, constant in the reference frame.

    Defaults are a mid-latitude field: F = 50 uT, D = 0, I = 60 deg.

    :param intensity: F, T, in [0, 1e-3].
    :param declination: D, rad, east of north positive, in [-pi, pi].
    :param inclination: I, rad, positive below the horizontal, in [-pi/2, pi/2].
    """

    intensity: float = FIELD_INTENSITY.default
    declination: float = DECLINATION.default
    inclination: float = INCLINATION.default

    def __post_init__(self) -> None:
        """Check the three values against their ranges."""
        object.__setattr__(self, 'intensity', FIELD_INTENSITY.check(self.intensity))
        object.__setattr__(self, 'declination', DECLINATION.check(self.declination))
        object.__setattr__(self, 'inclination', INCLINATION.check(self.inclination))

    def reference_vector(self) -> Tuple[float, float, float]:
        """Return ``m_n = (F cos I sin D, F cos I cos D, -F sin I)``, T, in ENU."""
        horizontal = self.intensity * math.cos(self.inclination)
        return (horizontal * math.sin(self.declination),
                horizontal * math.cos(self.declination),
                -self.intensity * math.sin(self.inclination))

    def parameters(self) -> Dict[str, float]:
        """Return intensity, declination, inclination."""
        return {'intensity': self.intensity, 'declination': self.declination,
                'inclination': self.inclination}


@dataclass(frozen=True)
class NavigationBlock:
    """
    Truth for ticks ``first .. first + count - 1``; tick n covers ``[(n-1) dt, n dt]``.

    Means and increments are over each tick (stamped at its end); the rest are values at the
    tick's end ``t_n = n dt``. Shapes (count, 3), quaternions (count, 4), scalar first.

    :param increments: integral of the gyro rate (Earth rate included), IMU frame, rad.
    :param delta_velocity: integral of the specific force, IMU frame, m/s.
    :param mean_specific_force: mean specific force, IMU frame, m/s^2.
    :param mean_magnetic_field: mean magnetic field, IMU frame, T.
    :param position: the body reference point, reference frame, m.
    :param velocity: its velocity, reference frame, m/s.
    :param body_velocity: its velocity in the body frame ``C^T r'``, m/s (REP-105 twist).
    :param body_angular_velocity: the body's rate relative to the reference frame, body frame,
        rad/s (REP-105 twist; no Earth rate).
    :param body_quaternion: body to reference, the rotation model's attitude.
    :param imu_quaternion: IMU to reference, ``q o q_m``.
    """

    increments: Array
    delta_velocity: Array
    mean_specific_force: Array
    mean_magnetic_field: Array
    position: Array
    velocity: Array
    body_velocity: Array
    body_angular_velocity: Array
    body_quaternion: Array
    imu_quaternion: Array


@dataclass(frozen=True)
class NavigationMeans:
    """
    What the IMU integrates over intervals ``[a_n, b_n]`` of model time, IMU frame, (N, 3).

    The fields of :class:`NavigationBlock` that cover an interval, the same quantities.

    :param increments: integral of the gyro rate (Earth rate included), rad.
    :param delta_velocity: integral of the specific force, m/s.
    :param mean_specific_force: mean specific force, m/s^2.
    :param mean_magnetic_field: mean magnetic field, T.
    """

    increments: Array
    delta_velocity: Array
    mean_specific_force: Array
    mean_magnetic_field: Array


@dataclass(frozen=True)
class NavigationTruth:
    """
    The body's state at given instants, each array with one row per instant.

    :param position: the body reference point, reference frame, m, (N, 3).
    :param velocity: its velocity, reference frame, m/s, (N, 3).
    :param body_velocity: its velocity in the body frame ``C^T r'``, m/s, (N, 3).
    :param body_angular_velocity: the body's rate relative to the reference frame, body frame,
        rad/s, (N, 3).
    :param body_quaternion: body to reference, (N, 4), scalar first.
    :param imu_quaternion: IMU to reference, ``q o q_m``, (N, 4).
    """

    position: Array
    velocity: Array
    body_velocity: Array
    body_angular_velocity: Array
    body_quaternion: Array
    imu_quaternion: Array


def _state_columns(states: Array) -> Dict[str, Array]:
    """Return the fields of :class:`NavigationTruth` from the rows of the state series."""
    vectors = [numpy.ascontiguousarray(states[:, i:i + 3]) for i in range(8, 20, 3)]
    return {'position': vectors[0], 'velocity': vectors[1], 'body_velocity': vectors[2],
            'body_angular_velocity': vectors[3],
            'body_quaternion': numpy.ascontiguousarray(states[:, :4]),
            'imu_quaternion': numpy.ascontiguousarray(states[:, 4:8])}


def _rotated_into(q: QuaternionSeries, vector: Sequence[Any]) -> List[TrigSeries]:
    """Return ``vec(conj(q) o (0, v) o q)``: a reference-frame vector in q's frame."""
    return list((q.conjugate() * QuaternionSeries.pure(vector, q.dimension) * q).vector())


def _rotated_out_of(q: QuaternionSeries, vector: Sequence[Any]) -> List[TrigSeries]:
    """Return ``vec(q o (0, v) o conj(q))``: a vector of q's frame in the reference frame."""
    return list((q * QuaternionSeries.pure(vector, q.dimension) * q.conjugate()).vector())


def _cross(a: Sequence[Any], b: Sequence[Any], dimension: int) -> List[TrigSeries]:
    """Return ``a x b``, the vector part of ``(0, a) o (0, b)``."""
    product = QuaternionSeries.pure(a, dimension) * QuaternionSeries.pure(b, dimension)
    return list(product.vector())


def _derivative(vector: Sequence[TrigSeries], base: Sequence[float]) -> List[TrigSeries]:
    return [c.derivative(base) for c in vector]


class NavigationMotion:
    """
    A rotation model with Earth rate, translation, lever arm, mounting and magnetometer.

    With everything off (the defaults) the increments, mean specific force and quaternions are
    the rotation model's own, bit for bit. Truth is computed over ticks by :meth:`block`;
    :meth:`imu_signals` gives instantaneous values.
    """

    def __init__(self, rotation: ReferenceModel, translation: Translation = static(),
                 earth_rate: bool = False, latitude: float = LATITUDE.default,
                 gravity: float = GRAVITY.default,
                 lever_arm: Sequence[float] = (0.0, 0.0, 0.0),
                 mounting: Sequence[float] = IDENTITY,
                 magnetic_field: MagneticField = MagneticField()) -> None:
        """
        Check the parameters and derive every series.

        :param rotation: the body's attitude model (body to reference frame).
        :param translation: the body reference point's path (default: at rest at the origin).
        :param earth_rate: True to rotate the reference frame with the Earth.
        :param latitude: phi, rad, in [-pi/2, pi/2]; sets ``w_ie = Omega_e (0, cos phi,
            sin phi)`` when ``earth_rate`` is True.
        :param gravity: g, m/s^2 (plumb-bob gravity ``(0, 0, -g)`` in the reference frame).
        :param lever_arm: the IMU's position from the body reference point, body frame, m,
            each within +-MAX_LEVER_ARM.
        :param mounting: q_m, the rotation from the IMU frame to the body frame, scalar first;
            its norm must be 1 within 1e-9 (it is then scaled to exactly 1).
        :param magnetic_field: the local field.
        """
        if not isinstance(rotation, ReferenceModel):
            raise ParameterError('rotation', rotation, 'a ReferenceModel')
        if not isinstance(translation, Translation):
            raise ParameterError('translation', translation, 'a Translation (see '
                                 'quat_ref_node.core.motion.translation)')
        if not isinstance(earth_rate, (bool, numpy.bool_)):
            raise ParameterError('earth_rate', earth_rate, 'true or false')
        if not isinstance(magnetic_field, MagneticField):
            raise ParameterError('magnetic_field', magnetic_field, 'a MagneticField')
        self.rotation = rotation
        self.translation = translation
        self.earth_rate = bool(earth_rate)
        self.latitude = LATITUDE.check(latitude)
        self.gravity = GRAVITY.check(gravity)
        self.lever_arm = checked_vector('lever_arm', lever_arm, -MAX_LEVER_ARM, MAX_LEVER_ARM,
                                        'm')
        self.mounting = _checked_mounting(mounting)
        self.magnetic_field = magnetic_field
        self._derive()

    def earth_rate_vector(self) -> Tuple[float, float, float]:
        """Return w_ie in the reference frame, rad/s: zero unless ``earth_rate``."""
        if not self.earth_rate:
            return (0.0, 0.0, 0.0)
        return (0.0, EARTH_ROTATION_RATE * math.cos(self.latitude),
                EARTH_ROTATION_RATE * math.sin(self.latitude))

    def base_frequencies(self) -> Tuple[float, ...]:
        """Return the merged base frequencies: the rotation model's, then the translation's."""
        return tuple(self.rotation.base_frequencies()) + self.translation.base

    def _derive(self) -> None:
        rotation_base = tuple(self.rotation.base_frequencies())
        base = self.base_frequencies()
        dimension = len(base)
        q = self.rotation.quaternion_series().embedded(0, dimension)
        norm = math.sqrt(math.fsum(c * c for c in self.mounting))
        mounting = tuple(c / norm for c in self.mounting)
        # The identity is skipped so that the series, and hence the values, are the model's.
        q_s = q if mounting == IDENTITY else q * QuaternionSeries(list(mounting), dimension)
        earth = self.earth_rate_vector()

        gyro = [2.0 * c for c in (q_s.conjugate() * q_s.derivative(base)).vector()]
        if self.earth_rate:
            gyro = [a + b for a, b in zip(gyro, _rotated_into(q_s, earth))]
        gravity_per_g = _rotated_into(q_s, (0.0, 0.0, 1.0))  # -C_s^T g_n / g
        field = _rotated_into(q_s, self.magnetic_field.reference_vector())

        position = [c.embedded(len(rotation_base), dimension) for c in self.translation.position]
        velocity = _derivative(position, base)
        imu_position = position
        if any(self.lever_arm):
            imu_position = [a + b for a, b in zip(position, _rotated_out_of(q, self.lever_arm))]
        imu_velocity = _derivative(imu_position, base)
        acceleration = _derivative(imu_velocity, base)
        if self.earth_rate:
            coriolis = _cross(earth, imu_velocity, dimension)
            centripetal = _cross(earth, _cross(earth, imu_position, dimension), dimension)
            acceleration = [a + 2.0 * b + c
                            for a, b, c in zip(acceleration, coriolis, centripetal)]
        kinematic = _rotated_into(q_s, acceleration)
        self._has_kinematic = any(c.terms for c in kinematic)

        columns = gyro + gravity_per_g + field + (kinematic if self._has_kinematic else [])
        self._signals = Harmonics.from_series(columns, base)
        body_rate = [2.0 * c for c in (q.conjugate() * q.derivative(base)).vector()]
        self._states = Harmonics.from_series(
            list(q.components) + list(q_s.components) + position + velocity
            + _rotated_into(q, velocity) + body_rate, base)

    def _forces(self, gravity_per_g: Array, kinematic: Array,
                divisor: Union[float, Array]) -> Array:
        """Return ``(g gravity_per_g + kinematic) / divisor``, the gravity part as the model."""
        force = (self.gravity / divisor) * gravity_per_g
        if self._has_kinematic:
            force = force + kinematic / divisor
        return force

    def _means(self, integrals: Array, lengths: Union[float, Array]) -> Dict[str, Array]:
        """Return the fields of :class:`NavigationMeans` from the signals' interval integrals."""
        kinematic = integrals[:, 9:12]
        return {'increments': numpy.ascontiguousarray(integrals[:, :3]),
                'delta_velocity': self._forces(integrals[:, 3:6], kinematic, 1.0),
                'mean_specific_force': self._forces(integrals[:, 3:6], kinematic, lengths),
                'mean_magnetic_field': integrals[:, 6:9] / lengths}

    def block(self, first: int, count: int, dt_ns: int) -> NavigationBlock:
        """
        Return the truth of ticks ``first .. first + count - 1``.

        :param first: the first tick index n (tick n covers ``[(n-1) dt, n dt]``).
        :param count: the number of ticks.
        :param dt_ns: the tick length, integer nanoseconds.
        """
        integrals = self._signals.interval_integrals(first, count, dt_ns)
        return NavigationBlock(**self._means(integrals, ns_to_seconds(dt_ns)),
                               **_state_columns(self._states.evaluate_ticks(first, count, dt_ns)))

    def sensor_harmonics(self) -> Tuple[Harmonics, Harmonics]:
        """Return the IMU's rate (rad/s) and specific force (m/s^2) as series, for filtering."""
        signals = self._signals

        def columns(coefficients: Array) -> Tuple[Array, Array]:
            return coefficients[:, :3], self._forces(coefficients[:, 3:6],
                                                     coefficients[:, 9:12], 1.0)
        (rate_cos, force_cos), (rate_sin, force_sin) = (
            columns(signals.cos_coefficients), columns(signals.sin_coefficients))
        return (Harmonics(signals.vectors, signals.base, rate_cos, rate_sin),
                Harmonics(signals.vectors, signals.base, force_cos, force_sin))

    def means_between(self, starts_ns: ArrayLike, ends_ns: ArrayLike,
                      dt_ns: int) -> NavigationMeans:
        """
        Return what the IMU integrates over any integer-ns intervals ``[a_n, b_n]``.

        Exact as :meth:`block`'s means
        (:meth:`~quat_ref_node.core.algebra.trig_series.Harmonics.integrals_between`): the
        intervals ``[(n-1) dt, n dt]`` give :meth:`block`'s values bit for bit, and each
        interval's values are the same whatever arrays it comes in.

        :param starts_ns: a, integer ns of model time, shape (N,), ``0 <= a``.
        :param ends_ns: b, integer ns, shape (N,), ``a < b < 2**62``.
        :param dt_ns: the tick length of the grid the intervals lie on or near, ns (>= 1).
        :raises ParameterError: naming the first bad interval or value.
        """
        starts, ends = checked_intervals(starts_ns, ends_ns)
        dt_ns = require_int('dt_ns', dt_ns, 1, None, 'ns')
        integrals = self._signals.integrals_between(starts, ends, dt_ns)
        return NavigationMeans(**self._means(integrals, ns_to_seconds(ends - starts)[:, None]))

    def truth_at_stamps(self, stamps_ns: ArrayLike, t0_ns: int, dt_ns: int) -> NavigationTruth:
        """
        Return the body's state at integer-ns stamps, model time ``stamps - t0``.

        Stamps on the tick grid ``t0 + n dt`` give what :meth:`block` gives at tick n, bit for
        bit; stamps between ticks are evaluated at their own integer-ns time (phases exact from
        the integers, no interpolation), as
        :meth:`~quat_ref_node.core.motion.models.ReferenceModel.quaternion_at_stamps` does.

        :param stamps_ns: the stamps, int64 ns, at or after ``t0_ns``.
        :param t0_ns: the stamp of model time 0, ns.
        :param dt_ns: the tick length, integer nanoseconds, >= 1.
        """
        dt_ns = require_int('dt_ns', dt_ns, 1, None, 'ns')
        offsets = numpy.asarray(stamps_ns, dtype=numpy.int64).reshape(-1) - int(t0_ns)
        ticks, remainders = numpy.divmod(offsets, dt_ns)
        on_grid = remainders == 0
        states = numpy.empty((len(offsets), 20))
        states[on_grid] = self._states.evaluate_half_ticks(2 * ticks[on_grid], dt_ns)
        states[~on_grid] = self._states.evaluate_ns(offsets[~on_grid])
        return NavigationTruth(**_state_columns(states))

    def imu_motion(self, states: NavigationTruth) -> Tuple[Array, Array]:
        """
        Return the IMU's position and velocity, reference frame, from the body's states.

        ``r_imu = r + C r_b`` and ``r_imu' = r' + C (w x r_b)``, w the body rate relative to
        the reference frame (body frame), r_b the lever arm. Any object with the fields of
        :class:`NavigationTruth` will do (a :class:`NavigationBlock` too).

        :param states: the body's states.
        :returns: ``(position m, velocity m/s)``, each (N, 3).
        """
        if not any(self.lever_arm):
            return states.position, states.velocity
        arm = numpy.broadcast_to(numpy.asarray(self.lever_arm), states.position.shape)
        return (states.position + rotate(states.body_quaternion, arm),
                states.velocity + rotate(states.body_quaternion,
                                         numpy.cross(states.body_angular_velocity, arm)))

    def imu_signals(self, t: ArrayLike) -> Tuple[Array, Array, Array]:
        """
        Return the instantaneous gyro rate, specific force and field at times ``t``, IMU frame.

        :param t: times, s.
        :returns: ``(w_is rad/s, f_s m/s^2, m_s T)``, each (N, 3).
        """
        values = self._signals.evaluate(numpy.atleast_1d(numpy.asarray(t, dtype=float)))
        return (values[:, :3], self._forces(values[:, 3:6], values[:, 9:12], 1.0),
                values[:, 6:9])

    def description(self) -> Dict[str, Any]:
        """Return every parameter as JSON-ready data; :meth:`from_description` rebuilds it."""
        return {
            'rotation': {'model': self.rotation.name, 'parameters': self.rotation.parameters(),
                         **({} if vibration_of(self.rotation) is None
                            else {'vibration': vibration_of(self.rotation)})},
            'translation': {'preset': self.translation.preset,
                            'parameters': self.translation.parameters()},
            'earth_rate': self.earth_rate,
            'latitude': self.latitude,
            'gravity': self.gravity,
            'lever_arm': list(self.lever_arm),
            'mounting': list(self.mounting),
            'magnetic_field': self.magnetic_field.parameters(),
        }

    @classmethod
    def from_description(cls, description: Mapping[str, Any]) -> 'NavigationMotion':
        """
        Rebuild a motion from :meth:`description`'s data (e.g. parsed back from JSON).

        :param description: the data; every key but ``rotation`` is optional (defaults).
        :raises ParameterError: naming the first bad or unknown entry.
        """
        keys = ('rotation', 'translation', 'earth_rate', 'latitude', 'gravity', 'lever_arm',
                'mounting', 'magnetic_field')
        if not isinstance(description, Mapping):
            raise ParameterError('navigation description', description, 'a mapping')
        for key in description:
            if key not in keys:
                raise ParameterError('navigation description', key, 'keys among '
                                     + ', '.join(keys))
        rotation = _entry(description.get('rotation'), 'rotation',
                          ('model', 'parameters', 'vibration'))
        translation = _entry(description.get('translation', {'preset': 'none'}), 'translation',
                             ('preset', 'parameters'))
        field = description.get('magnetic_field', {})
        if not isinstance(field, Mapping) or not set(field) <= set(MagneticField().parameters()):
            raise ParameterError('magnetic_field', field, 'a mapping of intensity, declination '
                                 'and inclination')
        options = {key: description[key] for key in keys[2:7] if key in description}
        return cls(vibrated(make_model(rotation['model'], rotation.get('parameters', {})),
                            rotation.get('vibration')),
                   make_translation(translation['preset'], translation.get('parameters', {})),
                   magnetic_field=MagneticField(**field), **options)


def _entry(entry: Any, name: str, keys: Tuple[str, ...]) -> Mapping[str, Any]:
    """Return ``entry``, checked: ``{keys[0]: a name, keys[1]: {parameters}}``, then options."""
    if not isinstance(entry, Mapping) or keys[0] not in entry or not set(entry) <= set(keys) \
            or not isinstance(entry.get(keys[1], {}), Mapping):
        raise ParameterError(name, entry, f'a mapping {{{quoted(keys[0])}: name, '
                             f'{quoted(keys[1])}: {{...}}}}')
    return entry


def _checked_mounting(mounting: Any) -> Tuple[float, float, float, float]:
    allowed = (f'a quaternion (w, x, y, z) of norm 1 within {MOUNTING_NORM_TOLERANCE!r}, '
               'IMU frame to body frame')
    if isinstance(mounting, (str, bytes, Mapping)) or not hasattr(mounting, '__len__') or \
            len(mounting) != 4:
        raise ParameterError('mounting', mounting, allowed)
    values = tuple(require_real(f'mounting[{i}]', v, -1.0 - MOUNTING_NORM_TOLERANCE,
                                1.0 + MOUNTING_NORM_TOLERANCE) for i, v in enumerate(mounting))
    if abs(math.sqrt(math.fsum(v * v for v in values)) - 1.0) > MOUNTING_NORM_TOLERANCE:
        raise ParameterError('mounting', mounting, allowed)
    return values  # type: ignore[return-value]
