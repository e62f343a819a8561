"""
``quat_ref allan``: the Allan deviation of an IMU's errors against the error model's closed form.

The input is a bag (``imu/data_raw``; ``truth/imu`` and ``quat_ref/imu_model`` when recorded) or
a run of an error model computed here for a sensor at rest. Per sensor and axis: the overlapping
Allan deviation (allantools ``oadev``) of the cumulative error, the closed form of
:mod:`quat_ref_node.core.imu.allan_variance` with the band the measured curve falls in at
``--confidence`` (Greenhall's equivalent degrees of freedom and the chi-square interval of NIST
SP 1065), and the coefficients N, B and K read off the measured curve.
"""

import argparse
import json
import math
import sys
from typing import Any, Dict, IO, List, Optional, Tuple

import numpy
from numpy.typing import NDArray

from . import CommandError, EXIT_STATUS
from .common import (add_error_options, add_front_end_options, add_output_option, MAX_TICKS,
                     Progress)
from ..core.algebra.timebase import duration_ticks, ns_to_seconds, seconds_to_ns
from ..core.errors import ParameterError, require_real
from ..core.imu.allan_analysis import (allantools_module, analyse, AXES, ErrorSeries,
                                       realised_response, SENSOR_NAMES, SensorCurves,
                                       simulate_at_rest, varies)
from ..formats.files import file_name
from ..formats.topics import absolute_name, TOPICS
from ..parameters import SPECS

Array = NDArray[numpy.float64]

#: Unit of each sensor's Allan deviation, and the name of what it measures.
DEVIATION_UNITS = {'gyro': 'rad/s', 'accel': 'm/s^2'}
COEFFICIENTS = (('N', 'noise_density'), ('B', 'bias_instability'), ('K', 'random_walk'))
DEFAULT_CONFIDENCE = 0.95
#: The fewest ticks analysed (the most: MAX_TICKS).
MIN_TICKS = 100
#: The bag's topics read by default, as the virtual gyro publishes them.
IMU_TOPIC, TRUTH_TOPIC, IMU_MODEL_TOPIC = map(absolute_name, ('imu', 'truth_imu', 'imu_model'))
#: With a front end, the noiseless output the errors act on, and the model description.
FRONT_END_TOPIC, MODEL_TOPIC = map(absolute_name, ('front_end', 'model'))
IMU_TYPE, STRING_TYPE = TOPICS['imu'][1], TOPICS['imu_model'][1]
#: The fields of an Imu analysed: the rate and the specific force.
RATE, FORCE = ('angular_velocity',), ('linear_acceleration',)


def register(subparsers: argparse._SubParsersAction) -> None:
    """
    Add the ``allan`` subcommand.

    :param subparsers: the ``quat_ref`` subparsers.
    """
    parser = subparsers.add_parser(
        'allan', help="Allan deviation of an IMU's errors against the error model's closed form",
        description='Compute the overlapping Allan deviation of the errors of a gyro and an '
                    'accelerometer, per axis, at 10 averaging times tau per decade up to a '
                    'tenth of the record, and read the noise coefficients off it: N (the -1/2 '
                    'slope at tau = 1 s), B (the flat minimum / 0.6643, IEEE 952) and K (the '
                    '+1/2 slope at tau = 3 s), in SI and datasheet units. Input: a BAG, whose '
                    f'{IMU_TOPIC} rates and specific forces are integrated over their stamps '
                    f'(evenly spaced); the truth {TRUTH_TOPIC} is subtracted if the bag has it, '
                    'else the curve includes the motion, exact only for a sensor at rest. With '
                    f'the error model description on {IMU_MODEL_TOPIC} (or for a run), the '
                    "model's closed form is drawn with the band in which the measured curve "
                    'falls with probability --confidence (Greenhall equivalent degrees of '
                    'freedom, chi-square; NIST SP 1065), and the response of its realised scale '
                    'factors, misalignment and g-sensitivity to the true motion is subtracted '
                    'too. Or a run: --error-model PRESET '
                    'simulates that error model for a sensor at rest, level (specific force +g '
                    'on z), and analyses measured - exact truth.',
        epilog=f'Exit status: 0 on success, {EXIT_STATUS}. Examples: quat_ref allan '
               '--error-model tactical --error-seed 7 --dt 0.01 --duration 36000 --plot '
               'tactical.png --report tactical.json; quat_ref allan run_bag --plot bag.png')
    parser.add_argument('bag', nargs='?', metavar='BAG',
                        help='the bag folder (with metadata.yaml); or give --error-model')
    add_run_options(parser)
    bag = parser.add_argument_group('bag')
    bag.add_argument('--imu-topic', default=IMU_TOPIC, metavar='TOPIC',
                     help=f'the measured IMU, {IMU_TYPE} (default: %(default)s)')
    bag.add_argument('--truth-topic', default=TRUTH_TOPIC, metavar='TOPIC',
                     help=f'the exact IMU at the same stamps, {IMU_TYPE}, subtracted when '
                          'present (default: %(default)s)')
    bag.add_argument('--imu-model-topic', default=IMU_MODEL_TOPIC, metavar='TOPIC',
                     help='the error model description (JSON in std_msgs/String) for the '
                          'closed form (default: %(default)s)')
    output = parser.add_argument_group('output')
    output.add_argument('--confidence', type=float, default=DEFAULT_CONFIDENCE, metavar='P',
                        help='probability of the band around the closed form, in (0, 1) '
                             '(default: %(default)s)')
    add_output_option(output, '--plot', metavar='FILE.png',
                      help='draw the curves, log-log, as PNG')
    add_output_option(output, '--report', metavar='FILE.json',
                      help='write every number as JSON')
    parser.set_defaults(handler=run)


# --- A run: the shared error options, and its tick length and span.

def add_run_options(parser: argparse.ArgumentParser) -> None:
    """
    Add the error model's options (as ``quat_ref bag``), ``--dt`` and ``--duration`` (a run).

    :param parser: the subcommand's parser.
    """
    add_error_options(parser)
    add_front_end_options(parser)
    group = parser.add_argument_group('run', 'Simulate the error model instead of reading a '
                                      'bag.')
    group.add_argument('--dt', type=float, default=SPECS['dt'].default, metavar='S',
                       help='tick length, s, rounded to integer ns (default: %(default)s)')
    group.add_argument('--duration', type=float, default=3600.0, metavar='S',
                       help='simulated time, s (default: %(default)s)')


def run_settings(args: argparse.Namespace) -> Tuple[Any, int, int, Any]:
    """
    Return the error model, the tick length (ns), the tick count and the front ends of a run.

    :param args: the parsed arguments.
    :raises ParameterError: naming the option of a bad value.
    """
    from ..parameters import check_value, ERROR_PARAMETERS, error_spec, FRONT_END_PARAMETERS
    from ..parameters.front_end_rows import front_end_settings

    given = {row.name: getattr(args, row.name) for row in ERROR_PARAMETERS
             if getattr(args, row.name) is not None}
    checked = {name: check_value(name, value) for name, value in given.items()}
    spec = error_spec(checked)
    if spec.error_model == 'none':
        raise ParameterError('--error-model', 'none', 'a preset, or custom with terms: the '
                             'errors are what quat_ref allan analyses')
    low, high = SPECS['dt'].minimum, SPECS['dt'].maximum
    require_real('--dt', args.dt, low, high, 's')
    dt_ns = seconds_to_ns('--dt', args.dt)
    dt = ns_to_seconds(dt_ns)
    allowed = (f'a span of {MIN_TICKS} to {MAX_TICKS:,} ticks at dt = {dt:g} s, that is '
               f'{MIN_TICKS * dt:g} to {MAX_TICKS * dt:g} s (raise --dt for a longer span)')
    try:
        ticks = duration_ticks(require_real('--duration', args.duration, 0.0), dt_ns)
    except ParameterError:
        raise ParameterError('--duration', args.duration, allowed) from None
    if not MIN_TICKS <= ticks <= MAX_TICKS:
        raise ParameterError('--duration', args.duration, allowed)
    rows = {row.name: check_value(row.name, getattr(args, row.name))
            for row in FRONT_END_PARAMETERS if getattr(args, row.name) is not None}
    front_end = front_end_settings({**checked, **rows}, dt_ns) if rows else None
    return spec, dt_ns, ticks, front_end


# --- What is analysed.

def series_from_run(args: argparse.Namespace) -> ErrorSeries:
    """
    Return the errors of a run of ``--error-model`` (see :func:`simulate_at_rest`).

    :param args: the parsed arguments.
    """
    spec, dt_ns, ticks, front_end = run_settings(args)
    progress = Progress(ticks, 'quat_ref allan: simulating')
    try:
        errors = simulate_at_rest(spec, dt_ns, ticks, progress.update, front_end)
    finally:
        progress.close()
    dt = ns_to_seconds(dt_ns)
    through = '' if front_end is None else (
        ', white noise through the front end of the ' + ' and '.join(front_end.description()))
    return ErrorSeries(
        source=f'run of the {spec.error_model} error model (seed {spec.seed}), dt = {dt:g} s, '
               f'{ticks * dt:g} s ({ticks:,} ticks), sensor at rest and level{through}; '
               'errors = measured - exact truth', dt_ns=dt_ns, errors=errors, spec=spec,
        front_end=front_end)


def _imu_arrays(reader: Any, topic: Any, what: str) -> Tuple[NDArray[numpy.int64], Array, Array]:
    """Return the stamps (ns), rates and specific forces of an Imu topic, in stamp order."""
    progress = Progress(topic.count, f'quat_ref allan: reading {topic.name}')
    try:
        columns = reader.columns(topic, (RATE, FORCE), progress=progress.update)
    finally:
        progress.close()
    if not len(columns.stamps_ns):
        raise CommandError(f'{topic.name} in {reader.path} has no messages ({what})')
    order = numpy.argsort(columns.stamps_ns, kind='stable')
    return (columns.stamps_ns[order], columns.values[RATE][order],
            columns.values[FORCE][order])


def _imu_topic(reader: Any, name: str, option: str) -> Any:
    topic = reader.find_topic(name)
    if topic is None:
        return None
    if topic.msgtype != IMU_TYPE:
        raise CommandError(f'{topic.name} in {reader.path} is {topic.msgtype}, not {IMU_TYPE}; '
                           f'give the IMU topic with {option}')
    return topic


def _error_model(reader: Any, name: str) -> Any:
    """Return the error model description on ``name``, or None if the bag has none."""
    from ..core.imu.error_model import ErrorModelDescription

    topic = reader.find_topic(name)
    if topic is None:
        return None
    if topic.msgtype != STRING_TYPE:
        raise CommandError(f'{topic.name} in {reader.path} is {topic.msgtype}, not '
                           f'{STRING_TYPE}: it cannot hold an error model description '
                           '(--imu-model-topic)')
    for _, message in reader.messages(topic.name):
        try:
            return ErrorModelDescription.from_json(message.data)
        except ParameterError as error:
            raise CommandError(f'{topic.name} in {reader.path} does not hold an error model '
                               f'description: {error}') from None
    return None


def _front_end(reader: Any) -> Any:
    """Return the front ends of the bag's model description, or None (none, or no model)."""
    from ..core.errors import DescriptionError
    from ..core.imu.stream import described_front_end
    from ..core.motion.description import ModelDescription

    topic = reader.find_topic(MODEL_TOPIC)
    if topic is None or topic.msgtype != STRING_TYPE:
        return None
    for _, message in reader.messages(topic.name):
        try:
            return described_front_end(ModelDescription.from_json(message.data))
        except (DescriptionError, ParameterError) as error:
            raise CommandError(f'{topic.name} in {reader.path} does not hold a model '
                               f'description: {error}') from None
    return None


def series_from_bag(args: argparse.Namespace) -> ErrorSeries:
    """
    Return the errors of a bag's IMU: its rates and forces times the stamps' spacing.

    :param args: the parsed arguments.
    :raises CommandError: for a missing topic, stamps not evenly spaced, or a truth that does
        not match the IMU's stamps.
    """
    from ..formats import bags

    notes = []
    try:
        with bags.BagReader(args.bag) as reader:
            topic = _imu_topic(reader, args.imu_topic, '--imu-topic')
            if topic is None:
                listing = ', '.join(f'{t.name} ({t.msgtype})'
                                    for t in reader.topics().values()) or 'none'
                raise CommandError(f'{args.bag} has no topic {args.imu_topic} (--imu-topic); '
                                   f'its topics: {listing}')
            stamps, rates, forces = _imu_arrays(reader, topic, 'no IMU samples to analyse')
            front_end = _front_end(reader)
            truth_name = args.truth_topic
            if front_end is not None and truth_name == TRUTH_TOPIC \
                    and reader.find_topic(FRONT_END_TOPIC) is not None:
                # The errors act on the front end's noiseless output: it is their truth.
                truth_name = FRONT_END_TOPIC
                notes.append(f'a front end: the truth is its noiseless output, {truth_name}')
            truth_topic = _imu_topic(reader, truth_name, '--truth-topic')
            truth = None if truth_topic is None else _imu_arrays(reader, truth_topic,
                                                                 'no truth to subtract')
            description = _error_model(reader, args.imu_model_topic)
    except bags.BagError as error:
        raise CommandError(str(error)) from None
    if len(stamps) < MIN_TICKS:
        raise CommandError(f'{topic.name} has {len(stamps)} messages; the Allan deviation '
                           f'needs at least {MIN_TICKS}')
    if len(stamps) > MAX_TICKS:
        notes.append(f'{topic.name} has {len(stamps):,} messages: the first {MAX_TICKS:,} are '
                     'analysed')
        stamps, rates, forces = stamps[:MAX_TICKS], rates[:MAX_TICKS], forces[:MAX_TICKS]
    dt_ns = _even_spacing(topic.name, stamps)
    if description is None:
        notes.append(f'no {args.imu_model_topic} in the bag (--imu-model-topic): no closed form '
                     'to compare with')
    elif description.dt_ns != dt_ns:
        raise CommandError(f'the error model on {args.imu_model_topic} has dt_ns = '
                           f'{description.dt_ns}, but the stamps of {topic.name} are {dt_ns} ns '
                           'apart')
    if truth is None:
        what = 'measured (no truth)'
        notes.append(f'no {args.truth_topic} in the bag (--truth-topic): the curves include the '
                     'motion; they show the errors alone only for a sensor at rest')
    else:
        true_rates, true_forces = _truth_at(truth_topic.name, stamps, truth)
        rates, forces = rates - true_rates, forces - true_forces
        what = 'measured - truth'
        if description is not None:
            # The realised scale factors, misalignment and g-sensitivity times the motion are
            # deterministic: removed, the curves hold what the closed form describes.
            gyro, accel = description.realised['gyro'], description.realised['accel']
            rates = rates - realised_response(gyro, true_rates) - true_forces @ numpy.transpose(
                gyro.g_sensitivity)
            forces = forces - realised_response(accel, true_forces)
            what = ('measured - truth - (T - I) truth - G f, with the realised scale factors, '
                    'misalignment T - I and g-sensitivity G')
        elif varies(true_rates) or varies(true_forces):
            notes.append('without the error model description, scale factor and misalignment '
                         'errors times the motion stay in the curves')
    spec = None if description is None else description.spec
    dt = ns_to_seconds(dt_ns)
    errors = {'gyro': rates * dt, 'accel': forces * dt}
    return ErrorSeries(source=f'bag {file_name(args.bag)}: {topic.name}, {len(stamps):,} '
                              f'samples, dt = {dt:g} s ({dt * len(stamps):g} s); {what}',
                       dt_ns=dt_ns, errors=errors, spec=spec, notes=notes,
                       front_end=front_end)


def _even_spacing(name: str, stamps: NDArray[numpy.int64]) -> int:
    """Return the stamps' spacing, ns; refuse stamps that are not evenly spaced."""
    steps = numpy.diff(stamps)
    spacing = int(steps[0])
    uneven = numpy.flatnonzero(steps != spacing)
    if spacing <= 0 or len(uneven):
        at = int(uneven[0]) if len(uneven) else 0
        raise CommandError(
            f'the stamps of {name} are not evenly spaced: {int(steps[at])} ns from '
            f'{int(stamps[at])} to {int(stamps[at + 1])} ns, where the first step is {spacing} '
            'ns; the Allan deviation needs every sample (record with reliable QoS and a '
            'KEEP_ALL history)')
    return spacing


def _truth_at(name: str, stamps: NDArray[numpy.int64],
              truth: Tuple[NDArray[numpy.int64], Array, Array]) -> Tuple[Array, Array]:
    """Return the true rates and forces at the IMU's stamps; refuse any stamp missing."""
    truth_stamps, truth_rates, truth_forces = truth
    index = numpy.clip(numpy.searchsorted(truth_stamps, stamps), 0, len(truth_stamps) - 1)
    missing = numpy.flatnonzero(truth_stamps[index] != stamps)
    if len(missing):
        raise CommandError(f'{name} has no message at {len(missing)} of the IMU stamps (the '
                           f'first: {int(stamps[missing[0]])} ns); the truth must have every '
                           'IMU stamp (--truth-topic)')
    return truth_rates[index], truth_forces[index]


# --- The curves.

# --- Output.

def _model_coefficients(terms: Any, axis: int) -> Dict[str, float]:
    """Return the N, B (F / 0.6643) and K of a sensor's terms on one axis."""
    from ..core.imu.error_model import ieee_bias_instability

    return {'noise_density': terms.noise_density[axis],
            'bias_instability': ieee_bias_instability(terms.bias_instability[axis]),
            'random_walk': terms.random_walk[axis]}


def _si_text(sensor: str, name: str, value: Optional[float]) -> str:
    from ..core.imu.allan_variance import SI_UNITS

    return 'not found' if value is None else f'{value:.4g} {SI_UNITS[sensor, name]}'


def _datasheet_text(sensor: str, name: str, value: Optional[float]) -> str:
    from ..core.imu.allan_variance import datasheet_value

    if value is None:
        return 'not found'
    if value == 0.0:
        return '0'
    number, unit = datasheet_value(sensor, name, value)
    return f'{number:.4g} {unit}'


def write_table(stream: IO[str], series: ErrorSeries, curves: List[SensorCurves],
                confidence: float) -> None:
    """
    Write, per sensor and axis, measured and closed form at each decade, and N, B, K.

    :param stream: where to write.
    :param series: the input.
    :param curves: the curves.
    :param confidence: the band's probability.
    """
    percent = f'{100.0 * confidence:g} %'
    lines = [f'quat_ref allan: {series.source}',
             'Allan deviation of the cumulative increments (allantools oadev), 10 taus per decade '
             'up to T/10']
    if any(curve.closed is not None for curve in curves):
        lines.append(f"closed form: the error model's terms (docs/sensor_errors.md); band: "
                     f'where the measured value falls with {percent} probability (Greenhall '
                     'edf, chi-square)')
    for curve in curves:
        decades = numpy.flatnonzero(numpy.log10(curve.factors) % 1.0 == 0.0)
        for axis, name in enumerate(AXES):
            lines += ['', f'{SENSOR_NAMES[curve.sensor]} {name}: Allan deviation, '
                          f'{DEVIATION_UNITS[curve.sensor]}']
            header = f'{"tau, s":>10} {"measured":>10}'
            if curve.closed is not None:
                header += f' {"closed form":>11}  {percent + " band":<22} in band'
            lines.append(header)
            inside = None
            if curve.closed is not None:
                measured = curve.measured[:, axis]
                inside = ((curve.band_low[:, axis] <= measured)
                          & (measured <= curve.band_high[:, axis]))
            for row in decades:
                text = f'{curve.taus[row]:>10g} {curve.measured[row, axis]:>10.4g}'
                if inside is not None:
                    low, high = curve.band_low[row, axis], curve.band_high[row, axis]
                    text += (f' {curve.closed[row, axis]:>11.4g}  {low:>9.4g} .. {high:<9.4g} '
                             + ('yes' if inside[row] else 'NO'))
                lines.append(text)
            if inside is not None:
                lines.append(f'{len(inside) - numpy.count_nonzero(inside)} of {len(inside)} '
                             'taus outside the band (expected: about '
                             f'{100.0 * (1.0 - confidence):g} %; neighbouring taus are '
                             'correlated)')
            lines += _coefficient_lines(series, curve, axis)
    if series.notes:
        lines.append('')
        lines += [f'note: {note}' for note in series.notes]
    stream.write('\n'.join(lines) + '\n')


def _coefficient_lines(series: ErrorSeries, curve: SensorCurves, axis: int) -> List[str]:
    model = (None if series.spec is None else
             _model_coefficients(getattr(series.spec, curve.sensor), axis))
    columns = ['', 'measured', '', 'tau range, s']
    if curve.closed_coefficients is not None:
        columns.append('closed form')
    if model is not None:
        columns.append('model')
    rows = [columns]
    for symbol, name in COEFFICIENTS:
        fitted = getattr(curve.coefficients[axis], name)
        value = None if fitted is None else fitted.value
        row = [symbol, _si_text(curve.sensor, name, value),
               '' if fitted is None else _datasheet_text(curve.sensor, name, value),
               '' if fitted is None else f'{fitted.tau_min:.3g} .. {fitted.tau_max:.3g}']
        if curve.closed_coefficients is not None:
            closed = getattr(curve.closed_coefficients[axis], name)
            row.append(_datasheet_text(curve.sensor, name, closed and closed.value))
        if model is not None:
            row.append(_datasheet_text(curve.sensor, name, model[name]))
        rows.append(row)
    widths = [max(len(row[column]) for row in rows) for column in range(len(columns))]
    return ['  ' + '  '.join(text.ljust(width) for text, width in zip(row, widths)).rstrip()
            for row in rows]


def _finite(values: Optional[Array]) -> Any:
    if values is None:
        return None
    return [[None if not math.isfinite(v) else float(v) for v in row] for row in values.tolist()]


def _coefficient_record(sensor: str, coefficients: Any) -> Dict[str, Any]:
    from ..core.imu.allan_variance import datasheet_value, SI_UNITS

    record = {}
    for symbol, name in COEFFICIENTS:
        fitted = getattr(coefficients, name)
        if fitted is None:
            record[symbol] = None
            continue
        value, unit = datasheet_value(sensor, name, fitted.value)
        record[symbol] = {'value': fitted.value, 'unit': SI_UNITS[sensor, name],
                          'datasheet_value': value, 'datasheet_unit': unit,
                          'tau_min_s': fitted.tau_min, 'tau_max_s': fitted.tau_max,
                          'points': fitted.points}
    return record


def report_document(series: ErrorSeries, curves: List[SensorCurves],
                    confidence: float) -> Dict[str, Any]:
    """
    Return every number of the analysis as a JSON-ready document.

    :param series: the input.
    :param curves: the curves.
    :param confidence: the band's probability.
    """
    sensors = {}
    for curve in curves:
        entry: Dict[str, Any] = {
            'deviation_unit': DEVIATION_UNITS[curve.sensor], 'axes': list(AXES),
            'averaging_factors': curve.factors.tolist(), 'taus_s': curve.taus.tolist(),
            'measured': _finite(curve.measured), 'closed_form': _finite(curve.closed),
            'band_low': _finite(curve.band_low), 'band_high': _finite(curve.band_high),
            'alpha': None if curve.alpha is None else curve.alpha.tolist(),
            'edf': _finite(curve.edf),
            'coefficients': {name: _coefficient_record(curve.sensor, coefficients)
                             for name, coefficients in zip(AXES, curve.coefficients)}}
        if curve.closed_coefficients is not None:
            entry['closed_form_coefficients'] = {
                name: _coefficient_record(curve.sensor, coefficients)
                for name, coefficients in zip(AXES, curve.closed_coefficients)}
        sensors[curve.sensor] = entry
    return {'source': series.source, 'dt_ns': series.dt_ns,
            'ticks': len(next(iter(series.errors.values()))), 'confidence': confidence,
            'error_model': None if series.spec is None else series.spec.as_dict(),
            'sensors': sensors, 'notes': list(series.notes)}


def plot(curves: List[SensorCurves], series: ErrorSeries, confidence: float,
         path: str) -> None:
    """
    Write the log-log figure: a panel per sensor.

    :param curves: the curves.
    :param series: the input (for the title).
    :param confidence: the band's probability.
    :param path: the PNG file.
    """
    from ..formats.figures import draw_allan, save_png

    save_png(draw_allan(curves, series.source, confidence, AXES, DEVIATION_UNITS, SENSOR_NAMES),
             path)


def run(args: argparse.Namespace) -> int:
    """
    Analyse a bag or a run; return 0.

    :param args: the parsed arguments.
    """
    from ..formats.files import atomic_output

    confidence = require_real('--confidence', args.confidence, 0.0, 1.0)
    if not 0.0 < confidence < 1.0:
        raise ParameterError('--confidence', args.confidence, 'a probability in (0, 1)')
    if (args.bag is None) == (args.error_model is None):
        raise CommandError('give either a BAG to analyse or --error-model PRESET to simulate '
                           'one (see quat_ref allan --help)' if args.bag is None else
                           'give either a BAG or --error-model PRESET, not both')
    allantools_module()
    if args.plot:
        from ..formats.figures import require_matplotlib

        require_matplotlib('--plot')
    series = series_from_bag(args) if args.bag is not None else series_from_run(args)
    curves = analyse(series, confidence,
                     lambda axes: Progress(axes, 'quat_ref allan: Allan deviations (axes)'))
    if not curves:
        raise CommandError('neither sensor has an error to analyse: '
                           + '; '.join(series.notes))
    write_table(sys.stdout, series, curves, confidence)
    if args.report:
        with atomic_output(args.report) as stream:
            json.dump(report_document(series, curves, confidence), stream, indent=1)
            stream.write('\n')
        print(f'report: {args.report}')
    if args.plot:
        plot(curves, series, confidence, args.plot)
        print(f'plot: {args.plot}')
    return 0
