"""The navigation-grade motion of checked parameter values, and its part of a description."""

from typing import Any, Dict, List, Mapping, Optional

from .navigation_rows import MAGNETIC_FIELD_ROWS, TERM_NUMBERS, TRANSLATION_MEANINGS, VECTOR_ROWS
from .table import defaults
from ..core.algebra.rotation import from_roll_pitch_yaw
from ..core.errors import ParameterError, quoted
from ..core.motion.models import ReferenceModel
from ..core.motion.navigation import MagneticField, NavigationMotion
from ..core.motion.translation import make_translation, MAX_HARMONICS, PRESET_PARAMETERS


def translation_parameters(checked: Mapping[str, Any]) -> Dict[str, Any]:
    """
    Return the chosen translation preset's parameters from checked ``translation.*`` rows.

    :param checked: values by parameter name, each converted by its row (missing: defaults).
    :raises ParameterError: naming a row given that is not a parameter of the preset, or
        translation.terms that is not whole terms.
    """
    values = {**defaults(), **checked}
    preset = values['translation']
    allowed = PRESET_PARAMETERS[preset]
    parameters: Dict[str, Any] = {'offset': values['position_offset']}
    for name in TRANSLATION_MEANINGS:
        value = values[f'translation.{name}']
        if value is None:
            continue
        if name not in allowed:
            own = [f'translation.{other}' for other in allowed if other != 'offset']
            raise ParameterError(f'translation.{name}', value, f'unset with translation '
                                 f'{preset} (its parameters: {", ".join(own) or "none"})')
        if name == 'terms':
            value = _harmonic_terms(value)
        parameters[name] = value
    return parameters


def _harmonic_terms(value: Any) -> List[Dict[str, Any]]:
    # translation.terms: a flat array, TERM_NUMBERS numbers per term.
    numbers = value if isinstance(value, list) else [value]
    if len(numbers) % TERM_NUMBERS or len(numbers) > TERM_NUMBERS * MAX_HARMONICS:
        raise ParameterError('translation.terms', value, f'{TERM_NUMBERS} numbers per term '
                             f'(f, cos x, y, z, sin x, y, z), at most {MAX_HARMONICS} terms')
    return [{'frequency': numbers[k], 'cos': numbers[k + 1:k + 4], 'sin': numbers[k + 4:k + 7]}
            for k in range(0, len(numbers), TERM_NUMBERS)]


def navigation_motion(model: ReferenceModel,
                      checked: Mapping[str, Any]) -> Optional[NavigationMotion]:
    """
    Return the navigation-grade motion of checked values, or None when all of it is off.

    It is on with earth_rate, a translation preset other than none, a nonzero position_offset,
    lever_arm or mounting_rpy, magnetometer or publish_odometry.

    :param model: the rotation model.
    :param checked: values by parameter name, each converted by its row (missing: defaults).
    :raises ParameterError: naming the first bad parameter, its value and the allowed range.
    """
    values = {**defaults(), **checked}
    try:
        translation = make_translation(values['translation'], translation_parameters(values))
    except ParameterError as error:  # named as the preset names it: radius, amplitude[1], ...
        if error.name.startswith('offset'):
            raise ParameterError('position_' + error.name, error.value,
                                 error.allowed) from None
        if error.name.split('[')[0].split('.')[0] in TRANSLATION_MEANINGS:
            raise ParameterError('translation.' + error.name, error.value,
                                 error.allowed) from None
        raise
    vectors = [values[name] for name in VECTOR_ROWS]
    on = (values['earth_rate'] or values['translation'] != 'none' or values['magnetometer']
          or values['publish_odometry'] or any(v != 0.0 for vector in vectors for v in vector))
    if not on:
        return None
    lever_arm, mounting_rpy = values['lever_arm'], values['mounting_rpy']
    body_transform = any(lever_arm) or any(mounting_rpy)
    for other in ('reference_frame_id', 'frame_id') if body_transform else (
            ('reference_frame_id',) if values['publish_odometry'] else ()):
        if values['body_frame_id'] == values[other]:
            raise ParameterError('body_frame_id', values['body_frame_id'], f'a frame other '
                                 f'than {other} ({quoted(values[other])}): with '
                                 + ('lever_arm or mounting_rpy' if body_transform
                                    else 'publish_odometry')
                                 + ' it is a frame of its own')
    field = MagneticField(**{name.split('.', 1)[1]: values[name]
                             for name in MAGNETIC_FIELD_ROWS})
    return NavigationMotion(model, translation, earth_rate=values['earth_rate'],
                            latitude=values['latitude'], gravity=values['gravity'],
                            lever_arm=lever_arm,
                            mounting=tuple(from_roll_pitch_yaw(*mounting_rpy).tolist()),
                            magnetic_field=field)


def navigation_settings(motion: NavigationMotion) -> Dict[str, Any]:
    """
    Return the navigation part of a model description: the motion's data but the rotation.

    The rotation model and gravity are the description's own fields.

    :param motion: the motion.
    """
    return {key: value for key, value in motion.description().items()
            if key not in ('rotation', 'gravity')}
