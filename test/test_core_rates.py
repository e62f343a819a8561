"""
The body rate and attitude of the three-frequency model against independent computations.

References: numerical differentiation (float64 stencils of the code's quaternion, and
``mpmath.diff`` of eq. 4 written in :mod:`reference`), docs/model.md §7's table and compact
form, a sympy derivation, and a tight ODE integration of the kinematics.
"""

import math

import mpmath
import numpy
import pytest
from quat_ref_node.core import make_model
from reference import (conj, evaluate_terms, hamilton, highest_frequency, random_parameters,
                       rate_terms, ThreeFrequencyReference, tick_time)
from scipy.integrate import solve_ivp
import sympy

EPS = numpy.finfo(float).eps
SEEDS = [11, 12, 13, 14, 15]

# Eighth-order central difference: f'(t) = sum_j c_j (f(t + j h) - f(t - j h)) / h.
STENCIL = {1: 4 / 5, 2: -1 / 5, 3: 4 / 105, 4: -1 / 280}


def three_frequency(parameters: dict):
    """
    Return the code's model for ``parameters``.

    :param parameters: k1, k2, k3, eta, xi.
    """
    return make_model('three_frequency', parameters)


def stencil_derivative(model, t: float, h: float) -> numpy.ndarray:
    """
    Return dLambda/dt at ``t`` from the model's quaternion by central differences.

    :param model: the code's model.
    :param t: the time, s (with ``h`` a power of two, every ``t + j h`` is exact).
    :param h: the step, s.
    """
    offsets = numpy.array(sorted(STENCIL))
    plus = model.quaternion(t + offsets * h)
    minus = model.quaternion(t - offsets * h)
    weights = numpy.array([STENCIL[j] for j in offsets])
    return weights @ (plus - minus) / h


@pytest.mark.parametrize('seed', SEEDS)
def test_rate_is_twice_conj_lambda_times_stencil_derivative(seed):
    """The rate is 2 conj(L) o dL/dt, dL/dt from eighth-order differences of model.quaternion."""
    rng = numpy.random.default_rng(seed)
    parameters = random_parameters(rng)
    model = three_frequency(parameters)
    top = highest_frequency(parameters)
    h = 2.0 ** math.floor(math.log2(0.02 / top))
    times = numpy.round(rng.uniform(0.0, 500.0, 20) * 2**20) / 2**20
    worst = 0.0
    for t in times:
        q = model.quaternion(t)[0]
        expected = 2.0 * numpy.array(hamilton(conj(q), stencil_derivative(model, t, h)))
        got = model.angular_velocity(t)[0]
        assert abs(expected[0]) < 1e-11 * top  # dL/dt is orthogonal to L: |L| stays 1
        worst = max(worst, numpy.max(numpy.abs(got - expected[1:])))
    assert worst < 1e-11 * top


@pytest.mark.parametrize('seed', SEEDS)
def test_rate_matches_mpmath_derivative_of_eq4(seed):
    """The rate equals 2 conj(L) o L' from mpmath.diff of eq. 4 at 30 digits."""
    rng = numpy.random.default_rng(seed)
    parameters = random_parameters(rng)
    model = three_frequency(parameters)
    reference = ThreeFrequencyReference(**parameters)
    times = rng.uniform(0.0, 200.0, 8)
    got = model.angular_velocity(times)
    expected = numpy.array([[float(w) for w in reference.angular_velocity(mpmath.mpf(t))]
                            for t in times])
    assert numpy.max(numpy.abs(got - expected)) < 1e-14 * highest_frequency(parameters)


@pytest.mark.parametrize('seed', SEEDS)
def test_rate_matches_model_md_term_table_and_compact_form(seed):
    """The rate equals docs/model.md §7's term table and its compact complex form."""
    rng = numpy.random.default_rng(seed)
    parameters = random_parameters(rng)
    k1, k2, k3 = parameters['k1'], parameters['k2'], parameters['k3']
    eta, xi = parameters['eta'], parameters['xi']
    model = three_frequency(parameters)
    t = rng.uniform(0.0, 1000.0, 200)
    got = model.angular_velocity(t)
    table = numpy.stack([evaluate_terms(terms, t) for terms in rate_terms(**parameters)], axis=1)
    compact_12 = (eta + 1j * xi) * numpy.exp(-1j * k1 * t) * (
        2 * k3 - k1 * numpy.sin(2 * k2 * t)
        + 1j * (2 * k2 * numpy.cos(2 * k3 * t)
                + k1 * numpy.cos(2 * k2 * t) * numpy.sin(2 * k3 * t)))
    compact_3 = k1 * (1 + numpy.cos(2 * k2 * t) * numpy.cos(2 * k3 * t)) \
        - 2 * k2 * numpy.sin(2 * k3 * t)
    compact = numpy.stack([compact_12.real, compact_12.imag, compact_3], axis=1)
    tolerance = 1e-13 * highest_frequency(parameters)
    assert numpy.max(numpy.abs(got - table)) < tolerance
    assert numpy.max(numpy.abs(got - compact)) < tolerance


def symbolic_rate():
    """
    Return the symbols and omega = 2 conj(L) o dL/dt derived by sympy from eq. 4.

    :returns: ``((t, k1, k2, k3, eta, xi), [omega1, omega2, omega3], L)``.
    """
    t, k1, k2, k3, eta, xi = sympy.symbols('t k1 k2 k3 eta xi', real=True)
    cos, sin = sympy.cos, sympy.sin
    phi, psi, chi = k1 * t, k2 * t, k3 * t
    lam = [cos(phi) * cos(psi) * cos(chi) + sin(phi) * sin(psi) * sin(chi),
           eta * cos(psi) * sin(chi) - xi * sin(psi) * cos(chi),
           eta * sin(psi) * cos(chi) + xi * cos(psi) * sin(chi),
           sin(phi) * cos(psi) * cos(chi) - cos(phi) * sin(psi) * sin(chi)]
    product = hamilton(conj(lam), [sympy.diff(c, t) for c in lam])
    return (t, k1, k2, k3, eta, xi), [2 * p for p in product], lam


def test_sympy_derivation_proves_compact_form_and_matches_code():
    """
    Sympy derives omega from eq. 4; it reduces to the compact form and equals the code.

    With ``c_j = cos(k_j t)``, ``s_j = sin(k_j t)`` the difference between the derived rate and
    the compact form is a polynomial; it reduces to 0 modulo ``c_j^2 + s_j^2 = 1`` and
    ``eta^2 + xi^2 = 1``, which proves the compact form for all parameters.
    """
    symbols, omega, _ = symbolic_rate()
    t, k1, k2, k3, eta, xi = symbols
    ks = (k1, k2, k3)
    c = sympy.symbols('c1:4', real=True)
    s = sympy.symbols('s1:4', real=True)
    to_polynomial = {**{sympy.cos(k * t): ci for k, ci in zip(ks, c)},
                     **{sympy.sin(k * t): si for k, si in zip(ks, s)}}
    scalar, omega1, omega2, omega3 = (sympy.expand(w.subs(to_polynomial)) for w in omega)

    def cos2(j):
        return c[j] ** 2 - s[j] ** 2

    def sin2(j):
        return 2 * s[j] * c[j]

    compact_12 = (eta + sympy.I * xi) * (c[0] - sympy.I * s[0]) * (
        2 * k3 - k1 * sin2(1) + sympy.I * (2 * k2 * cos2(2) + k1 * cos2(1) * sin2(2)))
    compact_3 = k1 * (1 + cos2(1) * cos2(2)) - 2 * k2 * sin2(2)
    identities = [c[j] ** 2 + s[j] ** 2 - 1 for j in range(3)] + [eta ** 2 + xi ** 2 - 1]
    generators = (*s, *c, eta, xi, *ks)
    for difference in (scalar, omega1 + sympy.I * omega2 - compact_12, omega3 - compact_3):
        _, remainder = sympy.reduced(sympy.expand(difference), identities, *generators)
        assert sympy.expand(remainder) == 0
    # The same symbolic rate, evaluated numerically, equals the code's.
    numeric = sympy.lambdify(symbols, omega[1:], 'numpy')
    rng = numpy.random.default_rng(21)
    for _ in range(5):
        parameters = random_parameters(rng)
        times = rng.uniform(0.0, 300.0, 50)
        expected = numpy.stack(numeric(times, *(parameters[name] for name in
                                                ('k1', 'k2', 'k3', 'eta', 'xi')))).T
        got = three_frequency(parameters).angular_velocity(times)
        assert numpy.max(numpy.abs(got - expected)) < 1e-13 * highest_frequency(parameters)


def test_eta0_xi1_rate_is_eta1_rate_turned_by_a_quarter_turn():
    """Eq. 13: for eta=0, xi=1, omega2 = omega1(eta=1), omega1 = -omega2(eta=1), omega3 same."""
    symbols, omega, _ = symbolic_rate()
    t, k1, k2, k3, eta, xi = symbols
    case_01 = [sympy.expand(w.subs({eta: 0, xi: 1})) for w in omega[1:]]
    case_10 = [sympy.expand(w.subs({eta: 1, xi: 0})) for w in omega[1:]]
    assert sympy.expand(case_01[1] - case_10[0]) == 0
    assert sympy.expand(case_01[0] + case_10[1]) == 0
    assert sympy.expand(case_01[2] - case_10[2]) == 0
    rng = numpy.random.default_rng(31)
    for _ in range(5):
        k = dict(zip(('k1', 'k2', 'k3'), rng.uniform(-0.5, 0.5, 3)))
        times = rng.uniform(0.0, 1000.0, 100)
        first = three_frequency({**k, 'eta': 1.0, 'xi': 0.0}).angular_velocity(times)
        second = three_frequency({**k, 'eta': 0.0, 'xi': 1.0}).angular_velocity(times)
        numpy.testing.assert_allclose(second[:, 1], first[:, 0], rtol=0, atol=1e-15)
        numpy.testing.assert_allclose(second[:, 0], -first[:, 1], rtol=0, atol=1e-15)
        numpy.testing.assert_allclose(second[:, 2], first[:, 2], rtol=0, atol=1e-15)


@pytest.mark.parametrize('seed', [41, 42])
def test_integrating_kinematics_with_model_rate_reproduces_attitude(seed):
    """DOP853 on dL/dt = L o (0, omega) / 2 from L(0) = 1 gives quaternion_at_ticks."""
    rng = numpy.random.default_rng(seed)
    parameters = random_parameters(rng)
    model = three_frequency(parameters)
    dt_ns, ticks = 250_000_000, 400   # 100 s

    def kinematics(t, q):
        return 0.5 * numpy.array(hamilton(q, [0.0, *model.angular_velocity(t)[0]]))

    times = numpy.arange(ticks + 1) * dt_ns / 1e9
    solution = solve_ivp(kinematics, (0.0, times[-1]), [1.0, 0.0, 0.0, 0.0], method='DOP853',
                         t_eval=times, rtol=1e-12, atol=1e-14)
    assert solution.success
    expected = model.quaternion_at_ticks(0, ticks + 1, dt_ns)
    assert numpy.max(numpy.abs(solution.y.T - expected)) < 1e-10


def test_initial_attitude_is_identity():
    """L(0) = (1, 0, 0, 0) for any parameters: the body starts aligned."""
    rng = numpy.random.default_rng(51)
    for _ in range(10):
        model = three_frequency(random_parameters(rng, scale=5.0))
        assert model.quaternion(0.0)[0].tolist() == [1.0, 0.0, 0.0, 0.0]
        assert model.quaternion_at_ticks(0, 1, 1_000_000)[0].tolist() == [1.0, 0.0, 0.0, 0.0]


@pytest.mark.parametrize('seed', SEEDS)
def test_norm_is_one(seed):
    """|L| = 1 to a few ulp at any time, however large: all terms share the base phases."""
    rng = numpy.random.default_rng(seed)
    parameters = random_parameters(rng)
    model = three_frequency(parameters)
    for end in (1e1, 1e2, 1e4, 1e6, 1e7):
        times = rng.uniform(0.0, end, 200)
        norms = numpy.linalg.norm(model.quaternion(times), axis=1)
        assert numpy.max(numpy.abs(norms - 1.0)) < 4 * EPS
        ticks = model.quaternion_at_ticks(int(end * 1000), 200, 1_000_000)
        norms = numpy.linalg.norm(ticks, axis=1)
        assert numpy.max(numpy.abs(norms - 1.0)) < 4 * EPS


def test_attitude_at_large_time_matches_eq4_to_full_precision():
    """At t up to 1e7 s the quaternion equals eq. 4 at 30 digits to a few ulp."""
    rng = numpy.random.default_rng(61)
    for _ in range(3):
        parameters = random_parameters(rng)
        model = three_frequency(parameters)
        reference = ThreeFrequencyReference(**parameters)
        for n in (10**5, 10**8, 10**10):
            got = model.quaternion_at_ticks(n, 1, 1_000_000)[0]
            expected = [float(x) for x in reference.quaternion(tick_time(n, 1_000_000))]
            assert numpy.max(numpy.abs(got - expected)) < 8 * EPS
