"""
Attitude algorithms against textbook results and independent computations.

* Pure coning at small alpha: the measured drift of the 1-, 2-, 3- and 4-sample rotation-vector
  algorithms is ``k alpha^2 Omega (Omega T)^p`` (docs/model.md §12) within 2 %.
* Error orders: halving the tick scales the error by ``2^order`` (Taylor updates: the orders of
  the truncated series; every algorithm: the general-motion order derived by
  local_error_series.py from the exact power series of one update's attitude error, which the
  documented ``GENERAL_ORDER`` must equal); the same orders on the three-frequency model
  under an angular vibration (docs/vibration.md).
* The vectorized updates equal naive per-update loops written from docs/model.md §12's
  formulas with ``test/reference.py``'s Hamilton product; the statistics equal numpy.polyfit
  on full series.
"""

import math

from local_error_series import (fixed_axis_rate, generic_rate, local_order,
                                ROTATION_VECTOR_COEFFICIENTS, STEPS, TERMS)
import numpy
import pytest
from quat_ref_node.core.algebra.timebase import Timebase
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.core.estimators.attitude import (ALGORITHMS, CONING_DRIFT, cumulative_product,
                                                    evaluate, GENERAL_ORDER, Propagator, RATES,
                                                    select_algorithms)
from quat_ref_node.core.motion.models import ConingModel, make_model, PrecessionModel
from quat_ref_node.core.motion.vibration import AngularVibration, Tone, VibratedModel
from quat_ref_node.core.scoring.attitude_errors import attitude_error
from reference import hamilton

RNG_SEED = 20160501

FIXED_AXIS = PrecessionModel(omega_p=0.0, omega_s=1.0, theta=0.3)  # constant rate about x
GENERAL = [make_model('three_frequency', {'k1': 0.15, 'k2': 0.25, 'k3': 0.3}),
           PrecessionModel(omega_p=0.7, omega_s=-1.3, theta=1.1)]
#: The three-frequency model under a small angular vibration on x and z (docs/vibration.md):
#: a tone on each and a rotor's harmonic on x, at 0.4 and 0.25 Hz (the model's own base
#: frequencies are 0.15 to 0.3 rad/s, its rate about 1 rad/s).
VIBRATED = VibratedModel(GENERAL[0], AngularVibration(
    [Tone(0, 0.02, 0.4, 0.3), Tone(2, 0.03, 0.4, 0.0)], rotor_speed=0.25,
    rotor_amplitudes=[[0.01, 0.0, 0.0]]))


def _run(model, dt_ns: int, ticks: int, name: str):
    """Return the algorithm's updates over ``ticks`` ticks in one feed, and the truth there."""
    algorithm = ALGORITHMS[name]
    rates = model.rate_harmonics()
    propagator = Propagator(algorithm, model.quaternion_at_ticks(0, 1, dt_ns)[0], dt_ns * 1e-9,
                            rates.evaluate_ticks(0, 1, dt_ns)[0])
    samples = (rates.evaluate_ticks(1, ticks, dt_ns) if algorithm.reads == RATES
               else model.increments(1, ticks, dt_ns))
    updates = propagator.feed(samples)
    return updates, model.quaternion_at_ticks(0, ticks + 1, dt_ns)[updates.ticks]


def _final_errors(model, dt_ns: int, duration: float, name: str):
    """Return the final quaternion error (norm included) and attitude error angle."""
    updates, truth = _run(model, dt_ns, round(duration * 1e9 / dt_ns), name)
    unnormalized = updates.quaternions[-1] * updates.norms[-1]
    return (float(numpy.linalg.norm(unnormalized - truth[-1])),
            float(numpy.linalg.norm(attitude_error(truth[-1], updates.quaternions[-1]))))


def test_cumulative_product_equals_a_sequential_loop():
    """The tree prefix product equals multiplying one factor after another."""
    rng = numpy.random.default_rng(RNG_SEED)
    for count in (1, 2, 16, 17, 255, 4099):
        factors = rng.normal(size=(count, 4))
        # Not unit (the products stay exact) but near it, so 4099 of them do not overflow.
        factors *= rng.uniform(0.99, 1.01, size=(count, 1)) / numpy.linalg.norm(
            factors, axis=1, keepdims=True)
        expected = [factors[0]]
        for factor in factors[1:]:
            expected.append(hamilton(expected[-1], factor))
        got = cumulative_product(factors)
        scale = numpy.linalg.norm(numpy.array(expected), axis=1, keepdims=True)
        numpy.testing.assert_allclose(got / scale, numpy.array(expected) / scale, rtol=0,
                                      atol=1e-12)


def _naive_rotation_vector(increments, coefficients, initial):
    """Run docs/model.md §12's N-sample rotation-vector update one update at a time, floats."""
    n = len(coefficients) + 1
    q = list(initial)
    out = []
    for k in range(len(increments) // n):
        group = increments[k * n:(k + 1) * n]
        phi = numpy.sum(group, axis=0)
        weighted = sum(c * group[i] for i, c in enumerate(coefficients))
        phi = phi + numpy.cross(weighted, group[-1]) if coefficients else phi
        angle = math.sqrt(float(phi @ phi))
        step = [math.cos(angle / 2)] + list(math.sin(angle / 2) / angle * phi)
        q = hamilton(q, step)
        out.append(q)
    return numpy.array(out)


@pytest.mark.parametrize('name', sorted(ROTATION_VECTOR_COEFFICIENTS))
def test_rotation_vector_updates_equal_a_naive_loop(name):
    """The vectorized N-sample updates equal docs/model.md §12's formula, update by update."""
    model, dt_ns = GENERAL[0], 50_000_000
    updates, _ = _run(model, dt_ns, 600, name)
    coefficients = [float(c) for c in ROTATION_VECTOR_COEFFICIENTS[name]]
    expected = _naive_rotation_vector(model.increments(1, 600, dt_ns), coefficients,
                                      model.quaternion_at_ticks(0, 1, dt_ns)[0])
    numpy.testing.assert_allclose(updates.quaternions, expected, rtol=0, atol=1e-13)


def test_one_plus_previous_equals_a_naive_loop():
    """``phi = dtheta_n + dtheta_{n-1} x dtheta_n / 12``, starting with dtheta_0 = 0."""
    model, dt_ns = GENERAL[1], 50_000_000
    increments = model.increments(1, 500, dt_ns)
    q = list(model.quaternion_at_ticks(0, 1, dt_ns)[0])
    previous = numpy.zeros(3)
    expected = []
    for increment in increments:
        phi = increment + numpy.cross(previous, increment) / 12
        angle = math.sqrt(float(phi @ phi))
        q = hamilton(q, [math.cos(angle / 2)] + list(math.sin(angle / 2) / angle * phi))
        expected.append(q)
        previous = increment
    updates, _ = _run(model, dt_ns, 500, 'rotvec_prev')
    numpy.testing.assert_allclose(updates.quaternions, numpy.array(expected), rtol=0,
                                  atol=1e-13)


def test_rk4_equals_a_stage_by_stage_integration():
    """The RK4 step quaternion equals the textbook four stages on the 4-vector ODE."""
    model, dt_ns = GENERAL[0], 100_000_000
    h = dt_ns * 1e-9
    rates = model.rate_harmonics().evaluate_ticks(0, 401, dt_ns)

    def derivative(q, omega):
        return 0.5 * numpy.array(hamilton(q, [0.0, *omega]))

    q = model.quaternion_at_ticks(0, 1, dt_ns)[0]
    expected = []
    for k in range(200):
        start, middle, end = rates[2 * k], rates[2 * k + 1], rates[2 * k + 2]
        k1 = derivative(q, start)
        k2 = derivative(q + h * k1, middle)
        k3 = derivative(q + h * k2, middle)
        k4 = derivative(q + 2 * h * k3, end)
        q = q + (2 * h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
        expected.append(q)
    expected = numpy.array(expected)
    updates, _ = _run(model, dt_ns, 400, 'rk4_rate')
    numpy.testing.assert_allclose(updates.quaternions * updates.norms[:, None], expected,
                                  rtol=0, atol=1e-13)


def test_taylor_norm_is_tracked():
    """For a constant rate the first-order update's norm is ``(1 + theta^2 / 4)^(n / 2)``."""
    dt_ns = 100_000_000
    updates, _ = _run(FIXED_AXIS, dt_ns, 1000, 'taylor1')
    angle = 1.0 * dt_ns * 1e-9
    expected = (1 + angle * angle / 4) ** (numpy.arange(1, 1001) / 2)
    numpy.testing.assert_allclose(updates.norms, expected, rtol=1e-12)


@pytest.mark.parametrize('name', list(ALGORITHMS))
def test_feeding_in_chunks_equals_one_feed(name):
    """Buffering across blocks changes nothing: uneven chunks give the same updates."""
    model, dt_ns = GENERAL[1], 20_000_000
    whole, _ = _run(model, dt_ns, 997, name)
    algorithm = ALGORITHMS[name]
    rates = model.rate_harmonics()
    propagator = Propagator(algorithm, model.quaternion_at_ticks(0, 1, dt_ns)[0], dt_ns * 1e-9,
                            rates.evaluate_ticks(0, 1, dt_ns)[0])
    samples = (rates.evaluate_ticks(1, 997, dt_ns) if algorithm.reads == RATES
               else model.increments(1, 997, dt_ns))
    pieces = [propagator.feed(samples[a:b]) for a, b in
              ((0, 1), (1, 2), (2, 9), (9, 9), (9, 500), (500, 997))]
    numpy.testing.assert_array_equal(numpy.concatenate([p.ticks for p in pieces]), whole.ticks)
    numpy.testing.assert_allclose(numpy.concatenate([p.quaternions for p in pieces]),
                                  whole.quaternions, rtol=0, atol=1e-14)
    numpy.testing.assert_allclose(numpy.concatenate([p.norms for p in pieces]), whole.norms,
                                  rtol=1e-13)


@pytest.mark.parametrize('name, x, updates, k, p', [
    ('rotvec1', 0.2, 2000, 1 / 12, 2),          # docs/model.md §12
    ('rotvec2', 0.3, 4000, 1 / 960, 4),
    ('rotvec3', 0.5, 10000, 1 / 204120, 6),
    ('rotvec4', 0.5, 20000, 1 / 82575360, 8),
    ('rotvec_prev', 0.2, 4000, 1 / 60, 4),      # the same expansion for phi_n-1 x phi_n / 12
])
def test_coning_drift_matches_the_textbook(name, x, updates, k, p):
    """
    Under pure coning the x-axis error drifts at ``k alpha^2 Omega (Omega T)^p`` within 2 %.

    alpha = 1e-4 rad keeps the alpha^4 terms below 0.3 % even for the 4-sample algorithm
    (at 1e-3 they add 27 % there); Omega T <= 0.5 keeps the next term of the (Omega T) series
    below 0.6 %. The error rotation vector is in the body frame, whose x axis stays within
    2 alpha of the cone axis. (rotvec_prev's 1/60 comes from the same expansion.)
    """
    alpha, dt_ns = 1e-4, 1_000_000
    samples = ALGORITHMS[name].samples
    omega = x / (samples * dt_ns * 1e-9)
    model = ConingModel(alpha, omega)
    result, = evaluate(model, Timebase(dt_ns), updates * samples, [ALGORITHMS[name]])
    assert CONING_DRIFT[name] == pytest.approx((k, p), rel=1e-15)  # what the bench documents
    expected = k * alpha ** 2 * omega * x ** p
    assert result.drift[0] < 0.0
    assert -result.drift[0] == pytest.approx(expected, rel=0.02)
    assert numpy.all(numpy.abs(result.drift[1:]) < 0.1 * expected)


@pytest.mark.parametrize('order, quaternion_order, attitude_order', [
    (1, 1, 2), (2, 2, 2), (3, 3, 4), (4, 4, 4)])
def test_taylor_orders_match_theory(order, quaternion_order, attitude_order):
    """
    For a constant rate, halving h divides the Taylor error by 2^order.

    The truncated series of order m leaves ``O(theta^(m+1))`` per step in the quaternion
    (norm included): ``O(h^m)`` after a fixed time. The attitude (norm ignored) is set by the
    odd terms alone, so orders 1, 2 share ``O(h^2)`` and orders 3, 4 share ``O(h^4)``.
    """
    errors = numpy.array([_final_errors(FIXED_AXIS, dt_ns, 20.0, f'taylor{order}')
                          for dt_ns in (40_000_000, 20_000_000, 10_000_000)])
    measured = numpy.log2(errors[:-1] / errors[1:])
    numpy.testing.assert_allclose(measured[:, 0], quaternion_order, atol=0.1)
    numpy.testing.assert_allclose(measured[:, 1], attitude_order, atol=0.1)


@pytest.mark.parametrize('name', [n for n in ALGORITHMS if n.startswith('rotvec')])
def test_rotation_vector_algorithms_are_exact_for_a_fixed_axis(name):
    """With a constant rate axis the increments commute: the rotation vector is exact."""
    updates, truth = _run(FIXED_AXIS, 10_000_000, 3000, name)
    angles = numpy.linalg.norm(attitude_error(truth, updates.quaternions), axis=1)
    assert numpy.max(angles) < 1e-13


def derived_general_order(name: str) -> int:
    """
    Return the global order of algorithm ``name`` under a generic smooth motion.

    One update leaves an attitude error of order L in T (local_error_series.py: the exact
    power series of ``conj(truth) o step`` for a generic polynomial rate); a fixed time takes
    1 / T updates, so the error there is O(T^(L - 1)). Two generic rates must agree.
    """
    orders = {local_order(name, generic_rate(seed)) for seed in (7, 8)}
    assert len(orders) == 1, (name, orders)
    return orders.pop() - 1


def test_the_local_error_series_know_the_fixed_axis_cases():
    """
    For a rate of fixed direction the series give the textbook results.

    The rotation vectors are exact (no power of T is left); the Taylor update of order m
    leaves the first odd power above m in the angle, ``theta^(m+2)`` or ``theta^(m+1)``
    (test_taylor_orders_match_theory's global orders plus one); Euler leaves theta^2, RK4
    theta^5.
    """
    rate = fixed_axis_rate(7)
    expected = {**{name: TERMS for name in ROTATION_VECTOR_COEFFICIENTS}, 'rotvec_prev': TERMS,
                'taylor1': 3, 'taylor2': 3, 'taylor3': 5, 'taylor4': 5, 'euler_rate': 2,
                'rk4_rate': 5}
    assert set(expected) == set(STEPS) == set(ALGORITHMS)
    assert {name: local_order(name, rate) for name in STEPS} == expected


@pytest.mark.parametrize('name', list(ALGORITHMS))
def test_general_motion_orders_match_the_theory(name):
    """
    Halving h divides each algorithm's error by 2^order, the order derived from its series.

    The documented ``GENERAL_ORDER`` (in ``error_order`` and the bench) is that order too.
    """
    order = derived_general_order(name)
    assert GENERAL_ORDER[name] == order
    for model in GENERAL:
        errors = numpy.array([_final_errors(model, dt_ns, 20.0, name)[1]
                              for dt_ns in (20_000_000, 10_000_000)])
        assert math.log2(errors[0] / errors[1]) == pytest.approx(order, abs=0.15)


@pytest.mark.parametrize('name', list(ALGORITHMS))
def test_general_orders_hold_under_vibration(name):
    """Halving h on the vibrated model divides each algorithm's error by 2^GENERAL_ORDER."""
    errors = numpy.array([_final_errors(VIBRATED, dt_ns, 20.0, name)[1]
                          for dt_ns in (20_000_000, 10_000_000)])
    assert math.log2(errors[0] / errors[1]) == pytest.approx(GENERAL_ORDER[name], abs=0.05)


def test_attitude_error_is_the_body_frame_rotation_vector():
    """``estimate = truth o exp(e / 2)`` gives back e, whatever the estimate's norm."""
    rng = numpy.random.default_rng(RNG_SEED)
    truth = rng.normal(size=(50, 4))
    truth /= numpy.linalg.norm(truth, axis=1, keepdims=True)
    errors = rng.normal(size=(50, 3)) * numpy.logspace(-12, 0, 50)[:, None]
    angles = numpy.linalg.norm(errors, axis=1, keepdims=True)
    steps = numpy.hstack([numpy.cos(angles / 2), numpy.sin(angles / 2) / angles * errors])
    estimate = numpy.array([hamilton(t, s) for t, s in zip(truth, steps)])
    scale = numpy.linspace(0.5, 3.0, 50)[:, None]
    numpy.testing.assert_allclose(attitude_error(truth, scale * estimate), errors, rtol=1e-9,
                                  atol=1e-15)
    numpy.testing.assert_allclose(attitude_error(truth, -estimate), errors, rtol=1e-9,
                                  atol=1e-15)


def test_statistics_equal_direct_computation():
    """max, final and least-squares drift over blocks equal numpy.polyfit on the full series."""
    model, dt_ns, ticks = GENERAL[0], 20_000_000, 10_000
    names = ['rotvec1', 'rotvec3', 'taylor1', 'rk4_rate']
    results = evaluate(model, Timebase(dt_ns), ticks, [ALGORITHMS[n] for n in names],
                       plot_points=100, block_size=777)
    for name, result in zip(names, results):
        updates, truth = _run(model, dt_ns, ticks, name)
        error = attitude_error(truth, updates.quaternions)
        angle = numpy.linalg.norm(error, axis=1)
        times = updates.ticks * dt_ns * 1e-9
        assert result.updates == len(updates.ticks) == ticks // ALGORITHMS[name].samples
        # Blocks of 777 ticks group the products differently: equal up to rounding.
        numpy.testing.assert_allclose(result.max_error, numpy.abs(error).max(axis=0), rtol=0,
                                      atol=1e-13)
        numpy.testing.assert_allclose(result.final_error, error[-1], rtol=0, atol=1e-13)
        assert result.max_angle == pytest.approx(angle.max(), rel=0, abs=1e-13)
        slopes = [numpy.polyfit(times, column, 1)[0] for column in error.T]
        numpy.testing.assert_allclose(result.drift, slopes, rtol=1e-6, atol=1e-15)
        assert result.angle_drift == pytest.approx(numpy.polyfit(times, angle, 1)[0],
                                                   rel=1e-6, abs=1e-15)
        assert result.max_norm_error == pytest.approx(numpy.max(numpy.abs(updates.norms - 1)),
                                                      rel=1e-9, abs=1e-15)
        assert 90 <= len(result.plot_times) <= 101
        assert result.plot_angles.max() == pytest.approx(angle.max(), rel=0, abs=1e-13)
        assert result.plot_times[-1] == pytest.approx(times[-1])


def test_select_algorithms():
    """'all', a list (duplicates dropped), and unknown names refused with the allowed list."""
    assert [a.name for a in select_algorithms('all')] == list(ALGORITHMS)
    assert [a.name for a in select_algorithms('rk4_rate, rotvec2,rk4_rate')] == [
        'rk4_rate', 'rotvec2']
    with pytest.raises(ParameterError) as caught:
        select_algorithms('rotvec2,rotvec9')
    assert "'rotvec9'" in str(caught.value)
    assert all(name in str(caught.value) for name in ALGORITHMS)
    with pytest.raises(ParameterError):
        select_algorithms('')


def test_rate_fed_algorithm_needs_the_initial_rate():
    """A rate-fed algorithm without the rate at tick 0 is refused by name."""
    with pytest.raises(ParameterError, match='initial_rate'):
        Propagator(ALGORITHMS['euler_rate'], [1.0, 0.0, 0.0, 0.0], 0.01)


def test_every_algorithm_documents_source_and_order():
    """Each algorithm states where it comes from and its error order."""
    for algorithm in ALGORITHMS.values():
        assert algorithm.source and algorithm.summary
        assert f'O(T^{GENERAL_ORDER[algorithm.name]})' in algorithm.error_order
