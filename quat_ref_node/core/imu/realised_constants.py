"""
The constants one seed draws for each sensor: calibration errors and initial process states.

:func:`realise` draws, each from its own calibration stream (:mod:`.draws`), the scale factors,
misalignment, g-sensitivity and turn-on bias of an inertial sensor or the soft iron and turn-on
hard iron of the magnetometer, and the initial state of every Gauss-Markov and bias-instability
process; they are published with the model's description, so errors regenerate offline.
"""

from dataclasses import dataclass
from typing import Dict, Tuple, Union

import numpy
from numpy.typing import NDArray

from .draws import normals, stream_number, tick_normals
from .error_terms import Matrix, SensorTerms, Vector, ZERO_MATRIX
from .sensor_specs import MagSpec

Array = NDArray[numpy.float64]


@dataclass(frozen=True)
class RealisedSensor:
    """
    The constants one seed draws for one sensor (published, so errors regenerate offline).

    :param scale_factor: s = scale_factor + scale_factor_sigma z.
    :param misalignment: M = misalignment + misalignment_sigma Z (zero diagonal), rad.
    :param transfer: T = I + diag(s) + M (rounded; the model applies u + s u + M u).
    :param g_sensitivity: G (gyro; zero for the accelerometer).
    :param turn_on_bias: the drawn turn-on bias, turn_on_bias_sigma z (added to ``bias``).
    :param markov_initial: beta_0 of each Gauss-Markov process, drawn stationary.
    :param bias_instability_initial: beta_0 of each bias-instability process.
    """

    scale_factor: Vector
    misalignment: Matrix
    transfer: Matrix
    g_sensitivity: Matrix
    turn_on_bias: Vector
    markov_initial: Tuple[Vector, ...]
    bias_instability_initial: Tuple[Vector, ...]


@dataclass(frozen=True)
class RealisedMag:
    """
    The constants one seed draws for the magnetometer (published with the description).

    :param soft_iron: S = soft_iron + soft_iron_sigma Z (elementwise, row by row).
    :param hard_iron_turn_on: the drawn turn-on offset, hard_iron_sigma z (added to
        ``hard_iron``), T.
    :param markov_initial: beta_0 of each Gauss-Markov drift, drawn stationary.
    :param bias_instability_initial: beta_0 of each bias-instability process.
    """

    soft_iron: Matrix
    hard_iron_turn_on: Vector
    markov_initial: Tuple[Vector, ...]
    bias_instability_initial: Tuple[Vector, ...]


#: The constants of one sensor: an inertial sensor's or the magnetometer's.
Realised = Union[RealisedSensor, RealisedMag]


def _calibration_normals(seed: int, sensor: str, term: str, count: int) -> Array:
    return normals(seed, stream_number(sensor, term), 0, count)


def _initial_state(seed: int, sensor: str, term: str, index: int, sigma: Vector) -> Vector:
    z = tick_normals(seed, stream_number(sensor, term, index), 0, 1, 6)[0, :3]
    return tuple(float(s * value) for s, value in zip(sigma, z))


_OFF_DIAGONAL_ELEMENTS = ((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1))


def _drawn_matrix(seed: int, sensor: str, term: str, mean: Matrix, sigma: Matrix) -> Matrix:
    z = _calibration_normals(seed, sensor, term, 9).reshape(3, 3)
    return tuple(tuple(float(m + s * value) for m, s, value in zip(mean[i], sigma[i], z[i]))
                 for i in range(3))


def _initial_states(spec: SensorTerms, seed: int) -> Dict[str, Tuple[Vector, ...]]:
    sensor = spec.sensor
    return {'markov_initial': tuple(_initial_state(seed, sensor, 'markov', j, process.sigma)
                                    for j, process in enumerate(spec.markov)),
            'bias_instability_initial': tuple(
                _initial_state(seed, sensor, 'bias_instability', k, process.sigma)
                for k, process in enumerate(spec.flicker_processes()))}


def realise(spec: SensorTerms, seed: int) -> Realised:
    """
    Return the constants that ``seed`` draws for a sensor (each from its own stream).

    :param spec: the sensor's terms (``spec.sensor`` names the sensor).
    :param seed: the seed.
    """
    sensor = spec.sensor
    if isinstance(spec, MagSpec):
        z = _calibration_normals(seed, sensor, 'hard_iron', 3)
        return RealisedMag(
            soft_iron=_drawn_matrix(seed, sensor, 'soft_iron', spec.soft_iron,
                                    spec.soft_iron_sigma),
            hard_iron_turn_on=tuple(float(sigma * value)
                                    for sigma, value in zip(spec.hard_iron_sigma, z)),
            **_initial_states(spec, seed))
    z = _calibration_normals(seed, sensor, 'scale_factor', 3)
    scale = tuple(float(s + sigma * value)
                  for s, sigma, value in zip(spec.scale_factor, spec.scale_factor_sigma, z))
    z = _calibration_normals(seed, sensor, 'misalignment', len(_OFF_DIAGONAL_ELEMENTS))
    misalignment = [list(row) for row in spec.misalignment]
    for (i, j), value in zip(_OFF_DIAGONAL_ELEMENTS, z):
        misalignment[i][j] = float(misalignment[i][j] + spec.misalignment_sigma[i][j] * value)
    transfer = tuple(tuple((1.0 + scale[i] if i == j else 0.0) + misalignment[i][j]
                           for j in range(3)) for i in range(3))
    g_sensitivity = ZERO_MATRIX
    if sensor == 'gyro':
        g_sensitivity = _drawn_matrix(seed, sensor, 'g_sensitivity', spec.g_sensitivity,
                                      spec.g_sensitivity_sigma)
    z = _calibration_normals(seed, sensor, 'turn_on_bias', 3)
    turn_on = tuple(float(sigma * value) for sigma, value in zip(spec.turn_on_bias_sigma, z))
    return RealisedSensor(
        scale_factor=scale, misalignment=tuple(tuple(row) for row in misalignment),
        transfer=transfer, g_sensitivity=g_sensitivity, turn_on_bias=turn_on,
        **_initial_states(spec, seed))
