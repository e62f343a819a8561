"""
The front end as a stage of the measured-IMU stream, against independent computations.

Gain and phase are measured by a least-squares fit of the stage's output on one tone and
compared with scipy.signal's ``freqs`` and ``freqz``; aliasing by the FFT of a long run; the
integrating output with the filter's ODE integrated numerically (its integral a state of the
same ODE), and a CIC's with scipy's ``lfilter`` of quadratures of the rate.
"""

import dataclasses
import math

import mpmath
import numpy
import pytest
from quat_ref_node.core.algebra.timebase import Timebase
from quat_ref_node.core.algebra.trig_series import Harmonics
from quat_ref_node.core.errors import DescriptionError, ParameterError
from quat_ref_node.core.imu.error_model import ErrorModelDescription, ImuErrorModel, preset
from quat_ref_node.core.imu.front_end_output import FrontEnd, FrontEnds
from quat_ref_node.core.imu.presets import error_model_spec
from quat_ref_node.core.imu.sensor_timing import timing_of
from quat_ref_node.core.imu.stream import FrontEndStage, ImuStream, RestTruth
from quat_ref_node.core.motion.description import ModelDescription
from quat_ref_node.core.motion.models import make_model
from quat_ref_node.parameters import resolve
from scipy import integrate, signal

DT_NS = 10_000_000  # 100 Hz output
OUTPUT_HZ = 1e9 / DT_NS
INTERNAL_HZ = 1000.0  # 10 internal periods per tick
FIR = (0.05, 0.2, 0.35, 0.3, 0.1)
#: 20 frequencies from 0.05 Hz to just under the output's Nyquist frequency, rad/s.
FREQUENCIES = 2.0 * math.pi * numpy.geomspace(0.05, 0.49 * OUTPUT_HZ, 20)


def tone(frequency: float, amplitude: float = 1.0) -> Harmonics:
    """
    Return a body rate of one tone, ``amplitude cos(f t)`` on x, y and z.

    :param frequency: f, rad/s.
    :param amplitude: its amplitude, rad/s.
    """
    return Harmonics(numpy.array([[1]]), [frequency], numpy.full((1, 3), amplitude),
                     numpy.zeros((1, 3)))


def tone_output(front_end: FrontEnd, frequency: float, count: int, amplitude: float = 1.0):
    """Return the stream's front-end rates of ticks 1 .. count for the tone at ``frequency``."""
    output = FrontEnds(gyro=front_end).output(tone(frequency, amplitude), None, DT_NS)
    stream = ImuStream(RestTruth(Timebase(DT_NS)), [FrontEndStage(output)])
    return numpy.concatenate([b.front_end.rates for b in stream.blocks(1, count, 97)])


def fitted_gain(values, frequency: float) -> complex:
    """
    Return ``a - i b`` of the least-squares fit ``a cos(f t_n) + b sin(f t_n)`` at the ticks.

    The basis is computed with mpmath at 30 digits from the exact tick instants, so that
    its phases carry no rounding of ``f t``.

    :param values: the outputs at ticks 1 .. N, one column.
    :param frequency: f, rad/s.
    """
    with mpmath.workdps(30):
        phases = [mpmath.mpf(frequency) * n * DT_NS / 10**9 for n in range(1, len(values) + 1)]
        basis = numpy.array([[float(mpmath.cos(p)), float(mpmath.sin(p))] for p in phases])
    (a, b), *_ = numpy.linalg.lstsq(basis, values, rcond=None)
    return complex(a, -b)


def analog_reference(kind: str, bandwidth_hz: float):
    """Return scipy's analog response at :data:`FREQUENCIES`."""
    wc = 2.0 * math.pi * bandwidth_hz
    if kind == 'first_order':
        b, a = [wc], [1.0, wc]
    elif kind == 'second_order':
        b, a = [wc * wc], [1.0, 2.0 * 0.4 * wc, wc * wc]
    else:
        b, a = signal.butter(4, wc, analog=True)
    return signal.freqs(b, a, worN=FREQUENCIES)[1]


def digital_reference(kind: str):
    """Return scipy's digital response at :data:`FREQUENCIES`, at the internal rate."""
    if kind == 'none':
        return numpy.ones(len(FREQUENCIES))
    taps = FIR if kind == 'fir' else numpy.convolve(numpy.ones(10), numpy.ones(10)) / 100.0
    return signal.freqz(taps, worN=FREQUENCIES / INTERNAL_HZ)[1]


CHAINS = [('first_order', 'none'), ('second_order', 'fir'), ('butterworth', 'cic'),
          ('none', 'cic')]


def chain(analog: str, digital: str, output: str) -> FrontEnd:
    """Return the front end of :data:`CHAINS`: bandwidth 12 Hz, internal rate 1 kHz."""
    return FrontEnd(output, analog, None if analog == 'none' else 12.0, order=4, damping=0.4,
                    digital=digital,
                    sample_rate_hz=None if digital == 'none' else INTERNAL_HZ, cic_order=2,
                    fir_coefficients=FIR if digital == 'fir' else ())


@pytest.mark.parametrize('analog, digital', CHAINS)
def test_the_sampled_gain_and_phase_at_20_frequencies_are_scipys(analog, digital):
    """Fitted gain of the stage's sampled output on one tone = freqs x freqz, to 1e-12."""
    expected = digital_reference(digital) * (
        1.0 if analog == 'none' else analog_reference(analog, 12.0))
    for frequency, reference in zip(FREQUENCIES, expected):
        values = tone_output(chain(analog, digital, 'sampled'), frequency, 300)
        for axis in range(3):
            gain = fitted_gain(values[:, axis], frequency)
            assert abs(gain - reference) < 1e-12 * abs(reference), (frequency, gain, reference)


@pytest.mark.parametrize('analog, digital', CHAINS[:3])
def test_the_integrating_gain_is_scipys_times_the_intervals_mean(analog, digital):
    """Integrating: H x the mean of exp(i f t) over [t - dt, t]: (1 - e^(-i f dt)) / (i f dt)."""
    dt = DT_NS * 1e-9
    mean = (1.0 - numpy.exp(-1j * FREQUENCIES * dt)) / (1j * FREQUENCIES * dt)
    expected = analog_reference(analog, 12.0) * digital_reference(digital) * mean
    for frequency, reference in zip(FREQUENCIES, expected):
        values = tone_output(chain(analog, digital, 'integrating'), frequency, 300)
        gain = fitted_gain(values[:, 2], frequency)
        assert abs(gain - reference) < 1e-12 * abs(reference), (frequency, gain, reference)


def spectrum(values):
    """Return the one-sided amplitude spectrum of a real record (a tone of amplitude A: A)."""
    amplitudes = 2.0 * numpy.abs(numpy.fft.rfft(values)) / len(values)
    amplitudes[0] /= 2.0
    return amplitudes


def test_a_sampled_vibration_above_nyquist_aliases_as_predicted():
    """130 Hz sampled at 100 Hz: a 30 Hz line of amplitude |H(130 Hz)| A, nothing else."""
    count, amplitude = 4000, 0.5  # bins of 0.025 Hz: 30 Hz is bin 1200
    front_end = FrontEnd('sampled', 'first_order', 60.0)
    vibration = 2.0 * math.pi * 130.0
    amplitudes = spectrum(tone_output(front_end, vibration, count, amplitude)[:, 0])
    predicted = amplitude * abs(signal.freqs([2 * math.pi * 60.0], [1.0, 2 * math.pi * 60.0],
                                             worN=[vibration])[1][0])
    line = round(30.0 * count / OUTPUT_HZ)
    assert amplitudes[line] == pytest.approx(predicted, rel=1e-10)
    assert numpy.max(numpy.delete(amplitudes, line)) < 1e-12
    # the integrating output's alias is the interval mean's sinc attenuation of the same line
    integrating = spectrum(tone_output(FrontEnd('integrating', 'first_order', 60.0), vibration,
                                       count, amplitude)[:, 0])
    half = vibration * DT_NS * 1e-9 / 2.0
    sinc = abs(math.sin(half) / half)
    assert integrating[line] == pytest.approx(predicted * sinc, rel=1e-10)
    assert sinc < 0.2  # attenuated five times, not removed


def test_a_tone_at_a_multiple_of_the_output_rate_is_a_dc_alias_sampled_and_zero_integrated():
    """200 Hz at 100 Hz: sampled, every sample the same (DC); integrating, zero to rounding."""
    vibration = 2.0 * math.pi * 200.0
    sampled = tone_output(FrontEnd('sampled'), vibration, 1000)[:, 0]
    assert numpy.allclose(sampled, 1.0, rtol=0.0, atol=1e-12)
    integrating = tone_output(FrontEnd('integrating'), vibration, 1000)[:, 0]
    assert numpy.max(numpy.abs(integrating)) < 1e-14


CONING = {'alpha': 0.4, 'omega': 9.0}
GRAVITY = 9.80665
GYRO_HZ, ACCEL_HZ, ACCEL_DAMPING = 1.5, 2.0, 0.6
SETTLE_S = 6.0  # the ODEs start at rest this long before t = 0: e^(-wc 6 s) < 1e-24


def exact_stream(timing=None) -> ImuStream:
    """Coning with a first-order gyro and second-order accelerometer, integrating, exact."""
    front_ends = FrontEnds(FrontEnd('integrating', 'first_order', GYRO_HZ),
                           FrontEnd('integrating', 'second_order', ACCEL_HZ,
                                    damping=ACCEL_DAMPING))
    timebase = Timebase(DT_NS)
    return ImuStream.of(make_model('coning', CONING), timebase, GRAVITY,
                        errors=ImuErrorModel(error_model_spec('custom', 1), timebase),
                        timing=timing, front_end=front_ends)


def ode_integrals(intervals_ns):
    """
    Return each interval's mean of the ODE-filtered rate and force, by numerical integration.

    State: the first-order output y (3), its integral (3); the second-order output x and x'
    (3 + 3), the integral of x (3). Started at rest, long before 0; the integrals' differences
    over each interval are the quadratures of the filtered values.
    """
    model = make_model('coning', CONING)
    wc, wn = 2 * math.pi * GYRO_HZ, 2 * math.pi * ACCEL_HZ

    def derivative(t, state):
        rate = model.angular_velocity([t])[0]
        force = model.specific_force([t], GRAVITY)[0]
        y, x, v = state[0:3], state[6:9], state[9:12]
        return numpy.concatenate([wc * (rate - y), y, v,
                                  wn * wn * (force - x) - 2 * ACCEL_DAMPING * wn * v, x])

    instants = numpy.unique(numpy.concatenate(intervals_ns)) * 1e-9
    solution = integrate.solve_ivp(derivative, (-SETTLE_S, instants[-1]), numpy.zeros(15),
                                   method='DOP853', t_eval=instants, rtol=1e-12, atol=1e-13)
    assert solution.success
    at = {round(t * 1e9): column for t, column in zip(instants, solution.y.T)}
    starts, ends = intervals_ns
    lengths = (ends - starts)[:, None] * 1e-9
    difference = numpy.array([at[int(b)] - at[int(a)] for a, b in zip(starts, ends)])
    return difference[:, 3:6] / lengths, difference[:, 12:15] / lengths


def test_the_integrating_output_is_the_quadrature_of_the_ode_filtered_values():
    """Ideal clock: each tick's front-end rate and force = the ODE solution's mean over it."""
    block = next(exact_stream().blocks(1, 300))
    ends = DT_NS * numpy.arange(1, 301, dtype=numpy.int64)
    rates, forces = ode_integrals((ends - DT_NS, ends))
    assert numpy.max(numpy.abs(block.front_end.rates - rates)) < 1e-9
    assert numpy.max(numpy.abs(block.front_end.specific_force - forces)) < 1e-8
    # the filters matter, and the errors act on the filtered values
    assert numpy.max(numpy.abs(block.truth.rates - rates)) > 0.1
    assert numpy.array_equal(block.measured.measured_rates, block.front_end.rates)
    assert numpy.array_equal(block.measured.measured_specific_force,
                             block.front_end.specific_force)


def test_with_a_sensor_clock_the_output_covers_the_samples_own_intervals():
    """A drifting, jittering clock: each sample's mean over its interval, by the ODE too."""
    timing = timing_of('mcu_uart', DT_NS, {'frequency_error_ppm': 5000.0,
                                           'jitter_ns': 200_000}, seed=3)
    block = next(exact_stream(timing).blocks(1, 200))
    starts, ends = block.intervals
    assert len(numpy.unique(ends - starts)) > 1  # irregular intervals
    rates, forces = ode_integrals((starts, ends))
    assert numpy.max(numpy.abs(block.front_end.rates - rates)) < 1e-9
    assert numpy.max(numpy.abs(block.front_end.specific_force - forces)) < 1e-8
    assert numpy.array_equal(block.front_end.stamps_ns, block.samples.stamps_ns)


def test_an_integrating_cic_is_the_filtered_internal_increments_summed_over_each_tick():
    """Increments over each 1 ms by quad, through the CIC taps (lfilter), summed per tick."""
    model = make_model('coning', CONING)
    front_end = FrontEnd('integrating', digital='cic', sample_rate_hz=INTERNAL_HZ,
                         cic_order=3)
    output = FrontEnds(gyro=front_end).output(model.rate_harmonics(), None, DT_NS)
    stream = ImuStream(RestTruth(Timebase(DT_NS)), [FrontEndStage(output)])
    ticks = 40
    rates = next(stream.blocks(1, ticks)).front_end.rates
    taps = numpy.convolve(numpy.convolve(numpy.ones(10), numpy.ones(10)), numpy.ones(10))
    taps /= taps.sum()
    history = len(taps)  # internal periods before t = 0 that the filter reaches back to
    internal = numpy.arange(-history, 10 * ticks)  # internal period j covers [j, j + 1] ms
    increments = numpy.array([[integrate.quad(lambda t: model.angular_velocity([t])[0, axis],
                                              j * 1e-3, (j + 1) * 1e-3, epsabs=1e-16,
                                              epsrel=1e-14)[0]
                               for axis in range(3)] for j in internal])
    filtered = signal.lfilter(taps, [1.0], increments, axis=0)[history:]
    expected = filtered.reshape(ticks, 10, 3).sum(axis=1) / (DT_NS * 1e-9)
    assert numpy.max(numpy.abs(rates - expected)) < 1e-11
    assert numpy.max(numpy.abs(rates - model.increments(1, ticks, DT_NS) / 0.01)) > 1e-3


def test_any_block_partition_gives_the_same_bits():
    """Front end, tactical errors and a sensor clock: blocks of 1000, of 7, a first of 3."""
    timebase = Timebase(DT_NS)
    front_ends = FrontEnds(FrontEnd('sampled', 'butterworth', 20.0, order=3, digital='fir',
                                    sample_rate_hz=400.0, fir_coefficients=FIR),
                           FrontEnd('integrating', 'first_order', (5.0, 6.0, 7.0)))
    timing = timing_of('usb_fifo', DT_NS, {}, seed=2)

    def run(block_size, first_block=None):
        stream = ImuStream.of(make_model('coning', CONING), timebase, GRAVITY,
                              errors=ImuErrorModel(preset('tactical', seed=4), timebase),
                              timing=timing, front_end=front_ends)
        blocks = list(stream.blocks(5, 150, block_size, first_block))
        return [numpy.concatenate([getattr(getattr(b, part), name) for b in blocks])
                for part, name in (('front_end', 'rates'), ('front_end', 'specific_force'),
                                   ('measured', 'measured_rates'),
                                   ('measured', 'measured_specific_force'))]

    reference = run(1000)
    for other in (run(7), run(64, 3)):
        for a, b in zip(reference, other):
            assert numpy.array_equal(a, b)


def test_off_leaves_the_stream_as_it_was():
    """Without a front end: no stage added, no front_end on the blocks, sensed = the samples."""
    timebase = Timebase(DT_NS)
    errors = ImuErrorModel(preset('tactical', seed=4), timebase)
    stream = ImuStream.of(make_model('coning', CONING), timebase, GRAVITY, errors=errors)
    assert len(stream.stages) == 1
    block = next(stream.blocks(1, 10))
    assert block.front_end is None and block.sensed is block.truth
    assert resolve({}).front_end is None
    assert 'front_end' not in resolve({}).description(0).to_json()


PARAMETERS = {'model': 'coning', 'alpha': 0.4, 'omega': 9.0, 'dt': 0.01, 'gravity': GRAVITY,
              'error_model': 'tactical', 'front_end.gyro.output': 'sampled',
              'front_end.gyro.analog': 'butterworth', 'front_end.gyro.bandwidth_hz': [8., 9., 10.],
              'front_end.gyro.order': 3, 'front_end.gyro.digital': 'cic',
              'front_end.gyro.sample_rate_hz': 800.0, 'front_end.accel.output': 'integrating',
              'front_end.accel.analog': 'second_order', 'front_end.accel.bandwidth_hz': 4.0,
              'front_end.accel.damping': 0.5}


def test_the_parameters_reach_the_stream_and_the_description_round_trips():
    """Rows -> config -> stream; its description's JSON rebuilds the same stream, bit for bit."""
    config = resolve(PARAMETERS)
    assert config.front_end.gyro.bandwidth_hz == (8.0, 9.0, 10.0)
    assert config.front_end.accel.damping == 0.5
    description = config.description(123)
    parsed = ModelDescription.from_json(description.to_json())
    assert parsed == description
    errors = ErrorModelDescription.from_json(config.error_model().description().to_json())
    published = next(config.imu_stream(123).blocks(1, 50))
    rebuilt = next(ImuStream.from_descriptions(parsed, errors).blocks(1, 50))
    assert numpy.array_equal(published.front_end.rates, rebuilt.front_end.rates)
    assert numpy.array_equal(published.measured.measured_rates, rebuilt.measured.measured_rates)
    assert not numpy.array_equal(published.front_end.rates, published.truth.rates)


@pytest.mark.parametrize('changes, message', [
    ({'front_end.gyro.bandwidth_hz': 5.0, 'front_end.gyro.output': None},
     "'front_end.gyro.output' = None is invalid; expected integrating or sampled, to use "
     'front_end.gyro.analog'),
    ({'error_model': 'none'}, "'front_end.gyro.output' = 'sampled' is invalid; expected unset "
     'with error_model none'),
    ({'front_end.gyro.output': 'mean'}, "'front_end.gyro.output' = 'mean' is invalid; "
     'expected one of integrating, sampled'),
    ({'front_end.gyro.sample_rate_hz': 1234.5}, "'front_end.gyro.sample_rate_hz' = 1234.5 is "
     'invalid; expected a whole multiple (1 to 65536) of the output rate 100.0 Hz: the tick '
     '(10000000 ns) must be a whole number of internal periods'),
    ({'front_end.gyro.bandwidth_hz': [1.0, 2.0]}, "'front_end.gyro.bandwidth_hz' = [1.0, 2.0] "
     'is invalid; expected a number > 0 Hz, or three (x, y, z)'),
    ({'front_end.gyro.bandwidth_hz': [1.0, -2.0, 3.0]}, "'front_end.gyro.bandwidth_hz' = [1.0, "
     '-2.0, 3.0] is invalid; expected a number > 0 Hz, or three (x, y, z)'),
    ({'front_end.gyro.order': 9}, "'front_end.gyro.order' = 9 is invalid; expected an integer "
     'in [1, 8]'),
    ({'front_end.accel.damping': 0.0}, "'front_end.accel.damping' = 0.0 is invalid; expected "
     'a finite real number > 0'),
    ({'front_end.accel.analog': None}, "'front_end.accel.bandwidth_hz' = 4.0 is invalid; "
     'expected unset without an analog filter (analog none)'),
    ({'front_end.gyro.digital': None}, "'front_end.gyro.sample_rate_hz' = 800.0 is invalid; "
     'expected unset without a digital filter (digital none)'),
    ({'front_end.gyro.digital': 'fir'}, "'front_end.gyro.fir_coefficients' = () is invalid; "
     'expected a sequence of 1 to 65536 finite real numbers'),
    ({'front_end.gyro.fir_coefficients': ['a']}, "'front_end.gyro.fir_coefficients' = ['a'] "
     'is invalid; expected a list of numbers'),
])
def test_bad_parameters_are_refused_with_their_name_value_and_range(changes, message):
    """Each bad row: a ParameterError naming the row, quoting the value, stating the range."""
    with pytest.raises(ParameterError) as error:
        resolve({**PARAMETERS, **changes})
    assert message in str(error.value)


def test_a_bad_described_front_end_is_refused():
    """A description whose front end is not FrontEnds.description's: a DescriptionError."""
    description = resolve(PARAMETERS).description(0)
    front_end = description.front_end
    bad = {**front_end, 'gyro': {**front_end['gyro'], 'cic_order': 30}}
    text = dataclasses.replace(description, front_end=bad).to_json()
    with pytest.raises(DescriptionError, match=r"'front_end.gyro.cic_order' = 30 .* \[1, 8\]"):
        ImuStream.from_descriptions(ModelDescription.from_json(text))
    unknown = dataclasses.replace(description, front_end={'mag': {}}).to_json()
    with pytest.raises(DescriptionError, match="'front_end.mag'"):
        ImuStream.from_descriptions(ModelDescription.from_json(unknown))
    with pytest.raises(DescriptionError, match="'front_end' = "):
        ModelDescription.from_json(dataclasses.replace(description, front_end=[1]).to_json())


def test_without_errors_the_stream_still_gives_the_noiseless_output():
    """A description rebuilt without its error model: the noiseless output, nothing measured."""
    description = resolve(PARAMETERS).description(0)
    block = next(ImuStream.from_descriptions(description).blocks(1, 20))
    assert block.measured is None and block.front_end is not None
    with_errors = next(resolve(PARAMETERS).imu_stream().blocks(1, 20))
    assert numpy.array_equal(block.front_end.rates, with_errors.front_end.rates)


def test_the_truth_stays_the_true_means():
    """The measurement's truth (truth/imu) is the samples' means, not the filtered values."""
    timing = timing_of('mcu_uart', DT_NS, {'frequency_error_ppm': 300.0}, seed=3)
    for timing in (None, timing):
        block = next(exact_stream(timing).blocks(1, 50))
        exact = block.exact_samples
        assert numpy.array_equal(block.measured.true_rates, exact.rates)
        assert numpy.array_equal(block.measured.true_specific_force, exact.specific_force)
        assert not numpy.array_equal(block.measured.measured_rates, exact.rates)


def test_with_navigation_the_front_end_filters_the_imus_own_rate():
    """Earth rate on: the gyro filters ``w_model + C^T w_ie``, by the ODE of a first order."""
    from scipy.spatial.transform import Rotation
    config = resolve({'model': 'coning', **CONING, 'earth_rate': True, 'latitude': 0.7,
                      'gravity': GRAVITY, 'dt': DT_NS * 1e-9, 'error_model': 'custom',
                      'front_end.gyro.output': 'integrating',
                      'front_end.gyro.analog': 'first_order',
                      'front_end.gyro.bandwidth_hz': GYRO_HZ})
    block = next(config.imu_stream().blocks(1, 100))
    model, earth = config.model, numpy.array(config.motion.earth_rate_vector())

    def rate(t):
        w, x, y, z = model.quaternion([t])[0]
        return model.angular_velocity([t])[0] + Rotation.from_quat([x, y, z, w]).inv().apply(
            earth)

    # the input is the motion's: its tick means are the truth's, by quadrature
    for n in (1, 57):
        mean = [integrate.quad(lambda t: rate(t)[axis], (n - 1) * 0.01, n * 0.01,
                               epsabs=1e-15)[0] / 0.01 for axis in range(3)]
        assert numpy.allclose(mean, block.truth.rates[n - 1], rtol=0.0, atol=1e-13)
    wc = 2 * math.pi * GYRO_HZ
    instants = numpy.arange(0, 101) * 0.01

    def derivative(t, state):
        return numpy.concatenate([wc * (rate(t) - state[:3]), state[:3]])

    solution = integrate.solve_ivp(derivative, (-SETTLE_S, 1.0), numpy.zeros(6),
                                   method='DOP853', t_eval=instants, rtol=1e-12, atol=1e-13)
    assert solution.success
    expected = numpy.diff(solution.y[3:6].T, axis=0) / 0.01
    assert numpy.max(numpy.abs(block.front_end.rates - expected)) < 1e-9
    assert numpy.max(numpy.abs(block.truth.rates - expected)) > 0.1
