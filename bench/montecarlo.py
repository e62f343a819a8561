"""
Benchmark of ``quat_ref montecarlo``'s engine: runs/s and ticks/s on 1 and 2 Dask workers.

Start-up: the command's wall time for a one-run campaign of 100 ticks, its interpreter, the
cluster or pool, the run and the tables included, at most 2 s with the default engine (auto,
which takes the process pool for a campaign this small) and on the pool (the median of a few
runs, each into a fresh results folder). A local Dask cluster is timed too: it starts fresh
interpreters that import dask.distributed and the computation one after the other, and
takes about 1.5 s more.

Targets: 2 workers at least 1.7 times the throughput of 1 (on 2 free cores), and a
scheduling overhead per run of at most 5 % of a 1e5-tick run: the wall time per run on one
worker, against the compute time the worker measured for the runs themselves. (A run computed
in this process is printed too: a Dask worker runs numpy with one thread, this process with
as many as the machine has, so the two compute times differ by that, not by scheduling.)
"""

import logging
import os
import statistics
import subprocess
import sys
import tempfile
import time
from typing import List, Tuple

from quat_ref_node.core.campaign.campaign_file import parse_campaign

from quat_ref_node.core.campaign.computation import compute_run
from quat_ref_node.parameters import resolve
from quat_ref_node.runner.engine import EngineOptions, execute

TICKS = 100_000
RUNS = 8
#: The command of this interpreter's environment.
QUAT_REF = os.path.join(os.path.dirname(sys.executable), 'quat_ref')
STARTS = 3


def campaign(seeds: int):
    """Return runs of 1e5 ticks: coning at 1 kHz, tactical errors, rotvec2."""
    document = {'motions': [{'name': 'coning', 'model': 'coning', 'alpha': 0.01,
                             'omega': 62.83185307179586, 'dt': 0.001}],
                'errors': ['tactical'], 'seeds': {'first': 0, 'count': seeds},
                'durations': [TICKS / 1000.0], 'estimators': ['rotvec2']}
    return parse_campaign(document, '.', lambda path, node: {}, resolve).runs


def on_cluster(runs, workers: int) -> Tuple[float, float]:
    """
    Run on a LocalCluster of ``workers`` (started, warmed up); return wall and compute time.

    :param runs: the runs.
    :param workers: the number of single-threaded worker processes.
    :returns: the wall time of the runs, and the sum of the compute times the workers measured.
    """
    from dask.distributed import LocalCluster

    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    computed: List[float] = []
    try:
        execute(runs[:workers], EngineOptions(scheduler=cluster.scheduler_address),
                lambda result: None, lambda message: None)  # warm: imports on each worker
        start = time.perf_counter()
        execute(runs, EngineOptions(scheduler=cluster.scheduler_address),
                lambda result: computed.append(result.row['compute_s']), lambda message: None)
        return time.perf_counter() - start, sum(computed)
    finally:
        cluster.close()


def start_up(engine: str) -> float:
    """
    Return the median wall time of the command for one run of 100 ticks on ``engine``.

    :param engine: ``auto``, ``dask`` or ``processes``.
    """
    with tempfile.TemporaryDirectory() as folder:
        campaign = os.path.join(folder, 'one.yaml')
        with open(campaign, 'w', encoding='utf-8') as stream:
            stream.write('motions: [{name: coning, model: coning, alpha: 0.01, omega: 30.0, '
                         'dt: 0.01}]\nerrors: [tactical]\nseeds: [0]\ndurations: [1.0]\n'
                         'estimators: [rotvec2]\n')
        walls = []
        for start in range(STARTS):
            command = [QUAT_REF, 'montecarlo', campaign, '--engine', engine, '--out',
                       os.path.join(folder, f'results_{start}')]
            began = time.perf_counter()
            subprocess.run(command, check=True, capture_output=True)
            walls.append(time.perf_counter() - began)
    return statistics.median(walls)


def main() -> None:
    """Print the start-up, runs/s and ticks/s for 1 and 2 workers, speed-up and overhead."""
    for engine, target in (('auto', '; target <= 2 s'), ('processes', '; target <= 2 s'),
                           ('dask', '')):
        print(f'start-up on {engine}: one run of 100 ticks in {start_up(engine):.2f} s '
              f'(median of {STARTS}{target})')
    runs = campaign(RUNS)
    compute_run(runs[0], resolve)
    start = time.perf_counter()
    for run in runs[:3]:
        compute_run(run, resolve)
    in_process = (time.perf_counter() - start) / 3
    measured = {workers: on_cluster(runs, workers) for workers in (1, 2)}
    for workers, (wall, _) in measured.items():
        print(f'{workers} worker(s): {RUNS} runs of {TICKS} ticks in {wall:.2f} s: '
              f'{RUNS / wall:.2f} runs/s, {RUNS * TICKS / wall:.3g} ticks/s')
    print(f'speed-up 2 vs 1 workers: {measured[1][0] / measured[2][0]:.2f} (target >= 1.7 on '
          '2 free cores)')
    wall, computed = measured[1]
    overhead = (wall - computed) / RUNS
    print(f'one run computed on the worker: {computed / RUNS:.3f} s (in this process, numpy '
          f'multi-threaded: {in_process:.3f} s); wall time per run on 1 worker: '
          f'{wall / RUNS:.3f} s; scheduling overhead {overhead * 1e3:.1f} ms per run, '
          f'{100.0 * overhead * RUNS / computed:.1f} % (target <= 5 %)')


if __name__ == '__main__':
    main()
