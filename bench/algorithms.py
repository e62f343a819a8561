"""
Speed of the attitude algorithms: updates per second for 1e6 updates each.

Prints, per algorithm, the time to propagate 1e6 updates from precomputed input (the
algorithm alone), and the time of the whole bench for 1e6 updates (exact increments, truth,
error statistics: what ``quat_ref bench`` does); then the ratio of the vectorized rotvec1 to a
naive per-update Python loop over the same increments, measured in the same run.

Run: .venv/bin/python bench/algorithms.py
"""

import time

from quat_ref_node.core.algebra.rotation import from_rotation_vector, multiply
from quat_ref_node.core.algebra.timebase import Timebase
from quat_ref_node.core.estimators.attitude import ALGORITHMS, evaluate, Propagator, RATES
from quat_ref_node.core.motion.models import ThreeFrequencyModel
from quat_ref_node.core.motion.ticks import DEFAULT_BLOCK

UPDATES = 1_000_000
NAIVE_UPDATES = 20_000
DT_NS = 1_000_000  # 1 kHz
MODEL = ThreeFrequencyModel(k1=0.015, k2=0.025, k3=0.03)


def propagate_seconds(name: str) -> float:
    """Return the time to feed UPDATES updates of precomputed input to one algorithm."""
    algorithm = ALGORITHMS[name]
    rates = MODEL.rate_harmonics()
    propagator = Propagator(algorithm, MODEL.quaternion_at_ticks(0, 1, DT_NS)[0], DT_NS * 1e-9,
                            rates.evaluate_ticks(0, 1, DT_NS)[0])
    ticks = UPDATES * algorithm.samples
    elapsed = 0.0
    for first in range(1, ticks + 1, DEFAULT_BLOCK):
        count = min(DEFAULT_BLOCK, ticks + 1 - first)
        samples = (rates.evaluate_ticks(first, count, DT_NS) if algorithm.reads == RATES
                   else MODEL.increments(first, count, DT_NS))
        start = time.perf_counter()
        propagator.feed(samples)
        elapsed += time.perf_counter() - start
    assert propagator.updates == UPDATES
    return elapsed


def bench_seconds(name: str) -> float:
    """Return the time of the whole bench (data, truth, statistics) for UPDATES updates."""
    algorithm = ALGORITHMS[name]
    start = time.perf_counter()
    result, = evaluate(MODEL, Timebase(DT_NS), UPDATES * algorithm.samples, [algorithm])
    elapsed = time.perf_counter() - start
    assert result.updates == UPDATES
    return elapsed


def naive_rotvec1_seconds() -> float:
    """Return the time of a per-update Python loop of rotvec1 over NAIVE_UPDATES increments."""
    increments = MODEL.increments(1, NAIVE_UPDATES, DT_NS)
    q = MODEL.quaternion_at_ticks(0, 1, DT_NS)[0]
    start = time.perf_counter()
    for increment in increments:
        q = multiply(q, from_rotation_vector(increment))
    return time.perf_counter() - start


def main() -> None:
    """Measure and print the table and the ratio."""
    print(f'{UPDATES:.0e} updates per algorithm, three-frequency model (k = 0.015, 0.025, '
          f'0.03 rad/s), dt = {DT_NS * 1e-9:g} s')
    print(f'{"algorithm":<13}{"propagate s":>12}{"updates/s":>12}{"bench s":>10}'
          f'{"updates/s":>12}')
    rates = {}
    for name in ALGORITHMS:
        propagate, whole = propagate_seconds(name), bench_seconds(name)
        rates[name] = UPDATES / propagate
        print(f'{name:<13}{propagate:>12.3f}{UPDATES / propagate:>12.3g}{whole:>10.3f}'
              f'{UPDATES / whole:>12.3g}')
    naive = NAIVE_UPDATES / naive_rotvec1_seconds()
    print(f'naive per-update Python loop, rotvec1: {naive:.3g} updates/s '
          f'(measured over {NAIVE_UPDATES} updates)')
    print(f'vectorized / naive, rotvec1: {rates["rotvec1"] / naive:.0f} x')


if __name__ == '__main__':
    main()
