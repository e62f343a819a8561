"""
Quaternion conventions and vectorized quaternion operations.

Conventions, fixed once for the whole package:

* A quaternion is stored scalar first, ``q = (q0, q1, q2, q3)``, as a numpy array whose last
  axis has length 4; every function here broadcasts over the leading axes.
* The product is Hamilton's: ``(a0, a) * (b0, b) = (a0 b0 - a.b, a0 b + b0 a + a x b)``.
* The attitude quaternion rotates body to reference: ``v_ref = q * v_body * conj(q)``.
* Angular rates are body-frame rates: ``dq/dt = q * (0, omega) / 2``.
* ROS messages use ``(x, y, z, w)``; :func:`to_xyzw` and :func:`from_xyzw` are the only place
  where that order appears.
"""

import numpy
from numpy.typing import ArrayLike, NDArray

Array = NDArray[numpy.float64]

IDENTITY = numpy.array([1.0, 0.0, 0.0, 0.0])


def multiply(a: ArrayLike, b: ArrayLike) -> Array:
    """
    Return the Hamilton product ``a * b``.

    :param a: quaternions, shape (..., 4), scalar first.
    :param b: quaternions, shape (..., 4), scalar first.
    :returns: the products, broadcast shape (..., 4).
    """
    a = numpy.asarray(a, dtype=float)
    b = numpy.asarray(b, dtype=float)
    a0, a1, a2, a3 = numpy.moveaxis(a, -1, 0)
    b0, b1, b2, b3 = numpy.moveaxis(b, -1, 0)
    # Grouped as a0 b + b0 a + a x b, so that conj(q) * q has an exactly zero vector part.
    return numpy.stack([
        a0 * b0 - (a1 * b1 + a2 * b2 + a3 * b3),
        (a0 * b1 + a1 * b0) + (a2 * b3 - a3 * b2),
        (a0 * b2 + a2 * b0) + (a3 * b1 - a1 * b3),
        (a0 * b3 + a3 * b0) + (a1 * b2 - a2 * b1),
    ], axis=-1)


def conjugate(q: ArrayLike) -> Array:
    """
    Return the conjugate ``(q0, -q1, -q2, -q3)``.

    :param q: quaternions, shape (..., 4).
    :returns: the conjugates, same shape.
    """
    q = numpy.array(q, dtype=float)
    q[..., 1:] *= -1.0
    return q


def normalize(q: ArrayLike) -> Array:
    """
    Return ``q`` scaled to unit norm.

    :param q: quaternions, shape (..., 4), none of them zero.
    :returns: unit quaternions, same shape.
    """
    q = numpy.asarray(q, dtype=float)
    return q / numpy.linalg.norm(q, axis=-1, keepdims=True)


def to_matrix(q: ArrayLike) -> Array:
    """
    Return the rotation matrix C with ``v_ref = C @ v_body``.

    :param q: unit quaternions, shape (..., 4).
    :returns: matrices, shape (..., 3, 3).
    """
    q0, q1, q2, q3 = numpy.moveaxis(numpy.asarray(q, dtype=float), -1, 0)
    return numpy.stack([
        numpy.stack([1 - 2 * (q2 * q2 + q3 * q3), 2 * (q1 * q2 - q0 * q3),
                     2 * (q1 * q3 + q0 * q2)], axis=-1),
        numpy.stack([2 * (q1 * q2 + q0 * q3), 1 - 2 * (q1 * q1 + q3 * q3),
                     2 * (q2 * q3 - q0 * q1)], axis=-1),
        numpy.stack([2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1),
                     1 - 2 * (q1 * q1 + q2 * q2)], axis=-1),
    ], axis=-2)


def rotate(q: ArrayLike, v: ArrayLike) -> Array:
    """
    Return ``q * (0, v) * conj(q)``: body vectors expressed in the reference frame.

    :param q: unit quaternions, shape (..., 4).
    :param v: vectors, shape (..., 3).
    :returns: rotated vectors, broadcast shape (..., 3).
    """
    v = numpy.asarray(v, dtype=float)
    pure = numpy.concatenate([numpy.zeros(v.shape[:-1] + (1,)), v], axis=-1)
    return multiply(multiply(q, pure), conjugate(q))[..., 1:]


def from_rotation_vector(phi: ArrayLike) -> Array:
    """
    Return ``exp(phi / 2)``: the unit quaternion of a rotation by ``|phi|`` about ``phi``.

    Exact for every angle; uses a series near zero so small vectors lose no digits.

    :param phi: rotation vectors, shape (..., 3), rad.
    :returns: unit quaternions, shape (..., 4).
    """
    phi = numpy.asarray(phi, dtype=float)
    angle = numpy.linalg.norm(phi, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(x)/x with its Taylor series below 1e-4, where the direct quotient loses digits.
    small = half < 1e-4
    safe = numpy.where(small, 1.0, half)
    sinc_half = numpy.where(small, 1.0 - half * half / 6.0, numpy.sin(safe) / safe)
    return numpy.concatenate([numpy.cos(half), 0.5 * sinc_half * phi], axis=-1)


def to_rotation_vector(q: ArrayLike) -> Array:
    """
    Return the rotation vector of ``q`` (inverse of :func:`from_rotation_vector`).

    ``q`` and ``-q`` give the same vector, with angle in [0, pi]. The result does not depend on
    the norm of ``q``: both branches are ratios of its components.

    :param q: nonzero quaternions, shape (..., 4), usually unit.
    :returns: rotation vectors, shape (..., 3), rad.
    """
    q = numpy.asarray(q, dtype=float)
    q = numpy.where(q[..., :1] < 0.0, -q, q)
    vector_norm = numpy.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * numpy.arctan2(vector_norm, q[..., :1])
    small = vector_norm < 1e-12
    scale = numpy.where(small, 2.0 / numpy.where(small, q[..., :1], 1.0),
                        angle / numpy.where(small, 1.0, vector_norm))
    return scale * q[..., 1:]


def angle_between(a: ArrayLike, b: ArrayLike) -> NDArray[numpy.float64]:
    """
    Return the angle of the rotation taking ``a`` to ``b`` (rad, in [0, pi]).

    :param a: unit quaternions, shape (..., 4).
    :param b: unit quaternions, shape (..., 4).
    :returns: angles, broadcast shape (...).
    """
    return numpy.linalg.norm(to_rotation_vector(multiply(conjugate(a), b)), axis=-1)


def to_xyzw(q: ArrayLike) -> Array:
    """
    Reorder scalar-first quaternions into ROS order ``(x, y, z, w)``.

    :param q: quaternions, shape (..., 4), scalar first.
    :returns: the same quaternions in ROS order.
    """
    return numpy.roll(numpy.asarray(q, dtype=float), -1, axis=-1)


def from_xyzw(q: ArrayLike) -> Array:
    """
    Reorder ROS ``(x, y, z, w)`` quaternions into scalar-first order.

    :param q: quaternions, shape (..., 4), ROS order.
    :returns: the same quaternions, scalar first.
    """
    return numpy.roll(numpy.asarray(q, dtype=float), 1, axis=-1)


def from_roll_pitch_yaw(roll: float, pitch: float, yaw: float) -> Array:
    """
    Return the quaternion of fixed-axis roll, pitch, yaw, as ROS / tf2 ``setRPY`` builds it.

    The rotation is about the fixed x axis by ``roll``, then about the fixed y axis by
    ``pitch``, then about the fixed z axis by ``yaw``: ``q = q_z(yaw) * q_y(pitch) *
    q_x(roll)``, so ``C = R_z(yaw) R_y(pitch) R_x(roll)``. A URDF joint's ``rpy`` and
    ``static_transform_publisher``'s roll, pitch, yaw give the child frame's orientation in
    its parent this way.

    :param roll: about x, rad.
    :param pitch: about y, rad.
    :param yaw: about z, rad.
    :returns: the unit quaternion, scalar first (the components setRPY gives, reordered).
    """
    half = 0.5 * numpy.array([roll, pitch, yaw], dtype=float)
    cr, cp, cy = numpy.cos(half)
    sr, sp, sy = numpy.sin(half)
    return numpy.array([cr * cp * cy + sr * sp * sy,
                        sr * cp * cy - cr * sp * sy,
                        cr * sp * cy + sr * cp * sy,
                        cr * cp * sy - sr * sp * cy])
