"""
``quat_ref bench``: run strapdown algorithms on exact increments and tabulate their errors.

With a sensor timing (``timing.*``) the attitude algorithms read the delivered messages: each
sample's exact mean rate times its stamp interval, scored against the exact attitude at the
stamps (docs/timing.md §11).

With a band-limited front end (``front_end.*``, docs/front_end.md) the algorithms read its
exact noiseless output (the gyro's for the attitude algorithms, both for ``--strapdown``),
scored against the exact truth: the error then holds the filter's pseudo-coning
(docs/front_end.md §10).

The attitude algorithms by default; with ``--strapdown``, the velocity and position algorithms
of :mod:`quat_ref_node.core.estimators.strapdown` on the exact increments and velocity
increments of the configured navigation-grade motion (docs/model.md §12, §15).
"""

import argparse
import csv
import importlib.metadata
import json
import math
import sys
from typing import Any, Dict, IO, Iterable, Iterator, List, Sequence, Tuple

import numpy

from . import CommandError, EXIT_STATUS
from .common import (add_config_options, add_output_option, configured_ticks, load_config,
                     load_configured, model_title, Progress)
from ..core.algebra.timebase import ns_to_seconds
from ..core.errors import ParameterError
from ..core.estimators.attitude import (AlgorithmResult, ALGORITHMS, evaluate, INCREMENTS,
                                        select_algorithms, select_named)
from ..core.estimators.library_adapters import ADAPTERS
from ..core.estimators.strapdown import (evaluate_strapdown, LocalFrame, NavigationStates,
                                         select_strapdown, STRAPDOWN_ALGORITHMS, StrapdownResult)
from ..core.imu.stream import ImuStream
from ..core.motion.navigation import NavigationMotion
from ..formats.figures import draw_errors, require_matplotlib, save_png

FORMATS = ('table', 'csv', 'json')

#: The per-algorithm fields of csv and json, in order.
FIELDS = ['algorithm', 'samples', 'update_interval_s', 'updates',
          'max_error_x', 'max_error_y', 'max_error_z', 'max_angle',
          'final_error_x', 'final_error_y', 'final_error_z', 'final_angle',
          'drift_x', 'drift_y', 'drift_z', 'drift_norm', 'angle_drift', 'max_norm_error']

#: The per-algorithm fields of csv and json with ``--strapdown``, in order: errors are estimate
#: minus truth in the reference frame, velocity m/s, position m, attitude rad.
STRAPDOWN_FIELDS = ['algorithm', 'samples', 'update_interval_s', 'updates',
                    *(f'{kind}_{quantity}_error_{axis}'
                      for quantity in ('velocity', 'position') for kind in ('max', 'final')
                      for axis in 'xyz'),
                    'final_velocity_error_norm', 'final_position_error_norm',
                    'velocity_drift_x', 'velocity_drift_y', 'velocity_drift_z',
                    'position_drift_x', 'position_drift_y', 'position_drift_z',
                    'max_attitude_angle', 'final_attitude_angle']

#: The per-filter metrics of ``--filters``, the campaign's (rad, rad/s), in the table's order.
FILTER_METRICS = ('rms_rad', 'max_rad', 'final_rad', 'tilt_rms_rad', 'yaw_rms_rad',
                  'drift_rad_per_s')


def register(subparsers: argparse._SubParsersAction) -> None:
    """
    Add the ``bench`` subcommand.

    :param subparsers: the ``quat_ref`` subparsers.
    """
    names = ', '.join(ALGORITHMS)
    strapdown_names = ', '.join(STRAPDOWN_ALGORITHMS)
    parser = subparsers.add_parser(
        'bench', help='run attitude algorithms against exact truth and tabulate their errors',
        description='Feed the exact increments of a reference model (or, for the *_rate '
                    'integrators, its body rate at the tick instants) to strapdown attitude '
                    'algorithms started from the true attitude, and report per algorithm '
                    'the largest and the final attitude error (body-frame rotation vector of '
                    'conj(truth) o estimate, rad, per axis and its angle) and the drift (the '
                    'least-squares slope of the error against time, rad/s). With --strapdown, '
                    'run the velocity and position algorithms instead, on the exact angular '
                    'and velocity increments of the navigation-grade motion of the params file '
                    '(earth_rate, latitude, translation, lever_arm, mounting_rpy, ...; without '
                    'them the body pivots in place), started from the true IMU state, and '
                    'report per algorithm the largest, final and drift of the velocity (m/s) '
                    'and position (m) errors, estimate minus truth in the reference frame, and '
                    'the attitude error angle (rad).',
        epilog=f'Exit status: 0 on success, {EXIT_STATUS}. Example: quat_ref bench --params '
               'config/coning.yaml --algorithms rotvec1,rotvec2,rotvec3 --duration 10 --plot '
               'errors.png; quat_ref bench --params nav.yaml --strapdown all --duration 60. '
               'Algorithms: ' + names + '. Velocity / position algorithms: '
               + strapdown_names + '.')
    add_config_options(parser)
    options = parser.add_argument_group('benchmark')
    options.add_argument('--algorithms', metavar='LIST',
                         help='comma-separated algorithms, or all (default: all): ' + names)
    options.add_argument('--strapdown', metavar='LIST',
                         help='run these velocity / position algorithms (comma-separated, or '
                              'all) instead of the attitude algorithms: ' + strapdown_names)
    options.add_argument('--duration', type=float, metavar='S',
                         help="simulated time, s (default: the params file's duration)")
    options.add_argument('--format', choices=FORMATS, default='table',
                         help='table: for reading; csv, json: full float64 precision '
                              '(default: %(default)s)')
    options.add_argument('--filters', metavar='LIST',
                         help="also run these libraries' attitude filters (comma-separated, "
                              'or all: ' + ', '.join(ADAPTERS) + ') on the exact gyro and '
                              'accelerometer, from the true attitude with default gains, and '
                              'report their error angles as quat_ref montecarlo scores a run '
                              "(docs/estimators.md; the 'estimators' extra)")
    add_output_option(options, '--plot', metavar='FILE.png',
                      help='also draw the error angle of every algorithm against time '
                      '(log scale; not with --strapdown)')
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


def write_csv(stream: IO[str], records: Iterable[Dict[str, Any]], fields: Sequence[str]) -> None:
    """
    Write one csv row per algorithm's record, floats as ``repr`` (None as ``nan``).

    :param stream: where to write.
    :param records: each algorithm's fields by name (:func:`result_fields`,
        :func:`strapdown_fields`).
    :param fields: the columns, in order (:data:`FIELDS`, :data:`STRAPDOWN_FIELDS`).
    """
    writer = csv.writer(stream, lineterminator='\n')
    writer.writerow(fields)
    for record in records:
        writer.writerow(['nan' if record[k] is None else repr(record[k]) if
                         isinstance(record[k], float) else record[k] for k in fields])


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


def strapdown_fields(result: StrapdownResult) -> Dict[str, Any]:
    """
    Return one velocity / position algorithm's result as the record of :data:`STRAPDOWN_FIELDS`.

    :param result: the result (NaN as None).
    """
    values = [result.algorithm.name, result.algorithm.samples, result.update_interval,
              result.updates, *result.max_velocity_error, *result.final_velocity_error,
              *result.max_position_error, *result.final_position_error,
              float(numpy.linalg.norm(result.final_velocity_error)),
              float(numpy.linalg.norm(result.final_position_error)), *result.velocity_drift,
              *result.position_drift, result.max_attitude_angle,
              float(numpy.linalg.norm(result.final_attitude_error))]
    return {k: (None if not math.isfinite(float(v)) else float(v))
            if not isinstance(v, (str, int)) else v for k, v in zip(STRAPDOWN_FIELDS, values)}


def write_strapdown_table(stream: IO[str], results: List[StrapdownResult], heading: str) -> None:
    """
    Write the velocity / position report: four sections, one row per algorithm, then the best.

    :param stream: where to write.
    :param results: the results.
    :param heading: the first lines (model, motion, tick, duration).
    """
    records = [strapdown_fields(r) for r in results]
    lines = [heading, 'error = estimate - truth, reference frame (ENU); attitude error = angle '
             'of conj(truth) o estimate', '']
    sections = [('max |velocity error|, m/s', 'max_velocity_error_', None),
                ('final velocity error, m/s', 'final_velocity_error_',
                 'final_velocity_error_norm'),
                ('max |position error|, m', 'max_position_error_', None),
                ('final position error, m', 'final_position_error_', 'final_position_error_norm')]
    for title, prefix, norm in sections:
        lines.append(f'{title:<30}{"x":>10}{"y":>10}{"z":>10}' + ('' if norm is None else
                                                                  f'{"|error|":>10}'))
        for record in records:
            label = f'{record["algorithm"]} (T={record["update_interval_s"]:g} s)'
            numbers = ' '.join(_number(record[prefix + axis]) for axis in 'xyz')
            lines.append(f'{label:<30} {numbers}' + ('' if norm is None else
                                                     f' {_number(record[norm])}'))
        lines.append('')
    lines.append(f'{"attitude error angle, rad":<30}{"max":>10}{"final":>10}')
    for record in records:
        lines.append(f'{record["algorithm"]:<30} {_number(record["max_attitude_angle"])} '
                     f'{_number(record["final_attitude_angle"])}')
    lines.append('')
    for what, key, unit in (('velocity', 'final_velocity_error_norm', 'm/s'),
                            ('position', 'final_position_error_norm', 'm')):
        known = [r for r in records if r[key] is not None]
        if known:
            best = min(known, key=lambda r: r[key])
            lines.append(f'smallest final {what} error: {best["algorithm"]} ({best[key]:.2e} '
                         f'{unit})')
    stream.write('\n'.join(lines) + '\n')


def filter_runs(args: argparse.Namespace, config: Any, values: Dict[str, Any], ticks: int
                ) -> List[Any]:
    """
    Return the campaign runs of the library filters of ``--filters``, checked before any runs.

    A filter's run is the campaign's (:class:`~quat_ref_node.core.campaign.runs.RunSpec`) of
    the bench's motion with exact sensors (the grade ``none``, seed 0) and the ideal timing,
    so that its figures are those ``quat_ref montecarlo`` gives for it.

    :param args: the parsed arguments.
    :param config: the configuration (:class:`~quat_ref_node.parameters.GyroConfig`).
    :param values: the values it was resolved from (:func:`~.common.load_configured`).
    :param ticks: the run's ticks.
    :raises CommandError: with a timing or front end, without gravity, or for an unknown or
        missing library.
    """
    from ..core.campaign.campaign_file import library_estimator, parse_errors
    from ..core.campaign.runs import CampaignError, RunSpec

    if config.timing is not None or config.front_end is not None:
        raise CommandError('--filters runs the filters on the exact IMU at its ticks: leave out '
                           'the timing.* and front_end.* parameters (a campaign sweeps them: '
                           'docs/montecarlo.md)')
    if config.modelled_gravity is None:
        raise CommandError('--filters: the filters correct their tilt with the accelerometer: '
                           'give the motion a gravity (gravity: in the params file), not 0')
    try:
        names = select_named(args.filters, {name: name for name in ADAPTERS})
        estimators = [library_estimator('--filters', name) for name in names]
    except (CampaignError, ParameterError) as error:
        raise CommandError(f'--filters: {error}') from None
    motion_values = tuple(sorted(values.items()))
    exact = parse_errors(['none'])[0]
    return [RunSpec(motion='bench', motion_values=motion_values, grade=exact.name,
                    errors=exact.errors, seed=0, duration=ns_to_seconds(ticks * config.dt_ns),
                    estimator=estimator) for estimator in estimators]


def run_filters(runs: List[Any]) -> List[Dict[str, Any]]:
    """
    Compute the filters' runs (:func:`filter_runs`); return their records.

    :param runs: the runs.
    :raises CommandError: if a filter fails.
    """
    from ..core.campaign.computation import compute_run
    from ..parameters import resolve

    progress = Progress(len(runs), f'bench --filters ({len(runs)} filters)')
    records = []
    for spec in runs:
        row = compute_run(spec, resolve).row
        name = spec.estimator.name
        if row['status'] != 'ok':
            raise CommandError(f'--filters: {name} failed: {row["message"]}')
        package = ADAPTERS[name][1]
        records.append({'filter': name, 'library': package,
                        'version': importlib.metadata.version(package),
                        'estimates': row['estimates'],
                        **{k: None if not math.isfinite(row[k]) else row[k]
                           for k in FILTER_METRICS}})
        progress.update(len(records))
    progress.close()
    return records


def write_filter_table(stream: IO[str], records: List[Dict[str, Any]]) -> None:
    """
    Write the library filters' section of the report: one row per filter, then the best.

    :param stream: where to write.
    :param records: the filters' records (:func:`run_filters`).
    """
    lines = ['', 'library filters on the exact gyro and accelerometer, from the true attitude, '
             "each library's default gains (docs/estimators.md)",
             'error angle of conj(truth) o estimate at every tick, as quat_ref montecarlo scores '
             'a run; drift = its least-squares slope against time', '',
             f'{"error angle, rad":<26}{"rms":>10}{"max":>10}{"final":>10}{"tilt rms":>10}'
             f'{"yaw rms":>10}{"drift/s":>10}']
    for record in records:
        label = f'{record["filter"]} ({record["library"]} {record["version"]})'
        lines.append(f'{label:<26} '
                     + ' '.join(_number(record[metric]) for metric in FILTER_METRICS))
    known = [r for r in records if r['rms_rad'] is not None]
    if known:
        best = min(known, key=lambda r: r['rms_rad'])
        lines.append(f'smallest rms error of the filters: {best["filter"]} '
                     f'({best["rms_rad"]:.2e} rad)')
    stream.write('\n'.join(lines) + '\n')


def check_enough_ticks(ticks: int, algorithms: Sequence[Any], dt_ns: int) -> None:
    """
    Refuse a run too short for two updates of the algorithm with the most samples per update.

    :param ticks: the run's ticks.
    :param algorithms: the chosen algorithms (each with ``name`` and ``samples``).
    :param dt_ns: the tick length, ns.
    :raises CommandError: saying the --duration that is enough.
    """
    slowest = max(algorithms, key=lambda a: a.samples)
    if ticks < 2 * slowest.samples:
        raise CommandError(
            f'{ticks} ticks are too few: {slowest.name} needs at least two updates of '
            f'{slowest.samples} ticks; give --duration >= '
            f'{ns_to_seconds(2 * slowest.samples * dt_ns):g}')


def bench_motion(config: Any) -> NavigationMotion:
    """
    Return the configured navigation-grade motion, or the model pivoting in place.

    :param config: the configuration (:class:`~quat_ref_node.parameters.GyroConfig`).
    """
    if config.motion is not None:
        return config.motion
    return NavigationMotion(config.model, gravity=config.gravity)


def imu_truth(motion: NavigationMotion, dt_ns: int) -> Any:
    """
    Return ``truth(ticks) -> NavigationStates``: the IMU's exact state at tick ends.

    Attitude of the IMU frame, velocity and position of the IMU (the body point plus the lever
    arm), reference frame, as
    :func:`~quat_ref_node.core.estimators.strapdown.evaluate_strapdown` takes.

    :param motion: the motion.
    :param dt_ns: the tick length, ns.
    """
    def truth(ticks: Sequence[int]) -> NavigationStates:
        states = motion.truth_at_stamps(numpy.asarray(ticks, dtype=numpy.int64) * dt_ns, 0,
                                        dt_ns)
        positions, velocities = motion.imu_motion(states)
        return NavigationStates(states.imu_quaternion, velocities, positions)
    return truth


def motion_increments(config: Any, motion: NavigationMotion, ticks: int, progress: Progress
                      ) -> Iterator[Tuple[numpy.ndarray, numpy.ndarray]]:
    """
    Yield the exact ``(increments, velocity increments)`` of ticks 1 ... ticks, block by block.

    With a front end, a filtered sensor's are its noiseless output's: the increments, and the
    output force times the tick (for an integrating output, the filtered ``dv`` itself).

    :param config: the configuration (its model, tick length and front end).
    :param motion: the motion (:func:`bench_motion`).
    :param ticks: the last tick.
    :param progress: reports ticks done.
    """
    front_end = config.front_end
    stream = ImuStream.of(config.model, config.timebase(0), motion=motion, front_end=front_end)
    dt = ns_to_seconds(config.dt_ns)
    for block in stream.blocks(1, ticks):
        truth = block.truth
        if front_end is None:
            yield truth.increments, truth.navigation.delta_velocity
        else:
            sensed = block.sensed
            yield sensed.increments, (truth.navigation.delta_velocity if front_end.accel is None
                                      else sensed.specific_force * dt)
        progress.update(block.first - 1 + block.count)


def motion_title(motion: NavigationMotion) -> str:
    """
    Return the navigation part of the heading: translation, Earth rate, lever arm, mounting.

    :param motion: the motion.
    """
    parameters = ', '.join(f'{name} = {value}' for name, value in
                           motion.translation.parameters().items())
    earth = (f'Earth rate at latitude {motion.latitude:g} rad' if motion.earth_rate
             else 'no Earth rate')
    return (f'translation {motion.translation.preset} ({parameters}), {earth}, g = '
            f'{motion.gravity:g} m/s^2, lever arm {list(motion.lever_arm)} m, mounting '
            f'{list(motion.mounting)}')


def run_strapdown(args: argparse.Namespace) -> int:
    """
    Run the velocity / position algorithms of ``--strapdown`` and report; return 0.

    :param args: the parsed arguments.
    """
    if args.algorithms is not None:
        raise CommandError('--algorithms chooses attitude algorithms and --strapdown velocity / '
                           'position algorithms: give one of them')
    if args.plot:
        raise CommandError('--plot draws the attitude algorithms: leave it out with '
                           '--strapdown (the table, csv and json report the errors)')
    if args.filters is not None:
        raise CommandError('--filters runs attitude filters beside the attitude algorithms: '
                           'leave it out with --strapdown')
    try:
        algorithms = select_strapdown(args.strapdown)
    except ParameterError as error:
        raise CommandError(f'--strapdown: {error}') from None
    config = load_config(args, extra={'duration': args.duration})
    config.require_ideal_timing('quat_ref bench --strapdown')
    ticks = configured_ticks(config, args.duration, 'bench --params config/navigation.yaml')
    check_enough_ticks(ticks, algorithms, config.dt_ns)
    motion = bench_motion(config)
    frame = LocalFrame(numpy.array(motion.earth_rate_vector()),
                       numpy.array([0.0, 0.0, -motion.gravity]))
    truth = imu_truth(motion, config.dt_ns)
    progress = Progress(ticks, f'bench --strapdown ({len(algorithms)} algorithms)')
    results = evaluate_strapdown(algorithms, truth([0]), frame, config.dt_ns,
                                 motion_increments(config, motion, ticks, progress), truth)
    progress.close()
    duration = ns_to_seconds(ticks * config.dt_ns)
    title = f'{model_title(config)}, {duration:g} s'
    if args.format == 'table':
        write_strapdown_table(sys.stdout, results, f'quat_ref bench --strapdown: {title} '
                              f'({ticks} ticks)\n{motion_title(motion)}'
                              + front_end_title(config, ('gyro', 'accel')))
    elif args.format == 'csv':
        write_csv(sys.stdout, map(strapdown_fields, results), STRAPDOWN_FIELDS)
    else:
        records = []
        for result in results:
            records.append({**strapdown_fields(result), 'summary': result.algorithm.summary,
                            'source': result.algorithm.source})
        json.dump({'model': config.model_name, 'parameters': config.model_parameters,
                   'navigation': motion.description(), 'dt': ns_to_seconds(config.dt_ns),
                   'dt_ns': config.dt_ns, 'ticks': ticks, 'duration': duration,
                   **({} if config.front_end is None
                      else {'front_end': config.front_end.description()}),
                   'results': records}, sys.stdout, indent=1, allow_nan=False)
        sys.stdout.write('\n')
    return 0


def timing_title(config: Any) -> str:
    """
    Return the heading's line of the sensor timing, or ``''`` for the ideal one.

    :param config: the configuration (:class:`~quat_ref_node.parameters.GyroConfig`).
    """
    if config.timing is None:
        return ''
    values = ', '.join(f'{name} = {value}' for name, value in config.timing.values().items())
    return (f'\nsensor timing {config.timing_preset} ({values}): the rate of each message x its '
            'stamp interval, scored at the stamps')


def front_end_title(config: Any, sensors: Sequence[str]) -> str:
    """
    Return the heading's line of the front ends the algorithms read, or ``''`` without.

    :param config: the configuration (:class:`~quat_ref_node.parameters.GyroConfig`).
    :param sensors: the sensors whose output the algorithms read (``gyro``, ``accel``).
    """
    summary = '' if config.front_end is None else config.front_end.summary(sensors)
    if not summary:
        return ''
    return ('\nfront end ' + summary + ': the algorithms read its noiseless output '
            '(docs/front_end.md §10), scored against the exact truth')


def run(args: argparse.Namespace) -> int:
    """
    Run the algorithms and report; return the exit status.

    :param args: the parsed arguments.
    """
    if args.strapdown is not None:
        return run_strapdown(args)
    if args.plot:
        require_matplotlib('--plot')
    if args.filters is not None and args.format == 'csv':
        raise CommandError('--format csv writes one table, of the algorithms: with --filters, '
                           'give --format json or table')
    algorithms = select_algorithms('all' if args.algorithms is None else args.algorithms)
    config, values = load_configured(args, extra={'duration': args.duration})
    if config.timing is not None and args.algorithms is None:
        # A message carries no rate at the tick instants: all, with a timing, is all it feeds.
        algorithms = [algorithm for algorithm in algorithms if algorithm.reads == INCREMENTS]
    ticks = configured_ticks(config, args.duration, 'bench --params config/coning.yaml')
    check_enough_ticks(ticks, algorithms, config.dt_ns)
    runs = None if args.filters is None else filter_runs(args, config, values, ticks)
    duration = ns_to_seconds(ticks * config.dt_ns)
    progress = Progress(ticks, f'bench ({len(algorithms)} algorithms)')
    results = evaluate(config.model, config.timebase(0), ticks, algorithms,
                       progress=progress.update, timing=config.timing,
                       front_end=config.front_end)
    progress.close()
    filters = None if runs is None else run_filters(runs)
    title = f'{model_title(config)}, {duration:g} s'
    if args.format == 'table':
        write_table(sys.stdout, results, f'quat_ref bench: {title} ({ticks} ticks)'
                    + timing_title(config) + front_end_title(config, ('gyro',)))
        if filters is not None:
            write_filter_table(sys.stdout, filters)
    elif args.format == 'csv':
        write_csv(sys.stdout, map(result_fields, results), FIELDS)
    else:
        header = {'model': config.model_name, 'parameters': config.model_parameters,
                  'dt': ns_to_seconds(config.dt_ns), 'dt_ns': config.dt_ns, 'ticks': ticks,
                  'duration': duration}
        if config.timing is not None:
            header['timing'] = {'preset': config.timing_preset, **config.timing.values()}
        if config.front_end is not None:
            header['front_end'] = config.front_end.description()
        if filters is not None:
            header['filters'] = filters
        write_json(sys.stdout, results, header)
    if args.plot:
        save_png(draw_errors(results, title), args.plot)
        print(f'wrote {args.plot}', file=sys.stderr)
    return 0
