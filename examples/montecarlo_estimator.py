"""
A user's estimator for ``quat_ref montecarlo``: the array interface of docs/montecarlo.md.

``make_estimator(setup)`` is called once per run and returns ``step``, which is called with
consecutive blocks of ticks, in order, and returns one attitude (and covariance) per tick.
This one integrates the measured increments with the exact exponential of each
(``q_n = q_(n-1) o exp(dtheta_n / 2)``) and claims the covariance of an angle random walk of
the gyro's noise density: ``P(t) = N**2 t I`` about the reference axes. With only white gyro
noise that claim is true, so the NEES averages 3; the other error terms of a preset make it
overconfident. ``failing_estimator`` fails on purpose (the tests use it).
"""

from typing import Any, Callable, Dict, Optional, Tuple

import numpy

from quat_ref_node.core.algebra.rotation import from_rotation_vector, multiply, normalize
from quat_ref_node.core.estimators.attitude import cumulative_product


def make_estimator(setup: Dict[str, Any]) -> Callable[..., Tuple[numpy.ndarray, numpy.ndarray]]:
    """
    Return the step function of one run.

    :param setup: the run's setup: ``initial_attitude`` (4,), ``dt`` (s), ``dt_ns``,
        ``gyro_noise_density`` (3,), ``options`` (``noise_density`` overrides the grade's).
    """
    attitude = numpy.array(setup['initial_attitude'], dtype=float)
    density = numpy.asarray(setup['options'].get('noise_density',
                                                 setup['gyro_noise_density']), dtype=float)
    # The larger axis: a covariance that is a multiple of the identity stays one in any frame.
    variance_rate = float(numpy.max(density)) ** 2
    t0_ns = [None]

    def step(stamps_ns: numpy.ndarray, dtheta: numpy.ndarray, dv: Optional[numpy.ndarray],
             mag: Optional[numpy.ndarray]) -> Tuple[numpy.ndarray, numpy.ndarray]:
        nonlocal attitude
        if t0_ns[0] is None:
            t0_ns[0] = int(stamps_ns[0]) - setup['dt_ns']  # the stamp of tick 0
        quaternions = normalize(multiply(attitude,
                                         cumulative_product(from_rotation_vector(dtheta))))
        attitude = quaternions[-1]
        elapsed = (stamps_ns - t0_ns[0]) / 1e9
        covariances = (variance_rate * elapsed)[:, None, None] * numpy.eye(3)
        return quaternions, covariances

    return step


def failing_estimator(setup: Dict[str, Any]) -> Callable[..., numpy.ndarray]:
    """
    Return a step function that fails at the seed's block given by ``options.fail_seed``.

    :param setup: the run's setup.
    """
    inner = make_estimator(setup)

    def step(stamps_ns: numpy.ndarray, dtheta: numpy.ndarray, dv: Optional[numpy.ndarray],
             mag: Optional[numpy.ndarray]) -> numpy.ndarray:
        if setup['seed'] == setup['options'].get('fail_seed', setup['seed']):
            raise RuntimeError(f'this estimator fails on seed {setup["seed"]}')
        return inner(stamps_ns, dtheta, dv, mag)[0]

    return step
