"""Angular vibration (docs/vibration.md) against closed forms, mpmath, ODEs, quadrature, chi2."""

import json
import math

import mpmath
import numpy
import pytest
from quat_ref_node.core import ParameterError
from quat_ref_node.core.algebra.trig_series import Harmonics
from quat_ref_node.core.errors import DescriptionError
from quat_ref_node.core.motion.description import ModelDescription
from quat_ref_node.core.motion.models import ConingModel, ThreeFrequencyModel
from quat_ref_node.core.motion.translation import make_translation
from quat_ref_node.core.motion.vibration import (AngularVibration, axis_factor, psd_tones,
                                                 tail_bounds, TOLERANCE, Tone, VibratedModel)
from quat_ref_node.parameters import resolve
from reference import conj, hamilton
from scipy.integrate import quad, solve_ivp
from scipy.signal import welch
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

TONES = [Tone(0, 0.02, 7.0, 0.3), Tone(2, 0.01, 7.0, -1.0)]
ROTOR = {'rotor_speed': 4.0, 'rotor_amplitudes': [[0.0, 0.003, 0.0], [0.0, 0.002, 0.0]]}


def angles(vibration: AngularVibration, t, lib=math):
    """Return theta_x, theta_y, theta_z written directly from the parameters."""
    theta = [0, 0, 0]
    for tone in vibration.tones:
        theta[tone.axis] += tone.amplitude * lib.sin(2 * lib.pi * tone.frequency * t + tone.phase)
    for k, amplitudes in enumerate(vibration.rotor_amplitudes, start=1):
        for axis, a in enumerate(amplitudes):
            theta[axis] += a * lib.sin(2 * lib.pi * k * vibration.rotor_speed * t)
    return theta


def closed_form(model: VibratedModel, t, lib=math):
    """Return base(t) o q_x o q_y o q_z from cos/sin of the angles, in ``lib``."""
    alpha, omega = model.base.alpha, model.base.omega
    q = [lib.cos(alpha / 2), 0, lib.sin(alpha / 2) * lib.cos(omega * t),
         lib.sin(alpha / 2) * lib.sin(omega * t)]
    for axis, theta in enumerate(angles(model.vibration, t, lib)):
        factor = [lib.cos(theta / 2), 0, 0, 0]
        factor[axis + 1] = lib.sin(theta / 2)
        q = hamilton(q, factor)
    return q


@pytest.fixture(scope='module')
def model():
    return VibratedModel(ConingModel(0.1, 2.0), AngularVibration(TONES, **ROTOR))


def test_quaternion_matches_the_closed_form(model):
    t = numpy.linspace(0.0, 3.0, 301)
    expected = numpy.array([closed_form(model, s) for s in t], dtype=float)
    assert numpy.max(numpy.abs(model.quaternion(t) - expected)) < 2e-15


def test_rate_matches_mpmath_differentiation(model):
    with mpmath.workdps(30):
        for s in (0.0, 0.123, 1.7, 2.9):
            q = closed_form(model, mpmath.mpf(s), mpmath)
            dq = [mpmath.diff(lambda x, i=i: closed_form(model, x, mpmath)[i], mpmath.mpf(s))
                  for i in range(4)]
            expected = [2 * c for c in hamilton(conj(q), dq)[1:]]
            got = model.angular_velocity([s])[0]
            assert numpy.max(numpy.abs(got - numpy.array(expected, dtype=float))) < 1e-14


def test_integrating_the_rate_returns_the_attitude(model):
    def right(t, q):
        w = model.angular_velocity([t])[0]
        return 0.5 * numpy.array(hamilton(q, [0.0, *w]))
    solution = solve_ivp(right, (0.0, 1.0), model.quaternion([0.0])[0], method='DOP853',
                         rtol=1e-13, atol=1e-13, t_eval=[0.5, 1.0])
    assert numpy.max(numpy.abs(solution.y.T - model.quaternion([0.5, 1.0]))) < 1e-10


def rate_by_rotations(model: VibratedModel, t: float) -> numpy.ndarray:
    """Return the body rate from scipy's rotations and the angles' derivatives."""
    theta = angles(model.vibration, t)
    h = 1e-6
    rates = (numpy.array(angles(model.vibration, t + h))
             - numpy.array(angles(model.vibration, t - h))) / (2 * h)
    alpha, omega = model.base.alpha, model.base.omega
    base_rate = numpy.array([-2 * omega * math.sin(alpha / 2) ** 2,
                             -omega * math.sin(alpha) * math.sin(omega * t),
                             omega * math.sin(alpha) * math.cos(omega * t)])
    rx, ry, rz = (Rotation.from_rotvec(theta[a] * numpy.eye(3)[a]) for a in range(3))
    vibration = (rz.inv().apply(ry.inv().apply([rates[0], 0, 0]))
                 + rz.inv().apply([0, rates[1], 0]) + numpy.array([0, 0, rates[2]]))
    return (rx * ry * rz).inv().apply(base_rate) + vibration


def test_rate_matches_rotations_and_increments_quadrature(model):
    for s in (0.05, 1.3):
        assert numpy.max(numpy.abs(model.angular_velocity([s])[0]
                                   - rate_by_rotations(model, s))) < 1e-8
    dt_ns = 10_000_000
    increments = model.increments(5, 3, dt_ns)
    for row, n in enumerate(range(5, 8)):
        a, b = (n - 1) * 1e-2, n * 1e-2
        for axis in range(3):
            exact = quad(lambda x: model.angular_velocity([x])[0][axis], a, b,
                         epsabs=1e-16, epsrel=1e-13)[0]
            assert abs(increments[row, axis] - exact) < 2e-16 * max(1.0, abs(exact) / 1e-2)


@pytest.mark.parametrize('z', [1e-4, 0.01, 0.25, 1.0])
@pytest.mark.parametrize('order', [0, 1, 3, 6])
def test_tail_bounds_hold_against_mpmath(z, order):
    with mpmath.workdps(40):
        tail = 2 * mpmath.nsum(lambda n: abs(mpmath.besselj(n, z)), [order + 1, mpmath.inf])
        rate = 2 * mpmath.nsum(lambda n: n * abs(mpmath.besselj(n, z)), [order + 1, mpmath.inf])
    value_bound, rate_bound = tail_bounds(z, order)
    assert tail <= value_bound and rate <= rate_bound
    assert value_bound < 3 * tail + 1e-300  # and not loose


@pytest.mark.parametrize('tolerance', [1e-6, 1e-10, TOLERANCE])
def test_axis_factor_error_is_within_its_bound(tolerance):
    base = [2 * math.pi * 3.0, 2 * math.pi * 5.0]
    tones = [(0, 1, 0.3, 0.4), (1, 1, 0.2, -0.5), (0, 2, 0.1, 1.0)]
    factor = axis_factor(tones, base, tolerance)
    assert factor.value_bound <= tolerance
    assert factor.derivative_bound <= tolerance * max(1.0, factor.rate_scale)
    worst = worst_rate = mpmath.mpf(0)
    with mpmath.workdps(40):
        for s in numpy.linspace(0.0, 1.0, 37):
            t = mpmath.mpf(float(s))

            def series(x):
                return mpmath.fsum(mpmath.mpc(c) * mpmath.expj(
                    sum(v_i * b for v_i, b in zip(v, base)) * x) for v, c in factor.terms.items())

            def exact(x):
                return mpmath.expj(sum(a * mpmath.sin(k * base[j] * x + p)
                                       for j, k, a, p in tones) / 2)
            worst = max(worst, abs(series(t) - exact(t)))
            worst_rate = max(worst_rate, abs(mpmath.diff(series, t) - mpmath.diff(exact, t)))
    # The bound is on truncation and pruning; the float64 coefficients add their rounding.
    rounding = 32 * numpy.finfo(float).eps
    assert worst <= factor.value_bound + rounding
    assert worst_rate <= factor.derivative_bound + rounding * factor.rate_scale
    if tolerance > 1e-12:
        assert worst > factor.value_bound * 1e-4  # the bound is not vacuous


def test_random_vibration_psd_is_inside_the_chi2_band():
    level, band, step = 1e-8, (10.0, 89.0), 1.0
    model = VibratedModel(ThreeFrequencyModel(0.0, 0.0, 0.0),
                          AngularVibration(psd=[level, 0.0, 0.0], band=band,
                                           resolution=step, seed=7))
    # Welch over four periods, segments of one period 1 / step: bins on the tone grid.
    dt_ns, periods = 1_000_000, 4
    rate = model._rate.evaluate_ticks(0, periods * 1000, dt_ns)
    assert numpy.max(numpy.abs(rate[:, 1:])) < 1e-15  # about x only: w = theta'
    frequencies, density = welch(rate[:, 0], fs=1000.0, window='boxcar', nperseg=1000,
                                 noverlap=0, detrend=False, scaling='density')
    inside = (frequencies >= band[0]) & (frequencies <= band[1])
    target = (2 * math.pi * frequencies[inside]) ** 2 * level
    ratio = density[inside] / target  # each S chi2_2 / 2
    groups = ratio.reshape(-1, 8)
    alpha = 0.01 / len(groups)
    low, high = chi2.ppf(alpha / 2, 16) / 16, chi2.ppf(1 - alpha / 2, 16) / 16
    assert numpy.all((groups.mean(axis=1) > low) & (groups.mean(axis=1) < high))
    total = chi2.ppf([0.005, 0.995], 2 * len(ratio)) / (2 * len(ratio))
    assert total[0] < ratio.mean() < total[1]
    outside = ~inside & (frequencies > 0)
    assert numpy.max(density[outside]) < 1e-12 * numpy.max(density[inside])


def test_psd_draws_are_keyed_per_axis_and_seed():
    one = psd_tones('vibration.', [1e-8, 1e-8, 0.0], (1.0, 5.0), 1.0, 3, 0)
    two = psd_tones('vibration.', [0.0, 1e-8, 0.0], (1.0, 5.0), 1.0, 3, 0)
    assert [t for t in one if t[0] == 1] == two
    assert psd_tones('vibration.', [1e-8, 0, 0], (1.0, 5.0), 1.0, 4, 0) != \
        [t for t in one if t[0] == 0]


def test_linear_random_vibration_is_the_double_integral_of_its_tones():
    translation = make_translation('random_vibration', {'psd': [0.0, 2.0, 0.0],
                                                        'band': [5.0, 20.0], 'seed': 1})
    tones = psd_tones('', [0.0, 2.0, 0.0], (5.0, 20.0), 1.0, 1, 3)
    t = numpy.linspace(0.0, 1.0, 50)
    expected = -sum(a / (2 * math.pi * k) ** 2 * numpy.sin(2 * math.pi * k * t + p)
                    for _, k, a, p in tones)
    values = Harmonics.from_series(translation.position, translation.base).evaluate(t)
    assert numpy.max(numpy.abs(values[:, 1] - expected)) < 1e-15
    assert numpy.max(numpy.abs(values[:, [0, 2]])) == 0.0


def test_any_block_partition_gives_the_same_bits(model):
    dt_ns = 5_000_000
    whole = model.increments_and_mean_force(1, 60, dt_ns, 9.8)
    parts = [model.increments_and_mean_force(1 + a, b - a, dt_ns, 9.8)
             for a, b in ((0, 7), (7, 33), (33, 60))]
    for k in range(2):
        assert numpy.array_equal(whole[k], numpy.concatenate([p[k] for p in parts]))
    starts = numpy.arange(0, 60) * dt_ns
    between = model.means_between(starts, starts + dt_ns, dt_ns, 9.8)
    assert numpy.array_equal(between[0], whole[0])


def test_everything_off_builds_the_plain_model():
    config = resolve({})
    assert type(config.model) is ThreeFrequencyModel
    assert 'vibration' not in config.description(0).to_json()


@pytest.mark.parametrize('values', [
    {'vibration.preset': 'coning'}, {'vibration.preset': 'sculling'},
    {'vibration.psd': [0, 1e-9, 0], 'vibration.band': [5.0, 12.0], 'vibration.seed': 5},
    {'vibration.tones': [0, 0.01, 5.0, 0.0], 'vibration.rotor_speed': 2.0,
     'vibration.rotor_amplitudes': [0.0, 0.001, 0.0]}])
def test_description_round_trip(values):
    config = resolve(values)
    description = config.description(123)
    back = ModelDescription.from_json(description.to_json())
    assert back == description and back.build_model() == config.model
    assert numpy.array_equal(back.build_model().increments(1, 20, config.dt_ns),
                             config.model.increments(1, 20, config.dt_ns))
    if config.motion is not None:
        assert numpy.array_equal(back.build_motion().block(1, 10, config.dt_ns).delta_velocity,
                                 config.motion.block(1, 10, config.dt_ns).delta_velocity)


def test_coning_preset_drifts_like_classical_coning():
    # w_x = theta_y' sin(theta_z) for q_y o q_z; theta_y = A sin, theta_z = A cos: the mean
    # x rate is +Omega A^2 / 2 to second order in A.
    config = resolve({'vibration.preset': 'coning', 'k1': 0.0, 'k2': 0.0, 'k3': 0.0,
                      'dt': 1e-3})
    increments = config.model.increments(1, 1000, config.dt_ns)
    omega, amplitude = 2 * math.pi * 10.0, 1e-3
    assert increments[:, 0].sum() == pytest.approx(0.5 * omega * amplitude ** 2, rel=1e-5)


@pytest.mark.parametrize('values, name', [
    ({'vibration.tones': [5, 0.01, 5.0, 0.0]}, 'vibration.tones[0].axis'),
    ({'vibration.tones': [0, 0.9, 5.0, 0.0]}, 'vibration.tones[0].amplitude'),
    ({'vibration.tones': [0, 0.01, 0.0, 0.0]}, 'vibration.tones[0].frequency'),
    ({'vibration.tones': [0, 0.01, 5.0]}, 'vibration.tones'),
    ({'vibration.psd': [1e-8, 0, 0], 'vibration.band': [1.0, 1000.0]}, 'vibration.resolution'),
    ({'vibration.psd': [1e-8, 1e-8, 1e-8], 'vibration.band': [10.0, 50.0]}, 'vibration'),
    ({'vibration.psd': [1e-8, 0, 0], 'vibration.band': [50.0, 10.0]}, 'vibration.band'),
    ({'vibration.rotor_amplitudes': [0.01, 0, 0]}, 'vibration.rotor_speed'),
    ({'vibration.preset': 'sculling', 'translation': 'circle'}, 'translation'),
])
def test_bad_parameters_are_named(values, name):
    with pytest.raises(ParameterError) as error:
        resolve(values)
    assert error.value.name == name
    assert 'expected' in str(error.value)


def test_quat_ref_increments_writes_the_vibrated_increments(capsys, tmp_path):
    from quat_ref_node.cli import main
    params = tmp_path / 'vibration.yaml'
    params.write_text('/**:\n  ros__parameters:\n    vibration.preset: coning\n'
                      '    vibration.tones: [0.0, 0.002, 3.0, 0.5]\n    dt: 0.001\n')
    assert main(['increments', '--params', str(params), '--count', '5', '--format',
                 'csv']) == 0
    rows = [line.split(',') for line in capsys.readouterr().out.splitlines()
            if line and line[0].isdigit()]
    expected = resolve({'vibration.preset': 'coning', 'vibration.tones': [0, 0.002, 3.0, 0.5],
                        'dt': 0.001})
    values = numpy.array([[float(v) for v in row[2:5]] for row in rows])
    assert values.shape == (5, 3)
    numpy.testing.assert_allclose(values, expected.model.increments(1, 5, 1_000_000),
                                  rtol=1e-15, atol=0)


@pytest.mark.parametrize('vibration', [{'bogus': 1}, {'tones': [[0, 0.01, 5.0]]},
                                       {'psd': [1e-8, 0, 0], 'band': [1.0, 1000.0]}, [1]])
def test_a_bad_described_vibration_is_refused(vibration):
    text = resolve({'vibration.preset': 'coning'}).description(0).to_json()
    data = json.loads(text)
    data['vibration'] = vibration
    with pytest.raises(DescriptionError):
        ModelDescription.from_json(json.dumps(data))


def test_linear_random_vibration_psd_is_inside_the_chi2_band():
    level, band = 0.5, (20.0, 179.0)
    translation = make_translation('random_vibration', {'psd': [0.0, 0.0, level],
                                                        'band': list(band), 'seed': 11})
    acceleration = translation.position[2].derivative(translation.base) \
        .derivative(translation.base)
    t = numpy.arange(2000) * 1e-3
    values = Harmonics.from_series([acceleration], translation.base).evaluate(t)[:, 0]
    frequencies, density = welch(values, fs=1000.0, window='boxcar', nperseg=1000,
                                 noverlap=0, detrend=False, scaling='density')
    inside = (frequencies >= band[0]) & (frequencies <= band[1])
    ratio = density[inside] / level
    groups = ratio.reshape(-1, 16).mean(axis=1)
    alpha = 0.01 / len(groups)
    assert numpy.all((groups > chi2.ppf(alpha / 2, 32) / 32)
                     & (groups < chi2.ppf(1 - alpha / 2, 32) / 32))
    assert numpy.max(density[~inside & (frequencies > 0)]) < 1e-20
