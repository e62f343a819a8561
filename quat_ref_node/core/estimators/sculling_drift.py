"""
Classical sculling through band-limited sensors: each strapdown algorithm's drift, closed form.

Classical sculling (docs/model.md §12): the body turns by ``theta(t) = A sin(W t)`` about its x
axis and the specific force is ``a sin(W t + psi) e_y`` in the body, with neither gravity nor
Earth rate. The frame's velocity then rectifies along z at ``a J1(A) cos psi ~ A a cos(psi) /
2``. Every algorithm of :mod:`~quat_ref_node.core.estimators.strapdown` is exact in attitude
here (a fixed axis), and its mean z velocity error rate, to first order in A and exact in ``x
= W h`` (h the tick), is (docs/front_end.md §11, derived with sympy in
test/test_front_end_sculling.py)::

    first_order              A a / 2 ((sin(psi + x) - sin psi) / x - cos psi)
    rotation                -A a / 2 cos psi (1 - sin x / x)
    sculling_prev, sculling2 -A a / 2 cos psi (1 - (8 sin x - sin 2x) / (6 x))

plus a term of order ``A^3`` (:data:`CUBIC_DIVISOR`), which the sculling algorithms leave at
``x^2``: it outweighs their ``A a x^4 / 60`` below ``x ~ 2 A``. (An ``A^3 x^2`` term of
this kind is where an algorithm compensating to first order in A stops.)

A front end of complex response ``H`` (at W, times ``(x / 2) / sin(x / 2) exp(i x / 2)`` for a
sampled output, as in :mod:`~quat_ref_node.core.estimators.filtered_coning`) turns the gyro's
angle into ``|H_g| A sin(W t + arg H_g)`` and the force into ``|H_a| a sin(W t + psi + arg
H_a)``: the algorithm sees classical sculling of amplitudes ``A' = |H_g| A``, ``a' = |H_a| a``
and phase ``psi' = psi + arg H_a - arg H_g``. Even an exact integrator of that output then
drifts by ``a' J1(A') cos(psi') cos(c) - a J1(A) cos psi ~ (A' a' cos psi' - A a cos psi) / 2``
along z, ``c = A' sin(arg H_g)`` the offset of its angle (it starts at the true attitude): the
filter's share, exact in A; a phase difference between the sensors changes the rectification.
The algorithm adds its own error above on the effective motion.
"""

from dataclasses import dataclass
import math
from typing import Callable, Dict, Iterable, NamedTuple, Optional, Tuple

import numpy

from .strapdown import local_frame, NavigationStates, StrapdownAlgorithm, StrapdownPropagator
from ..algebra.timebase import ns_to_seconds
from ..algebra.trig_series import Harmonics
from ..errors import ParameterError, quoted, require_int, require_real
from ..imu.front_end_output import FrontEnd, FrontEnds

#: How far ``W t / (2 pi)`` may be from a whole number at a measuring tick (its rounding).
WHOLE_PERIOD = 1e-9
#: Ticks fed to the algorithms at a time (memory bounded by the block).
BLOCK = 8192
#: The algorithms with a closed form here, by name.
SCULLING_NAMES = ('first_order', 'rotation', 'sculling_prev', 'sculling2')
#: The leading ``A^3`` term of the error rate is ``A^3 a x^2 cos(psi) / d`` with d by
#: algorithm (first_order: ``A^3 a x (x cos psi + 3 sin psi) / 96``), sympy's expansion of
#: ``sin theta`` and ``cos theta`` to third order in A (test/test_front_end_sculling.py).
CUBIC_DIVISOR = {'rotation': 24.0, 'sculling_prev': 48.0, 'sculling2': 12.0}


@dataclass(frozen=True)
class ClassicalSculling:
    """
    ``theta(t) = amplitude sin(omega t)`` about body x, ``f_b = accel sin(omega t + psi) e_y``.

    :param amplitude: A, rad, in [0, 0.5].
    :param accel: a, m/s^2.
    :param omega: W, rad/s, > 0.
    :param psi: the force's phase lead over the angle, rad.
    """

    amplitude: float
    accel: float
    omega: float
    psi: float = 0.0

    def __post_init__(self) -> None:
        """Validate every field, by name."""
        require_real('amplitude', self.amplitude, 0.0, 0.5, 'rad')
        require_real('accel', self.accel, -1e3, 1e3, 'm/s^2')
        require_real('psi', self.psi, -2.0 * math.pi, 2.0 * math.pi, 'rad')
        if not require_real('omega', self.omega, 0.0, 1e5, 'rad/s') > 0.0:
            raise ParameterError('omega', self.omega, 'a frequency in (0, 1e5] rad/s')

    def harmonics(self) -> Tuple[Harmonics, Harmonics]:
        """Return the body rate ``(A W cos W t, 0, 0)`` and the force as series over ``(W,)``."""
        vectors, base = numpy.array([[1]]), [self.omega]
        rate = Harmonics(vectors, base, [[self.amplitude * self.omega, 0.0, 0.0]],
                         [[0.0, 0.0, 0.0]])
        force = Harmonics(vectors, base, [[0.0, self.accel * math.sin(self.psi), 0.0]],
                          [[0.0, self.accel * math.cos(self.psi), 0.0]])
        return rate, force

    def rectified_rate(self) -> float:
        """Return the true mean velocity rate along the frame's z, ``a J1(A) cos psi``, m/s^2."""
        from scipy.special import jv
        return self.accel * float(jv(1, self.amplitude)) * math.cos(self.psi)


def own_sculling_error(name: str, motion: ClassicalSculling, dt_ns: int) -> float:
    """
    Return algorithm ``name``'s mean z velocity error rate on exact inputs, m/s^2.

    Estimate minus truth: the module's table (first order in A, exact in ``x = W h``) plus
    the leading term of order ``A^3`` (:data:`CUBIC_DIVISOR`); what is left is ``O(A^3 x^4,
    A^5 x^2)``, and ``O(A^3 x^3)`` for first_order.

    :param name: one of :data:`SCULLING_NAMES`.
    :param motion: the sculling motion.
    :param dt_ns: the tick h, ns.
    :raises ParameterError: for another algorithm.
    """
    if name not in SCULLING_NAMES:
        raise ParameterError('algorithm', name, 'one of ' + ', '.join(SCULLING_NAMES))
    x = motion.omega * ns_to_seconds(require_int('dt_ns', dt_ns, 1, 10**12, 'ns'))
    half, psi = 0.5 * motion.amplitude * motion.accel, motion.psi
    # 1 - sin(x) / x and 1 - (8 sin x - sin 2x) / (6 x) by their series where they cancel.
    sinc_loss = _series(x, lambda k: (-1) ** (k + 1)) if x < 1.0 else 1.0 - math.sin(x) / x
    cubic = motion.amplitude ** 3 * motion.accel * x
    if name == 'first_order':  # (sin(psi + x) - sin psi) / x - cos psi, written out
        return (half * (-math.cos(psi) * sinc_loss
                        - math.sin(psi) * 2.0 * math.sin(0.5 * x) ** 2 / x)
                + cubic * (x * math.cos(psi) + 3.0 * math.sin(psi)) / 96.0)
    cubic *= x * math.cos(psi) / CUBIC_DIVISOR[name]
    if name == 'rotation':
        return -half * math.cos(psi) * sinc_loss + cubic
    loss = (_series(x, lambda k: (-1) ** (k + 1) * (8 - 2 * 4 ** k) / 6.0, first=2) if x < 1.0
            else 1.0 - (8.0 * math.sin(x) - math.sin(2.0 * x)) / (6.0 * x))
    return -half * math.cos(psi) * loss + cubic


def _series(x: float, coefficient: Callable[[int], float], first: int = 1) -> float:
    """Return ``sum_{k >= first} coefficient(k) x^(2k) / (2k + 1)!`` for ``x < 1``."""
    total, k = 0.0, first
    while True:
        term = coefficient(k) * x ** (2 * k) / math.factorial(2 * k + 1)
        total += term
        if abs(term) <= 1e-18 * abs(total):
            return total
        k += 1


def own_sculling_leading(name: str, motion: ClassicalSculling, dt_ns: int) -> float:
    """
    Return the leading term in ``x = W h`` of :func:`own_sculling_error`, m/s^2.

    ``A a / 2`` times: ``-sin(psi) x / 2`` for first_order (at ``psi = 0``: ``-x^2 / 6``),
    ``-cos(psi) x^2 / 6`` for rotation and ``-cos(psi) x^4 / 30`` for the sculling ones (for
    sculling2 ``(W T)^4 / 480``, T = 2 h).

    :param name: one of :data:`SCULLING_NAMES`.
    :param motion: the sculling motion.
    :param dt_ns: the tick h, ns.
    """
    if name not in SCULLING_NAMES:
        raise ParameterError('algorithm', name, 'one of ' + ', '.join(SCULLING_NAMES))
    x = motion.omega * ns_to_seconds(require_int('dt_ns', dt_ns, 1, 10**12, 'ns'))
    half, psi = 0.5 * motion.amplitude * motion.accel, motion.psi
    if name == 'first_order':
        first = -math.sin(psi) * x / 2.0
        return half * (first if first != 0.0 else -math.cos(psi) * x * x / 6.0)
    if name == 'rotation':
        return -half * math.cos(psi) * x * x / 6.0
    return -half * math.cos(psi) * x ** 4 / 30.0


def sensor_response(front_end: Optional[FrontEnd], axis: int, omega: float,
                    dt_ns: int) -> complex:
    """
    Return what one sensor's front end does to a tone of ``omega`` on ``axis``, as a phasor.

    ``H(j W)`` (1 without a filter), times ``(x / 2) / sin(x / 2) exp(i x / 2)`` (``x = W h``)
    for a sampled output: its increments ``h F(t_n)`` are the exact increments of ``F``
    advanced by ``h / 2`` and amplified by the inverse sinc.

    :param front_end: the sensor's front end, or None (the exact means).
    :param axis: 0, 1, 2 for x, y, z.
    :param omega: W, rad/s, > 0.
    :param dt_ns: the tick h, ns.
    :raises ParameterError: naming ``omega`` at a multiple of the sampling rate.
    """
    dt_ns = require_int('dt_ns', dt_ns, 1, 10**12, 'ns')
    if front_end is None:
        return 1.0 + 0.0j
    response = front_end.response(axis, dt_ns)
    value = 1.0 + 0.0j if response is None else complex(
        response.response(numpy.array([omega]))[0])
    if front_end.output == 'sampled':
        half = 0.5 * omega * ns_to_seconds(dt_ns)
        if abs(math.sin(half)) < 1e-9 * half:
            raise ParameterError('omega', omega, 'a frequency off the multiples of the '
                                 f'sampling rate 2 pi / {quoted(ns_to_seconds(dt_ns))} s')
        value *= half / math.sin(half) * complex(math.cos(half), math.sin(half))
    return value


def effective_sculling(motion: ClassicalSculling, front_ends: FrontEnds,
                       dt_ns: int) -> ClassicalSculling:
    """
    Return the sculling the algorithms see on the front ends' output (time shifted).

    ``A' = |H_g| A``, ``a' = |H_a| a``, ``psi' = psi + arg H_a - arg H_g`` (gyro on x, the
    accelerometer on y, :func:`sensor_response`).

    :param motion: the true sculling motion.
    :param front_ends: the gyro's and the accelerometer's front ends.
    :param dt_ns: the tick h, ns.
    """
    gyro = sensor_response(front_ends.gyro, 0, motion.omega, dt_ns)
    accel = sensor_response(front_ends.accel, 1, motion.omega, dt_ns)
    psi = math.remainder(motion.psi + math.atan2(accel.imag, accel.real)
                         - math.atan2(gyro.imag, gyro.real), 2.0 * math.pi)
    return ClassicalSculling(abs(gyro) * motion.amplitude, abs(accel) * motion.accel,
                             motion.omega, psi)


class ScullingDrift(NamedTuple):
    """
    One algorithm's closed-form z velocity drift on a front end's sculling output, m/s^2.

    :param filter_share: the exact integrator's share, ``a' J1(A') cos(psi') cos(c) - a J1(A)
        cos psi`` (c the estimate's angle offset, below), exact in A.
    :param own: the algorithm's own error on the effective motion.
    """

    filter_share: float
    own: float

    @property
    def total(self) -> float:
        """Return the sum of the shares (they add to first order in A)."""
        return self.filter_share + self.own


def filtered_sculling_drift(name: str, motion: ClassicalSculling, front_ends: FrontEnds,
                            dt_ns: int) -> ScullingDrift:
    """
    Return the closed-form drift of algorithm ``name`` on the front ends' sculling output.

    :param name: one of :data:`SCULLING_NAMES`.
    :param motion: the true sculling motion.
    :param front_ends: the gyro's and the accelerometer's front ends.
    :param dt_ns: the tick h, ns.
    """
    seen = effective_sculling(motion, front_ends, dt_ns)
    gyro = sensor_response(front_ends.gyro, 0, motion.omega, dt_ns)
    # The estimate starts at the true attitude, so its angle is the filtered one less its
    # value at 0: a constant offset c that turns the rectified velocity by c about x.
    offset = abs(gyro) * motion.amplitude * math.sin(math.atan2(gyro.imag, gyro.real))
    share = seen.rectified_rate() * math.cos(offset) - motion.rectified_rate()
    return ScullingDrift(share, own_sculling_error(name, seen, dt_ns))


def measured_sculling_drifts(algorithms: Iterable[StrapdownAlgorithm], motion: ClassicalSculling,
                             front_ends: FrontEnds, dt_ns: int, first: int,
                             last: int) -> Dict[str, float]:
    """
    Return each algorithm's measured z velocity drift on the front ends' output, m/s^2.

    The algorithms read the front ends' exact noiseless output of the motion (a sensor without
    one: the exact means) from the true state at tick 0, in a frame without gravity or Earth
    rate; the drift is ``(e(last) - e(first)) / (t_last - t_first)``, e the z velocity error
    against the exact truth ``a J1(A) cos(psi) t`` there (whole periods, where the body is back
    at rest and the truth's periodic part vanishes); starting at ``first`` leaves out the
    first update's start-up (sculling_prev's zero previous increments).

    :param algorithms: the strapdown algorithms.
    :param motion: the sculling motion.
    :param front_ends: the gyro's and the accelerometer's front ends.
    :param dt_ns: the tick h, ns.
    :param first: the first measuring tick, >= 1.
    :param last: the last, > first; both whole periods and multiples of every algorithm's N.
    :raises ParameterError: naming ``first`` or ``last`` off a whole period or update end.
    """
    dt_ns = require_int('dt_ns', dt_ns, 1, 10**12, 'ns')
    first = require_int('first', first, 1, 10**9)
    last = require_int('last', last, first + 1, 10**9)
    algorithms = list(algorithms)
    for name, tick in (('first', first), ('last', last)):
        periods = motion.omega * ns_to_seconds(tick * dt_ns) / (2.0 * math.pi)
        if abs(periods - round(periods)) > WHOLE_PERIOD * max(1.0, periods) or any(
                tick % a.samples for a in algorithms):
            raise ParameterError(name, tick, 'a tick at a whole sculling period and a whole '
                                 'number of updates of every algorithm')
    rate, force = motion.harmonics()
    output = FrontEnds(front_ends.gyro or FrontEnd('integrating'),
                       front_ends.accel or FrontEnd('integrating')).output(rate, force, dt_ns)
    initial = NavigationStates(numpy.array([1.0, 0.0, 0.0, 0.0]), numpy.zeros(3),
                               numpy.zeros(3))
    frame = local_frame(0.0, earth_rate=0.0, gravity=0.0)
    propagators = [StrapdownPropagator(a, initial, frame, dt_ns) for a in algorithms]
    at = {a.name: {} for a in algorithms}
    length = ns_to_seconds(dt_ns)
    for start in range(1, last + 1, BLOCK):
        ticks = numpy.arange(start, min(start + BLOCK, last + 1), dtype=numpy.int64)
        starts, ends = (ticks - 1) * dt_ns, ticks * dt_ns
        dtheta = output.values(output.rate, output.rate_output, starts, ends) * length
        dv = output.values(output.force, output.force_output, starts, ends) * length
        for propagator in propagators:
            updates = propagator.feed(dtheta, dv)
            for tick in (first, last):
                index = numpy.flatnonzero(updates.ticks == tick)
                if len(index):
                    at[propagator.algorithm.name][tick] = updates.states.velocities[index[0], 2]
    seconds = ns_to_seconds((last - first) * dt_ns)
    return {name: (values[last] - values[first]) / seconds - motion.rectified_rate()
            for name, values in at.items()}
