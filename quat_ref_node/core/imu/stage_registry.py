"""
The stages of the IMU error pipeline by name: their factories, the default chain, building.

Deterministic stages (scale factor and misalignment, g-sensitivity, the magnetometer's soft
iron, fixed bias and hard iron, ramp, temperature) come first, then the random ones (Gauss-Markov
processes, the bias instability, rate random walk, white noise), then saturation and
quantization. A factory leaves its stage out when the sensor's terms are off;
:func:`register_stage` adds one.
"""

from typing import Dict, Optional, Sequence, Tuple

from .band_limited_noise import BandLimitedNoiseStage, has_filter
from .deterministic_stages import (FixedBiasStage, GSensitivityStage, HardIronStage,
                                   RateRampStage, ScaleMisalignmentStage, SoftIronStage,
                                   TemperatureStage)
from .draws import stream_number
from .error_terms import IDENTITY
from .random_stages import (gauss_markov_constants, IntegratedProcessStage,
                            random_walk_constants, WhiteNoiseStage)
from .readout_stages import DeltaQuantizerStage, RateQuantizerStage, SaturationStage
from .realised_constants import RealisedMag, RealisedSensor
from .sensor_specs import MagSpec, SensorSpec
from .stage_protocol import ErrorStage, StageContext, StageFactory
from ..errors import ParameterError


def _scale_misalignment(context: StageContext) -> Optional[ErrorStage]:
    realised = context.realised
    if not isinstance(realised, RealisedSensor) or (
            not any(realised.scale_factor) and not any(map(any, realised.misalignment))):
        return None
    return ScaleMisalignmentStage(context.sensor, realised.scale_factor, realised.misalignment)


def _g_sensitivity(context: StageContext) -> Optional[ErrorStage]:
    realised = context.realised
    if not isinstance(realised, RealisedSensor) or not any(map(any, realised.g_sensitivity)):
        return None
    return GSensitivityStage(context.sensor, realised.g_sensitivity)


def _soft_iron(context: StageContext) -> Optional[ErrorStage]:
    realised = context.realised
    if not isinstance(realised, RealisedMag) or realised.soft_iron == IDENTITY:
        return None
    return SoftIronStage(context.sensor, realised.soft_iron)


def _fixed_bias(context: StageContext) -> Optional[ErrorStage]:
    spec = context.spec
    if not isinstance(spec, SensorSpec):
        return None
    bias = tuple(b + t for b, t in zip(spec.bias, context.realised.turn_on_bias))
    return FixedBiasStage(context.sensor, bias, context.dt) if any(bias) else None


def _hard_iron(context: StageContext) -> Optional[ErrorStage]:
    spec = context.spec
    if not isinstance(spec, MagSpec):
        return None
    offset = tuple(h + t for h, t in zip(spec.hard_iron, context.realised.hard_iron_turn_on))
    return HardIronStage(context.sensor, offset, context.dt) if any(offset) else None


def _rate_ramp(context: StageContext) -> Optional[ErrorStage]:
    ramp = context.spec.rate_ramp
    return RateRampStage(context.sensor, ramp, context.dt) if any(ramp) else None


def _temperature(context: StageContext) -> Optional[ErrorStage]:
    temperature = context.temperature
    if temperature is None or not temperature.is_on(context.sensor):
        return None
    return TemperatureStage(context.sensor, temperature, context.dt, context.dt_ns)


def _markov(context: StageContext) -> Optional[ErrorStage]:
    spec, sensor = context.spec, context.sensor
    if not spec.markov:
        return None
    return IntegratedProcessStage('markov', sensor, context.seed, [
        (gauss_markov_constants(process.sigma, process.tau, context.dt),
         stream_number(sensor, 'markov', j), beta)
        for j, (process, beta) in enumerate(zip(spec.markov, context.realised.markov_initial))])


def _bias_instability(context: StageContext) -> Optional[ErrorStage]:
    sensor = context.sensor
    processes = context.spec.flicker_processes()
    if not processes:
        return None
    return IntegratedProcessStage('bias_instability', sensor, context.seed, [
        (gauss_markov_constants(process.sigma, process.tau, context.dt),
         stream_number(sensor, 'bias_instability', k), beta)
        for k, (process, beta) in enumerate(zip(processes,
                                                context.realised.bias_instability_initial))])


def _random_walk(context: StageContext) -> Optional[ErrorStage]:
    density = context.spec.random_walk
    if not any(density):
        return None
    return IntegratedProcessStage('random_walk', context.sensor, context.seed, [
        (random_walk_constants(density, context.dt),
         stream_number(context.sensor, 'random_walk'), (0.0, 0.0, 0.0))])


def _white_noise(context: StageContext) -> Optional[ErrorStage]:
    density = context.spec.noise_density
    if not any(density):
        return None
    if has_filter(context.front_end):
        return BandLimitedNoiseStage(context.sensor, context.seed, density, context.front_end,
                                     context.dt_ns)
    return WhiteNoiseStage(context.sensor, context.seed, density, context.dt)


def _saturation(context: StageContext) -> Optional[ErrorStage]:
    limits = context.spec.range
    return SaturationStage(context.sensor, limits, context.dt) if any(limits) else None


def _quantization(context: StageContext) -> Optional[ErrorStage]:
    spec = context.spec
    if spec.quantization == 'delta':
        return DeltaQuantizerStage(context.sensor, spec.quantum)
    if spec.quantization == 'rate':
        return RateQuantizerStage(context.sensor, spec.quantum, context.dt)
    return None


#: Stage factories by name; :func:`register_stage` adds more.
STAGES: Dict[str, StageFactory] = {
    'scale_misalignment': _scale_misalignment,
    'g_sensitivity': _g_sensitivity,
    'soft_iron': _soft_iron,
    'fixed_bias': _fixed_bias,
    'hard_iron': _hard_iron,
    'rate_ramp': _rate_ramp,
    'temperature': _temperature,
    'markov': _markov,
    'bias_instability': _bias_instability,
    'random_walk': _random_walk,
    'white_noise': _white_noise,
    'saturation': _saturation,
    'quantization': _quantization,
}
#: The order of the contract: deterministic, random, then saturation before quantization.
DEFAULT_CHAIN: Tuple[str, ...] = tuple(STAGES)


def register_stage(name: str, factory: StageFactory) -> None:
    """
    Register a stage factory under a new name, for use in a model's chain.

    :param name: the stage's name.
    :param factory: builds the stage of one sensor from its context, or returns None.
    :raises ParameterError: if the name is taken.
    """
    if name in STAGES:
        raise ParameterError('stage', name, 'a name not yet registered (registered: '
                             + ', '.join(STAGES) + ')')
    STAGES[name] = factory


def build_stages(chain: Sequence[str], contexts: Sequence[StageContext]
                 ) -> Tuple[ErrorStage, ...]:
    """
    Return the stages of ``chain`` for each sensor context, leaving out those that are off.

    The stages run per name in chain order, the gyro's, then the accelerometer's, then the
    magnetometer's.

    :param chain: stage names, keys of :data:`STAGES`.
    :param contexts: one context per sensor.
    :raises ParameterError: for an unknown stage name.
    """
    for name in chain:
        if name not in STAGES:
            raise ParameterError('stage', name, 'one of ' + ', '.join(STAGES))
    stages = []
    for name in chain:
        for context in contexts:
            stage = STAGES[name](context)
            if stage is not None:
                stages.append(stage)
    return tuple(stages)
