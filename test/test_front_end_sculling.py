"""
Strapdown algorithms under classical sculling through band-limited sensors (docs/front_end.md §11).

* sympy derives each algorithm's mean z velocity error from its terms (docs/model.md §12), to
  first order in the angle amplitude and exact in ``x = W h``; the closed forms of
  core/estimators/sculling_drift.py equal it, and its leading terms are sympy's series.
* The rectified velocity ``a J1(A) cos psi`` against scipy quadrature of ``sin(theta) f``.
* The filter's share against an ODE integration: the unfiltered rate and force through each
  first-order filter's own differential equation (started from rest long before) and the exact
  kinematics of the filtered signals, DOP853 at 1e-12.
* Each algorithm's measured drift on the front ends' exact output equals the closed form, and
  halving the tick gives its order in ``W h`` on the effective motion.
"""

import math

import pytest
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.core.estimators.sculling_drift import (ClassicalSculling, effective_sculling,
                                                          filtered_sculling_drift,
                                                          measured_sculling_drifts,
                                                          own_sculling_error,
                                                          own_sculling_leading, SCULLING_NAMES)
from quat_ref_node.core.estimators.strapdown import STRAPDOWN_ALGORITHMS
from quat_ref_node.core.imu.front_end_output import FrontEnd, FrontEnds
from scipy import integrate
import sympy

DT_NS = 1_000_000
A, ACCEL = 1e-3, 1.0


def first_order(bandwidth_hz, output='integrating') -> FrontEnd:
    """Return a first-order front end, or an unfiltered one for None."""
    if bandwidth_hz is None:
        return FrontEnd(output)
    return FrontEnd(output, 'first_order', bandwidth_hz)


# --- the algorithms' errors, by sympy ------------------------------------------------------

U, X, PSI, AMP, ACC, W = sympy.symbols('u0 x psi A a W', real=True)


def _increments(j):
    """Return tick j's (dtheta_x, dv_y) of an update starting at phase u0 (j = 0: before)."""
    start, end = U + (j - 1) * X, U + j * X
    return (AMP * (sympy.sin(end) - sympy.sin(start)),
            ACC / W * (sympy.cos(start + PSI) - sympy.cos(end + PSI)))


def sympy_error_rate(name: str):
    """
    Return the mean z velocity error rate of ``name`` from its terms: its A and A^3 parts.

    Estimate minus truth, to third order in A. The frame's z increment is ``sin theta(u0)
    dv_y + cos theta(u0) (dv_sf)_z`` (the attitude is exact on a fixed axis), with ``dtheta x
    dv = dtheta dv e_z`` and ``dv x dtheta = -dtheta dv e_z``; the truth's is ``int sin(theta)
    f du / W``. Both are trigonometric of degree at most 4 in u0, so their mean over u0 is
    exactly the mean over 8 equally spaced phases.
    """
    samples = 2 if name == 'sculling2' else 1
    (a1, v1), (a2, v2), (ap, vp) = _increments(1), _increments(2), _increments(0)
    alpha, upsilon = (a1 + a2, v1 + v2) if samples == 2 else (a1, v1)
    z = {'first_order': 0,
         'rotation': alpha * upsilon / 2,
         'sculling_prev': alpha * upsilon / 2 + (ap * v1 - vp * a1) / 12,
         'sculling2': alpha * upsilon / 2 + sympy.Rational(2, 3) * (a1 * v2 - v1 * a2)}[name]
    theta = AMP * sympy.sin(U)
    estimate = (theta - theta ** 3 / 6) * upsilon + (1 - theta ** 2 / 2) * z
    s = sympy.symbols('s', real=True)
    angle = AMP * sympy.sin(s)
    truth = sympy.integrate(sympy.expand((angle - angle ** 3 / 6) * ACC * sympy.sin(s + PSI)),
                            (s, U, U + samples * X)) / W
    error = estimate - truth
    mean = sum(error.subs(U, k * sympy.pi / 4) for k in range(8)) / 8
    rate = sympy.expand(mean / (samples * X / W))
    return rate.coeff(AMP, 1), rate.coeff(AMP, 3)


@pytest.mark.parametrize('name', SCULLING_NAMES)
def test_the_closed_forms_are_sympys_derivation(name):
    """
    own_sculling_error is sympy's A part plus the leading x terms of its A^3 part.

    own_sculling_leading is the A part's lowest power of x.
    """
    linear, cubic = sympy_error_rate(name)
    linear = sympy.simplify(linear)
    assert not (linear.has(W) or cubic.has(W))
    cubic_leading = sympy.simplify(sympy.series(cubic, X, 0, 3).removeO())
    for frequency_hz in (3.0, 40.0, 170.0):
        for psi in (0.0, 0.4, -1.3):
            motion = ClassicalSculling(A, ACCEL, 2 * math.pi * frequency_hz, psi)
            values = {ACC: ACCEL, PSI: psi, X: motion.omega * DT_NS * 1e-9}
            expected = (A * linear.evalf(30, subs=values)
                        + A ** 3 * cubic_leading.evalf(30, subs=values))
            assert own_sculling_error(name, motion, DT_NS) == pytest.approx(
                float(expected), rel=1e-11, abs=1e-24)
    for psi in (0.0, 0.4):
        series = sympy.series(linear.subs({ACC: 2, PSI: psi}), X, 0, 6).removeO()
        (power,), coefficient = sympy.Poly(series, X).terms()[-1]  # the lowest power of x
        motion = ClassicalSculling(A, ACCEL, 2 * math.pi * 5.0, psi)
        x = motion.omega * DT_NS * 1e-9
        assert own_sculling_leading(name, motion, DT_NS) == pytest.approx(
            A * ACCEL / 2 * float(coefficient) * x ** power, rel=1e-12)
    if name == 'sculling2':  # the literature's (W T)^4 / 480, T = 2 h
        assert sympy.series(linear.subs({ACC: 2, PSI: 0}), X, 0, 5).removeO() == \
            -(2 * X) ** 4 / 480


def test_the_rectified_velocity_is_quadratures():
    """The truth's mean z rate a J1(A) cos psi is the mean of sin(theta) f by scipy quad."""
    for amplitude, psi in ((1e-3, 0.0), (0.3, 0.9)):
        motion = ClassicalSculling(amplitude, 2.0, 5.0, psi)
        period = 2 * math.pi / motion.omega
        mean = integrate.quad(lambda t: math.sin(amplitude * math.sin(5.0 * t)) * 2.0
                              * math.sin(5.0 * t + psi), 0.0, period, epsabs=1e-15,
                              epsrel=1e-13)[0] / period
        assert motion.rectified_rate() == pytest.approx(mean, rel=1e-11)
    assert ClassicalSculling(1e-3, 1.0, 5.0).rectified_rate() == pytest.approx(5e-4, rel=2e-7)


# --- the filter's share, by an ODE ---------------------------------------------------------

def ode_drift(motion: ClassicalSculling, gyro_hz: float, accel_hz: float, periods: int):
    """
    Return the z velocity drift of an exact integrator of first-order filtered sensors.

    The filters ``y' = wc (u - y)`` start from rest 40 time constants before 0; from 0 the
    angle integrates the filtered rate from zero (the true attitude) and the velocity the
    filtered force turned by it: ``v' = R_x(theta) (0, f_f, 0)``.
    """
    wg, wa = 2 * math.pi * gyro_hz, 2 * math.pi * accel_hz
    w, amplitude, accel, psi = motion.omega, motion.amplitude, motion.accel, motion.psi

    def derivative(t, y):
        g, f, theta = y[0], y[1], y[2]
        return [wg * (amplitude * w * math.cos(w * t) - g),
                wa * (accel * math.sin(w * t + psi) - f),
                g, f * math.cos(theta), f * math.sin(theta)]

    settle = 40.0 / min(wg, wa)
    start = integrate.solve_ivp(lambda t, y: derivative(t, list(y) + [0.0, 0.0, 0.0])[:2],
                                (-settle, 0.0), [0.0, 0.0], method='DOP853', rtol=1e-12,
                                atol=1e-14)
    end = periods * 2 * math.pi / w
    run = integrate.solve_ivp(derivative, (0.0, end), [*start.y[:, -1], 0.0, 0.0, 0.0],
                              method='DOP853', rtol=1e-12, atol=1e-15)
    return run.y[4, -1] / end - motion.rectified_rate()


@pytest.mark.parametrize('frequency_hz, psi, gyro_hz, accel_hz', [
    (10.0, 0.0, 30.0, 100.0), (40.0, 0.5, 30.0, 100.0), (20.0, -0.7, 80.0, 25.0)])
def test_the_filters_share_matches_the_ode(frequency_hz, psi, gyro_hz, accel_hz):
    """The exact integrator's drift on filtered sensors is the closed form's filter share."""
    motion = ClassicalSculling(0.02, ACCEL, 2 * math.pi * frequency_hz, psi)
    front_ends = FrontEnds(first_order(gyro_hz), first_order(accel_hz))
    share = filtered_sculling_drift('rotation', motion, front_ends, DT_NS).filter_share
    assert ode_drift(motion, gyro_hz, accel_hz, 30) == pytest.approx(share, rel=1e-7)
    # To first order in A it is (A' a' cos psi' - A a cos psi) / 2.
    seen = effective_sculling(motion, front_ends, DT_NS)
    assert share == pytest.approx((seen.amplitude * seen.accel * math.cos(seen.psi)
                                   - motion.amplitude * ACCEL * math.cos(psi)) / 2, rel=2e-4)


# --- measured on the front ends' output ----------------------------------------------------

CASES = {
    'none': FrontEnds(),
    'gyro 30, accel 100': FrontEnds(first_order(30.0), first_order(100.0)),
    'gyro 50 only': FrontEnds(first_order(50.0), None),
    'accel 50 only': FrontEnds(None, first_order(50.0)),
    'both sampled 30': FrontEnds(first_order(30.0, 'sampled'), first_order(30.0, 'sampled')),
}


@pytest.mark.parametrize('case', list(CASES))
def test_measured_drifts_match_the_closed_form(case):
    """Each algorithm's drift is the filter's share plus its own on the effective motion."""
    motion = ClassicalSculling(A, ACCEL, 2 * math.pi * 25.0, 0.3)
    measured = measured_sculling_drifts(STRAPDOWN_ALGORITHMS.values(), motion, CASES[case],
                                        DT_NS, 12_000, 24_000)
    # The own share leaves O(A^3 x^3), x = W h (first_order's; the others' are smaller), and
    # relative O(A^2) terms from the estimate's angle offset on a filtered gyro.
    x = motion.omega * DT_NS * 1e-9
    for name, value in measured.items():
        form = filtered_sculling_drift(name, motion, CASES[case], DT_NS)
        neglected = A ** 2 * (abs(motion.rectified_rate()) * x ** 3 + abs(form.own))
        assert abs(value - form.total) <= 1e-9 * abs(form.total) + neglected, name
        assert abs(value - form.filter_share - form.own) <= 1e-5 * abs(form.own) + neglected


@pytest.mark.parametrize('case', ['none', 'gyro 30, accel 100'])
def test_the_orders_hold_on_the_filtered_sculling(case):
    """
    Halving the tick divides each algorithm's own share by 2^p on an integrating output.

    The effective motion does not depend on the tick there; p is 1 for first_order with a
    phase between the sensors (the psi' of the filters), else 2, and 2 for rotation, 4 for
    the sculling algorithms.
    """
    motion = ClassicalSculling(A, ACCEL, 2 * math.pi * 20.0, 0.0)
    front_ends = CASES[case]
    own = []
    for dt_ns, first in ((DT_NS, 12_000), (DT_NS // 2, 24_000)):
        measured = measured_sculling_drifts(STRAPDOWN_ALGORITHMS.values(), motion, front_ends,
                                            dt_ns, first, 2 * first)
        share = filtered_sculling_drift('rotation', motion, front_ends, dt_ns).filter_share
        own.append({name: value - share for name, value in measured.items()})
    seen = effective_sculling(motion, front_ends, DT_NS)
    expected = {'first_order': 1 if abs(seen.psi) > 1e-3 else 2, 'rotation': 2,
                'sculling_prev': 4, 'sculling2': 4}
    for name, order in expected.items():
        measured = math.log2(own[0][name] / own[1][name])
        closed = math.log2(own_sculling_error(name, seen, DT_NS)
                           / own_sculling_error(name, seen, DT_NS // 2))
        assert measured == pytest.approx(closed, abs=0.01), name
        # first_order's x^2 term is a tenth of its x term here: the ratio is not yet 2^1.
        assert measured == pytest.approx(order, abs=0.1 if order == 1 else 0.03), name


def test_bad_inputs_are_named():
    """Off a whole period, an unknown algorithm or a bad motion: ParameterError by name."""
    motion = ClassicalSculling(A, ACCEL, 2 * math.pi * 25.0)
    with pytest.raises(ParameterError) as error:
        measured_sculling_drifts(STRAPDOWN_ALGORITHMS.values(), motion, FrontEnds(), DT_NS,
                                 10, 24_000)
    assert error.value.name == 'first'
    with pytest.raises(ParameterError) as error:
        measured_sculling_drifts(STRAPDOWN_ALGORITHMS.values(), motion, FrontEnds(), DT_NS,
                                 40, 24_010)
    assert error.value.name == 'last'
    with pytest.raises(ParameterError) as error:
        own_sculling_error('rotvec1', motion, DT_NS)
    assert error.value.name == 'algorithm'
    for field, values in (('omega', (A, ACCEL, 0.0)), ('amplitude', (0.9, ACCEL, 1.0))):
        with pytest.raises(ParameterError) as error:
            ClassicalSculling(*values)
        assert error.value.name == field
