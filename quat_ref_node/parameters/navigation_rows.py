"""
Navigation-grade rows (docs/model.md §15): Earth rate, translation, lever arm, mounting, field.

A ROS parameter holds a number or a flat array, so a vector is [x, y, z] and the harmonics
preset's terms are one flat array, :data:`TERM_NUMBERS` numbers per term.
"""

import math
from typing import Any, Callable, Tuple

from .spec import array_elements, frame_id_row, ParameterSpec
from ..core.errors import ParameterError
from ..core.motion.navigation import (DECLINATION, EARTH_ROTATION_RATE, FIELD_INTENSITY,
                                      INCLINATION, LATITUDE, MAX_LEVER_ARM)
from ..core.motion.translation import (checked_vector, MAX_DISTANCE, MAX_HARMONICS,
                                       PRESET_PARAMETERS, PRESETS)

#: The vector rows, name -> (meaning, low, high, unit, the elements).
VECTOR_ROWS = {
    'position_offset': ('Constant offset of the body reference point, reference frame (ENU), '
                        'added to the translation preset', -MAX_DISTANCE, MAX_DISTANCE, 'm',
                        '[x, y, z]'),
    'lever_arm': ("The IMU's position from the body reference point, body frame",
                  -MAX_LEVER_ARM, MAX_LEVER_ARM, 'm', '[x, y, z]'),
    'mounting_rpy': ('Mounting of the IMU in the body: the orientation of frame_id in '
                     'body_frame_id as fixed-axis roll, pitch, yaw (as tf2 setRPY, a URDF '
                     "joint's rpy or static_transform_publisher)", -2.0 * math.pi,
                     2.0 * math.pi, 'rad', '[roll, pitch, yaw]'),
}
#: Numbers per term of translation.terms: frequency, cos x, y, z, sin x, y, z.
TERM_NUMBERS = 7
#: The translation presets' parameters as rows ``translation.<name>`` (the preset's offset is
#: position_offset): name -> meaning, with the unit and range.
TRANSLATION_MEANINGS = {
    'radius': 'circle: radius R, m, in (0, 1e5]',
    'speed': 'circle: speed V along the circle, m/s, positive counterclockwise seen from '
             'above; |V| / R at most 1e4 rad/s',
    'half_length': 'figure_eight: half the extent along x (east), m, in [0, 1e5]',
    'half_width': 'figure_eight: half the extent along y (north), m, in [0, 1e5]',
    'frequency': 'figure_eight: w, rad/s, in [0, 5e3]; vibration: [wx, wy, wz], rad/s, each '
                 'in [0, 1e4]',
    'amplitude': 'vibration: [ax, ay, az], m, each in [0, 1e5]',
    'psd': 'random_vibration: one-sided acceleration PSD [Sx, Sy, Sz], (m/s^2)^2/Hz, each in '
           '[0, 1e4]',
    'band': 'random_vibration: [f_low, f_high] of the PSD, Hz',
    'resolution': "random_vibration: the tones' grid step, Hz (the period is 1 / step)",
    'seed': 'random_vibration: the seed of its amplitudes and phases',
    'terms': f'harmonics: {TERM_NUMBERS} numbers per term, frequency f (rad/s, in [0, 1e4]), '
             'then cos amplitudes x, y, z and sin amplitudes x, y, z (m), for '
             f'cos(f t) and sin(f t); at most {MAX_HARMONICS} terms',
}
#: The magnetic field rows (the only navigation rows under mag.; the mag.* error terms are the
#: error model's).
MAGNETIC_FIELD_ROWS = {'mag.intensity': FIELD_INTENSITY, 'mag.declination': DECLINATION,
                       'mag.inclination': INCLINATION}


def _vector_check(low: float, high: float, unit: str) -> Callable[[str, Any], Any]:
    def check(name: str, value: Any) -> Any:
        elements = array_elements(value)
        return list(checked_vector(name, value if elements is None else elements, low, high,
                                   unit))
    return check


def _numbers_check(rule: str) -> Callable[[str, Any], Any]:
    # A translation row: a number or an array, converted to a number or a list; the preset
    # checks the values and the shape it needs.
    def check(name: str, value: Any) -> Any:
        elements = array_elements(value)
        if elements is None:
            if isinstance(value, (bool, str)) or not isinstance(value, (int, float)):
                raise ParameterError(name, value, rule)
            return value
        if any(isinstance(v, (bool, str)) for v in elements):
            raise ParameterError(name, value, rule)
        return elements
    return check


def _preset_default(preset: str, name: str) -> Any:
    function = PRESETS[preset]
    names = PRESET_PARAMETERS[preset]
    return function.__defaults__[names.index(name) - (len(names) - len(function.__defaults__))]


def _as_text(value: Any) -> str:
    if isinstance(value, tuple):
        return repr(list(value)) if value else 'none'
    return repr(value)


def _scientific(value: float) -> str:
    # A constant as references print it: 8 significant digits, the exponent unpadded (e-5).
    mantissa, exponent = f'{value:.7e}'.split('e')
    return f'{mantissa}e{int(exponent)}'


def _translation_rows() -> Tuple[ParameterSpec, ...]:
    rows = []
    for name, meaning in TRANSLATION_MEANINGS.items():
        presets = [preset for preset, names in PRESET_PARAMETERS.items() if name in names]
        defaults = [f'{preset} {_as_text(_preset_default(preset, name))}' for preset in presets]
        rule = 'a number or an array of numbers (' + meaning.split(':')[0] + ')'
        rows.append(ParameterSpec(
            f'translation.{name}', None, f'Translation preset parameter, {meaning}; unset: the '
            f"preset's default ({', '.join(defaults)}).", check=_numbers_check(rule), rule=rule))
    return tuple(rows)


NAVIGATION_PARAMETERS: Tuple[ParameterSpec, ...] = (
    ParameterSpec('earth_rate', False, 'Rotate the reference frame with the Earth: an '
                  'Earth-fixed ENU frame (x east, y north, z up) at latitude, so the gyro also '
                  f'measures the Earth rate {_scientific(EARTH_ROTATION_RATE)} rad/s and the '
                  'accelerometer the Coriolis and centripetal terms (docs/model.md §15).'),
    ParameterSpec.of(LATITUDE, 'Geodetic latitude of the local tangent frame, rad, in '
                     '[-pi/2, pi/2]; used with earth_rate.'),
    ParameterSpec('translation', 'none', 'Path of the body reference point in the reference '
                  'frame: none (at rest at position_offset), circle, figure_eight, vibration, '
                  'harmonics, random_vibration; their parameters are the translation.* rows '
                  '(docs/model.md §15).',
                  choices=tuple(PRESETS)),
    *_translation_rows(),
    *(ParameterSpec(name, [0.0, 0.0, 0.0], f'{meaning}: {axes}, {unit}, each in '
                    f'[{low!r}, {high!r}].', check=_vector_check(low, high, unit),
                    rule=f'three numbers {axes} in [{low!r}, {high!r}] {unit}')
      for name, (meaning, low, high, unit, axes) in VECTOR_ROWS.items()),
    frame_id_row('body_frame_id', 'base_link', 'Body frame: the child frame of truth/odometry '
                 'and, with lever_arm or mounting_rpy, of the transform reference_frame_id -> '
                 'body_frame_id on /tf, with body_frame_id -> frame_id on /tf_static.'),
    ParameterSpec('magnetometer', False, 'Also publish imu/mag (sensor_msgs/MagneticField): '
                  'the exact mean over each tick, in the IMU frame, T, of the field of '
                  'mag.intensity, mag.declination and mag.inclination.'),
    *(ParameterSpec(name, row.default, f'Magnetometer: {row.description}, {row.unit}; the '
                    'field is constant in the reference frame.', row.minimum, row.maximum)
      for name, row in MAGNETIC_FIELD_ROWS.items()),
    ParameterSpec('publish_odometry', False, 'Also publish truth/odometry (nav_msgs/Odometry, '
                  'REP-105): the pose of body_frame_id in reference_frame_id and its twist in '
                  'body_frame_id (linear velocity, rate relative to the reference frame).'),
)
