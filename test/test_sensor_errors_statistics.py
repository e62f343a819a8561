"""
The IMU error model's statistics against independent closed forms.

Allan deviations (allantools ``oadev`` of the cumulative angle) of every random term and of
every preset lie within the chi-square interval (Greenhall's equivalent degrees of freedom) of
the IEEE 952 closed forms; the innovations of the published bias truth are N(0, 1) for the
exact discretisation and not for a "hold" one; the white term passes a chi-square variance
test. Each test is a family of checks whose false-alarm rate is bounded
(statistics_bounds.py) and runs with several seeds (its base seed + ``seed_offset``); each
closed form is written here or in allan_reference.py, not taken from the model.
"""

import math

from allan_reference import (angle, assert_adev_within_bounds, bounds, DT, flicker_avar,
                             gauss_markov_avar, sensor_avar, simulate, TICKS)
import allantools
import mpmath
import numpy
from quat_ref_node.core.imu.error_model import error_model_spec, preset
from scipy import stats
from statistics_bounds import (check_confidence, correlation_bound, FAMILY_FALSE_ALARM,
                               normal_quantile)


def test_white_noise_allan_deviation_is_n_over_root_tau(seed_offset):
    """White noise of density N: ADEV**2 = N**2 / tau, for tau = 0.01 ... 10 s."""
    density = 1.0e-3
    values, _ = simulate(error_model_spec('custom', 11 + seed_offset,
                                          gyro={'noise_density': density}))
    assert_adev_within_bounds(angle(values['measured_increments'], 0),
                              lambda tau: density**2 / tau,
                              [(1, 0), (10, 0), (100, 0), (1000, 0)], check_confidence(4))


def test_white_noise_passes_the_chi_square_variance_test(seed_offset):
    """Sum of y**2 / (N**2 dt) over 3 x 100 000 ticks is chi-square with 300 000 d.o.f."""
    density = 2.0e-4
    spec = error_model_spec('custom', 12 + seed_offset, gyro={'noise_density': density})
    values, _ = simulate(spec, ticks=100_000)
    statistic = numpy.sum(values['measured_increments']**2) / (density**2 * DT)
    p = stats.chi2.cdf(statistic, 300_000)
    assert FAMILY_FALSE_ALARM / 2 < p < 1 - FAMILY_FALSE_ALARM / 2, (statistic, p)


def test_rate_random_walk_allan_deviation_is_k_squared_tau_over_3(seed_offset):
    """Rate random walk K alone: ADEV**2 = K**2 tau / 3 at every tau = m dt (exact integral)."""
    k = 1.0e-4
    values, _ = simulate(error_model_spec('custom', 13 + seed_offset, gyro={'random_walk': k}))
    assert_adev_within_bounds(angle(values['measured_increments'], 1),
                              lambda tau: k**2 * tau / 3.0,
                              [(1, -2), (10, -2), (100, -2), (1000, -2)], check_confidence(4))


def test_gauss_markov_allan_deviation_follows_its_closed_form(seed_offset):
    """One Gauss-Markov bias (sigma, tau_c = 1 s) below, at and far above tau_c."""
    sigma, tau_c = 1.0e-3, 1.0
    values, _ = simulate(error_model_spec('custom', 14 + seed_offset,
                                          gyro={'markov': [(sigma, tau_c)]}))
    assert_adev_within_bounds(angle(values['measured_increments'], 2),
                              lambda tau: gauss_markov_avar(sigma, tau_c, tau),
                              [(10, -2), (100, -2), (3000, 0)], check_confidence(3))


def test_bias_instability_allan_deviation_is_the_decade_sum_and_flat_at_f(seed_offset):
    """Bias instability F over [0.1, 100] s: the decade GM sum, flat near F in [1, 10] s."""
    floor, low, high = 1.0e-4, 0.1, 100.0
    for span_low, span_high in [(low, high), (1.0, 1.0e6)]:
        for tau in numpy.geomspace(10 * span_low, span_high / 10, 60):
            ratio = math.sqrt(flicker_avar(floor, span_low, span_high, tau)) / floor
            assert 0.977 <= ratio <= 1.010, (span_low, span_high, tau, ratio)
    values, _ = simulate(error_model_spec('custom', 15 + seed_offset, gyro={
        'bias_instability': floor, 'bias_instability_tau_min': low,
        'bias_instability_tau_max': high}))
    assert_adev_within_bounds(angle(values['measured_increments'], 0),
                              lambda tau: flicker_avar(floor, low, high, tau),
                              [(100, -1), (1000, -1)], check_confidence(2))


def test_delta_quantization_adds_white_phase_noise_3_q2_over_tau2(seed_offset):
    """Delta quantum q under white noise of 2 q per tick: ADEV**2 = N**2/tau + q**2/(4 tau**2)."""
    quantum = 1.0e-6
    density = 2.0 * quantum / math.sqrt(DT)
    values, _ = simulate(error_model_spec('custom', 16 + seed_offset, gyro={
        'noise_density': density, 'quantization': 'delta', 'quantum': quantum}))
    increments = values['measured_increments']
    counts = numpy.rint(increments / quantum)
    assert numpy.array_equal(counts * quantum, increments)
    q_rms = quantum / math.sqrt(12.0)  # Q: the angle rounding error's standard deviation
    assert_adev_within_bounds(angle(increments, 0),
                              lambda tau: density**2 / tau + 3.0 * q_rms**2 / tau**2,
                              [(1, 0), (2, 0), (4, 0)], check_confidence(3))
    # Without the quantization term the closed form (3 % lower) is outside the interval at m = 1.
    used, devs, _, _ = allantools.oadev(angle(increments, 0), rate=1.0 / DT, taus=[DT])
    low, _ = bounds(devs[0], 1, 0, TICKS + 1, check_confidence(3))
    assert density / math.sqrt(DT) < low


def test_rate_ramp_allan_deviation_is_r_tau_over_root_2():
    """A ramp R alone is deterministic: ADEV = R tau / sqrt(2) to rounding."""
    ramp = 3.0e-5
    values, _ = simulate(error_model_spec('custom', 17, gyro={'rate_ramp': ramp}), ticks=20_000)
    taus = [DT * m for m in (1, 10, 100, 1000)]
    used, devs, _, _ = allantools.oadev(angle(values['measured_increments'], 0),
                                        rate=1.0 / DT, taus=taus)
    numpy.testing.assert_allclose(devs, ramp * numpy.array(used) / math.sqrt(2.0), rtol=1e-6)


def test_accelerometer_terms_follow_the_same_closed_forms(seed_offset):
    """Accelerometer white noise plus acceleration random walk: N**2/tau + K**2 tau/3."""
    density, k = 1.0e-3, 2.0e-4
    spec = error_model_spec('custom', 18 + seed_offset,
                            accel={'noise_density': density, 'random_walk': k})
    values, _ = simulate(spec, with_force=True)
    assert not numpy.any(values['measured_increments'])  # the gyro has no error term
    assert_adev_within_bounds(angle(values['measured_velocity_increments'], 0),
                              lambda tau: density**2 / tau + k**2 * tau / 3.0,
                              [(1, 0), (100, 0), (1000, -2)], check_confidence(3))


def gm_discretisation(sigma: float, tau: float, dt: float):
    """
    Return (a, carry, Q11, Q12, Q22) of a Gauss-Markov bias and its integral, by quadrature.

    Van Loan's integrals over the tick of the continuous process driven by white noise of
    intensity 2 sigma**2 / tau: a response r after the impulse moves the bias by
    e**(-r/tau) and its integral by tau (1 - e**(-r/tau)).

    :param sigma: stationary standard deviation.
    :param tau: correlation time, s.
    :param dt: the tick, s.
    """
    with mpmath.workdps(30):
        q = mpmath.mpf(2) * sigma**2 / tau
        bias = lambda r: mpmath.exp(-r / tau)  # noqa: E731
        integral = lambda r: tau * (1 - mpmath.exp(-r / tau))  # noqa: E731
        q11 = q * mpmath.quad(lambda r: bias(r)**2, [0, dt])
        q12 = q * mpmath.quad(lambda r: bias(r) * integral(r), [0, dt])
        q22 = q * mpmath.quad(lambda r: integral(r)**2, [0, dt])
        return (float(mpmath.exp(-dt / tau)), float(tau * (1 - mpmath.exp(-dt / tau))),
                float(q11), float(q12), float(q22))


def innovations(beta, increments, beta0, decay, carry, q11, q12, q22):
    """
    Return the two innovation sequences of a bias and its tick integrals.

    z1 = (beta_n - a beta_{n-1}) / sqrt(Q11) and z2 = (Δbeta_n - carry beta_{n-1} -
    (Q12/Q11) w_n) / sqrt(Q22 - Q12**2/Q11), w_n = beta_n - a beta_{n-1}.

    :param beta: bias at each tick's end.
    :param increments: its tick integrals.
    :param beta0: the bias at tick 0.
    :param decay: a.
    :param carry: the integral of the bias's decay over a tick.
    :param q11: Q11.
    :param q12: Q12.
    :param q22: Q22.
    """
    before = numpy.concatenate([[beta0], beta[:-1]])
    w = beta - decay * before
    z1 = w / math.sqrt(q11)
    z2 = (increments - carry * before - q12 / q11 * w) / math.sqrt(q22 - q12**2 / q11)
    return z1, z2


def test_gauss_markov_innovations_of_the_bias_truth_are_standard_normal(seed_offset):
    """
    KS: the published bias's innovations are N(0, 1); a 'hold' discretisation fails z2.

    13 checks share the family's false-alarm rate: per axis the two KS tests, the
    correlation of z1 and z2 (Fisher's bound) and the lag-1 regression of the bias (within
    z standard errors ``sqrt((1 - a**2) / n)``); then the hold's z1.
    """
    sigma, tau, ticks = 2.0e-3, 0.05, 20_000  # dt / tau = 0.2
    spec = error_model_spec('custom', 19 + seed_offset,
                            gyro={'markov': [{'sigma': sigma, 'tau': tau}]})
    values, model = simulate(spec, ticks=ticks)
    constants = gm_discretisation(sigma, tau, DT)
    beta0 = model.description().realised['gyro'].markov_initial[0]
    confidence = check_confidence(13)
    for axis in range(3):
        beta = values['gyro_bias_rate_at_end'][:, axis]
        increments = values['gyro_bias_mean_rate'][:, axis] * DT
        z1, z2 = innovations(beta, increments, beta0[axis], *constants)
        assert stats.kstest(z1, 'norm').pvalue > 1 - confidence
        assert stats.kstest(z2, 'norm').pvalue > 1 - confidence
        assert abs(numpy.corrcoef(z1, z2)[0, 1]) < correlation_bound(ticks, confidence)
        decay = constants[0]
        estimate = numpy.dot(beta[1:], beta[:-1]) / numpy.dot(beta[:-1], beta[:-1])
        assert abs(estimate - decay) < (normal_quantile(confidence)
                                        * math.sqrt((1.0 - decay**2) / ticks))
    # The same bias held constant over each tick: beta is right, its integral is not.
    decay, _, q11, _, _ = constants
    rng = numpy.random.default_rng(20 + seed_offset)
    held = numpy.empty(ticks)
    previous = beta0[0]
    for n, noise in enumerate(rng.standard_normal(ticks) * math.sqrt(q11)):
        held[n] = previous = decay * previous + noise
    hold_increments = DT * numpy.concatenate([[beta0[0]], held[:-1]])
    z1, z2 = innovations(held, hold_increments, beta0[0], *constants)
    assert stats.kstest(z1, 'norm').pvalue > 1 - confidence
    assert stats.kstest(z2, 'norm').pvalue < 1e-10


def test_rate_random_walk_innovations_are_standard_normal_and_hold_fails(seed_offset):
    """RRW: Q = K**2 [[dt, dt**2/2], [dt**2/2, dt**3/3]] whitens the bias truth; hold does not."""
    k, ticks = 1.0e-3, 20_000
    values, _ = simulate(error_model_spec('custom', 21 + seed_offset, gyro={'random_walk': k}),
                         ticks=ticks)
    constants = (1.0, DT, k**2 * DT, k**2 * DT**2 / 2.0, k**2 * DT**3 / 3.0)
    beta = values['gyro_bias_rate_at_end'][:, 1]
    z1, z2 = innovations(beta, values['gyro_bias_mean_rate'][:, 1] * DT, 0.0, *constants)
    assert stats.kstest(z1, 'norm').pvalue > 1 - check_confidence(2)
    assert stats.kstest(z2, 'norm').pvalue > 1 - check_confidence(2)
    hold = DT * numpy.concatenate([[0.0], beta[:-1]])
    assert stats.kstest(innovations(beta, hold, 0.0, *constants)[1], 'norm').pvalue < 1e-10


#: The gyro Allan deviations (rad/s) of the presets at dt = 0.01 s, as published.
PRESET_TABLE = {
    'consumer': ('2.443e-3', '2.444e-4', '2.623e-5', '1.284e-5'),
    'tactical': ('2.618e-4', '2.621e-5', '4.607e-6', '3.938e-6'),
    'navigation': ('5.818e-6', '5.818e-7', '5.98e-8', '2.48e-8'),
}
TABLE_TAUS = (0.01, 1.0, 100.0, 1000.0)


def test_preset_table_matches_the_closed_forms():
    """The published table is each preset's N, F and K closed forms, to its printed digits."""
    for name, row in PRESET_TABLE.items():
        gyro = preset(name).gyro
        for tau, printed in zip(TABLE_TAUS, row):
            mantissa = printed.split('e')[0]
            half_unit = 0.5 * 10.0**(int(printed.split('e')[1]) - len(mantissa) + 2)
            value = math.sqrt(sensor_avar(gyro, tau, with_quantization=False))
            assert abs(value - float(printed)) <= half_unit, (name, tau, value, printed)


def test_preset_allan_deviations_are_within_bounds(seed_offset):
    """Each preset, simulated for an hour at 100 Hz, matches its closed forms (both sensors)."""
    specs = [preset(name, seed=22 + seed_offset)
             for name in ('consumer', 'tactical', 'navigation')]
    gyro_checks, accel_checks = [(1, 0), (100, 0), (1000, 0)], [(1, 0), (100, 0)]
    checks = sum(len(gyro_checks) + (len(accel_checks) if any(spec.accel.noise_density) else 0)
                 for spec in specs)
    confidence = check_confidence(checks)
    for spec in specs:
        values, _ = simulate(spec, with_force=True)
        assert_adev_within_bounds(angle(values['measured_increments'], 0),
                                  lambda tau: sensor_avar(spec.gyro, tau, True), gyro_checks,
                                  confidence)
        if any(spec.accel.noise_density):
            assert_adev_within_bounds(angle(values['measured_velocity_increments'], 1),
                                      lambda tau: sensor_avar(spec.accel, tau, True),
                                      accel_checks, confidence)
