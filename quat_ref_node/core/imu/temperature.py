"""
The IMU's temperature: a profile over model time and the temperature coefficients of its errors.

The profile T(t) (constant, warm-up exponential, ramp clamped or not, or a trigonometric
series) is one for the whole IMU; the gyro's and the accelerometer's bias and scale factor
follow a polynomial of x = T - T_ref per axis,

    b(T) = b1 x + b2 x**2,    s(T) = s1 x + s2 x**2.

A tick n covers model time [(n - 1) dt, n dt] (integer ns, as the ramp's), and what a tick
sees is the tick mean of each polynomial: the exact tick integral of the bias, and the scale
factor's mean, which is exact when the rate is constant over the tick. The means of x and x**2
are closed forms for every profile (:meth:`TemperatureSpec.offsets`); docs/sensor_errors.md,
Temperature.
"""

from dataclasses import asdict, dataclass, fields
from functools import cached_property
import math
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy
from numpy.typing import NDArray

from .error_terms import Vector, vector_value, ZERO_VECTOR
from ..algebra.timebase import ns_to_seconds
from ..algebra.trig_series import Harmonics, TrigSeries
from ..errors import ParameterError, quoted, REAL_TYPES, require_real

Array = NDArray[numpy.float64]

#: The profiles, and the fields each one reads (the others must keep their defaults).
PROFILE_FIELDS: Dict[str, Tuple[str, ...]] = {
    'constant': ('start',),
    'warm_up': ('start', 'end', 'tau'),
    'ramp': ('start', 'rate', 'final'),
    'trig': ('mean', 'amplitudes', 'frequencies', 'phases'),
}
PROFILES = tuple(PROFILE_FIELDS)
#: Temperatures accepted, degrees Celsius (absolute zero to well beyond any IMU's rating).
MIN_TEMPERATURE = -273.15
MAX_TEMPERATURE = 1000.0
MAX_TAU = 1.0e12
MAX_RATE = 1.0e3
MAX_HARMONICS = 16
MAX_FREQUENCY = 1.0e6
MAX_PHASE = 1.0e6
#: The coefficient terms per sensor, their ranges and their units (gyro, accelerometer).
COEFFICIENT_TERMS: Dict[str, Tuple[float, str, str]] = {
    'bias_k1': (1.0e3, 'rad/s/K', 'm/s^2/K'),
    'bias_k2': (1.0e3, 'rad/s/K^2', 'm/s^2/K^2'),
    'scale_k1': (1.0, '1/K', '1/K'),
    'scale_k2': (1.0, '1/K^2', '1/K^2'),
}
TEMPERATURE_SENSORS = ('gyro', 'accel')


def _field_meanings() -> Dict[str, str]:
    meanings = {
        'profile': 'temperature profile: ' + ', '.join(PROFILES),
        'reference': 'reference temperature T_ref of the coefficients, deg C',
        'start': 'temperature at model time 0 (constant: throughout), deg C',
        'end': 'warm-up: the temperature approached, deg C',
        'tau': 'warm-up: time constant of the exponential, s',
        'rate': 'ramp: rate, K/s',
        'final': 'ramp: the temperature where it stops (unset: never), deg C',
        'mean': 'trig: the mean temperature, deg C',
        'amplitudes': 'trig: amplitude A_k of each harmonic, K',
        'frequencies': 'trig: frequency f_k of each harmonic, Hz',
        'phases': 'trig: phase phi_k of each harmonic, rad',
    }
    for index, sensor in enumerate(TEMPERATURE_SENSORS):
        for term, (_, *units) in COEFFICIENT_TERMS.items():
            kind = 'bias' if term.startswith('bias') else 'scale-factor error'
            power = 'x' if term.endswith('1') else 'x^2'
            meanings[f'{sensor}_{term}'] = (f'{sensor} {kind} coefficient of {power}, '
                                            f'x = T - T_ref, {units[index]}')
    return meanings


#: What each field means, for the parameter rows (units included).
FIELD_MEANINGS = _field_meanings()


@dataclass(frozen=True)
class TemperatureOffsets:
    """
    The offsets x = T - T_ref of a block's ticks, each (N,).

    :param mean: the tick mean of x, K.
    :param mean_square: the tick mean of x**2, K^2.
    :param at_end: x at each tick's end, K.
    :param reference: T_ref, deg C.
    """

    mean: Array
    mean_square: Array
    at_end: Array
    reference: float


def _tuple(name: str, value: object, low: float, high: float, unit: str) -> Tuple[float, ...]:
    allowed = f'a list of at most {MAX_HARMONICS} numbers in [{low!r}, {high!r}] {unit}'
    if isinstance(value, REAL_TYPES) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, (list, tuple, numpy.ndarray)) or len(value) > MAX_HARMONICS:
        raise ParameterError(name, value, allowed)
    try:
        return tuple(require_real(name, element, low, high, unit) for element in value)
    except ParameterError:
        raise ParameterError(name, value, allowed) from None


@dataclass(frozen=True)
class TemperatureSpec:
    """
    The IMU's temperature profile and its sensors' temperature coefficients; default off.

    Every field is the parameter ``temperature.<field>``. A profile reads only its own fields
    (:data:`PROFILE_FIELDS`); the others must keep their defaults.

    :param profile: ``'constant'``, ``'warm_up'`` (T_end + (T_start - T_end) exp(-t/tau)),
        ``'ramp'`` (T_start + rate t, held at ``final`` once reached, if given) or ``'trig'``
        (mean + sum_k A_k sin(2 pi f_k t + phi_k)).
    :param reference: T_ref, deg C.
    :param start: T at model time 0, deg C.
    :param end: the warm-up's asymptote, deg C.
    :param tau: the warm-up's time constant, s (> 0).
    :param rate: the ramp's rate, K/s.
    :param final: the ramp's last temperature, deg C, or None (it never stops).
    :param mean: the trig series' mean, deg C.
    :param amplitudes: A_k, K.
    :param frequencies: f_k, Hz (as many as the amplitudes).
    :param phases: phi_k, rad (as many as the amplitudes).
    :param gyro_bias_k1: b1 per axis, rad/s/K.
    :param gyro_bias_k2: b2 per axis, rad/s/K^2.
    :param gyro_scale_k1: s1 per axis, 1/K.
    :param gyro_scale_k2: s2 per axis, 1/K^2.
    :param accel_bias_k1: b1 per axis, m/s^2/K.
    :param accel_bias_k2: b2 per axis, m/s^2/K^2.
    :param accel_scale_k1: s1 per axis, 1/K.
    :param accel_scale_k2: s2 per axis, 1/K^2.
    """

    profile: str = 'constant'
    reference: float = 25.0
    start: float = 25.0
    end: float = 25.0
    tau: float = 600.0
    rate: float = 0.0
    final: Optional[float] = None
    mean: float = 25.0
    amplitudes: Tuple[float, ...] = ()
    frequencies: Tuple[float, ...] = ()
    phases: Tuple[float, ...] = ()
    gyro_bias_k1: Vector = ZERO_VECTOR
    gyro_bias_k2: Vector = ZERO_VECTOR
    gyro_scale_k1: Vector = ZERO_VECTOR
    gyro_scale_k2: Vector = ZERO_VECTOR
    accel_bias_k1: Vector = ZERO_VECTOR
    accel_bias_k2: Vector = ZERO_VECTOR
    accel_scale_k1: Vector = ZERO_VECTOR
    accel_scale_k2: Vector = ZERO_VECTOR

    def __post_init__(self) -> None:
        """Validate every field by its rule, and the fields against the profile."""
        if self.profile not in PROFILES:
            raise ParameterError('temperature.profile', self.profile,
                                 'one of ' + ', '.join(PROFILES))
        degrees = (MIN_TEMPERATURE, MAX_TEMPERATURE, 'deg C')
        scalars = {'reference': degrees, 'start': degrees, 'end': degrees, 'mean': degrees,
                   'rate': (-MAX_RATE, MAX_RATE, 'K/s')}
        for name, (low, high, unit) in scalars.items():
            object.__setattr__(self, name, require_real(f'temperature.{name}',
                                                        getattr(self, name), low, high, unit))
        allowed = f'a time constant in (0, {MAX_TAU:g}] s'
        try:
            tau = require_real('temperature.tau', self.tau, 0.0, MAX_TAU)
        except ParameterError:
            raise ParameterError('temperature.tau', self.tau, allowed) from None
        if tau <= 0.0:
            raise ParameterError('temperature.tau', self.tau, allowed)
        object.__setattr__(self, 'tau', tau)
        if self.final is not None:
            object.__setattr__(self, 'final', require_real('temperature.final', self.final,
                                                           *degrees))
        harmonics = {'amplitudes': (0.0, MAX_TEMPERATURE, 'K'),
                     'frequencies': (0.0, MAX_FREQUENCY, 'Hz'),
                     'phases': (-MAX_PHASE, MAX_PHASE, 'rad')}
        for name, (low, high, unit) in harmonics.items():
            object.__setattr__(self, name, _tuple(f'temperature.{name}', getattr(self, name),
                                                  low, high, unit))
        for name in ('frequencies', 'phases'):
            if len(getattr(self, name)) != len(self.amplitudes):
                raise ParameterError(f'temperature.{name}', getattr(self, name),
                                     f'as many values as temperature.amplitudes '
                                     f'({len(self.amplitudes)})')
        for sensor in TEMPERATURE_SENSORS:
            for term, (limit, *units) in COEFFICIENT_TERMS.items():
                name = f'{sensor}_{term}'
                object.__setattr__(self, name, vector_value(
                    f'temperature.{name}', getattr(self, name), -limit, limit,
                    units[TEMPERATURE_SENSORS.index(sensor)]))
        self._check_profile_fields()

    def _check_profile_fields(self) -> None:
        used = PROFILE_FIELDS[self.profile]
        defaults = {spec_field.name: spec_field.default for spec_field in fields(self)}
        for name in dict.fromkeys(name for names in PROFILE_FIELDS.values() for name in names):
            if name not in used and getattr(self, name) != defaults[name]:
                raise ParameterError(f'temperature.{name}', getattr(self, name),
                                     f'unset with profile {self.profile} (it reads '
                                     + ', '.join(f'temperature.{u}' for u in used) + ')')
        if self.profile == 'ramp' and self.final is not None and (
                (self.final - self.start) * self.rate < 0.0):
            raise ParameterError('temperature.final', self.final,
                                 f'a temperature the ramp reaches: from temperature.start = '
                                 f'{quoted(self.start)} at temperature.rate = '
                                 f'{quoted(self.rate)} K/s')

    def with_fields(self, changes: Mapping[str, Any]) -> 'TemperatureSpec':
        """
        Return a copy with some fields replaced (each validated), e.g. a preset overridden.

        A new profile starts from the defaults of every profile field but those given.

        :param changes: field name (as in ``temperature.<field>``) to new value.
        :raises ParameterError: for an unknown field or an invalid value.
        """
        data = self.as_dict()
        if changes.get('profile', self.profile) != self.profile:
            defaults = TemperatureSpec().as_dict()
            data.update({name: defaults[name] for names in PROFILE_FIELDS.values()
                         for name in names})
        data.update(changes)
        return self.from_dict(data)

    def is_on(self, sensor: str) -> bool:
        """
        Return True when a coefficient of ``sensor`` is nonzero.

        :param sensor: ``'gyro'`` or ``'accel'`` (the magnetometer has none).
        """
        return sensor in TEMPERATURE_SENSORS and any(
            any(getattr(self, f'{sensor}_{term}')) for term in COEFFICIENT_TERMS)

    def is_measured(self, accelerometer: bool) -> bool:
        """
        Return True when a run measures this temperature: a simulated sensor has a coefficient.

        Only a sensor's temperature stage computes the profile's tick means
        (``MeasuredBlock.temperature``), and the accelerometer's runs only with a force.

        :param accelerometer: the accelerometer is simulated (the ticks have a specific force).
        """
        return self.is_on('gyro') or (accelerometer and self.is_on('accel'))

    def coefficients(self, sensor: str) -> Dict[str, Vector]:
        """
        Return a sensor's coefficients by term (``bias_k1``, ...).

        :param sensor: ``'gyro'`` or ``'accel'``.
        """
        return {term: getattr(self, f'{sensor}_{term}') for term in COEFFICIENT_TERMS}

    def as_dict(self) -> Dict[str, Any]:
        """Return the fields as JSON-ready values (lists, numbers, strings, None)."""
        return {name: list(value) if isinstance(value, tuple) else value
                for name, value in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> 'TemperatureSpec':
        """
        Return the spec of :meth:`as_dict` (or of fewer fields: the others default).

        :param data: field name to value.
        :raises ParameterError: for an unknown field or an invalid value.
        """
        names = tuple(spec_field.name for spec_field in fields(cls))
        if not isinstance(data, Mapping):
            raise ParameterError('temperature', data, 'a mapping of temperature fields')
        for name in data:
            if name not in names:
                raise ParameterError(f'temperature.{name}', data[name],
                                     'a temperature field: ' + ', '.join(names))
        return cls(**data)

    def offsets(self, first: int, count: int, dt_ns: int) -> TemperatureOffsets:
        """
        Return the tick means of x and x**2, and x at each tick's end, x = T - T_ref.

        Tick n covers [(n - 1) dt, n dt] of model time; each value depends only on its tick.

        :param first: the first tick index n (>= 1).
        :param count: the number of ticks.
        :param dt_ns: the tick length, ns.
        """
        ticks = numpy.arange(first, first + count, dtype=numpy.int64)
        dt = ns_to_seconds(dt_ns)
        if self.profile == 'trig':
            mean, mean_square, at_end = self._trig(first, count, dt_ns, dt)
        elif self.profile == 'warm_up':
            mean, mean_square, at_end = self._warm_up(ticks, dt_ns, dt)
        elif self.profile == 'ramp' and self.rate != 0.0:
            mean, mean_square, at_end = self._ramp(ticks, dt_ns, dt)
        else:
            x = numpy.full(count, self.start - self.reference)
            mean, mean_square, at_end = x, x * x, x
        return TemperatureOffsets(mean=mean, mean_square=mean_square, at_end=at_end,
                                  reference=self.reference)

    def _warm_up(self, ticks: NDArray[numpy.int64], dt_ns: int,
                 dt: float) -> Tuple[Array, Array, Array]:
        # x = c + d e^(-t/tau); over [a, a + dt] the mean of e^(-k t/tau) is
        # e^(-k a/tau) (1 - e^(-k dt/tau)) / (k dt/tau), with expm1: no cancellation.
        c, d = self.end - self.reference, self.start - self.end
        starts = ns_to_seconds((ticks - 1) * dt_ns) / self.tau
        decay = numpy.exp(-starts)
        y = dt / self.tau
        one = decay * (-math.expm1(-y) / y)
        two = decay * decay * (-math.expm1(-2.0 * y) / (2.0 * y))
        end = c + d * numpy.exp(-ns_to_seconds(ticks * dt_ns) / self.tau)
        return c + d * one, c * c + (2.0 * c * d) * one + (d * d) * two, end

    def _ramp(self, ticks: NDArray[numpy.int64], dt_ns: int,
              dt: float) -> Tuple[Array, Array, Array]:
        # Linear in t until the ramp reaches `final` at t_c, then constant; a tick across t_c
        # is the length-weighted sum of its two parts (each a mean of a line: exact).
        x0, rate = self.start - self.reference, self.rate
        starts = ns_to_seconds((ticks - 1) * dt_ns)
        ends = ns_to_seconds(ticks * dt_ns)
        middles = ns_to_seconds((2 * ticks - 1) * dt_ns) * 0.5
        line_mean = x0 + rate * middles
        mean = line_mean
        mean_square = line_mean * line_mean + (rate * dt) ** 2 / 12.0
        end = x0 + rate * ends
        if self.final is None:
            return mean, mean_square, end
        xf = self.final - self.reference
        t_c = (self.final - self.start) / rate
        before = numpy.clip(t_c - starts, 0.0, dt)  # the tick's time on the line
        after = dt - before
        part_mean = x0 + rate * (starts + 0.5 * before)
        crossing = (before > 0.0) & (after > 0.0)
        mean = numpy.where(ends <= t_c, line_mean, numpy.where(
            crossing, (before * part_mean + after * xf) / dt, xf))
        mean_square = numpy.where(ends <= t_c, mean_square, numpy.where(
            crossing, (before * (part_mean * part_mean + (rate * before) ** 2 / 12.0)
                       + after * (xf * xf)) / dt, xf * xf))
        return mean, mean_square, numpy.where(ends <= t_c, end, xf)

    def _trig(self, first: int, count: int, dt_ns: int,
              dt: float) -> Tuple[Array, Array, Array]:
        # x and x**2 as exact trigonometric series over the base frequencies 2 pi f_k; their
        # exact tick integrals and tick-end values with phases from the integer times.
        harmonics = self.harmonics
        integrals = harmonics.interval_integrals(first, count, dt_ns)
        values = harmonics.evaluate_ticks(first, count, dt_ns)
        return integrals[:, 0] / dt, integrals[:, 1] / dt, values[:, 0]

    @cached_property
    def harmonics(self) -> Harmonics:
        """Return x = T - T_ref and x**2 of the trig profile as :class:`Harmonics` columns."""
        dimension = max(len(self.amplitudes), 1)
        x = TrigSeries.constant(self.mean - self.reference, dimension)
        for k, (amplitude, phase) in enumerate(zip(self.amplitudes, self.phases)):
            # A sin(w t + phi) = A cos(phi) sin(w t) + A sin(phi) cos(w t)
            x = (x + TrigSeries.sin(k, dimension) * (amplitude * math.cos(phase))
                 + TrigSeries.cos(k, dimension) * (amplitude * math.sin(phase)))
        base = [2.0 * math.pi * f for f in self.frequencies] or [0.0]
        return Harmonics.from_series([x, x * x], base)
