"""
Datasheet figures in the IMU error model's SI units: standard gravity and the conversions.

A datasheet quotes noise, bias and drift in °/s, °/h, °/√h, µg, ppm, µT or mgauss; the error
terms (:mod:`.error_terms`) are SI densities and rates. Each helper converts one such figure;
:mod:`.error_model` re-exports them. A g is standard gravity, the motion's default g.
"""

import math

from ..motion.models import STANDARD_GRAVITY
#: The IEEE 952 bias-instability coefficient B = F / sqrt(2 ln 2 / pi) of a flicker floor F.
FLICKER_FLOOR_FACTOR = math.sqrt(2.0 * math.log(2.0) / math.pi)


def deg_per_second(value: float) -> float:
    """
    Return °/s (or °/s/√Hz) as rad/s (rad/s/√Hz).

    :param value: the datasheet figure.
    """
    return value * math.pi / 180.0


def deg_per_hour(value: float) -> float:
    """
    Return °/h as rad/s (a bias instability or bias).

    :param value: the datasheet figure.
    """
    return value * math.pi / 648000.0


def angle_random_walk(deg_per_root_hour: float) -> float:
    """
    Return an angle random walk in °/√h as the noise density in rad/s/√Hz.

    :param deg_per_root_hour: the datasheet figure.
    """
    return deg_per_root_hour * math.pi / 180.0 / 60.0


def velocity_random_walk(m_per_s_per_root_hour: float) -> float:
    """
    Return a velocity random walk in m/s/√h as the noise density in m/s²/√Hz.

    :param m_per_s_per_root_hour: the datasheet figure.
    """
    return m_per_s_per_root_hour / 60.0


def rate_random_walk(deg_per_hour_per_root_hour: float) -> float:
    """
    Return a rate random walk in °/h/√h as K in rad/s²/√Hz.

    :param deg_per_hour_per_root_hour: the datasheet figure.
    """
    return deg_per_hour_per_root_hour * math.pi / 180.0 / 3600.0 / 60.0


def micro_g(value: float) -> float:
    """
    Return µg (or µg/√Hz) as m/s² (m/s²/√Hz).

    :param value: the datasheet figure.
    """
    return value * 1.0e-6 * STANDARD_GRAVITY


def ppm(value: float) -> float:
    """
    Return parts per million as a dimensionless factor.

    :param value: the datasheet figure.
    """
    return value * 1.0e-6


def micro_tesla(value: float) -> float:
    """
    Return µT (or µT/√Hz) as T (T/√Hz).

    :param value: the datasheet figure.
    """
    return value * 1.0e-6


def milligauss(value: float) -> float:
    """
    Return mgauss as T (1 gauss = 1e-4 T).

    :param value: the datasheet figure.
    """
    return value * 1.0e-7


def noise_density_of_rms(rms: float, rate: float) -> float:
    """
    Return the white noise density N of a datasheet RMS noise at a data rate: N = rms / √rate.

    The tick mean of white noise of density N over Δt = 1 / rate has the variance N² / Δt.

    :param rms: the RMS noise of one sample (T, or any unit).
    :param rate: the data rate at which it is quoted, Hz.
    """
    return rms / math.sqrt(rate)


def ieee_bias_instability(floor: float) -> float:
    """
    Return the IEEE 952 flicker coefficient B of an Allan-deviation floor F: B = F / 0.6643.

    :param floor: the flat minimum of the Allan deviation, F.
    """
    return floor / FLICKER_FLOOR_FACTOR
