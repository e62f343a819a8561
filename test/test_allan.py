"""
The closed-form Allan variance (quat_ref_node.core.imu.allan_variance) and ``quat_ref allan``.

- The closed forms equal the independent references of allan_reference.py (IEEE 952 forms
  written there, the Gauss-Markov one in 40-digit mpmath) to 1e-12 from tau = 1e-4 s to 1e8 s,
  and each term lies within the chi-square interval (Greenhall's equivalent degrees of
  freedom) of a seeded simulation of that term alone (100 000 ticks at 0.01 s: 99 %
  half-widths about 0.7 % at tau = dt, 8 % at m = 1000 for white noise). The ``rate``
  quantization form is shown necessary too: without it the closed form falls outside the
  interval.
- Each preset's gyro: the mean of the three axes' Allan variances (3 times the degrees of
  freedom of one axis) of a seeded run, 100 000 ticks at 0.01 s and 200 000 at 250 s,
  within the interval of its closed form from tau = 0.01 s to 1e5 s; N, B and K read back
  within the band the coefficient reader gives on the closed form, widened by the chi-square
  interval of the points it read (:func:`read_back_band`).
- Each statistical test bounds its family false-alarm rate and runs with several seeds
  (statistics_bounds.py).
- The coefficient reader on exact synthetic curves, and the datasheet units.
- The command on a run and on a bag (written here with rosbags' own types), its numbers against
  an independent computation of the same errors, its band against the chi-square law, and exit
  status 2 naming the option for bad input.
"""

import json
import math
import os

from allan_reference import (angle, assert_adev_within_bounds, bounds, closed_form_alpha, DT,
                             DT_NS, gauss_markov_avar, greenhall_edf, IEEE_FACTOR, sensor_avar,
                             simulate)
import allantools
import matplotlib.image
import numpy
import pytest
from quat_ref_node.cli import main
from quat_ref_node.core import make_model, Timebase
from quat_ref_node.core.imu.allan_variance import (allan_variance, allan_variance_terms,
                                                   datasheet_value, gauss_markov_allan_variance,
                                                   quantization_is_dithered,
                                                   read_noise_coefficients, TERMS)
from quat_ref_node.core.imu.error_model import (angle_random_walk, deg_per_hour, error_model_spec,
                                                ImuErrorModel, micro_g, preset, PRESET_NAMES,
                                                rate_random_walk, velocity_random_walk)
from quat_ref_node.core.imu.stream import ImuStream
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from scipy import stats
from statistics_bounds import check_confidence, deviation_interval, deviation_ratio_interval

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'
TERM_TICKS = 100_000


def full_spec(seed: int = 1):
    """Return a custom model with every random term, different on each axis, both sensors."""
    gyro = {'noise_density': [1e-4, 2e-4, 5e-5], 'random_walk': [1e-6, 0.0, 3e-6],
            'bias_instability': [1e-5, 2e-5, 0.0], 'bias_instability_tau_min': [1.0, 10.0, 1.0],
            'bias_instability_tau_max': [1e3, 1e6, 1e3], 'rate_ramp': [1e-8, 0.0, -2e-8],
            'markov': [{'sigma': [1e-4, 0.0, 2e-4], 'tau': [0.5, 1.0, 300.0]}, (3e-5, 20.0)],
            'quantization': 'delta', 'quantum': [1e-7, 2e-7, 3e-7]}
    accel = {'noise_density': 1e-3, 'random_walk': 2e-5, 'bias_instability': 1e-4,
             'quantization': 'rate', 'quantum': [1e-3, 2e-3, 5e-4],
             'markov': [(1e-3, 5.0)]}
    return error_model_spec('custom', seed, gyro=gyro, accel=accel)


def test_gauss_markov_form_keeps_its_digits_from_random_walk_to_white_limit():
    """Tau / tau_c from 1e-9 to 1e4 (series and closed branches) against 40 digits."""
    sigma, tau_c = 2.0e-3, 3.0
    taus = tau_c * numpy.geomspace(1e-9, 1e4, 300)
    values = gauss_markov_allan_variance(sigma, tau_c, taus)
    expected = [gauss_markov_avar(sigma, tau_c, tau) for tau in taus]
    numpy.testing.assert_allclose(values, expected, rtol=1e-13, atol=0.0)
    # The limits: a random walk 2 sigma**2 tau / (3 tau_c), and white 2 sigma**2 tau_c / tau.
    assert values[0] == pytest.approx(2.0 * sigma**2 * taus[0] / (3.0 * tau_c), rel=1e-8)
    assert values[-1] == pytest.approx(2.0 * sigma**2 * tau_c / taus[-1], rel=1e-3)


def test_closed_forms_equal_the_independent_references():
    """Every term, alone and summed, per axis, both sensors, tau from 1e-4 s to 1e8 s."""
    spec = full_spec()
    taus = numpy.geomspace(1e-4, 1e8, 121)
    dt = 1e-4
    for sensor in ('gyro', 'accel'):
        terms = getattr(spec, sensor)
        total = allan_variance(terms, taus, dt)
        parts = allan_variance_terms(terms, taus, dt)
        assert tuple(parts) == TERMS
        for axis in range(3):
            expected = [sensor_avar(terms, tau, True, dt, axis) for tau in taus]
            numpy.testing.assert_allclose(total[:, axis], expected, rtol=1e-12, atol=0.0)
            without = [sensor_avar(terms, tau, False, dt, axis) for tau in taus]
            numpy.testing.assert_allclose(total[:, axis] - parts['quantization'][:, axis],
                                          without, rtol=1e-12, atol=0.0)
    # The preset table of docs/sensor_errors.md, from N, F and K (quantization left out).
    table = {'consumer': (2.443e-3, 2.444e-4, 2.623e-5, 1.284e-5),
             'tactical': (2.618e-4, 2.621e-5, 4.607e-6, 3.938e-6),
             'navigation': (5.818e-6, 5.818e-7, 5.98e-8, 2.48e-8)}
    for name, row in table.items():
        gyro = preset(name).gyro.with_terms({'quantization': 'none'})
        deviation = numpy.sqrt(allan_variance(gyro, [0.01, 1.0, 100.0, 1000.0], DT)[:, 0])
        numpy.testing.assert_allclose(deviation, row, rtol=2e-3)


#: One term alone: its terms, the (m, alpha) checked, the axis, the seed.
TERM_CASES = {
    'white_noise': ({'noise_density': 1e-3}, [(1, 0), (10, 0), (100, 0), (1000, 0)], 0),
    'delta_quantization': ({'noise_density': 2.0e-6 / math.sqrt(DT), 'quantization': 'delta',
                            'quantum': 1e-6}, [(1, 0), (2, 0), (4, 0)], 1),
    'random_walk': ({'random_walk': 1e-4}, [(1, -2), (10, -2), (100, -2), (1000, -2)], 2),
    'markov': ({'markov': [(1e-3, 1.0)]}, [(10, -2), (100, -2), (3000, 0)], 0),
    'bias_instability': ({'bias_instability': 1e-4, 'bias_instability_tau_min': 0.1,
                          'bias_instability_tau_max': 100.0}, [(100, -1), (1000, -1)], 1),
}


@pytest.mark.parametrize('case', sorted(TERM_CASES))
def test_each_term_lies_within_the_bounds_of_its_simulation(case, seed_offset):
    """The closed form of one term in the interval of a simulation of it alone."""
    terms, checks, axis = TERM_CASES[case]
    spec = error_model_spec('custom', 31 + sorted(TERM_CASES).index(case) + seed_offset,
                            gyro=terms)
    values, _ = simulate(spec, ticks=TERM_TICKS)
    assert_adev_within_bounds(angle(values['measured_increments'], axis),
                              lambda tau: allan_variance(spec.gyro, [tau], DT)[0, axis], checks,
                              check_confidence(len(checks)))


def test_rate_quantization_adds_a_white_rate_error_of_variance_q2_over_12(seed_offset):
    """
    Rate quantum q_r: the rounding error of each published rate is uniform over one quantum.

    Dithered by white noise (here sigma = q_r per sample) it is independent from tick to tick,
    a white rate error of variance q_r**2 / 12: averaged over the m = tau / dt ticks of tau its
    Allan variance is (q_r**2 / 12) dt / tau. Without that term the closed form is outside the
    interval at tau = dt; with less than half a quantum of noise the error is not white any
    more, which quantization_is_dithered says.
    """
    quantum = 1.0e-3
    density = quantum * math.sqrt(DT)  # sigma = density / sqrt(dt) = q_r per sample
    spec = error_model_spec('custom', 37 + seed_offset, gyro={
        'noise_density': density, 'quantization': 'rate', 'quantum': quantum})
    confidence = check_confidence(3)
    values, _ = simulate(spec, ticks=TERM_TICKS)
    increments = values['measured_increments']
    counts = increments / (quantum * DT)
    assert numpy.array_equal(counts, numpy.rint(counts))
    assert quantization_is_dithered(spec.gyro, DT) == (True, True, True)
    phase = angle(increments, 2)
    assert_adev_within_bounds(phase, lambda tau: allan_variance(spec.gyro, [tau], DT)[0, 2],
                              [(1, 0), (10, 0), (100, 0)], confidence)
    assert allan_variance(spec.gyro, [DT], DT)[0, 2] == pytest.approx(
        density**2 / DT + quantum**2 / 12.0)
    _, devs, _, _ = allantools.oadev(phase, rate=1.0 / DT, taus=[DT])
    low, _ = bounds(devs[0], 1, 0, len(phase), confidence)
    assert density / math.sqrt(DT) < low
    sparse = spec.with_terms(gyro={'noise_density': density / 4.0})
    assert quantization_is_dithered(sparse.gyro, DT) == (False, False, False)
    values, _ = simulate(sparse, ticks=TERM_TICKS)
    phase = angle(values['measured_increments'], 0)
    _, devs, _, _ = allantools.oadev(phase, rate=1.0 / DT, taus=[DT])
    low, high = bounds(devs[0], 1, 0, len(phase), confidence)
    assert not low <= math.sqrt(allan_variance(sparse.gyro, [DT], DT)[0, 0]) <= high


def test_ramp_allan_deviation_is_r_tau_over_root_2_to_rounding():
    """A ramp is deterministic: the closed form to 1e-6 of the simulated deviation."""
    ramp = [3e-5, -1e-5, 2e-6]
    spec = error_model_spec('custom', 38, gyro={'rate_ramp': ramp})
    values, _ = simulate(spec, ticks=20_000)
    for axis in range(3):
        taus, devs, _, _ = allantools.oadev(angle(values['measured_increments'], axis),
                                            rate=1.0 / DT, taus=[DT, 1.0, 10.0, 30.0])
        closed = numpy.sqrt(allan_variance(spec.gyro, taus, DT)[:, axis])
        numpy.testing.assert_allclose(devs, closed, rtol=1e-6)


# --- The presets.

SHORT = (DT_NS, 100_000)  # dt = 0.01 s, 1000 s
#: dt = 250 s, 5e7 s: the edf at long tau depends on T / tau. At dt = 50 s (1e7 s) the random
#: walk's +1/2 slope was too rough to read for 3 seeds in 20 (tactical); here 40 of 40.
LONG = (250 * 10**9, 200_000)


#: The averaging factors checked against the bounds: tau = 0.01, 1 s; 250 s ... 1e5 s.
CHECKED = {'short': (1, 100), 'long': (1, 4, 40, 400)}


@pytest.fixture(scope='module')
def preset_runs(seed_offset):
    """Per preset and run: (gyro terms, dt, m, axis-mean Allan variance, phase samples)."""
    runs = {}
    for name in PRESET_NAMES:
        for label, (dt_ns, ticks) in (('short', SHORT), ('long', LONG)):
            spec = preset(name, seed=41 + seed_offset)
            dt = dt_ns * 1e-9
            if not all(quantization_is_dithered(spec.gyro, dt)):
                # The consumer's 16-bit rate register at 0.1 Hz: not a white rounding error.
                spec = spec.with_terms(gyro={'quantization': 'none'})
            values, _ = simulate(spec, ticks=ticks, dt_ns=dt_ns)
            decades = math.log10(ticks / 10)
            factors = numpy.unique(numpy.concatenate([
                numpy.rint(numpy.logspace(0, decades, int(10 * decades) + 1)), CHECKED[label]]))
            variance = 0.0
            for axis in range(3):
                taus, devs, _, _ = allantools.oadev(angle(values['measured_increments'], axis),
                                                    rate=1.0 / dt, taus=factors * dt)
                variance = variance + devs**2 / 3.0
            runs[name, label] = (spec.gyro, dt, factors.astype(int), variance, ticks + 1)
    return runs


@pytest.mark.parametrize('name', PRESET_NAMES)
def test_preset_curves_lie_within_the_bounds_of_their_closed_forms(preset_runs, name):
    """Axis-mean ADEV in its interval (3 axes: 3 times the edf) at 0.01 s ... 1e5 s."""
    confidence = check_confidence(sum(len(checked) for checked in CHECKED.values()))
    for label, checked in CHECKED.items():
        terms, dt, factors, variance, samples = preset_runs[name, label]
        for m in checked:
            row = int(numpy.flatnonzero(factors == m)[0])
            tau = m * dt
            alpha = closed_form_alpha(terms, tau, dt)
            edf = 3.0 * greenhall_edf(m, alpha, samples)
            low, high = deviation_interval(math.sqrt(variance[row]), edf, confidence)
            expected = math.sqrt(allan_variance(terms, [tau], dt)[0, 0])
            assert low <= expected <= high, (name, tau, expected, low, high)


#: The coefficients read back, by symbol: the reader's attribute and the run they are read on.
READ_BACK = {'N': ('noise_density', 'short'), 'B': ('bias_instability', 'long'),
             'K': ('random_walk', 'long')}


def figure(terms, symbol: str) -> float:
    """
    Return a preset's datasheet figure: N, B = F / 0.6643 or K, axis x.

    :param terms: the sensor's spec.
    :param symbol: 'N', 'B' or 'K'.
    """
    return {'N': terms.noise_density[0], 'B': terms.bias_instability[0] / IEEE_FACTOR,
            'K': terms.random_walk[0]}[symbol]


def read_back_band(symbol: str, run, found, confidence: float):
    """
    Return the band of a coefficient read off a simulated axis-mean curve, relative to B, N, K.

    The reader takes N and K as a weighted mean of log deviations over a run of points (a
    line of fixed slope) and B as the lowest point of the flat run: each lies between the
    smallest and the largest ratio of measured to closed-form deviation over the points read,
    times what the reader gives on the closed form itself (consumer B: 26 % above B, as N and
    K round the bottom). Each ratio lies within the chi-square interval of its point, the
    widest being that of the fewest degrees of freedom among the points of either run (the
    closed form's or the simulation's).

    :param symbol: 'N', 'B' or 'K'.
    :param run: the preset run's (terms, dt, factors, variance, samples).
    :param found: the coefficient read off the simulated curve.
    :param confidence: the check's probability.
    :returns: ``(low, high)`` for found / figure.
    """
    terms, dt, factors, _, samples = run
    taus = factors * dt
    closed = numpy.sqrt([sensor_avar(terms, tau, True, dt) for tau in taus])
    exact = getattr(read_noise_coefficients(taus, closed), READ_BACK[symbol][0])
    read = ((taus >= exact.tau_min) & (taus <= exact.tau_max)) | (
        (taus >= found.tau_min) & (taus <= found.tau_max))
    edf = min(3.0 * greenhall_edf(int(m), closed_form_alpha(terms, m * dt, dt), samples)
              for m in factors[read])
    low, high = deviation_ratio_interval(edf, confidence)
    ratio = exact.value / figure(terms, symbol)
    return ratio * low, ratio * high


@pytest.mark.parametrize('name', PRESET_NAMES)
def test_noise_coefficients_read_back_near_the_preset_figures(preset_runs, name):
    """N from the 0.01 s run (its -1/2 slope at 1 s), B and K from the 250 s run, in band."""
    terms = preset(name).gyro
    figures = {symbol: figure(terms, symbol) for symbol in READ_BACK}
    found = {}
    for symbol, (attribute, label) in READ_BACK.items():
        _, dt, factors, variance, _ = preset_runs[name, label]
        coefficients = read_noise_coefficients(factors * dt, numpy.sqrt(variance))
        found[symbol] = getattr(coefficients, attribute)
    confidence = check_confidence(sum(1 for value in figures.values() if value))
    for symbol, coefficient in found.items():
        if not figures[symbol]:
            assert coefficient is None, (name, symbol, coefficient)  # navigation has no K
            continue
        assert coefficient is not None, (name, symbol, 'no run of its slope found')
        low, high = read_back_band(symbol, preset_runs[name, READ_BACK[symbol][1]],
                                   coefficient, confidence)
        ratio = coefficient.value / figures[symbol]
        assert low <= ratio <= high, (name, symbol, ratio, low, high, coefficient)
    assert found['N'].tau_min <= 1.0 <= found['N'].tau_max


def test_coefficient_reader_on_exact_curves():
    """White, flicker and random walk power laws give back their coefficients exactly."""
    taus = numpy.geomspace(0.01, 1e5, 71)
    white = read_noise_coefficients(taus, 3e-4 / numpy.sqrt(taus))
    assert white.noise_density.value == pytest.approx(3e-4, rel=1e-12)
    assert (white.noise_density.tau_min, white.noise_density.tau_max) == (taus[0], taus[-1])
    assert white.bias_instability is None and white.random_walk is None
    flat = read_noise_coefficients(taus, numpy.full(len(taus), 2e-6))
    assert flat.bias_instability.value == pytest.approx(2e-6 / IEEE_FACTOR, rel=1e-12)
    assert flat.noise_density is None and flat.random_walk is None
    # White 1e-4 and random walk 1e-7 (sigma = K sqrt(tau / 3)) well apart, plus a floor.
    curve = numpy.sqrt((1e-4)**2 / taus + (1e-7)**2 * taus / 3.0 + 1e-13)
    both = read_noise_coefficients(taus, curve)
    assert both.noise_density.value == pytest.approx(1e-4, rel=0.01)
    assert both.random_walk.value == pytest.approx(1e-7, rel=0.02)
    assert both.noise_density.tau_max < both.bias_instability.tau_min
    assert both.bias_instability.tau_max < both.random_walk.tau_min
    assert both.bias_instability.value == pytest.approx(numpy.min(curve) / IEEE_FACTOR)


def test_datasheet_units():
    """The inverse of the model's datasheet conversions, and m/s/h/sqrt(h) by hand."""
    checks = [('gyro', 'noise_density', angle_random_walk(0.09), 0.09),
              ('gyro', 'bias_instability', deg_per_hour(0.8), 0.8),
              ('gyro', 'random_walk', rate_random_walk(0.25), 0.25),
              ('accel', 'noise_density', velocity_random_walk(0.008), 0.008),
              ('accel', 'bias_instability', micro_g(3.2), 3.2),
              ('accel', 'random_walk', 1.0 / 216_000.0, 1.0)]
    for sensor, name, value, expected in checks:
        assert datasheet_value(sensor, name, value)[0] == pytest.approx(expected, rel=1e-14)


# --- The command.

def run_allan(capsys, *arguments):
    """Return the exit status, stdout and stderr of ``quat_ref allan ARGUMENTS``."""
    status = main(['allan', *map(str, arguments)])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def independent_deviation(increments, dt, factors):
    """Return oadev of the cumulative increments at tau = m dt, per axis, (T, 3)."""
    return numpy.stack([allantools.oadev(angle(increments, axis), rate=1.0 / dt,
                                         taus=numpy.asarray(factors) * dt)[1]
                        for axis in range(3)], axis=1)


def check_band(entry, terms, dt, samples, confidence):
    """Assert the band is the chi-square law of the measured variance around the reference."""
    factors = numpy.array(entry['averaging_factors'])
    closed = numpy.array(entry['closed_form'])
    for row, m in enumerate(factors):
        tau = m * dt
        alpha = closed_form_alpha(terms, tau, dt)
        for axis in range(3):
            assert closed[row, axis] == pytest.approx(
                math.sqrt(sensor_avar(terms, tau, True, dt, axis)), rel=1e-12)
            edf = entry['edf'][row][axis]
            assert entry['alpha'][row][axis] == alpha
            assert edf == allantools.edf_greenhall(alpha=alpha, d=2, m=int(m), N=samples,
                                                   overlapping=True, modified=False)
            chi2 = stats.chi2.ppf([(1.0 - confidence) / 2.0, (1.0 + confidence) / 2.0], edf)
            numpy.testing.assert_allclose(
                [entry['band_low'][row][axis], entry['band_high'][row][axis]],
                closed[row, axis] * numpy.sqrt(chi2 / edf), rtol=1e-9)


def test_run_reports_the_errors_closed_form_band_and_coefficients(capsys, tmp_path):
    """A tactical run: the gyro's curve as an independent oadev of the same simulation."""
    report, figure = tmp_path / 'allan.json', tmp_path / 'allan.png'
    status, out, err = run_allan(capsys, '--error-model', 'tactical', '--error-seed', 5,
                                 '--dt', 0.01, '--duration', 200, '--confidence', 0.9,
                                 '--report', report, '--plot', figure)
    assert status == 0, err
    assert out.startswith('quat_ref allan: run of the tactical error model (seed 5), dt = '
                          '0.01 s, 200 s (20,000 ticks)')
    for sensor in ('gyro', 'accelerometer'):
        for axis in 'xyz':
            assert f'\n{sensor} {axis}: Allan deviation' in out
    assert out.count('\n  N  2.6') == 3  # the gyro's N, 2.6e-05 rad/s/sqrt(Hz)
    document = json.loads(report.read_text())
    assert document['ticks'] == 20_000 and document['confidence'] == 0.9
    spec = preset('tactical', seed=5)
    assert document['error_model'] == spec.as_dict()
    gyro = document['sensors']['gyro']
    values, _ = simulate(spec, ticks=20_000)
    factors = gyro['averaging_factors']
    assert factors[0] == 1 and factors[-1] <= 2_000 and {1, 10, 100, 1000} <= set(factors)
    numpy.testing.assert_allclose(gyro['measured'], independent_deviation(
        values['measured_increments'], DT, factors), rtol=1e-9)
    check_band(gyro, spec.gyro, DT, 20_001, 0.9)
    n = gyro['coefficients']['x']['N']
    assert n['datasheet_unit'] == 'deg/sqrt(h)'
    assert n['datasheet_value'] == pytest.approx(0.09, rel=0.03)
    assert n['tau_min_s'] == DT
    assert document['sensors']['accel']['coefficients']['y']['N']['datasheet_unit'] == \
        'm/s/sqrt(h)'
    with open(figure, 'rb') as stream:
        assert stream.read(8) == PNG_SIGNATURE
    assert 10_000 < os.path.getsize(figure) < 500_000
    assert numpy.std(matplotlib.image.imread(figure)[..., :3]) > 0.05


def imu_message(stamp: int, rate, force):
    """Return a sensor_msgs/Imu with a rate and a specific force, as a raw IMU publishes."""
    types = TYPESTORE.types
    vector = types['geometry_msgs/msg/Vector3']
    return types['sensor_msgs/msg/Imu'](
        header=types['std_msgs/msg/Header'](
            stamp=types['builtin_interfaces/msg/Time'](sec=stamp // 10**9,
                                                       nanosec=stamp % 10**9),
            frame_id='imu_link'),
        orientation=types['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=numpy.array([-1.0] + [0.0] * 8),
        angular_velocity=vector(x=rate[0], y=rate[1], z=rate[2]),
        angular_velocity_covariance=numpy.zeros(9),
        linear_acceleration=vector(x=force[0], y=force[1], z=force[2]),
        linear_acceleration_covariance=numpy.zeros(9))


def write_bag(path, topics):
    """Write an MCAP bag: topics maps a name to (msgtype, [(stamp, message)])."""
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for name, (msgtype, messages) in topics.items():
            connection = writer.add_connection(name, msgtype, typestore=TYPESTORE)
            for stamp, message in messages:
                writer.write(connection, stamp, TYPESTORE.serialize_cdr(message, msgtype))


BAG_TICKS = 10_000


@pytest.fixture(scope='module')
def coning_bag(tmp_path_factory):
    """Return bags of a 100 s coning run with a custom error model, with and without truth."""
    spec = error_model_spec('custom', 43, gyro={
        'noise_density': 1e-4, 'random_walk': 1e-5, 'scale_factor_sigma': 1e-3,
        'misalignment_sigma': 1e-3, 'g_sensitivity_sigma': 1e-5},
        accel={'noise_density': 1e-3, 'bias': 0.02, 'scale_factor_sigma': 1e-3,
               'misalignment_sigma': 1e-3})
    timebase = Timebase(DT_NS)
    model = ImuErrorModel(spec, timebase)
    stream = ImuStream.of(make_model('coning', {'alpha': 0.1, 'omega': 2.0}), timebase, 9.80665,
                          errors=model)
    blocks = [block.measured for block in stream.blocks(1, BAG_TICKS)]
    arrays = {name: numpy.concatenate([getattr(block, name) for block in blocks])
              for name in ('stamps_ns', 'measured_rates', 'true_rates',
                           'measured_specific_force', 'true_specific_force')}
    stamps = arrays['stamps_ns'].tolist()
    measured = [(stamp, imu_message(stamp, rate, force)) for stamp, rate, force in
                zip(stamps, arrays['measured_rates'], arrays['measured_specific_force'])]
    truth = [(stamp, imu_message(stamp, rate, force)) for stamp, rate, force in
             zip(stamps, arrays['true_rates'], arrays['true_specific_force'])]
    description = [(0, TYPESTORE.types['std_msgs/msg/String'](
        data=model.description().to_json()))]
    arrays['realised'] = model.realised
    folder = tmp_path_factory.mktemp('allan')
    paths = {}
    contents = {
        'full': {'/quat_ref/imu_model': ('std_msgs/msg/String', description),
                 '/imu/data_raw': ('sensor_msgs/msg/Imu', measured),
                 '/truth/imu': ('sensor_msgs/msg/Imu', truth)},
        'bare': {'/imu/data_raw': ('sensor_msgs/msg/Imu', measured)},
        'truth_only': {'/imu/data_raw': ('sensor_msgs/msg/Imu', measured),
                       '/truth/imu': ('sensor_msgs/msg/Imu', truth)},
        'gap': {'/imu/data_raw': ('sensor_msgs/msg/Imu', measured[:500] + measured[501:])},
        'no_imu': {'/quat_ref/imu_model': ('std_msgs/msg/String', description)},
    }
    for name, topics in contents.items():
        paths[name] = str(folder / name)
        write_bag(paths[name], topics)
    return paths, spec, arrays


def motion_response(realised, true_values, true_forces=None):
    """Return s u + M u (+ G f) row by row: the deterministic response to the motion."""
    response = numpy.zeros_like(true_values)
    for i in range(3):
        response[:, i] += realised.scale_factor[i] * true_values[:, i]
        for j in range(3):
            response[:, i] += realised.misalignment[i][j] * true_values[:, j]
            if true_forces is not None:
                response[:, i] += realised.g_sensitivity[i][j] * true_forces[:, j]
    return response


def test_bag_with_truth_and_model_gives_the_random_errors_and_the_closed_form(capsys, tmp_path,
                                                                              coning_bag):
    """Measured - truth - the realised scale, misalignment and g-sensitivity response."""
    paths, spec, arrays = coning_bag
    report = tmp_path / 'bag.json'
    status, out, err = run_allan(capsys, paths['full'], '--report', report)
    assert status == 0, err
    assert 'measured - truth - (T - I) truth - G f' in out.splitlines()[0]
    assert 'note:' not in out
    document = json.loads(report.read_text())
    assert document['dt_ns'] == DT_NS and document['ticks'] == BAG_TICKS
    realised = arrays['realised']
    true_rates, true_forces = arrays['true_rates'], arrays['true_specific_force']
    expected = {
        'gyro': arrays['measured_rates'] - true_rates
        - motion_response(realised['gyro'], true_rates, true_forces),
        'accel': arrays['measured_specific_force'] - true_forces
        - motion_response(realised['accel'], true_forces)}
    for sensor, errors in expected.items():
        entry = document['sensors'][sensor]
        numpy.testing.assert_allclose(entry['measured'], independent_deviation(
            errors * DT, DT, entry['averaging_factors']), rtol=1e-9)
        check_band(entry, getattr(spec, sensor), DT, BAG_TICKS + 1, 0.95)
    # Only the truth subtracted, the response to the coning motion (period pi s) stays in:
    # up to 5 times the random errors' deviation near tau = 1 s.
    report = tmp_path / 'truth_only.json'
    status, out, err = run_allan(capsys, paths['truth_only'], '--report', report)
    assert status == 0, err
    assert ('note: without the error model description, scale factor and misalignment errors '
            'times the motion stay in the curves') in out
    gyro = json.loads(report.read_text())['sensors']['gyro']
    plain = independent_deviation((arrays['measured_rates'] - true_rates) * DT, DT,
                                  gyro['averaging_factors'])
    numpy.testing.assert_allclose(gyro['measured'], plain, rtol=1e-9)
    assert numpy.max(plain / numpy.array(document['sensors']['gyro']['measured'])) > 3.0


def test_bag_without_truth_or_model_says_so(capsys, tmp_path, coning_bag):
    """No truth: the curve includes the motion; no model: no closed form; both named."""
    paths, _, arrays = coning_bag
    report = tmp_path / 'bare.json'
    status, out, err = run_allan(capsys, paths['bare'], '--report', report, '--plot',
                                 tmp_path / 'bare.png')
    assert status == 0, err
    assert 'note: no /truth/imu in the bag (--truth-topic): the curves include the motion' in out
    assert 'note: no /quat_ref/imu_model in the bag (--imu-model-topic): no closed form' in out
    assert 'closed form' not in out.split('note:')[0]
    gyro = json.loads(report.read_text())['sensors']['gyro']
    assert gyro['closed_form'] is None
    numpy.testing.assert_allclose(gyro['measured'], independent_deviation(
        arrays['measured_rates'] * DT, DT, gyro['averaging_factors']), rtol=1e-9)
    assert (tmp_path / 'bare.png').stat().st_size > 10_000


@pytest.mark.parametrize('arguments, option', [
    (('--error-model', 'tactical', '--duration', -5), "'--duration' = -5.0"),
    (('--error-model', 'tactical', '--duration', 0.5), "'--duration' = 0.5"),
    (('--error-model', 'tactical', '--dt', 20), "'--dt' = 20.0"),
    (('--error-model', 'tactical', '--error-seed', -1), "'error_seed' = -1"),
    (('--error-model', 'none'), "'--error-model' = 'none'"),
    (('--error-model', 'custom', '--gyro-noise-density', -1), "'gyro.noise_density' = -1.0"),
    (('--error-model', 'tactical', '--confidence', 1.0), "'--confidence' = 1.0"),
    ((), 'give either a BAG to analyse or --error-model PRESET'),
])
def test_bad_run_options_exit_2_naming_the_option(capsys, arguments, option):
    """Each bad value is refused before any work, with the option and what is allowed."""
    status, out, err = run_allan(capsys, *arguments)
    assert status == 2 and out == ''
    assert err.startswith('quat_ref allan: error: ') and option in err, err
    assert len(err.splitlines()) == 1


def test_bad_bags_exit_2_naming_the_problem(capsys, coning_bag, tmp_path):
    """No IMU topic (named with its option and the bag's topics), uneven stamps, both inputs."""
    paths, _, _ = coning_bag
    status, _, err = run_allan(capsys, paths['no_imu'])
    assert status == 2
    assert 'has no topic /imu/data_raw (--imu-topic); its topics: /quat_ref/imu_model' in err
    status, _, err = run_allan(capsys, paths['gap'])
    assert status == 2
    assert 'are not evenly spaced: 20000000 ns from 5000000000 to 5020000000 ns' in err
    status, _, err = run_allan(capsys, paths['full'], '--error-model', 'tactical')
    assert status == 2 and 'give either a BAG or --error-model PRESET, not both' in err
    status, _, err = run_allan(capsys, tmp_path / 'missing')
    assert status == 2 and 'no bag at' in err


def test_help_has_an_example(capsys):
    """--help explains the inputs and ends with the exit status and an example."""
    with pytest.raises(SystemExit) as stop:
        main(['allan', '--help'])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert 'Examples: quat_ref allan --error-model tactical' in ' '.join(out.split())
    assert '--imu-model-topic' in out and '--confidence' in out
