"""
The front end's responses against scipy.signal, and its filtered series against filtering.

Each response is compared, at 20 frequencies, with scipy's ``freqs`` (analog) or ``freqz``
(digital) from independently built numerator and denominator coefficients; :func:`filtered`
is compared with the filter's ODE integrated numerically and with a direct convolution.
"""

import json
import math
import subprocess
import sys

import numpy
import pytest
from quat_ref_node.core.algebra.trig_series import Harmonics
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.core.imu.front_end import (ButterworthLowPass, Cascade, Cic, filtered,
                                              FirFilter, FirstOrderLowPass, MovingAverage,
                                              SecondOrderLowPass)
from quat_ref_node.core.imu.front_end_output import FrontEnd, FrontEnds
from quat_ref_node.core.motion.models import make_model
from scipy import integrate, signal

BANDWIDTH_HZ = 7.5
SAMPLE_RATE_HZ = 1000.0
#: 20 angular frequencies from 0 to well past the bandwidth and the Nyquist frequency, rad/s.
FREQUENCIES = numpy.concatenate(([0.0], numpy.geomspace(0.1, 9000.0, 19)))
FIR = (0.1, -0.25, 0.6, 0.3, 0.05, -0.02)


#: The gain under which a FIR's error is measured against this floor instead of |H|: near a
#: zero of H (a CIC's notch) the sum of the taps cancels, in scipy's sum as in ours.
DIGITAL_FLOOR = 1e-4


def relative_error(actual, expected, floor: float) -> float:
    """
    Return ``max |actual - expected| / max(|expected|, floor)``: bounds gain and phase errors.

    :param actual: the module's responses.
    :param expected: scipy's.
    :param floor: the smallest denominator (0 for analog responses: relative everywhere).
    """
    scale = numpy.maximum(numpy.abs(expected), floor)
    return float(numpy.max(numpy.abs(actual - expected) / scale))


def analog(b, a):
    """Return scipy's ``freqs`` of ``b / a`` at :data:`FREQUENCIES`."""
    return signal.freqs(b, a, worN=FREQUENCIES)[1]


def digital(b):
    """Return scipy's ``freqz`` of the FIR ``b`` at :data:`FREQUENCIES`, normalised to T."""
    return signal.freqz(b, worN=FREQUENCIES / SAMPLE_RATE_HZ)[1]


WC = 2.0 * math.pi * BANDWIDTH_HZ
CASES = [
    (FirstOrderLowPass(BANDWIDTH_HZ), lambda: analog([WC], [1.0, WC])),
    (SecondOrderLowPass(BANDWIDTH_HZ, 0.35),
     lambda: analog([WC * WC], [1.0, 2.0 * 0.35 * WC, WC * WC])),
    (MovingAverage(8, SAMPLE_RATE_HZ), lambda: digital(numpy.full(8, 1.0 / 8))),
    (FirFilter(FIR, SAMPLE_RATE_HZ), lambda: digital(FIR)),
    (Cic(3, 5, SAMPLE_RATE_HZ),
     lambda: digital(numpy.convolve(numpy.convolve(numpy.ones(5), numpy.ones(5)),
                                    numpy.ones(5)) / 125.0)),
    (Cascade([FirstOrderLowPass(BANDWIDTH_HZ), FirFilter(FIR, SAMPLE_RATE_HZ)]),
     lambda: analog([WC], [1.0, WC]) * digital(FIR)),
] + [(ButterworthLowPass(BANDWIDTH_HZ, n),
      lambda n=n: analog(*signal.butter(n, WC, analog=True))) for n in range(1, 9)]


@pytest.mark.parametrize('response, reference', CASES, ids=lambda c: repr(c)[:40])
def test_each_response_matches_scipy(response, reference):
    """Gain and phase at 20 frequencies within 1e-12 relative of scipy.signal (FIR: floored)."""
    floor = 0.0 if isinstance(response, (FirstOrderLowPass, SecondOrderLowPass,
                                         ButterworthLowPass)) else DIGITAL_FLOOR
    assert relative_error(response.response(FREQUENCIES), reference(), floor) < 1e-12


def test_the_butterworth_gain_is_minus_3_db_at_the_bandwidth():
    """``|H(j wc)|^2 = 1/2`` for every order: the bandwidth is the -3 dB point."""
    gains = [abs(ButterworthLowPass(BANDWIDTH_HZ, n).response(numpy.array(WC))) ** 2
             for n in range(1, 9)]
    assert numpy.allclose(gains, 0.5, rtol=0.0, atol=1e-14)


def coning_rate() -> Harmonics:
    """Return the coning model's rate: a constant x and two components at Omega."""
    return make_model('coning', {'alpha': 0.4, 'omega': 9.0}).rate_harmonics()


def test_a_first_order_filtered_rate_matches_its_ode():
    """``y' = wc (u - y)`` from the steady state at t = 0, integrated, gives the series."""
    rate = coning_rate()
    bandwidth_hz = 0.8
    wc = 2.0 * math.pi * bandwidth_hz
    output = filtered(rate, FirstOrderLowPass(bandwidth_hz))
    times_ns = numpy.arange(0, 5_000_000_001, 12_345_679, dtype=numpy.int64)
    times = times_ns * 1e-9
    solution = integrate.solve_ivp(
        lambda t, y: wc * (rate.evaluate(numpy.array([t]))[0] - y), (0.0, times[-1]),
        output.evaluate_ns(times_ns[:1])[0], method='DOP853', t_eval=times, rtol=1e-12,
        atol=1e-14)
    assert solution.success
    expected = solution.y.T
    assert numpy.max(numpy.abs(output.evaluate_ns(times_ns) - expected)) < 1e-9
    # the filter matters: unfiltered, the y and z rates differ by far more than that
    assert numpy.max(numpy.abs(rate.evaluate_ns(times_ns) - expected)) > 0.1


def test_a_fir_filtered_rate_matches_the_convolution_of_its_samples():
    """After the first taps (the transient), the series at the ticks is the convolution."""
    parameters = {'k1': 3.0, 'k2': 50.0, 'k3': 110.0, 'eta': 0.6, 'xi': 0.8}
    rate = make_model('three_frequency', parameters).rate_harmonics()
    dt_ns = round(1e9 / SAMPLE_RATE_HZ)
    first, count = 100, 4000
    inputs = rate.evaluate_ticks(first - len(FIR) + 1, count + len(FIR) - 1, dt_ns)
    expected = numpy.stack([numpy.convolve(inputs[:, c], FIR, mode='valid')
                            for c in range(inputs.shape[1])], axis=1)
    output = filtered(rate, FirFilter(FIR, SAMPLE_RATE_HZ)).evaluate_ticks(first, count, dt_ns)
    assert numpy.max(numpy.abs(output - expected)) < 1e-12 * numpy.max(numpy.abs(inputs))
    assert numpy.max(numpy.abs(inputs[len(FIR) - 1:] - expected)) > 0.1


def test_a_constant_is_scaled_by_the_dc_gain():
    """A constant becomes ``H(0)`` times itself; a unit-gain low pass leaves coning's x rate."""
    series = Harmonics(numpy.array([[0], [1]]), [2.0], numpy.array([[1.5], [0.2]]),
                       numpy.array([[0.0], [0.7]]))
    output = filtered(series, FirFilter(FIR, SAMPLE_RATE_HZ))
    assert output.cos_coefficients[0, 0] == pytest.approx(1.5 * sum(FIR), rel=1e-15)
    rate = coning_rate()
    low_passed = filtered(rate, ButterworthLowPass(0.1, 4))
    times_ns = numpy.arange(0, 10**10, 10**8, dtype=numpy.int64)
    constant = -9.0 * (1.0 - math.cos(0.4))
    assert numpy.allclose(low_passed.evaluate_ns(times_ns)[:, 0], constant, rtol=1e-14)


@pytest.mark.parametrize('build, name, allowed', [
    (lambda: FirstOrderLowPass(0.0), 'bandwidth_hz', '> 0 Hz'),
    (lambda: FirstOrderLowPass(float('nan')), 'bandwidth_hz', '> 0 Hz'),
    (lambda: ButterworthLowPass(1.0, 9), 'order', '[1, 8]'),
    (lambda: ButterworthLowPass(1.0, 2.0), 'order', '[1, 8]'),
    (lambda: SecondOrderLowPass(1.0, -0.5), 'damping', '> 0'),
    (lambda: MovingAverage(0, 100.0), 'taps', '[1, 65536]'),
    (lambda: MovingAverage(4, -1.0), 'sample_rate_hz', '> 0 Hz'),
    (lambda: FirFilter((), 100.0), 'coefficients', '1 to 65536'),
    (lambda: FirFilter((1.0, 'x'), 100.0), 'coefficients[1]', 'real'),
    (lambda: Cic(0, 4, 100.0), 'order', '[1, 8]'),
    (lambda: Cic(2, 0, 100.0), 'decimation', '[1, 65536]'),
    (lambda: Cascade([]), 'stages', 'non-empty'),
    (lambda: Cascade([FirstOrderLowPass(1.0), 3.0]), 'stages[1]', 'frequency response'),
])
def test_bad_parameters_are_refused_by_name_and_range(build, name, allowed):
    """Each check raises a ParameterError that names the parameter and its range."""
    with pytest.raises(ParameterError) as error:
        build()
    assert error.value.name == name and allowed in error.value.allowed


def test_importing_the_front_end_loads_neither_rclpy_nor_scipy():
    """The module is pure numpy."""
    code = ('import sys, quat_ref_node.core.imu.front_end; '
            "print(sorted(m for m in ('rclpy', 'scipy') if m in sys.modules))")
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            check=True, timeout=60)
    assert result.stdout.strip() == '[]'


@pytest.mark.parametrize('values, name, allowed', [
    ({}, 'output', 'integrating, sampled'),
    ({'output': 'mean'}, 'output', 'integrating, sampled'),
    ({'output': 'sampled', 'analog': 'bessel'}, 'analog', 'butterworth'),
    ({'output': 'sampled', 'analog': 'first_order'}, 'bandwidth_hz', 'three (x, y, z)'),
    ({'output': 'sampled', 'bandwidth_hz': 3.0}, 'bandwidth_hz', 'analog none'),
    ({'output': 'sampled', 'digital': 'cic'}, 'sample_rate_hz', 'whole multiple'),
    ({'output': 'sampled', 'sample_rate_hz': 100.0}, 'sample_rate_hz', 'digital none'),
    ({'output': 'sampled', 'digital': 'fir', 'sample_rate_hz': 100.0}, 'fir_coefficients',
     '1 to 65536'),
    ({'output': 'sampled', 'fir_coefficients': (1.0,)}, 'fir_coefficients', 'digital fir'),
    ({'output': 'sampled', 'cic_order': 0}, 'cic_order', '[1, 8]'),
    ({'output': 'sampled', 'taps': 3}, 'taps', 'a front-end field'),
])
def test_a_bad_front_end_is_refused_by_field(values, name, allowed):
    """FrontEnd.of names the field and its range."""
    with pytest.raises(ParameterError) as error:
        FrontEnd.of(values)
    assert error.value.name == name and allowed in error.value.allowed


def test_the_internal_rate_must_divide_into_whole_ticks():
    """1 kHz: M = 10 at 10 ms ticks, 3 at 3 ms; 2.5 ms is 2.5 internal periods: refused."""
    front_end = FrontEnd('sampled', digital='cic', sample_rate_hz=1000.0)
    assert front_end.decimation(10_000_000) == 10
    assert front_end.decimation(3_000_000) == 3
    with pytest.raises(ParameterError) as error:
        front_end.decimation(2_500_000)
    assert error.value.name == 'sample_rate_hz' and 'whole number of internal periods' \
        in error.value.allowed
    with pytest.raises(ParameterError) as error:
        FrontEnds(accel=front_end).check(1_234_567)
    assert error.value.name == 'accel.sample_rate_hz'


def test_the_front_ends_description_rebuilds_them():
    """description() -> from_description(): equal front ends, through JSON too."""
    front_ends = FrontEnds(FrontEnd('sampled', 'butterworth', (1.0, 2.0, 3.0), order=5,
                                    digital='fir', sample_rate_hz=400.0,
                                    fir_coefficients=(0.5, 0.5)),
                           FrontEnd('integrating', 'second_order', 4.0, damping=0.3))
    data = json.loads(json.dumps(front_ends.description()))
    assert FrontEnds.from_description(data) == front_ends
    assert FrontEnds.from_description({'gyro': data['gyro']}).accel is None


def test_per_axis_bandwidths_filter_each_axis_by_its_own():
    """Three bandwidths: the z column is the single-bandwidth filter's z column, and so on."""
    rate = coning_rate()
    dt_ns = 10_000_000
    three = FrontEnd('sampled', 'first_order', (0.5, 1.0, 2.0)).series(rate, dt_ns)
    for axis, bandwidth in enumerate((0.5, 1.0, 2.0)):
        one = filtered(rate, FirstOrderLowPass(bandwidth))
        assert numpy.array_equal(three.cos_coefficients[:, axis], one.cos_coefficients[:, axis])
        assert numpy.array_equal(three.sin_coefficients[:, axis], one.sin_coefficients[:, axis])


def test_importing_the_front_end_output_loads_neither_rclpy_nor_scipy():
    """The front ends and their output are pure numpy too."""
    code = ('import sys, quat_ref_node.core.imu.front_end_output; '
            "print(sorted(m for m in ('rclpy', 'scipy') if m in sys.modules))")
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            check=True, timeout=60)
    assert result.stdout.strip() == '[]'
