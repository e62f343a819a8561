"""
The preset error models (consumer, tactical, navigation) with their sources, and models by name.

Each preset takes its figures from the datasheets of a named sensor class, those marked
*assumed* excepted (docs/sensor_errors.md, Presets); the temperature presets'
(:func:`temperature_preset`) figures are all assumed. :func:`error_model_spec` builds the model
a user names: none, custom terms, or a preset overridden, with a temperature.
"""

from typing import Any, Dict, Mapping, Optional, Tuple

from .datasheet_units import (angle_random_walk, deg_per_hour, deg_per_second, micro_g,
                              micro_tesla, milligauss, noise_density_of_rms, ppm,
                              STANDARD_GRAVITY, velocity_random_walk)
from .error_terms import Matrix
from .sensor_specs import AccelSpec, ErrorModelSpec, GyroSpec, MagSpec
from .temperature import TemperatureSpec
from ..errors import ParameterError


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

#: The temperature presets. Every figure is assumed, of the order consumer MEMS datasheets
#: quote (none was at hand to cite): power-on at 25 deg C, self-heating to 40 deg C.
TEMPERATURE_PRESETS: Dict[str, Dict[str, Any]] = {
    'mems_warm_up': {
        'profile': 'warm_up', 'reference': 25.0, 'start': 25.0, 'end': 40.0, 'tau': 300.0,
        'gyro_bias_k1': deg_per_second(0.015), 'gyro_bias_k2': deg_per_second(1.0e-4),
        'gyro_scale_k1': ppm(300.0), 'gyro_scale_k2': ppm(1.0),
        'accel_bias_k1': micro_g(200.0), 'accel_bias_k2': micro_g(2.0),
        'accel_scale_k1': ppm(100.0), 'accel_scale_k2': 0.0},
}
TEMPERATURE_PRESET_NAMES: Tuple[str, ...] = tuple(TEMPERATURE_PRESETS)


def temperature_preset(name: str) -> TemperatureSpec:
    """
    Return a temperature preset to start from (override fields with ``with_fields``).

    :param name: ``'mems_warm_up'``.
    :raises ParameterError: for an unknown preset.
    """
    if name not in TEMPERATURE_PRESETS:
        raise ParameterError('temperature.preset', name,
                             'one of ' + ', '.join(TEMPERATURE_PRESETS))
    return TemperatureSpec(**TEMPERATURE_PRESETS[name])


def temperature_of(given: Mapping[str, Any]) -> TemperatureSpec:
    """
    Return the temperature of named fields over an optional preset (``temperature.*``).

    :param given: field name to value (as in ``temperature.<field>``), and optionally
        ``preset``, the preset the fields override.
    :raises ParameterError: naming ``temperature.<field>`` for an unknown field, a bad value or
        an unknown preset.
    """
    fields = dict(given)
    name = fields.pop('preset', None)
    base = TemperatureSpec() if name is None else temperature_preset(name)
    return base.with_fields(fields)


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
                     mag: Optional[Mapping[str, Any]] = None,
                     temperature: Optional[TemperatureSpec] = None) -> ErrorModelSpec:
    """
    Return the model a user names: ``'none'``, ``'custom'`` terms, or a preset overridden.

    :param error_model: ``'none'``, ``'custom'`` or a preset name.
    :param seed: the seed of every draw.
    :param gyro: gyro terms to set (over the preset's, if any).
    :param accel: accelerometer terms to set.
    :param mag: magnetometer terms to set.
    :param temperature: the temperature, or None (off).
    :raises ParameterError: for an unknown name or term, an invalid value, or terms given with
        ``'none'``.
    """
    if error_model in PRESET_NAMES:
        base = preset(error_model, seed)
    else:
        base = ErrorModelSpec(error_model=error_model, seed=seed)
    if not gyro and not accel and not mag and temperature is None:
        return base
    if error_model == 'none':
        raise ParameterError('error_model', 'none',
                             "'custom' or a preset when error terms are set")
    return base.with_terms(gyro, accel, mag=mag, temperature=temperature)
