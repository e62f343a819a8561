"""
The angular vibration as ROS parameters: ``vibration.*`` (docs/vibration.md).

Unset (preset none, no tones, no rotor amplitudes, a zero PSD) the vibration is off and every
output is as without these rows. A ROS parameter holds a flat array, so the tones are
:data:`TONE_NUMBERS` numbers each and the rotor amplitudes three per harmonic.
"""

import math
from typing import Any, Dict, List, Mapping, Optional, Tuple

from .spec import array_elements, ParameterSpec
from ..core.errors import MAX_SEED, ParameterError
from ..core.motion.vibration import AngularVibration, Tone

#: Numbers per tone of vibration.tones: axis (0, 1, 2), amplitude rad, frequency Hz, phase rad.
TONE_NUMBERS = 4
#: The presets (docs/vibration.md §6): figures assumed, typical of a vibration table test.
PRESET_AMPLITUDE = 1.0e-3
PRESET_FREQUENCY = 10.0
#: The sculling preset's linear acceleration amplitude along reference y, m/s^2 (assumed).
SCULLING_ACCELERATION = 1.0
VIBRATION_PRESETS = ('none', 'coning', 'sculling')


def _numbers(name: str, rule: str, per: int) -> Any:
    def check(row: str, value: Any) -> Any:
        elements = array_elements(value)
        if elements is None or len(elements) % per or any(
                isinstance(v, (bool, str)) or not isinstance(v, (int, float)) for v in elements):
            raise ParameterError(row, value, rule)
        return [float(v) for v in elements]
    return check


_TONES_RULE = (f'{TONE_NUMBERS} numbers per tone: axis (0, 1, 2 for x, y, z), amplitude rad, '
               'frequency Hz, phase rad')
_ROTOR_RULE = '3 numbers per harmonic k = 1, 2, ...: the amplitudes about x, y, z, rad'

VIBRATION_PARAMETERS: Tuple[ParameterSpec, ...] = (
    ParameterSpec('vibration.preset', 'none', 'Angular vibration of the body (docs/vibration.md): '
                  'none; coning (1e-3 rad at 10 Hz about y and z in quadrature); sculling '
                  '(1e-3 rad at 10 Hz about x, with 1 m/s^2 along reference y in phase, as the '
                  'harmonics translation). The vibration.* rows add to it.',
                  choices=VIBRATION_PRESETS),
    ParameterSpec('vibration.tones', None, f'Vibration tones, {_TONES_RULE}; unset: none.',
                  check=_numbers('vibration.tones', _TONES_RULE, TONE_NUMBERS),
                  rule=_TONES_RULE),
    ParameterSpec('vibration.rotor_speed', 0.0, 'Rotor speed of the harmonic vibration, Hz.',
                  0.0, 1.0e4 / (2.0 * math.pi)),
    ParameterSpec('vibration.rotor_amplitudes', None, f'Rotor harmonics, {_ROTOR_RULE}; unset: '
                  'none.', check=_numbers('vibration.rotor_amplitudes', _ROTOR_RULE, 3),
                  rule=_ROTOR_RULE),
    ParameterSpec('vibration.psd', None, 'Random vibration: one-sided PSD of the angle about '
                  'x, y, z, rad^2/Hz, flat over vibration.band; unset: none.',
                  check=_numbers('vibration.psd', 'three numbers [Sx, Sy, Sz], rad^2/Hz', 3),
                  rule='three numbers [Sx, Sy, Sz], rad^2/Hz'),
    ParameterSpec('vibration.band', [1.0, 100.0], 'Random vibration: [f_low, f_high], Hz.',
                  check=_numbers('vibration.band', 'two numbers [f_low, f_high], Hz', 2),
                  rule='two numbers [f_low, f_high], Hz'),
    ParameterSpec('vibration.resolution', 1.0, "Random vibration: the tones' grid step, Hz "
                  '(the realization repeats after 1 / step).', 1.0e-6, 1.0e4 / (2.0 * math.pi)),
    ParameterSpec('vibration.seed', 0, 'Random vibration: the seed of its amplitudes and '
                  'phases.', 0, MAX_SEED),
)


def _preset(name: str) -> Tuple[List[Tone], Dict[str, Any]]:
    """Return the preset's tones and its translation rows."""
    if name == 'coning':
        return [Tone(1, PRESET_AMPLITUDE, PRESET_FREQUENCY, 0.0),
                Tone(2, PRESET_AMPLITUDE, PRESET_FREQUENCY, 0.5 * math.pi)], {}
    if name == 'sculling':
        # acceleration a sin(w t) along y: position -a / w^2 sin(w t), the harmonics preset
        w = 2.0 * math.pi * PRESET_FREQUENCY
        return [Tone(0, PRESET_AMPLITUDE, PRESET_FREQUENCY, 0.0)], {
            'translation': 'harmonics',
            'translation.terms': [w, 0.0, 0.0, 0.0, 0.0, -SCULLING_ACCELERATION / w ** 2, 0.0]}
    return [], {}


def vibration_settings(checked: Mapping[str, Any]
                       ) -> Tuple[Optional[AngularVibration], Dict[str, Any]]:
    """
    Return the vibration of checked values (None when off) and the rows its preset sets.

    :param checked: values by parameter name.
    :returns: ``(vibration, translation rows)``; the rows are the sculling preset's linear
        part, to be merged before the navigation motion is built.
    :raises ParameterError: naming the ``vibration.*`` row, or translation when the sculling
        preset meets another translation.
    """
    tones, translation = _preset(checked.get('vibration.preset', 'none'))
    numbers = checked.get('vibration.tones') or []
    for k in range(0, len(numbers), TONE_NUMBERS):
        axis, amplitude, frequency, phase = numbers[k:k + TONE_NUMBERS]
        if axis not in (0.0, 1.0, 2.0):
            raise ParameterError(f'vibration.tones[{k // TONE_NUMBERS}].axis', axis,
                                 '0, 1 or 2 (x, y, z)')
        tones.append(Tone(int(axis), amplitude, frequency, phase))
    rotor = checked.get('vibration.rotor_amplitudes') or []
    psd = checked.get('vibration.psd') or [0.0, 0.0, 0.0]
    if not tones and not any(rotor) and not any(psd):
        return None, {}
    if translation and checked.get('translation', 'none') != 'none':
        raise ParameterError('translation', checked['translation'], 'none with vibration.preset '
                             'sculling (its linear oscillation is the translation)')
    vibration = AngularVibration(
        tones, checked.get('vibration.rotor_speed', 0.0),
        [rotor[k:k + 3] for k in range(0, len(rotor), 3)], psd,
        checked.get('vibration.band', [1.0, 100.0]), checked.get('vibration.resolution', 1.0),
        checked.get('vibration.seed', 0))
    return vibration, translation
