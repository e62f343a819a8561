"""
A user's estimator that reads the whole IMU: gyro, accelerometer and magnetometer.

For ``quat_ref montecarlo`` on a navigation-grade motion (examples/navigation_campaign.yaml):
an explicit complementary filter (Mahony, Hamel and Pflimlin, 2008). Each tick it turns the
measured increment ``dtheta`` into an attitude update, corrected by how far the measured
directions of gravity (the velocity increment ``dv``, pointing up at rest) and of the magnetic
field (``mag``) are from where the current estimate expects them in the IMU frame. The
reference field comes from the run's ``setup['navigation']`` (the motion's description), so
the filter is told what a user would read off a geomagnetic model. It ignores the Earth rate
and the vehicle's own acceleration, as such filters do: both show in its errors.
"""

import math
from typing import Any, Callable, Dict, Optional

import numpy

from quat_ref_node.core.algebra.rotation import (conjugate, from_rotation_vector, multiply,
                                                 normalize, rotate)

#: Correction gains, rad/s per unit of direction error: gravity (tilt) and field (heading).
GRAVITY_GAIN = 0.5
FIELD_GAIN = 0.5
UP = numpy.array([0.0, 0.0, 1.0])


def reference_field(settings: Dict[str, Any]) -> numpy.ndarray:
    """
    Return the unit field direction in the reference frame (ENU) of a motion's field.

    :param settings: ``magnetic_field`` of the motion: intensity, declination, inclination.
    """
    declination, inclination = settings['declination'], settings['inclination']
    return numpy.array([math.cos(inclination) * math.sin(declination),
                        math.cos(inclination) * math.cos(declination), -math.sin(inclination)])


def unit(vectors: numpy.ndarray) -> numpy.ndarray:
    """
    Return each row scaled to length 1.

    :param vectors: (N, 3).
    """
    return vectors / numpy.linalg.norm(vectors, axis=1, keepdims=True)


def make_estimator(setup: Dict[str, Any]) -> Callable[..., numpy.ndarray]:
    """
    Return the step function of one run.

    :param setup: the run's setup (docs/montecarlo.md); ``options`` may set
        ``gravity_gain`` and ``field_gain``.
    :raises ValueError: if the motion has no magnetometer.
    """
    navigation = setup['navigation']
    if navigation is None or 'magnetic_field' not in navigation:
        raise ValueError('this estimator needs a navigation-grade motion with magnetometer')
    field = reference_field(navigation['magnetic_field'])
    gains = (float(setup['options'].get('gravity_gain', GRAVITY_GAIN)),
             float(setup['options'].get('field_gain', FIELD_GAIN)))
    dt = setup['dt']
    attitude = numpy.array(setup['initial_attitude'], dtype=float)

    def step(stamps_ns: numpy.ndarray, dtheta: numpy.ndarray, dv: Optional[numpy.ndarray],
             mag: Optional[numpy.ndarray]) -> numpy.ndarray:
        nonlocal attitude
        measured_up, measured_field = unit(dv), unit(mag)
        estimates = numpy.empty((len(dtheta), 4))
        for index in range(len(dtheta)):
            # Where the estimate expects the two directions, in the IMU frame.
            inverse = conjugate(attitude)
            expected_up = rotate(inverse, UP)
            expected_field = rotate(inverse, field)
            correction = (gains[0] * numpy.cross(measured_up[index], expected_up)
                          + gains[1] * numpy.cross(measured_field[index], expected_field))
            attitude = normalize(multiply(attitude, from_rotation_vector(
                dtheta[index] + correction * dt)))
            estimates[index] = attitude
        return estimates

    return step
