"""
Speed and memory of the exact increments (issue 2, item 6), all measured in one run.

Speed: ticks per second of the vectorized core for 1e6 ticks (one ``model.increments`` call,
and ``iter_blocks`` blocks with increments, rates and attitude), against a naive per-tick Python
loop of the same formula ``sum_k dt sinc(f_k dt / 2) (A_k cos f_k t_m + B_k sin f_k t_m)``
timed on a subset of ticks and extrapolated. Target: >= 3 million ticks/s.

Memory: peak traced allocations (tracemalloc) and peak resident memory (max RSS of a fresh
process) for 1e6 and 1e7 ticks processed block by block with ``iter_blocks``: bounded, so
equal for both; one single 1e6-tick block is shown for contrast.

Run: .venv/bin/python bench/core.py [--ticks N] [--naive-ticks N]
"""

import argparse
import concurrent.futures
import math
import multiprocessing
import resource
import time
import tracemalloc
from typing import Callable, List, Tuple

import numpy
from quat_ref_node.core import compute_block, iter_blocks, make_model, ReferenceModel, Timebase
from quat_ref_node.core.motion.models import STANDARD_GRAVITY
from tables import table

DT_NS = 1_000_000  # 1 kHz
TARGET = 3.0e6  # ticks/s
#: The paper's Fig. 3-4 case with a general mixing (eta, xi) = (0.6, 0.8).
PARAMETERS = {'k1': 0.015, 'k2': 0.025, 'k3': 0.03, 'eta': 0.6, 'xi': 0.8}


def build_model() -> ReferenceModel:
    """Return the benchmarked model."""
    return make_model('three_frequency', PARAMETERS)


def best_seconds(work: Callable[[], object], repeats: int = 3) -> float:
    """
    Return the shortest of ``repeats`` wall-clock timings of ``work()``.

    :param work: the function to time.
    :param repeats: how many timings.
    """
    timings = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        timings.append(time.perf_counter() - start)
    return min(timings)


def naive_increments(model: ReferenceModel, first: int, count: int) -> List[Tuple[float, ...]]:
    """
    Return the increments of ticks ``first ...`` by a plain per-tick Python loop.

    The same exact formula as the core: per tick, per harmonic term, ``math.cos`` and
    ``math.sin`` at the midpoint; the weights ``dt sinc(f dt / 2)`` do not depend on the tick
    and are computed once.

    :param model: the model whose rate harmonics to use.
    :param first: the first tick index.
    :param count: the number of ticks.
    """
    harmonics = model.rate_harmonics()
    dt = DT_NS * 1e-9
    terms = []
    for f, a, b in zip(harmonics.frequencies.tolist(), harmonics.cos_coefficients.tolist(),
                       harmonics.sin_coefficients.tolist()):
        x = 0.5 * f * dt
        weight = dt * (math.sin(x) / x if x != 0.0 else 1.0)
        terms.append((f, [weight * v for v in a], [weight * v for v in b]))
    rows = []
    for n in range(first, first + count):
        t_mid = (2 * n - 1) * DT_NS * 0.5e-9  # from the integer tick index
        x = y = z = 0.0
        for f, (ax, ay, az), (bx, by, bz) in terms:
            c, s = math.cos(f * t_mid), math.sin(f * t_mid)
            x += ax * c + bx * s
            y += ay * c + by * s
            z += az * c + bz * s
        rows.append((x, y, z))
    return rows


def consume_blocks(ticks: int) -> float:
    """
    Compute ``ticks`` ticks block by block (with gravity) and return a checksum.

    :param ticks: the number of ticks.
    """
    total = 0.0
    for block in iter_blocks(build_model(), Timebase(DT_NS), 1, ticks, STANDARD_GRAVITY):
        total += float(block.increments.sum() + block.quaternions[-1, 0])
    return total


def traced_peak_bytes(work: Callable[[], object]) -> int:
    """
    Return the peak of memory allocated while ``work()`` runs (tracemalloc).

    :param work: the function to measure.
    """
    tracemalloc.start()
    try:
        work()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def child_max_rss(ticks: int) -> Tuple[int, int]:
    """
    Return (max RSS before, max RSS after) processing ``ticks`` ticks, KiB, in this process.

    :param ticks: the number of ticks.
    """
    consume_blocks(1000)  # imports and first-call allocations belong to the baseline
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    consume_blocks(ticks)
    return before, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def fresh_process_max_rss(ticks: int) -> Tuple[int, int]:
    """
    Return :func:`child_max_rss` measured in a newly spawned interpreter.

    :param ticks: the number of ticks.
    """
    context = multiprocessing.get_context('spawn')
    with concurrent.futures.ProcessPoolExecutor(max_workers=1, mp_context=context) as pool:
        return pool.submit(child_max_rss, ticks).result()


def main() -> int:
    """Run the benchmark and print its tables; return the exit status."""
    parser = argparse.ArgumentParser(
        description='Speed (ticks/s, vectorized vs naive loop) and memory (1e6 vs 1e7 ticks '
                    'in blocks) of the exact increments.')
    parser.add_argument('--ticks', type=int, default=1_000_000, metavar='N',
                        help='ticks for the speed figures (default: %(default)s)')
    parser.add_argument('--naive-ticks', type=int, default=20_000, metavar='N',
                        help='ticks actually run by the naive loop, then extrapolated '
                             '(default: %(default)s)')
    parser.add_argument('--memory-ticks', type=int, nargs=2, default=[10**6, 10**7],
                        metavar=('SMALL', 'LARGE'),
                        help='tick counts of the memory comparison (default: 1e6 1e7)')
    args = parser.parse_args()
    ticks, naive_ticks = args.ticks, min(args.naive_ticks, args.ticks)
    small, large = args.memory_ticks
    # First, while this process is small: Linux hands a parent's max RSS down to its children.
    rss = {count: fresh_process_max_rss(count) for count in (small, large)}
    model = build_model()
    timebase = Timebase(DT_NS)
    print(f'three_frequency {PARAMETERS}, dt = {DT_NS / 1e6:g} ms, '
          f'{len(model.rate_harmonics().frequencies)} rate harmonics\n')

    model.increments(1, 1000, DT_NS)  # warm up
    one_call = best_seconds(lambda: model.increments(1, ticks, DT_NS))
    blocks = best_seconds(lambda: [b.increments for b in iter_blocks(model, timebase, 1,
                                                                     ticks)])
    start = time.perf_counter()
    naive = naive_increments(model, 1, naive_ticks)
    naive_seconds = (time.perf_counter() - start) * ticks / naive_ticks
    agreement = float(numpy.max(numpy.abs(numpy.array(naive)
                                          - model.increments(1, naive_ticks, DT_NS))))
    fastest = min(one_call, blocks)
    rows = [('method', 'seconds', 'ticks/s', 'vs naive')]
    for label, seconds in (('model.increments, one call', one_call),
                           ('iter_blocks (increments, rates, attitude)', blocks),
                           (f'naive Python loop (run {naive_ticks:,}, extrapolated)',
                            naive_seconds)):
        rows.append((label, f'{seconds:.3f}', f'{ticks / seconds:,.0f}',
                     f'{naive_seconds / seconds:.0f}x'))
    print(f'Speed, {ticks:,} ticks (best of 3):')
    print(table(rows))
    verdict = 'met' if ticks / fastest >= TARGET else 'NOT met'
    print(f'naive loop and core agree to {agreement:.1e} rad; '
          f'target {TARGET:,.0f} ticks/s: {verdict}\n')

    rows = [('ticks', 'processed as', 'seconds', 'traced peak MiB', 'max RSS growth MiB')]
    for count in (small, large):
        start = time.perf_counter()
        peak = traced_peak_bytes(lambda count=count: consume_blocks(count))
        seconds = time.perf_counter() - start
        before, after = rss[count]
        rows.append((f'{count:,}', 'blocks of 65536', f'{seconds:.1f}',
                     f'{peak / 2**20:.1f}', f'{(after - before) / 1024:.1f}'))
    peak = traced_peak_bytes(lambda: compute_block(model, timebase, 1, small, STANDARD_GRAVITY))
    rows.append((f'{small:,}', 'one block', '', f'{peak / 2**20:.1f}', ''))
    print('Memory (traced: tracemalloc, which slows numpy; RSS: a fresh process, over its '
          'baseline):')
    print(table(rows))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
