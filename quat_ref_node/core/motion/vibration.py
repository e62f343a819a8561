"""
Angular vibration as an exact finite series, and a model vibrated by it (docs/vibration.md).

About each body axis a the vibration turns the body by ``theta_a(t) = sum_j A_j sin(k_j b_j t +
phi_j)``: tones (amplitude, frequency, phase), harmonics ``k = 1..K`` of a rotor speed, and a
random vibration drawn from a one-sided PSD as tones on a frequency grid. The rotation's half
angle gives ``exp(i theta_a / 2) = prod_j sum_n J_n(A_j / 2) exp(i n (k_j b_j t + phi_j))`` by
the Jacobi-Anger expansion, truncated where a proven bound on the tail (DLMF 10.14.4) of the
value and of its time derivative is below :data:`TOLERANCE`; terms of the products too small
to matter are pruned within the same bound. The factor ``q_x o q_y o q_z`` (x first) multiplies
the base model's quaternion on the right (body frame): ``Lambda = Lambda_base o q_x o q_y o
q_z``, and :class:`VibratedModel` derives rate, increments and force from it like any model.
"""

from dataclasses import dataclass
import math
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy

from .models import derived_series, MAX_RATE, ReferenceModel
from ..algebra.trig_series import FrequencyVector, QuaternionSeries, TrigSeries
from ..errors import ParameterError, quoted, require_int, require_real, require_seed

#: The truncation and pruning bound on ``exp(i theta / 2)`` per axis: its value, and its time
#: derivative relative to ``max(1, max |theta'| / 2)``. Below float64's resolution.
TOLERANCE = 2.0 ** -60
#: Largest amplitude of one tone, rad, and of the sum of an axis's amplitudes.
MAX_AMPLITUDE = 0.5
MAX_AXIS_AMPLITUDE = 1.0
#: Largest vibration frequency, Hz (2 pi times it within the models' MAX_RATE).
MAX_FREQUENCY_HZ = MAX_RATE / (2.0 * math.pi)
#: Most rotor harmonics, and most tones of the random vibration on one axis.
MAX_ROTOR_HARMONICS = 16
MAX_RANDOM_TONES = 400
#: Most terms (over the four components) of the vibration quaternion. Deriving the rate
#: multiplies the quaternion by its derivative, a cost that grows as the square of this count
#: (docs/vibration.md §5 measures it).
MAX_TERMS = 2000
#: Largest product of the axes' sizes formed before the count is checked: on shared
#: frequencies the products collapse, so the bound is far above the count it leads to.
PRODUCT_GUARD = 100
#: Random draws' streams: angular axes 0-2, linear axes 3-5 (translation.random_vibration).
ANGULAR_STREAM, LINEAR_STREAM = 0, 3

Axes = Tuple[float, float, float]
_AXES = 'xyz'


@dataclass(frozen=True)
class Tone:
    """
    One sinusoidal term ``amplitude sin(2 pi frequency t + phase)`` of an axis's angle.

    :param axis: 0, 1, 2 for body x, y, z.
    :param amplitude: rad, in [0, MAX_AMPLITUDE].
    :param frequency: Hz, in (0, MAX_FREQUENCY_HZ].
    :param phase: rad.
    """

    axis: int
    amplitude: float
    frequency: float
    phase: float


def psd_tones(prefix: str, psd: Sequence[float], band: Sequence[float], resolution: float,
              seed: int, stream: int) -> List[Tuple[int, int, float, float]]:
    """
    Return a seeded realization of a flat one-sided PSD per axis as tones on a grid.

    The grid is ``f_k = k resolution`` within ``band``; tone k of axis a has the amplitude
    ``sqrt(2 S_a resolution E)``, E standard exponential (a Rayleigh amplitude, so each
    periodogram bin is ``S_a chi2_2 / 2``), and a uniform phase; the draws of axis a come from
    numpy's Philox keyed by ``(seed, stream + a)``, nothing global.

    :param prefix: the parameters' prefix in messages (``'vibration.'`` or ``''``).
    :param psd: S per axis, one-sided, unit^2/Hz, each >= 0 (0: that axis off).
    :param band: ``[f_low, f_high]``, Hz, ``0 < f_low <= f_high``.
    :param resolution: the grid step, Hz (the realization's period is 1 / resolution).
    :param seed: the seed.
    :param stream: the first axis's stream.
    :returns: ``(axis, k, amplitude, phase)`` per tone.
    """
    low, high = _checked_band(prefix, band)
    resolution = require_real(f'{prefix}resolution', resolution, 1e-6, MAX_FREQUENCY_HZ, 'Hz')
    seed = require_seed(f'{prefix}seed', seed)
    first, last = math.ceil(low / resolution), math.floor(high / resolution)
    count = last - first + 1
    if count < 1 or count > MAX_RANDOM_TONES:
        raise ParameterError(f'{prefix}resolution', resolution, f'a grid step giving 1 to '
                             f'{MAX_RANDOM_TONES} tones in the band [{quoted(low)}, '
                             f'{quoted(high)}] Hz (here {count}): widen the step or narrow '
                             'the band')
    tones = []
    for axis, level in enumerate(psd):
        if level == 0.0:
            continue
        generator = numpy.random.Generator(numpy.random.Philox(
            key=numpy.array([seed, stream + axis], dtype=numpy.uint64)))
        energy = generator.standard_exponential(count)
        phases = generator.uniform(0.0, 2.0 * math.pi, count)
        for j in range(count):
            tones.append((axis, first + j, math.sqrt(2.0 * level * resolution * energy[j]),
                          float(phases[j])))
    return tones


def _checked_band(prefix: str, band: Any) -> Tuple[float, float]:
    allowed = f'[f_low, f_high] Hz with 0 < f_low <= f_high <= {quoted(MAX_FREQUENCY_HZ)}'
    if isinstance(band, (str, bytes, Mapping)) or not hasattr(band, '__len__') or \
            len(band) != 2:
        raise ParameterError(f'{prefix}band', band, allowed)
    low, high = (require_real(f'{prefix}band[{i}]', v, 0.0, MAX_FREQUENCY_HZ, 'Hz')
                 for i, v in enumerate(band))
    if not 0.0 < low <= high:
        raise ParameterError(f'{prefix}band', band, allowed)
    return low, high


def checked_axes(name: str, value: Any, high: float, unit: str) -> Axes:
    """
    Return three reals in ``[0, high]``, or raise :class:`ParameterError` naming them.

    :param name: the parameter's name; an element is ``name[i]``.
    :param value: three numbers.
    :param high: the largest element, inclusive.
    :param unit: the unit, quoted in the message.
    """
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, '__len__') or \
            len(value) != 3:
        raise ParameterError(name, value, f'three numbers in [0, {quoted(high)}] {unit}')
    return tuple(require_real(f'{name}[{i}]', v, 0.0, high, unit)  # type: ignore[return-value]
                 for i, v in enumerate(value))


def tail_bounds(z: float, order: int) -> Tuple[float, float]:
    """
    Return bounds on the Jacobi-Anger tail of ``exp(i z sin phi)`` beyond ``|n| = order``.

    With ``|J_n(z)| <= (|z|/2)^n / n!`` (real z, n >= 0; DLMF 10.14.4) and ``y = |z| / 2``:
    the value's tail ``sum_{|n|>N} |J_n| <= 2 y^(N+1) / (N+1)! / (1 - y/(N+2))`` and the
    derivative's, per unit frequency, ``sum_{|n|>N} |n| |J_n| <= 2 y^(N+1) / N! / (1 -
    y/(N+1))`` (``n y^n / n! = y y^(n-1) / (n-1)!``), both for ``y < N + 1``.

    :param z: the argument, ``|z| < order + 1`` times 2.
    :param order: N >= 0.
    :returns: ``(value bound, derivative bound per rad/s of the phase)``.
    """
    y = abs(z) / 2.0
    if y >= order + 1:
        raise ValueError('the tail bound needs |z| / 2 < order + 1')
    power = y ** (order + 1)
    value = 2.0 * power / math.factorial(order + 1) / (1.0 - y / (order + 2))
    derivative = 2.0 * power / math.factorial(order) / (1.0 - y / (order + 1))
    return value, derivative


@dataclass
class AxisFactor:
    """
    ``exp(i theta / 2)`` of one axis as complex coefficients over the vibration's bases.

    :param terms: coefficient per integer vector.
    :param value_bound: proven bound on the sup of the error of the value.
    :param derivative_bound: proven bound on the sup of the error of the time derivative.
    :param rate_scale: ``sum |A| k b / 2``, a bound on ``|theta'| / 2``.
    """

    terms: Dict[FrequencyVector, complex]
    value_bound: float
    derivative_bound: float
    rate_scale: float


def axis_factor(tones: Sequence[Tuple[int, int, float, float]], base: Sequence[float],
                tolerance: float = TOLERANCE) -> AxisFactor:
    """
    Return ``exp(i theta / 2)`` for ``theta = sum A sin(k b_j t + phi)``, with its error bound.

    Each tone's Jacobi-Anger series is cut at the least order whose tail bound
    (:func:`tail_bounds`) is within its share of ``tolerance``; after each product the
    smallest terms are dropped while their sums (value, and value times frequency) stay within
    their share. The bound carried is (sup norms, ``|prod E| = 1``, ``P`` the product so far,
    ``T`` a truncated factor with tails ``r``, ``r'``, ``s_j = sup |E_j'|``)::

        |P T - E|      <= b (1 + r) + r + dropped
        |(P T - E)'|   <= b' (1 + r) + b (s_j + r') + s_prev r + r' + dropped'

    :param tones: ``(base index j, multiple k, amplitude A, phase phi)``.
    :param base: the base frequencies b, rad/s.
    :param tolerance: the bound asked for (value; derivative relative to max(1, rate_scale)).
    """
    from scipy.special import jv  # only with a vibration: the parser must not load scipy
    dimension = len(base)
    rate_scale = math.fsum(0.5 * a * k * base[j] for j, k, a, _ in tones)
    derivative_tolerance = tolerance * max(1.0, rate_scale)
    steps = max(1, len(tones))
    # Half the tolerance for the cuts, half for the pruning, shared equally by the tones.
    cut_value, cut_derivative = tolerance / (2 * steps), derivative_tolerance / (2 * steps)
    terms: Dict[FrequencyVector, complex] = {(0,) * dimension: 1.0 + 0.0j}
    bound = derivative_bound = previous_scale = 0.0
    for j, k, amplitude, phase in tones:
        z, frequency = 0.5 * amplitude, k * base[j]
        order = 0
        while True:
            if 0.5 * z < order + 1:
                tail, tail_rate = tail_bounds(z, order)
                if tail <= cut_value and tail_rate * frequency <= cut_derivative:
                    break
            order += 1
        tail_derivative = tail_rate * frequency
        orders = numpy.arange(-order, order + 1)
        coefficients = jv(orders, z) * numpy.exp(1j * orders * phase)
        unit = tuple(int(i == j) for i in range(dimension))
        product: Dict[FrequencyVector, complex] = {}
        for v, c in terms.items():
            for n, d in zip(orders.tolist(), coefficients.tolist()):
                key = tuple(a + n * k * u for a, u in zip(v, unit))
                product[key] = product.get(key, 0.0) + c * d
        terms, dropped, dropped_rate = _pruned(product, base, cut_value, cut_derivative)
        step_scale = z * frequency
        derivative_bound = (derivative_bound * (1.0 + tail)
                            + bound * (step_scale + tail_derivative)
                            + previous_scale * tail + tail_derivative + dropped_rate)
        bound = bound * (1.0 + tail) + tail + dropped
        previous_scale += step_scale
    return AxisFactor(terms, bound, derivative_bound, rate_scale)


def _pruned(terms: Dict[FrequencyVector, complex], base: Sequence[float], value_budget: float,
            rate_budget: float) -> Tuple[Dict[FrequencyVector, complex], float, float]:
    """Drop the smallest terms while their |c| and |c f| sums stay within the budgets."""
    sizes = [(abs(c), abs(c) * abs(math.fsum(a * b for a, b in zip(v, base))), v)
             for v, c in terms.items()]
    sizes.sort(key=lambda item: max(item[0] / value_budget, item[1] / rate_budget))
    dropped = dropped_rate = 0.0
    removed = set()
    for size, rate, v in sizes:
        if dropped + size > value_budget or dropped_rate + rate > rate_budget:
            break
        dropped += size
        dropped_rate += rate
        removed.add(v)
    return {v: c for v, c in terms.items() if v not in removed}, dropped, dropped_rate


class AngularVibration:
    """
    Tones, rotor harmonics and a random PSD vibration about the body axes, as series.

    The base frequencies (rad/s) are, in this order: each distinct tone frequency, the rotor
    speed (if any rotor harmonic is on) and the random grid step (if any PSD is on).
    """

    def __init__(self, tones: Sequence[Tone] = (), rotor_speed: float = 0.0,
                 rotor_amplitudes: Sequence[Sequence[float]] = (),
                 psd: Sequence[float] = (0.0, 0.0, 0.0), band: Sequence[float] = (1.0, 100.0),
                 resolution: float = 1.0, seed: int = 0) -> None:
        """
        Validate the parts and build the per-axis factors.

        :param tones: sinusoidal tones (:class:`Tone`).
        :param rotor_speed: the rotor's speed, Hz (0 with no harmonics).
        :param rotor_amplitudes: per harmonic k = 1..K, the amplitudes [x, y, z], rad; the
            angle of axis a gains ``A_ka sin(2 pi k rotor_speed t)``.
        :param psd: one-sided PSD of each axis's angle, rad^2/Hz, flat over ``band``.
        :param band: ``[f_low, f_high]`` of the PSD, Hz.
        :param resolution: the random tones' grid step, Hz.
        :param seed: the random tones' seed.
        :raises ParameterError: naming the parameter (``vibration.*``) and the allowed range.
        """
        self.tones = tuple(_checked_tone(k, tone) for k, tone in enumerate(tones))
        self.rotor_speed = require_real('vibration.rotor_speed', rotor_speed, 0.0,
                                        MAX_FREQUENCY_HZ, 'Hz')
        if len(rotor_amplitudes) > MAX_ROTOR_HARMONICS:
            raise ParameterError('vibration.rotor_amplitudes', rotor_amplitudes,
                                 f'at most {MAX_ROTOR_HARMONICS} harmonics of 3 amplitudes')
        self.rotor_amplitudes = tuple(
            checked_axes(f'vibration.rotor_amplitudes[{k}]', a, MAX_AMPLITUDE, 'rad')
            for k, a in enumerate(rotor_amplitudes))
        rotor_on = any(any(a) for a in self.rotor_amplitudes)
        if rotor_on and self.rotor_speed * len(self.rotor_amplitudes) > MAX_FREQUENCY_HZ:
            raise ParameterError('vibration.rotor_speed', rotor_speed, 'above 0 Hz, and the '
                                 f'highest harmonic at most {quoted(MAX_FREQUENCY_HZ)} Hz')
        if rotor_on and self.rotor_speed == 0.0:
            raise ParameterError('vibration.rotor_speed', rotor_speed, 'above 0 Hz with '
                                 'vibration.rotor_amplitudes set')
        self.psd = checked_axes('vibration.psd', psd, 1.0, 'rad^2/Hz')
        self.band = tuple(float(f) for f in _checked_band('vibration.', band))
        self.resolution = require_real('vibration.resolution', resolution, 1e-6,
                                       MAX_FREQUENCY_HZ, 'Hz')
        self.seed = require_seed('vibration.seed', seed)
        random = psd_tones('vibration.', self.psd, self.band, resolution, seed,
                           ANGULAR_STREAM) if any(self.psd) else []
        frequencies = list(dict.fromkeys(t.frequency for t in self.tones))
        base = [2.0 * math.pi * f for f in frequencies]
        per_axis: List[List[Tuple[int, int, float, float]]] = [[], [], []]
        for tone in self.tones:
            per_axis[tone.axis].append((frequencies.index(tone.frequency), 1, tone.amplitude,
                                        tone.phase))
        if rotor_on:
            base.append(2.0 * math.pi * self.rotor_speed)
            for k, amplitudes in enumerate(self.rotor_amplitudes, start=1):
                for axis, a in enumerate(amplitudes):
                    if a:
                        per_axis[axis].append((len(base) - 1, k, a, 0.0))
        if random:
            base.append(2.0 * math.pi * self.resolution)
            for axis, k, a, phase in random:
                per_axis[axis].append((len(base) - 1, k, a, phase))
        for axis, tones_of_axis in enumerate(per_axis):
            total = math.fsum(a for _, _, a, _ in tones_of_axis)
            if total > MAX_AXIS_AMPLITUDE:
                raise ParameterError(f'vibration (axis {_AXES[axis]})', total, 'a sum of '
                                     f'amplitudes at most {quoted(MAX_AXIS_AMPLITUDE)} rad per '
                                     'axis: reduce the tones, the rotor amplitudes or the psd')
        self.base = tuple(base)
        self.tone_count = sum(len(t) for t in per_axis)
        self.factors = tuple(axis_factor(t, self.base) for t in per_axis)
        self._quaternion = self._product()

    def _product(self) -> QuaternionSeries:
        dimension = len(self.base)
        sizes = [2 * len(f.terms) for f in self.factors if len(f.terms) > 1]
        if math.prod(sizes) > PRODUCT_GUARD * MAX_TERMS:  # before the product is formed
            self._refuse(math.prod(sizes))
        result = QuaternionSeries([1.0, 0.0, 0.0, 0.0], dimension)
        for axis, factor in enumerate(self.factors):
            if len(factor.terms) == 1 and all(v == 0 for v in next(iter(factor.terms))):
                continue  # that axis does not vibrate
            conjugate = {tuple(-a for a in v): c.conjugate() for v, c in factor.terms.items()}
            exponential = TrigSeries(factor.terms, dimension)
            mirrored = TrigSeries(conjugate, dimension)
            # cos(theta/2) = (E + conj E) / 2, sin(theta/2) = (E - conj E) / (2 i)
            result = result * QuaternionSeries.axis_rotation(
                axis, 0.5 * (exponential + mirrored), -0.5j * (exponential - mirrored))
        terms = sum(len(c.terms) for c in result.components)
        if terms > MAX_TERMS:
            self._refuse(terms)
        return result

    def _refuse(self, terms: int) -> None:
        raise ParameterError('vibration', f'{self.tone_count} tones, {terms} terms',
                             f'at most {MAX_TERMS} terms of the vibration quaternion: fewer '
                             'tones (a coarser vibration.resolution or a narrower '
                             'vibration.band), fewer distinct frequencies, smaller amplitudes '
                             'or fewer vibrating axes')

    @property
    def on(self) -> bool:
        """Return True when some axis vibrates."""
        return self.tone_count > 0

    def quaternion_series(self) -> QuaternionSeries:
        """Return ``q_x o q_y o q_z`` over :attr:`base`."""
        return self._quaternion

    def description(self) -> Dict[str, Any]:
        """Return the parameters as JSON-ready data (:meth:`from_description` rebuilds)."""
        return {'tones': [[t.axis, t.amplitude, t.frequency, t.phase] for t in self.tones],
                'rotor_speed': self.rotor_speed,
                'rotor_amplitudes': [list(a) for a in self.rotor_amplitudes],
                'psd': list(self.psd), 'band': list(self.band), 'resolution': self.resolution,
                'seed': self.seed}

    @classmethod
    def from_description(cls, data: Mapping[str, Any]) -> 'AngularVibration':
        """
        Rebuild from :meth:`description`'s data.

        :param data: the data.
        :raises ParameterError: for unknown keys or bad values.
        """
        keys = ('tones', 'rotor_speed', 'rotor_amplitudes', 'psd', 'band', 'resolution', 'seed')
        if not isinstance(data, Mapping) or not set(data) <= set(keys):
            raise ParameterError('vibration', data, 'a mapping of ' + ', '.join(keys))
        tones = data.get('tones', [])
        if not isinstance(tones, list):
            raise ParameterError('vibration.tones', tones, 'a list of [axis, amplitude, '
                                 'frequency, phase]')
        return cls([_tone_of(k, t) for k, t in enumerate(tones)],
                   **{key: data[key] for key in keys[1:] if key in data})

    def __eq__(self, other: object) -> bool:
        """Return True for the same parameters."""
        if not isinstance(other, AngularVibration):
            return NotImplemented
        return self.description() == other.description()

    def __hash__(self) -> int:
        """Return a hash consistent with equality."""
        return hash(repr(self.description()))


def _tone_of(index: int, values: Any) -> Tone:
    if not isinstance(values, (list, tuple)) or len(values) != 4:
        raise ParameterError(f'vibration.tones[{index}]', values, '[axis, amplitude rad, '
                             'frequency Hz, phase rad]')
    return Tone(*values)


def _checked_tone(index: int, tone: Any) -> Tone:
    name = f'vibration.tones[{index}]'
    if not isinstance(tone, Tone):
        raise ParameterError(name, tone, 'a Tone')
    axis = require_int(f'{name}.axis', tone.axis, 0, 2)
    amplitude = require_real(f'{name}.amplitude', tone.amplitude, 0.0, MAX_AMPLITUDE, 'rad')
    frequency = require_real(f'{name}.frequency', tone.frequency, 0.0, MAX_FREQUENCY_HZ, 'Hz')
    if frequency == 0.0:
        raise ParameterError(f'{name}.frequency', tone.frequency,
                             f'a frequency in (0, {quoted(MAX_FREQUENCY_HZ)}] Hz')
    phase = require_real(f'{name}.phase', tone.phase, -2.0 * math.pi, 2.0 * math.pi, 'rad')
    return Tone(axis, amplitude, frequency, phase)


class VibratedModel(ReferenceModel):
    """
    A model turned by an angular vibration in the body frame: ``Lambda_base o q_vib``.

    The vibration's base frequencies follow the model's (:meth:`QuaternionSeries.embedded`),
    so rate, increments, force and means come from :class:`ReferenceModel`'s derivation. Its
    name and parameters are the base model's; the vibration is :attr:`vibration`.
    """

    def __init__(self, base: ReferenceModel, vibration: AngularVibration) -> None:
        """
        Compose the base model with the vibration.

        :param base: the rotation model.
        :param vibration: the angular vibration (on).
        """
        if isinstance(base, VibratedModel) or not isinstance(base, ReferenceModel):
            raise ParameterError('model', base, 'a rotation model without vibration')
        self.base, self.vibration = base, vibration
        self.name = base.name  # type: ignore[misc]
        self.parameter_table = base.parameter_table  # type: ignore[misc]
        super().__init__()

    def base_frequencies(self) -> Tuple[float, ...]:
        """Return the base model's base frequencies, then the vibration's."""
        return tuple(self.base.base_frequencies()) + self.vibration.base

    def quaternion_series(self) -> QuaternionSeries:
        """Return ``Lambda_base o q_x o q_y o q_z`` over the merged base frequencies."""
        own = len(self.base.base_frequencies())
        dimension = own + len(self.vibration.base)
        return (self.base.quaternion_series().embedded(0, dimension)
                * self.vibration.quaternion_series().embedded(own, dimension))

    def rate_and_force_series(self) -> Tuple[List[TrigSeries], List[TrigSeries]]:
        """
        Return ``C_v^T w_b + w_v`` and ``C_v^T f_b``: the same as the generic derivation.

        With ``Lambda = Lambda_b o q_v``, ``2 conj(Lambda) o dLambda/dt = conj(q_v) o (0, w_b) o
        q_v + 2 conj(q_v) o dq_v/dt``, and the force turns the same way. Composed from the
        parts, the cost grows with the product of the parts' sizes, not with its square.
        """
        own = len(self.base.base_frequencies())
        dimension = own + len(self.vibration.base)
        rate_b, force_b = self.base.rate_and_force_series()
        rate_v, _ = derived_series(self.vibration.quaternion_series(), self.vibration.base)
        turn = _transposed_rotation(self.vibration.quaternion_series().embedded(own, dimension))
        rate_b = [c.embedded(0, dimension) for c in rate_b]
        force_b = [c.embedded(0, dimension) for c in force_b]
        rate = [_dot_row(row, rate_b) + v.embedded(own, dimension)
                for row, v in zip(turn, rate_v)]
        return rate, [_dot_row(row, force_b) for row in turn]

    def parameters(self) -> Dict[str, float]:
        """Return the base model's parameters."""
        return self.base.parameters()

    def __eq__(self, other: object) -> bool:
        """Return True for the same base model and the same vibration."""
        if not isinstance(other, ReferenceModel):
            return NotImplemented
        return (isinstance(other, VibratedModel) and self.base == other.base
                and self.vibration == other.vibration)

    def __hash__(self) -> int:
        """Return a hash consistent with equality."""
        return hash((self.base, self.vibration))


def _transposed_rotation(q: QuaternionSeries) -> List[List[TrigSeries]]:
    """Return the rows of ``C(q)^T`` (docs/model.md §2) of a unit quaternion series."""
    w, x, y, z = q.components
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    return [[1.0 - 2.0 * (yy + zz), 2.0 * (xy + wz), 2.0 * (xz - wy)],
            [2.0 * (xy - wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz + wx)],
            [2.0 * (xz + wy), 2.0 * (yz - wx), 1.0 - 2.0 * (xx + yy)]]


def _dot_row(row: Sequence[TrigSeries], vector: Sequence[TrigSeries]) -> TrigSeries:
    return row[0] * vector[0] + row[1] * vector[1] + row[2] * vector[2]


def vibrated(model: ReferenceModel, vibration: Optional[Mapping[str, Any]]) -> ReferenceModel:
    """
    Return ``model`` with the described vibration, or ``model`` itself when it is None.

    :param model: the rotation model.
    :param vibration: :meth:`AngularVibration.description`'s data, or None (off).
    """
    if vibration is None:
        return model
    return VibratedModel(model, AngularVibration.from_description(vibration))


def vibration_of(model: ReferenceModel) -> Optional[Dict[str, Any]]:
    """
    Return the description of a model's vibration, or None without one.

    :param model: any model.
    """
    return model.vibration.description() if isinstance(model, VibratedModel) else None
