"""
The coning drift of a strapdown algorithm fed through a band-limited front end, closed form.

Classical coning (docs/model.md §4) has the body rate ``w(t) = R_x(W t) w_0``, ``w_0 = (c, 0,
B)``, ``c = -2 W sin^2(a/2)``, ``B = W sin a``. A gyro front end of response ``H`` (the same on
y and z) scales the transverse part by ``G = |H(jW)|`` and delays it by its phase, and the axial
constant by ``H_x(0)``: the filtered rate is ``R_x(W t - phi) (H_x(0) c, 0, G B)``, whose exact
attitude is ``q(0) o exp(t u / 2) o exp(-W t e_x / 2)`` with ``u = R_x(-phi) (H_x(0) c, 0, G B)
+ W e_x``. At whole cone periods the truth is back at ``q(0)``, so even an exact integrator of
the filtered rate is off by the angle ``t (|W| - |u|)`` about the cone axis: the filter's
pseudo-coning (docs/front_end.md §10). A sampled output's increments ``h F(t_n)`` are the
exact increments of the series ``F`` advanced by ``h / 2`` and amplified by ``(W h / 2) /
sin(W h / 2)``, so the same form holds with that factor in ``G``. An N-sample algorithm on these
increments adds its own coning drift (``CONING_DRIFT``) on the effective cone of transverse
amplitude ``G B``; to leading order the two add.
"""

import math
from typing import NamedTuple

import numpy

from .attitude import ALGORITHMS, CONING_DRIFT
from ..algebra.timebase import ns_to_seconds
from ..errors import ParameterError, quoted, require_int, require_real
from ..imu.front_end_output import FrontEnd

#: Relative difference allowed between the y and z gains of one cone (their rounding).
SAME_GAIN = 1e-12


class ConeGains(NamedTuple):
    """
    What a front end does to a cone: the gain of its axial constant and of its transverse part.

    :param axial: ``H_x(0)``, the x axis' DC gain (1 for every low pass).
    :param transverse: ``G = |H(jW)|`` on y and z, times the sampled output's ``(W h / 2) /
        sin(W h / 2)``.
    """

    axial: float
    transverse: float


def _frequency(omega: float) -> float:
    omega = require_real('omega', omega, unit='rad/s')
    if omega == 0.0:
        raise ParameterError('omega', omega, 'a finite nonzero cone frequency, rad/s')
    return omega


def cone_gains(front_end: FrontEnd, omega: float, dt_ns: int) -> ConeGains:
    """
    Return the gains a gyro front end applies to a cone of frequency ``omega`` (about x).

    :param front_end: the gyro's front end.
    :param omega: the cone frequency W, rad/s, nonzero.
    :param dt_ns: the tick (the output interval), ns.
    :raises ParameterError: naming ``bandwidth_hz`` when y and z filter differently (the
        filtered motion is then no cone), or ``omega`` at a multiple of the sampling rate.
    """
    omega = _frequency(omega)
    dt_ns = require_int('dt_ns', dt_ns, 1, 10**12, 'ns')
    frequency = numpy.array([abs(omega)])
    gains = []
    for axis in (1, 2):
        response = front_end.response(axis, dt_ns)
        gains.append(1.0 if response is None else float(abs(response.response(frequency)[0])))
    if abs(gains[0] - gains[1]) > SAME_GAIN * max(gains):
        raise ParameterError('bandwidth_hz', front_end.bandwidth_hz,
                             'the same filter on y and z, so the filtered motion is a cone')
    axial_response = front_end.response(0, dt_ns)
    axial = 1.0 if axial_response is None else float(
        axial_response.response(numpy.zeros(1))[0].real)
    transverse = gains[0]
    if front_end.output == 'sampled':
        half = 0.5 * abs(omega) * ns_to_seconds(dt_ns)
        if abs(math.sin(half)) < 1e-9 * half:
            raise ParameterError('omega', omega, 'a cone frequency off the multiples of the '
                                 f'sampling rate 2 pi / {quoted(ns_to_seconds(dt_ns))} s')
        transverse *= half / math.sin(half)
    return ConeGains(axial, transverse)


def pseudo_coning_drift(alpha: float, omega: float, gains: ConeGains) -> float:
    """
    Return the exact drift rate of an exact integrator of the filtered cone, rad/s.

    ``|W| (1 - sqrt((1 - 2 H0 sin^2(a/2))^2 + G^2 sin^2 a))``: the error angle about the cone
    axis over whole cone periods divided by their time; positive when the estimate turns less
    than the truth (a low pass, ``G < 1``), negative for ``G > 1`` (a sampled output whose
    ``1 / sinc`` outweighs its filter's loss).

    :param alpha: the cone half-angle a, rad.
    :param omega: the cone frequency W, rad/s, nonzero.
    :param gains: the front end's gains at W (:func:`cone_gains`).
    """
    alpha = require_real('alpha', alpha, 0.0, math.pi, 'rad')
    rate = abs(_frequency(omega))
    axial = 1.0 - 2.0 * gains.axial * math.sin(0.5 * alpha) ** 2
    return rate * (1.0 - math.sqrt(axial * axial + (gains.transverse * math.sin(alpha)) ** 2))


def pseudo_coning_leading(alpha: float, omega: float, gains: ConeGains) -> float:
    """
    Return the leading term of :func:`pseudo_coning_drift` at small ``alpha`` (H0 = 1), rad/s.

    ``|W| sin^2(a) (1 - G^2) / 2``; for a first-order low pass ``1 - G^2 = sin^2(phi)``, phi
    its phase lag at W.

    :param alpha: the cone half-angle a, rad.
    :param omega: the cone frequency W, rad/s, nonzero.
    :param gains: the front end's gains at W (:func:`cone_gains`).
    """
    alpha = require_real('alpha', alpha, 0.0, math.pi, 'rad')
    return 0.5 * abs(_frequency(omega)) * math.sin(alpha) ** 2 * (1.0 - gains.transverse ** 2)


def algorithm_coning_drift(name: str, alpha: float, omega: float, gains: ConeGains,
                           dt_ns: int) -> float:
    """
    Return algorithm ``name``'s own leading coning drift on the filtered cone, rad/s.

    ``k G^2 sin^2(a) |W| (|W| T)^p`` with ``(k, p) = CONING_DRIFT[name]``, ``T = N h``: the
    textbook drift (docs/model.md §12) of the effective cone of transverse amplitude ``G W sin
    a``.

    :param name: an algorithm of ``CONING_DRIFT``.
    :param alpha: the cone half-angle a, rad.
    :param omega: the cone frequency W, rad/s, nonzero.
    :param gains: the front end's gains at W (:func:`cone_gains`).
    :param dt_ns: the tick h, ns.
    :raises ParameterError: for an algorithm without a coning drift of its own in the table.
    """
    if name not in CONING_DRIFT:
        raise ParameterError('algorithm', name, 'one of ' + ', '.join(CONING_DRIFT))
    alpha = require_real('alpha', alpha, 0.0, math.pi, 'rad')
    rate = abs(_frequency(omega))
    k, p = CONING_DRIFT[name]
    dt_ns = require_int('dt_ns', dt_ns, 1, 10**12, 'ns')
    interval = ns_to_seconds(ALGORITHMS[name].samples * dt_ns)
    return k * (gains.transverse * math.sin(alpha)) ** 2 * rate * (rate * interval) ** p


def filtered_coning_drift(name: str, alpha: float, omega: float, front_end: FrontEnd,
                          dt_ns: int) -> float:
    """
    Return the total leading drift of algorithm ``name`` on a front end's coning output, rad/s.

    The exact pseudo-coning plus the algorithm's own drift on the effective cone; the sum
    neglects relative terms of order ``alpha^2`` and ``(W T)^2`` of the algorithm's part.

    :param name: an algorithm of ``CONING_DRIFT``.
    :param alpha: the cone half-angle a, rad.
    :param omega: the cone frequency W, rad/s, nonzero.
    :param front_end: the gyro's front end.
    :param dt_ns: the tick h, ns.
    """
    gains = cone_gains(front_end, omega, dt_ns)
    return (pseudo_coning_drift(alpha, omega, gains)
            + algorithm_coning_drift(name, alpha, omega, gains, dt_ns))
