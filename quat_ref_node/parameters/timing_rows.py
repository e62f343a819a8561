"""
The sensor's timing as ROS parameters: ``timing.preset``, ``timing.seed`` and its fields.

Each field row ``timing.<field>`` is unset unless given, keeping the preset's value
(docs/timing.md); the values are checked by the timing itself, with the row's name.
"""

from typing import Any, Mapping, Optional, Tuple, TYPE_CHECKING

from .spec import ParameterSpec
from ..core.errors import MAX_SEED, ParameterError
from ..core.imu.timing_presets import TIMING_FIELDS, TIMING_MEANINGS, TIMING_PRESETS

if TYPE_CHECKING:
    from ..core.imu.timing import SensorTiming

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
    from ..core.imu.timing import timing_of
    return timing_of(preset, dt_ns, overrides, checked.get('timing.seed', 0))
