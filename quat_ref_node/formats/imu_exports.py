"""
The IMU error model in the units of the tools that consume it (``quat_ref export``).

Kalibr's ``imu.yaml``, OpenVINS's ``kalibr_imu_chain.yaml``, the VINS-Mono/VINS-Fusion IMU
keys, the ``sensor_msgs/Imu`` covariance that robot_localization and fuse read from each
message, and MATLAB ``gyroparams``/``accelparams`` values. Every conversion, every field's
unit and the reading chosen where a tool's convention is ambiguous are in docs/export.md.
Each file carries what its format has room for; a term it has no room for is named in a
comment with its value, never folded into another. No ROS: plain text from the error model.
"""

from dataclasses import dataclass
import math
from typing import Callable, Dict, List, Mapping, Sequence, Tuple

from ..core.algebra.timebase import ns_to_seconds
from ..core.errors import ParameterError
from ..core.imu.datasheet_units import FLICKER_FLOOR_FACTOR
from ..core.imu.error_terms import SensorTerms
from ..core.imu.sensor_specs import ErrorModelSpec, INERTIAL_SENSORS, SensorSpec
from ..core.imu.temperature import TemperatureSpec

#: Every export format, and the file name each takes in a folder (``--format all``).
FILE_NAMES = {'kalibr': 'imu.yaml', 'openvins': 'kalibr_imu_chain.yaml',
              'vins': 'vins_imu.yaml', 'robot_localization': 'imu_covariance.yaml',
              'matlab': 'imu_sensor.m'}
FORMATS: Tuple[str, ...] = tuple(FILE_NAMES)
#: The continuous-time keys of Kalibr and OpenVINS: (sensor, term) -> key.
KALIBR_KEYS = {('accel', 'noise_density'): 'accelerometer_noise_density',
               ('accel', 'random_walk'): 'accelerometer_random_walk',
               ('gyro', 'noise_density'): 'gyroscope_noise_density',
               ('gyro', 'random_walk'): 'gyroscope_random_walk'}
#: The VINS-Mono / VINS-Fusion keys: (sensor, term) -> key.
VINS_KEYS = {('accel', 'noise_density'): 'acc_n', ('gyro', 'noise_density'): 'gyr_n',
             ('accel', 'random_walk'): 'acc_w', ('gyro', 'random_walk'): 'gyr_w'}
#: Units of each carried term, per sensor.
UNITS = {('gyro', 'noise_density'): 'rad/s/sqrt(Hz)', ('gyro', 'random_walk'): 'rad/s^2/sqrt(Hz)',
         ('accel', 'noise_density'): 'm/s^2/sqrt(Hz)', ('accel', 'random_walk'): 'm/s^3/sqrt(Hz)'}
#: The terms the continuous-density formats (Kalibr, OpenVINS, VINS) carry, per sensor.
DENSITY_TERMS = {sensor: ('noise_density', 'random_walk') for sensor in INERTIAL_SENSORS}
#: Terms that are no error to export: the span of a bias instability goes with it.
_SPAN_TERMS = ('bias_instability_tau_min', 'bias_instability_tau_max')


@dataclass(frozen=True)
class ExportSource:
    """
    What an export is made of: the error model, its rate, the message covariance, the topic.

    :param spec: the error model.
    :param dt_ns: the tick length (1 / the IMU rate), ns.
    :param variances: the white-noise variance of each published value, per sensor and axis
        (``ImuErrorModel.covariance_diagonals()``: N**2 / dt plus the quantization's).
    :param topic: the IMU topic, as a bag names it.
    :param gravity: g, m/s^2 (for VINS's ``g_norm``).
    """

    spec: ErrorModelSpec
    dt_ns: int
    variances: Dict[str, Sequence[float]]
    topic: str
    gravity: float

    @property
    def dt(self) -> float:
        """Return the tick length, s."""
        return ns_to_seconds(self.dt_ns)

    @property
    def rate(self) -> float:
        """Return the IMU rate, Hz: 1 / dt."""
        return 1.0e9 / self.dt_ns


def white_noise_sigma(density: float, dt: float) -> float:
    """
    Return the per-sample standard deviation of white noise of density N: N / sqrt(dt).

    :param density: N, per sqrt(Hz) (continuous time).
    :param dt: the sample spacing, s.
    """
    return density / math.sqrt(dt)


def random_walk_step_sigma(density: float, dt: float) -> float:
    """
    Return the standard deviation of a random walk's step over dt: K sqrt(dt).

    :param density: K, per sqrt(Hz) (continuous time).
    :param dt: the sample spacing, s.
    """
    return density * math.sqrt(dt)


def _number(value: float) -> str:
    """
    Return a float as the shortest text that reads back to it, with a decimal point.

    YAML 1.1 (PyYAML, which Kalibr uses) reads ``2e-07`` as a string: ``2.0e-07`` is a float.
    """
    text = repr(float(value))
    mantissa, exponent = text.split('e') if 'e' in text else (text, None)
    if '.' not in mantissa:
        mantissa += '.0'
    return mantissa if exponent is None else f'{mantissa}e{exponent}'


def _largest(values: Sequence[float]) -> float:
    return max(float(value) for value in values)


def _set_terms(terms: SensorTerms) -> List[str]:
    """Return the names of the terms that are on (differ from off), in table order."""
    off = type(terms)()
    return [name for name in terms.term_names()
            if name not in _SPAN_TERMS and getattr(terms, name) != getattr(off, name)]


def _term_text(terms: SensorSpec, name: str) -> str:
    value = getattr(terms, name)
    if name == 'markov':
        return 'markov ' + ', '.join(f'(sigma {list(p.sigma)}, tau {list(p.tau)})'
                                     for p in value)
    if name == 'bias_instability':
        return (f'bias_instability F = {_axes_text(value)} (the Allan floor; IEEE B = F / '
                f'0.6643 = {_axes_text([v / FLICKER_FLOOR_FACTOR for v in value])}) over '
                f'{_axes_text(terms.bias_instability_tau_min)} .. '
                f'{_axes_text(terms.bias_instability_tau_max)} s')
    if isinstance(value, tuple) and value and isinstance(value[0], tuple):
        return f'{name} {[list(row) for row in value]}'
    if isinstance(value, tuple):
        return f'{name} {_axes_text(value)}'
    return f'{name} {value}'


def _axes_text(values: Sequence[float]) -> str:
    """Return one number for a term the same on every axis, else the three."""
    return _number(values[0]) if len(set(values)) == 1 else str([float(v) for v in values])


def _left_out(source: ExportSource, carried: Mapping[str, Sequence[str]],
              why: str) -> List[str]:
    """Return comment lines naming each set term a format does not carry, with its value."""
    lines = []
    for sensor in INERTIAL_SENSORS:
        terms = getattr(source.spec, sensor)
        missing = [name for name in _set_terms(terms) if name not in carried[sensor]]
        if missing:
            lines.append(f'not carried ({why}), {sensor}:')
            lines += [f'  {_term_text(terms, name)}' for name in missing]
    if _set_terms(source.spec.mag):
        lines.append('not carried: the magnetometer terms (mag.*; docs/sensor_errors.md)')
    if source.spec.temperature != TemperatureSpec():
        lines.append('not carried: the temperature and its coefficients (docs/temperature.md)')
    return lines


def _header(source: ExportSource, name: str) -> List[str]:
    from .. import __version__

    spec = source.spec
    return [f'quat_ref export {name}: the {spec.error_model} error model (seed {spec.seed}) '
            f'at dt = {source.dt:g} s ({source.rate:g} Hz), quat_ref_node {__version__}',
            'Units and conversions: docs/export.md of quat_ref_node.']


def _comments(lines: Sequence[str], mark: str = '#') -> str:
    return ''.join(f'{mark} {line}'.rstrip() + '\n' for line in lines)


def _scalar(source: ExportSource, sensor: str, term: str) -> Tuple[float, List[str]]:
    """Return a term's largest axis (the formats take one number per sensor), and notes."""
    values = getattr(getattr(source.spec, sensor), term)
    notes = []
    if len(set(values)) > 1:
        notes.append(f'{sensor}.{term} differs by axis, {list(values)}: the largest is '
                     'written')
    return _largest(values), notes


def _discrete_note(sensor: str, term: str, value: float, dt: float) -> str:
    """Return the per-sample equivalent of a continuous density, for the comment beside it."""
    if term == 'noise_density':
        return (f'{UNITS[sensor, term]}; per sample sigma = N / sqrt(dt) = '
                f'{white_noise_sigma(value, dt):.6g}')
    return (f'{UNITS[sensor, term]}; bias step per sample sigma = K sqrt(dt) = '
            f'{random_walk_step_sigma(value, dt):.6g}')


def _continuous_block(source: ExportSource, keys: Dict[Tuple[str, str], str],
                      indent: str) -> Tuple[List[str], List[str]]:
    """Return the YAML lines of the four continuous densities, and the notes they need."""
    lines, notes = [], []
    for (sensor, term), key in keys.items():
        value, more = _scalar(source, sensor, term)
        notes += more
        absent = '' if value else ' (the model has none: 0)'
        lines.append(f'{indent}{key}: {_number(value)}  # '
                     + _discrete_note(sensor, term, value, source.dt) + absent)
    return lines, notes


def _quantization_notes(source: ExportSource) -> List[str]:
    notes = []
    for sensor in INERTIAL_SENSORS:
        terms = getattr(source.spec, sensor)
        if terms.quantization != 'none':
            notes.append(f'{sensor}: {terms.quantization} quantization (quantum '
                         f'{_axes_text(terms.quantum)}) adds white noise that the densities above '
                         'leave out; the per-message variance (robot_localization export) '
                         'includes it')
    return notes


def kalibr(source: ExportSource) -> str:
    """
    Return Kalibr's ``imu.yaml``: continuous-time densities, the topic and the rate.

    :param source: the model and its rate.
    """
    lines, notes = _continuous_block(source, KALIBR_KEYS, '')
    comments = _header(source, 'kalibr') + [
        "Kalibr's IMU noise model: continuous-time densities (sigma_discrete = density * "
        'sqrt(update_rate) for the white noise, density / sqrt(update_rate) for the bias '
        'random walk step), the values of the model, not inflated.'] + notes
    comments += _quantization_notes(source) + _left_out(
        source, DENSITY_TERMS, 'Kalibr models white noise and a bias random walk only')
    return (_comments(comments) + '\n'.join(lines)
            + f'\nrostopic: {source.topic}\nupdate_rate: {_number(source.rate)}  # Hz\n')


def openvins(source: ExportSource) -> str:
    """
    Return OpenVINS's ``kalibr_imu_chain.yaml`` (OpenCV FileStorage YAML, imu0).

    :param source: the model and its rate.
    """
    lines, notes = _continuous_block(source, KALIBR_KEYS, '  ')
    comments = _header(source, 'openvins') + [
        'OpenVINS reads the Kalibr keys: continuous-time densities, the values of the model, '
        'not inflated. T_i_b: the IMU is the body; no IMU intrinsics are written (the '
        "model's scale factors and misalignments are drawn per seed: the description on "
        'quat_ref/imu_model has them).'] + notes
    comments += _quantization_notes(source) + _left_out(
        source, DENSITY_TERMS, 'OpenVINS models white noise and a bias random walk only')
    identity = '\n'.join(f'    - [{", ".join("1.0" if i == j else "0.0" for j in range(4))}]'
                         for i in range(4))
    return ('%YAML:1.0\n' + _comments(comments) + 'imu0:\n  T_i_b:\n' + identity + '\n'
            + '\n'.join(lines) + f'\n  model: kalibr\n  rostopic: {source.topic}\n'
            f'  time_offset: 0.0\n  update_rate: {_number(source.rate)}  # Hz\n')


def vins(source: ExportSource) -> str:
    """
    Return the VINS-Mono / VINS-Fusion IMU keys (OpenCV FileStorage YAML).

    :param source: the model and its rate.
    """
    lines, notes = _continuous_block(source, VINS_KEYS, '')
    comments = _header(source, 'vins') + [
        'VINS-Mono and VINS-Fusion: acc_n, gyr_n (white noise) and acc_w, gyr_w (bias random '
        'walk) are continuous-time densities. These are the raw values of the model; VINS '
        'configurations often inflate them several times to cover unmodelled effects.'] + notes
    comments += _quantization_notes(source) + _left_out(
        source, DENSITY_TERMS, 'VINS models white noise and a bias random walk only')
    return ('%YAML:1.0\n' + _comments(comments) + 'imu: 1\n'
            f'imu_topic: "{source.topic}"\n' + '\n'.join(lines)
            + f'\ng_norm: {_number(source.gravity)}  # m/s^2\n')


def _diagonal(values: Sequence[float]) -> str:
    return '[' + ', '.join(_number(values[i]) if i == j else '0.0'
                           for i in range(3) for j in range(3)) + ']'


def robot_localization(source: ExportSource) -> str:
    """
    Return the per-message covariance of ``sensor_msgs/Imu`` (robot_localization, fuse).

    :param source: the model, its rate and the message's variances.
    """
    sigmas = {sensor: [math.sqrt(v) for v in source.variances[sensor]]
              for sensor in INERTIAL_SENSORS}
    comments = _header(source, 'robot_localization') + [
        'robot_localization (imu0) and fuse (fuse_models Imu2D/Imu3D) read no noise density: '
        'they use the covariance each sensor_msgs/Imu message carries. These are those '
        'per-message (discrete) variances, row-major 3x3, at this rate only: sigma^2 = N^2 / '
        'dt = N^2 * rate, plus the quantization (delta q^2 / (6 dt^2), rate q_r^2 / 12). The '
        "virtual_gyro's imu/data_raw carries exactly these. Relay other IMUs with them set.",
        f'per-message sigma, gyro {[float(f"{s:.6g}") for s in sigmas["gyro"]]} rad/s, '
        f'accelerometer {[float(f"{s:.6g}") for s in sigmas["accel"]]} m/s^2.',
        'orientation_covariance[0] = -1: the message carries no orientation (sensor_msgs/Imu).']
    carried = {sensor: ('noise_density', 'quantization', 'quantum')
               for sensor in INERTIAL_SENSORS}
    comments += _left_out(source, carried,
                          'not a per-message variance: neither node estimates IMU biases or '
                          'sensor calibration')
    return (_comments(comments) + 'imu_message_covariance:\n'
            f'  angular_velocity_covariance: {_diagonal(source.variances["gyro"])}  '
            '# (rad/s)^2\n'
            f'  linear_acceleration_covariance: {_diagonal(source.variances["accel"])}  '
            '# (m/s^2)^2\n'
            '  orientation_covariance: [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n')


def _matlab_vector(values: Sequence[float]) -> str:
    return '[' + ' '.join(_number(value) for value in values) + ']'


def _matlab_sensor(source: ExportSource, sensor: str) -> Tuple[List[str], List[str], List[str]]:
    """Return one sensor's Name-Value lines, the terms carried and the notes."""
    terms = getattr(source.spec, sensor)
    unit = 'rad/s' if sensor == 'gyro' else 'm/s^2'
    pairs = [('NoiseDensity', _matlab_vector(terms.noise_density), f'({unit})/sqrt(Hz)'),
             ('RandomWalk', _matlab_vector(terms.random_walk), f'({unit})*sqrt(Hz)')]
    carried = ['noise_density', 'random_walk']
    notes = []
    if any(terms.bias_instability):
        pairs.append(('BiasInstability',
                      _matlab_vector([f / FLICKER_FLOOR_FACTOR for f in terms.bias_instability]),
                      f"{unit}, IEEE B = F / 0.6643; MATLAB's default BiasInstabilityCoefficients"
                      ' filter'))
        carried.append('bias_instability')
        notes.append(f"{sensor}: BiasInstability is the IEEE B; the Allan floor of MATLAB's "
                     'filtered noise depends on BiasInstabilityCoefficients and the sample '
                     f'rate, not on the span {_axes_text(terms.bias_instability_tau_min)} .. '
                     f'{_axes_text(terms.bias_instability_tau_max)} s of the model')
    elif len(terms.markov) == 1:
        # One Gauss-Markov process: MATLAB's filter b[n] = a b[n-1] + w[n], w of std
        # BiasInstability, is its sampled state when std = sigma sqrt(1 - a^2).
        process = terms.markov[0]
        if len(set(process.tau)) > 1:
            raise ParameterError(f'{sensor}.markov[0].tau', list(process.tau),
                                 'one correlation time on every axis for the MATLAB export '
                                 '(one filter per sensor)')
        decay = math.exp(-source.dt / process.tau[0])
        pairs += [('BiasInstability', _matlab_vector(
                       [s * math.sqrt(-math.expm1(-2.0 * source.dt / process.tau[0]))
                        for s in process.sigma]),
                   f'{unit}: sigma sqrt(1 - a^2), Gauss-Markov sigma {list(process.sigma)}, '
                   f'tau {process.tau[0]:g} s'),
                  ('BiasInstabilityCoefficients',
                   f"struct('Numerator', 1, 'Denominator', [1 {_number(-decay)}])",
                   f'a = exp(-dt / tau) = {decay:.6g}')]
        carried.append('markov')
    if any(terms.bias):
        pairs.append(('ConstantBias', _matlab_vector(terms.bias), unit))
        carried.append('bias')
    if any(terms.range):
        ranges = set(terms.range)
        pairs.append(('MeasurementRange', _number(max(ranges)), unit))
        carried.append('range')
        if len(ranges) > 1:
            notes.append(f'{sensor}.range differs by axis, {list(terms.range)}: the largest '
                         'is written')
    if terms.quantization == 'rate':
        pairs.append(('Resolution', _number(max(terms.quantum)), f'({unit})/LSB'))
        carried += ['quantization', 'quantum']
    lines = [f"    '{name}', {value}, ...  % {comment}" for name, value, comment in pairs]
    lines[-1] = lines[-1].replace(', ...  %', ');  %')
    return lines, carried, notes


def matlab(source: ExportSource) -> str:
    """
    Return a MATLAB script that builds ``imuSensor`` with ``gyroparams``/``accelparams``.

    :param source: the model and its rate.
    """
    script, notes, carried = [], [], {}
    for sensor, constructor in (('gyro', 'gyroparams'), ('accel', 'accelparams')):
        lines, carried[sensor], more = _matlab_sensor(source, sensor)
        notes += more
        script += [f'{sensor} = {constructor}( ...'] + lines
    left = _left_out(source, carried, 'imuSensor has no such property')
    comments = _header(source, 'matlab') + [
        'NoiseDensity is the IEEE 952 density N (per-sample white noise sigma = N sqrt(fs)); '
        "RandomWalk is K, MATLAB's (unit)*sqrt(Hz), the same unit as (unit)/s/sqrt(Hz). "
        'MATLAB releases with a NoiseType property: choose the setting whose simulated '
        'per-sample sigma is N sqrt(fs) (docs/export.md says how to check).'] + notes + left
    return (_comments(comments, '%') + f'fs = {_number(source.rate)};  % Hz\n'
            + '\n'.join(script)
            + "\nimu = imuSensor('accel-gyro', 'SampleRate', fs, 'Accelerometer', accel, "
              "'Gyroscope', gyro);\n")


#: The writer of each format.
WRITERS: Dict[str, Callable[[ExportSource], str]] = {
    'kalibr': kalibr, 'openvins': openvins, 'vins': vins,
    'robot_localization': robot_localization, 'matlab': matlab}


def export_text(name: str, source: ExportSource) -> str:
    """
    Return the text of one format.

    :param name: one of :data:`FORMATS`.
    :param source: the model and its rate.
    :raises ParameterError: for an unknown format.
    """
    if name not in WRITERS:
        raise ParameterError('--format', name, 'one of ' + ', '.join(FORMATS) + ', all')
    return WRITERS[name](source)
