"""
Allan variance of the IMU error model in closed form, and noise coefficients read off a curve.

The Allan variance here is that of the rate (or specific force) averaged over ``tau``, computed
from the phase ``theta_k = sum of the tick increments`` (angle in rad for the gyro, velocity in
m/s for the accelerometer), per axis, at ``tau = m dt``. Every random term of the model
(docs/sensor_errors.md) is the exact integral of its process over the tick, so each closed form
holds at every ``tau = m dt`` and the terms, being independent, add:

=====================  =====================================================================
term                   Allan variance
=====================  =====================================================================
white noise N          N**2 / tau; through a front end that filters, the exact form of
                       :mod:`.band_limited_noise` (docs/front_end.md §12)
``delta`` quantum q    3 Q**2 / tau**2, Q = q / sqrt(12): white angle error (white PM)
``rate`` quantum q_r   (q_r**2 / 12) dt / tau: a white rate error of variance q_r**2 / 12 per
                       tick, which averages over the m = tau / dt ticks of tau
random walk K          K**2 tau / 3
ramp R                 R**2 tau**2 / 2
Gauss-Markov           (sigma**2 / x**2) (2 x - 3 + 4 exp(-x) - exp(-2 x)), x = tau / tau_c,
(sigma, tau_c)         i.e. (2 sigma**2 tau_c / tau) [1 - (tau_c / 2 tau) (3 - 4 exp(-x)
                       + exp(-2 x))]
bias instability F     the sum of its Gauss-Markov processes (``SensorSpec.flicker_processes``)
=====================  =====================================================================

Constant terms (fixed and turn-on bias) and, for a sensor at rest, the scale factor,
misalignment and g-sensitivity add nothing: the second difference of the phase removes a
constant rate. The quantization forms assume the quantizer is dithered by the white noise
(:func:`quantization_is_dithered`); below one half quantum of noise per tick the rounding
error follows the signal and is no longer white.

:func:`read_noise_coefficients` reads N, the IEEE 952 bias instability B and K back off any
Allan deviation curve, measured or closed form, with the range of tau each came from.
"""

from dataclasses import dataclass
import math
from typing import Any, Dict, Optional, Sequence, Tuple

import numpy
from numpy.typing import ArrayLike, NDArray

from .datasheet_units import FLICKER_FLOOR_FACTOR, STANDARD_GRAVITY
from .error_terms import MarkovProcess
from .sensor_specs import SensorSpec
from ..algebra.timebase import NS_PER_S
from ..errors import ParameterError

Array = NDArray[numpy.float64]

#: The terms of :func:`allan_variance_terms`, in the order they are reported.
TERMS = ('white_noise', 'quantization', 'bias_instability', 'markov', 'random_walk',
         'rate_ramp')
#: Below this tau / tau_c the Gauss-Markov form is summed as its series (it cancels there).
_SERIES_BELOW = 1.0
_SERIES_TERMS = 30
#: A slope within this of -1/2, 0 or +1/2 (log-log, Allan deviation) belongs to that region.
SLOPE_TOLERANCE = 0.1
#: Half width, in decades of tau, of the window over which a local slope is fitted.
SLOPE_HALF_WINDOW = 0.25
#: The tau at which each slope line is read, s (IEEE 952: N at 1 s, K at 3 s).
N_TAU = 1.0
K_TAU = 3.0


def _taus(taus: ArrayLike) -> Array:
    values = numpy.asarray(taus, dtype=numpy.float64)
    if values.ndim != 1 or not len(values) or not numpy.all(numpy.isfinite(values)) \
            or numpy.any(values <= 0.0):
        raise ParameterError('taus', taus, 'a non-empty 1-D array of finite averaging times > 0 s')
    return values


def _dt(dt: float) -> float:
    if not isinstance(dt, (int, float)) or not math.isfinite(dt) or dt <= 0.0:
        raise ParameterError('dt', dt, 'a tick length > 0 s')
    return float(dt)


def gauss_markov_allan_variance(sigma: ArrayLike, tau_c: ArrayLike, taus: ArrayLike) -> Array:
    """
    Return the Allan variance of a first-order Gauss-Markov rate at each tau.

    ``(sigma**2 / x**2) g(x)`` with ``x = tau / tau_c`` and ``g(x) = 2 x - 3 + 4 exp(-x) -
    exp(-2 x)``; below x = 1, where the closed form cancels (g ~ 2 x**3 / 3), g / x**2 is summed
    as its series ``sum_{k>=3} (-1)**(k+1) (2**k - 4) x**(k-2) / k!``, so the result keeps full
    precision down to the random-walk limit ``2 sigma**2 tau / (3 tau_c)``.

    :param sigma: stationary standard deviation, per axis (broadcast against ``tau_c``).
    :param tau_c: correlation time, s (> 0).
    :param taus: averaging times, s, shape (T,).
    :returns: shape (T,) + the broadcast shape of ``sigma`` and ``tau_c``.
    """
    taus = _taus(taus)
    sigma = numpy.asarray(sigma, dtype=numpy.float64)
    tau_c = numpy.asarray(tau_c, dtype=numpy.float64)
    x = taus.reshape((-1,) + (1,) * numpy.broadcast(sigma, tau_c).ndim) / tau_c
    small = numpy.minimum(x, _SERIES_BELOW)
    series = numpy.zeros_like(x)
    power = small.copy()  # x**(k - 2) at k = 3
    factorial = 6.0
    for k in range(3, 3 + _SERIES_TERMS):
        series += (-1.0)**(k + 1) * (2.0**k - 4.0) * power / factorial
        power = power * small
        factorial *= k + 1
    large = numpy.maximum(x, _SERIES_BELOW)
    u = -numpy.expm1(-large)  # 1 - exp(-x): g = 2 (x - u) - u**2
    closed = (2.0 * (large - u) - u * u) / (large * large)
    return sigma * sigma * numpy.where(x < _SERIES_BELOW, series, closed)


def _markov_sum(processes: Sequence[MarkovProcess], taus: Array) -> Array:
    total = numpy.zeros((len(taus), 3))
    for process in processes:
        total += gauss_markov_allan_variance(process.sigma, process.tau, taus)
    return total


def _filters_noise(spec: SensorSpec, front_end: Any) -> bool:
    # Whether the white noise goes through a filter (its module needs scipy: loaded then).
    if front_end is None or not any(spec.noise_density):
        return False
    from .band_limited_noise import has_filter
    return has_filter(front_end)


def _white_noise(spec: SensorSpec, taus: Array, dt: float, front_end: Any) -> Array:
    # N**2 / tau, or through a front end the exact form at the nearest tau = m dt.
    if not _filters_noise(spec, front_end):
        return numpy.square(spec.noise_density) / taus[:, None]
    from .band_limited_noise import band_limited_allan_variance
    factors = numpy.maximum(numpy.rint(taus / dt), 1).astype(numpy.int64)
    return band_limited_allan_variance(front_end, spec.noise_density, round(dt * NS_PER_S),
                                       factors)


def allan_variance_terms(spec: SensorSpec, taus: ArrayLike, dt: float,
                         front_end: Any = None) -> Dict[str, Array]:
    """
    Return the closed-form Allan variance of each random term of a sensor, per axis.

    :param spec: the sensor's terms (a :class:`GyroSpec` or :class:`AccelSpec`).
    :param taus: averaging times, s, shape (T,); the forms hold at multiples of ``dt``.
    :param dt: the tick length, s (the ``rate`` quantization term depends on it).
    :param front_end: the sensor's front end (a
        :class:`~.front_end_output.FrontEnd`), or None: through one, the white noise's term is
        :func:`~.band_limited_noise.band_limited_allan_variance` at the nearest multiple of
        ``dt``.
    :returns: term name (:data:`TERMS`) to an array (T, 3); a term that is off is all zeros.
    """
    taus = _taus(taus)
    dt = _dt(dt)
    column = taus[:, None]
    quantum = numpy.asarray(spec.quantum)
    if spec.quantization == 'delta':
        quantization = 3.0 * (quantum * quantum / 12.0) / column**2
    elif spec.quantization == 'rate':
        quantization = (quantum * quantum / 12.0) * dt / column
    else:
        quantization = numpy.zeros((len(taus), 3))
    return {
        'white_noise': _white_noise(spec, taus, dt, front_end),
        'quantization': quantization,
        'bias_instability': _markov_sum(spec.flicker_processes(), taus),
        'markov': _markov_sum(spec.markov, taus),
        'random_walk': numpy.square(spec.random_walk) * column / 3.0,
        'rate_ramp': numpy.square(spec.rate_ramp) * column**2 / 2.0,
    }


def allan_variance(spec: SensorSpec, taus: ArrayLike, dt: float,
                   front_end: Any = None) -> Array:
    """
    Return the closed-form Allan variance of a sensor, per axis: the sum of its terms.

    :param spec: the sensor's terms.
    :param taus: averaging times, s, shape (T,).
    :param dt: the tick length, s.
    :param front_end: the sensor's front end, or None (see :func:`allan_variance_terms`).
    :returns: shape (T, 3), (rad/s)**2 for a gyro, (m/s**2)**2 for an accelerometer.
    """
    return sum(allan_variance_terms(spec, taus, dt, front_end).values())


def allan_variance_slope(spec: SensorSpec, taus: ArrayLike, dt: float,
                         front_end: Any = None) -> Array:
    """
    Return d log(AVAR) / d log(tau) of the closed form at each tau, per axis.

    NIST SP 1065 reads the power-law noise type off this slope (:func:`power_law_alpha`).
    NaN where the closed form is zero (no random term on that axis). Through a front end that
    filters, whose white-noise form holds at multiples of ``dt`` only, the slope is that
    between the neighbouring multiples ``m - 1`` (``m`` at 1) and ``m + 1``.

    :param spec: the sensor's terms.
    :param taus: averaging times, s, shape (T,).
    :param dt: the tick length, s.
    :param front_end: the sensor's front end, or None.
    :returns: shape (T, 3).
    """
    taus = _taus(taus)
    if _filters_noise(spec, front_end):
        factors = numpy.maximum(numpy.rint(taus / dt), 1.0)
        upper, lower = factors + 1.0, numpy.maximum(factors - 1.0, 1.0)
        step = (numpy.log(upper) - numpy.log(lower))[:, None] / 2.0
        above = allan_variance(spec, upper * dt, dt, front_end)
        below = allan_variance(spec, lower * dt, dt, front_end)
    else:
        step = 1.0e-3
        above = allan_variance(spec, taus * math.exp(step), dt)
        below = allan_variance(spec, taus * math.exp(-step), dt)
    with numpy.errstate(divide='ignore', invalid='ignore'):
        return (numpy.log(above) - numpy.log(below)) / (2.0 * step)


def power_law_alpha(slope: ArrayLike) -> NDArray[numpy.int64]:
    """
    Return the power-law noise exponent alpha whose Allan variance has the nearest slope.

    Allan variance ~ tau**mu with mu = -alpha - 1 (NIST SP 1065, Table 5): -2 white (or
    flicker) phase, alpha = 2; -1 white frequency, 0; 0 flicker frequency, -1; +1 random-walk
    frequency, -2 (also used for steeper slopes, a ramp's +2). White phase is taken for the
    slope -2, which is what quantization of the angle gives.

    :param slope: AVAR slopes, any shape (NaN gives white frequency).
    """
    mu = numpy.nan_to_num(numpy.asarray(slope, dtype=numpy.float64), nan=-1.0)
    return numpy.select([mu <= -1.5, mu <= -0.5, mu < 0.5], [2, 0, -1], -2).astype(numpy.int64)


def quantization_is_dithered(spec: SensorSpec, dt: float) -> Tuple[bool, bool, bool]:
    """
    Return, per axis, whether the white noise dithers the quantizer (or there is none).

    The quantization forms assume a rounding error uniform over one quantum and independent
    from tick to tick, which holds when the white noise per tick is at least half a quantum:
    N sqrt(dt) >= q / 2 (``delta``, angle) or N / sqrt(dt) >= q_r / 2 (``rate``).

    :param spec: the sensor's terms.
    :param dt: the tick length, s.
    """
    dt = _dt(dt)
    if spec.quantization == 'none':
        return (True, True, True)
    per_tick = (math.sqrt(dt) if spec.quantization == 'delta' else 1.0 / math.sqrt(dt))
    x, y, z = (density * per_tick >= quantum / 2.0
               for density, quantum in zip(spec.noise_density, spec.quantum))
    return (x, y, z)


def averaging_factors(samples: int, per_decade: int, max_fraction: float) -> NDArray[numpy.int64]:
    """
    Return averaging factors m (tau = m dt) spaced evenly in log, decades included.

    :param samples: the number of phase samples.
    :param per_decade: factors per decade (at least 1).
    :param max_fraction: the largest m as a fraction of ``samples`` (Allan needs 2 m + 1).
    :raises ParameterError: if the phase is too short for m = 1.
    """
    largest = min(int(samples * max_fraction), (samples - 1) // 2)
    if largest < 1:
        raise ParameterError('samples', samples,
                             f'at least {math.ceil(1.0 / max_fraction)} phase samples '
                             f'(tau = dt needs m = 1 <= {max_fraction:g} of them)')
    steps = numpy.arange(0, math.floor(per_decade * math.log10(largest)) + 1)
    spaced = numpy.rint(10.0**(steps / per_decade)).astype(numpy.int64)
    decades = 10**numpy.arange(0, int(math.log10(largest)) + 1, dtype=numpy.int64)
    return numpy.unique(numpy.concatenate([spaced, decades]))


@dataclass(frozen=True)
class FittedCoefficient:
    """
    One noise coefficient read off an Allan deviation curve.

    :param value: the coefficient, SI units (N rad/s/sqrt(Hz), B rad/s, K rad/s**2/sqrt(Hz);
        m/s for rad with an accelerometer).
    :param tau_min: the shortest tau used, s.
    :param tau_max: the longest tau used, s.
    :param points: the number of curve points used.
    """

    value: float
    tau_min: float
    tau_max: float
    points: int


@dataclass(frozen=True)
class NoiseCoefficients:
    """
    N, B and K read off one Allan deviation curve; None where the curve has no such region.

    :param noise_density: N, the -1/2 slope line at tau = 1 s.
    :param bias_instability: B, the flat minimum / 0.6643 (IEEE 952).
    :param random_walk: K, the +1/2 slope line at tau = 3 s.
    """

    noise_density: Optional[FittedCoefficient]
    bias_instability: Optional[FittedCoefficient]
    random_walk: Optional[FittedCoefficient]


def local_slopes(taus: ArrayLike, deviations: ArrayLike,
                 half_window: float = SLOPE_HALF_WINDOW) -> Array:
    """
    Return the log-log slope of a deviation curve at each point.

    The least-squares slope of log(deviation) against log(tau) over the points within
    ``half_window`` decades of each tau (at least its nearest neighbours), so a noisy curve
    does not break a region into pieces.

    :param taus: increasing averaging times, s.
    :param deviations: the deviation at each tau (> 0).
    :param half_window: decades of tau on each side.
    """
    _, log_tau, log_dev = _log_curve(taus, deviations)
    slopes = numpy.empty(len(log_tau))
    for i, center in enumerate(log_tau):
        inside = numpy.abs(log_tau - center) <= half_window * math.log(10.0)
        inside[max(i - 1, 0):i + 2] = True
        x = log_tau[inside] - log_tau[inside].mean()
        slopes[i] = numpy.dot(x, log_dev[inside]) / numpy.dot(x, x)
    return slopes


def _log_curve(taus: ArrayLike, deviations: ArrayLike) -> Tuple[Array, Array, Array]:
    taus = _taus(taus)
    deviations = numpy.asarray(deviations, dtype=numpy.float64)
    if deviations.shape != taus.shape or len(taus) < 2 or numpy.any(numpy.diff(taus) <= 0.0) \
            or not numpy.all(numpy.isfinite(deviations)) or numpy.any(deviations <= 0.0):
        raise ParameterError('deviations', deviations,
                             'finite values > 0, one per tau, at 2 or more increasing taus')
    return taus, numpy.log(taus), numpy.log(deviations)


def _widest_run(taus: Array, selected: NDArray[numpy.bool_]) -> Optional[Tuple[int, int]]:
    """Return (start, stop) of the run of selected points widest in tau, the first if tied."""
    edges = numpy.diff(numpy.concatenate([[0], selected.astype(numpy.int8), [0]]))
    runs = list(zip(numpy.flatnonzero(edges == 1), numpy.flatnonzero(edges == -1)))
    if not runs:
        return None
    return max(runs, key=lambda run: (taus[run[1] - 1] / taus[run[0]], -run[0]))


def _slope_line(taus: Array, log_dev: Array, slopes: Array, target: float,
                tolerance: float, at_tau: float) -> Optional[FittedCoefficient]:
    """Fit the line of slope ``target`` over the widest region of that slope; read it."""
    run = _widest_run(taus, numpy.abs(slopes - target) <= tolerance)
    if run is None:
        return None
    start, stop = run
    # Weights 1/tau: about each point's equivalent degrees of freedom (N / m).
    weights = 1.0 / taus[start:stop]
    offsets = log_dev[start:stop] - target * numpy.log(taus[start:stop])
    intercept = numpy.sum(weights * offsets) / numpy.sum(weights)
    return FittedCoefficient(value=float(math.exp(intercept) * at_tau**target),
                             tau_min=float(taus[start]), tau_max=float(taus[stop - 1]),
                             points=int(stop - start))


def read_noise_coefficients(taus: ArrayLike, deviations: ArrayLike,
                            tolerance: float = SLOPE_TOLERANCE,
                            half_window: float = SLOPE_HALF_WINDOW) -> NoiseCoefficients:
    """
    Read N, B and K off an Allan deviation curve, as IEEE 952 describes.

    - N: over the widest run of points whose local slope is -1/2 within ``tolerance``, the
      line of slope -1/2 through them (least squares in log, points weighted by 1/tau), read
      at tau = 1 s.
    - B: over the widest run of points whose local slope is 0 within ``tolerance`` (the flat
      region), the lowest point divided by sqrt(2 ln 2 / pi) = 0.6643.
    - K: as N, with slope +1/2, read at tau = 3 s.

    The white rate error of ``rate`` quantization has the slope -1/2 too, so N read off a
    rate-quantized sensor is sqrt(N**2 + q_r**2 dt / 12); where terms overlap the flat
    minimum lies above F: a curve dominated by N and K has no flat region of its own, and B
    read there is the rounded bottom between them.

    :param taus: increasing averaging times, s.
    :param deviations: the Allan deviation at each tau (> 0).
    :param tolerance: how far a local slope may be from the region's slope.
    :param half_window: decades of tau on each side of a local slope's fit.
    """
    taus, _, log_dev = _log_curve(taus, deviations)
    slopes = local_slopes(taus, deviations, half_window)
    floor = None
    flat = _widest_run(taus, numpy.abs(slopes) <= tolerance)
    if flat is not None:
        start, stop = flat
        floor = FittedCoefficient(
            value=float(math.exp(numpy.min(log_dev[start:stop])) / FLICKER_FLOOR_FACTOR),
            tau_min=float(taus[start]), tau_max=float(taus[stop - 1]), points=int(stop - start))
    return NoiseCoefficients(
        noise_density=_slope_line(taus, log_dev, slopes, -0.5, tolerance, N_TAU),
        bias_instability=floor,
        random_walk=_slope_line(taus, log_dev, slopes, 0.5, tolerance, K_TAU))


#: Datasheet unit and factor from SI of each coefficient, per sensor.
DATASHEET_UNITS: Dict[Tuple[str, str], Tuple[str, float]] = {
    ('gyro', 'noise_density'): ('deg/sqrt(h)', 180.0 / math.pi * 60.0),
    ('gyro', 'bias_instability'): ('deg/h', 180.0 / math.pi * 3600.0),
    ('gyro', 'random_walk'): ('deg/h/sqrt(h)', 180.0 / math.pi * 3600.0 * 60.0),
    ('accel', 'noise_density'): ('m/s/sqrt(h)', 60.0),
    ('accel', 'bias_instability'): ('ug', 1.0 / (1.0e-6 * STANDARD_GRAVITY)),
    ('accel', 'random_walk'): ('m/s/h/sqrt(h)', 3600.0 * 60.0),
}
#: SI unit of each coefficient, per sensor.
SI_UNITS: Dict[Tuple[str, str], str] = {
    ('gyro', 'noise_density'): 'rad/s/sqrt(Hz)', ('gyro', 'bias_instability'): 'rad/s',
    ('gyro', 'random_walk'): 'rad/s^2/sqrt(Hz)', ('accel', 'noise_density'): 'm/s^2/sqrt(Hz)',
    ('accel', 'bias_instability'): 'm/s^2', ('accel', 'random_walk'): 'm/s^3/sqrt(Hz)',
}


def datasheet_value(sensor: str, coefficient: str, value: float) -> Tuple[float, str]:
    """
    Return a coefficient in SI units as datasheets print it, with the unit.

    Gyro: N in deg/sqrt(h) (angle random walk), B in deg/h, K in deg/h/sqrt(h);
    accelerometer: N in m/s/sqrt(h) (velocity random walk), B in ug, K in m/s/h/sqrt(h).

    :param sensor: ``'gyro'`` or ``'accel'``.
    :param coefficient: ``'noise_density'``, ``'bias_instability'`` or ``'random_walk'``.
    :param value: the coefficient in SI units (:data:`SI_UNITS`).
    :raises ParameterError: for an unknown sensor or coefficient.
    """
    if (sensor, coefficient) not in DATASHEET_UNITS:
        raise ParameterError('coefficient', (sensor, coefficient),
                             'a sensor (gyro, accel) and one of noise_density, '
                             'bias_instability, random_walk')
    unit, factor = DATASHEET_UNITS[sensor, coefficient]
    return value * factor, unit
