"""
The IMU error terms: their shapes, units and meanings, their validation and their base class.

Every term is in SI units and continuous time (densities, never per-sample standard
deviations), per axis in the sensor frame. A vector term is a scalar (the same on every axis)
or 3 values; a matrix term is a scalar (every free element; the soft-iron matrix: s I) or 3
rows of 3. The gyro's increments are angles (rad), the accelerometer's velocities (m/s), the
magnetometer's tick integrals of the field (T s); ``Δt`` is the tick length.
:class:`SensorTerms` validates every term by its name's rule; the sensors' own terms are those
of :mod:`.sensor_specs`.
"""

from dataclasses import asdict, dataclass, fields, replace
import math
from typing import Any, Dict, Mapping, Tuple

import numpy

from .datasheet_units import ieee_bias_instability
from ..errors import ParameterError, quoted, REAL_TYPES, require_real

Vector = Tuple[float, float, float]
Matrix = Tuple[Vector, Vector, Vector]

ZERO_VECTOR: Vector = (0.0, 0.0, 0.0)
ZERO_MATRIX: Matrix = (ZERO_VECTOR, ZERO_VECTOR, ZERO_VECTOR)
IDENTITY: Matrix = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
#: Longest Gauss-Markov list, and widest bias-instability span (tau_max / tau_min).
MAX_MARKOV_PROCESSES = 16
MAX_TAU_RATIO = 1.0e12
MAX_TAU = 1.0e12
QUANTIZATION_MODES = ('none', 'delta', 'rate')
#: A magnetometer samples the field: its register rounds each sample, it integrates nothing.
MAG_QUANTIZATION_MODES = ('none', 'rate')


@dataclass(frozen=True)
class _Rule:
    """How one vector term is validated: its range and its unit per sensor."""

    minimum: float
    maximum: float
    gyro_unit: str
    accel_unit: str
    positive: bool = False  # strictly above the minimum (0)
    mag_unit: str = ''

    def unit(self, sensor: str) -> str:
        """
        Return the term's unit for a sensor.

        :param sensor: ``'gyro'``, ``'accel'`` or ``'mag'``.
        """
        return {'gyro': self.gyro_unit, 'accel': self.accel_unit}.get(sensor, self.mag_unit)


_VECTOR_RULES: Dict[str, _Rule] = {
    'noise_density': _Rule(0.0, 1.0e3, 'rad/s/sqrt(Hz)', 'm/s^2/sqrt(Hz)',
                           mag_unit='T/sqrt(Hz)'),
    'bias_instability': _Rule(0.0, 1.0e3, 'rad/s', 'm/s^2', mag_unit='T'),
    'bias_instability_tau_min': _Rule(0.0, MAX_TAU, 's', 's', positive=True, mag_unit='s'),
    'bias_instability_tau_max': _Rule(0.0, MAX_TAU, 's', 's', positive=True, mag_unit='s'),
    'random_walk': _Rule(0.0, 1.0e3, 'rad/s^2/sqrt(Hz)', 'm/s^3/sqrt(Hz)',
                         mag_unit='T/s/sqrt(Hz)'),
    'rate_ramp': _Rule(-1.0e3, 1.0e3, 'rad/s^2', 'm/s^3', mag_unit='T/s'),
    'bias': _Rule(-1.0e6, 1.0e6, 'rad/s', 'm/s^2'),
    'turn_on_bias_sigma': _Rule(0.0, 1.0e6, 'rad/s', 'm/s^2'),
    'hard_iron': _Rule(-1.0, 1.0, '', '', mag_unit='T'),
    'hard_iron_sigma': _Rule(0.0, 1.0, '', '', mag_unit='T'),
    'scale_factor': _Rule(-0.5, 0.5, '', ''),
    'scale_factor_sigma': _Rule(0.0, 0.5, '', ''),
    'range': _Rule(0.0, 1.0e9, 'rad/s (0 = unlimited)', 'm/s^2 (0 = unlimited)',
                   mag_unit='T (0 = unlimited)'),
    'quantum': _Rule(0.0, 1.0e3, 'rad (delta) or rad/s (rate)', 'm/s (delta) or m/s^2 (rate)',
                     mag_unit='T (rate)'),
}
_MATRIX_RULES: Dict[str, _Rule] = {
    'misalignment': _Rule(-0.5, 0.5, 'rad', 'rad'),
    'misalignment_sigma': _Rule(0.0, 0.5, 'rad', 'rad'),
    'g_sensitivity': _Rule(-1.0, 1.0, '(rad/s)/(m/s^2)', ''),
    'g_sensitivity_sigma': _Rule(0.0, 1.0, '(rad/s)/(m/s^2)', ''),
    'soft_iron': _Rule(-10.0, 10.0, '', ''),
    'soft_iron_sigma': _Rule(0.0, 0.5, '', ''),
}
_OFF_DIAGONAL = ('misalignment', 'misalignment_sigma')
#: Matrix terms whose scalar form is s I (a gain), not s in every element.
_SCALAR_ON_DIAGONAL = ('soft_iron',)
_MARKOV_RULES = {'sigma': _Rule(0.0, 1.0e6, 'rad/s', 'm/s^2', mag_unit='T'),
                 'tau': _Rule(0.0, MAX_TAU, 's', 's', positive=True, mag_unit='s')}


#: What each term means, for parameter descriptions and ``--help`` (units come from the rules).
TERM_MEANINGS: Dict[str, str] = {
    'noise_density': 'white noise density N',
    'bias_instability': 'bias instability: the flat floor F of the Allan deviation',
    'bias_instability_tau_min': 'start of the bias-instability floor',
    'bias_instability_tau_max': 'end of the bias-instability floor',
    'random_walk': 'random walk of the bias K',
    'markov': 'Gauss-Markov biases',
    'rate_ramp': 'bias ramp R from model time 0',
    'bias': 'fixed bias',
    'turn_on_bias_sigma': 'standard deviation of the turn-on bias (drawn once from the seed)',
    'scale_factor': 'scale-factor error (diagonal of T - I)',
    'scale_factor_sigma': 'standard deviation of a drawn scale-factor error',
    'misalignment': 'misalignment: off-diagonal part of T',
    'misalignment_sigma': 'standard deviation of drawn misalignments',
    'range': 'measurement range, symmetric',
    'quantization': 'quantization: none, delta (integrated counter with carry) or rate',
    'quantum': 'quantum (LSB)',
    'g_sensitivity': 'g-sensitivity G: the gyro senses G dv over a tick',
    'g_sensitivity_sigma': 'standard deviation of drawn g-sensitivity elements',
    'hard_iron': 'hard-iron offset h, added to the field',
    'hard_iron_sigma': 'standard deviation of the turn-on hard-iron offset (drawn once from '
                       'the seed)',
    'soft_iron': 'soft-iron matrix S (the field sensed is S B + h; a number s is s I)',
    'soft_iron_sigma': 'standard deviation of drawn soft-iron elements, added to S',
}


def term_shape(term: str) -> str:
    """
    Return how a term is given: ``'vector'``, ``'matrix'``, ``'markov'`` or ``'choice'``.

    :param term: a term name of :class:`SensorSpec`, :class:`GyroSpec` or :class:`MagSpec`.
    """
    if term in _VECTOR_RULES:
        return 'vector'
    if term in _MATRIX_RULES:
        return 'matrix'
    return 'markov' if term == 'markov' else 'choice'


def term_unit(sensor: str, term: str) -> str:
    """
    Return the unit of a term for a sensor (``''`` for dimensionless or text terms).

    :param sensor: ``'gyro'``, ``'accel'`` or ``'mag'``.
    :param term: the term name.
    """
    if term == 'markov':
        rule = _MARKOV_RULES['sigma']
    else:
        rule = _VECTOR_RULES.get(term) or _MATRIX_RULES.get(term)
    if rule is None:
        return ''
    return rule.unit(sensor)


def _allowed(rule: _Rule, sensor: str, what: str) -> str:
    unit = rule.unit(sensor)
    low = '(' if rule.positive else '['
    return f'{what} in {low}{rule.minimum!r}, {rule.maximum!r}]' + (f' {unit}' if unit else '')


def _real(name: str, value: object, rule: _Rule, allowed: str) -> float:
    try:
        number = require_real(name, value, rule.minimum, rule.maximum)
    except ParameterError:
        raise ParameterError(name, value, allowed) from None
    if rule.positive and number <= rule.minimum:
        raise ParameterError(name, value, allowed)
    return number


def _is_sequence(value: object) -> bool:
    return isinstance(value, (list, tuple, numpy.ndarray))


def _vector(name: str, value: object, rule: _Rule, sensor: str) -> Vector:
    allowed = _allowed(rule, sensor, 'a finite real number or a list of 3')
    if isinstance(value, REAL_TYPES) and not isinstance(value, bool):
        number = _real(name, value, rule, allowed)
        return (number, number, number)
    if not _is_sequence(value) or len(value) != 3 or numpy.ndim(value) != 1:
        raise ParameterError(name, value, allowed)
    x, y, z = (_real(name, element, rule, allowed) for element in value)
    return (x, y, z)


def vector_value(name: str, value: object, minimum: float, maximum: float,
                 unit: str) -> Vector:
    """
    Return a vector term validated as the sensors' are: a number (every axis) or 3 numbers.

    :param name: the parameter's name, in the message.
    :param value: the candidate value.
    :param minimum: the smallest allowed element.
    :param maximum: the largest allowed element.
    :param unit: the elements' unit, in the message.
    :raises ParameterError: naming the parameter, the value and the allowed range.
    """
    return _vector(name, value, _Rule(minimum, maximum, unit, unit, mag_unit=unit), 'gyro')


def _matrix(name: str, value: object, rule: _Rule, sensor: str, off_diagonal: bool,
            scalar_on_diagonal: bool = False) -> Matrix:
    shape = 'a 3x3 matrix with zero diagonal' if off_diagonal else 'a 3x3 matrix'
    scalar = 's I' if scalar_on_diagonal else 'every free element'
    allowed = _allowed(rule, sensor, f'a finite real number ({scalar}) or {shape}')
    if isinstance(value, REAL_TYPES) and not isinstance(value, bool):
        number = _real(name, value, rule, allowed)
        if scalar_on_diagonal:
            rows = [[number if i == j else 0.0 for j in range(3)] for i in range(3)]
        else:
            rows = [[0.0 if off_diagonal and i == j else number for j in range(3)]
                    for i in range(3)]
    elif (_is_sequence(value) and len(value) == 3
          and all(_is_sequence(row) and len(row) == 3 and numpy.ndim(row) == 1
                  for row in value)):
        rows = [[_real(name, element, rule, allowed) for element in row] for row in value]
    else:
        raise ParameterError(name, value, allowed)
    if off_diagonal and any(rows[i][i] != 0.0 for i in range(3)):
        raise ParameterError(name, value, allowed)
    return tuple(tuple(row) for row in rows)


@dataclass(frozen=True)
class MarkovProcess:
    """
    A first-order Gauss-Markov bias: stationary standard deviation and correlation time.

    :param sigma: stationary standard deviation sigma, rad/s (gyro) or m/s^2 (accel).
    :param tau: correlation time tau, s (> 0).
    """

    sigma: Vector
    tau: Vector


def _markov(name: str, value: object, sensor: str) -> Tuple[MarkovProcess, ...]:
    allowed = (f'a list of at most {MAX_MARKOV_PROCESSES} processes, each {{"sigma": ..., '
               '"tau": ...}} or a pair (sigma, tau)')
    if not isinstance(value, (list, tuple)) or len(value) > MAX_MARKOV_PROCESSES:
        raise ParameterError(name, value, allowed)
    processes = []
    for index, entry in enumerate(value):
        entry_name = f'{name}[{index}]'
        if isinstance(entry, MarkovProcess):
            entry = asdict(entry)
        elif isinstance(entry, (list, tuple)) and len(entry) == 2:
            entry = {'sigma': entry[0], 'tau': entry[1]}
        if not isinstance(entry, Mapping) or set(entry) != set(_MARKOV_RULES):
            raise ParameterError(entry_name, entry, allowed)
        processes.append(MarkovProcess(
            **{key: _vector(f'{entry_name}.{key}', entry[key], rule, sensor)
               for key, rule in _MARKOV_RULES.items()}))
    return tuple(processes)


def _as_lists(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_as_lists(element) for element in value]
    if isinstance(value, dict):
        return {key: _as_lists(element) for key, element in value.items()}
    return value


@dataclass(frozen=True)
class SensorTerms:
    """
    What every sensor's terms share: validation by name, overrides, JSON, the flicker sum.

    The fields are the subclasses' (:class:`SensorSpec` for the gyro and accelerometer,
    :class:`MagSpec` for the magnetometer); each is validated by its name's rule.
    """

    #: The sensor these terms belong to, in parameter names.
    sensor = 'sensor'
    #: The quantization modes the sensor's register may have.
    quantization_modes = QUANTIZATION_MODES

    def __post_init__(self) -> None:
        """Normalize scalars to vectors and matrices and validate every term."""
        sensor = self.sensor
        for spec_field in fields(self):
            name, value = spec_field.name, getattr(self, spec_field.name)
            dotted = f'{sensor}.{name}'
            if name in _VECTOR_RULES:
                value = _vector(dotted, value, _VECTOR_RULES[name], sensor)
            elif name in _MATRIX_RULES:
                value = _matrix(dotted, value, _MATRIX_RULES[name], sensor,
                                name in _OFF_DIAGONAL, name in _SCALAR_ON_DIAGONAL)
            elif name == 'markov':
                value = _markov(dotted, value, sensor)
            elif name == 'quantization' and value not in self.quantization_modes:
                raise ParameterError(dotted, value,
                                     'one of ' + ', '.join(self.quantization_modes))
            object.__setattr__(self, name, value)
        for axis, (low, high) in enumerate(zip(self.bias_instability_tau_min,
                                               self.bias_instability_tau_max)):
            if not low <= high <= low * MAX_TAU_RATIO:
                raise ParameterError(f'{sensor}.bias_instability_tau_max', high,
                                     f'a span from tau_min = {quoted(low)} s to at most '
                                     f'{MAX_TAU_RATIO:g} tau_min (axis {axis})')
        if self.quantization != 'none' and min(self.quantum) <= 0.0:
            raise ParameterError(f'{sensor}.quantum', self.quantum,
                                 f'a quantum > 0 on every axis with quantization '
                                 f'{quoted(self.quantization)}')

    @classmethod
    def term_names(cls) -> Tuple[str, ...]:
        """Return the names of the terms, as the parameters spell them."""
        return tuple(spec_field.name for spec_field in fields(cls))

    def with_terms(self, terms: Mapping[str, Any]) -> 'SensorTerms':
        """
        Return a copy with some terms replaced (each value validated).

        :param terms: term name to new value.
        :raises ParameterError: for an unknown term or an invalid value.
        """
        allowed = self.term_names()
        for name in terms:
            if name not in allowed:
                raise ParameterError(f'{self.sensor}.{name}', terms[name],
                                     f'a term of the {self.sensor}: ' + ', '.join(allowed))
        return replace(self, **terms)

    def as_dict(self) -> Dict[str, Any]:
        """Return the terms as JSON-ready values (lists, numbers, strings)."""
        data = asdict(self)
        for name, value in data.items():
            if isinstance(value, tuple):
                data[name] = _as_lists(value)
        return data

    def flicker_processes(self) -> Tuple[MarkovProcess, ...]:
        """
        Return the Gauss-Markov sum that models the bias instability (none when F = 0).

        M = round(log10(tau_max / tau_min)) + 1 processes with tau_k = tau_min 10**k and
        sigma_k**2 = B**2 ln(10) / pi, B = F / 0.6643: the flicker PSD B**2 / (2 pi f), decade
        by decade. With per-axis spans an axis with fewer decades gets sigma = 0 beyond them.
        """
        if not any(self.bias_instability):
            return ()
        decades = [round(math.log10(high / low)) + 1 for low, high in
                   zip(self.bias_instability_tau_min, self.bias_instability_tau_max)]
        scale = math.sqrt(math.log(10.0) / math.pi)
        return tuple(
            MarkovProcess(
                sigma=tuple(ieee_bias_instability(floor) * scale if k < count else 0.0
                            for floor, count in zip(self.bias_instability, decades)),
                tau=tuple(low * 10.0**k for low in self.bias_instability_tau_min))
            for k in range(max(decades)))
