"""
Attitude error of an estimate against exact truth: the error rotation, tilt and yaw, alignment.

Conventions are those of :mod:`quat_ref_node.core.algebra.rotation` (scalar first, body to
reference).

The error of an estimate ``e`` against truth ``t`` is the rotation ``conj(t) * e``: the rotation
from the true body frame to the estimated one, expressed in the body frame. Its rotation vector
(rad) is the error vector; its norm the error angle (:func:`attitude_error`). The same rotation
expressed in the reference frame, ``e * conj(t)``, splits into tilt and yaw
(:func:`tilt_and_yaw`); docs/model.md §14 defines both. An estimate whose reference frame is
offset from the truth's is aligned first (:data:`ALIGNMENTS`, :func:`alignment_offset`).
"""

import math
from typing import Tuple

import numpy
from numpy.typing import ArrayLike, NDArray

from ..algebra.rotation import conjugate, IDENTITY, multiply, to_rotation_vector
from ..errors import ParameterError

Array = NDArray[numpy.float64]

#: none: compare as is; initial: remove the first sample's constant offset (in the reference
#: frame); yaw: remove only the heading (reference z) part of that offset.
ALIGNMENTS = ('none', 'initial', 'yaw')

#: Quaternions shorter than this cannot be normalized meaningfully.
MIN_NORM = 1e-6


def attitude_error(truth: ArrayLike, estimate: ArrayLike) -> Array:
    """
    Return the body-frame error rotation vector of ``conj(truth) o estimate``, rad.

    :param truth: true attitudes, (..., 4), unit.
    :param estimate: estimated attitudes, (..., 4), any nonzero norm (the norm is ignored).
    :returns: error rotation vectors, (..., 3); their norms are the error angles.
    """
    # No normalization: the rotation vector is a ratio of components, so the norm drops out
    # anyway, and an estimate equal to the truth gives exactly zero.
    return to_rotation_vector(multiply(conjugate(truth), estimate))


def tilt_and_yaw(truth: ArrayLike, estimate: ArrayLike) -> Tuple[Array, Array]:
    """
    Return the tilt and yaw errors of ``estimate`` against ``truth``, rad (docs/model.md §14).

    The error rotation in the reference frame, ``estimate * conj(truth)``, is split by
    swing-twist about reference z. The yaw error is the twist: the signed heading error about
    reference z, in (-pi, pi]. The tilt error is the swing angle, in [0, pi]: the angle between
    the true and the estimated direction of reference z (gravity) seen in the body, the part
    of the error an accelerometer observes. A heading offset of the estimate's reference frame
    adds to the yaw and leaves the tilt unchanged.

    :param truth: true attitudes, (..., 4), unit.
    :param estimate: estimated attitudes, (..., 4), any nonzero norm (the norm is ignored).
    :returns: ``(tilt, yaw)``, each of shape (...); the yaw is 0 where the tilt is pi (the
        heading is then undefined).
    """
    w, x, y, z = numpy.moveaxis(multiply(estimate, conjugate(truth)), -1, 0)
    # Ratios of components: the norm drops out, and q and -q give the same tilt.
    tilt = 2.0 * numpy.arctan2(numpy.hypot(x, y), numpy.hypot(w, z))
    yaw = 2.0 * numpy.arctan2(z, w)
    # -q doubles to an angle 2 pi away: wrap into (-pi, pi].
    yaw = numpy.where(yaw > math.pi, yaw - 2.0 * math.pi, yaw)
    yaw = numpy.where(yaw <= -math.pi, yaw + 2.0 * math.pi, yaw)
    return tilt, yaw


def heading_part(q: ArrayLike) -> Array:
    """
    Return the twist of ``q`` about the reference z axis (swing-twist decomposition).

    ``q = twist * swing`` with ``twist`` a rotation about z and ``swing`` about a horizontal
    axis; for a rotation that is nearly a pure heading change, ``twist`` is that change.

    :param q: a unit quaternion, shape (4,).
    :returns: the twist, shape (4,); the identity when q turns z upside down (no heading).
    """
    w, _, _, z = numpy.asarray(q, dtype=float)
    norm = math.hypot(w, z)
    if norm < MIN_NORM:
        return IDENTITY.copy()
    return numpy.array([w / norm, 0.0, 0.0, z / norm])


def alignment_offset(align: str, truth: ArrayLike, estimate: ArrayLike) -> Array:
    """
    Return the reference-frame offset ``R`` to remove: the aligned estimate is ``conj(R) * e``.

    :param align: one of :data:`ALIGNMENTS`.
    :param truth: the first sample's true attitude, shape (4,).
    :param estimate: the first sample's estimate, shape (4,).
    """
    if align == 'none':
        return IDENTITY.copy()
    offset = multiply(estimate, conjugate(truth))
    if align == 'initial':
        return offset
    if align == 'yaw':
        return heading_part(offset)
    raise ParameterError('align', align, 'one of ' + ', '.join(ALIGNMENTS))
