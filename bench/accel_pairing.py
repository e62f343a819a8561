"""
Which attitude the accelerometer value of a tick belongs to (docs/model.md §9).

The ``linear_acceleration`` of tick n is the exact mean specific force over
[t_(n-1), t_n], stamped t_n: to second order it is the force at the tick's midpoint, half a
tick from either end. Two measurements, on the presets:

1. Pairing: the RMS angle between the published force's direction and the true "up" in the
   body (the tilt an accelerometer-only levelling would make), with the truth at the tick
   start, at the stamp (tick end) and at the midpoint, and the mean of ticks n and n+1 with
   the truth at t_n, the boundary they share.
2. A Mahony filter (proportional gain only) fed with the exact rates of ``imu/data_raw``: it
   corrects the attitude it holds, that of t_(n-1), with the force of tick n, as Madgwick and
   Mahony filters do. RMS tilt of its estimate against the truth, fed with the force as
   published, with the mean of the last two ticks (the force at t_(n-1)), and with the force
   of tick n paired with the attitude propagated to the tick's midpoint. Gain 0 is the
   gyro-only floor of the same propagation.

Run: .venv/bin/python bench/accel_pairing.py [--gain KP]
"""

import argparse
import math
import os
from typing import List, Sequence, Tuple

import numpy
from quat_ref_node.core.algebra.rotation import from_rotation_vector, multiply, to_matrix
from quat_ref_node.core.motion.models import STANDARD_GRAVITY
from quat_ref_node.parameters import GyroConfig, read_params_file, resolve
from tables import table

CONFIG = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config')
PRESETS = ('quat_ref.yaml', 'precession.yaml', 'coning.yaml')
#: At most this many ticks per preset (the presets' own durations are shorter or equal).
MAX_TICKS = 10_000


def load(name: str) -> GyroConfig:
    """
    Return a preset's configuration, with gravity on.

    :param name: the file name under config/.
    """
    return resolve({**read_params_file(os.path.join(CONFIG, name)).values,
                    'gravity': STANDARD_GRAVITY})


def up_in_body(quaternions: numpy.ndarray) -> numpy.ndarray:
    """
    Return the reference z axis in body coordinates, C^T (0, 0, 1), per attitude.

    :param quaternions: scalar-first body-to-reference quaternions, shape (N, 4).
    """
    return to_matrix(quaternions)[:, 2, :]


def tilt_rms(forces: numpy.ndarray, ups: numpy.ndarray) -> float:
    """
    Return the RMS angle between force directions and "up" vectors, rad.

    :param forces: specific forces, shape (N, 3).
    :param ups: unit vectors, shape (N, 3).
    """
    directions = forces / numpy.linalg.norm(forces, axis=1)[:, None]
    # atan2 of the cross and dot products: accurate for the small angles measured here.
    angles = numpy.arctan2(numpy.linalg.norm(numpy.cross(directions, ups), axis=1),
                           numpy.sum(directions * ups, axis=1))
    return float(numpy.sqrt(numpy.mean(angles ** 2)))


def pairing_row(name: str) -> Tuple[str, ...]:
    """
    Return a preset's pairing errors as table cells.

    :param name: the file name under config/.
    """
    config = load(name)
    model, dt_ns = config.model, config.dt_ns
    count = min(config.duration_ticks or MAX_TICKS, MAX_TICKS)
    forces = model.mean_specific_force(1, count + 1, dt_ns, STANDARD_GRAVITY)  # ticks 1 .. count+1
    start = up_in_body(model.quaternion_at_ticks(0, count, dt_ns))
    end = up_in_body(model.quaternion_at_ticks(1, count, dt_ns))
    middle = up_in_body(model.quaternion((numpy.arange(1, count + 1) - 0.5) * dt_ns * 1e-9))
    neighbours = 0.5 * (forces[:count] + forces[1:])
    published = forces[:count]
    return (f'{name} ({count} ticks of {dt_ns / 1e6:g} ms)',
            *(f'{value:.3g}' for value in (
                tilt_rms(published, start), tilt_rms(published, end),
                tilt_rms(published, middle), tilt_rms(neighbours, end))))


def mahony_tilt_rms(config: GyroConfig, gain: float, feed: str) -> float:
    """
    Return the RMS tilt error of a proportional Mahony filter on the exact rates, rad.

    :param config: the motion and tick.
    :param gain: the proportional gain Kp, rad/s per unit of the cross product.
    :param feed: ``published``, ``last_two`` (mean of ticks n-1 and n) or ``midpoint``.
    """
    model, dt_ns = config.model, config.dt_ns
    dt = dt_ns * 1e-9
    count = min(config.duration_ticks or MAX_TICKS, MAX_TICKS)
    increments = model.increments(1, count, dt_ns)
    forces = model.mean_specific_force(1, count, dt_ns, STANDARD_GRAVITY)
    truth_ups = up_in_body(model.quaternion_at_ticks(1, count, dt_ns))
    estimate = model.quaternion_at_ticks(0, 1, dt_ns)[0]  # starts at the truth
    half_turns = from_rotation_vector(0.5 * increments)
    squares: List[float] = []
    for n in range(count):
        force = forces[n]
        held = estimate
        if feed == 'last_two' and n > 0:
            force = 0.5 * (forces[n - 1] + forces[n])
        elif feed == 'midpoint':
            held = multiply(estimate, half_turns[n])
        direction = force / math.sqrt(force @ force)
        correction = gain * numpy.cross(direction, to_matrix(held)[2])
        estimate = multiply(estimate, from_rotation_vector(increments[n] + correction * dt))
        estimate = estimate / math.sqrt(estimate @ estimate)
        up = to_matrix(estimate)[2]
        squares.append(math.atan2(numpy.linalg.norm(numpy.cross(up, truth_ups[n])),
                                  up @ truth_ups[n]) ** 2)
    return math.sqrt(sum(squares) / count)


def main(argv: Sequence[str] = None) -> None:
    """
    Print both tables.

    :param argv: the command line (default: ``sys.argv[1:]``).
    """
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--gain', type=float, default=1.0, help='Mahony Kp (default: 1.0)')
    args = parser.parse_args(argv)
    print('1. RMS angle between the force of tick n and the true up, rad')
    print(table([('preset', 'tick start', 'stamp (end)', 'midpoint', 'mean n, n+1 at t_n')]
                + [pairing_row(name) for name in PRESETS]))
    config = load('precession.yaml')
    print(f'\n2. Mahony filter (Kp = {args.gain:g}) on precession.yaml, exact rates: RMS tilt '
          'error, rad')
    rows = [('force fed', 'tilt RMS')]
    rows.append(('none (Kp = 0, gyro only)', f'{mahony_tilt_rms(config, 0.0, "published"):.3g}'))
    for feed, label in (('published', 'tick n as published, with the attitude at t_(n-1)'),
                        ('last_two', 'mean of ticks n-1 and n, with the attitude at t_(n-1)'),
                        ('midpoint', 'tick n, with the attitude at the tick midpoint')):
        rows.append((label, f'{mahony_tilt_rms(config, args.gain, feed):.3g}'))
    print(table(rows))


if __name__ == '__main__':
    main()
