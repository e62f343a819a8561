"""
Parameters of the IMU error model: validated, frozen sensor specifications and the presets.

Every term is in SI units and continuous time (densities, never per-sample standard
deviations), per axis in the sensor frame. A vector term is a scalar (the same on every axis)
or 3 values; a matrix term is a scalar (every free element; the soft-iron matrix: s I) or 3
rows of 3. The gyro's increments are angles (rad), the accelerometer's velocities (m/s), the
magnetometer's tick integrals of the field (T s); ``Δt`` is the tick length.
"""

from dataclasses import asdict, dataclass, fields, replace
import math
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy

from ..errors import ParameterError, REAL_TYPES, require_real, require_seed

Vector = Tuple[float, float, float]
Matrix = Tuple[Vector, Vector, Vector]

ZERO_VECTOR: Vector = (0.0, 0.0, 0.0)
ZERO_MATRIX: Matrix = (ZERO_VECTOR, ZERO_VECTOR, ZERO_VECTOR)
IDENTITY: Matrix = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
#: Standard gravity, m/s^2, for datasheet figures in g.
STANDARD_GRAVITY = 9.80665
#: The IEEE 952 bias-instability coefficient B = F / sqrt(2 ln 2 / pi) of a flicker floor F.
FLICKER_FLOOR_FACTOR = math.sqrt(2.0 * math.log(2.0) / math.pi)
#: Longest Gauss-Markov list, and widest bias-instability span (tau_max / tau_min).
MAX_MARKOV_PROCESSES = 16
MAX_TAU_RATIO = 1.0e12
MAX_TAU = 1.0e12
QUANTIZATION_MODES = ('none', 'delta', 'rate')
#: A magnetometer samples the field: its register rounds each sample, it integrates nothing.
MAG_QUANTIZATION_MODES = ('none', 'rate')
#: The inertial sensors, then the magnetometer (whose input, the field, is optional).
INERTIAL_SENSORS = ('gyro', 'accel')
SENSORS = INERTIAL_SENSORS + ('mag',)


# Datasheet conversions to the model's SI units.

def deg_per_second(value: float) -> float:
    """
    Return °/s (or °/s/√Hz) as rad/s (rad/s/√Hz).

    :param value: the datasheet figure.
    """
    return value * math.pi / 180.0


def deg_per_hour(value: float) -> float:
    """
    Return °/h as rad/s (a bias instability or bias).

    :param value: the datasheet figure.
    """
    return value * math.pi / 648000.0


def angle_random_walk(deg_per_root_hour: float) -> float:
    """
    Return an angle random walk in °/√h as the noise density in rad/s/√Hz.

    :param deg_per_root_hour: the datasheet figure.
    """
    return deg_per_root_hour * math.pi / 180.0 / 60.0


def velocity_random_walk(m_per_s_per_root_hour: float) -> float:
    """
    Return a velocity random walk in m/s/√h as the noise density in m/s²/√Hz.

    :param m_per_s_per_root_hour: the datasheet figure.
    """
    return m_per_s_per_root_hour / 60.0


def rate_random_walk(deg_per_hour_per_root_hour: float) -> float:
    """
    Return a rate random walk in °/h/√h as K in rad/s²/√Hz.

    :param deg_per_hour_per_root_hour: the datasheet figure.
    """
    return deg_per_hour_per_root_hour * math.pi / 180.0 / 3600.0 / 60.0


def micro_g(value: float) -> float:
    """
    Return µg (or µg/√Hz) as m/s² (m/s²/√Hz).

    :param value: the datasheet figure.
    """
    return value * 1.0e-6 * STANDARD_GRAVITY


def ppm(value: float) -> float:
    """
    Return parts per million as a dimensionless factor.

    :param value: the datasheet figure.
    """
    return value * 1.0e-6


def micro_tesla(value: float) -> float:
    """
    Return µT (or µT/√Hz) as T (T/√Hz).

    :param value: the datasheet figure.
    """
    return value * 1.0e-6


def milligauss(value: float) -> float:
    """
    Return mgauss as T (1 gauss = 1e-4 T).

    :param value: the datasheet figure.
    """
    return value * 1.0e-7


def noise_density_of_rms(rms: float, rate: float) -> float:
    """
    Return the white noise density N of a datasheet RMS noise at a data rate: N = rms / √rate.

    The tick mean of white noise of density N over Δt = 1 / rate has the variance N² / Δt.

    :param rms: the RMS noise of one sample (T, or any unit).
    :param rate: the data rate at which it is quoted, Hz.
    """
    return rms / math.sqrt(rate)


def ieee_bias_instability(floor: float) -> float:
    """
    Return the IEEE 952 flicker coefficient B of an Allan-deviation floor F: B = F / 0.6643.

    :param floor: the flat minimum of the Allan deviation, F.
    """
    return floor / FLICKER_FLOOR_FACTOR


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
                                     f'a span from tau_min = {low!r} s to at most '
                                     f'{MAX_TAU_RATIO:g} tau_min (axis {axis})')
        if self.quantization != 'none' and min(self.quantum) <= 0.0:
            raise ParameterError(f'{sensor}.quantum', self.quantum,
                                 f'a quantum > 0 on every axis with quantization '
                                 f'{self.quantization!r}')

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


@dataclass(frozen=True)
class SensorSpec(SensorTerms):
    """
    The error terms of an inertial sensor (gyro or accelerometer); every term defaults to off.

    Units are those of the gyro, with the accelerometer's in brackets.

    :param noise_density: white noise density N, rad/s/√Hz (m/s²/√Hz).
    :param bias_instability: Allan-deviation floor F of the flicker bias, rad/s (m/s²).
    :param bias_instability_tau_min: start of the flat (flicker) span, s.
    :param bias_instability_tau_max: end of the flat span, s.
    :param random_walk: rate (acceleration) random walk K, rad/s²/√Hz (m/s³/√Hz).
    :param markov: Gauss-Markov biases (stationary sigma, correlation time tau).
    :param rate_ramp: bias ramp R, rad/s² (m/s³), from model time 0.
    :param bias: fixed bias b0, rad/s (m/s²).
    :param turn_on_bias_sigma: standard deviation of the turn-on bias, drawn once per seed.
    :param scale_factor: scale-factor error s, 1 (diagonal of T - I).
    :param scale_factor_sigma: standard deviation of a drawn scale-factor error, 1.
    :param misalignment: off-diagonal part M of T, rad.
    :param misalignment_sigma: standard deviation of drawn misalignments, rad.
    :param range: measurement range, rad/s (m/s²); 0 = unlimited.
    :param quantization: ``'none'``, ``'delta'`` (integrated counter with carry) or ``'rate'``
        (each sample rounded).
    :param quantum: LSB: rad (m/s) for ``delta``, rad/s (m/s²) for ``rate``.
    """

    noise_density: Vector = ZERO_VECTOR
    bias_instability: Vector = ZERO_VECTOR
    bias_instability_tau_min: Vector = (10.0, 10.0, 10.0)
    bias_instability_tau_max: Vector = (1.0e4, 1.0e4, 1.0e4)
    random_walk: Vector = ZERO_VECTOR
    markov: Tuple[MarkovProcess, ...] = ()
    rate_ramp: Vector = ZERO_VECTOR
    bias: Vector = ZERO_VECTOR
    turn_on_bias_sigma: Vector = ZERO_VECTOR
    scale_factor: Vector = ZERO_VECTOR
    scale_factor_sigma: Vector = ZERO_VECTOR
    misalignment: Matrix = ZERO_MATRIX
    misalignment_sigma: Matrix = ZERO_MATRIX
    range: Vector = ZERO_VECTOR  # noqa: A003 (the datasheet's word)
    quantization: str = 'none'
    quantum: Vector = ZERO_VECTOR


def _as_lists(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_as_lists(element) for element in value]
    if isinstance(value, dict):
        return {key: _as_lists(element) for key, element in value.items()}
    return value


@dataclass(frozen=True)
class GyroSpec(SensorSpec):
    """
    The gyro's error terms: those of :class:`SensorSpec` and the g-sensitivity.

    :param g_sensitivity: G, (rad/s)/(m/s²): the gyro senses G Δv over a tick.
    :param g_sensitivity_sigma: standard deviation of drawn G elements.
    """

    g_sensitivity: Matrix = ZERO_MATRIX
    g_sensitivity_sigma: Matrix = ZERO_MATRIX

    sensor = 'gyro'


@dataclass(frozen=True)
class AccelSpec(SensorSpec):
    """The accelerometer's error terms (those of :class:`SensorSpec`, in m/s units)."""

    sensor = 'accel'


@dataclass(frozen=True)
class MagSpec(SensorTerms):
    """
    The magnetometer's error terms: m = S B + h + drift + noise; every term defaults to off.

    The model works on the tick integral of the field, B̄ Δt (T s), so every random term is the
    exact integral of its process over the tick and the published field is its tick mean.

    :param noise_density: white noise density N, T/√Hz: the tick mean has variance N² / Δt.
    :param bias_instability: Allan-deviation floor F of a flicker drift of the offset, T.
    :param bias_instability_tau_min: start of the flat (flicker) span, s.
    :param bias_instability_tau_max: end of the flat span, s.
    :param random_walk: random walk of the offset K, T/s/√Hz.
    :param markov: Gauss-Markov drifts of the offset (stationary sigma in T, tau in s).
    :param rate_ramp: offset ramp R, T/s, from model time 0.
    :param hard_iron: fixed hard-iron offset h, T.
    :param hard_iron_sigma: standard deviation of the turn-on hard-iron offset, drawn once per
        seed and added to ``hard_iron``, T.
    :param soft_iron: soft-iron matrix S (identity: none); a number s is s I.
    :param soft_iron_sigma: standard deviation of drawn elements added to S (a number: every
        element).
    :param range: measurement range, T; 0 = unlimited.
    :param quantization: ``'none'`` or ``'rate'`` (each sample's field rounded to the quantum).
    :param quantum: LSB, T.
    """

    noise_density: Vector = ZERO_VECTOR
    bias_instability: Vector = ZERO_VECTOR
    bias_instability_tau_min: Vector = (10.0, 10.0, 10.0)
    bias_instability_tau_max: Vector = (1.0e4, 1.0e4, 1.0e4)
    random_walk: Vector = ZERO_VECTOR
    markov: Tuple[MarkovProcess, ...] = ()
    rate_ramp: Vector = ZERO_VECTOR
    hard_iron: Vector = ZERO_VECTOR
    hard_iron_sigma: Vector = ZERO_VECTOR
    soft_iron: Matrix = IDENTITY
    soft_iron_sigma: Matrix = ZERO_MATRIX
    range: Vector = ZERO_VECTOR  # noqa: A003 (the datasheet's word)
    quantization: str = 'none'
    quantum: Vector = ZERO_VECTOR

    sensor = 'mag'
    quantization_modes = MAG_QUANTIZATION_MODES


#: The terms' class of each sensor, in :data:`SENSORS` order.
SENSOR_SPECS = {'gyro': GyroSpec, 'accel': AccelSpec, 'mag': MagSpec}
#: Names of the error_model parameter: no errors, user terms, or a preset to start from.
ERROR_MODELS = ('none', 'custom', 'consumer', 'tactical', 'navigation')


@dataclass(frozen=True)
class ErrorModelSpec:
    """
    A whole IMU error model: every sensor's terms and the seed.

    :param error_model: where the terms came from: ``'none'`` (no errors: every term off),
        ``'custom'``, or the preset they started from; the terms themselves are authoritative.
    :param seed: the seed of every draw, an integer in [0, 2**63 - 1].
    :param gyro: the gyro's terms.
    :param accel: the accelerometer's terms.
    :param mag: the magnetometer's terms (applied to blocks that come with a field).
    """

    error_model: str = 'none'
    seed: int = 0
    gyro: GyroSpec = GyroSpec()
    accel: AccelSpec = AccelSpec()
    mag: MagSpec = MagSpec()

    def __post_init__(self) -> None:
        """Validate the name, the seed and the sensors' types."""
        if self.error_model not in ERROR_MODELS:
            raise ParameterError('error_model', self.error_model,
                                 'one of ' + ', '.join(ERROR_MODELS))
        object.__setattr__(self, 'seed', require_seed('seed', self.seed))
        for sensor, kind in SENSOR_SPECS.items():
            if not isinstance(getattr(self, sensor), kind):
                raise ParameterError(sensor, getattr(self, sensor), f'a {kind.__name__}')
        if self.error_model == 'none' and not self.is_ideal:
            raise ParameterError('error_model', 'none',
                                 "'custom' or a preset when error terms are set")

    @property
    def is_ideal(self) -> bool:
        """Return True when no term is on: the measurement is the exact truth."""
        return all(getattr(self, sensor) == kind() for sensor, kind in SENSOR_SPECS.items())

    def with_terms(self, gyro: Optional[Mapping[str, Any]] = None,
                   accel: Optional[Mapping[str, Any]] = None,
                   seed: Optional[int] = None,
                   mag: Optional[Mapping[str, Any]] = None) -> 'ErrorModelSpec':
        """
        Return a copy with some terms (and the seed) replaced, e.g. a preset overridden.

        :param gyro: gyro term name to new value.
        :param accel: accelerometer term name to new value.
        :param seed: a new seed, or None to keep it.
        :param mag: magnetometer term name to new value.
        :raises ParameterError: naming an unknown term or an invalid value.
        """
        name = 'custom' if self.error_model == 'none' else self.error_model
        return ErrorModelSpec(error_model=name, seed=self.seed if seed is None else seed,
                              gyro=self.gyro.with_terms(gyro or {}),
                              accel=self.accel.with_terms(accel or {}),
                              mag=self.mag.with_terms(mag or {}))

    def as_dict(self) -> Dict[str, Any]:
        """Return the model as JSON-ready values."""
        return {'error_model': self.error_model, 'seed': self.seed,
                **{sensor: getattr(self, sensor).as_dict() for sensor in SENSORS}}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> 'ErrorModelSpec':
        """
        Return the model written by :meth:`as_dict`, every name and value validated.

        A model without ``mag`` (written before the magnetometer existed) has it off.

        :param data: the mapping.
        :raises ParameterError: for a missing, unknown or invalid entry.
        """
        expected = ('error_model', 'seed') + SENSORS
        if (not isinstance(data, Mapping)
                or set(data) not in (set(expected), set(expected) - {'mag'})):
            raise ParameterError('error model', data, 'a mapping with exactly the keys '
                                 + ', '.join(expected) + ' (mag optional)')
        sensors = {}
        for sensor, kind in SENSOR_SPECS.items():
            terms = data.get(sensor, {})
            if not isinstance(terms, Mapping):
                raise ParameterError(sensor, terms, 'a mapping of term names to values')
            sensors[sensor] = kind().with_terms(terms)
        return cls(error_model=data['error_model'], seed=data['seed'], **sensors)


def _soft_iron_sigma(diagonal: float, off_diagonal: float) -> Matrix:
    """Return a soft-iron sigma matrix: one value on the diagonal, another off it."""
    return tuple(tuple(diagonal if i == j else off_diagonal for j in range(3))
                 for i in range(3))


def _presets() -> Dict[str, Tuple[Dict[str, Any], Dict[str, Any], Dict[str, Any]]]:
    """Return the preset terms (gyro, accel, mag) of each preset; see docs/sensor_errors.md."""
    g = STANDARD_GRAVITY
    return {
        # Bosch BMI088 class: 16-bit rate registers at +-2000 deg/s and +-24 g.
        'consumer': (
            {'noise_density': deg_per_second(0.014),
             'bias_instability': deg_per_hour(2.0),
             'bias_instability_tau_min': 10.0, 'bias_instability_tau_max': 1.0e4,
             'random_walk': 2.0e-7,  # assumed
             'turn_on_bias_sigma': deg_per_second(1.0),
             'scale_factor_sigma': 0.01, 'misalignment_sigma': 0.01,  # assumed ~1 %
             'range': deg_per_second(2000.0),
             'quantization': 'rate', 'quantum': deg_per_second(4000.0) / 2**16},
            {'noise_density': micro_g(175.0),
             'turn_on_bias_sigma': micro_g(20.0e3),
             'scale_factor_sigma': 0.01, 'misalignment_sigma': 0.01,  # assumed ~1 %
             'range': 24.0 * g,
             'quantization': 'rate', 'quantum': 48.0 * g / 2**16},  # assumed 16-bit
            # Bosch BMM150 class: +-1300 uT (x, y), +-2500 uT (z), ~0.3 uT resolution.
            {'noise_density': noise_density_of_rms(micro_tesla(0.3), 100.0),  # 0.3 uT RMS
             'hard_iron_sigma': micro_tesla(2.0),  # assumed, after calibration
             'soft_iron_sigma': _soft_iron_sigma(0.02, 0.01),  # assumed, a few %
             'range': (micro_tesla(1300.0), micro_tesla(1300.0), micro_tesla(2500.0)),
             'quantization': 'rate', 'quantum': micro_tesla(0.3)}),
        # Analog Devices ADIS16495-1 class: 32-bit delta-angle and delta-velocity registers.
        'tactical': (
            {'noise_density': angle_random_walk(0.09),
             'bias_instability': deg_per_hour(0.8),
             'bias_instability_tau_min': 10.0, 'bias_instability_tau_max': 1.0e4,
             'random_walk': 2.0e-8,  # assumed
             'misalignment_sigma': deg_per_second(0.05),  # 0.05 deg, as rad
             'range': deg_per_second(125.0),
             'quantization': 'delta', 'quantum': deg_per_second(720.0) / 2**31},
            {'noise_density': velocity_random_walk(0.008),  # assumed, datasheet class
             'bias_instability': micro_g(3.2),
             'bias_instability_tau_min': 10.0, 'bias_instability_tau_max': 1.0e4,
             'misalignment_sigma': deg_per_second(0.05),  # assumed as the gyro's
             'range': 8.0 * g,
             'quantization': 'delta', 'quantum': 100.0 / 2**31},  # assumed +-100 m/s
            # Analog Devices ADIS16488A class: +-2.5 gauss, 0.1 mgauss LSB.
            {'noise_density': noise_density_of_rms(micro_tesla(0.05), 100.0),  # assumed
             'hard_iron_sigma': micro_tesla(0.5),  # assumed
             'soft_iron_sigma': _soft_iron_sigma(0.005, 0.002),  # assumed
             'range': milligauss(2500.0),
             'quantization': 'rate', 'quantum': milligauss(0.1)}),
        # Honeywell HG9900 class: ring-laser gyros, delta registers.
        'navigation': (
            {'noise_density': angle_random_walk(0.002),
             'bias_instability': deg_per_hour(0.0035),
             'bias_instability_tau_min': 100.0, 'bias_instability_tau_max': 1.0e5,
             'scale_factor_sigma': ppm(5.0),
             'quantization': 'delta', 'quantum': 2.0**-33},  # assumed LSB, rad
            {'turn_on_bias_sigma': micro_g(25.0),
             'scale_factor_sigma': ppm(100.0),
             'quantization': 'delta', 'quantum': 0.3048 * 2.0**-27},  # assumed 2**-27 ft/s
            # Fluxgate class (e.g. Bartington Mag-03): tens of pT/sqrt(Hz), +-100 uT.
            {'noise_density': 2.0e-11,  # 20 pT/sqrt(Hz)
             'hard_iron_sigma': micro_tesla(0.05),  # assumed
             'soft_iron_sigma': _soft_iron_sigma(1.0e-3, 5.0e-4),  # assumed
             'range': micro_tesla(100.0),
             'quantization': 'rate', 'quantum': micro_tesla(200.0) / 2**24}),  # assumed 24-bit
    }


PRESET_NAMES: Tuple[str, ...] = tuple(_presets())


def preset(name: str, seed: int = 0) -> ErrorModelSpec:
    """
    Return a preset error model to start from (override terms with ``with_terms``).

    :param name: ``'consumer'``, ``'tactical'`` or ``'navigation'``.
    :param seed: the seed of every draw.
    :raises ParameterError: for an unknown preset.
    """
    presets = _presets()
    if name not in presets:
        raise ParameterError('error_model preset', name, 'one of ' + ', '.join(presets))
    gyro, accel, mag = presets[name]
    return ErrorModelSpec(error_model=name, seed=seed, gyro=GyroSpec(**gyro),
                          accel=AccelSpec(**accel), mag=MagSpec(**mag))


def error_model_spec(error_model: str = 'none', seed: int = 0,
                     gyro: Optional[Mapping[str, Any]] = None,
                     accel: Optional[Mapping[str, Any]] = None,
                     mag: Optional[Mapping[str, Any]] = None) -> ErrorModelSpec:
    """
    Return the model a user names: ``'none'``, ``'custom'`` terms, or a preset overridden.

    :param error_model: ``'none'``, ``'custom'`` or a preset name.
    :param seed: the seed of every draw.
    :param gyro: gyro terms to set (over the preset's, if any).
    :param accel: accelerometer terms to set.
    :param mag: magnetometer terms to set.
    :raises ParameterError: for an unknown name or term, an invalid value, or terms given with
        ``'none'``.
    """
    if error_model in PRESET_NAMES:
        base = preset(error_model, seed)
    else:
        base = ErrorModelSpec(error_model=error_model, seed=seed)
    if not gyro and not accel and not mag:
        return base
    if error_model == 'none':
        raise ParameterError('error_model', 'none',
                             "'custom' or a preset when error terms are set")
    return base.with_terms(gyro, accel, mag=mag)
