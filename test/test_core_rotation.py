"""Quaternion conventions of core/algebra/rotation.py against independent formulas."""

import math

import mpmath
import numpy
import pytest
from quat_ref_node.core.algebra import rotation
from reference import conj, hamilton

EPS = numpy.finfo(float).eps


def random_unit_quaternions(rng: numpy.random.Generator, count: int) -> numpy.ndarray:
    """
    Return ``count`` random unit quaternions, scalar first.

    :param rng: the seeded generator.
    :param count: how many.
    """
    q = rng.normal(size=(count, 4))
    return q / numpy.linalg.norm(q, axis=1, keepdims=True)


def left_matrix(a: numpy.ndarray) -> numpy.ndarray:
    """
    Return the 4x4 matrix M(a) with ``a o b = M(a) b`` (Hamilton product, scalar first).

    :param a: one quaternion.
    """
    a0, a1, a2, a3 = a
    return numpy.array([[a0, -a1, -a2, -a3],
                        [a1, a0, -a3, a2],
                        [a2, a3, a0, -a1],
                        [a3, -a2, a1, a0]])


def test_multiply_equals_matrix_form_and_vector_form():
    """Hamilton product = M(a) b = (a0 b0 - a.b, a0 b + b0 a + a x b), broadcast over axes."""
    rng = numpy.random.default_rng(301)
    a = rng.normal(size=(5, 1, 4))
    b = rng.normal(size=(1, 3, 4))
    product = rotation.multiply(a, b)
    assert product.shape == (5, 3, 4)
    for i in range(5):
        for j in range(3):
            numpy.testing.assert_allclose(product[i, j], left_matrix(a[i, 0]) @ b[0, j],
                                          rtol=0, atol=1e-14)
            numpy.testing.assert_allclose(product[i, j], hamilton(a[i, 0], b[0, j]),
                                          rtol=0, atol=1e-14)
    # i j = k, j i = -k, i i = -1: Hamilton's rules, not the JPL ones.
    i, j, k = numpy.eye(4)[1:]
    numpy.testing.assert_array_equal(rotation.multiply(i, j), k)
    numpy.testing.assert_array_equal(rotation.multiply(j, i), -k)
    numpy.testing.assert_array_equal(rotation.multiply(i, i), [-1.0, 0.0, 0.0, 0.0])


def test_conjugate_and_normalize():
    """The product q o conj(q) is (|q|^2, 0, 0, 0); normalize gives unit norm; q is kept."""
    rng = numpy.random.default_rng(302)
    q = rng.normal(size=(10, 4))
    original = q.copy()
    numpy.testing.assert_array_equal(rotation.conjugate(q), [conj(row) for row in q])
    numpy.testing.assert_array_equal(q, original)
    product = rotation.multiply(q, rotation.conjugate(q))
    numpy.testing.assert_allclose(product[:, 0], numpy.sum(q * q, axis=1), rtol=1e-15)
    numpy.testing.assert_allclose(product[:, 1:], 0.0, atol=1e-15)
    numpy.testing.assert_allclose(numpy.linalg.norm(rotation.normalize(q), axis=1), 1.0,
                                  rtol=0, atol=2 * EPS)


def test_rotate_equals_matrix_and_matrix_is_a_rotation():
    """rotate(q, v) = to_matrix(q) v = q o (0, v) o conj(q); C is orthonormal, det +1."""
    rng = numpy.random.default_rng(303)
    q = random_unit_quaternions(rng, 50)
    v = rng.normal(size=(50, 3))
    matrices = rotation.to_matrix(q)
    numpy.testing.assert_allclose(rotation.rotate(q, v),
                                  numpy.einsum('nij,nj->ni', matrices, v), rtol=0, atol=1e-14)
    for qi, vi, got in zip(q, v, rotation.rotate(q, v)):
        expected = hamilton(hamilton(qi, [0.0, *vi]), conj(qi))[1:]
        numpy.testing.assert_allclose(got, expected, rtol=0, atol=1e-14)
    identity = numpy.einsum('nji,njk->nik', matrices, matrices)
    numpy.testing.assert_allclose(identity, numpy.broadcast_to(numpy.eye(3), identity.shape),
                                  rtol=0, atol=1e-14)
    numpy.testing.assert_allclose(numpy.linalg.det(matrices), 1.0, rtol=0, atol=1e-14)


def test_rotation_about_z_turns_x_towards_y():
    """Body to reference, active: q = (cos a/2, 0, 0, sin a/2) is the matrix Rz(a)."""
    angle = 0.7
    q = [math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)]
    c, s = math.cos(angle), math.sin(angle)
    numpy.testing.assert_allclose(rotation.to_matrix(q),
                                  [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
                                  rtol=0, atol=2 * EPS)
    numpy.testing.assert_allclose(rotation.rotate(q, [1.0, 0.0, 0.0]), [c, s, 0.0],
                                  rtol=0, atol=2 * EPS)


ANGLES = [0.0, 1e-300, 1e-20, 1e-10, 1e-6, 1.999e-4, 2.001e-4, 0.1, 1.0, 3.0,
          math.pi - 1e-6, math.pi - 1e-9, math.pi]


def mp_rotation_quaternion(phi: numpy.ndarray) -> list:
    """
    Return ``(cos |phi|/2, sin(|phi|/2) phi / |phi|)`` at 40 digits, as floats.

    :param phi: a rotation vector, rad.
    """
    with mpmath.workdps(40):
        vector = [mpmath.mpf(x) for x in phi]
        angle = mpmath.sqrt(sum(x * x for x in vector))
        if angle == 0:
            return [1.0, 0.0, 0.0, 0.0]
        scale = mpmath.sin(angle / 2) / angle
        return [float(mpmath.cos(angle / 2))] + [float(scale * x) for x in vector]


@pytest.mark.parametrize('angle', ANGLES)
def test_rotation_vector_round_trip_from_tiny_to_pi(angle):
    """from_rotation_vector equals the 40-digit formula; to_rotation_vector inverts it."""
    rng = numpy.random.default_rng(304)
    axes = rng.normal(size=(20, 3))
    axes /= numpy.linalg.norm(axes, axis=1, keepdims=True)
    phi = angle * axes
    q = rotation.from_rotation_vector(phi)
    expected = numpy.array([mp_rotation_quaternion(p) for p in phi])
    numpy.testing.assert_allclose(q, expected, rtol=0, atol=2 * EPS)
    small = numpy.abs(q[:, 1:]) < 1e-3  # relative check where the absolute one says little
    assert numpy.all(numpy.abs(q[:, 1:] - expected[:, 1:])[small]
                     <= 4 * EPS * numpy.abs(expected[:, 1:])[small])
    back = rotation.to_rotation_vector(q)
    if angle == math.pi:  # a half turn about n is one about -n: either sign is right
        back *= numpy.sign(numpy.sum(back * phi, axis=1, keepdims=True))
    # Near pi the angle comes from a cosine-sized scalar part: eps / (pi - angle) relative.
    tolerance = 4 * EPS * max(1.0, angle) + (2 * EPS if angle > 3 else 0.0)
    numpy.testing.assert_allclose(back, phi, rtol=4 * EPS, atol=tolerance)


def test_rotation_vector_of_a_turn_beyond_pi_is_the_short_way_round():
    """A turn by pi + 0.5 about n is the turn by pi - 0.5 about -n; q and -q agree."""
    axis = numpy.array([0.6, 0.0, 0.8])
    q = rotation.from_rotation_vector((math.pi + 0.5) * axis)
    numpy.testing.assert_allclose(rotation.to_rotation_vector(q), -(math.pi - 0.5) * axis,
                                  rtol=0, atol=1e-15)
    numpy.testing.assert_allclose(rotation.to_rotation_vector(-q),
                                  rotation.to_rotation_vector(q), rtol=0, atol=0)


def test_zero_rotation_vector_is_identity_and_back():
    """The zero vector maps to (1, 0, 0, 0) exactly and back to zero."""
    q = rotation.from_rotation_vector(numpy.zeros((2, 3)))
    numpy.testing.assert_array_equal(q, [rotation.IDENTITY, rotation.IDENTITY])
    numpy.testing.assert_array_equal(rotation.to_rotation_vector(q), numpy.zeros((2, 3)))


def test_angle_between():
    """The angle from a to a o exp(phi / 2) is |phi|, for any a."""
    rng = numpy.random.default_rng(305)
    a = random_unit_quaternions(rng, 30)
    phi = rng.normal(size=(30, 3))
    phi *= rng.uniform(1e-8, 3.0, (30, 1)) / numpy.linalg.norm(phi, axis=1, keepdims=True)
    b = rotation.multiply(a, rotation.from_rotation_vector(phi))
    numpy.testing.assert_allclose(rotation.angle_between(a, b), numpy.linalg.norm(phi, axis=1),
                                  rtol=1e-7, atol=1e-14)


def test_ros_order_round_trip():
    """to_xyzw puts w last, from_xyzw puts it first, over leading axes, exactly."""
    rng = numpy.random.default_rng(306)
    q = rng.normal(size=(3, 2, 4))
    xyzw = rotation.to_xyzw(q)
    numpy.testing.assert_array_equal(xyzw[..., 3], q[..., 0])
    numpy.testing.assert_array_equal(xyzw[..., :3], q[..., 1:])
    numpy.testing.assert_array_equal(rotation.from_xyzw(xyzw), q)
    assert rotation.to_xyzw([1.0, 2.0, 3.0, 4.0]).tolist() == [2.0, 3.0, 4.0, 1.0]
    assert rotation.from_xyzw([2.0, 3.0, 4.0, 1.0]).tolist() == [1.0, 2.0, 3.0, 4.0]
