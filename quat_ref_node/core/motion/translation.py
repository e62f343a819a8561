"""
Paths of the body reference point in the reference frame, as exact trigonometric series.

A :class:`Translation` is a position ``r(t)`` written over its own base frequencies, like a
rotation model's quaternion (:mod:`quat_ref_node.core.algebra.trig_series`);
:class:`quat_ref_node.core.motion.navigation.NavigationMotion` merges both sets of base frequencies
and derives velocity, acceleration and specific force by the series algebra. Every preset
adds a constant ``offset`` (m, reference frame). The presets (docs/model.md §15):

* ``none``: at rest at ``offset``;
* ``circle``: a horizontal circle of ``radius`` about ``offset`` at ``speed`` (positive
  counterclockwise seen from above), starting at ``offset + (radius, 0, 0)``;
* ``figure_eight``: ``(half_length sin(w t), half_width sin(2 w t), 0)``, w = ``frequency``;
* ``vibration``: ``amplitude[i] sin(frequency[i] t)`` on each axis i;
* ``random_vibration``: a seeded realization of a flat one-sided acceleration PSD per axis
  over a band, tones on a grid (docs/vibration.md §4);
* ``harmonics``: a sum of ``cos[i] cos(f t) + sin[i] sin(f t)`` over terms ``{'frequency': f,
  'cos': [..3], 'sin': [..3]}``.
"""

import cmath
import math
from typing import Any, Callable, Dict, Mapping, Sequence, Tuple

from .models import MAX_RATE
from .vibration import checked_axes, LINEAR_STREAM, psd_tones
from ..algebra.trig_series import TrigSeries
from ..errors import ParameterError, quoted, require_real

Vector = Tuple[float, float, float]

#: Largest distance accepted for an offset, a radius or an amplitude, m: the local tangent
#: frame with constant gravity is meant for a local area (docs/model.md §15).
MAX_DISTANCE = 1.0e5
#: Largest speed accepted on a circle, m/s.
MAX_SPEED = 1.0e4
#: Most terms accepted by the ``harmonics`` preset (each adds a base frequency).
MAX_HARMONICS = 16

ZERO: Vector = (0.0, 0.0, 0.0)


def checked_vector(name: str, value: Any, low: float, high: float, unit: str) -> Vector:
    """
    Return three reals within ``[low, high]``, or raise :class:`ParameterError` naming them.

    :param name: the parameter's name; an element is named ``name[i]``.
    :param value: the candidate: a sequence (or array) of three real numbers.
    :param low: the smallest allowed element, inclusive.
    :param high: the largest allowed element, inclusive.
    :param unit: the unit, quoted in the message.
    """
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, '__len__') or \
            len(value) != 3:
        raise ParameterError(name, value,
                             f'three real numbers in [{quoted(low)}, {quoted(high)}] {unit}')
    return tuple(require_real(f'{name}[{i}]', v, low, high, unit)  # type: ignore[return-value]
                 for i, v in enumerate(value))


class Translation:
    """
    The body reference point's position in the reference frame, ``r(t)``, m.

    Built by the preset functions of this module (or :func:`make_translation`); holds the
    preset's name and checked parameters, which rebuild it, its base frequencies (rad/s) and
    the three position components as series over them.
    """

    __slots__ = ('preset', '_parameters', 'base', 'position')

    def __init__(self, preset: str, parameters: Dict[str, Any], base: Tuple[float, ...],
                 position: Sequence[TrigSeries]) -> None:
        """
        Hold a built path (use the preset functions).

        :param preset: the preset's name, a key of :data:`PRESETS`.
        :param parameters: the checked parameters, as the preset function accepts them.
        :param base: the base frequencies of the position series, rad/s.
        :param position: x, y, z of the reference point, series over ``base``, m.
        """
        self.preset = preset
        self._parameters = parameters
        self.base = tuple(base)
        self.position: Tuple[TrigSeries, ...] = tuple(position)

    def parameters(self) -> Dict[str, Any]:
        """Return the checked values, with lists for vectors (as JSON gives them back)."""
        return _as_lists(self._parameters)

    def __eq__(self, other: object) -> bool:
        """Return True for the same preset with the same parameters."""
        if not isinstance(other, Translation):
            return NotImplemented
        return (self.preset, self.parameters()) == (other.preset, other.parameters())

    def __hash__(self) -> int:
        """Return a hash consistent with equality."""
        return hash((self.preset, repr(self.parameters())))

    def __repr__(self) -> str:
        """Return the preset and its parameters."""
        return f'Translation({self.preset!r}, {self.parameters()!r})'


def _as_lists(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _as_lists(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_as_lists(v) for v in value]
    return value


def _offset_plus(offset: Vector, parts: Sequence[Any], dimension: int) -> Tuple[TrigSeries, ...]:
    return tuple(TrigSeries.constant(o, dimension) + p for o, p in zip(offset, parts))


def static(offset: Sequence[float] = ZERO) -> Translation:
    """
    Return the preset ``none``: at rest at ``offset``.

    :param offset: the position, m, reference frame, each within +-MAX_DISTANCE.
    """
    offset = checked_vector('offset', offset, -MAX_DISTANCE, MAX_DISTANCE, 'm')
    return Translation('none', {'offset': offset}, (), _offset_plus(offset, (0.0,) * 3, 0))


def circle(radius: float = 10.0, speed: float = 1.0,
           offset: Sequence[float] = ZERO) -> Translation:
    """
    Return the preset ``circle``: ``offset + radius (cos(w t), sin(w t), 0)``, w = speed/radius.

    :param radius: the radius, m, in (0, MAX_DISTANCE].
    :param speed: the speed along the circle, m/s, positive counterclockwise seen from above
        (east towards north); ``|speed| / radius`` at most MAX_RATE.
    :param offset: the centre, m, reference frame.
    """
    radius = require_real('radius', radius, 0.0, MAX_DISTANCE, 'm')
    if radius == 0.0:
        raise ParameterError('radius', radius, f'a radius in (0, {quoted(MAX_DISTANCE)}] m')
    speed = require_real('speed', speed, -MAX_SPEED, MAX_SPEED, 'm/s')
    if abs(speed) > MAX_RATE * radius:
        raise ParameterError('speed', speed, f'|speed| / radius at most {quoted(MAX_RATE)} rad/s '
                             f'(here radius = {quoted(radius)} m)')
    offset = checked_vector('offset', offset, -MAX_DISTANCE, MAX_DISTANCE, 'm')
    parts = (radius * TrigSeries.cos(0, 1), radius * TrigSeries.sin(0, 1), 0.0)
    return Translation('circle', {'radius': radius, 'speed': speed, 'offset': offset},
                       (speed / radius,), _offset_plus(offset, parts, 1))


def figure_eight(half_length: float = 10.0, half_width: float = 5.0, frequency: float = 0.1,
                 offset: Sequence[float] = ZERO) -> Translation:
    """
    Return ``figure_eight``: ``offset + (half_length sin(w t), half_width sin(2 w t), 0)``.

    One eight takes ``2 pi / w``; it starts at ``offset`` heading north-east.

    :param half_length: half the extent along x (east), m, in [0, MAX_DISTANCE].
    :param half_width: half the extent along y (north), m, in [0, MAX_DISTANCE].
    :param frequency: w, rad/s, in [0, MAX_RATE / 2].
    :param offset: the crossing point, m, reference frame.
    """
    half_length = require_real('half_length', half_length, 0.0, MAX_DISTANCE, 'm')
    half_width = require_real('half_width', half_width, 0.0, MAX_DISTANCE, 'm')
    frequency = require_real('frequency', frequency, 0.0, MAX_RATE / 2.0, 'rad/s')
    offset = checked_vector('offset', offset, -MAX_DISTANCE, MAX_DISTANCE, 'm')
    sin, cos = TrigSeries.sin(0, 1), TrigSeries.cos(0, 1)
    parts = (half_length * sin, (2.0 * half_width) * (sin * cos), 0.0)  # sin 2x = 2 sin x cos x
    return Translation('figure_eight', {'half_length': half_length, 'half_width': half_width,
                                        'frequency': frequency, 'offset': offset},
                       (frequency,), _offset_plus(offset, parts, 1))


def vibration(amplitude: Sequence[float] = (1e-4, 1e-4, 1e-4),
              frequency: Sequence[float] = (60.0, 80.0, 100.0),
              offset: Sequence[float] = ZERO) -> Translation:
    """
    Return ``vibration``: ``offset[i] + amplitude[i] sin(frequency[i] t)`` on each axis.

    :param amplitude: the amplitude per axis, m, each in [0, MAX_DISTANCE].
    :param frequency: the frequency per axis, rad/s, each in [0, MAX_RATE].
    :param offset: the mean position, m, reference frame.
    """
    amplitude = checked_vector('amplitude', amplitude, 0.0, MAX_DISTANCE, 'm')
    frequency = checked_vector('frequency', frequency, 0.0, MAX_RATE, 'rad/s')
    offset = checked_vector('offset', offset, -MAX_DISTANCE, MAX_DISTANCE, 'm')
    parts = [a * TrigSeries.sin(i, 3) for i, a in enumerate(amplitude)]
    return Translation('vibration', {'amplitude': amplitude, 'frequency': frequency,
                                     'offset': offset}, frequency, _offset_plus(offset, parts, 3))


def harmonics(terms: Sequence[Mapping[str, Any]] = (),
              offset: Sequence[float] = ZERO) -> Translation:
    """
    Return ``harmonics``: ``offset + sum over terms of cos cos(f t) + sin sin(f t)``.

    :param terms: at most MAX_HARMONICS mappings with exactly the keys ``frequency`` (f, rad/s,
        in [0, MAX_RATE]), ``cos`` and ``sin`` (three amplitudes each, m, within
        +-MAX_DISTANCE).
    :param offset: the constant part, m, reference frame.
    """
    if isinstance(terms, (str, bytes, Mapping)) or not hasattr(terms, '__len__') or \
            len(terms) > MAX_HARMONICS:
        raise ParameterError('terms', terms, f'a list of at most {MAX_HARMONICS} mappings '
                             "{'frequency': f, 'cos': [x, y, z], 'sin': [x, y, z]}")
    checked = []
    for k, term in enumerate(terms):
        name = f'terms[{k}]'
        if not isinstance(term, Mapping) or set(term) != {'frequency', 'cos', 'sin'}:
            raise ParameterError(name, term, "a mapping with exactly the keys 'frequency', "
                                 "'cos' and 'sin'")
        checked.append({
            'frequency': require_real(f'{name}.frequency', term['frequency'], 0.0, MAX_RATE,
                                      'rad/s'),
            'cos': checked_vector(f'{name}.cos', term['cos'], -MAX_DISTANCE, MAX_DISTANCE, 'm'),
            'sin': checked_vector(f'{name}.sin', term['sin'], -MAX_DISTANCE, MAX_DISTANCE, 'm'),
        })
    offset = checked_vector('offset', offset, -MAX_DISTANCE, MAX_DISTANCE, 'm')
    dimension = len(checked)
    parts = [TrigSeries.constant(0.0, dimension) for _ in range(3)]
    for k, term in enumerate(checked):
        cos, sin = TrigSeries.cos(k, dimension), TrigSeries.sin(k, dimension)
        parts = [p + a * cos + b * sin for p, a, b in zip(parts, term['cos'], term['sin'])]
    return Translation('harmonics', {'terms': checked, 'offset': offset},
                       tuple(term['frequency'] for term in checked),
                       _offset_plus(offset, parts, dimension))


#: Largest acceleration PSD of random_vibration, (m/s^2)^2/Hz.
MAX_ACCELERATION_PSD = 1.0e4


def random_vibration(psd: Sequence[float] = (0.0, 0.0, 0.0),
                     band: Sequence[float] = (10.0, 100.0), resolution: float = 1.0,
                     seed: int = 0, offset: Sequence[float] = ZERO) -> Translation:
    """
    Return ``random_vibration``: acceleration ``sum_k a_k sin(2 pi k df t + phi_k)`` per axis.

    The tones are :func:`~quat_ref_node.core.motion.vibration.psd_tones` of the acceleration
    PSD (streams 3 to 5, apart from the angular vibration's); the position is their exact
    double integral ``-sum a_k / w_k^2 sin(w_k t + phi_k)``, w_k = 2 pi k df, over one base
    frequency 2 pi df.

    :param psd: one-sided acceleration PSD per axis, (m/s^2)^2/Hz, each in [0, 1e4].
    :param band: ``[f_low, f_high]``, Hz.
    :param resolution: the grid step df, Hz.
    :param seed: the seed of the draws.
    :param offset: the mean position, m, reference frame.
    """
    psd = checked_axes('psd', psd, MAX_ACCELERATION_PSD, '(m/s^2)^2/Hz')
    tones = psd_tones('', psd, band, resolution, seed, LINEAR_STREAM)
    offset = checked_vector('offset', offset, -MAX_DISTANCE, MAX_DISTANCE, 'm')
    step = 2.0 * math.pi * resolution
    parts = [TrigSeries.constant(0.0, 1) for _ in range(3)]
    for axis, k, amplitude, phase in tones:
        # -a / w^2 sin(w t + phi) = c e^{i w t} + conj(c) e^{-i w t}, c = (i a / 2w^2) e^{i phi}
        c = 0.5j * amplitude / (k * step) ** 2 * cmath.exp(1j * phase)
        parts[axis] = parts[axis] + TrigSeries({(k,): c, (-k,): c.conjugate()}, 1)
    return Translation('random_vibration', {'psd': psd, 'band': [float(f) for f in band],
                                            'resolution': float(resolution), 'seed': seed,
                                            'offset': offset},
                       (step,), _offset_plus(offset, parts, 1))


PRESETS: Dict[str, Callable[..., Translation]] = {
    'none': static,
    'circle': circle,
    'figure_eight': figure_eight,
    'vibration': vibration,
    'harmonics': harmonics,
    'random_vibration': random_vibration,
}

#: Each preset's parameters, in its order.
PRESET_PARAMETERS: Dict[str, Tuple[str, ...]] = {
    name: tuple(function.__code__.co_varnames[:function.__code__.co_argcount])
    for name, function in PRESETS.items()
}


def make_translation(preset: str, parameters: Mapping[str, Any]) -> Translation:
    """
    Build a path by preset name from its parameters (missing ones take their defaults).

    :param preset: a key of :data:`PRESETS`.
    :param parameters: the preset's parameters; an unknown name is refused.
    """
    if preset not in PRESETS:
        raise ParameterError('translation', preset, 'one of ' + ', '.join(sorted(PRESETS)))
    allowed = PRESET_PARAMETERS[preset]
    for name in parameters:
        if name not in allowed:
            raise ParameterError('translation', name, f'a parameter of {preset}: '
                                 + ', '.join(allowed))
    return PRESETS[preset](**parameters)
