"""
The white noise through a sensor's front end against independent closed forms.

The noise (density N: autocorrelation ``N**2 delta``) enters the analog filter; each expected
autocovariance here is written from the filter's impulse response ``g`` (``R(k) = N**2
integral g(t) g(t + k h) dt``, by scipy ``quad`` or its closed form) or from the taps of the
digital filter, never from the model's state space. The statistical checks compare the mean
over independent replicates (seeds) with those values by Student's t, one family per test
(statistics_bounds.py); the Allan deviation is allantools ``oadev`` of the cumulative angle.
"""

import json
import math

import allantools
import numpy
import pytest
from quat_ref_node.cli import main
from quat_ref_node.core.algebra.timebase import Timebase
from quat_ref_node.core.imu.allan_variance import allan_variance
from quat_ref_node.core.imu.band_limited_noise import (analog_state_space,
                                                       band_limited_allan_variance)
from quat_ref_node.core.imu.error_model import ImuErrorModel
from quat_ref_node.core.imu.front_end_output import FrontEnd, FrontEnds
from quat_ref_node.core.imu.presets import error_model_spec
from quat_ref_node.core.imu.stream import ImuStream
from quat_ref_node.core.motion.models import make_model
from scipy import integrate, signal, stats
from statistics_bounds import check_confidence

DT_NS = 1_000_000  # 1 kHz output
H = DT_NS / 1e9
DENSITY = (1.0e-3, 2.0e-3, 3.0e-3)
CONING = {'alpha': 0.4, 'omega': 9.0}
LAGS = 6  # the variance and lags 1 .. 5


def rates(front_end, seed, ticks, density=DENSITY, spec_terms=None, block=65536):
    """Return the gyro's error rates of a run at rest with a front end (or None), (N, 3)."""
    terms = {'noise_density': density, **(spec_terms or {})}
    timebase = Timebase(DT_NS)
    model = ImuErrorModel(error_model_spec('custom', seed, gyro=terms), timebase,
                          front_end=None if front_end is None else FrontEnds(gyro=front_end))
    rows = [b.measured.measured_rates - b.measured.true_rates
            for b in ImuStream.at_rest(model).blocks(1, ticks, block)]
    return numpy.concatenate(rows)


def first_order_gm(bandwidth):
    """Return (sigma**2 / N**2, tau_c) of the first order's output: integral (wc e^-wc t)^2."""
    wc = 2.0 * math.pi * bandwidth
    return wc / 2.0, 1.0 / wc


def first_order_sampled(bandwidth, density, lags):
    """R(k) = N**2 (wc / 2) exp(-wc k h): the Gauss-Markov process at the sample instants."""
    variance, tau = first_order_gm(bandwidth)
    return density**2 * variance * numpy.exp(-numpy.arange(lags) * H / tau)


def first_order_integrating(bandwidth, density, lags):
    """Tick means of a Gauss-Markov process (double integral of sigma**2 e^(-|t - s| / tau))."""
    variance, tau = first_order_gm(bandwidth)
    a = H / tau
    sigma2 = density**2 * variance
    r = numpy.empty(lags)
    r[0] = 2.0 * sigma2 * tau**2 * (a - 1.0 + math.exp(-a)) / H**2
    k = numpy.arange(1, lags)
    r[1:] = sigma2 * tau**2 * (1.0 - math.exp(-a))**2 * numpy.exp(-(k - 1) * a) / H**2
    return r


def second_order_sampled(bandwidth, damping, density, lags):
    """R(k) = N**2 integral g(t) g(t + k h), g = wn / w_d e^(-zeta wn t) sin(w_d t), by quad."""
    wn = 2.0 * math.pi * bandwidth
    wd = wn * math.sqrt(1.0 - damping**2)

    def g(t):
        return wn * wn / wd * math.exp(-damping * wn * t) * math.sin(wd * t)

    end = 60.0 / (damping * wn)
    return numpy.array([density**2 * integrate.quad(lambda t: g(t) * g(t + k * H), 0.0, end,
                                                    limit=400, epsabs=0.0, epsrel=1e-11)[0]
                        for k in range(lags)])


def cic_taps(order, decimation):
    """Return the CIC's taps: the coefficients of ((1 + z + ... + z^(M-1)) / M)^order."""
    return numpy.polynomial.polynomial.polypow(numpy.ones(decimation), order) / \
        decimation**order


def white_through_taps(density, internal_hz, taps, decimation, integrating, lags):
    """No analog filter: iid internal samples of variance N**2 fs, the taps, then the tick."""
    weights = numpy.convolve(taps, numpy.ones(decimation) / decimation) if integrating \
        else numpy.asarray(taps)
    padded = numpy.concatenate([weights, numpy.zeros(lags * decimation)])
    return numpy.array([density**2 * internal_hz * numpy.dot(
        padded[:len(weights)], padded[k * decimation:k * decimation + len(weights)])
        for k in range(lags)])


def first_order_fir_sampled(bandwidth, density, internal_hz, taps, decimation, lags):
    """First order sampled at the internal rate, r(l) = sigma**2 rho^|l|, then the taps."""
    variance, tau = first_order_gm(bandwidth)
    rho = math.exp(-1.0 / (internal_hz * tau))
    taps = numpy.asarray(taps)
    spread = numpy.arange(len(taps))
    return numpy.array([density**2 * variance * numpy.sum(
        numpy.outer(taps, taps) * rho ** numpy.abs(k * decimation + spread[:, None]
                                                   - spread[None, :]))
        for k in range(lags)])


CASES = [
    ('first order sampled', FrontEnd('sampled', 'first_order', (30.0, 50.0, 80.0)),
     lambda axis, d, lags: first_order_sampled((30.0, 50.0, 80.0)[axis], d, lags)),
    ('first order integrating', FrontEnd('integrating', 'first_order', (100.0, 150.0, 300.0)),
     lambda axis, d, lags: first_order_integrating((100.0, 150.0, 300.0)[axis], d, lags)),
    ('second order sampled', FrontEnd('sampled', 'second_order', 60.0, damping=0.3),
     lambda axis, d, lags: second_order_sampled(60.0, 0.3, d, lags)),
    ('CIC integrating', FrontEnd('integrating', digital='cic', sample_rate_hz=4000.0,
                                 cic_order=2),
     lambda axis, d, lags: white_through_taps(d, 4000.0, cic_taps(2, 4), 4, True, lags)),
    ('first order, FIR sampled', FrontEnd('sampled', 'first_order', 200.0, digital='fir',
                                          sample_rate_hz=3000.0,
                                          fir_coefficients=(0.2, 0.5, 0.3)),
     lambda axis, d, lags: first_order_fir_sampled(200.0, d, 3000.0, (0.2, 0.5, 0.3), 3,
                                                   lags)),
]


def test_the_output_noise_has_the_filters_variance_and_autocovariance(seed_offset):
    """Variance and lags 1 .. 5, per axis, five chains: 16 replicates' mean vs R(k), by t."""
    replicates, ticks = 16, 6000
    checks = len(CASES) * 3 * LAGS
    quantile = stats.t.ppf(0.5 + check_confidence(checks) / 2.0, replicates - 1)
    for case, (name, front_end, expected) in enumerate(CASES):
        estimates = numpy.empty((replicates, LAGS, 3))
        for r in range(replicates):
            y = rates(front_end, 100 * case + r + 1 + seed_offset, ticks)
            for k in range(LAGS):
                estimates[r, k] = numpy.mean(y[k:] * y[:ticks - k], axis=0)
        mean = estimates.mean(axis=0)
        error = estimates.std(axis=0, ddof=1) / math.sqrt(replicates)
        for axis in range(3):
            truth = expected(axis, DENSITY[axis], LAGS)
            scores = (mean[:, axis] - truth) / error[:, axis]
            assert numpy.all(numpy.abs(scores) < quantile), (name, axis, scores, truth)
            # Precise enough to tell the variance from N**2 / dt or a factor 2 off.
            assert error[0, axis] < 0.02 * truth[0], (name, axis)
            assert abs(truth[0] * H / DENSITY[axis]**2 - 1.0) > 0.1, (name, axis)


def avar_of(r, m):
    """AVAR of cluster means of m samples, 0.5 w' Sigma w, Sigma_ij = R(|i - j|)."""
    weights = numpy.concatenate([-numpy.ones(m), numpy.ones(m)]) / m
    lags = numpy.abs(numpy.subtract.outer(numpy.arange(2 * m), numpy.arange(2 * m)))
    return 0.5 * weights @ r[lags] @ weights


FACTORS = numpy.array([1, 2, 3, 5, 10, 20, 50])


def test_the_closed_form_is_the_allan_variance_of_the_independent_autocovariance():
    """The model's closed form (allan_variance with the front end) vs w' Sigma w / 2: 1e-9."""
    spec = error_model_spec('custom', 1, gyro={'noise_density': DENSITY}).gyro
    for name, front_end, expected in CASES:
        model = allan_variance(spec, FACTORS * H, H, front_end)
        for axis in range(3):
            r = expected(axis, DENSITY[axis], 2 * FACTORS[-1])
            for row, m in enumerate(FACTORS):
                assert model[row, axis] == pytest.approx(avar_of(r, m), rel=1e-9, abs=0.0), \
                    (name, axis, m)
    # At long tau, integrating: the white noise's N**2 / tau (unit DC gain); sampled: raised by
    # the noise the samples alias, sum_k R(k) = sigma**2 (1 + rho) / (1 - rho), so N**2 (x / 2)
    # coth(x / 2), x = wc h; below 1 / bandwidth, less than N**2 / tau.
    taus = numpy.array([H, 100.0])
    plain = numpy.square(DENSITY) / taus[:, None]
    sampled, integrating = (allan_variance(spec, taus, H, case[1]) / plain for case in CASES[:2])
    x = 2.0 * math.pi * numpy.array([30.0, 50.0, 80.0]) * H
    assert sampled[1] == pytest.approx(x / 2.0 / numpy.tanh(x / 2.0), rel=5e-4)
    assert integrating[1] == pytest.approx(1.0, rel=5e-4)
    assert numpy.all(sampled[0] < 0.3) and numpy.all(integrating[0] < 0.8)


def test_the_measured_allan_deviation_follows_the_closed_form_at_short_tau(seed_offset):
    """Allantools oadev of 12 replicates, first order sampled and integrating, m = 1 .. 50."""
    replicates, ticks = 12, 20000
    cases = CASES[:2]
    checks = len(cases) * 3 * len(FACTORS)
    quantile = stats.t.ppf(0.5 + check_confidence(checks) / 2.0, replicates - 1)
    for case, (name, front_end, _) in enumerate(cases):
        closed = band_limited_allan_variance(front_end, DENSITY, DT_NS, FACTORS)
        estimates = numpy.empty((replicates, len(FACTORS), 3))
        for r in range(replicates):
            y = rates(front_end, 5000 + 100 * case + r + seed_offset, ticks)
            for axis in range(3):
                phase = numpy.concatenate([[0.0], numpy.cumsum(y[:, axis] * H)])
                _, deviation, _, _ = allantools.oadev(phase, rate=1.0 / H, data_type='phase',
                                                      taus=FACTORS * H)
                estimates[r, :, axis] = deviation**2
        mean = estimates.mean(axis=0)
        error = estimates.std(axis=0, ddof=1) / math.sqrt(replicates)
        scores = (mean - closed) / error
        assert numpy.all(numpy.abs(scores) < quantile), (name, scores)
        # The short-tau shape, not N**2 / tau: the closed form departs by more than the band.
        plain = numpy.square(DENSITY) / (FACTORS[:, None] * H)
        assert numpy.all(numpy.abs(closed[:3] - plain[:3]) > quantile * error[:3]), name


def test_any_block_partition_gives_the_same_bits():
    """Noise, bias and quantization, three chains, coning: blocks of 1 (150), 7, 64, 1000, 1200."""
    timebase = Timebase(DT_NS)
    chains = [FrontEnds(FrontEnd('sampled', 'butterworth', 100.0, order=3, digital='cic',
                                 sample_rate_hz=5000.0),
                        FrontEnd('integrating', 'second_order', (80.0, 90.0, 100.0))),
              FrontEnds(FrontEnd('integrating', 'first_order', 50.0, digital='fir',
                                 sample_rate_hz=2000.0, fir_coefficients=(0.3, 0.4, 0.3))),
              FrontEnds(accel=FrontEnd('sampled', digital='fir', sample_rate_hz=3000.0,
                                       fir_coefficients=(0.5, 0.5)))]
    spec = error_model_spec('custom', 3, gyro={'noise_density': 1e-4, 'bias': 1e-3,
                                               'quantization': 'delta', 'quantum': 1e-8},
                            accel={'noise_density': 1e-3})

    def run(front_ends, ticks, block_size, first_block=None):
        stream = ImuStream.of(make_model('coning', CONING), timebase, 9.80665,
                              errors=ImuErrorModel(spec, timebase), front_end=front_ends)
        return numpy.concatenate([
            numpy.hstack([block.measured.measured_rates, block.measured.measured_specific_force])
            for block in stream.blocks(1, ticks, block_size, first_block)])

    for front_ends in chains:
        reference = run(front_ends, 1200, 1200)
        for sizes in ((1000,), (7,), (64, 3)):
            assert numpy.array_equal(run(front_ends, 1200, *sizes), reference)
        assert numpy.array_equal(run(front_ends, 150, 1), reference[:150])


def test_without_a_filter_the_noise_keeps_its_bits():
    """No front end, one without a filter, or one on the other sensor: the same gyro bits."""
    plain = rates(None, 9, 500)
    assert numpy.array_equal(rates(FrontEnd('integrating'), 9, 500), plain)
    assert numpy.array_equal(rates(FrontEnd('sampled'), 9, 500), plain)
    timebase = Timebase(DT_NS)
    spec = error_model_spec('custom', 9, gyro={'noise_density': DENSITY},
                            accel={'noise_density': 1e-3})
    both = [ImuErrorModel(spec, timebase, front_end=front_end)
            for front_end in (None, FrontEnds(accel=FrontEnd('sampled', 'first_order', 5.0)))]
    blocks = [next(ImuStream.at_rest(model).blocks(1, 500)).measured for model in both]
    assert numpy.array_equal(blocks[0].measured_rates, blocks[1].measured_rates)
    assert not numpy.array_equal(blocks[0].measured_specific_force,
                                 blocks[1].measured_specific_force)


def test_sampled_and_integrating_differ_as_predicted():
    """First order: sampled N**2 wc / 2; integrating the tick mean's, smaller; covariances."""
    timebase = Timebase(DT_NS)
    spec = error_model_spec('custom', 2, gyro={'noise_density': DENSITY})
    for output, expected in (('sampled', first_order_sampled),
                             ('integrating', first_order_integrating)):
        front_end = FrontEnd(output, 'first_order', (30.0, 50.0, 80.0))
        model = ImuErrorModel(spec, timebase, front_end=FrontEnds(gyro=front_end))
        variances = model.covariance_diagonals()['gyro']
        for axis in range(3):
            truth = expected((30.0, 50.0, 80.0)[axis], DENSITY[axis], 1)[0]
            assert variances[axis] == pytest.approx(truth, rel=1e-12)
    for bandwidth in (30.0, 300.0):
        sampled = first_order_sampled(bandwidth, 1.0, 1)[0]
        mean = first_order_integrating(bandwidth, 1.0, 1)[0]
        assert mean < sampled


def test_the_state_space_is_the_analog_filter():
    """C (jf - A)^-1 B vs scipy.signal.freqs of butter / the first and second order, 1e-10."""
    frequencies = 2.0 * math.pi * numpy.geomspace(0.1, 1000.0, 20)
    cases = [(FrontEnd('sampled', 'butterworth', 40.0, order=order),
              signal.butter(order, 2.0 * math.pi * 40.0, analog=True)) for order in range(1, 9)]
    wn = 2.0 * math.pi * 25.0
    cases.append((FrontEnd('sampled', 'second_order', 25.0, damping=0.2),
                  ([wn * wn], [1.0, 2.0 * 0.2 * wn, wn * wn])))
    for front_end, (b, a) in cases:
        expected = signal.freqs(b, a, frequencies)[1]
        a_, b_, c_ = analog_state_space(front_end, 0)
        got = [(c_ @ numpy.linalg.solve(1j * f * numpy.eye(len(a_)) - a_, b_))[0, 0]
               for f in frequencies]
        assert numpy.allclose(got, expected, rtol=1e-10, atol=0.0), front_end


FRONT_END_OPTIONS = ['--error-model', 'custom', '--gyro-noise-density', '1e-4',
                     '--front-end-gyro-output', 'sampled', '--front-end-gyro-analog',
                     'first_order', '--front-end-gyro-bandwidth-hz', '20']


def allan_report(capsys, tmp_path, *arguments):
    """Return the stdout and the JSON report of ``quat_ref allan ARGUMENTS``."""
    report = tmp_path / 'allan.json'
    report.unlink(missing_ok=True)  # quat_ref never overwrites: a new run
    status = main(['allan', *arguments, '--report', str(report)])
    out, err = capsys.readouterr()
    assert status == 0, err
    return out, json.loads(report.read_text())


def test_quat_ref_allan_takes_the_front_end_on_a_run_and_from_a_bag(capsys, tmp_path):
    """The closed form of a run with front-end options and of a bag of one is the filtered."""
    front_end = FrontEnd('sampled', 'first_order', 20.0)
    out, document = allan_report(capsys, tmp_path, *FRONT_END_OPTIONS, '--dt', '0.001',
                                 '--duration', '20')
    assert 'white noise through the front end of the gyro' in out.splitlines()[0]
    gyro = document['sensors']['gyro']
    expected = band_limited_allan_variance(front_end, (1e-4,) * 3, DT_NS,
                                           gyro['averaging_factors'])
    numpy.testing.assert_allclose(numpy.square(gyro['closed_form']), expected, rtol=1e-12)
    bag = tmp_path / 'bag'
    assert main(['bag', *FRONT_END_OPTIONS, '--duration', '30', '--out', str(bag)]) == 0
    capsys.readouterr()
    out, document = allan_report(capsys, tmp_path, str(bag))
    assert 'the truth is its noiseless output, /truth/imu_front_end' in out
    gyro = document['sensors']['gyro']
    expected = band_limited_allan_variance(front_end, (1e-4,) * 3, document['dt_ns'],
                                           gyro['averaging_factors'])
    numpy.testing.assert_allclose(numpy.square(gyro['closed_form']), expected, rtol=1e-12)
