"""
Attitude algorithms on a band-limited gyro's output: the pseudo-coning closed form and orders.

* The closed form of core/estimators/filtered_coning.py against an ODE integration (the
  unfiltered coning rate through the filter's own differential equation, started from rest
  long before, and the quaternion kinematics, DOP853 at 1e-13) for a first-order and an
  underdamped second-order filter, and against sympy (its small-angle term, the first
  order's ``1 - G^2 = sin^2 phi``, the sampled output's equivalent series, the kinematics of
  the exact attitude).
* ``evaluate(front_end=...)``: rotvec1's drift under filtered coning is the filter's plus its
  own on the effective cone (tolerance from the neglected orders), an exact-ish rotvec3's is
  the filter's alone; the sampled output's closed form too.
* The orders: halving the tick on a front end's output gives ``2^order`` (Richardson, the
  filter's own error cancelling): GENERAL_ORDER for the increment-fed algorithms on an
  integrating output and the rate-fed ones on a sampled output; the coning p of CONING_DRIFT.
* quat_ref bench reads the params file's front end, attitude and ``--strapdown``.
"""

import json
import math

import numpy
import pytest
from quat_ref_node.cli import main
from quat_ref_node.core.algebra.timebase import Timebase
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.core.estimators.attitude import (ALGORITHMS, CONING_DRIFT, evaluate,
                                                    GENERAL_ORDER, RATES)
from quat_ref_node.core.estimators.filtered_coning import (algorithm_coning_drift, cone_gains,
                                                           filtered_coning_drift,
                                                           pseudo_coning_drift,
                                                           pseudo_coning_leading)
from quat_ref_node.core.imu.front_end_output import FrontEnd, FrontEnds
from quat_ref_node.core.motion.models import ConingModel, make_model
from reference import conj, hamilton
from scipy import integrate
import sympy

DT_NS = 1_000_000


def coning_rate(alpha: float, omega: float, t: float) -> numpy.ndarray:
    """Return docs/model.md §4's body rate of classical coning at t."""
    return numpy.array([-2.0 * omega * math.sin(alpha / 2) ** 2,
                        -omega * math.sin(alpha) * math.sin(omega * t),
                        omega * math.sin(alpha) * math.cos(omega * t)])


def signed_axis_drift(error: numpy.ndarray, alpha: float, seconds: float) -> float:
    """Return the error angle per second, + when it is about minus the cone axis (a lag)."""
    axis = numpy.array([math.cos(alpha), 0.0, math.sin(alpha)])  # reference x in the body at 0
    return -math.copysign(float(numpy.linalg.norm(error)), float(error @ axis)) / seconds


def rotation_vector(q) -> numpy.ndarray:
    """Return the rotation vector of a unit quaternion (w, x, y, z)."""
    q = numpy.asarray(q, dtype=float) * (1.0 if q[0] >= 0 else -1.0)
    norm = numpy.linalg.norm(q[1:])
    return 2.0 * math.atan2(norm, q[0]) * q[1:] / norm


def ode_attitude_at(alpha: float, omega: float, periods: int, filter_ode, order: int):
    """
    Integrate the filter from rest at t = -1 s, then the filtered rate's quaternion to k T.

    ``filter_ode(state, u)`` is the derivative of one axis' filter state (``order`` values,
    the output first) driven by the input u.
    """
    def filters(t, state):
        u = coning_rate(alpha, omega, t)
        return numpy.concatenate([filter_ode(state[:order], u[1]),
                                  filter_ode(state[order:2 * order], u[2])])

    start = integrate.solve_ivp(filters, (-1.0, 0.0), numpy.zeros(2 * order), method='DOP853',
                                rtol=1e-13, atol=1e-15)
    assert start.success

    def whole(t, state):
        u = coning_rate(alpha, omega, t)
        rate = [u[0], state[0], state[order]]
        q = state[2 * order:]
        return numpy.concatenate([filters(t, state[:2 * order]),
                                  0.5 * numpy.array(hamilton(q, [0.0, *rate]))])

    initial = numpy.concatenate([start.y[:, -1], [math.cos(alpha / 2), 0.0,
                                                  math.sin(alpha / 2), 0.0]])
    seconds = periods * 2.0 * math.pi / omega
    solution = integrate.solve_ivp(whole, (0.0, seconds), initial, method='DOP853', rtol=1e-13,
                                   atol=1e-15)
    assert solution.success
    return solution.y[2 * order:, -1], seconds


def first_order_ode(wc: float):
    """Return ``y' = wc (u - y)``."""
    return lambda state, u: numpy.array([wc * (u - state[0])])


def second_order_ode(wn: float, zeta: float):
    """Return ``y'' + 2 zeta wn y' + wn^2 y = wn^2 u`` as a first-order system (y, y')."""
    return lambda state, u: numpy.array([state[1], wn * wn * (u - state[0])
                                         - 2.0 * zeta * wn * state[1]])


@pytest.mark.parametrize('front_end, filter_ode, order', [
    (FrontEnd('integrating', 'first_order', 30.0), first_order_ode(2 * math.pi * 30.0), 1),
    # Near its resonance the gain exceeds 1: the drift changes sign; only G matters, not phi.
    (FrontEnd('integrating', 'second_order', 12.0, damping=0.3),
     second_order_ode(2 * math.pi * 12.0, 0.3), 2),
])
def test_the_pseudo_coning_closed_form_matches_the_ode(front_end, filter_ode, order):
    """At alpha = 0.05, 10 Hz, 5 periods: the exact integral's error is k T (W - |u|), 1e-9."""
    alpha, omega = 0.05, 2 * math.pi * 10.0
    q, seconds = ode_attitude_at(alpha, omega, 5, filter_ode, order)
    truth = [math.cos(alpha / 2), 0.0, math.sin(alpha / 2), 0.0]  # back where it started
    measured = signed_axis_drift(rotation_vector(hamilton(conj(truth), list(q))), alpha,
                                 seconds)
    gains = cone_gains(front_end, omega, DT_NS)
    expected = pseudo_coning_drift(alpha, omega, gains)
    assert measured == pytest.approx(expected, rel=1e-9)
    assert (expected > 0) == (gains.transverse < 1.0)
    assert abs(expected) > 1e-4  # a filter's drift, far above the ODE's tolerance
    # the leading term, to its neglected order alpha^2
    assert pseudo_coning_leading(alpha, omega, gains) == pytest.approx(expected, rel=alpha ** 2)


def test_the_closed_form_agrees_with_sympy():
    """Small-angle term, the first order's 1 - G^2 = sin^2 phi, sampled series, kinematics."""
    a, w, g, x, h, t, tn, psi = sympy.symbols('a W G x h t t_n psi', positive=True)
    exact = w * (1 - sympy.sqrt(sympy.cos(a) ** 2 + g ** 2 * sympy.sin(a) ** 2))
    leading = sympy.series(exact, a, 0, 4).removeO()
    assert sympy.simplify(leading - w * (1 - g ** 2) * a ** 2 / 2) == 0
    gain_squared = 1 / (1 + x ** 2)  # |1 / (1 + i x)|^2, phase atan(x)
    assert sympy.simplify(1 - gain_squared - sympy.sin(sympy.atan(x)) ** 2) == 0
    # h F(t_n) of a tone = the integral over the tick of the tone advanced h/2 times 1/sinc
    amplified = (w * h / 2) / sympy.sin(w * h / 2)
    integral = sympy.integrate(amplified * sympy.cos(w * t + w * h / 2 + psi), (t, tn - h, tn))
    assert sympy.simplify(sympy.expand_trig(integral - h * sympy.cos(w * tn + psi))) == 0
    numeric = cone_gains(FrontEnd('sampled'), 2 * math.pi * 100.0, DT_NS).transverse
    assert numeric == pytest.approx(float(amplified.subs({w: 2 * math.pi * 100.0, h: 1e-3})),
                                    rel=1e-14)
    # q = exp(t u / 2) o exp(-W t e_x / 2) has the body rate R_x(W t) u - W e_x
    ux, uy, uz, n = sympy.symbols('u_x u_y u_z n', real=True)
    first = sympy.Quaternion(sympy.cos(n * t / 2), *(sympy.sin(n * t / 2) * c / n
                                                     for c in (ux, uy, uz)))
    second = sympy.Quaternion(sympy.cos(w * t / 2), -sympy.sin(w * t / 2), 0, 0)
    q = first * second
    rate = 2 * (sympy.Quaternion(q.a, -q.b, -q.c, -q.d) * q.diff(t))
    turned = sympy.Matrix([ux - w, uy * sympy.cos(w * t) - uz * sympy.sin(w * t),
                           uy * sympy.sin(w * t) + uz * sympy.cos(w * t)])
    for got, expected in zip((rate.b, rate.c, rate.d), turned):
        difference = sympy.expand(sympy.expand_trig(got - expected))
        difference = difference.subs(ux ** 2, n ** 2 - uy ** 2 - uz ** 2)
        assert sympy.simplify(difference) == 0
    assert sympy.simplify(sympy.expand(rate.a).subs(ux ** 2, n ** 2 - uy ** 2 - uz ** 2)) == 0


def bench_drift(name: str, alpha: float, omega: float, front_end: FrontEnd, ticks: int):
    """Return ``evaluate``'s signed drift of one algorithm at whole cone periods."""
    model = ConingModel(alpha=alpha, omega=omega)
    result, = evaluate(model, Timebase(DT_NS), ticks, [ALGORITHMS[name]],
                       front_end=FrontEnds(gyro=front_end))
    assert result.updates * result.algorithm.samples == ticks
    return signed_axis_drift(result.final_error, alpha, ticks * DT_NS * 1e-9)


def test_rotvec1_under_filtered_coning_drifts_by_the_filter_and_its_own_coning():
    """
    At alpha = 0.01, 10 Hz, 30 Hz first order, 1 kHz, 12 periods.

    The algorithm's own share (measured minus the exact pseudo-coning) is ``G^2 alpha^2 W (W
    T)^2 / 12`` to its neglected relative orders: rotvec1's exact coning term is ``(x - sin x)
    / 2`` per update, ``1 - x^2 / 20`` of the leading one (2e-4 at x = W T = 0.063), and the
    alpha^2 terms (1e-4): tolerance 1e-3. The total, where the filter's exact share dominates,
    to 1e-5.
    """
    alpha, omega = 0.01, 2 * math.pi * 10.0
    gyro = FrontEnd('integrating', 'first_order', 30.0)
    measured = bench_drift('rotvec1', alpha, omega, gyro, 1200)
    gains = cone_gains(gyro, omega, DT_NS)
    pseudo = pseudo_coning_drift(alpha, omega, gains)
    own = algorithm_coning_drift('rotvec1', alpha, omega, gains, DT_NS)
    assert (measured - pseudo) / own == pytest.approx(1.0, abs=1e-3)
    assert measured == pytest.approx(filtered_coning_drift('rotvec1', alpha, omega, gyro,
                                                           DT_NS), rel=1e-5)
    assert own / pseudo > 1e-3  # the own share is resolved: the test can fail
    # An exact-ish algorithm (own drift 1e-13 of the filter's) shows the filter alone.
    assert bench_drift('rotvec3', alpha, omega, gyro, 1200) == pytest.approx(pseudo, rel=1e-6)


def test_a_sampled_output_adds_the_inverse_sinc_of_its_samples():
    """
    Without a filter the sampled rate x dt is a cone of gain (W h / 2) / sin(W h / 2) > 1.

    Its pseudo-coning is -alpha^2 W (W h)^2 / 24, rotvec1's own +alpha^2 W (W h)^2 / 12: the
    total is half the unfiltered rotvec1's, to the neglected x^2 / 20 of each (2e-4, doubled
    relative to their difference): tolerance 1e-3; rotvec3 shows the pseudo-coning alone.
    """
    alpha, omega = 0.01, 2 * math.pi * 10.0
    gyro = FrontEnd('sampled')
    measured = bench_drift('rotvec1', alpha, omega, gyro, 1200)
    expected = filtered_coning_drift('rotvec1', alpha, omega, gyro, DT_NS)
    assert measured == pytest.approx(expected, rel=1e-3)
    x = omega * DT_NS * 1e-9
    assert expected == pytest.approx(alpha ** 2 * omega * x * x / 24, rel=1e-3)
    pseudo = pseudo_coning_drift(alpha, omega, cone_gains(gyro, omega, DT_NS))
    assert pseudo < 0
    assert bench_drift('rotvec3', alpha, omega, gyro, 1200) == pytest.approx(pseudo, rel=1e-5)


def richardson_order(values) -> float:
    """Return ``log2(|E(h) - E(h/2)| / |E(h/2) - E(h/4)|)``: the filter's own error cancels."""
    values = numpy.asarray(values)
    return math.log2(numpy.linalg.norm(values[0] - values[1])
                     / numpy.linalg.norm(values[1] - values[2]))


@pytest.mark.parametrize('output', ['integrating', 'sampled'])
def test_the_general_orders_hold_on_a_front_ends_output(output):
    """
    Three-frequency motion through a 2 Hz first-order gyro, 24 s at 20, 10 and 5 ms.

    The increment-fed algorithms keep GENERAL_ORDER on the integrating output (its increments
    are a fixed series' exact ones, whatever the tick); the rate-fed ones on the sampled output
    (its rates are that series at the tick instants). Each reads the other output half a tick
    off (the sampled increments are the series advanced by h / 2, the integrating rates its
    means): first order.
    """
    model = make_model('three_frequency', {'k1': 0.15, 'k2': 0.25, 'k3': 0.3})
    front_end = FrontEnds(gyro=FrontEnd(output, 'first_order', 2.0))
    finals = [[r.final_error for r in evaluate(model, Timebase(dt_ns), round(24e9 / dt_ns),
                                               ALGORITHMS.values(), front_end=front_end)]
              for dt_ns in (20_000_000, 10_000_000, 5_000_000)]
    for index, algorithm in enumerate(ALGORITHMS.values()):
        fed_right = (algorithm.reads == RATES) == (output == 'sampled')
        order = GENERAL_ORDER[algorithm.name] if fed_right else 1
        measured = richardson_order([final[index] for final in finals])
        assert measured == pytest.approx(order, abs=0.15), algorithm.name


@pytest.mark.parametrize('name', ['rotvec1', 'rotvec2', 'rotvec_prev'])
def test_the_coning_orders_hold_on_a_filtered_cone(name):
    """
    At alpha = 0.01, 10 Hz, 30 Hz first order, at 2, 1, 0.5 ms: the drift's p.

    The drift is the error's growth from 1.2 s to 2.4 s (whole periods), so that rotvec_prev's
    start (its first update reads a zero previous increment: an offset of order h^2) cancels.
    """
    alpha, omega = 0.01, 2 * math.pi * 10.0
    gyro = FrontEnd('integrating', 'first_order', 30.0)
    model = ConingModel(alpha=alpha, omega=omega)
    drifts = []
    for dt_ns in (2_000_000, 1_000_000, 500_000):
        angles = [seconds * signed_axis_drift(evaluate(
            model, Timebase(dt_ns), round(seconds * 1e9 / dt_ns), [ALGORITHMS[name]],
            front_end=FrontEnds(gyro=gyro))[0].final_error, alpha, seconds)
            for seconds in (1.2, 2.4)]
        drifts.append((angles[1] - angles[0]) / 1.2)
    assert richardson_order(drifts) == pytest.approx(CONING_DRIFT[name][1], abs=0.15)


def test_without_a_gyro_front_end_evaluate_is_unchanged():
    """None, no front ends and an accelerometer's alone give the same bits; a gyro's does not."""
    model = ConingModel(alpha=0.02, omega=30.0)
    algorithms = [ALGORITHMS[n] for n in ('rotvec1', 'rotvec2', 'rk4_rate')]
    runs = [evaluate(model, Timebase(DT_NS), 600, algorithms, front_end=front_end)
            for front_end in (None, FrontEnds(), FrontEnds(accel=FrontEnd('sampled')))]
    for other in runs[1:]:
        for a, b in zip(runs[0], other):
            assert numpy.array_equal(a.final_error, b.final_error)
            assert numpy.array_equal(a.plot_angles, b.plot_angles)
    filtered = evaluate(model, Timebase(DT_NS), 600, algorithms,
                        front_end=FrontEnds(gyro=FrontEnd('integrating', 'first_order', 30.0)))
    assert all(abs(a.final_angle - b.final_angle) > 1e-6 for a, b in zip(runs[0], filtered))


def test_the_closed_form_refuses_what_is_no_cone():
    """Different y and z filters, a frequency at the sampling rate, an unknown algorithm."""
    with pytest.raises(ParameterError, match='bandwidth_hz'):
        cone_gains(FrontEnd('integrating', 'first_order', (30.0, 30.0, 40.0)), 10.0, DT_NS)
    with pytest.raises(ParameterError, match='omega'):
        cone_gains(FrontEnd('sampled'), 2 * math.pi * 1000.0, DT_NS)
    with pytest.raises(ParameterError, match='omega'):
        cone_gains(FrontEnd('sampled'), 0.0, DT_NS)
    with pytest.raises(ParameterError, match='algorithm'):
        algorithm_coning_drift('taylor2', 0.01, 10.0, cone_gains(FrontEnd('sampled'), 10.0,
                                                                 DT_NS), DT_NS)


CONING = {'model': 'coning', 'alpha': 0.01, 'omega': 2 * math.pi * 10.0, 'dt': 0.001,
          'error_model': 'custom'}
GYRO = {'front_end.gyro.output': 'integrating', 'front_end.gyro.analog': 'first_order',
        'front_end.gyro.bandwidth_hz': 30.0}


def bench(tmp_path, capsys, values: dict, *options: str) -> str:
    """Run ``quat_ref bench`` on a params file of ``values``; return its output."""
    path = tmp_path / 'params.yaml'
    path.write_text(json.dumps({'virtual_gyro': {'ros__parameters': values}}))
    assert main(['bench', '--params', str(path), *options]) == 0
    return capsys.readouterr().out


def test_quat_ref_bench_reads_the_params_files_front_end(tmp_path, capsys):
    """The json names it and its numbers are evaluate's with it; the table's heading too."""
    options = ('--algorithms', 'rotvec1,rotvec3', '--duration', '1.2')
    report = json.loads(bench(tmp_path, capsys, {**CONING, **GYRO}, *options,
                              '--format', 'json'))
    gyro = FrontEnd('integrating', 'first_order', 30.0)
    assert report['front_end'] == {'gyro': gyro.description()}
    expected = evaluate(ConingModel(alpha=0.01, omega=2 * math.pi * 10.0), Timebase(DT_NS),
                        1200, [ALGORITHMS['rotvec1'], ALGORITHMS['rotvec3']],
                        front_end=FrontEnds(gyro=gyro))
    for record, result in zip(report['results'], expected):
        assert record['final_angle'] == result.final_angle
    omega = 2 * math.pi * 10.0  # rotvec3 shows the filter's pseudo-coning over 12 periods
    pseudo = pseudo_coning_drift(0.01, omega, cone_gains(gyro, omega, DT_NS))
    assert report['results'][1]['final_angle'] == pytest.approx(pseudo * 1.2, rel=1e-5)
    table = bench(tmp_path, capsys, {**CONING, **GYRO}, *options)
    assert ('front end gyro output = integrating, analog = first_order, bandwidth_hz = [30.0, '
            '30.0, 30.0]') in table.splitlines()[1]
    assert 'front_end' not in json.loads(bench(tmp_path, capsys, CONING, *options,
                                               '--format', 'json'))


def test_quat_ref_bench_strapdown_reads_both_front_ends(tmp_path, capsys):
    """Filterless integrating front ends give the exact means' errors; filters change them."""
    options = ('--strapdown', 'all', '--duration', '1.2', '--format', 'json')
    plain = json.loads(bench(tmp_path, capsys, CONING, *options))
    unfiltered = {'front_end.gyro.output': 'integrating', 'front_end.accel.output': 'integrating'}
    same = json.loads(bench(tmp_path, capsys, {**CONING, **unfiltered}, *options))
    accel = {**GYRO, 'front_end.accel.output': 'integrating',
             'front_end.accel.analog': 'second_order', 'front_end.accel.bandwidth_hz': 50.0}
    filtered = json.loads(bench(tmp_path, capsys, {**CONING, **accel}, *options))
    assert set(filtered['front_end']) == {'gyro', 'accel'}
    for a, b, c in zip(plain['results'], same['results'], filtered['results']):
        assert b['final_velocity_error_norm'] == pytest.approx(a['final_velocity_error_norm'],
                                                               rel=1e-6, abs=1e-12)
        assert b['final_attitude_angle'] == pytest.approx(a['final_attitude_angle'], rel=1e-6,
                                                          abs=1e-14)
        assert c['final_velocity_error_norm'] > 10 * a['final_velocity_error_norm']
