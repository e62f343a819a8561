"""
The error terms of each sensor (gyro, accelerometer, magnetometer) and of the whole IMU.

:class:`GyroSpec`, :class:`AccelSpec` and :class:`MagSpec` list a sensor's terms, each
validated by :class:`~.error_terms.SensorTerms`; :class:`ErrorModelSpec` joins them with the
seed and the IMU's temperature (:mod:`.temperature`) and reads and writes them as JSON-ready
values.
"""

from dataclasses import dataclass
from typing import Any, Dict, Mapping, Optional, Tuple

from .error_terms import (IDENTITY, MAG_QUANTIZATION_MODES, MarkovProcess, Matrix, SensorTerms,
                          Vector, ZERO_MATRIX, ZERO_VECTOR)
from .temperature import TemperatureSpec
from ..errors import ParameterError, require_seed

#: The inertial sensors, then the magnetometer (whose input, the field, is optional).
INERTIAL_SENSORS = ('gyro', 'accel')
SENSORS = INERTIAL_SENSORS + ('mag',)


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
    A whole IMU error model: every sensor's terms, the temperature and the seed.

    :param error_model: where the terms came from: ``'none'`` (no errors: every term off),
        ``'custom'``, or the preset they started from; the terms themselves are authoritative.
    :param seed: the seed of every draw, an integer in [0, 2**63 - 1].
    :param gyro: the gyro's terms.
    :param accel: the accelerometer's terms.
    :param mag: the magnetometer's terms (applied to blocks that come with a field).
    :param temperature: the temperature profile and the gyro's and accelerometer's
        temperature coefficients (default: off).
    """

    error_model: str = 'none'
    seed: int = 0
    gyro: GyroSpec = GyroSpec()
    accel: AccelSpec = AccelSpec()
    mag: MagSpec = MagSpec()
    temperature: TemperatureSpec = TemperatureSpec()

    def __post_init__(self) -> None:
        """Validate the name, the seed and the sensors' types."""
        if self.error_model not in ERROR_MODELS:
            raise ParameterError('error_model', self.error_model,
                                 'one of ' + ', '.join(ERROR_MODELS))
        object.__setattr__(self, 'seed', require_seed('seed', self.seed))
        for sensor, kind in SENSOR_SPECS.items():
            if not isinstance(getattr(self, sensor), kind):
                raise ParameterError(sensor, getattr(self, sensor), f'a {kind.__name__}')
        if not isinstance(self.temperature, TemperatureSpec):
            raise ParameterError('temperature', self.temperature, 'a TemperatureSpec')
        if self.error_model == 'none' and not self.is_ideal:
            raise ParameterError('error_model', 'none',
                                 "'custom' or a preset when error terms are set")

    @property
    def is_ideal(self) -> bool:
        """Return True when no term is on: the measurement is the exact truth."""
        return self.temperature == TemperatureSpec() and all(
            getattr(self, sensor) == kind() for sensor, kind in SENSOR_SPECS.items())

    def with_terms(self, gyro: Optional[Mapping[str, Any]] = None,
                   accel: Optional[Mapping[str, Any]] = None,
                   seed: Optional[int] = None,
                   mag: Optional[Mapping[str, Any]] = None,
                   temperature: Optional[TemperatureSpec] = None) -> 'ErrorModelSpec':
        """
        Return a copy with some terms (and the seed) replaced, e.g. a preset overridden.

        :param gyro: gyro term name to new value.
        :param accel: accelerometer term name to new value.
        :param seed: a new seed, or None to keep it.
        :param mag: magnetometer term name to new value.
        :param temperature: a new temperature, or None to keep it.
        :raises ParameterError: naming an unknown term or an invalid value.
        """
        name = 'custom' if self.error_model == 'none' else self.error_model
        return ErrorModelSpec(error_model=name, seed=self.seed if seed is None else seed,
                              gyro=self.gyro.with_terms(gyro or {}),
                              accel=self.accel.with_terms(accel or {}),
                              mag=self.mag.with_terms(mag or {}),
                              temperature=(self.temperature if temperature is None
                                           else temperature))

    def as_dict(self) -> Dict[str, Any]:
        """Return the model as JSON-ready values (the temperature only when it is set)."""
        data = {'error_model': self.error_model, 'seed': self.seed,
                **{sensor: getattr(self, sensor).as_dict() for sensor in SENSORS}}
        if self.temperature != TemperatureSpec():
            data['temperature'] = self.temperature.as_dict()
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> 'ErrorModelSpec':
        """
        Return the model written by :meth:`as_dict`, every name and value validated.

        A model without ``mag`` (written before the magnetometer existed) has it off, one
        without ``temperature`` has no temperature.

        :param data: the mapping.
        :raises ParameterError: for a missing, unknown or invalid entry.
        """
        expected = ('error_model', 'seed') + SENSORS
        if (not isinstance(data, Mapping)
                or set(data) - {'temperature'} not in (set(expected), set(expected) - {'mag'})):
            raise ParameterError('error model', data, 'a mapping with exactly the keys '
                                 + ', '.join(expected) + ' (mag and temperature optional)')
        sensors = {}
        for sensor, kind in SENSOR_SPECS.items():
            terms = data.get(sensor, {})
            if not isinstance(terms, Mapping):
                raise ParameterError(sensor, terms, 'a mapping of term names to values')
            sensors[sensor] = kind().with_terms(terms)
        return cls(error_model=data['error_model'], seed=data['seed'],
                   temperature=TemperatureSpec.from_dict(data.get('temperature', {})),
                   **sensors)
