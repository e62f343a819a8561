"""
Exact increments and mean specific force against 30-digit quadrature of independent rates.

The reference rate is ``2 conj(L) o dL/dt`` with dL/dt from ``mpmath.diff`` of eq. 4 written in
:mod:`reference`; the reference increment is its Gauss-Legendre integral over the tick.
"""

import math

import mpmath
import numpy
import pytest
from quat_ref_node.core import compute_block, make_model, Timebase
from reference import (closed_form_angle, conj, hamilton, random_parameters, rate_terms,
                       ThreeFrequencyReference, tick_time)

EPS = numpy.finfo(float).eps
#: Phases are reduced exactly (core/algebra/phase.py), so values keep float64's full precision at
#: any time: a few ulp, measured at most 5.5e-16 relative up to 1e7 s.
FULL_PRECISION = 16 * EPS

#: docs/model.md §10: the paper's four cases, eta = 1, xi = 0, dt = 0.1 s, 2000 s.
PAPER_CASES = {
    'fig1_2': (0.015, 0.025, 0.005),
    'fig3_4': (0.015, 0.025, 0.03),
    'fig5_6': (0.048, 0.012, 0.012),
    'fig7_8': (0.005, 0.025, 0.025),
}
PAPER_DT_NS = 100_000_000
PAPER_TICKS = 20_000


def paper_parameters(case: str) -> dict:
    """
    Return the parameters of one of the paper's cases.

    :param case: a key of :data:`PAPER_CASES`.
    """
    return dict(zip(('k1', 'k2', 'k3'), PAPER_CASES[case]), eta=1.0, xi=0.0)


def relative_error(got: numpy.ndarray, expected) -> float:
    """
    Return the largest component error relative to the expected vector's magnitude.

    :param got: the code's vector.
    :param expected: the reference vector (mpmath numbers or floats).
    """
    expected = numpy.array([float(x) for x in expected])
    return float(numpy.max(numpy.abs(got - expected)) / numpy.linalg.norm(expected))


@pytest.mark.parametrize('seed', [71, 72, 73])
@pytest.mark.parametrize('dt_ns', [7, 1_000_000, 10_000_000, 1_000_000_000])
def test_increments_equal_quadrature_of_independent_rate(seed, dt_ns):
    """Random parameters, ticks 1, 2 and one up to 100 s: relative error a few ulp."""
    rng = numpy.random.default_rng(seed)
    parameters = random_parameters(rng)
    model = make_model('three_frequency', parameters)
    reference = ThreeFrequencyReference(**parameters)
    for n in (1, 2, int(rng.integers(3, 100 * 10**9 // dt_ns))):
        got = model.increments(n, 1, dt_ns)[0]
        error = relative_error(got, reference.increment(n, dt_ns))
        assert error < FULL_PRECISION


@pytest.mark.parametrize('case', sorted(PAPER_CASES))
def test_paper_case_is_finite_and_equals_quadrature(case):
    """Each paper case, resonant ones included: finite over 2000 s, equal to quadrature."""
    parameters = paper_parameters(case)
    model = make_model('three_frequency', parameters)
    block = compute_block(model, Timebase(PAPER_DT_NS), 1, PAPER_TICKS, gravity=9.80665)
    for values in (block.increments, block.rates, block.quaternions, block.specific_force):
        assert numpy.all(numpy.isfinite(values))
    reference = ThreeFrequencyReference(**parameters)
    rng = numpy.random.default_rng(81)
    for n in (1, 2, PAPER_TICKS, *rng.integers(3, PAPER_TICKS, 3)):
        assert relative_error(block.increments[n - 1], reference.increment(n, PAPER_DT_NS)) \
            < FULL_PRECISION
        expected_q = [float(x) for x in reference.quaternion(tick_time(n, PAPER_DT_NS))]
        assert numpy.max(numpy.abs(block.quaternions[n - 1] - expected_q)) < FULL_PRECISION


@pytest.mark.parametrize('case', ['fig5_6', 'fig7_8'])
def test_paper_cases_with_k2_equal_k3_have_lambda1_equal_lambda2(case):
    """With k2 = k3, eta = 1, xi = 0 the quaternion has lambda1(t) = lambda2(t)."""
    model = make_model('three_frequency', paper_parameters(case))
    q = model.quaternion_at_ticks(0, PAPER_TICKS + 1, PAPER_DT_NS)
    assert numpy.max(numpy.abs(q[:, 1] - q[:, 2])) < 1e-15
    assert numpy.max(numpy.abs(q[:, 1])) > 0.4  # and the components are not both zero


def test_paper_case_fig1_2_has_lambda1_unlike_lambda2():
    """Fig. 1-2 (k2 != k3): lambda2(lambda1) is not the bisector."""
    model = make_model('three_frequency', paper_parameters('fig1_2'))
    q = model.quaternion_at_ticks(0, PAPER_TICKS + 1, PAPER_DT_NS)
    assert numpy.max(numpy.abs(q[:, 1] - q[:, 2])) > 0.5


@pytest.mark.parametrize('case, axis, secular_rate', [
    ('fig5_6', 0, 0.048 / 4),             # k1 - 2k2 - 2k3 = 0: eta k1 t / 4 in theta1
    ('fig7_8', 2, 0.005 + 0.005 / 2),     # 2k2 - 2k3 = 0: (k1 + k1 / 2) t in theta3
])
def test_resonant_cases_gain_the_secular_term(case, axis, secular_rate):
    """The summed increments equal the closed form with its secular term and quadrature."""
    parameters = paper_parameters(case)
    model = make_model('three_frequency', parameters)
    increments = model.increments(1, PAPER_TICKS, PAPER_DT_NS)
    end = PAPER_TICKS * PAPER_DT_NS * 1e-9
    summed = [math.fsum(increments[:, i]) for i in range(3)]
    terms = rate_terms(**parameters)
    closed = [closed_form_angle(component, end) for component in terms]
    numpy.testing.assert_allclose(summed, closed, rtol=0, atol=1e-12)
    quadrature = ThreeFrequencyReference(**parameters).angle(tick_time(PAPER_TICKS,
                                                                       PAPER_DT_NS), 8)
    numpy.testing.assert_allclose(summed, [float(x) for x in quadrature], rtol=0, atol=1e-12)
    # What is left after the secular part is periodic, bounded by its amplitudes.
    periodic_bound = sum((abs(a) + 2 * abs(b)) / f for f, a, b in terms[axis] if f != 0.0)
    assert secular_rate * end > 2 * periodic_bound
    assert abs(summed[axis] - secular_rate * end) <= periodic_bound


LARGE_TIME_CASES = [
    paper_parameters('fig3_4'),
    paper_parameters('fig5_6'),
    random_parameters(numpy.random.default_rng(91)),
    random_parameters(numpy.random.default_rng(92), scale=0.05),
]


@pytest.mark.parametrize('parameters', LARGE_TIME_CASES)
def test_increments_near_1e6_s_match_mpmath_and_beat_the_naive_difference(parameters):
    """At t = 1e6 s, dt = 1 ms: exact to <= 1e-9 relative, the naive difference much worse."""
    dt_ns = 1_000_000
    model = make_model('three_frequency', parameters)
    reference = ThreeFrequencyReference(**parameters)
    terms = rate_terms(**parameters)
    first = 10**9  # t = 1e6 s
    ticks = [first, first + 1, first + 2, first + 12345]
    got = {n: model.increments(n, 1, dt_ns)[0] for n in ticks}
    exact_errors, naive_errors = [], []
    for n in ticks:
        expected = reference.increment(n, dt_ns)
        exact_errors.append(relative_error(got[n], expected))
        naive = [closed_form_angle(component, n * 1e-3) - closed_form_angle(component,
                                                                            (n - 1) * 1e-3)
                 for component in terms]
        naive_errors.append(relative_error(numpy.array(naive), expected))
    assert max(exact_errors) <= 1e-9             # the target ...
    assert max(exact_errors) <= FULL_PRECISION   # ... met with float64's full precision
    assert max(naive_errors) > 1e-9              # the naive route misses the target ...
    assert max(naive_errors) > 100 * max(exact_errors)  # ... by two orders of magnitude


@pytest.mark.parametrize('seed', [101, 102])
def test_specific_force_is_transposed_rotation_of_gravity(seed):
    """The force is C^T (0, 0, g), C built here by rotating the basis with the quaternion."""
    rng = numpy.random.default_rng(seed)
    parameters = random_parameters(rng)
    model = make_model('three_frequency', parameters)
    gravity = 9.80665
    times = rng.uniform(0.0, 500.0, 50)
    got = model.specific_force(times, gravity)
    for q, force in zip(model.quaternion(times), got):
        columns = [hamilton(hamilton(q, [0.0, *axis]), conj(q))[1:] for axis in numpy.eye(3)]
        matrix = numpy.array(columns).T  # v_ref = C v_body
        numpy.testing.assert_allclose(force, matrix.T @ [0.0, 0.0, gravity], rtol=0,
                                      atol=1e-13 * gravity)
    numpy.testing.assert_allclose(model.specific_force(0.0, gravity)[0], [0.0, 0.0, gravity],
                                  rtol=0, atol=4 * EPS * gravity)


@pytest.mark.parametrize('seed', [111, 112])
def test_mean_specific_force_equals_quadrature(seed):
    """The mean specific force over a tick equals 30-digit quadrature of conj(L) g L."""
    rng = numpy.random.default_rng(seed)
    parameters = random_parameters(rng)
    model = make_model('three_frequency', parameters)
    reference = ThreeFrequencyReference(**parameters)
    gravity = 9.80665
    for dt_ns in (1_000_000, 250_000_000):
        for n in (1, int(rng.integers(2, 100 * 10**9 // dt_ns))):
            got = model.mean_specific_force(n, 1, dt_ns, gravity)[0]
            expected = [float(x) for x in reference.mean_specific_force(n, dt_ns, gravity)]
            numpy.testing.assert_allclose(got, expected, rtol=0, atol=1e-13 * gravity)


def test_mean_specific_force_of_a_first_1_ns_tick_reads_plus_g_on_z():
    """Over the first 1 ns the body has barely turned: the mean reads (0, 0, +g)."""
    parameters = paper_parameters('fig3_4')
    model = make_model('three_frequency', parameters)
    gravity = 9.80665
    got = model.mean_specific_force(1, 1, 1, gravity)[0]
    numpy.testing.assert_allclose(got, [0.0, 0.0, gravity], rtol=0, atol=1e-9)
    expected = ThreeFrequencyReference(**parameters).mean_specific_force(1, 1, gravity)
    numpy.testing.assert_allclose(got, [float(x) for x in expected], rtol=0,
                                  atol=4 * EPS * gravity)


def test_reference_quadrature_is_converged():
    """The Gauss-Legendre reference agrees with tanh-sinh quadrature at 30 digits."""
    parameters = random_parameters(numpy.random.default_rng(121))
    reference = ThreeFrequencyReference(**parameters)
    n, dt_ns = 10**9 + 7, 1_000_000
    gauss = reference.increment(n, dt_ns)
    with mpmath.workdps(30):
        start, end = tick_time(n - 1, dt_ns), tick_time(n, dt_ns)
        tanh_sinh = [mpmath.quad(lambda t, i=i: reference.angular_velocity(t)[i], [start, end],
                                 method='tanh-sinh') for i in range(3)]
        assert max(abs(a - b) for a, b in zip(gauss, tanh_sinh)) < mpmath.mpf(10)**-24
