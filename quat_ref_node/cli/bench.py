"""``quat_ref bench``: run attitude algorithms on exact increments and tabulate their errors."""

import argparse
import csv
import json
import math
import sys
from typing import Any, Dict, IO, List

import numpy

from . import CommandError, EXIT_STATUS
from .common import add_config_options, load_config, Progress
from .plot import configured_ticks, model_title
from ..core.algorithms import AlgorithmResult, ALGORITHMS, evaluate, select_algorithms
from ..core.timebase import ns_to_seconds
from ..formats.figures import new_figure, save_png

FORMATS = ('table', 'csv', 'json')

#: The per-algorithm fields of csv and json, in order.
FIELDS = ['algorithm', 'samples', 'update_interval_s', 'updates',
          'max_error_x', 'max_error_y', 'max_error_z', 'max_angle',
          'final_error_x', 'final_error_y', 'final_error_z', 'final_angle',
          'drift_x', 'drift_y', 'drift_z', 'drift_norm', 'angle_drift', 'max_norm_error']


def register(subparsers: argparse._SubParsersAction) -> None:
    """
    Add the ``bench`` subcommand.

    :param subparsers: the ``quat_ref`` subparsers.
    """
    names = ', '.join(ALGORITHMS)
    parser = subparsers.add_parser(
        'bench', help='run attitude algorithms against exact truth and tabulate their errors',
        description='Feed the exact increments of a reference model (or, for the *_rate '
                    'integrators, its body rate at the tick instants) to strapdown attitude '
                    'algorithms started from the true attitude, and report per algorithm '
                    'the largest and the final attitude error (body-frame rotation vector of '
                    'conj(truth) o estimate, rad, per axis and its angle) and the drift (the '
                    'least-squares slope of the error against time, rad/s).',
        epilog=f'Exit status: 0 on success, {EXIT_STATUS}. Example: quat_ref bench --params '
               'config/coning.yaml --algorithms rotvec1,rotvec2,rotvec3 --duration 10 --plot '
               'errors.png. Algorithms: ' + names + '.')
    add_config_options(parser)
    options = parser.add_argument_group('benchmark')
    options.add_argument('--algorithms', default='all', metavar='LIST',
                         help='comma-separated algorithms, or all (default: %(default)s): '
                              + names)
    options.add_argument('--duration', type=float, metavar='S',
                         help="simulated time, s (default: the params file's duration)")
    options.add_argument('--format', choices=FORMATS, default='table',
                         help='table: for reading; csv, json: full float64 precision '
                              '(default: %(default)s)')
    options.add_argument('--plot', metavar='FILE.png',
                         help='also draw the error angle of every algorithm against time '
                              '(log scale)')
    parser.set_defaults(handler=run)


def result_fields(result: AlgorithmResult) -> Dict[str, Any]:
    """
    Return one algorithm's result as the flat record of :data:`FIELDS` (NaN as None).

    :param result: the result.
    """
    values = [result.algorithm.name, result.algorithm.samples, result.update_interval,
              result.updates, *result.max_error, result.max_angle, *result.final_error,
              result.final_angle, *result.drift, float(numpy.linalg.norm(result.drift)),
              result.angle_drift, result.max_norm_error]
    record = dict(zip(FIELDS, values))
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else
                v.item() if hasattr(v, 'item') else v) for k, v in record.items()}


def _number(value: Any) -> str:
    return '      n/a' if value is None else f'{value:9.2e}'


def write_table(stream: IO[str], results: List[AlgorithmResult], heading: str) -> None:
    """
    Write the human-readable report: three sections, one row per algorithm, then the best.

    :param stream: where to write.
    :param results: the results.
    :param heading: the first line (model, tick, duration).
    """
    records = [result_fields(r) for r in results]
    lines = [heading, 'error = rotation vector of conj(truth) o estimate, body frame; drift = '
             'least-squares slope against time', '']
    sections = [('max |error|, rad', 'max_error_', 'max_angle', 'angle'),
                ('final error, rad', 'final_error_', 'final_angle', 'angle'),
                ('drift, rad/s', 'drift_', 'drift_norm', '|drift|')]
    for title, prefix, angle, last in sections:
        lines.append(f'{title:<26}{"x":>10}{"y":>10}{"z":>10}{last:>10}')
        for record in records:
            label = f'{record["algorithm"]} (T={record["update_interval_s"]:g} s)'
            numbers = ' '.join(_number(record[prefix + axis]) for axis in 'xyz')
            lines.append(f'{label:<26} {numbers} {_number(record[angle])}')
        lines.append('')
    unnormalized = [(r.algorithm.name, r.max_norm_error) for r in results
                    if not r.algorithm.unit_steps]
    if unnormalized:
        lines.append('norm error max ||q| - 1| of the unnormalized algorithms: ' + ', '.join(
            f'{name} {value:.1e}' for name, value in unnormalized))
    finals = [r for r in records if r['final_angle'] is not None]
    drifts = [r for r in records if r['drift_norm'] is not None]
    if finals:
        best = min(finals, key=lambda r: r['final_angle'])
        lines.append(f'smallest final error: {best["algorithm"]} ({best["final_angle"]:.2e} '
                     'rad)')
    if drifts:
        steady = min(drifts, key=lambda r: r['drift_norm'])
        lines.append(f'smallest drift: {steady["algorithm"]} ({steady["drift_norm"]:.2e} '
                     'rad/s)')
    stream.write('\n'.join(lines) + '\n')


def write_csv(stream: IO[str], results: List[AlgorithmResult]) -> None:
    """
    Write one csv row per algorithm with :data:`FIELDS`, floats as ``repr``.

    :param stream: where to write.
    :param results: the results.
    """
    writer = csv.writer(stream, lineterminator='\n')
    writer.writerow(FIELDS)
    for result in results:
        record = result_fields(result)
        writer.writerow(['nan' if record[k] is None else repr(record[k]) if
                         isinstance(record[k], float) else record[k] for k in FIELDS])


def write_json(stream: IO[str], results: List[AlgorithmResult], header: Dict[str, Any]) -> None:
    """
    Write one JSON object: the run's header and a list of per-algorithm records.

    :param stream: where to write.
    :param results: the results.
    :param header: model, parameters, dt and ticks of the run.
    """
    records = []
    for result in results:
        record = result_fields(result)
        record.update(summary=result.algorithm.summary, source=result.algorithm.source,
                      error_order=result.algorithm.error_order)
        records.append(record)
    json.dump({**header, 'results': records}, stream, indent=1, allow_nan=False)
    stream.write('\n')


def draw_errors(results: List[AlgorithmResult], title: str) -> Any:
    """
    Return the figure of every algorithm's error angle against time, log scale.

    :param results: the results.
    :param title: the figure title.
    """
    figure = new_figure(10.0, 6.0)
    ax = figure.subplots()
    styles = ['-', '--', '-.', ':']
    for index, result in enumerate(results):
        positive = result.plot_angles > 0.0
        ax.plot(result.plot_times[positive], result.plot_angles[positive],
                styles[index // 10 % len(styles)], linewidth=1.2,
                label=f'{result.algorithm.name} (T = {result.update_interval:g} s)')
    ax.set_yscale('log')
    ax.set_xlabel('t, s')
    ax.set_ylabel('attitude error angle, rad (largest in each window)')
    ax.grid(True, which='both', alpha=0.35)
    ax.legend(fontsize='small', ncol=2, loc='best')
    ax.set_title('Attitude error against exact truth\n' + title)
    return figure


def run(args: argparse.Namespace) -> int:
    """
    Run the algorithms and report; return the exit status.

    :param args: the parsed arguments.
    """
    algorithms = select_algorithms(args.algorithms)
    config = load_config(args, extra={'duration': args.duration})
    ticks = configured_ticks(config, args.duration, 'bench --params config/coning.yaml')
    slowest = max(algorithms, key=lambda a: a.samples)
    if ticks < 2 * slowest.samples:
        raise CommandError(
            f'{ticks} ticks are too few: {slowest.name} needs at least two updates of '
            f'{slowest.samples} ticks; give --duration >= '
            f'{ns_to_seconds(2 * slowest.samples * config.dt_ns):g}')
    duration = ns_to_seconds(ticks * config.dt_ns)
    progress = Progress(ticks, f'bench ({len(algorithms)} algorithms)')
    results = evaluate(config.model, config.timebase(0), ticks, algorithms,
                       progress=progress.update)
    progress.close()
    title = f'{model_title(config)}, {duration:g} s'
    if args.format == 'table':
        write_table(sys.stdout, results, f'quat_ref bench: {title} ({ticks} ticks)')
    elif args.format == 'csv':
        write_csv(sys.stdout, results)
    else:
        write_json(sys.stdout, results, {
            'model': config.model_name, 'parameters': config.model_parameters,
            'dt': ns_to_seconds(config.dt_ns), 'dt_ns': config.dt_ns, 'ticks': ticks,
            'duration': duration})
    if args.plot:
        save_png(draw_errors(results, title), args.plot)
        print(f'wrote {args.plot}', file=sys.stderr)
    return 0
