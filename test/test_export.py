"""
``quat_ref export`` against figures written here and against ``quat_ref allan``.

The error model in Kalibr's, OpenVINS's, VINS's, robot_localization's and MATLAB's units:

- Every exported number equals the closed form computed here from the presets' datasheet
  figures (written out below, not taken from the package's presets or conversions): the
  continuous densities N and K, the per-message variance N**2 / dt plus the quantization's,
  MATLAB's IEEE B = F / sqrt(2 ln 2 / pi), range and resolution; at two rates.
- The units round-trip to the datasheets' °/√h, m/s/√h, °/s/√Hz, and the per-message variance
  scales with the rate while the densities do not.
- The exported covariance is what ``quat_ref bag`` puts on imu/data_raw, with a front end too.
- One Gauss-Markov process in MATLAB: its filter's stationary sigma and correlation.
- What ``quat_ref allan`` reads back: on a bag recorded by ``quat_ref bag`` from each preset
  (30 000 ticks at 0.01 s), N of every axis of both sensors; on a consumer run (300 000 ticks
  at 10 s, quantization off), K of the gyro's axes. Each lies within the band the reader
  gives on the closed form (computed here, allan_reference.py), widened by the chi-square
  interval of the fewest equivalent degrees of freedom among the points read, as in
  test_allan.py (a wide band: 0.54 ... 1.53 for the tactical gyro's N on these bags, 0.21
  ... 2.2 for the consumer's K). Sharper, the measured curve at tau = 0.01, 0.1 and 1 s (N),
  1e4 and 1e5 s (K) lies in the chi-square band of the closed form made with the exported N
  and K (at tau = 0.01 s about +-2 %: an N off by 3 % fails). Each test is one family at the
  false-alarm rate of statistics_bounds.py.
  The tactical gyro's K (2e-8 rad/s^2/sqrt(Hz)) overtakes its floor only beyond 1e6 s:
  test_allan.py reads it back from 5e7 s runs; no record short enough for this test shows it.
- The refusal of an existing file or folder, standard output, a bad format, no errors.
"""

import json
import math
import os
import re

from allan_reference import closed_form_alpha, greenhall_edf, sensor_avar
import numpy
import pytest
from quat_ref_node.cli import main
from quat_ref_node.core.imu.allan_variance import read_noise_coefficients
from quat_ref_node.core.imu.error_model import preset
from statistics_bounds import check_confidence, deviation_ratio_interval
import yaml

DEG = math.pi / 180.0
G = 9.80665
IEEE = math.sqrt(2.0 * math.log(2.0) / math.pi)
#: The presets' datasheet figures (docs/sensor_errors.md, Presets), per sensor: N, K, the
#: Allan floor F, the quantization and its quantum, the range (0: unlimited).
FIGURES = {
    'consumer': {
        'gyro': {'N': 0.014 * DEG, 'K': 2e-7, 'F': 2.0 * DEG / 3600.0,
                 'quantization': ('rate', 4000.0 * DEG / 2**16), 'range': 2000.0 * DEG},
        'accel': {'N': 175e-6 * G, 'K': 0.0, 'F': 0.0,
                  'quantization': ('rate', 48.0 * G / 2**16), 'range': 24.0 * G}},
    'tactical': {
        'gyro': {'N': 0.09 * DEG / 60.0, 'K': 2e-8, 'F': 0.8 * DEG / 3600.0,
                 'quantization': ('delta', 720.0 * DEG / 2**31), 'range': 125.0 * DEG},
        'accel': {'N': 0.008 / 60.0, 'K': 0.0, 'F': 3.2e-6 * G,
                  'quantization': ('delta', 100.0 / 2**31), 'range': 8.0 * G}},
    'navigation': {
        'gyro': {'N': 0.002 * DEG / 60.0, 'K': 0.0, 'F': 0.0035 * DEG / 3600.0,
                 'quantization': ('delta', 2.0**-33), 'range': 0.0},
        'accel': {'N': 0.0, 'K': 0.0, 'F': 0.0,
                  'quantization': ('delta', 0.3048 * 2.0**-27), 'range': 0.0}},
}
PRESETS = tuple(FIGURES)
KALIBR = {('gyro', 'N'): 'gyroscope_noise_density', ('gyro', 'K'): 'gyroscope_random_walk',
          ('accel', 'N'): 'accelerometer_noise_density',
          ('accel', 'K'): 'accelerometer_random_walk'}
VINS = {('gyro', 'N'): 'gyr_n', ('gyro', 'K'): 'gyr_w', ('accel', 'N'): 'acc_n',
        ('accel', 'K'): 'acc_w'}
SENSORS = ('gyro', 'accel')
REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def export(capsys, *arguments):
    """Return the exit status, stdout and stderr of ``quat_ref export ARGUMENTS``."""
    status = main(['export', *map(str, arguments)])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def exported(capsys, name: str, *arguments) -> str:
    """Return the text of one format on standard output; assert it succeeded."""
    status, out, err = export(capsys, '--format', name, *arguments)
    assert status == 0, err
    return out


def yaml_of(text: str):
    """Return a YAML export, read; OpenCV's ``%YAML:1.0`` first line is not YAML 1.1's."""
    if text.startswith('%YAML:1.0\n'):
        text = text[len('%YAML:1.0\n'):]
    return yaml.safe_load(text)


def matlab_properties(text: str):
    """Return the Name-Value pairs of the gyroparams and accelparams calls, per sensor."""
    sections = {'gyro': text.split('gyro = gyroparams(')[1].split(');')[0],
                'accel': text.split('accel = accelparams(')[1].split(');')[0]}
    found = {}
    for sensor, section in sections.items():
        pairs = re.findall(r"'(\w+)', (\[[^\]]*\]|struct\([^)]*\)|[^,)]+)", section)
        found[sensor] = dict(pairs)
    return found


def numbers(text: str):
    """Return the numbers of a MATLAB value: a row vector or one number."""
    return [float(value) for value in text.strip('[]').split()]


def message_variance(figures, dt: float) -> float:
    """Return the white variance of one published value: N**2 / dt plus the quantization's."""
    mode, quantum = figures['quantization']
    extra = quantum**2 / (6.0 * dt**2) if mode == 'delta' else quantum**2 / 12.0
    return figures['N']**2 / dt + extra


@pytest.mark.parametrize('name', PRESETS)
@pytest.mark.parametrize('dt', (0.01, 0.005))
def test_continuous_formats_carry_the_datasheet_densities(capsys, name, dt):
    """Kalibr, OpenVINS, VINS: N and K as written on the datasheet, the rate, the topic."""
    kalibr = yaml_of(exported(capsys, 'kalibr', '--error-model', name, '--dt', dt))
    openvins = yaml_of(exported(capsys, 'openvins', '--error-model', name, '--dt', dt))
    vins_text = exported(capsys, 'vins', '--error-model', name, '--dt', dt)
    assert vins_text.startswith('%YAML:1.0\n')
    vins = yaml_of(vins_text)
    imu0 = openvins['imu0']
    for (sensor, symbol), key in KALIBR.items():
        expected = FIGURES[name][sensor][symbol]
        assert kalibr[key] == pytest.approx(expected, rel=1e-14, abs=0.0), key
        assert imu0[key] == pytest.approx(expected, rel=1e-14, abs=0.0), key
        assert vins[VINS[sensor, symbol]] == pytest.approx(expected, rel=1e-14, abs=0.0)
    for document in (kalibr, imu0):
        assert document['update_rate'] == pytest.approx(1.0 / dt, rel=1e-15)
        assert document['rostopic'] == '/imu/data_raw'
    assert imu0['T_i_b'] == numpy.eye(4).tolist() and imu0['time_offset'] == 0.0
    assert vins['imu_topic'] == '/imu/data_raw' and vins['g_norm'] == G
    # The per-sample sigma beside each density: N / sqrt(dt), K sqrt(dt).
    gyro_line = next(line for line in vins_text.splitlines() if line.startswith('gyr_n:'))
    sigma = float(gyro_line.split('= ')[-1])
    assert sigma == pytest.approx(FIGURES[name]['gyro']['N'] / math.sqrt(dt), rel=1e-5)


def test_terms_a_format_has_no_room_for_are_named_with_their_values(capsys):
    """Tactical in Kalibr: the floor F and B, the quantum, the range in comments; 0 for K."""
    text = exported(capsys, 'kalibr', '--error-model', 'tactical')
    comments = '\n'.join(line for line in text.splitlines() if line.startswith('#'))
    floor = FIGURES['tactical']['gyro']['F']
    found = re.search(r'bias_instability F = (\S+) \(the Allan floor; IEEE B = F / 0.6643 = '
                      r'(\S+)\) over 10.0 .. 10000.0 s', comments)
    assert float(found.group(1)) == pytest.approx(floor, rel=1e-14)
    assert float(found.group(2)) == pytest.approx(floor / IEEE, rel=1e-14)
    assert 'delta quantization' in comments and 'range' in comments
    assert 'accelerometer_random_walk: 0.0  # m/s^3/sqrt(Hz)' in text
    assert '(the model has none: 0)' in text.split('accelerometer_random_walk')[1].split('\n')[0]


def test_axes_that_differ_give_the_largest_to_one_number_formats(capsys):
    """Kalibr takes the largest axis and says so; MATLAB and the covariance keep each axis."""
    terms = ('--error-model', 'custom', '--gyro-noise-density', '1e-4,3e-4,2e-4')
    text = exported(capsys, 'kalibr', *terms)
    assert yaml_of(text)['gyroscope_noise_density'] == 3e-4
    assert 'gyro.noise_density differs by axis, [0.0001, 0.0003, 0.0002]: the largest' in text
    matlab = matlab_properties(exported(capsys, 'matlab', *terms))
    assert numbers(matlab['gyro']['NoiseDensity']) == [1e-4, 3e-4, 2e-4]
    covariance = yaml_of(exported(capsys, 'robot_localization', *terms))[
        'imu_message_covariance']['angular_velocity_covariance']
    numpy.testing.assert_allclose(numpy.diag(numpy.reshape(covariance, (3, 3))),
                                  numpy.square([1e-4, 3e-4, 2e-4]) / 0.01, rtol=1e-14)
    # The presets' magnetometer terms are named as not exported; custom without them is not.
    assert 'magnetometer' not in text
    assert 'not carried: the magnetometer terms' in exported(capsys, 'vins', '--error-model',
                                                             'navigation')


@pytest.mark.parametrize('name', PRESETS)
@pytest.mark.parametrize('dt', (0.01, 0.005))
def test_message_covariance_is_the_per_sample_variance(capsys, name, dt):
    """robot_localization / fuse: N**2 / dt plus the quantization's, diagonal, no orientation."""
    document = yaml_of(exported(capsys, 'robot_localization', '--error-model', name, '--dt', dt))
    covariance = document['imu_message_covariance']
    for sensor, key in (('gyro', 'angular_velocity_covariance'),
                        ('accel', 'linear_acceleration_covariance')):
        matrix = numpy.reshape(covariance[key], (3, 3))
        expected = message_variance(FIGURES[name][sensor], dt)
        numpy.testing.assert_allclose(numpy.diag(matrix), [expected] * 3, rtol=1e-13, atol=0.0)
        assert numpy.count_nonzero(matrix - numpy.diag(numpy.diag(matrix))) == 0
    assert covariance['orientation_covariance'] == [-1.0] + [0.0] * 8


@pytest.mark.parametrize('params', ('config/tactical_imu.yaml', 'config/mems_vibration.yaml'))
def test_message_covariance_is_what_the_bag_carries(capsys, tmp_path, params):
    """The export's covariance is imu/data_raw's, bit for bit, with a front end too."""
    from quat_ref_node.formats.bags import BagReader

    path = os.path.join(REPOSITORY, params)
    bag = tmp_path / 'bag'
    assert main(['bag', '--params', path, '--duration', '0.05', '--out', str(bag)]) == 0
    capsys.readouterr()
    covariance = yaml_of(exported(capsys, 'robot_localization', '--params', path))[
        'imu_message_covariance']
    with BagReader(str(bag)) as reader:
        _, message = next(iter(reader.messages('/imu/data_raw')))
    assert covariance['angular_velocity_covariance'] == list(message.angular_velocity_covariance)
    assert covariance['linear_acceleration_covariance'] == list(
        message.linear_acceleration_covariance)


@pytest.mark.parametrize('name', PRESETS)
def test_matlab_properties_are_the_closed_forms(capsys, name):
    """MATLAB: NoiseDensity N, RandomWalk K, BiasInstability F / 0.6643, range, resolution."""
    text = exported(capsys, 'matlab', '--error-model', name, '--dt', 0.005)
    assert 'fs = 200.0;' in text
    assert ("imuSensor('accel-gyro', 'SampleRate', fs, 'Accelerometer', accel, 'Gyroscope', "
            'gyro)') in text
    properties = matlab_properties(text)
    for sensor in SENSORS:
        figures, found = FIGURES[name][sensor], properties[sensor]
        numpy.testing.assert_allclose(numbers(found['NoiseDensity']), [figures['N']] * 3,
                                      rtol=1e-14, atol=0.0)
        numpy.testing.assert_allclose(numbers(found['RandomWalk']), [figures['K']] * 3,
                                      rtol=1e-14, atol=0.0)
        if figures['F']:
            numpy.testing.assert_allclose(numbers(found['BiasInstability']),
                                          [figures['F'] / IEEE] * 3, rtol=1e-14)
        else:
            assert 'BiasInstability' not in found
        if figures['range']:
            assert numbers(found['MeasurementRange']) == [pytest.approx(figures['range'],
                                                                        rel=1e-14)]
        else:
            assert 'MeasurementRange' not in found
        mode, quantum = figures['quantization']
        if mode == 'rate':
            assert numbers(found['Resolution']) == [pytest.approx(quantum, rel=1e-14)]
        else:
            assert 'Resolution' not in found
            assert 'quantization delta' in text


def test_units_round_trip_to_the_datasheets(capsys):
    """°/√h, m/s/√h, °/s/√Hz and °/h back from the SI densities; the rate scales the variance."""
    tactical = yaml_of(exported(capsys, 'kalibr', '--error-model', 'tactical'))
    assert tactical['gyroscope_noise_density'] * 60.0 / DEG == pytest.approx(0.09, rel=1e-14)
    assert tactical['accelerometer_noise_density'] * 60.0 == pytest.approx(0.008, rel=1e-14)
    consumer = yaml_of(exported(capsys, 'vins', '--error-model', 'consumer'))
    assert consumer['gyr_n'] / DEG == pytest.approx(0.014, rel=1e-14)
    assert consumer['acc_n'] / (1e-6 * G) == pytest.approx(175.0, rel=1e-14)
    matlab = matlab_properties(exported(capsys, 'matlab', '--error-model', 'navigation'))
    floor = numbers(matlab['gyro']['BiasInstability'])[0] * IEEE
    assert floor * 3600.0 / DEG == pytest.approx(0.0035, rel=1e-14)
    # Without quantization the per-message variance is N**2 * rate: twice at twice the rate,
    # and times dt it is the density squared, which stays as it is.
    terms = ('--error-model', 'custom', '--gyro-noise-density', 3e-4,
             '--accel-noise-density', 2e-3)
    variances = {}
    for dt in (0.01, 0.005):
        document = yaml_of(exported(capsys, 'robot_localization', *terms, '--dt', dt))
        variances[dt] = document['imu_message_covariance']['angular_velocity_covariance'][0]
        assert variances[dt] * dt == pytest.approx(3e-4**2, rel=1e-14)
        kalibr = yaml_of(exported(capsys, 'kalibr', *terms, '--dt', dt))
        assert kalibr['gyroscope_noise_density'] == 3e-4
    assert variances[0.005] / variances[0.01] == pytest.approx(2.0, rel=1e-14)


def test_one_gauss_markov_process_is_matlabs_filter(capsys, tmp_path):
    """A params file's Gauss-Markov bias: AR(1) with a = exp(-dt / tau), stationary sigma."""
    params = tmp_path / 'imu.yaml'
    params.write_text('/**:\n  ros__parameters:\n    dt: 0.02\n    error_model: custom\n'
                      '    gyro:\n      noise_density: 1.0e-4\n      markov:\n'
                      '        sigma: [3.0e-5]\n        tau: [40.0]\n')
    text = exported(capsys, 'matlab', '--params', params)
    gyro = matlab_properties(text)['gyro']
    assert 'fs = 50.0;' in text
    denominator = re.search(r"'Denominator', \[1 ([^\]]+)\]", gyro['BiasInstabilityCoefficients'])
    a = -float(denominator.group(1))
    # The lag-k autocorrelation of b[n] = a b[n-1] + w is a**k: exp(-k dt / tau) of the process.
    assert a == pytest.approx(math.exp(-0.02 / 40.0), rel=1e-15)
    drive = numbers(gyro['BiasInstability'])
    # Stationary variance of the AR(1): drive**2 / (1 - a**2), the process's sigma**2.
    numpy.testing.assert_allclose(numpy.sqrt(numpy.square(drive) / (1.0 - a * a)), [3e-5] * 3,
                                  rtol=1e-12)
    kalibr = exported(capsys, 'kalibr', '--params', params)
    assert 'markov (sigma [3e-05, 3e-05, 3e-05], tau [40.0, 40.0, 40.0])' in kalibr
    assert yaml_of(kalibr)['update_rate'] == 50.0


# --- What quat_ref allan reads back.

def run_allan(capsys, *arguments):
    """Return the report of ``quat_ref allan ARGUMENTS --report``; assert it succeeded."""
    status = main(['allan', *map(str, arguments)])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    return captured


def read_back_within_band(entry, axis: int, symbol: str, exported_value: float, terms,
                          dt: float, samples: int, confidence: float) -> None:
    """
    Assert a coefficient read off one measured axis lies in its band around the exported value.

    The band: what the reader gives on the closed form (computed here), over the exported
    value, times the chi-square interval of the fewest equivalent degrees of freedom among
    the points the reader used on either curve (test_allan.py, read_back_band).

    :param entry: the report's sensor entry.
    :param axis: 0, 1 or 2.
    :param symbol: 'N' or 'K'.
    :param exported_value: the value in the exported file.
    :param terms: the sensor's spec, for the closed form.
    :param dt: the tick length, s.
    :param samples: the phase samples (ticks + 1).
    :param confidence: the check's probability.
    """
    attribute = {'N': 'noise_density', 'K': 'random_walk'}[symbol]
    found = entry['coefficients']['xyz'[axis]][symbol]
    assert found is not None, (symbol, axis, 'no run of its slope on the measured curve')
    factors = numpy.array(entry['averaging_factors'])
    taus = factors * dt
    closed = numpy.sqrt([sensor_avar(terms, tau, True, dt, axis) for tau in taus])
    exact = getattr(read_noise_coefficients(taus, closed), attribute)
    read = (((taus >= exact.tau_min) & (taus <= exact.tau_max))
            | ((taus >= found['tau_min_s']) & (taus <= found['tau_max_s'])))
    edf = min(greenhall_edf(int(m), closed_form_alpha(terms, m * dt, dt, axis), samples)
              for m in factors[read])
    low, high = deviation_ratio_interval(edf, confidence)
    bias = exact.value / exported_value
    ratio = found['value'] / exported_value
    assert bias * low <= ratio <= bias * high, (symbol, axis, ratio, bias * low, bias * high)


def curve_within_band(entry, axis: int, terms, dt: float, samples: int, factors,
                      confidence: float) -> None:
    """
    Assert the measured deviation at tau = m dt lies in the chi-square band of a closed form.

    The closed form (allan_reference.py) of ``terms``: the model's with the exported N and K
    in place of its own, so the band is around what the export says.

    :param entry: the report's sensor entry.
    :param axis: 0, 1 or 2.
    :param terms: the sensor's spec with the exported values.
    :param dt: the tick length, s.
    :param samples: the phase samples (ticks + 1).
    :param factors: the averaging factors m checked.
    :param confidence: the check's probability.
    """
    listed = list(entry['averaging_factors'])
    for m in factors:
        measured = entry['measured'][listed.index(m)][axis]
        expected = math.sqrt(sensor_avar(terms, m * dt, True, dt, axis))
        edf = greenhall_edf(m, closed_form_alpha(terms, m * dt, dt, axis), samples)
        low, high = deviation_ratio_interval(edf, confidence)
        assert low <= measured / expected <= high, (m, axis, measured / expected, low, high)


def with_exported(terms, kalibr, sensor: str):
    """Return a sensor's terms with the N and K of a Kalibr export in place of the model's."""
    return terms.with_terms({'noise_density': kalibr[KALIBR[sensor, 'N']],
                             'random_walk': kalibr[KALIBR[sensor, 'K']]})


BAG_TICKS = 30_000
#: The averaging factors where the white noise shows: tau = 0.01, 0.1 and 1 s.
N_FACTORS = (1, 10, 100)


@pytest.mark.parametrize('name', PRESETS)
def test_allan_on_a_bag_of_each_preset_recovers_the_exported_n(capsys, tmp_path, name,
                                                               seed_offset):
    """N of both sensors' axes, read by quat_ref allan off a bag, in band around the export."""
    seed = 71 + PRESETS.index(name) + seed_offset
    bag = tmp_path / 'bag'
    assert main(['bag', '--error-model', name, '--error-seed', str(seed), '--dt', '0.01',
                 '--duration', str(BAG_TICKS * 0.01), '--out', str(bag)]) == 0
    capsys.readouterr()
    kalibr = yaml_of(exported(capsys, 'kalibr', '--error-model', name, '--dt', 0.01))
    report = tmp_path / 'allan.json'
    run_allan(capsys, bag, '--report', report)
    document = json.loads(report.read_text())
    spec = preset(name)
    checks = [(sensor, axis) for sensor in SENSORS if kalibr[KALIBR[sensor, 'N']]
              for axis in range(3)]
    confidence = check_confidence(len(checks) * (1 + len(N_FACTORS)))
    for sensor, axis in checks:
        entry, terms = document['sensors'][sensor], getattr(spec, sensor)
        read_back_within_band(entry, axis, 'N', kalibr[KALIBR[sensor, 'N']], terms, 0.01,
                              BAG_TICKS + 1, confidence)
        curve_within_band(entry, axis, with_exported(terms, kalibr, sensor), 0.01,
                          BAG_TICKS + 1, N_FACTORS, confidence)


#: The averaging factors where the consumer's random walk shows at dt = 10 s: 1e4, 1e5 s.
K_FACTORS = (1000, 10000)


def test_allan_on_a_consumer_run_recovers_the_exported_k(capsys, tmp_path, seed_offset):
    """The consumer gyro's K, read off a 3e6 s run at rest, in band around the export."""
    ticks, dt = 300_000, 10.0
    # At 0.1 Hz the 16-bit rate registers are not dithered: quantization off, as test_allan.
    quantization = ('--gyro-quantization', 'none', '--accel-quantization', 'none')
    kalibr = yaml_of(exported(capsys, 'kalibr', '--error-model', 'consumer', '--dt', dt))
    report = tmp_path / 'allan.json'
    run_allan(capsys, '--error-model', 'consumer', '--error-seed', 81 + seed_offset,
              *quantization, '--dt', dt, '--duration', ticks * dt, '--report', report)
    document = json.loads(report.read_text())
    terms = preset('consumer').gyro.with_terms({'quantization': 'none'})
    confidence = check_confidence(3 * (1 + len(K_FACTORS)))
    entry = document['sensors']['gyro']
    for axis in range(3):
        read_back_within_band(entry, axis, 'K', kalibr['gyroscope_random_walk'], terms, dt,
                              ticks + 1, confidence)
        curve_within_band(entry, axis, with_exported(terms, kalibr, 'gyro'), dt, ticks + 1,
                          K_FACTORS, confidence)


# --- The command.

def test_writes_a_file_and_refuses_an_existing_one(capsys, tmp_path):
    """--out FILE is written whole; an existing file or folder is refused, exit 2, untouched."""
    out = tmp_path / 'imu.yaml'
    status, printed, err = export(capsys, '--format', 'kalibr', '--error-model', 'tactical',
                                  '--out', out)
    assert status == 0, err
    assert printed == f'wrote {out} (kalibr)\n'
    assert out.read_text() == exported(capsys, 'kalibr', '--error-model', 'tactical')
    out.write_text('mine\n')
    with pytest.raises(SystemExit) as stop:
        main(['export', '--format', 'vins', '--error-model', 'tactical', '--out', str(out)])
    captured = capsys.readouterr()
    assert stop.value.code == 2 and captured.out == ''
    assert captured.err.splitlines()[0] == (
        f"quat_ref export: error: argument --out: '{out}' exists already; quat_ref never "
        'overwrites: choose another --out or delete it')
    assert out.read_text() == 'mine\n'
    folder = tmp_path / 'all'
    status, printed, err = export(capsys, '--format', 'all', '--error-model', 'consumer',
                                  '--out', folder)
    assert status == 0, err
    assert sorted(path.name for path in folder.iterdir()) == sorted(
        ['imu.yaml', 'kalibr_imu_chain.yaml', 'vins_imu.yaml', 'imu_covariance.yaml',
         'imu_sensor.m'])
    matlab = exported(capsys, 'matlab', '--error-model', 'consumer')
    assert (folder / 'imu_sensor.m').read_text() == matlab
    with pytest.raises(SystemExit) as stop:
        main(['export', '--format', 'all', '--error-model', 'consumer', '--out', str(folder)])
    assert stop.value.code == 2 and 'exists already' in capsys.readouterr().err
    assert not (tmp_path / 'all.part').exists()


@pytest.mark.parametrize('arguments, message', [
    (['--format', 'bogus', '--error-model', 'tactical'],
     "argument --format: invalid choice: 'bogus'"),
    (['--format', 'kalibr'], 'the error model has no error to export'),
    (['--format', 'all', '--error-model', 'tactical'], 'give the folder to create with --out'),
])
def test_bad_input_exits_2_with_one_line(capsys, arguments, message):
    """A bad format, no error model, all without a folder: exit 2, the reason on one line."""
    try:
        status = main(['export', *arguments])
    except SystemExit as stop:
        status = stop.code
    captured = capsys.readouterr()
    assert status == 2 and captured.out == ''
    assert message in captured.err.splitlines()[0]


def test_help_names_every_format_and_an_example(capsys):
    """--help: the formats, their files, and an example."""
    with pytest.raises(SystemExit) as stop:
        main(['export', '--help'])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    for name in ('kalibr', 'openvins', 'vins', 'robot_localization', 'matlab', 'imu.yaml'):
        assert name in out
    assert 'quat_ref export --format kalibr --error-model tactical' in ' '.join(out.split())
