"""
The sensors' band-limited front ends as ROS parameters: ``front_end.<sensor>.<field>``.

Every row is unset unless given; a sensor's front end is on when its ``output`` is set
(docs/front_end.md §7). The values' types are checked here, their ranges by the front end
itself, with the row's name.
"""

from typing import Any, Callable, Mapping, Optional, Tuple, TYPE_CHECKING

from .spec import array_elements, ParameterSpec
from ..core.errors import ParameterError

if TYPE_CHECKING:
    from ..core.imu.front_end_output import FrontEnds

PREFIX = 'front_end.'
#: The sensors, by their name in the rows.
SENSORS = ('gyro', 'accel')


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _text(choices: Tuple[str, ...]) -> Tuple[Callable[[Any], Any], str]:
    return (lambda value: value if value in choices else None), 'one of ' + ', '.join(choices)


def _numbers(value: Any) -> Any:
    elements = array_elements(value)
    if elements is None or not elements or not all(_number(item) for item in elements):
        return None
    return [float(item) for item in elements]


def _number_or_three(value: Any) -> Any:
    if _number(value):
        return float(value)
    elements = _numbers(value)
    return elements if elements is not None and len(elements) == 3 else None


def _integer(value: Any) -> Any:
    return value if isinstance(value, int) and not isinstance(value, bool) else None


def _real(value: Any) -> Any:
    return float(value) if _number(value) else None


#: The fields: (name, conversion returning None when the type is wrong, rule, meaning).
_FIELDS = (
    ('output', *_text(('integrating', 'sampled')), 'the output type: integrating (the mean of '
     'the filtered value over each sample, as dtheta, dv; navigation IMUs) or sampled (the '
     'filtered value at the sample instant; MEMS parts: it aliases); unset: no front end'),
    ('analog', *_text(('none', 'first_order', 'second_order', 'butterworth')),
     'the analog low pass; unset: none'),
    ('bandwidth_hz', _number_or_three, 'a number > 0 Hz, or three (x, y, z)',
     "the analog filter's -3 dB bandwidth (the second order's natural frequency), Hz"),
    ('order', _integer, 'an integer 1 .. 8', 'the Butterworth order; unset: 2'),
    ('damping', _real, 'a number > 0', "the second order's damping ratio; unset: 0.7071"),
    ('digital', *_text(('none', 'cic', 'fir')), 'the digital decimation filter at the internal '
     'rate: cic (decimating by the internal periods per tick) or fir; unset: none'),
    ('sample_rate_hz', _real, 'a number > 0, a whole multiple of 1 / dt',
     'the internal sample rate of the digital filter, Hz'),
    ('cic_order', _integer, 'an integer 1 .. 8', 'the CIC order; unset: 3'),
    ('fir_coefficients', _numbers, 'a list of numbers', "the FIR's taps at the internal rate"),
)


def _check(conversion: Callable[[Any], Any], rule: str) -> Callable[[str, Any], Any]:
    def check(name: str, value: Any) -> Any:
        converted = conversion(value)
        if converted is None:
            raise ParameterError(name, value, rule)
        return converted
    return check


FRONT_END_PARAMETERS: Tuple[ParameterSpec, ...] = tuple(
    ParameterSpec(f'{PREFIX}{sensor}.{field}', None,
                  f"{'Gyro' if sensor == 'gyro' else 'Accelerometer'} front end "
                  f'(docs/front_end.md): {meaning}.', check=_check(conversion, rule), rule=rule)
    for sensor in SENSORS for field, conversion, rule, meaning in _FIELDS)


def front_end_settings(checked: Mapping[str, Any], dt_ns: int) -> Optional['FrontEnds']:
    """
    Return the front ends of checked parameter values, or None when every row is unset.

    :param checked: values by parameter name; a row absent or None is unset.
    :param dt_ns: the tick length, ns (the internal rate must be a whole multiple of 1 / dt).
    :raises ParameterError: naming ``front_end.<sensor>.<field>``, its value and its range, or
        ``front_end.<sensor>.output`` with error_model none.
    """
    given = {sensor: {field: checked[f'{PREFIX}{sensor}.{field}'] for field, *_ in _FIELDS
                      if checked.get(f'{PREFIX}{sensor}.{field}') is not None}
             for sensor in SENSORS}
    if not any(given.values()):
        return None  # the default: nothing of the front end is loaded
    for sensor, values in given.items():
        if values and 'output' not in values:
            name = next(iter(values))
            raise ParameterError(f'{PREFIX}{sensor}.output', None, 'integrating or sampled, '
                                 f'to use {PREFIX}{sensor}.{name}: a front end is on when its '
                                 'output is set')
    sensor = next(s for s in SENSORS if given[s])
    output = given[sensor]['output']
    if checked.get('error_model', 'none') == 'none':
        raise ParameterError(f'{PREFIX}{sensor}.output', output, 'unset with error_model none: '
                             "the errors act on the front end's output; set error_model custom "
                             '(no terms: the exact values) to see the filtered values alone')
    from ..core.imu.front_end_output import FrontEnds
    try:
        front_ends = FrontEnds.from_description({s: v for s, v in given.items() if v})
        front_ends.check(dt_ns)
    except ParameterError as error:
        raise ParameterError(PREFIX + error.name, error.value, error.allowed) from None
    return front_ends
