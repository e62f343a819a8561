"""
Navigation-grade truth (docs/model.md §15) against references that share no code with it.

The reference motion is coning (its quaternion written here) on a horizontal circle (written
here), with Earth rate, a lever arm and a mounting rotation; its rates come from
``mpmath.diff`` of those closed forms and its tick means from 30-digit Gauss-Legendre
quadrature. The attitude kinematics with Earth rate are integrated by scipy; the magnetometer is
checked against a rotation matrix built here from the quaternion.
"""

import math

import mpmath
from mpmath.calculus.quadrature import GaussLegendre
import numpy
import pytest
from quat_ref_node.core.motion.models import ConingModel, ThreeFrequencyModel
from quat_ref_node.core.motion.navigation import MagneticField, NavigationMotion
from quat_ref_node.core.motion.translation import (circle, figure_eight, harmonics, static,
                                                   vibration)
from reference import conj, hamilton, precision, ThreeFrequencyReference, tick_time
from scipy.integrate import solve_ivp
import sympy

#: The Earth's rotation rate (WGS-84), rad/s, as the test's own constant.
OMEGA_E = 7.2921150e-5
DT_NS = 10_000_000
EPS = numpy.finfo(float).eps
#: A unit mounting quaternion (IMU to body) with no special structure.
MOUNTING = tuple(numpy.array([0.9, 0.1, -0.3, 0.2]) / numpy.linalg.norm([0.9, 0.1, -0.3, 0.2]))
LEVER_ARM = (0.4, -0.25, 0.15)
CASE = {'alpha': 0.3, 'omega': 2.0, 'radius': 25.0, 'speed': 6.0,
        'offset': (1200.0, -800.0, 30.0), 'latitude': 0.9, 'gravity': 9.81}


def vector(q):
    """
    Return the vector part of a quaternion.

    :param q: four numbers.
    """
    return list(q[1:])


def cross(a, b):
    """
    Return ``a x b``.

    :param a: three numbers.
    :param b: three numbers.
    """
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def rotate_into(q, v):
    """
    Return ``vec(conj(q) o (0, v) o q)``: a reference-frame vector in q's frame.

    :param q: a unit quaternion, body to reference.
    :param v: three numbers.
    """
    return vector(hamilton(hamilton(conj(q), [0] + list(v)), q))


class ConingOnACircle:
    """Coning (docs/model.md §4) on a circle, Earth rate, lever arm and mounting, in mpmath."""

    def __init__(self, case: dict, field: MagneticField) -> None:
        """
        Take the float parameters exactly.

        :param case: alpha, omega, radius, speed, offset, latitude, gravity.
        :param field: the magnetic field.
        """
        mpf = mpmath.mpf
        self.alpha, self.omega = mpf(case['alpha']), mpf(case['omega'])
        self.radius = mpf(case['radius'])
        # The preset's base frequency is the float speed / radius; taken exactly here.
        self.rate = mpf(case['speed'] / case['radius'])
        self.offset = [mpf(c) for c in case['offset']]
        self.lever_arm = [mpf(c) for c in LEVER_ARM]
        norm = mpmath.sqrt(sum(mpf(c) ** 2 for c in MOUNTING))
        self.mounting = [mpf(c) / norm for c in MOUNTING]
        latitude = mpf(case['latitude'])
        self.earth = [0, OMEGA_E * mpmath.cos(latitude), OMEGA_E * mpmath.sin(latitude)]
        self.gravity = [0, 0, -mpf(case['gravity'])]
        F, D, inclination = (mpf(field.intensity), mpf(field.declination),
                             mpf(field.inclination))
        self.field = [F * mpmath.cos(inclination) * mpmath.sin(D),
                      F * mpmath.cos(inclination) * mpmath.cos(D), -F * mpmath.sin(inclination)]

    def body_quaternion(self, t):
        """
        Return the coning quaternion, body to reference.

        :param t: time, s.
        """
        half = self.alpha / 2
        return [mpmath.cos(half), 0, mpmath.sin(half) * mpmath.cos(self.omega * t),
                mpmath.sin(half) * mpmath.sin(self.omega * t)]

    def imu_quaternion(self, t):
        """
        Return ``q o q_m``, IMU to reference.

        :param t: time, s.
        """
        return hamilton(self.body_quaternion(t), self.mounting)

    def body_position(self, t):
        """
        Return the body point on the circle, reference frame, m.

        :param t: time, s.
        """
        phase = self.rate * t
        return [self.offset[0] + self.radius * mpmath.cos(phase),
                self.offset[1] + self.radius * mpmath.sin(phase), self.offset[2]]

    def imu_position(self, t):
        """
        Return the body point plus the lever arm turned into the reference frame, m.

        :param t: time, s.
        """
        q = self.body_quaternion(t)
        arm = vector(hamilton(hamilton(q, [0] + self.lever_arm), conj(q)))
        return [p + a for p, a in zip(self.body_position(t), arm)]

    def gyro(self, t):
        """
        Return ``2 vec(conj(q_s) o dq_s/dt) + C_s^T w_ie``, rad/s.

        :param t: time, s.
        """
        q = self.imu_quaternion(t)
        dq = [mpmath.diff(lambda s, i=i: self.imu_quaternion(s)[i], t) for i in range(4)]
        rate = [2 * c for c in vector(hamilton(conj(q), dq))]
        return [a + b for a, b in zip(rate, rotate_into(q, self.earth))]

    def specific_force(self, t):
        """
        Return ``C_s^T [r'' + 2 w x r' + w x (w x r) - g_n]`` at the IMU, m/s^2.

        :param t: time, s.
        """
        r = self.imu_position(t)
        v = [mpmath.diff(lambda s, i=i: self.imu_position(s)[i], t) for i in range(3)]
        a = [mpmath.diff(lambda s, i=i: self.imu_position(s)[i], t, 2) for i in range(3)]
        w = self.earth
        coriolis, centripetal = cross(w, v), cross(w, cross(w, r))
        total = [a[i] + 2 * coriolis[i] + centripetal[i] - self.gravity[i] for i in range(3)]
        return rotate_into(self.imu_quaternion(t), total)

    def magnetic_field(self, t):
        """
        Return ``C_s^T m_n``, T.

        :param t: time, s.
        """
        return rotate_into(self.imu_quaternion(t), self.field)

    def tick_integrals(self, n: int):
        """
        Return the integrals over tick n of the gyro, the force and the field (9 numbers).

        :param n: the tick index.
        """
        return self.integrals_between((n - 1) * DT_NS, n * DT_NS)

    def integrals_between(self, start_ns: int, end_ns: int):
        """
        Return the integrals over ``[start, end]`` of the gyro, the force and the field.

        :param start_ns: the start, integer ns (taken exactly).
        :param end_ns: the end, integer ns.
        """
        start, end = tick_time(start_ns, 1), tick_time(end_ns, 1)
        with precision(end):
            nodes = GaussLegendre(mpmath.mp).get_nodes(start, end, 3, mpmath.mp.prec)
            total = [mpmath.mpf(0)] * 9
            for x, weight in nodes:
                values = self.gyro(x) + self.specific_force(x) + self.magnetic_field(x)
                total = [s + weight * v for s, v in zip(total, values)]
            return total


def motion(case: dict, field: MagneticField = MagneticField()) -> NavigationMotion:
    """
    Return the package's version of :class:`ConingOnACircle`.

    :param case: the parameters.
    :param field: the magnetic field.
    """
    return NavigationMotion(ConingModel(case['alpha'], case['omega']),
                            circle(case['radius'], case['speed'], case['offset']),
                            earth_rate=True, latitude=case['latitude'], gravity=case['gravity'],
                            lever_arm=LEVER_ARM, mounting=MOUNTING, magnetic_field=field)


def relative_error(actual, expected) -> float:
    """
    Return ``max |actual - expected| / max |expected|`` over a vector.

    :param actual: floats.
    :param expected: mpmath numbers.
    """
    scale = max(abs(e) for e in expected)
    return float(max(abs(mpmath.mpf(float(a)) - e) for a, e in zip(actual, expected)) / scale)


@pytest.mark.parametrize('first', [1, 7, 10_000_001])
def test_increments_force_and_field_match_30_digit_quadrature(first):
    """Gyro with Earth rate, Dv with lever arm, Coriolis and mounting, field: to 1e-14."""
    field = MagneticField(48e-6, 0.2, 1.1)
    reference = ConingOnACircle(CASE, field)
    block = motion(CASE, field).block(first, 2, DT_NS)
    dt = DT_NS * 1e-9
    for row, n in enumerate(range(first, first + 2)):
        expected = reference.tick_integrals(n)
        assert relative_error(block.increments[row], expected[:3]) < 5e-15
        assert relative_error(block.delta_velocity[row], expected[3:6]) < 5e-15
        with precision(1e6):
            mean_force = [e / mpmath.mpf(dt) for e in expected[3:6]]
            mean_field = [e / mpmath.mpf(dt) for e in expected[6:9]]
        assert relative_error(block.mean_specific_force[row], mean_force) < 5e-15
        assert relative_error(block.mean_magnetic_field[row], mean_field) < 5e-15


@pytest.mark.parametrize('start_ns', [0, 100_000_012_345_678])
def test_means_over_irregular_intervals_match_30_digit_quadrature(start_ns):
    """means_between over 1 ns to 3 ticks, on and off the grid, at 0 and 1e5 s: to 5e-15."""
    field = MagneticField(48e-6, 0.2, 1.1)
    reference = ConingOnACircle(CASE, field)
    rng = numpy.random.default_rng(211)
    lengths = [1, 2, DT_NS, *rng.integers(3, 3 * DT_NS, 3).tolist()]
    starts = [start_ns + int(offset) for offset in rng.integers(0, 100 * DT_NS, len(lengths))]
    starts[2] = -(-start_ns // DT_NS) * DT_NS  # a tick of the grid
    ends = [start + length for start, length in zip(starts, lengths)]
    means = motion(CASE, field).means_between(starts, ends, DT_NS)
    for row, (start, end) in enumerate(zip(starts, ends)):
        expected = reference.integrals_between(start, end)
        with precision(end * 1e-9):
            length = mpmath.mpf(end - start) / 10**9
            mean_force = [e / length for e in expected[3:6]]
            mean_field = [e / length for e in expected[6:9]]
        assert relative_error(means.increments[row], expected[:3]) < 5e-15
        assert relative_error(means.delta_velocity[row], expected[3:6]) < 5e-15
        assert relative_error(means.mean_specific_force[row], mean_force) < 5e-15
        assert relative_error(means.mean_magnetic_field[row], mean_field) < 5e-15


def test_the_terms_checked_are_large_enough_to_be_seen():
    """Each effect alone moves Dv far above the tolerance: the comparison can fail."""
    full = motion(CASE).block(3, 1, DT_NS).delta_velocity[0]
    for change in [{'earth_rate': False}, {'lever_arm': (0.0, 0.0, 0.0)},
                   {'mounting': (1.0, 0.0, 0.0, 0.0)}]:
        options = {'earth_rate': True, 'latitude': CASE['latitude'],
                   'gravity': CASE['gravity'], 'lever_arm': LEVER_ARM, 'mounting': MOUNTING,
                   **change}
        other = NavigationMotion(ConingModel(CASE['alpha'], CASE['omega']),
                                 circle(CASE['radius'], CASE['speed'], CASE['offset']),
                                 **options).block(3, 1, DT_NS).delta_velocity[0]
        assert numpy.max(numpy.abs(other - full)) > 1e-9 * numpy.max(numpy.abs(full))


def test_truth_at_tick_ends_matches_the_closed_forms():
    """Positions, velocities, body-frame velocity and rate, attitudes at t_n = n dt."""
    reference = ConingOnACircle(CASE, MagneticField())
    block = motion(CASE).block(99, 2, DT_NS)
    for row, n in enumerate((99, 100)):
        t = tick_time(n, DT_NS)
        with precision(t):
            q = reference.body_quaternion(t)
            velocity = [mpmath.diff(lambda s, i=i: reference.body_position(s)[i], t)
                        for i in range(3)]
            dq = [mpmath.diff(lambda s, i=i: reference.body_quaternion(s)[i], t)
                  for i in range(4)]
            expected = {
                'position': reference.body_position(t), 'velocity': velocity,
                'body_velocity': rotate_into(q, velocity),
                'body_angular_velocity': [2 * c for c in vector(hamilton(conj(q), dq))],
                'body_quaternion': q, 'imu_quaternion': reference.imu_quaternion(t)}
        for name, values in expected.items():
            actual = getattr(block, name)[row]
            assert relative_error(actual, values) < 5e-15, name


def test_attitude_kinematics_with_earth_rate_reproduce_the_imu_quaternion():
    """q_s' = q_s o (0, w_is) / 2 - (0, w_ie) o q_s / 2 with the module's w_is gives q o q_m."""
    case = dict(CASE, latitude=-0.4)
    navigation = motion(case)
    reference = ConingOnACircle(case, MagneticField())
    w_ie = numpy.array([0.0, OMEGA_E * math.cos(-0.4), OMEGA_E * math.sin(-0.4)])

    def kinematics(t, q):
        rate = navigation.imu_signals([t])[0][0]
        return (0.5 * numpy.array(hamilton(q, [0.0, *rate]))
                - 0.5 * numpy.array(hamilton([0.0, *w_ie], q)))

    start = [float(c) for c in reference.imu_quaternion(mpmath.mpf(0))]
    ticks = numpy.arange(0, 1001, 100)
    solution = solve_ivp(kinematics, (0.0, 10.0), start, method='DOP853', rtol=1e-13,
                         atol=1e-13, t_eval=ticks * DT_NS * 1e-9)
    expected = navigation.block(0, 1001, DT_NS).imu_quaternion[ticks]
    assert numpy.max(numpy.abs(solution.y.T - expected)) < 1e-10
    closed_form = [[float(c) for c in reference.imu_quaternion(mpmath.mpf(int(n)) / 100)]
                   for n in ticks]
    assert numpy.max(numpy.abs(solution.y.T - closed_form)) < 1e-10
    # The Earth rate is in w_is (about 7e-5 rad/s), far above the integration's tolerance.
    without = NavigationMotion(ConingModel(case['alpha'], case['omega']), mounting=MOUNTING)
    assert numpy.max(numpy.abs(navigation.imu_signals([1.0])[0][0]
                               - without.imu_signals([1.0])[0][0])) > 1e-5


@pytest.mark.parametrize('latitude', [0.0, 0.7, -1.2, math.pi / 2])
def test_a_stationary_imu_reads_earth_rate_and_gravity(latitude):
    """At rest at the origin, aligned: Omega_e (0, cos phi, sin phi) and (0, 0, g), few ulp."""
    navigation = NavigationMotion(ThreeFrequencyModel(0.0, 0.0, 0.0), earth_rate=True,
                                  latitude=latitude, gravity=9.80665)
    expected_rate = numpy.array([0.0, OMEGA_E * math.cos(latitude),
                                 OMEGA_E * math.sin(latitude)])
    for first in (1, 123_456_789):
        block = navigation.block(first, 3, DT_NS)
        dt = DT_NS * 1e-9
        assert numpy.allclose(block.increments / dt, expected_rate, rtol=4e-16, atol=1e-20)
        assert numpy.allclose(block.mean_specific_force, [0.0, 0.0, 9.80665], rtol=4e-16,
                              atol=1e-30)
        assert numpy.array_equal(block.velocity, numpy.zeros((3, 3)))


def test_a_stationary_mounted_imu_away_from_the_origin():
    """The mounting rotates the readings; an offset adds the Earth's centripetal term."""
    offset = numpy.array([3000.0, -5000.0, 200.0])
    latitude = 0.8
    navigation = NavigationMotion(ThreeFrequencyModel(0.0, 0.0, 0.0), static(offset),
                                  earth_rate=True, latitude=latitude, gravity=9.8,
                                  mounting=MOUNTING)
    w = numpy.array([0.0, OMEGA_E * math.cos(latitude), OMEGA_E * math.sin(latitude)])
    matrix = rotation_matrix(MOUNTING)  # IMU to body = IMU to reference here
    block = navigation.block(5, 1, DT_NS)
    force = matrix.T @ (numpy.cross(w, numpy.cross(w, offset)) + [0.0, 0.0, 9.8])
    assert numpy.allclose(block.mean_specific_force[0], force, rtol=0, atol=1e-14)
    assert numpy.allclose(block.increments[0] / (DT_NS * 1e-9), matrix.T @ w, rtol=0,
                          atol=1e-19)
    assert numpy.array_equal(block.position[0], offset)


def rotation_matrix(q) -> numpy.ndarray:
    """
    Return C with ``v_ref = C v`` for ``q`` (body to reference), by rotating the basis.

    :param q: a unit quaternion, scalar first.
    """
    return numpy.array([[float(c) for c in vector(hamilton(hamilton(q, [0.0, *axis]),
                                                           conj(q)))]
                        for axis in numpy.eye(3)]).T


def test_magnetometer_is_the_field_rotated_into_the_imu_frame():
    """m_s = C_s^T m_n with C_s from eq. 4 (mpmath) and the mounting, the matrix built here."""
    field = MagneticField(intensity=55e-6, declination=-0.3, inclination=1.2)
    model = ThreeFrequencyModel(0.015, 0.025, 0.03)
    navigation = NavigationMotion(model, mounting=MOUNTING, magnetic_field=field)
    reference = ThreeFrequencyReference(0.015, 0.025, 0.03)
    F, D, inclination = 55e-6, -0.3, 1.2
    m_n = numpy.array([F * math.cos(inclination) * math.sin(D),
                       F * math.cos(inclination) * math.cos(D), -F * math.sin(inclination)])
    times = [0.0, 1.5, 37.25, 1234.5]
    actual = navigation.imu_signals(times)[2]
    for t, value in zip(times, actual):
        q_s = hamilton([float(c) for c in reference.quaternion(mpmath.mpf(t))], MOUNTING)
        matrix = rotation_matrix(q_s)
        assert numpy.allclose(value, matrix.T @ m_n, rtol=0, atol=2e-15 * F)
        assert math.isclose(numpy.linalg.norm(value), F, rel_tol=1e-15)


def test_default_field_is_mid_latitude():
    """F = 50 uT, D = 0, I = 60 deg: horizontal north 25 uT, vertical down 43.3 uT."""
    east, north, up = MagneticField().reference_vector()
    assert (east, math.isclose(north, 25e-6), math.isclose(up, -50e-6 * math.sqrt(3) / 2)) \
        == (0.0, True, True)


def _exact(value: float) -> sympy.Rational:
    """Return a float's exact binary value, so sympy works with the model's own numbers."""
    return sympy.Rational(value)


TIME = sympy.Symbol('t', real=True)


@pytest.mark.parametrize('translation, position', [
    (figure_eight(8.0, 3.0, 0.4, (1.0, 2.0, 3.0)),
     (1 + 8 * sympy.sin(_exact(0.4) * TIME), 2 + 3 * sympy.sin(_exact(0.8) * TIME),
      sympy.Integer(3))),
    (vibration((1e-3, 2e-3, 0.0), (50.0, 70.0, 0.0), (0.0, 0.0, -1.0)),
     (_exact(1e-3) * sympy.sin(50 * TIME), _exact(2e-3) * sympy.sin(70 * TIME),
      sympy.Integer(-1))),
    (harmonics([{'frequency': 0.5, 'cos': [1.0, 0.0, 2.0], 'sin': [0.0, 3.0, 0.0]},
                {'frequency': 0.0, 'cos': [4.0, 0.0, 0.0], 'sin': [9.0, 9.0, 9.0]}]),
     (sympy.cos(TIME / 2) + 4, 3 * sympy.sin(TIME / 2), 2 * sympy.cos(TIME / 2))),
])
def test_presets_follow_their_closed_forms(translation, position):
    """
    Position and velocity at tick ends within 4 ulp of the closed form and its derivative.

    The velocity reference is sympy's derivative of the closed-form position, both evaluated
    in 30-digit mpmath at the exact tick times, from t = 0 and from t = 1e7 s (where a float64
    phase would be off by about 1e-9 rad).
    """
    navigation = NavigationMotion(ConingModel(0.2, 1.0), translation)
    velocity = [sympy.diff(component, TIME) for component in position]
    closed_forms = {'position': sympy.lambdify(TIME, position, 'mpmath'),
                    'velocity': sympy.lambdify(TIME, velocity, 'mpmath')}
    for first in (0, 10**9):
        block = navigation.block(first, 400, DT_NS)
        ticks = range(first, first + 400)
        with precision(tick_time(ticks[-1], DT_NS)):
            for name, closed_form in closed_forms.items():
                expected = numpy.array([[float(v) for v in closed_form(tick_time(n, DT_NS))]
                                        for n in ticks])
                scale = numpy.max(numpy.abs(expected))
                numpy.testing.assert_allclose(getattr(block, name), expected, rtol=0,
                                              atol=4 * EPS * scale, err_msg=(name, first))
