"""
Velocity and position algorithms against closed forms written here (docs/model.md §12).

* Classical sculling (angle A sin(Omega t) about body x, specific force a sin(Omega t + psi)
  along body y): the truth comes from the Jacobi-Anger series of the motion, the inputs from
  the closed-form increments; the velocity drift along z of each algorithm equals its
  small-A mean error rate derived by hand, and the compensated algorithms gain the fourth
  order in Omega T.
* A body at rest at latitude phi with Earth rate and gravity: the first-order update stays at
  rest to rounding; the rotation-compensated ones drift by the second-order residual of the
  frame-rotation term, whose effect comes from the error equations solved by scipy's expm.
* Constant acceleration along a straight line: the position is exact to rounding.
* Block feeding equals one feed and a naive per-update loop; bad inputs raise ParameterError.
"""

import math

import numpy
import pytest
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.core.estimators.strapdown import (evaluate_strapdown, local_frame,
                                                     NavigationStates, select_strapdown,
                                                     STRAPDOWN_ALGORITHMS, StrapdownPropagator)
from quat_ref_node.core.motion.navigation import EARTH_ROTATION_RATE
from reference import hamilton
from scipy.integrate import quad
from scipy.linalg import expm
from scipy.spatial.transform import Rotation
from scipy.special import jv

RNG_SEED = 19980301
NS = 1_000_000_000


def _quaternion(rotation: Rotation) -> numpy.ndarray:
    """Return scipy's rotation as a scalar-first quaternion."""
    x, y, z, w = rotation.as_quat()
    return numpy.array([w, x, y, z])


def _blocks(dtheta_of, dv_of, ticks: int, size: int):
    """Yield ``(dtheta, dv)`` of ticks 1 .. ticks in blocks of ``size``."""
    for first in range(1, ticks + 1, size):
        n = numpy.arange(first, min(first + size, ticks + 1))
        yield dtheta_of(n), dv_of(n)


# --- classical sculling -----------------------------------------------------------------

class Sculling:
    """theta(t) = A sin(W t) about body x, f_b = a sin(W t + psi) e_y; frame without g, rate."""

    def __init__(self, amplitude: float, accel: float, omega: float, psi: float,
                 dt_ns: int) -> None:
        self.A, self.a, self.W, self.psi, self.dt_ns = amplitude, accel, omega, psi, dt_ns
        # f_n = a sin(u + psi) (0, cos(A sin u), sin(A sin u)), u = W t, by Jacobi-Anger:
        # terms (axis, c, m, phase) of c sin(m u + phase).
        self.terms = [(1, accel * jv(0, amplitude), 1, psi)]
        for k in range(2, 12, 2):
            c = accel * jv(k, amplitude)
            self.terms += [(1, c, 1 + k, psi), (1, c, 1 - k, psi)]
        for k in range(1, 12, 2):
            c = accel * jv(k, amplitude)
            self.terms += [(2, c, 1 - k, psi + math.pi / 2), (2, -c, 1 + k, psi + math.pi / 2)]

    def times(self, ticks):
        return numpy.asarray(ticks) * (self.dt_ns / NS)

    def dtheta(self, n):
        t1, t0 = self.times(n), self.times(n - 1)
        out = numpy.zeros((len(n), 3))
        out[:, 0] = self.A * (numpy.sin(self.W * t1) - numpy.sin(self.W * t0))
        return out

    def dv(self, n):
        t1, t0 = self.times(n), self.times(n - 1)
        out = numpy.zeros((len(n), 3))
        out[:, 1] = self.a / self.W * (numpy.cos(self.W * t0 + self.psi)
                                       - numpy.cos(self.W * t1 + self.psi))
        return out

    def truth(self, ticks):
        t = self.times(ticks)
        v, r = numpy.zeros((len(t), 3)), numpy.zeros((len(t), 3))
        for axis, c, m, phase in self.terms:
            if m == 0:
                v[:, axis] += c * t * math.sin(phase)
                r[:, axis] += c * t * t / 2 * math.sin(phase)
                continue
            k = m * self.W
            v[:, axis] += c * (math.cos(phase) - numpy.cos(k * t + phase)) / k
            r[:, axis] += c * (t * math.cos(phase) / k
                               - (numpy.sin(k * t + phase) - math.sin(phase)) / (k * k))
        angle = self.A * numpy.sin(self.W * t)
        q = numpy.column_stack([numpy.cos(angle / 2), numpy.sin(angle / 2),
                                numpy.zeros_like(t), numpy.zeros_like(t)])
        return NavigationStates(q, v, r)


def _drift_error(name: str, x: float, A: float, a: float, psi: float) -> float:
    """
    Return the small-A mean z velocity error rate of an algorithm, estimate minus truth.

    Derived by hand from the algorithm's terms to first order in A, averaged over the phase
    of the update (x = Omega h, h the tick): the truth's mean is A a cos(psi) / 2.
    """
    half = A * a / 2
    if name == 'first_order':
        return half * ((math.sin(psi + x) - math.sin(psi)) / x - math.cos(psi))
    if name == 'rotation':
        return -half * math.cos(psi) * (1 - math.sin(x) / x)
    return -half * math.cos(psi) * (1 - (8 * math.sin(x) - math.sin(2 * x)) / (6 * x))


def test_sculling_truth_is_the_rectified_acceleration():
    """The series truth, at whole periods, moves along z at a J1(A) cos(psi) ~ A a cos(psi)/2."""
    motion = Sculling(1e-3, 1.0, 2 * math.pi, 0.7, NS // 16)
    ticks = numpy.arange(0, 16 * 50 + 1, 16)
    v = motion.truth(ticks).velocities
    t = motion.times(ticks)
    numpy.testing.assert_allclose(v[:, 2], jv(1, 1e-3) * math.cos(0.7) * t, rtol=1e-12,
                                  atol=1e-15)
    numpy.testing.assert_allclose(v[:, 1], 0.0, atol=1e-14)
    # The series against direct quadrature of C f_b at tick 6 (0.375 s).
    f = [lambda s, i=i: math.sin(2 * math.pi * s + 0.7) * (math.cos, math.sin)[i](
        1e-3 * math.sin(2 * math.pi * s)) for i in (0, 1)]
    exact = [quad(g, 0.0, 0.375, epsabs=1e-16, epsrel=1e-13)[0] for g in f]
    numpy.testing.assert_allclose(motion.truth(numpy.array([6])).velocities[0, 1:], exact,
                                  rtol=1e-10, atol=1e-16)


def _sculling_drifts(ticks_per_period: int, periods: int, psi: float):
    """Return {name: (measured z drift between period ends, fitted drift, closed form)}."""
    A, a, W = 1e-3, 1.0, 2 * math.pi
    dt_ns = NS // ticks_per_period
    motion = Sculling(A, a, W, psi, dt_ns)
    frame = local_frame(0.0, earth_rate=0.0, gravity=0.0)
    initial = motion.truth(numpy.array([0]))
    drifts = {}
    for algorithm in STRAPDOWN_ALGORITHMS.values():
        propagator = StrapdownPropagator(algorithm, initial, frame, dt_ns)
        ticks = ticks_per_period * periods
        errors, update_ticks = [], []
        for dtheta, dv in _blocks(motion.dtheta, motion.dv, ticks, 4096):
            updates = propagator.feed(dtheta, dv)
            truth = motion.truth(updates.ticks)
            errors.append(updates.states.velocities[:, 2] - truth.velocities[:, 2])
            update_ticks.append(updates.ticks)
        error, at = numpy.concatenate(errors), numpy.concatenate(update_ticks)
        ends = at % ticks_per_period == 0
        e_end, t_end = error[ends], motion.times(at[ends])
        measured = (e_end[-1] - e_end[0]) / (t_end[-1] - t_end[0])
        fitted = numpy.polyfit(motion.times(at), error, 1)[0]
        drifts[algorithm.name] = (measured, fitted,
                                  _drift_error(algorithm.name, W * dt_ns / NS, A, a, psi))
    return drifts


@pytest.mark.parametrize('psi', [0.0, 0.7])
def test_sculling_drift_matches_the_closed_forms(psi):
    """Each algorithm's z velocity drift is its closed-form error rate, at two Omega T."""
    coarse, fine = _sculling_drifts(16, 400, psi), _sculling_drifts(32, 400, psi)
    for drifts in (coarse, fine):
        for name, (measured, fitted, closed) in drifts.items():
            assert measured == pytest.approx(closed, rel=1e-3), name
            assert fitted == pytest.approx(closed, rel=1e-3), name
    # Halving Omega T: first order (sin psi term), second (rotation, and first order at psi =
    # 0), fourth (sculling).
    orders = {name: math.log2(coarse[name][0] / fine[name][0]) for name in coarse}
    assert orders['first_order'] == pytest.approx(1.0 if psi else 2.0, abs=0.15)
    assert orders['rotation'] == pytest.approx(2.0, abs=0.05)
    assert orders['sculling_prev'] == pytest.approx(4.0, abs=0.05)
    assert orders['sculling2'] == pytest.approx(4.0, abs=0.05)
    # The same tick: the two-sample update (T = 2 h) errs as the one-sample one (T = h).
    assert coarse['sculling2'][0] == pytest.approx(coarse['sculling_prev'][0], rel=2e-3)
    # Against the rectified acceleration A a cos(psi) / 2: (Omega T)^4 / 30 and / 480.
    x = 2 * math.pi / 32
    assert -fine['sculling_prev'][0] == pytest.approx(5e-4 * math.cos(psi) * x ** 4 / 30,
                                                      rel=0.01)
    assert -fine['sculling2'][0] == pytest.approx(5e-4 * math.cos(psi) * (2 * x) ** 4 / 480,
                                                  rel=0.01)


# --- at rest on the rotating Earth ------------------------------------------------------

LATITUDE = 0.8


def _at_rest(ticks: int, dt_ns: int):
    """Return the frame, the state, inputs and truth of a body at rest at 120, -45, 30 m."""
    frame = local_frame(LATITUDE)
    q0 = _quaternion(Rotation.from_rotvec([0.3, -1.1, 0.6]))
    c = Rotation.from_rotvec([0.3, -1.1, 0.6]).as_matrix()
    r0 = numpy.array([120.0, -45.0, 30.0])
    omega = EARTH_ROTATION_RATE * numpy.array([0.0, math.cos(LATITUDE), math.sin(LATITUDE)])
    # r'' = r' = 0: f_n = omega x (omega x r0) - g_n; the body turns with the Earth.
    f_n = numpy.cross(omega, numpy.cross(omega, r0)) + numpy.array([0.0, 0.0, 9.80665])
    h = dt_ns / NS
    dtheta = numpy.tile(c.T @ omega * h, (ticks, 1))
    dv = numpy.tile(c.T @ f_n * h, (ticks, 1))

    def truth(at):
        m = len(at)
        return NavigationStates(numpy.tile(q0, (m, 1)), numpy.zeros((m, 3)),
                                numpy.tile(r0, (m, 1)))

    return frame, truth(numpy.array([0])), dtheta, dv, truth, omega, f_n


def _residual_effect(bias: numpy.ndarray, omega: numpy.ndarray, t: float):
    """Return (dv, dr) at t of dv' = bias - 2 w x dv - w x (w x dr), dr' = dv, from zero."""
    w = numpy.array([[0.0, -omega[2], omega[1]], [omega[2], 0.0, -omega[0]],
                     [-omega[1], omega[0], 0.0]])
    system = numpy.zeros((7, 7))
    system[0:3, 3:6] = numpy.eye(3)
    system[3:6, 0:3] = -w @ w
    system[3:6, 3:6] = -2.0 * w
    system[3:6, 6] = bias
    state = expm(system * t) @ numpy.concatenate([numpy.zeros(6), [1.0]])
    return state[3:6], state[0:3]


def test_at_rest_with_earth_rate_and_gravity():
    """
    At rest for 5000 s: first order stays at rest; the others drift by their stated residual.

    With exact inputs the first-order update is exact at rest (C f T once per update). The
    rotation term dtheta x dv / 2 and the frame term -zeta x dv_n / 2 cancel to first order and
    leave -zeta x (zeta x C f T) / 4 per update: a bias (Omega T)^2 g cos(lat) (0, -sin(lat),
    cos(lat)) / 4, whose effect the error equations give.
    """
    dt_ns, ticks = 10_000_000, 500_000
    frame, initial, dtheta, dv, truth, omega, f_n = _at_rest(ticks, dt_ns)
    blocks = [(dtheta[i:i + 65536], dv[i:i + 65536]) for i in range(0, ticks, 65536)]
    results = evaluate_strapdown(STRAPDOWN_ALGORITHMS.values(), initial, frame, dt_ns,
                                 blocks, truth)
    duration = ticks * dt_ns / NS
    for result in results:
        assert result.max_attitude_angle < 1e-14
        if result.algorithm.name == 'first_order':
            assert numpy.max(result.max_velocity_error) < 1e-10
            assert numpy.max(result.max_position_error) < 1e-6
            continue
        zeta = omega * result.update_interval
        bias = -numpy.cross(zeta, numpy.cross(zeta, f_n)) / 4.0
        numpy.testing.assert_allclose(bias, (zeta @ zeta) * 9.80665 * math.cos(LATITUDE) / 4
                                      * numpy.array([0.0, -math.sin(LATITUDE),
                                                     math.cos(LATITUDE)]), rtol=1e-6,
                                      atol=1e-18)
        dv_expected, dr_expected = _residual_effect(bias, omega, duration)
        numpy.testing.assert_allclose(result.final_velocity_error, dv_expected, rtol=0.02,
                                      atol=2e-11)
        numpy.testing.assert_allclose(result.final_position_error, dr_expected, rtol=0.02,
                                      atol=1e-7)
        assert numpy.max(result.max_velocity_error) < 3e-8
        assert numpy.max(result.max_position_error) < 1e-4


# --- constant acceleration along a straight line ----------------------------------------

def test_constant_acceleration_gives_exact_position():
    """r0 + v0 t + a t^2 / 2 to rounding, in gravity, for a tilted body (no Earth rate)."""
    dt_ns, ticks = 10_000_000, 100_000
    frame = local_frame(0.3, earth_rate=0.0)
    rotation = Rotation.from_rotvec([0.2, 0.5, -2.0])
    q0, c = _quaternion(rotation), rotation.as_matrix()
    r0, v0, accel = (numpy.array([10.0, 20.0, 30.0]), numpy.array([5.0, 1.0, -2.0]),
                     numpy.array([0.3, -0.2, 0.1]))
    h = dt_ns / NS
    dv = numpy.tile(c.T @ (accel + numpy.array([0.0, 0.0, 9.80665])) * h, (ticks, 1))
    dtheta = numpy.zeros((ticks, 3))

    def truth(at):
        t = (at * dt_ns / NS)[:, None]
        return NavigationStates(numpy.tile(q0, (len(at), 1)), v0 + accel * t,
                                r0 + v0 * t + accel * t * t / 2)

    initial = truth(numpy.array([0]))
    blocks = [(dtheta[i:i + 30000], dv[i:i + 30000]) for i in range(0, ticks, 30000)]
    for result in evaluate_strapdown(STRAPDOWN_ALGORITHMS.values(), initial, frame, dt_ns,
                                     blocks, truth):
        final = truth(numpy.array([ticks]))
        # Rounding: the inputs carry it once per tick (1e5 ticks), the scan per doubling level.
        assert numpy.max(result.max_position_error) < 1e-14 * numpy.max(numpy.abs(
            final.positions))
        assert numpy.max(result.max_velocity_error) < 1e-14 * numpy.max(numpy.abs(
            final.velocities))


# --- block feeding against a naive loop -------------------------------------------------

def _naive(name: str, dtheta, dv, q0, v0, r0, omega, gravity, interval):
    """Run docs/model.md §12's update one update at a time with lists and Hamilton products."""
    n = 2 if name == 'sculling2' else 1
    q, v, r = list(q0), numpy.array(v0, dtype=float), numpy.array(r0, dtype=float)
    zeta = omega * interval
    previous = (numpy.zeros(3), numpy.zeros(3))
    out = []
    for k in range(len(dtheta) // n):
        a, u = dtheta[k * n:(k + 1) * n], dv[k * n:(k + 1) * n]
        alpha, upsilon = a.sum(axis=0), u.sum(axis=0)
        if name == 'sculling2':
            phi = alpha + 2 / 3 * numpy.cross(a[0], a[1])
            dv_sf = upsilon + numpy.cross(alpha, upsilon) / 2 + 2 / 3 * (
                numpy.cross(a[0], u[1]) + numpy.cross(u[0], a[1]))
        elif name == 'sculling_prev':
            phi = alpha + numpy.cross(previous[0], alpha) / 12
            dv_sf = upsilon + numpy.cross(alpha, upsilon) / 2 + (
                numpy.cross(previous[0], upsilon) + numpy.cross(previous[1], alpha)) / 12
        else:
            phi = alpha
            dv_sf = upsilon + (numpy.cross(alpha, upsilon) / 2 if name == 'rotation' else 0.0)
        previous = (a[-1], u[-1])
        rotated = numpy.array(hamilton(hamilton(q, [0.0, *dv_sf]), [q[0], -q[1], -q[2], -q[3]])
                              )[1:]
        if name != 'first_order':
            rotated = rotated - numpy.cross(zeta, rotated) / 2
        angle = numpy.linalg.norm(phi)
        step = [math.cos(angle / 2), *(math.sin(angle / 2) / angle * phi)]
        turn = numpy.linalg.norm(zeta)
        frame_step = [math.cos(turn / 2), *(-math.sin(turn / 2) / turn * zeta)]
        q = hamilton(frame_step, hamilton(q, step))

        def field(position, velocity):
            return (gravity - 2 * numpy.cross(omega, velocity)
                    - numpy.cross(omega, numpy.cross(omega, position)))

        v_mid = v + (rotated + interval * field(r, v)) / 2
        r_mid = r + interval * v / 2
        v_new = v + rotated + interval * field(r_mid, v_mid)
        r = r + interval * (v + v_new) / 2
        v = v_new
        out.append((numpy.array(q) / numpy.linalg.norm(q), v.copy(), r.copy()))
    return out


@pytest.mark.parametrize('name', list(STRAPDOWN_ALGORITHMS))
def test_blocks_equal_a_naive_loop(name):
    """Fed in uneven blocks, every algorithm equals the loop, with a fast-turning frame."""
    rng = numpy.random.default_rng(RNG_SEED)
    ticks, dt_ns = 301, 20_000_000
    dtheta = rng.normal(scale=0.02, size=(ticks, 3))
    dv = rng.normal(scale=0.3, size=(ticks, 3))
    frame = local_frame(-0.6, earth_rate=0.05, gravity=9.8)
    q0 = _quaternion(Rotation.from_rotvec([1.0, 0.4, -0.2]))
    v0, r0 = numpy.array([3.0, -1.0, 0.5]), numpy.array([100.0, 50.0, -20.0])
    algorithm = STRAPDOWN_ALGORITHMS[name]
    propagator = StrapdownPropagator(algorithm, NavigationStates(q0, v0, r0), frame, dt_ns)
    got = []
    for start, stop in [(0, 1), (1, 8), (8, 8), (8, 73), (73, 301)]:
        got.append(propagator.feed(dtheta[start:stop], dv[start:stop]))
    ticks_out = numpy.concatenate([u.ticks for u in got])
    expected = _naive(name, dtheta, dv, q0, v0, r0, frame.earth_rate, frame.gravity,
                      algorithm.samples * dt_ns / NS)
    assert list(ticks_out) == [algorithm.samples * (k + 1) for k in range(len(expected))]
    for index, part in enumerate(['quaternions', 'velocities', 'positions']):
        series = numpy.concatenate([getattr(u.states, part) for u in got])
        want = numpy.array([e[index] for e in expected])
        if part == 'quaternions':
            want = want * numpy.sign(want[:, :1] * series[:, :1])
        numpy.testing.assert_allclose(series, want, rtol=1e-11, atol=1e-11)


# --- bad inputs -------------------------------------------------------------------------

def _propagator():
    return StrapdownPropagator(STRAPDOWN_ALGORITHMS['sculling2'], NavigationStates(
        numpy.array([1.0, 0, 0, 0]), numpy.zeros(3), numpy.zeros(3)), local_frame(0.5),
        10_000_000)


@pytest.mark.parametrize('call, name', [
    (lambda: local_frame(2.0), 'latitude'),
    (lambda: local_frame(0.1, earth_rate=-1e-5), 'earth_rate'),
    (lambda: local_frame(0.1, gravity=float('nan')), 'gravity'),
    (lambda: select_strapdown('first_order,rk9'), 'algorithms'),
    (lambda: select_strapdown(3), 'algorithms'),
    (lambda: StrapdownPropagator(STRAPDOWN_ALGORITHMS['rotation'], NavigationStates(
        numpy.zeros(4), numpy.zeros(3), numpy.zeros(3)), local_frame(0.5), 10),
        'initial.quaternions'),
    (lambda: StrapdownPropagator(STRAPDOWN_ALGORITHMS['rotation'], NavigationStates(
        numpy.array([1.0, 0, 0, 0]), numpy.zeros(2), numpy.zeros(3)), local_frame(0.5), 10),
        'initial.velocities'),
    (lambda: StrapdownPropagator(STRAPDOWN_ALGORITHMS['rotation'], NavigationStates(
        numpy.array([1.0, 0, 0, 0]), numpy.zeros(3), [0, 0, math.inf]), local_frame(0.5),
        10), 'initial.positions'),
    (lambda: StrapdownPropagator(STRAPDOWN_ALGORITHMS['rotation'], NavigationStates(
        numpy.array([1.0, 0, 0, 0]), numpy.zeros(3), numpy.zeros(3)), local_frame(0.5), 0),
        'dt_ns'),
    (lambda: _propagator().feed(numpy.zeros((4, 2)), numpy.zeros((4, 3))), 'dtheta'),
    (lambda: _propagator().feed(numpy.zeros((4, 3)), numpy.zeros((5, 3))), 'dv'),
    (lambda: _propagator().feed(numpy.zeros((4, 3)), numpy.full((4, 3), numpy.nan)), 'dv'),
    (lambda: evaluate_strapdown(select_strapdown('rotation'), NavigationStates(
        numpy.array([1.0, 0, 0, 0]), numpy.zeros(3), numpy.zeros(3)), local_frame(0.5), 10,
        [(numpy.zeros((3, 3)), numpy.zeros((3, 3)))],
        lambda t: NavigationStates(numpy.zeros((len(t), 4)), numpy.zeros((len(t), 3)),
                                   numpy.zeros((len(t) + 1, 3)))), 'truth positions'),
])
def test_bad_inputs_raise_parameter_error_naming_the_parameter(call, name):
    """Each bad value raises ParameterError with the parameter's name and the allowed range."""
    with pytest.raises(ParameterError) as raised:
        call()
    assert raised.value.name == name
    assert 'expected' in str(raised.value)
