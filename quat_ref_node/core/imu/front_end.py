"""
The band-limited front end of an IMU, exact: filters' frequency responses on a trig series.

A linear time-invariant filter maps, in steady state, ``A cos(f t) + B sin(f t)`` to
``Re[(A - iB) H(jf) exp(i f t)]``: the same frequency, cosine coefficient ``Re((A - iB) H)``
and sine coefficient ``-Im((A - iB) H)``; a constant is scaled by ``H(0)``. :func:`filtered`
applies that rule to :class:`~quat_ref_node.core.algebra.trig_series.Harmonics`, so that a
filtered rate is a finite series evaluated as exactly as the unfiltered one (docs/front_end.md).
The responses are written out from their formulas; front_end_output.py builds each sensor's
chain of them and its output, which the stream's front-end stage gives.
"""

from dataclasses import dataclass
import math
from typing import Protocol, runtime_checkable, Sequence, Tuple

import numpy
from numpy.typing import NDArray

from quat_ref_node.core.algebra.trig_series import Harmonics
from quat_ref_node.core.errors import ParameterError, require_int, require_real

#: The highest Butterworth order.
MAX_BUTTERWORTH_ORDER = 8
#: The highest CIC order.
MAX_CIC_ORDER = 8
#: The most taps of a moving average or FIR filter, and the largest CIC decimation.
MAX_TAPS = 65536


@runtime_checkable
class FrequencyResponse(Protocol):
    """A linear time-invariant filter, known by its frequency response."""

    def response(self, frequencies_rad_s: NDArray[numpy.float64]) -> NDArray[numpy.complex128]:
        """
        Return ``H(j f)`` at each angular frequency.

        :param frequencies_rad_s: f, rad/s, any shape.
        :returns: the complex responses, the shape of ``frequencies_rad_s``.
        """


def positive_real(name: str, value: object, unit: str) -> float:
    """
    Return ``value`` as a finite float > 0, or raise :class:`ParameterError` naming it.

    :param name: the parameter's name.
    :param value: the candidate value.
    :param unit: its unit, for the message (may be empty).
    """
    allowed = f'a finite real number > 0 {unit}'
    try:
        number = require_real(name, value, unit=unit)
    except ParameterError:
        raise ParameterError(name, value, allowed) from None
    if number <= 0.0:
        raise ParameterError(name, value, allowed)
    return number


def _angular(bandwidth_hz: float) -> float:
    """Return ``2 pi bandwidth``, rad/s."""
    return 2.0 * math.pi * bandwidth_hz


def _laplace(frequencies_rad_s: NDArray[numpy.float64]) -> NDArray[numpy.complex128]:
    """Return ``s = j f`` for each angular frequency f, rad/s."""
    return 1j * numpy.asarray(frequencies_rad_s, dtype=float)


def _fir(coefficients: Sequence[float], sample_rate_hz: float,
         frequencies_rad_s: NDArray[numpy.float64]) -> NDArray[numpy.complex128]:
    """Return ``sum_k h_k exp(-j f k T)``, ``T = 1 / sample_rate``."""
    angles = numpy.asarray(frequencies_rad_s, dtype=float)[..., None] / sample_rate_hz
    taps = numpy.arange(len(coefficients))
    return numpy.exp(-1j * angles * taps) @ numpy.asarray(coefficients, dtype=float)


@dataclass(frozen=True)
class FirstOrderLowPass:
    """``H(s) = 1 / (1 + s / wc)``, ``wc = 2 pi bandwidth_hz``: the -3 dB point at bandwidth."""

    bandwidth_hz: float

    def __post_init__(self) -> None:
        """Validate the bandwidth (> 0 Hz)."""
        object.__setattr__(self, 'bandwidth_hz', positive_real(
            'bandwidth_hz', self.bandwidth_hz, 'Hz'))

    def response(self, frequencies_rad_s: NDArray[numpy.float64]) -> NDArray[numpy.complex128]:
        """
        Return ``H(j f)``.

        :param frequencies_rad_s: f, rad/s, any shape.
        :returns: the complex responses, the shape of ``frequencies_rad_s``.
        """
        return 1.0 / (1.0 + _laplace(frequencies_rad_s) / _angular(self.bandwidth_hz))


@dataclass(frozen=True)
class ButterworthLowPass:
    """
    The analog Butterworth low pass of order n, ``H(s) = prod_k (-s_k) / (s - s_k)``.

    Its poles are ``s_k = wc exp(i pi (2k + n - 1) / (2n))``, k = 1 .. n, ``wc = 2 pi
    bandwidth_hz``: ``|H(j f)|^2 = 1 / (1 + (f / wc)^(2n))``, -3 dB at the bandwidth.
    """

    bandwidth_hz: float
    order: int

    def __post_init__(self) -> None:
        """Validate the bandwidth (> 0 Hz) and the order (1 .. 8)."""
        object.__setattr__(self, 'bandwidth_hz', positive_real(
            'bandwidth_hz', self.bandwidth_hz, 'Hz'))
        object.__setattr__(self, 'order', require_int('order', self.order, 1,
                                                      MAX_BUTTERWORTH_ORDER))

    def poles(self) -> NDArray[numpy.complex128]:
        """Return the poles s_k, rad/s, all in the left half plane."""
        n = self.order
        k = numpy.arange(1, n + 1)
        return _angular(self.bandwidth_hz) * numpy.exp(1j * math.pi * (2 * k + n - 1) / (2 * n))

    def response(self, frequencies_rad_s: NDArray[numpy.float64]) -> NDArray[numpy.complex128]:
        """
        Return ``H(j f)``.

        :param frequencies_rad_s: f, rad/s, any shape.
        :returns: the complex responses, the shape of ``frequencies_rad_s``.
        """
        poles = self.poles()
        s = _laplace(frequencies_rad_s)[..., None]
        return numpy.prod(-poles / (s - poles), axis=-1)


@dataclass(frozen=True)
class SecondOrderLowPass:
    """``H(s) = wn^2 / (s^2 + 2 zeta wn s + wn^2)``, ``wn = 2 pi bandwidth_hz``, zeta damping."""

    bandwidth_hz: float
    damping: float

    def __post_init__(self) -> None:
        """Validate the natural frequency (> 0 Hz) and the damping (> 0)."""
        object.__setattr__(self, 'bandwidth_hz', positive_real(
            'bandwidth_hz', self.bandwidth_hz, 'Hz'))
        object.__setattr__(self, 'damping', positive_real('damping', self.damping, ''))

    def response(self, frequencies_rad_s: NDArray[numpy.float64]) -> NDArray[numpy.complex128]:
        """
        Return ``H(j f)``.

        :param frequencies_rad_s: f, rad/s, any shape.
        :returns: the complex responses, the shape of ``frequencies_rad_s``.
        """
        wn = _angular(self.bandwidth_hz)
        s = _laplace(frequencies_rad_s)
        return wn * wn / (s * s + 2.0 * self.damping * wn * s + wn * wn)


@dataclass(frozen=True)
class MovingAverage:
    """The boxcar ``y_n = (u_n + ... + u_(n-N+1)) / N`` at the sample rate, unit DC gain."""

    taps: int
    sample_rate_hz: float

    def __post_init__(self) -> None:
        """Validate the taps (1 .. 65536) and the sample rate (> 0 Hz)."""
        object.__setattr__(self, 'taps', require_int('taps', self.taps, 1, MAX_TAPS))
        object.__setattr__(self, 'sample_rate_hz', positive_real(
            'sample_rate_hz', self.sample_rate_hz, 'Hz'))

    def response(self, frequencies_rad_s: NDArray[numpy.float64]) -> NDArray[numpy.complex128]:
        """
        Return ``H(exp(j f T)) = (1 / N) sum_k exp(-j f k T)``, k = 0 .. N-1.

        :param frequencies_rad_s: f, rad/s, any shape.
        :returns: the complex responses, the shape of ``frequencies_rad_s``.
        """
        return _fir([1.0 / self.taps] * self.taps, self.sample_rate_hz, frequencies_rad_s)


@dataclass(frozen=True)
class FirFilter:
    """The FIR filter ``y_n = sum_k h_k u_(n-k)`` at the sample rate."""

    coefficients: Tuple[float, ...]
    sample_rate_hz: float

    def __post_init__(self) -> None:
        """Validate the coefficients (1 .. 65536 finite reals) and the sample rate (> 0 Hz)."""
        values = self.coefficients
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) \
                or not 1 <= len(values) <= MAX_TAPS:
            raise ParameterError('coefficients', values,
                                 f'a sequence of 1 to {MAX_TAPS} finite real numbers')
        object.__setattr__(self, 'coefficients', tuple(
            require_real(f'coefficients[{k}]', h) for k, h in enumerate(values)))
        object.__setattr__(self, 'sample_rate_hz', positive_real(
            'sample_rate_hz', self.sample_rate_hz, 'Hz'))

    def response(self, frequencies_rad_s: NDArray[numpy.float64]) -> NDArray[numpy.complex128]:
        """
        Return ``H(exp(j f T)) = sum_k h_k exp(-j f k T)``, ``T = 1 / sample_rate_hz``.

        :param frequencies_rad_s: f, rad/s, any shape.
        :returns: the complex responses, the shape of ``frequencies_rad_s``.
        """
        return _fir(self.coefficients, self.sample_rate_hz, frequencies_rad_s)


@dataclass(frozen=True)
class Cic:
    """
    The CIC decimator's filter before decimation: a boxcar of R taps raised to the order.

    ``H = ((1 / R) sum_k exp(-j f k T))^order``, k = 0 .. R-1, unit DC gain; ``T`` is the input
    sample interval.
    """

    order: int
    decimation: int
    sample_rate_hz: float

    def __post_init__(self) -> None:
        """Validate the order (1 .. 8), decimation (1 .. 65536) and sample rate (> 0 Hz)."""
        object.__setattr__(self, 'order', require_int('order', self.order, 1, MAX_CIC_ORDER))
        object.__setattr__(self, 'decimation', require_int('decimation', self.decimation, 1,
                                                           MAX_TAPS))
        object.__setattr__(self, 'sample_rate_hz', positive_real(
            'sample_rate_hz', self.sample_rate_hz, 'Hz'))

    def response(self, frequencies_rad_s: NDArray[numpy.float64]) -> NDArray[numpy.complex128]:
        """
        Return ``H(exp(j f T))``.

        :param frequencies_rad_s: f, rad/s, any shape.
        :returns: the complex responses, the shape of ``frequencies_rad_s``.
        """
        boxcar = MovingAverage(self.decimation, self.sample_rate_hz)
        return boxcar.response(frequencies_rad_s) ** self.order


@dataclass(frozen=True)
class Cascade:
    """Filters in series: ``H = prod_i H_i``."""

    stages: Tuple[FrequencyResponse, ...]

    def __post_init__(self) -> None:
        """Validate the stages: 1 or more, each a :class:`FrequencyResponse`."""
        stages = self.stages
        if not isinstance(stages, Sequence) or isinstance(stages, (str, bytes)) or not stages:
            raise ParameterError('stages', stages, 'a non-empty sequence of frequency responses')
        for i, stage in enumerate(stages):
            if not isinstance(stage, FrequencyResponse):
                raise ParameterError(f'stages[{i}]', stage,
                                     'a frequency response (with response(frequencies_rad_s))')
        object.__setattr__(self, 'stages', tuple(stages))

    def response(self, frequencies_rad_s: NDArray[numpy.float64]) -> NDArray[numpy.complex128]:
        """
        Return the product of the stages' responses.

        :param frequencies_rad_s: f, rad/s, any shape.
        :returns: the complex responses, the shape of ``frequencies_rad_s``.
        """
        product = numpy.ones(numpy.shape(frequencies_rad_s), dtype=complex)
        for stage in self.stages:
            product = product * stage.response(frequencies_rad_s)
        return product


def filtered(harmonics: Harmonics, response: FrequencyResponse) -> Harmonics:
    """
    Return the steady-state output of the filter ``response`` driven by ``harmonics``.

    Each term ``A cos(f t) + B sin(f t)`` becomes ``Re[(A - iB) H(jf) exp(i f t)]``: the same
    vectors and base, cosine coefficients ``Re((A - iB) H)``, sine ``-Im((A - iB) H)``.

    :param harmonics: the input functions (e.g. a model's rate harmonics).
    :param response: the filter, applied to every column.
    :returns: the filtered functions, evaluated by the same methods as the input.
    """
    gains = numpy.asarray(response.response(harmonics.frequencies), dtype=complex)
    phasors = (harmonics.cos_coefficients - 1j * harmonics.sin_coefficients) * gains[:, None]
    return Harmonics(harmonics.vectors, harmonics.base, phasors.real, -phasors.imag)
