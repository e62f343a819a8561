"""``quat_ref montecarlo``: run a campaign of estimators over many noise realizations."""

import argparse
import os
import sys
import time
from typing import Any, Callable, Dict, List, Tuple

from . import CommandError, EXIT_STATUS
from .common import add_output_option, default_results_folder, load_campaign, Progress
from ..core.campaign.campaign_file import MAX_RUNS
from ..core.campaign.runs import RunGrid, RunResult, RunSpec, TIMING_FIELD
from ..core.campaign.summary import CampaignSummary, group_fields, student_quantile
from ..core.errors import import_extra
from ..formats.files import file_name
from ..runner import CONNECT_TIMEOUT, MAX_CONNECT_TIMEOUT, SMALL_CAMPAIGN_TICKS

#: Largest campaign run without --max-runs: a typo in a seed range should ask first.
DEFAULT_MAX_RUNS = 100_000
#: Most ticks of all the runs together without --max-ticks: hours of one worker (1e5 to 1e6
#: ticks/s), where a dt or duration off by a factor 1000 would take months.
DEFAULT_MAX_TICKS = 1_000_000_000
#: Result files that do not hold their run named one by one; the others are counted.
NAMED_UNUSABLE_FILES = 10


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
                        help='auto: Dask when installed, but a process pool where Dask is '
                             'not installed or the campaign has at most '
                             f'{SMALL_CAMPAIGN_TICKS:,} ticks to compute (default: '
                             '%(default)s)')
    parser.add_argument('--runs-per-task', type=int, default=1, metavar='N',
                        help='runs per task: more for many short runs (default: %(default)s)')
    parser.add_argument('--max-runs', type=int, default=DEFAULT_MAX_RUNS, metavar='N',
                        help='refuse a campaign of more runs, before anything runs (default: '
                             f'%(default)s; at most {MAX_RUNS})')
    parser.add_argument('--max-ticks', type=int, default=DEFAULT_MAX_TICKS, metavar='N',
                        help='refuse a campaign of more ticks, all its runs together, before '
                             'anything runs (default: %(default)s)')
    add_output_option(parser, '--plot', metavar='FILE.png',
                      help='also draw error percentiles and the mean NEES against time')
    parser.set_defaults(handler=run)


def require_campaign_extras(args: argparse.Namespace) -> None:
    """
    Check, before any run, that the options' optional modules can be imported.

    The process pool and CSV need none: Dask (``--engine dask``, ``--scheduler``) and Parquet
    (``--format parquet``) the ``campaigns`` extra, ``--plot`` the ``plots`` extra.

    :param args: the parsed arguments.
    :raises ExtraError: naming the extra that is missing.
    """
    if args.format == 'parquet':
        import_extra('pyarrow', 'campaigns',
                     '--format parquet (the default; --format csv needs none)')
    if args.engine == 'dask' or (args.engine == 'auto' and args.scheduler):
        import_extra('distributed', 'campaigns',
                     '--engine dask' if args.engine == 'dask' else '--scheduler')
    if args.plot:
        from ..formats.figures import require_matplotlib

        require_matplotlib('--plot')


def run(args: argparse.Namespace) -> int:
    """
    Run the campaign; return the exit status.

    :param args: the parsed arguments.
    """
    from ..runner.engine import EngineOptions, execute, scheduler_endpoint
    from ..runner.store import prepare_writer, ResultStore, run_columns, write_table

    if args.workers is not None and args.workers < 1:
        raise CommandError(f'--workers {args.workers}: give at least 1')
    if args.runs_per_task < 1:
        raise CommandError(f'--runs-per-task {args.runs_per_task}: give at least 1')
    require_campaign_extras(args)
    if not 1 <= args.max_runs <= MAX_RUNS:
        raise CommandError(f'--max-runs {args.max_runs}: give 1 .. {MAX_RUNS}')
    if args.max_ticks < 1:
        raise CommandError(f'--max-ticks {args.max_ticks}: give at least 1')
    if not 0.0 < args.connect_timeout <= MAX_CONNECT_TIMEOUT:
        raise CommandError(f'--connect-timeout {args.connect_timeout}: give seconds in (0, '
                           f'{MAX_CONNECT_TIMEOUT:g}]')
    if args.scheduler is not None:
        scheduler_endpoint(args.scheduler)
    campaign = load_campaign(args.campaign)
    _check_size(campaign.runs, args)
    folder = args.out or default_results_folder(args.campaign)
    store = ResultStore(folder)

    def note(message: str) -> None:
        print(f'quat_ref montecarlo: {message}', file=sys.stderr)

    keys, todo, todo_ticks, known = _plan(campaign.runs, store, folder, note)
    reused = len(known)
    failed: Dict[str, RunResult] = {}
    progress = Progress(len(todo), 'montecarlo runs', min_seconds=0.0)
    done = [0]
    start = time.monotonic()

    def load_for_tables() -> None:  # about 1 s of imports, paid while the workers start
        prepare_writer(args.format)
        student_quantile()

    def on_result(result: RunResult) -> None:
        done[0] += 1
        if result.ok:
            store.save(result)
            known[result.key] = result
            failed.pop(result.key, None)
        else:
            failed[result.key] = result
            print(f'\nquat_ref montecarlo: run failed: {_describe(result.row)}: '
                  f'{result.row["message"]}', file=sys.stderr)
        progress.update(done[0])

    execute(todo, EngineOptions(engine=args.engine, scheduler=args.scheduler,
                                workers=args.workers, runs_per_task=args.runs_per_task,
                                connect_timeout=args.connect_timeout),
            on_result, note, load_for_tables, todo_ticks)
    progress.close()
    elapsed = time.monotonic() - start
    known.update(failed)
    results = [known[key] for key in keys if key in known]
    rows = [result.row for result in results]
    summary = CampaignSummary(results)
    extension = 'parquet' if args.format == 'parquet' else 'csv'
    timed = campaign.runs.timed
    write_table(rows, run_columns(timed), os.path.join(folder, f'runs.{extension}'),
                args.format)
    table = summary.table()
    columns = list(table[0]) if table else list(group_fields(timed))
    write_table(table, columns, os.path.join(folder, f'summary.{extension}'), args.format)
    _print_summary(table)
    if args.plot and summary.runs:
        from ..formats.figures import draw_bands, save_png

        title = f'quat_ref montecarlo {file_name(args.campaign)}'
        save_png(draw_bands(summary, title), args.plot)
        print(f'wrote {args.plot}', file=sys.stderr)
    print(f'quat_ref montecarlo: {len(todo) - len(failed)} runs computed in {elapsed:.1f} s, '
          f'{reused} reused, {len(failed)} failed; tables in {folder}', file=sys.stderr)
    if failed:
        raise CommandError(f'{len(failed)} of {len(keys)} runs failed (listed above); the '
                           'others are stored: fix the estimator and run the campaign again to '
                           'compute only the failed ones')
    return 0


def _plan(runs: RunGrid, store: Any, folder: str, note: Callable[[str], None]
          ) -> Tuple[List[str], List[RunSpec], int, Dict[str, RunResult]]:
    """
    Return every run's key, the runs to compute, their ticks and the stored results; say so.

    A result file that does not hold its run (damaged, edited, another run's) is noted and
    its run computed again.
    """
    keys: List[str] = []
    todo: List[RunSpec] = []
    known: Dict[str, RunResult] = {}
    todo_ticks = unusable = 0
    for index, spec in enumerate(runs):
        key = spec.key()
        keys.append(key)
        stored, reason = store.read(key)
        if stored is not None:
            known[key] = stored
            continue
        todo.append(spec)
        todo_ticks += runs.ticks_at(index)
        if reason:
            unusable += 1
            if unusable <= NAMED_UNUSABLE_FILES:
                note(f'{store.path(key)} {reason}; computing it again')
    if unusable > NAMED_UNUSABLE_FILES:
        note(f'{unusable - NAMED_UNUSABLE_FILES} more result files do not hold their runs; '
             'computing them again')
    note(f'{len(keys)} runs, {len(known)} already in {folder}, {len(todo)} to compute: '
         f'{todo_ticks} ticks')
    return keys, todo, todo_ticks, known


def _check_size(runs: RunGrid, args: argparse.Namespace) -> None:
    """Refuse a campaign of more runs or ticks than the options allow, before it runs."""
    count = len(runs)
    if count > args.max_runs:
        raise CommandError(f'{args.campaign} has {count} runs, more than --max-runs '
                           f'{args.max_runs}: give --max-runs {count} to run them (at most '
                           f'{MAX_RUNS}), or fewer seeds')
    ticks = runs.ticks()
    if ticks > args.max_ticks:
        raise CommandError(f'{args.campaign} has {ticks} ticks in all ({count} runs, the '
                           f'longest of {runs.longest_ticks()} ticks), more than --max-ticks '
                           f'{args.max_ticks}: give --max-ticks {ticks} to compute them, or '
                           'shorter durations or a longer dt')


def _describe(row: Dict[str, Any]) -> str:
    timing = f' timing={row[TIMING_FIELD]}' if TIMING_FIELD in row else ''
    return (f'motion={row["motion"]} grade={row["grade"]}{timing} seed={row["seed"]} '
            f'duration={row["duration_s"]:g} s estimator={row["estimator"]}')


def _print_summary(table: List[Dict[str, Any]]) -> None:
    """Print one line per group: runs, RMS error mean with its interval, median, NEES."""
    for row in table:
        nees = ('' if row['nees_mean_mean'] != row['nees_mean_mean'] else
                f', mean NEES {row["nees_mean_mean"]:.3g}')
        timing = f'{row[TIMING_FIELD]} / ' if TIMING_FIELD in row else ''
        print(f'{row["estimator"]} / {row["grade"]} / {timing}{row["motion"]} / '
              f'{row["duration_s"]:g} s: {row["runs"]} runs, RMS error mean '
              f'{row["rms_rad_mean"]:.3e} rad (95 % CI {row["rms_rad_ci_low"]:.3e} .. '
              f'{row["rms_rad_ci_high"]:.3e}), median {row["rms_rad_p50"]:.3e}{nees}')
