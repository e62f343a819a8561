"""
Allan variance of a sensor's errors, measured and against the error model's closed form.

The measurement behind ``quat_ref allan``: the errors of a run at rest (:func:`simulate_at_rest`,
from the measured-IMU stream) or of a recorded IMU, per sensor and axis the overlapping Allan
deviation (allantools ``oadev``) of the cumulative error, the closed form of
:mod:`.allan_variance` with the band the measured curve falls in at a confidence (Greenhall's
equivalent degrees of freedom and the chi-square interval of NIST SP 1065), and the
coefficients N, B and K read off the curves. allantools is imported only here, when a curve is
measured.
"""

from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy
from numpy.typing import NDArray

from .allan_variance import (allan_variance, allan_variance_slope, averaging_factors,
                             NoiseCoefficients, power_law_alpha, quantization_is_dithered,
                             read_noise_coefficients)
from .sensor_specs import INERTIAL_SENSORS
from .stream import ImuStream
from ..algebra.timebase import ns_to_seconds, Timebase
from ..errors import import_extra

Array = NDArray[numpy.float64]

AXES = 'xyz'
#: The name of what each sensor measures, in the notes.
SENSOR_NAMES = {'gyro': 'gyro', 'accel': 'accelerometer'}
#: Averaging times per decade, and the longest as a fraction of the record (NIST: T / 10).
TAUS_PER_DECADE = 10
LONGEST_TAU_FRACTION = 0.1
#: Ticks computed per block of a run.
BLOCK_TICKS = 65536


@dataclass
class ErrorSeries:
    """
    The error increments to analyse, per sensor, and where they came from.

    :param source: one line on the input.
    :param dt_ns: the tick length, ns.
    :param errors: sensor -> error increments (N, 3): rad (gyro), m/s (accelerometer).
    :param spec: the error model, for the closed form, or None.
    :param notes: what the reader should know (missing truth, no closed form ...).
    :param front_end: the sensors' front ends (a :class:`~.front_end_output.FrontEnds`), or
        None: the closed form's white noise goes through them.
    """

    source: str
    dt_ns: int
    errors: Dict[str, Array]
    spec: Any = None
    notes: List[str] = field(default_factory=list)
    front_end: Any = None


def simulate_at_rest(spec: Any, dt_ns: int, ticks: int,
                     progress: Optional[Callable[[int], None]] = None,
                     front_end: Any = None) -> Dict[str, Array]:
    """
    Return the error increments of an error model for a sensor at rest, level.

    The exact truth of a body at rest is zero rotation and the specific force +g on z; the
    errors are the measured increments minus the exact ones. At rest, scale factor,
    misalignment and g-sensitivity give constant errors, which Allan variance removes.

    :param spec: the :class:`~quat_ref_node.core.imu.error_model.ErrorModelSpec`.
    :param dt_ns: the tick length, ns.
    :param ticks: the number of ticks, from tick 1.
    :param progress: told the ticks done.
    :param front_end: the sensors' front ends (a :class:`~.front_end_output.FrontEnds`), or
        None: their white noise goes through them (the filtered truth at rest is a constant,
        which Allan variance removes: the truth stays unfiltered).
    """
    # Imported here: the error model needs scipy.
    from .error_model import ImuErrorModel

    stream = ImuStream.at_rest(ImuErrorModel(spec, Timebase(dt_ns), front_end=front_end))
    errors = {sensor: numpy.empty((ticks, 3)) for sensor in INERTIAL_SENSORS}
    for block in stream.blocks(1, ticks, BLOCK_TICKS):
        measured = block.measured
        rows = slice(block.first - 1, block.first - 1 + block.count)
        errors['gyro'][rows] = measured.measured_increments - measured.true_increments
        errors['accel'][rows] = (measured.measured_velocity_increments
                                 - measured.true_velocity_increments)
        if progress is not None:
            progress(block.first - 1 + block.count)
    return errors


def varies(values: Array) -> bool:
    """Return True if any column of ``values`` is not constant."""
    return bool(numpy.any(numpy.max(values, axis=0) > numpy.min(values, axis=0)))


def realised_response(realised: Any, true_values: Array) -> Array:
    """Return (T - I) u = s u + M u of a sensor's realised constants, per row."""
    return (true_values * numpy.asarray(realised.scale_factor)
            + true_values @ numpy.transpose(realised.misalignment))


@dataclass
class SensorCurves:
    """
    One sensor's Allan deviations, per axis, and what was read off them.

    :param sensor: ``'gyro'`` or ``'accel'``.
    :param factors: the averaging factors m (tau = m dt).
    :param taus: the averaging times, s.
    :param measured: measured Allan deviation, (T, 3); NaN where it is zero.
    :param coefficients: per axis, N, B and K read off the measured curve.
    :param closed: the closed form, (T, 3), or None without a model.
    :param band_low: the band's lower edge, (T, 3).
    :param band_high: the band's upper edge, (T, 3).
    :param alpha: the power-law noise type behind each edf, (T, 3).
    :param edf: Greenhall's equivalent degrees of freedom, (T, 3).
    :param closed_coefficients: per axis, N, B and K read off the closed form.
    """

    sensor: str
    factors: NDArray[numpy.int64]
    taus: Array
    measured: Array
    coefficients: List[Any]
    closed: Optional[Array] = None
    band_low: Optional[Array] = None
    band_high: Optional[Array] = None
    alpha: Optional[NDArray[numpy.int64]] = None
    edf: Optional[Array] = None
    closed_coefficients: Optional[List[Any]] = None


def allantools_module() -> Any:
    """Return allantools; raise :class:`~..errors.ExtraError` naming its extra if missing."""
    return import_extra('allantools', 'allan', 'the Allan deviation')


def measured_deviation(errors: Array, dt: float, factors: NDArray[numpy.int64],
                       progress: Optional[Callable[[int], None]] = None, done: int = 0) -> Array:
    """
    Return the overlapping Allan deviation of the cumulative errors, per axis.

    The mean error rate is removed before summing: Allan variance ignores a constant rate,
    and the phase keeps its digits.

    :param errors: error increments, (N, 3).
    :param dt: the tick length, s.
    :param factors: averaging factors m.
    :param progress: told the axes done.
    :param done: axes done before these.
    :returns: (T, 3); NaN where the deviation is zero.
    """
    allantools = allantools_module()
    deviation = numpy.empty((len(factors), 3))
    for axis in range(3):
        column = errors[:, axis]
        phase = numpy.concatenate([[0.0], numpy.cumsum(column - numpy.mean(column))])
        _, values, _, _ = allantools.oadev(phase, rate=1.0 / dt, data_type='phase',
                                           taus=factors * dt)
        deviation[:, axis] = numpy.where(values > 0.0, values, numpy.nan)
        if progress is not None:
            progress(done + axis + 1)
    return deviation


def closed_form_band(terms: Any, factors: NDArray[numpy.int64], dt: float, samples: int,
                     confidence: float, front_end: Any = None
                     ) -> Tuple[Array, Array, Array, NDArray[numpy.int64], Array]:
    """
    Return the closed form and the band the measured deviation falls in with ``confidence``.

    At each tau the noise type alpha comes from the closed form's slope (NIST SP 1065), the
    equivalent degrees of freedom from Greenhall's algorithm (allantools ``edf_greenhall``,
    overlapping Allan), and the band from the chi-square law of the measured variance:
    ``sigma**2 chi2 / edf``. It is the set of closed-form values that
    allantools ``confidence_interval`` of the measured deviation would contain.

    :param terms: the sensor's :class:`~quat_ref_node.core.imu.error_model.SensorSpec`.
    :param factors: averaging factors m.
    :param dt: the tick length, s.
    :param samples: the number of phase samples (ticks + 1).
    :param confidence: the band's probability, in (0, 1).
    :param front_end: the sensor's front end (a :class:`~.front_end_output.FrontEnd`), or
        None (see :func:`~.allan_variance.allan_variance_terms`).
    :returns: closed form, band low, band high, alpha, edf; each (T, 3).
    """
    allantools = allantools_module()
    taus = factors * dt
    closed = numpy.sqrt(allan_variance(terms, taus, dt, front_end))
    alpha = power_law_alpha(allan_variance_slope(terms, taus, dt, front_end))
    edf = numpy.empty(closed.shape)
    low, high = numpy.full(closed.shape, numpy.nan), numpy.full(closed.shape, numpy.nan)
    for row, m in enumerate(factors):
        for axis in range(3):
            edf[row, axis] = allantools.edf_greenhall(
                alpha=int(alpha[row, axis]), d=2, m=int(m), N=samples, overlapping=True,
                modified=False)
            if closed[row, axis] > 0.0:
                # (lo, hi) bounds a true value from a measured one; inverted, a measured one.
                lo, hi = allantools.confidence_interval(closed[row, axis], edf[row, axis],
                                                        ci=confidence)
                low[row, axis] = closed[row, axis]**2 / hi
                high[row, axis] = closed[row, axis]**2 / lo
    return closed, low, high, alpha, edf


def _coefficients(taus: Array, deviation: Array) -> List[Any]:
    found = []
    for axis in range(3):
        usable = numpy.isfinite(deviation[:, axis])
        found.append(read_noise_coefficients(taus[usable], deviation[usable, axis])
                     if numpy.count_nonzero(usable) >= 2
                     else NoiseCoefficients(None, None, None))
    return found


def analyse(series: ErrorSeries, confidence: float,
            progress: Optional[Callable[[int], Any]] = None) -> List[SensorCurves]:
    """
    Return the curves of every sensor with a non-zero error.

    :param series: the errors.
    :param confidence: the band's probability.
    :param progress: called with the number of axes to analyse; returns a reporter with
        ``update(done)`` and ``close()``.
    """
    dt = ns_to_seconds(series.dt_ns)
    active = {sensor: errors for sensor, errors in series.errors.items() if varies(errors)}
    for sensor in INERTIAL_SENSORS:
        if sensor not in active:
            series.notes.append(f'{SENSOR_NAMES[sensor]}: no error (constant): nothing to '
                                'analyse')
    reporter = None if progress is None else progress(3 * len(active))
    curves = []
    try:
        for sensor, errors in active.items():
            samples = len(errors) + 1
            factors = averaging_factors(samples, TAUS_PER_DECADE, LONGEST_TAU_FRACTION)
            measured = measured_deviation(errors, dt, factors,
                                          None if reporter is None else reporter.update,
                                          3 * len(curves))
            taus = factors * dt
            curve = SensorCurves(sensor, factors, taus, measured, _coefficients(taus, measured))
            terms = None if series.spec is None else getattr(series.spec, sensor)
            if terms is not None:
                closed, low, high, alpha, edf = closed_form_band(
                    terms, factors, dt, samples, confidence,
                    getattr(series.front_end, sensor, None))
                if numpy.any(closed > 0.0):
                    curve.closed, curve.band_low, curve.band_high = closed, low, high
                    curve.alpha, curve.edf = alpha, edf
                    curve.closed_coefficients = _coefficients(
                        taus, numpy.where(closed > 0.0, closed, numpy.nan))
                else:
                    series.notes.append(f'{SENSOR_NAMES[sensor]}: the error model has no '
                                        'random term: its closed form is zero')
                undithered = [axis for axis, ok in zip(AXES, quantization_is_dithered(terms, dt))
                              if not ok]
                if undithered:
                    series.notes.append(
                        f'{SENSOR_NAMES[sensor]} {", ".join(undithered)}: less than half a '
                        'quantum of white noise per tick: the rounding error is not white, so '
                        'the closed form of its quantization does not hold')
            curves.append(curve)
    finally:
        if reporter is not None:
            reporter.close()
    return curves
