"""``quat_ref montecarlo``: run a campaign of estimators over many noise realizations."""

import argparse
import os
import sys
import time
from typing import Any, Dict, List

from . import CommandError, EXIT_STATUS
from .common import Progress
from ..core.campaign.campaign_file import parse_campaign
from ..core.campaign.runs import Campaign, CampaignError, RunResult
from ..core.campaign.summary import CampaignSummary
from ..parameters import NAVIGATION_PARAMETERS, read_params_file, resolve
from ..runner import CONNECT_TIMEOUT, MAX_CONNECT_TIMEOUT

#: Largest campaign file read, bytes.
MAX_CAMPAIGN_BYTES = 1 << 20


def register(subparsers: argparse._SubParsersAction) -> None:
    """
    Add the ``montecarlo`` subcommand.

    :param subparsers: the ``quat_ref`` subparsers.
    """
    parser = subparsers.add_parser(
        'montecarlo', help='run a Monte Carlo campaign of estimators on Dask',
        description='Run every combination of motions, error grades, seeds, durations and '
                    'estimators of a campaign file (docs/montecarlo.md) on a local Dask '
                    'cluster (default), an existing one (--scheduler) or a process pool; '
                    'write one row per run and a summary per estimator, grade, motion and '
                    'duration. Runs whose results are in the results folder are not '
                    'computed again.',
        epilog=f'Exit status: 0 when every run completed, 2 also when some run failed (each '
               f'is listed with its parameters; the others are stored), {EXIT_STATUS}. '
               'Example: quat_ref montecarlo examples/campaign.yaml --plot errors.png.')
    parser.add_argument('campaign', metavar='CAMPAIGN.yaml', help='the campaign file')
    parser.add_argument('--out', metavar='DIR',
                        help='results folder (default: the campaign file name without .yaml, '
                             'plus _results, in the current folder)')
    parser.add_argument('--format', choices=('parquet', 'csv'), default='parquet',
                        help='tables runs.* and summary.* (default: %(default)s)')
    parser.add_argument('--scheduler', metavar='tcp://HOST:PORT',
                        help='run on this Dask scheduler instead of a local cluster')
    parser.add_argument('--connect-timeout', type=float, default=CONNECT_TIMEOUT, metavar='S',
                        help='seconds to reach the scheduler and hear its handshake (default: '
                             '%(default)s)')
    parser.add_argument('--workers', type=int, metavar='N',
                        help='local worker processes (default: one per CPU)')
    parser.add_argument('--engine', choices=('auto', 'dask', 'processes'), default='auto',
                        help='auto: Dask when installed, else a process pool (default: '
                             '%(default)s)')
    parser.add_argument('--runs-per-task', type=int, default=1, metavar='N',
                        help='runs per task: more for many short runs (default: %(default)s)')
    parser.add_argument('--plot', metavar='FILE.png',
                        help='also draw error percentiles and the mean NEES against time')
    parser.set_defaults(handler=run)


def load_campaign(path: str) -> Campaign:
    """
    Read and validate a campaign file; nothing runs when an entry is wrong.

    :param path: the YAML file.
    :raises CampaignError: naming the file or the entry.
    """
    import yaml

    try:
        with open(path, 'rb') as stream:
            data = stream.read(MAX_CAMPAIGN_BYTES + 1)
    except OSError as error:
        raise CampaignError('campaign file', path, f'a readable file ({error.strerror})'
                            ) from None
    if len(data) > MAX_CAMPAIGN_BYTES:
        raise CampaignError('campaign file', path, f'a file of at most {MAX_CAMPAIGN_BYTES} '
                            'bytes')
    try:
        document = yaml.safe_load(data.decode('utf-8'))
    except (UnicodeDecodeError, yaml.YAMLError, RecursionError) as error:
        raise CampaignError('campaign file', path, f'UTF-8 YAML ({error})') from None
    return parse_campaign(document, os.path.dirname(os.path.abspath(path)),
                          lambda params, node: read_params_file(params, node).values, resolve,
                          [row.name for row in NAVIGATION_PARAMETERS])


def run(args: argparse.Namespace) -> int:
    """
    Run the campaign; return the exit status.

    :param args: the parsed arguments.
    """
    from ..runner.engine import EngineOptions, execute, scheduler_endpoint
    from ..runner.store import ResultStore, RUN_COLUMNS, write_table

    if args.workers is not None and args.workers < 1:
        raise CommandError(f'--workers {args.workers}: give at least 1')
    if args.runs_per_task < 1:
        raise CommandError(f'--runs-per-task {args.runs_per_task}: give at least 1')
    if not 0.0 < args.connect_timeout <= MAX_CONNECT_TIMEOUT:
        raise CommandError(f'--connect-timeout {args.connect_timeout}: give seconds in (0, '
                           f'{MAX_CONNECT_TIMEOUT:g}]')
    if args.scheduler is not None:
        scheduler_endpoint(args.scheduler)
    campaign = load_campaign(args.campaign)
    folder = args.out or os.path.splitext(os.path.basename(args.campaign))[0] + '_results'
    store = ResultStore(folder)
    keys = [spec.key() for spec in campaign.runs]
    todo = [spec for spec, key in zip(campaign.runs, keys) if not store.has(key)]
    reused = len(keys) - len(todo)
    print(f'quat_ref montecarlo: {len(keys)} runs, {reused} already in {folder}, '
          f'{len(todo)} to compute', file=sys.stderr)
    failed: Dict[str, RunResult] = {}
    progress = Progress(len(todo), 'montecarlo runs', min_seconds=0.0)
    done = [0]
    start = time.monotonic()

    def on_result(result: RunResult) -> None:
        done[0] += 1
        if result.ok:
            store.save(result)
            failed.pop(result.key, None)
        else:
            failed[result.key] = result
            print(f'\nquat_ref montecarlo: run failed: {_describe(result.row)}: '
                  f'{result.row["message"]}', file=sys.stderr)
        progress.update(done[0])

    def note(message: str) -> None:
        print(f'quat_ref montecarlo: {message}', file=sys.stderr)

    execute(todo, EngineOptions(engine=args.engine, scheduler=args.scheduler,
                                workers=args.workers, runs_per_task=args.runs_per_task,
                                connect_timeout=args.connect_timeout),
            on_result, note)
    progress.close()
    elapsed = time.monotonic() - start
    results = [store.load(key) if store.has(key) else failed.get(key) for key in keys]
    rows = [result.row for result in results if result is not None]
    summary = CampaignSummary(result for result in results if result is not None)
    extension = 'parquet' if args.format == 'parquet' else 'csv'
    write_table(rows, RUN_COLUMNS, os.path.join(folder, f'runs.{extension}'), args.format)
    table = summary.table()
    columns = list(table[0]) if table else ['estimator', 'grade', 'motion', 'duration_s']
    write_table(table, columns, os.path.join(folder, f'summary.{extension}'), args.format)
    _print_summary(table)
    if args.plot and summary.runs:
        from ..formats.figures import draw_bands, save_png

        title = f'quat_ref montecarlo {os.path.basename(args.campaign)}'
        save_png(draw_bands(summary, title), args.plot)
        print(f'wrote {args.plot}', file=sys.stderr)
    print(f'quat_ref montecarlo: {len(todo) - len(failed)} runs computed in {elapsed:.1f} s, '
          f'{reused} reused, {len(failed)} failed; tables in {folder}', file=sys.stderr)
    if failed:
        raise CommandError(f'{len(failed)} of {len(keys)} runs failed (listed above); the '
                           'others are stored: fix the estimator and run the campaign again to '
                           'compute only the failed ones')
    return 0


def _describe(row: Dict[str, Any]) -> str:
    return (f'motion={row["motion"]} grade={row["grade"]} seed={row["seed"]} '
            f'duration={row["duration_s"]:g} s estimator={row["estimator"]}')


def _print_summary(table: List[Dict[str, Any]]) -> None:
    """Print one line per group: runs, RMS error mean with its interval, median, NEES."""
    for row in table:
        nees = ('' if row['nees_mean_mean'] != row['nees_mean_mean'] else
                f', mean NEES {row["nees_mean_mean"]:.3g}')
        print(f'{row["estimator"]} / {row["grade"]} / {row["motion"]} / '
              f'{row["duration_s"]:g} s: {row["runs"]} runs, RMS error mean '
              f'{row["rms_rad_mean"]:.3e} rad (95 % CI {row["rms_rad_ci_low"]:.3e} .. '
              f'{row["rms_rad_ci_high"]:.3e}), median {row["rms_rad_p50"]:.3e}{nees}')
