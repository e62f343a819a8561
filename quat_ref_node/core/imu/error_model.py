"""
Realistic IMU errors on top of the exact truth, reproducible from a seed.

:class:`ImuErrorModel` turns each :class:`~quat_ref_node.core.motion.ticks.TickBlock`'s exact angle
increments Δθ and velocity increments Δv = f̄ Δt, and optionally the tick-mean magnetic field
B̄, into what a gyro, an accelerometer and a magnetometer report, carrying its state
(Gauss-Markov states, quantizer residuals, the next tick) from block to block, and returns
the measurement with the truth and the injected bias side by side (:class:`MeasuredBlock`).
The terms (:mod:`.error_terms`, :mod:`.sensor_specs`, :mod:`.presets`, :mod:`.temperature`),
the stages that apply them (:mod:`.stage_registry`) and the counter-based draws
(:mod:`.draws`) are described in docs/sensor_errors.md. Typical use::

    spec = preset('tactical', seed=7).with_terms(gyro={'noise_density': 1e-5})
    stream = ImuStream.of(reference, timebase, gravity, errors=ImuErrorModel(spec, timebase))
    for block in stream.blocks(1, count):
        block.measured ...

The stream (:mod:`.stream`) is the one place that applies the pipeline.
"""

from dataclasses import asdict, dataclass
import json
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple

import numpy
from numpy.typing import NDArray

from .band_limited_noise import has_filter, noise_variance
from .datasheet_units import (angle_random_walk, deg_per_hour, deg_per_second,
                              ieee_bias_instability, micro_g, micro_tesla, milligauss,
                              noise_density_of_rms, ppm, rate_random_walk, STANDARD_GRAVITY,
                              velocity_random_walk)
from .draws import GENERATOR_LAYOUT_VERSION
from .error_terms import MarkovProcess, SensorTerms, Vector
from .presets import (error_model_spec, preset, PRESET_NAMES, temperature_preset,
                      TEMPERATURE_PRESET_NAMES)
from .realised_constants import realise, Realised, RealisedMag, RealisedSensor
from .sensor_specs import (AccelSpec, ERROR_MODELS, ErrorModelSpec, GyroSpec, INERTIAL_SENSORS,
                           MagSpec, SENSORS, SensorSpec)
from .stage_protocol import ErrorBlock, ErrorStage, SensorSignal, StageContext
from .stage_registry import build_stages, DEFAULT_CHAIN, register_stage, STAGES
from .temperature import TemperatureSpec
from ..algebra.timebase import Timebase
from ..bounded_json import parse_description, QUOTED_PREFIX
from ..errors import ParameterError
from ..motion.ticks import TickBlock

Array = NDArray[numpy.float64]

FORMAT = 'quat_ref_node/imu_errors'
FORMAT_VERSION = 1
#: Longest description accepted, UTF-8 bytes (a real one is a few kB).
MAX_DESCRIPTION_BYTES = 64 * 1024
#: Deepest JSON nesting: description / model / sensor / markov list / process / vector.
MAX_DESCRIPTION_DEPTH = 6

__all__ = ['AccelSpec', 'DEFAULT_CHAIN', 'ERROR_MODELS', 'ErrorBlock', 'ErrorModelDescription',
           'ErrorModelSpec', 'ErrorStage', 'ErrorState', 'GyroSpec', 'ImuErrorModel', 'MagSpec',
           'MarkovProcess', 'MeasuredBlock', 'PRESET_NAMES', 'RealisedMag', 'RealisedSensor',
           'SENSORS', 'STAGES', 'STANDARD_GRAVITY', 'SensorSignal', 'SensorSpec', 'SensorTerms',
           'StageContext', 'TEMPERATURE_PRESET_NAMES', 'TemperatureSpec',
           'angle_random_walk', 'deg_per_hour', 'deg_per_second',
           'error_model_spec', 'ieee_bias_instability', 'micro_g', 'micro_tesla', 'milligauss',
           'noise_density_of_rms', 'ppm', 'preset', 'rate_random_walk', 'register_stage',
           'temperature_preset', 'velocity_random_walk', 'white_covariance']


@dataclass(frozen=True)
class ErrorState:
    """
    What the model carries from one block to the next.

    :param next_tick: the first tick of the next block.
    :param stage_states: each stage's state, in chain order.
    """

    next_tick: int
    stage_states: Tuple[Any, ...]


@dataclass(frozen=True)
class MeasuredBlock:
    """
    Ticks ``first ... first+count-1``: truth, measurement and injected bias, all (N, 3).

    The accelerometer's fields are None when the tick block has no specific force, the
    magnetometer's when the block came without a magnetic field.

    :param first: the first tick index n.
    :param stamps_ns: stamp of each tick's end, int64 ns.
    :param true_increments: exact angle increments Δθ, rad.
    :param true_rates: exact mean body rates Δθ / Δt, rad/s (the block's rates).
    :param measured_increments: the gyro's increments ỹ, rad.
    :param measured_rates: ỹ / Δt, rad/s (what the gyro publishes).
    :param gyro_bias_mean_rate: tick-mean gyro bias injected, rad/s (fixed, turn-on, ramp,
        Gauss-Markov, bias instability, rate random walk; not white noise, scale, misalignment
        or g-sensitivity).
    :param gyro_bias_rate_at_end: that bias at each tick's end stamp, rad/s.
    :param gyro_saturated: per axis, True where the range clamped the tick.
    :param true_velocity_increments: exact Δv = f̄ Δt, m/s.
    :param true_specific_force: exact mean specific force f̄, m/s^2 (the block's).
    :param measured_velocity_increments: the accelerometer's increments, m/s.
    :param measured_specific_force: those over Δt, m/s^2.
    :param accel_bias_mean_force: tick-mean accelerometer bias injected, m/s^2.
    :param accel_bias_force_at_end: that bias at each tick's end, m/s^2.
    :param accel_saturated: per axis, True where the range clamped the tick.
    :param true_magnetic_field: exact tick-mean field B̄ in the sensor frame, T (the input).
    :param measured_magnetic_field: the magnetometer's field, S B̄ + offset + noise, T.
    :param mag_bias_mean_field: tick-mean offset injected, T (hard iron, turn-on, ramp,
        Gauss-Markov, bias instability, random walk; not white noise or soft iron).
    :param mag_bias_field_at_end: that offset at each tick's end stamp, T.
    :param mag_saturated: per axis, True where the range clamped the tick.
    :param temperature: the tick-mean temperature, deg C, (N,), with a temperature stage on.
    :param gyro_temperature_scale: the tick-mean scale-factor error the temperature injected
        in the gyro, s̄_n per axis (its bias part is in ``gyro_bias_mean_rate``), or None.
    :param accel_temperature_scale: the same for the accelerometer, or None.
    """

    first: int
    stamps_ns: NDArray[numpy.int64]
    true_increments: Array
    true_rates: Array
    measured_increments: Array
    measured_rates: Array
    gyro_bias_mean_rate: Array
    gyro_bias_rate_at_end: Array
    gyro_saturated: NDArray[numpy.bool_]
    true_velocity_increments: Optional[Array]
    true_specific_force: Optional[Array]
    measured_velocity_increments: Optional[Array]
    measured_specific_force: Optional[Array]
    accel_bias_mean_force: Optional[Array]
    accel_bias_force_at_end: Optional[Array]
    accel_saturated: Optional[NDArray[numpy.bool_]]
    true_magnetic_field: Optional[Array] = None
    measured_magnetic_field: Optional[Array] = None
    mag_bias_mean_field: Optional[Array] = None
    mag_bias_field_at_end: Optional[Array] = None
    mag_saturated: Optional[NDArray[numpy.bool_]] = None
    temperature: Optional[Array] = None
    gyro_temperature_scale: Optional[Array] = None
    accel_temperature_scale: Optional[Array] = None

    @property
    def count(self) -> int:
        """Return the number of ticks."""
        return len(self.stamps_ns)


def white_covariance(spec: SensorTerms, dt: float) -> Vector:
    """
    Return the variance per axis of the white part of a published rate, force or field.

    N**2 / Δt, plus q**2 / (6 Δt**2) with ``delta`` quantization (the difference of two
    independent angle rounding errors) or q_r**2 / 12 with ``rate`` quantization; the
    diagonal of the Imu (or MagneticField) message's covariance.

    :param spec: the sensor's terms.
    :param dt: the tick length, s.
    """
    variances = []
    for density, quantum in zip(spec.noise_density, spec.quantum):
        variance = density * density / dt
        if spec.quantization == 'delta':
            variance += quantum * quantum / (6.0 * dt * dt)
        elif spec.quantization == 'rate':
            variance += quantum * quantum / 12.0
        variances.append(variance)
    return tuple(variances)


class ImuErrorModel:
    """
    The error pipeline of one IMU at one tick length.

    The constants (scale factors, misalignment, g-sensitivity, turn-on biases, initial
    Gauss-Markov states) are drawn from the seed at construction; blocks must then be applied
    in order from tick 1, each continuing the state the previous one returned. A tick's values
    are bit-identical whatever block computes it.
    """

    def __init__(self, spec: ErrorModelSpec, timebase: Timebase,
                 chain: Sequence[str] = DEFAULT_CHAIN, front_end: Any = None) -> None:
        """
        Draw the constants and build the stages.

        :param spec: the error terms and seed.
        :param timebase: the tick timing of the blocks to be applied.
        :param chain: stage names in order (keys of ``STAGES``); stages whose terms are off
            are left out, so the ``none`` model has no stage at all.
        :param front_end: the sensors' front ends (a
            :class:`~.front_end_output.FrontEnds`), or None: a sensor's white noise goes
            through its front end (docs/front_end.md §12).
        :raises ParameterError: for an unknown stage name, or a front end's internal rate the
            tick does not divide.
        """
        self.spec = spec
        self.timebase = timebase
        self.chain = tuple(chain)
        self.front_end = front_end
        if front_end is not None:
            front_end.check(timebase.dt_ns)
        self.realised: Dict[str, Realised] = {
            sensor: realise(getattr(spec, sensor), spec.seed) for sensor in SENSORS}
        self.stages = build_stages(self.chain, [
            StageContext(sensor=sensor, spec=getattr(spec, sensor),
                         realised=self.realised[sensor], seed=spec.seed, dt=timebase.dt,
                         dt_ns=timebase.dt_ns, temperature=spec.temperature,
                         front_end=getattr(front_end, sensor, None))
            for sensor in SENSORS])

    def with_front_end(self, front_end: Any) -> 'ImuErrorModel':
        """
        Return the same model with its white noise through the sensors' front ends.

        :param front_end: the front ends (a :class:`~.front_end_output.FrontEnds`).
        """
        return ImuErrorModel(self.spec, self.timebase, self.chain, front_end)

    def initial_state(self) -> ErrorState:
        """Return the state before tick 1."""
        return ErrorState(next_tick=1,
                          stage_states=tuple(stage.initial_state() for stage in self.stages))

    def apply(self, block: TickBlock, state: ErrorState,
              magnetic_field: Optional[Array] = None) -> Tuple[MeasuredBlock, ErrorState]:
        """
        Return the measurement of one block and the state to continue with.

        Without a field the magnetometer is not simulated: its fields are None and its state
        is left as it was.

        :param block: ticks that start at ``state.next_tick``.
        :param state: the state returned for the previous block (or :meth:`initial_state`).
        :param magnetic_field: the exact tick-mean field of each tick in the sensor frame,
            (N, 3) T, or None.
        :raises ParameterError: if the block does not continue the state, or the field is not
            (N, 3).
        """
        if block.first != state.next_tick:
            raise ParameterError('first tick', block.first,
                                 f'{state.next_tick}: blocks continue one another from tick 1')
        if magnetic_field is not None and numpy.shape(magnetic_field) != (block.count, 3):
            raise ParameterError('magnetic_field', numpy.shape(magnetic_field),
                                 f'an array of shape ({block.count}, 3): one field per tick of '
                                 'the block, T')
        dt = self.timebase.dt
        velocity = None if block.specific_force is None else block.specific_force * dt
        work = ErrorBlock(
            first=block.first, gyro=SensorSignal.exact(block.increments),
            accel=None if velocity is None else SensorSignal.exact(velocity),
            mag=None if magnetic_field is None else SensorSignal.exact(
                numpy.asarray(magnetic_field, dtype=numpy.float64) * dt))
        if block.count == 0:
            return self._measured(block, work, magnetic_field), state
        stage_states = []
        for stage, stage_state in zip(self.stages, state.stage_states):
            work, stage_state = stage.apply(work, stage_state)
            stage_states.append(stage_state)
        return (self._measured(block, work, magnetic_field),
                ErrorState(next_tick=block.first + block.count, stage_states=tuple(stage_states)))

    def _measured(self, block: TickBlock, work: ErrorBlock,
                  magnetic_field: Optional[Array]) -> MeasuredBlock:
        dt = self.timebase.dt
        gyro, accel, mag = work.gyro, work.accel, work.mag
        # An untouched measurement is the truth itself: publish the block's own values.
        rates = block.rates if gyro.measured is gyro.true else gyro.measured / dt
        optional_fields: Dict[str, Optional[Array]] = dict.fromkeys(
            ('true_velocity_increments', 'measured_velocity_increments',
             'measured_specific_force', 'accel_bias_mean_force', 'accel_bias_force_at_end',
             'accel_saturated'))
        if accel is not None:
            force = (block.specific_force if accel.measured is accel.true
                     else accel.measured / dt)
            optional_fields.update(
                true_velocity_increments=accel.true, measured_velocity_increments=accel.measured,
                measured_specific_force=force, accel_bias_mean_force=accel.bias / dt,
                accel_bias_force_at_end=accel.bias_at_end, accel_saturated=accel.saturated)
        if mag is not None:
            optional_fields.update(
                true_magnetic_field=magnetic_field,
                measured_magnetic_field=(magnetic_field if mag.measured is mag.true
                                         else mag.measured / dt),
                mag_bias_mean_field=mag.bias / dt, mag_bias_field_at_end=mag.bias_at_end,
                mag_saturated=mag.saturated)
        if work.temperature is not None:
            optional_fields.update(
                temperature=work.temperature.reference + work.temperature.mean,
                gyro_temperature_scale=gyro.temperature_scale,
                accel_temperature_scale=None if accel is None else accel.temperature_scale)
        return MeasuredBlock(
            first=block.first, stamps_ns=block.stamps_ns, true_increments=block.increments,
            true_rates=block.rates, measured_increments=gyro.measured, measured_rates=rates,
            gyro_bias_mean_rate=gyro.bias / dt, gyro_bias_rate_at_end=gyro.bias_at_end,
            gyro_saturated=gyro.saturated, true_specific_force=block.specific_force,
            **optional_fields)

    def covariance_diagonals(self) -> Dict[str, Vector]:
        """
        Return the white-noise variance diagonals of the published rate, force and field.

        Through a front end the white noise's part is its output's exact variance
        (:func:`~.band_limited_noise.noise_variance`) instead of N**2 / dt.
        """
        diagonals = {}
        for sensor in SENSORS:
            spec = getattr(self.spec, sensor)
            variances = white_covariance(spec, self.timebase.dt)
            front_end = getattr(self.front_end, sensor, None)
            if has_filter(front_end) and any(spec.noise_density):
                band = noise_variance(front_end, spec.noise_density, self.timebase.dt_ns)
                variances = tuple(v + (b - n * n / self.timebase.dt) for v, n, b in
                                  zip(variances, spec.noise_density, band))
            diagonals[sensor] = variances
        return diagonals

    def description(self) -> 'ErrorModelDescription':
        """Return the description from which the errors regenerate offline."""
        return ErrorModelDescription(spec=self.spec, dt_ns=self.timebase.dt_ns,
                                     realised=dict(self.realised))


def _realised_as_dict(realised: Realised) -> Dict[str, Any]:
    return json.loads(json.dumps(asdict(realised)))  # tuples become lists


@dataclass(frozen=True)
class ErrorModelDescription:
    """
    Everything needed to regenerate every injected error: terms, seed, layout, constants.

    :param spec: the terms and seed.
    :param dt_ns: the tick length, ns.
    :param realised: per sensor, the constants the seed drew (T, G, turn-on biases, S, beta_0).
    :param generator_layout: the version of the draws' layout.
    """

    spec: ErrorModelSpec
    dt_ns: int
    realised: Mapping[str, Realised]
    generator_layout: int = GENERATOR_LAYOUT_VERSION

    def build(self, t0_ns: int = 0) -> ImuErrorModel:
        """
        Return the described model.

        :param t0_ns: the stamp of tick 0, ns (stamps do not change the errors).
        """
        return ImuErrorModel(self.spec, Timebase(self.dt_ns, t0_ns))

    def to_json(self) -> str:
        """Return the description as one JSON object (floats round-trip exactly)."""
        return json.dumps({
            'format': FORMAT, 'format_version': FORMAT_VERSION,
            'generator_layout': self.generator_layout, 'dt_ns': self.dt_ns,
            'model': self.spec.as_dict(),
            'realised': {sensor: _realised_as_dict(self.realised[sensor])
                         for sensor in SENSORS}}, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> 'ErrorModelDescription':
        """
        Parse a description written by :meth:`to_json`; refuse anything else.

        The text is bounded in size and nesting before it is parsed; every term is validated;
        the constants are drawn again from the seed and must equal the recorded ones, so a
        description accepted here regenerates exactly the errors that were published. A
        description without the magnetometer (from before it existed) has it off.

        :param text: the JSON text.
        :raises ParameterError: if it is not a valid description.
        """
        data = parse_description(text, 'error model description', FORMAT, FORMAT_VERSION,
                                 MAX_DESCRIPTION_BYTES, MAX_DESCRIPTION_DEPTH)
        expected = {'format', 'format_version', 'generator_layout', 'dt_ns', 'model',
                    'realised'}
        if set(data) != expected:
            raise ParameterError('error model description', text[:QUOTED_PREFIX],
                                 'exactly the keys ' + ', '.join(sorted(expected)))
        layout = data['generator_layout']
        if isinstance(layout, bool) or layout != GENERATOR_LAYOUT_VERSION:
            raise ParameterError('generator_layout', layout,
                                 f'{GENERATOR_LAYOUT_VERSION} (the draws of this version)')
        spec = ErrorModelSpec.from_dict(data['model'])
        timebase = Timebase(data['dt_ns'])
        model = ImuErrorModel(spec, timebase)
        recorded = data['realised']
        sensors = SENSORS if 'mag' in data['model'] else INERTIAL_SENSORS
        for sensor in sensors:
            drawn = _realised_as_dict(model.realised[sensor])
            if (not isinstance(recorded, dict) or set(recorded) != set(sensors)
                    or recorded.get(sensor) != drawn):
                raise ParameterError('realised', str(recorded)[:QUOTED_PREFIX],
                                     f'the constants seed {spec.seed} draws for the {sensor} '
                                     f'with generator layout {GENERATOR_LAYOUT_VERSION}')
        return model.description()
