"""
NavigationMotion.truth_at_stamps and imu_motion against closed forms written here.

The motion is coning (docs/model.md §4) on a horizontal circle with a constant offset; the
references are its closed-form position, velocity and quaternion in mpmath at the exact stamp
time (integer ns / 1e9), the body rate from the quaternion's closed-form derivative and the
IMU's velocity from ``mpmath.diff`` of its position.
"""

import mpmath
import numpy
import pytest
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.core.motion.models import ConingModel
from quat_ref_node.core.motion.navigation import NavigationMotion
from quat_ref_node.core.motion.translation import circle

ALPHA, OMEGA = 0.2, 3.0
RADIUS, SPEED, OFFSET = 40.0, 7.0, (300.0, -120.0, 15.0)
LEVER_ARM = (0.3, -0.2, 0.5)
DT_NS = 10_000_000
T0_NS = 1_700_000_000_123_456_789
#: Stamps off the tick grid (and one on it), ns after t0, up to 2.5 hours.
OFFSETS_NS = [1, 3_333_333, 10_000_001, 987_654_321, 12_345_678_901, 9_000_000_000_007]


def hamilton(a, b):
    """
    Return the Hamilton product ``a o b`` of two scalar-first quaternions.

    :param a: four numbers.
    :param b: four numbers.
    """
    return [a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
            a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
            a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
            a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]]


def conj(q):
    """
    Return the conjugate.

    :param q: four numbers.
    """
    return [q[0], -q[1], -q[2], -q[3]]


def quaternion(t):
    """
    Return the coning attitude, body to reference, at t.

    :param t: time, s (mpmath).
    """
    s = mpmath.sin(mpmath.mpf(ALPHA) / 2)
    return [mpmath.cos(mpmath.mpf(ALPHA) / 2), 0, s * mpmath.cos(OMEGA * t),
            s * mpmath.sin(OMEGA * t)]


def quaternion_rate(t):
    """
    Return the derivative of :func:`quaternion`.

    :param t: time, s (mpmath).
    """
    s = mpmath.sin(mpmath.mpf(ALPHA) / 2)
    return [0, 0, -s * OMEGA * mpmath.sin(OMEGA * t), s * OMEGA * mpmath.cos(OMEGA * t)]


def position(t):
    """
    Return the body point on the circle, m.

    :param t: time, s (mpmath).
    """
    w = mpmath.mpf(SPEED / RADIUS)  # the preset's base frequency, the float V / R
    return [OFFSET[0] + RADIUS * mpmath.cos(w * t), OFFSET[1] + RADIUS * mpmath.sin(w * t),
            mpmath.mpf(OFFSET[2])]


def velocity(t):
    """
    Return the derivative of :func:`position`, m/s.

    :param t: time, s (mpmath).
    """
    w = mpmath.mpf(SPEED / RADIUS)
    return [-RADIUS * w * mpmath.sin(w * t), RADIUS * w * mpmath.cos(w * t), 0]


def into_body(q, v):
    """
    Return ``vec(conj(q) o (0, v) o q)``.

    :param q: body to reference.
    :param v: a reference-frame vector.
    """
    return hamilton(hamilton(conj(q), [0] + list(v)), q)[1:]


def out_of_body(q, v):
    """
    Return ``vec(q o (0, v) o conj(q))``.

    :param q: body to reference.
    :param v: a body-frame vector.
    """
    return hamilton(hamilton(q, [0] + list(v)), conj(q))[1:]


def imu_position(t):
    """
    Return the body point plus the lever arm, reference frame, m.

    :param t: time, s (mpmath).
    """
    return [a + b for a, b in zip(position(t), out_of_body(quaternion(t), LEVER_ARM))]


def motion(lever_arm=(0.0, 0.0, 0.0)) -> NavigationMotion:
    """
    Return the package's coning on a circle.

    :param lever_arm: the IMU's lever arm, body frame, m.
    """
    return NavigationMotion(ConingModel(ALPHA, OMEGA), circle(RADIUS, SPEED, OFFSET),
                            gravity=9.81, lever_arm=lever_arm)


def close(actual, expected, tolerance):
    """
    Return whether floats match mpmath numbers within ``tolerance`` of the largest expected.

    :param actual: floats.
    :param expected: mpmath numbers.
    :param tolerance: the relative tolerance.
    """
    scale = max(abs(float(e)) for e in expected) or 1.0
    return max(abs(float(a) - float(e)) for a, e in zip(actual, expected)) <= tolerance * scale


def test_truth_between_ticks_is_the_closed_form_at_the_exact_stamp():
    mpmath.mp.dps = 30
    truth = motion().truth_at_stamps(numpy.array(OFFSETS_NS) + T0_NS, T0_NS, DT_NS)
    for row, offset in enumerate(OFFSETS_NS):
        t = mpmath.mpf(offset) / 10**9
        q = quaternion(t)
        rate = [2 * c for c in hamilton(conj(q), quaternion_rate(t))[1:]]
        # float64 phases of up to 2.6e4 rad (Omega t): a few 1e-16 relative in the phase.
        assert close(truth.position[row], position(t), 1e-14), offset
        assert close(truth.velocity[row], velocity(t), 1e-12), offset
        assert close(truth.body_velocity[row], into_body(q, velocity(t)), 1e-12), offset
        assert close(truth.body_angular_velocity[row], rate, 1e-12), offset
        assert close(truth.body_quaternion[row], q, 1e-12), offset
        assert close(truth.imu_quaternion[row], q, 1e-12), offset


def test_stamps_on_the_grid_are_the_blocks_values_bit_for_bit():
    moving = motion(LEVER_ARM)
    block = moving.block(5, 40, DT_NS)
    ticks = numpy.array([5, 6, 17, 44])
    truth = moving.truth_at_stamps(T0_NS + ticks * DT_NS, T0_NS, DT_NS)
    for name in ('position', 'velocity', 'body_velocity', 'body_angular_velocity',
                 'body_quaternion', 'imu_quaternion'):
        assert numpy.array_equal(getattr(truth, name), getattr(block, name)[ticks - 5]), name


def test_imu_position_and_velocity_with_a_lever_arm_match_the_closed_form():
    mpmath.mp.dps = 30
    moving = motion(LEVER_ARM)
    truth = moving.truth_at_stamps(numpy.array(OFFSETS_NS) + T0_NS, T0_NS, DT_NS)
    positions, velocities = moving.imu_motion(truth)
    for row, offset in enumerate(OFFSETS_NS):
        t = mpmath.mpf(offset) / 10**9
        expected = [mpmath.diff(lambda s, i=i: imu_position(s)[i], t) for i in range(3)]
        assert close(positions[row], imu_position(t), 1e-14), offset
        assert close(velocities[row], expected, 1e-12), offset
    assert numpy.abs(velocities - truth.velocity).max() > 0.1  # the arm's term is there


def test_a_bad_tick_length_is_refused():
    with pytest.raises(ParameterError, match='dt_ns'):
        motion().truth_at_stamps([0], 0, 0)
