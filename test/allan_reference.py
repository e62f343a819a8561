"""
Test helper: simulations of the error model at rest and independent Allan-variance references.

The closed forms are written here from IEEE 952 and docs/sensor_errors.md (the Gauss-Markov one
in 40-digit mpmath), never taken from the package; the bounds are allantools' Greenhall
equivalent degrees of freedom and the chi-square interval of statistics_bounds.py, at the
confidence the calling test's family of checks gives each. Imported by
test_sensor_errors_statistics.py, test_allan.py and test_export.py; not a test module itself.
"""

from dataclasses import dataclass
import math
from typing import Callable, Sequence, Tuple

import allantools
import mpmath
import numpy
from numpy.typing import NDArray
from quat_ref_node.core import TickBlock, Timebase
from quat_ref_node.core.imu.error_model import ErrorModelSpec, ImuErrorModel
from quat_ref_node.core.imu.stream import ImuStream, SensorErrors
from statistics_bounds import deviation_interval

DT_NS = 10_000_000
DT = 0.01
#: 360 001 angle samples (one hour at 100 Hz): 99 % half-widths about 2.5 % (white, m = 100).
TICKS = 360_000
BLOCK = 65_536
#: IEEE 952: bias instability B = F / sqrt(2 ln 2 / pi).
IEEE_FACTOR = math.sqrt(2.0 * math.log(2.0) / math.pi)


def zero_truth(first: int, count: int, with_force: bool, dt_ns: int = DT_NS) -> TickBlock:
    """
    Return ticks of a body at rest with no specific force: the measurement is the error.

    :param first: the first tick.
    :param count: the number of ticks.
    :param with_force: whether the block carries a (zero) specific force.
    :param dt_ns: the tick length, ns.
    """
    zeros = numpy.zeros((count, 3))
    return TickBlock(first=first, stamps_ns=Timebase(dt_ns).stamps_ns(first, count),
                     increments=zeros, rates=zeros,
                     quaternions=numpy.tile([1.0, 0.0, 0.0, 0.0], (count, 1)),
                     specific_force=zeros.copy() if with_force else None)


@dataclass(frozen=True)
class ZeroTruth:
    """
    The truth of a body at rest with no specific force, as a truth source of the IMU stream.

    :param timebase: the tick timing.
    :param with_force: whether the blocks carry a (zero) specific force.
    """

    timebase: Timebase
    with_force: bool

    def block(self, first: int, count: int) -> TickBlock:
        """Return ticks ``first ... first+count-1`` at rest (:func:`zero_truth`)."""
        return zero_truth(first, count, self.with_force, self.timebase.dt_ns)


def simulate(spec: ErrorModelSpec, ticks: int = TICKS, with_force: bool = False,
             dt_ns: int = DT_NS):
    """
    Return the model's output for ``ticks`` ticks at rest, concatenated over blocks.

    :param spec: the error model.
    :param ticks: the number of ticks.
    :param with_force: whether the accelerometer is simulated too.
    :param dt_ns: the tick length, ns.
    :returns: a dict of arrays by MeasuredBlock field name, and the model.
    """
    model = ImuErrorModel(spec, Timebase(dt_ns))
    stream = ImuStream(ZeroTruth(Timebase(dt_ns), with_force), [SensorErrors(model)])
    outputs = [block.measured for block in stream.blocks(1, ticks, BLOCK)]
    names = ('measured_increments', 'gyro_bias_mean_rate', 'gyro_bias_rate_at_end',
             'measured_velocity_increments')
    return {name: numpy.concatenate([getattr(o, name) for o in outputs])
            for name in names if getattr(outputs[0], name) is not None}, model


def angle(increments: NDArray[numpy.float64], axis: int) -> NDArray[numpy.float64]:
    """
    Return the cumulative sum (the phase) of one axis, starting at 0.

    :param increments: per-tick increments, (N, 3).
    :param axis: the axis.
    """
    return numpy.concatenate([[0.0], numpy.cumsum(increments[:, axis])])


def greenhall_edf(m: int, alpha: int, samples: int) -> float:
    """
    Return the equivalent degrees of freedom of an overlapping Allan variance (Greenhall).

    :param m: its averaging factor.
    :param alpha: the power-law noise type (see :func:`bounds`).
    :param samples: the number of phase samples.
    """
    return allantools.edf_greenhall(alpha=alpha, d=2, m=m, N=samples, overlapping=True,
                                    modified=False)


def bounds(deviation: float, m: int, alpha: int, samples: int,
           confidence: float) -> Tuple[float, float]:
    """
    Return the Greenhall confidence interval of an overlapping Allan deviation.

    :param deviation: the measured deviation.
    :param m: its averaging factor.
    :param alpha: the power-law noise type that sets the equivalent degrees of freedom (2
        white PM, 0 white FM, -1 flicker FM, -2 random-walk FM).
    :param samples: the number of phase samples.
    :param confidence: the interval's probability.
    """
    return deviation_interval(deviation, greenhall_edf(m, alpha, samples), confidence)


def assert_adev_within_bounds(phase, theory: Callable[[float], float],
                              checks: Sequence[Tuple[int, int]], confidence: float,
                              dt: float = DT):
    """
    Assert the overlapping Allan deviation lies within its Greenhall interval of the theory.

    :param phase: cumulative angle samples, rad (spacing dt).
    :param theory: tau -> closed-form Allan variance.
    :param checks: pairs (m, alpha): averaging factor and the power-law noise type that sets
        the equivalent degrees of freedom (0 white FM, -1 flicker FM, -2 random-walk FM).
    :param confidence: each check's probability (statistics_bounds.check_confidence).
    :param dt: the sample spacing, s.
    """
    taus = [m * dt for m, _ in checks]
    used, devs, _, _ = allantools.oadev(phase, rate=1.0 / dt, data_type='phase', taus=taus)
    assert numpy.allclose(used, taus)
    for (m, alpha), tau, dev in zip(checks, used, devs):
        low, high = bounds(dev, m, alpha, len(phase), confidence)
        expected = math.sqrt(theory(tau))
        assert low <= expected <= high, (
            f'tau = {tau:g} s: ADEV {dev:.5g}, closed form {expected:.5g}, '
            f'{100 * confidence:.4g} % interval [{low:.5g}, {high:.5g}]')


def gauss_markov_avar(sigma: float, tau_c: float, tau: float) -> float:
    """
    Return the Allan variance of a Gauss-Markov rate (sigma, tau_c) at tau.

    Evaluated with 40 digits: at tau << tau_c the bracket cancels to (tau / tau_c)**2 / 3.

    :param sigma: stationary standard deviation.
    :param tau_c: correlation time, s.
    :param tau: averaging time, s.
    """
    with mpmath.workdps(40):
        r = mpmath.mpf(tau_c) / tau
        y = mpmath.mpf(tau) / tau_c
        bracket = 1 - r / 2 * (3 - 4 * mpmath.exp(-y) + mpmath.exp(-2 * y))
        return float(2 * mpmath.mpf(sigma)**2 * r * bracket)


def flicker_avar(floor: float, tau_min: float, tau_max: float, tau: float) -> float:
    """
    Return the Allan variance of the bias-instability sum: one GM per decade.

    :param floor: the Allan-deviation floor F.
    :param tau_min: the span's start, s.
    :param tau_max: the span's end, s.
    :param tau: averaging time, s.
    """
    decades = round(math.log10(tau_max / tau_min)) + 1
    sigma = floor / IEEE_FACTOR * math.sqrt(math.log(10.0) / math.pi)
    return sum(gauss_markov_avar(sigma, tau_min * 10.0**k, tau) for k in range(decades))


def closed_form_alpha(terms, tau: float, dt: float, axis: int = 0) -> int:
    """
    Return the power-law alpha of the closed form's slope at tau (NIST SP 1065).

    :param terms: the sensor's spec.
    :param tau: averaging time, s.
    :param dt: the tick length, s.
    :param axis: the axis.
    """
    slope = (math.log(sensor_avar(terms, tau * 1.01, True, dt, axis))
             - math.log(sensor_avar(terms, tau / 1.01, True, dt, axis))) / (2.0 * math.log(1.01))
    return 2 if slope < -1.5 else 0 if slope < -0.5 else -1 if slope < 0.5 else -2


def sensor_avar(terms, tau: float, with_quantization: bool, dt: float = DT,
                axis: int = 0) -> float:
    """
    Return the closed-form Allan variance of one axis of a sensor's random terms.

    White N**2/tau, flicker (decade GM sum), random walk K**2 tau/3, each Gauss-Markov
    process, the ramp R**2 tau**2/2 and, if asked, the quantization: 3 Q**2/tau**2 (delta,
    Q = q/sqrt(12)) or q_r**2 dt / (12 tau) (rate).

    :param terms: the sensor's spec.
    :param tau: averaging time, s.
    :param with_quantization: whether to include the quantization noise.
    :param dt: the tick length, s.
    :param axis: the axis.
    """
    variance = (terms.noise_density[axis]**2 / tau + terms.random_walk[axis]**2 * tau / 3.0
                + terms.rate_ramp[axis]**2 * tau**2 / 2.0)
    if terms.bias_instability[axis]:
        variance += flicker_avar(terms.bias_instability[axis],
                                 terms.bias_instability_tau_min[axis],
                                 terms.bias_instability_tau_max[axis], tau)
    for process in terms.markov:
        variance += gauss_markov_avar(process.sigma[axis], process.tau[axis], tau)
    quantum = terms.quantum[axis]
    if with_quantization and terms.quantization == 'delta':
        variance += 3.0 * quantum**2 / 12.0 / tau**2
    elif with_quantization and terms.quantization == 'rate':
        variance += quantum**2 / 12.0 * dt / tau
    return variance
