"""
The sensor-error terms as ROS parameters: ``gyro.<term>``, ``accel.<term>`` and ``mag.<term>``.

A ROS parameter holds a number, a string or a flat array, so a vector term is a number (every
axis) or [x, y, z], a matrix term a number (every free element) or its 9 elements row by row,
and the Gauss-Markov list two arrays gyro.markov.sigma and gyro.markov.tau (one value per
process, the same on every axis). Other parameters may share the mag. prefix (the field itself,
e.g. mag.intensity): only the term rows here are error terms. The IMU's temperature and its
coefficients are ``temperature.<field>`` (a field of
:class:`~quat_ref_node.core.imu.temperature.TemperatureSpec`), over ``temperature.preset``.
"""

from typing import Any, Callable, Dict, Mapping, Tuple

from .spec import array_elements, ParameterSpec
from ..core.errors import MAX_SEED, ParameterError
from ..core.imu.error_terms import MAX_MARKOV_PROCESSES, TERM_MEANINGS, term_shape, term_unit
from ..core.imu.presets import error_model_spec, temperature_of, TEMPERATURE_PRESET_NAMES
from ..core.imu.sensor_specs import AccelSpec, ERROR_MODELS, ErrorModelSpec, GyroSpec, MagSpec
from ..core.imu.temperature import FIELD_MEANINGS, MAX_HARMONICS, PROFILES

#: The sensors of the error model and their terms' classes.
ERROR_SENSORS = (('gyro', GyroSpec), ('accel', AccelSpec), ('mag', MagSpec))
MARKOV_KEYS = ('sigma', 'tau')
_SHAPE_RULES = {
    'vector': 'a number (every axis) or [x, y, z]',
    'matrix': 'a number (every free element) or 9 numbers, row by row',
    'markov': f'a number or a list of at most {MAX_MARKOV_PROCESSES}, one per process',
}


def _shape_rule(shape: str, term: str, modes: Tuple[str, ...]) -> str:
    # The soft-iron matrix reads a number as s I, the quantization word is one of its modes.
    if shape == 'choice':
        return 'one of ' + ', '.join(modes)
    if term == 'soft_iron':
        return 'a number s (s I) or 9 numbers, row by row'
    return _SHAPE_RULES[shape]


def _term_value(shape: str, rule: str, modes: Tuple[str, ...]) -> Callable[[str, Any], Any]:
    # The check of one term row: converts the ROS form to the error model's, which then
    # validates the values themselves (ranges, units) with the same parameter name.
    def convert(name: str, value: Any) -> Any:
        if shape == 'choice':
            if value not in modes:
                raise ParameterError(name, value, rule)
            return value
        elements = array_elements(value)
        if elements is None:
            if isinstance(value, (bool, str)):
                raise ParameterError(name, value, rule)
            # A number: validated by the error model; one Gauss-Markov process is a list of 1.
            return [value] if shape == 'markov' else value
        if shape == 'markov':
            if len(elements) > MAX_MARKOV_PROCESSES:
                raise ParameterError(name, value, rule)
            return elements
        if len(elements) == 1:
            return elements[0]
        if shape == 'vector' and len(elements) == 3:
            return elements
        if shape == 'matrix' and len(elements) == 9:
            return [elements[0:3], elements[3:6], elements[6:9]]
        if (shape == 'matrix' and len(elements) == 3
                and all(array_elements(row) for row in elements)):
            return [array_elements(row) for row in elements]  # nested lists, from YAML as is
        raise ParameterError(name, value, rule)
    return convert


def _error_term_rows() -> Tuple[ParameterSpec, ...]:
    unset = "unset: the error_model preset's value (off with custom)"
    rows = []
    for sensor, kind in ERROR_SENSORS:
        modes = kind.quantization_modes
        for term in kind.term_names():
            shape = term_shape(term)
            unit = term_unit(sensor, term)
            rule = _shape_rule(shape, term, modes)
            check = _term_value(shape, rule, modes)
            meaning = f'{sensor} error: {TERM_MEANINGS[term]}'
            if shape != 'markov':
                rows.append(ParameterSpec(
                    f'{sensor}.{term}', None, meaning + (f', {unit}' if unit else '')
                    + f'; {unset}.', check=check, rule=rule))
                continue
            sigma, tau = (f'{sensor}.markov.{key}' for key in MARKOV_KEYS)
            rows += [
                ParameterSpec(sigma, None, f'{meaning}: their stationary standard deviations, '
                              f'{unit}; as many as {tau}; {unset}.', check=check, rule=rule),
                ParameterSpec(tau, None, f'{meaning}: their correlation times, s; as many as '
                              f'{sigma}; {unset}.', check=check, rule=rule)]
    return tuple(rows)


def _number(name: str, value: Any) -> Any:
    # One number, validated by the temperature with the same name.
    if isinstance(value, (bool, str)) or array_elements(value) is not None:
        raise ParameterError(name, value, 'a number')
    return value


def _numbers(name: str, value: Any) -> Any:
    # The harmonics' lists: a number is a list of one.
    elements = array_elements(value)
    if elements is None and not isinstance(value, (bool, str)):
        return [value]
    if elements is None or len(elements) > MAX_HARMONICS:
        raise ParameterError(name, value, f'a number or a list of at most {MAX_HARMONICS}')
    return elements


def _temperature_rows() -> Tuple[ParameterSpec, ...]:
    unset = 'unset: the temperature.preset value (the default otherwise)'
    presets = ', '.join(TEMPERATURE_PRESET_NAMES)
    vector = _SHAPE_RULES['vector']
    rows = [ParameterSpec('temperature.preset', None, f'temperature preset to start from: '
                          f'{presets}; unset: none (every temperature coefficient 0); see '
                          'docs/sensor_errors.md, Temperature.',
                          check=_term_value('choice', 'one of ' + presets,
                                            TEMPERATURE_PRESET_NAMES),
                          rule='one of ' + presets)]
    for name, meaning in FIELD_MEANINGS.items():
        if name == 'profile':
            rule = 'one of ' + ', '.join(PROFILES)
            check = _term_value('choice', rule, PROFILES)
        elif name in ('amplitudes', 'frequencies', 'phases'):
            rule, check = f'a number or a list of at most {MAX_HARMONICS}', _numbers
        elif '_k' in name:
            rule, check = vector, _term_value('vector', vector, ())
        else:
            rule, check = 'a number', _number
        rows.append(ParameterSpec(f'temperature.{name}', None, f'IMU {meaning}; {unset}.',
                                  check=check, rule=rule))
    return tuple(rows)


#: The temperature rows (``temperature.preset``, ``temperature.profile``, ...).
TEMPERATURE_PARAMETERS = _temperature_rows()


def temperature_spec(values: Mapping[str, Any]) -> Any:
    """
    Return the temperature of checked values (``temperature.*``), or None when none is set.

    :param values: values by parameter name, None for unset.
    :raises ParameterError: naming the row of a bad value.
    """
    prefix = 'temperature.'
    given = {row.name[len(prefix):]: values.get(row.name) for row in TEMPERATURE_PARAMETERS
             if values.get(row.name) is not None}
    return temperature_of(given) if given else None


ERROR_PARAMETERS: Tuple[ParameterSpec, ...] = (
    ParameterSpec('error_model', 'none', 'Sensor errors on top of the exact truth: none (the '
                  'exact values), custom (only the gyro.*, accel.* and mag.* error terms '
                  'given), or a preset to start from (its terms overridden by those given); see '
                  'docs/sensor_errors.md.', choices=ERROR_MODELS),
    ParameterSpec('error_seed', 0, 'Seed of every sensor-error draw: the same seed gives the '
                  'same errors at every tick, whatever the block size or the machine.', 0,
                  MAX_SEED),
    *_error_term_rows(),
    *TEMPERATURE_PARAMETERS,
)
#: The names of the error-term rows (``gyro.noise_density``, ``mag.hard_iron``, ...).
ERROR_TERM_NAMES = frozenset(row.name for row in ERROR_PARAMETERS
                             if row.name not in ('error_model', 'error_seed'))


def error_spec(checked: Mapping[str, Any]) -> ErrorModelSpec:
    """
    Return the error model of checked parameter values (``error_model``, the seed, the terms).

    :param checked: values by parameter name, each converted by its row; a row absent takes its
        default (a term row: unset, as None); names that are not error rows are ignored.
    :raises ParameterError: naming the term, its value and the allowed range, or
        ``error_model`` when terms are given with ``none``.
    """
    values = {**{row.name: row.default for row in ERROR_PARAMETERS}, **checked}
    terms: Dict[str, Dict[str, Any]] = {}
    for sensor, _ in ERROR_SENSORS:
        prefix = f'{sensor}.'
        # mag.intensity, mag.declination and mag.inclination are the field, not error terms.
        given = {name[len(prefix):]: value for name, value in values.items()
                 if name.startswith(prefix) and name in ERROR_TERM_NAMES and value is not None}
        sigma, tau = (given.pop(f'markov.{key}', None) for key in MARKOV_KEYS)
        if sigma is None and tau is not None:
            raise ParameterError(f'{prefix}markov.sigma', sigma, f'as many values as '
                                 f'{prefix}markov.tau ({len(tau)})')
        if sigma is not None and (tau is None or len(tau) != len(sigma)):
            raise ParameterError(f'{prefix}markov.tau', tau, f'as many values as '
                                 f'{prefix}markov.sigma ({len(sigma)})')
        if sigma is not None:
            given['markov'] = list(zip(sigma, tau))
        terms[sensor] = given
    return error_model_spec(values['error_model'], values['error_seed'], gyro=terms['gyro'],
                            accel=terms['accel'], mag=terms['mag'],
                            temperature=temperature_spec(values))
