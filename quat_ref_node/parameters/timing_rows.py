"""
The sensor's timing and faults as ROS parameters: ``timing.*`` and ``faults.*``.

Each field row ``timing.<field>`` is unset unless given, keeping the preset's value
(docs/timing.md); the values are checked by the timing itself, with the row's name. The
faults are one string array, ``faults.schedule``, a fault per string (docs/timing.md §9).
"""

from typing import Any, Mapping, Optional, Tuple, TYPE_CHECKING

from .spec import array_elements, ParameterSpec
from ..core.errors import MAX_SEED, ParameterError
from ..core.imu.timing_presets import TIMING_FIELDS, TIMING_MEANINGS, TIMING_PRESETS

if TYPE_CHECKING:
    from ..core.imu.faults import Faults
    from ..core.imu.sensor_timing import SensorTiming

PREFIX = 'timing.'
_TEXT_FIELDS = {'policy'}
_FLAG_FIELDS = {'burst_stamps_read_time'}


def _field_check(field: str) -> Any:
    # The type of a field's value; its range is the timing's (named with the row's name).
    def check(name: str, value: Any) -> Any:
        if field in _FLAG_FIELDS:
            ok = isinstance(value, bool)
        elif field in _TEXT_FIELDS:
            ok = isinstance(value, str)
        else:
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not ok:
            raise ParameterError(name, value, _rule(field))
        return value
    return check


def _rule(field: str) -> str:
    if field in _FLAG_FIELDS:
        return 'true or false'
    if field in _TEXT_FIELDS:
        return 'a string: ' + TIMING_MEANINGS[field].split(': ', 1)[1]
    return 'a number: ' + TIMING_MEANINGS[field]


TIMING_PARAMETERS: Tuple[ParameterSpec, ...] = (
    ParameterSpec('timing.preset', 'ideal', "The sensor's clock, the driver's stamps and its "
                  'delivery (docs/timing.md): ideal (each sample on its tick, stamped exactly, '
                  'handed over once: the default), or a driver to start from, its values '
                  'overridden by the timing.* given: mcu_uart, usb_fifo, arrival_stamps, '
                  'fifo_read_time_stamps.', choices=tuple(TIMING_PRESETS)),
    ParameterSpec('timing.seed', 0, 'Seed of every timing draw (jitter, drift, latency, drops, '
                  'duplicates): the same seed gives the same timing whatever the block size.',
                  0, MAX_SEED),
    *(ParameterSpec(PREFIX + field, None, f'Timing: {TIMING_MEANINGS[field]}; unset: the '
                    "timing.preset's value.", check=_field_check(field), rule=_rule(field))
      for field in TIMING_FIELDS),
)


#: The phrase of faults.schedule's value (the grammar of each string is the faults' own).
_SCHEDULE_RULE = ("a list of strings, one fault each, e.g. ['stuck gyro.x at 10 for 5', "
                  "'spike accel.z rate 0.5 value 20'] (docs/timing.md §9)")


def _schedule_check(name: str, value: Any) -> Any:
    elements = array_elements(value)
    if elements is None or not all(isinstance(item, str) for item in elements):
        raise ParameterError(name, value, _SCHEDULE_RULE)
    return elements


FAULT_PARAMETERS: Tuple[ParameterSpec, ...] = (
    ParameterSpec('faults.schedule', None, "The sensor's faults, acting on the measured values "
                  '(needs an error_model; custom with no terms faults an exact sensor): a '
                  "string per fault, 'KIND SENSOR.AXIS (at START_S | rate PER_S) [for "
                  "DURATION_S] [value VALUE]', KIND one of stuck, bias_step, saturation, "
                  'dead_zero, dead_nan, spike (docs/timing.md §9); unset: no faults.',
                  check=_schedule_check, rule=_SCHEDULE_RULE),
    ParameterSpec('faults.seed', 0, 'Seed of the drawn faults (their onsets and spike signs).',
                  0, MAX_SEED),
)


def fault_settings(checked: Mapping[str, Any]) -> Optional['Faults']:
    """
    Return the faults of checked parameter values, or None without any.

    :param checked: values by parameter name (``faults.schedule``, ``faults.seed``,
        ``error_model``).
    :raises ParameterError: naming ``faults.schedule[i]`` and the grammar, or
        ``faults.schedule`` with error_model none.
    """
    schedule = checked.get('faults.schedule')
    if not schedule:
        return None
    if checked.get('error_model', 'none') == 'none':
        raise ParameterError('faults.schedule', schedule, 'unset with error_model none: '
                             'faults act on the measured values; set error_model custom (no '
                             'terms: the exact values) to fault an otherwise exact sensor')
    from ..core.imu.faults import parse_faults  # its draws need scipy: only with faults
    return parse_faults(schedule, checked.get('faults.seed', 0))


def timing_settings(checked: Mapping[str, Any], dt_ns: int) -> Optional['SensorTiming']:
    """
    Return the sensor timing of checked parameter values, or None when it is ideal.

    :param checked: values by parameter name (``timing.preset``, ``timing.seed``, the fields
        given); a field absent or None keeps the preset's value.
    :param dt_ns: the tick length, ns.
    :raises ParameterError: naming ``timing.<field>``, its value and the allowed range.
    """
    preset = checked.get('timing.preset', 'ideal')
    overrides = {field: checked[PREFIX + field] for field in TIMING_FIELDS
                 if checked.get(PREFIX + field) is not None}
    if preset == 'ideal' and not overrides:
        return None  # the default: nothing of the timing (nor scipy's fit) is loaded
    from ..core.imu.sensor_timing import timing_of
    return timing_of(preset, dt_ns, overrides, checked.get('timing.seed', 0))
