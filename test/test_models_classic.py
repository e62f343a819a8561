"""
The classical reference models (coning, regular precession) against independent computations.

References: the quaternions of docs/model.md §4 and §5 written in mpmath, differentiated
numerically (``mpmath.diff``) and integrated by Gauss-Legendre quadrature
(``test/reference.py``); the closed-form rates and increments of docs/model.md §4 and §5;
scipy ODE integration of ``dL/dt = L o (0, omega) / 2``.

Quaternions, rates and increments are held to a few ulp of their scale at every time, up to
tick 987 654 and t = 9876.5 s (measured at most 1 ulp): the float64 phase ``f t`` would lose
about 1e-11 there, which the naive route shown in
test_naive_phase_misses_the_bound_at_late_ticks does.
"""

import math

import mpmath
import numpy
import pytest
from quat_ref_node.cli import main
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.core.motion.models import ConingModel, make_model, PrecessionModel
from quat_ref_node.parameters import resolve
from reference import ConingReference, hamilton, PrecessionReference
from scipy.integrate import solve_ivp

EPS = numpy.finfo(float).eps
#: A few ulp of the values' scale: what exact phases leave (measured at most 1 ulp).
FULL_PRECISION = 4 * EPS
DT_NS = 10_000_000  # 10 ms
TIMES = numpy.array([0.0, 0.37, 1.5, 12.25, 333.0, 9876.5])
TICKS = [1, 2, 77, 12_345, 987_654]

CONING = {'alpha': 0.3, 'omega': 2.0}
PRECESSION = {'omega_p': 0.7, 'omega_s': -1.3, 'theta': 1.1}


CASES = [
    (ConingModel, CONING, ConingReference),
    (ConingModel, {'alpha': 2.9, 'omega': -35.0}, ConingReference),
    (PrecessionModel, PRECESSION, PrecessionReference),
    (PrecessionModel, {'omega_p': 4.0, 'omega_s': 4.0, 'theta': 0.02}, PrecessionReference),
]


def _as_float(values) -> numpy.ndarray:
    return numpy.array([float(v) for v in values])


@pytest.mark.parametrize('cls, params, reference_cls', CASES)
def test_quaternion_matches_the_formula_and_is_unit(cls, params, reference_cls):
    """The model's quaternion is docs/model.md's, of unit norm, at small and large times."""
    model = cls(**params)
    reference = reference_cls(**params)
    expected = numpy.array([_as_float(reference.quaternion(mpmath.mpf(t))) for t in TIMES])
    numpy.testing.assert_allclose(model.quaternion(TIMES), expected, rtol=0,
                                  atol=FULL_PRECISION)
    numpy.testing.assert_allclose(numpy.linalg.norm(model.quaternion(TIMES), axis=1), 1.0,
                                  rtol=0, atol=FULL_PRECISION)


@pytest.mark.parametrize('cls, params, reference_cls', CASES)
def test_rate_matches_numerical_differentiation(cls, params, reference_cls):
    """``omega = 2 conj(L) o dL/dt`` with dL/dt from mpmath.diff equals the derived rate."""
    model = cls(**params)
    reference = reference_cls(**params)
    expected = numpy.array([_as_float(reference.angular_velocity(mpmath.mpf(t)))
                            for t in TIMES])
    scale = max(1.0, float(numpy.max(numpy.abs(expected))))
    numpy.testing.assert_allclose(model.angular_velocity(TIMES), expected, rtol=0,
                                  atol=FULL_PRECISION * scale)


@pytest.mark.parametrize('cls, params, reference_cls', CASES)
def test_increments_match_quadrature(cls, params, reference_cls):
    """Increments equal 30-digit Gauss-Legendre quadrature to a few ulp, at any tick."""
    model = cls(**params)
    reference = reference_cls(**params)
    for n in TICKS:
        expected = _as_float(reference.increment(n, DT_NS))
        got = model.increments(n, 1, DT_NS)[0]
        scale = max(1e-3, numpy.max(numpy.abs(expected)))
        numpy.testing.assert_allclose(got, expected, rtol=0, atol=FULL_PRECISION * scale)


def test_naive_phase_misses_the_bound_at_late_ticks():
    """
    docs/model.md §4's increments with a float64 phase fail the bound the model meets.

    At tick 987 654 and Omega = -35 rad/s the midpoint phase Omega (n - 1/2) h is about 3.5e5
    rad, rounded to 6e-11 rad: a thousand times the bound of test_increments_match_quadrature.
    """
    alpha, omega = 2.9, -35.0
    model = ConingModel(alpha, omega)
    reference = ConingReference(alpha, omega)
    h = DT_NS * 1e-9
    amplitude = 2.0 * math.sin(alpha) * math.sin(omega * h / 2)
    naive_errors, exact_errors = [], []
    for n in TICKS[-1:] + [TICKS[-1] - 1, TICKS[-1] - 2, TICKS[-1] - 3]:
        expected = _as_float(reference.increment(n, DT_NS))
        phase = omega * ((n - 0.5) * h)
        naive = numpy.array([-2.0 * omega * h * math.sin(alpha / 2) ** 2,
                             -amplitude * math.sin(phase), amplitude * math.cos(phase)])
        scale = numpy.max(numpy.abs(expected))
        naive_errors.append(numpy.max(numpy.abs(naive - expected)) / scale)
        exact_errors.append(numpy.max(numpy.abs(model.increments(n, 1, DT_NS)[0] - expected))
                            / scale)
    assert max(exact_errors) <= FULL_PRECISION
    assert max(naive_errors) > 1000 * FULL_PRECISION


def test_coning_closed_forms():
    """docs/model.md §4's closed-form coning rate and increments hold."""
    alpha, omega = CONING['alpha'], CONING['omega']
    model = ConingModel(**CONING)
    expected_rate = numpy.stack([
        numpy.full_like(TIMES, -2.0 * omega * math.sin(alpha / 2) ** 2),
        -omega * math.sin(alpha) * numpy.sin(omega * TIMES),
        omega * math.sin(alpha) * numpy.cos(omega * TIMES)], axis=1)
    numpy.testing.assert_allclose(model.angular_velocity(TIMES), expected_rate, rtol=0,
                                  atol=1e-12)
    h = DT_NS * 1e-9
    ticks = numpy.arange(1, 2001)
    midpoints = (ticks - 0.5) * h
    amplitude = 2.0 * math.sin(alpha) * math.sin(omega * h / 2)
    expected = numpy.stack([
        numpy.full(len(ticks), -2.0 * omega * h * math.sin(alpha / 2) ** 2),
        -amplitude * numpy.sin(omega * midpoints),
        amplitude * numpy.cos(omega * midpoints)], axis=1)
    numpy.testing.assert_allclose(model.increments(1, len(ticks), DT_NS), expected, rtol=0,
                                  atol=1e-15)
    # The x gyro drifts at Omega (1 - cos alpha) although the quaternion is periodic.
    total = model.increments(1, len(ticks), DT_NS).sum(axis=0)
    assert total[0] == pytest.approx(-omega * (1 - math.cos(alpha)) * len(ticks) * h,
                                     rel=1e-12)
    period = 2 * math.pi / omega
    numpy.testing.assert_allclose(model.quaternion([1.0 + period]), model.quaternion([1.0]),
                                  atol=1e-14)


def test_coning_does_not_start_at_identity():
    """At t = 0 the coning body is tilted by alpha about y, as the docstring says."""
    q0 = ConingModel(**CONING).quaternion_at_ticks(0, 1, DT_NS)[0]
    alpha = CONING['alpha']
    numpy.testing.assert_allclose(q0, [math.cos(alpha / 2), 0, math.sin(alpha / 2), 0],
                                  atol=1e-16)


def test_precession_closed_form_rate():
    """
    Precession's rate is docs/model.md §5's.

    ``omega = (ws + wp cos th, wp sin th sin ws t, wp sin th cos ws t)``.
    """
    wp, ws, th = PRECESSION['omega_p'], PRECESSION['omega_s'], PRECESSION['theta']
    expected = numpy.stack([
        numpy.full_like(TIMES, ws + wp * math.cos(th)),
        wp * math.sin(th) * numpy.sin(ws * TIMES),
        wp * math.sin(th) * numpy.cos(ws * TIMES)], axis=1)
    numpy.testing.assert_allclose(PrecessionModel(**PRECESSION).angular_velocity(TIMES),
                                  expected, rtol=0, atol=1e-12)


def test_coning_is_precession_with_opposite_rates():
    """Coning (alpha, Omega) is precession (Omega, -Omega, alpha): same attitude, rate, ticks."""
    for alpha, omega in ((0.3, 2.0), (1e-3, 50.0), (3.0, -0.4)):
        coning = ConingModel(alpha, omega)
        precession = PrecessionModel(omega, -omega, alpha)
        numpy.testing.assert_allclose(precession.quaternion(TIMES), coning.quaternion(TIMES),
                                      rtol=0, atol=FULL_PRECISION)
        numpy.testing.assert_allclose(precession.angular_velocity(TIMES),
                                      coning.angular_velocity(TIMES), rtol=0,
                                      atol=FULL_PRECISION * abs(omega))
        numpy.testing.assert_allclose(precession.increments(5, 1000, DT_NS),
                                      coning.increments(5, 1000, DT_NS), rtol=0, atol=1e-16)


@pytest.mark.parametrize('cls, params, reference_cls', CASES)
def test_ode_integration_reproduces_the_quaternion(cls, params, reference_cls):
    """Integrating ``dL/dt = L o (0, omega) / 2`` from L(0) with scipy gives L(t)."""
    model = cls(**params)

    def derivative(t, q):
        omega = model.angular_velocity([t])[0]
        return 0.5 * numpy.array(hamilton(q, [0.0, *omega]))

    times = numpy.linspace(0.0, 20.0, 41)
    solution = solve_ivp(derivative, (0.0, 20.0), model.quaternion([0.0])[0], method='DOP853',
                         t_eval=times, rtol=1e-12, atol=1e-13)
    assert solution.success
    numpy.testing.assert_allclose(solution.y.T, model.quaternion(times), rtol=0, atol=2e-9)


@pytest.mark.parametrize('name, params, bad', [
    ('coning', {'alpha': -0.1, 'omega': 1.0}, 'alpha'),
    ('coning', {'alpha': 3.2, 'omega': 1.0}, 'alpha'),
    ('coning', {'alpha': 0.1, 'omega': float('nan')}, 'omega'),
    ('coning', {'alpha': 0.1, 'omega': 2e4}, 'omega'),
    ('precession', {'omega_p': 1.0, 'omega_s': float('inf'), 'theta': 0.1}, 'omega_s'),
    ('precession', {'omega_p': -2e4, 'omega_s': 1.0, 'theta': 0.1}, 'omega_p'),
    ('precession', {'omega_p': 1.0, 'omega_s': 1.0, 'theta': -0.5}, 'theta'),
    ('precession', {'omega_p': 1.0, 'omega_s': 1.0, 'theta': True}, 'theta'),
])
def test_bad_parameters_are_refused_by_name_value_and_range(name, params, bad):
    """A bad value raises ParameterError naming the parameter, the value and the range."""
    with pytest.raises(ParameterError) as caught:
        make_model(name, params)
    message = str(caught.value)
    assert caught.value.name == bad
    assert repr(params[bad]) in message
    assert 'expected a finite real number in [' in message


def test_models_are_selectable_through_the_parameter_table(capsys):
    """Models coning and precession resolve with their own parameters; the CLI has them."""
    config = resolve({'model': 'coning', 'alpha': 0.2, 'omega': 3.0, 'k1': 5.0})
    assert config.model_name == 'coning'
    assert config.model_parameters == {'alpha': 0.2, 'omega': 3.0}
    config = resolve({'model': 'precession'})
    assert set(config.model_parameters) == {'omega_p', 'omega_s', 'theta'}
    with pytest.raises(ParameterError, match="'theta'"):
        resolve({'model': 'precession', 'theta': 4.0})
    assert main(['increments', '--model', 'coning', '--alpha', '0.3', '--omega', '2',
                 '--dt', '0.01', '--count', '2']) == 0
    rows = capsys.readouterr().out.strip().splitlines()
    first = [float(v) for v in rows[1].split(',')]
    expected = ConingModel(0.3, 2.0).increments(1, 1, DT_NS)[0]
    numpy.testing.assert_array_equal(first[2:5], expected)
