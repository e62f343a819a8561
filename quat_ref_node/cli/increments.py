"""``quat_ref increments``: exact increments, attitude and specific force per tick."""

import argparse
import sys
from typing import IO, Iterable, List, Tuple, TYPE_CHECKING

import numpy

from . import CommandError, EXIT_STATUS
from .common import (add_config_options, add_error_options, add_front_end_options,
                     add_output_option, add_timing_options, load_configured, Progress)
from ..core.algebra.timebase import ns_to_seconds
from ..core.errors import require_int
from ..core.imu.stream import ImuStream, StreamBlock
from ..core.motion.ticks import block_ranges, check_ticks, DEFAULT_BLOCK, MODEL_TIME_LIMIT_NS
from ..formats.files import atomic_output

if TYPE_CHECKING:  # the timing's stamps need scipy: loaded only with a timing
    from ..core.imu.sensor_timing import SensorTiming

AXES = ('x', 'y', 'z')
COLUMNS = ['n', 't', 'dtheta_x', 'dtheta_y', 'dtheta_z', 'qw', 'qx', 'qy', 'qz']
FORCE_COLUMNS = ['f_x', 'f_y', 'f_z']
#: With navigation-grade motion (Earth rate, translation, lever arm, mounting, magnetometer or
#: odometry on): the velocity increment (m/s), the mean field (T, with magnetometer), the body
#: point's position (m) and velocity (m/s) in the reference frame at the tick's end.
VELOCITY_COLUMNS = ['dv_x', 'dv_y', 'dv_z']
FIELD_COLUMNS = ['m_x', 'm_y', 'm_z']
STATE_COLUMNS = ['px', 'py', 'pz', 'vx', 'vy', 'vz']
#: With sensor errors: the gyro's measured increments, tick-mean bias (rad/s), saturation (0/1).
GYRO_ERROR_COLUMNS = [f'{name}_{axis}' for name in ('dtheta_meas', 'gyro_bias', 'gyro_sat')
                      for axis in AXES]
#: With sensor errors and --gravity: the same for the accelerometer's specific force (m/s^2).
ACCEL_ERROR_COLUMNS = [f'{name}_{axis}' for name in ('f_meas', 'accel_bias', 'accel_sat')
                       for axis in AXES]
#: With sensor errors and the magnetometer: its measured field, tick-mean offset (T),
#: saturation (0/1).
MAG_ERROR_COLUMNS = [f'{name}_{axis}' for name in ('m_meas', 'mag_bias', 'mag_sat')
                     for axis in AXES]
#: With a front end (docs/front_end.md): its exact noiseless output, the increment y L (rad)
#: and, with the force columns, the force (m/s^2); a sensor without one gives its true mean.
FRONT_END_COLUMNS = [f'dtheta_front_end_{axis}' for axis in AXES]
FRONT_END_FORCE_COLUMNS = [f'f_front_end_{axis}' for axis in AXES]
#: With a temperature (docs/temperature.md): the tick-mean temperature (deg C), and the
#: scale-factor error it injected into each sensor that has coefficients.
TEMPERATURE_COLUMNS = ['temperature_c']
TEMPERATURE_SCALE_COLUMNS = {sensor: [f'{sensor}_temperature_scale_{axis}' for axis in AXES]
                             for sensor in ('gyro', 'accel')}
#: With faults (docs/timing.md §9): the bits of the kinds active and of the axes they act on.
FAULT_COLUMNS = ['fault_kinds', 'fault_axes']
#: With a sensor timing (docs/timing.md), per message the driver hands over: its stamp, its
#: sample's true interval, its delivery time (ns of model time), and what happened (0/1, counts).
TIMING_COLUMNS = ['stamp_ns', 'true_start_ns', 'true_end_ns', 'delivery_ns', 'duplicate',
                  'dropped_before', 'burst_position']


def register(subparsers: argparse._SubParsersAction) -> None:
    """
    Add the ``increments`` subcommand.

    :param subparsers: the ``quat_ref`` subparsers.
    """
    parser = subparsers.add_parser(
        'increments', help='print exact increments and attitude per tick',
        description='Print, for ticks n = N0 ... N0+M-1, the exact angular increment '
                    'dtheta (rad) over [(n-1) dt, n dt], the attitude q = Lambda(n dt) '
                    '(scalar first, body to reference) and, with --gravity or a params file '
                    'that sets gravity, the exact mean specific force (m/s^2) over the tick. '
                    't = n dt is in seconds. A params file that turns navigation on (earth_rate, '
                    'translation, lever_arm, mounting_rpy, magnetometer, publish_odometry; '
                    'docs/model.md §15) gives the IMU-frame increments and force of that '
                    'motion, and adds the velocity increment dv_* (m/s), with magnetometer the '
                    'mean field m_* (T), and the position px, py, pz (m) and velocity vx, vy, '
                    'vz (m/s) of the body point in the reference frame at the end of the tick. '
                    'With '
                    'sensor errors (--error-model), also what the IMU measures, the tick-mean '
                    'bias injected and the saturation flags: dtheta_meas_*, gyro_bias_* '
                    '(rad/s), gyro_sat_* (1 = clamped), with the force f_meas_*, '
                    'accel_bias_*, accel_sat_*, and with magnetometer m_meas_*, mag_bias_* '
                    '(T), mag_sat_*. With a sensor timing (timing.* in the params file, '
                    'docs/timing.md) a row is a message the driver hands over of samples N0 '
                    '... N0+M-1: n its sample, t its true instant, its values over its true '
                    'interval, and stamp_ns, true_start_ns, true_end_ns, delivery_ns, '
                    'duplicate (1 = the copy of the row before), dropped_before and '
                    'burst_position. With faults (faults.schedule) fault_kinds and fault_axes, '
                    'the bits of the kinds active and of the axes they act on. With a front '
                    'end (front_end.*, docs/front_end.md) its exact noiseless output '
                    'dtheta_front_end_* (rad) and, with the force, f_front_end_* (m/s^2); with '
                    'a temperature (temperature.*, docs/temperature.md) the tick-mean '
                    'temperature_c (deg C) and the scale-factor error it injects, '
                    'gyro_temperature_scale_* and accel_temperature_scale_*, of each sensor '
                    'with coefficients.',
        epilog=f'Exit status: 0 on success, {EXIT_STATUS}. Example: quat_ref increments '
               '--k1 0.048 --k2 0.012 --k3 0.012 --dt 0.1 --count 5; with errors: '
               'quat_ref increments --dt 0.01 --count 100 --gravity 9.80665 --error-model '
               'tactical --error-seed 7')
    add_config_options(parser)
    add_error_options(parser)
    add_timing_options(parser)
    add_front_end_options(parser)
    output = parser.add_argument_group('ticks and output')
    output.add_argument('--count', type=int, required=True, metavar='M',
                        help='number of ticks (>= 1)')
    output.add_argument('--start', type=int, default=1, metavar='N0',
                        help='first tick index (>= 1; default: %(default)s)')
    output.add_argument('--gravity', type=float, metavar='G',
                        help='add the mean specific force f_x, f_y, f_z of a body pivoting in '
                             'gravity G, m/s^2 (reference z up); a params file that sets '
                             'gravity adds them too, and --gravity overrides its value '
                             '(default: no force columns)')
    output.add_argument('--format', choices=('csv', 'npy'), default='csv',
                        help='csv: text, full float64 precision; npy: a structured numpy array '
                             'with the same fields (needs --out) (default: %(default)s)')
    add_output_option(output, '--out', metavar='PATH',
                      help='output file, written atomically (default: stdout for csv)')
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """
    Compute and write the ticks; return the exit status.

    :param args: the parsed arguments.
    """
    # Gravity is checked here with the rest, before the CSV header goes out.
    config, configured = load_configured(args, {'gravity': args.gravity})
    count = require_int('count', args.count, 1, 10**12)
    start = require_int('start', args.start, 1, (MODEL_TIME_LIMIT_NS - 1) // config.dt_ns)
    check_ticks(start, count, config.dt_ns)  # the last tick too, before any output
    config.check_first_stamp(0)
    # As quat_ref bag does, a params file's gravity counts as given; only the default does not.
    gravity = config.gravity if 'gravity' in configured else None
    motion = config.motion
    # With navigation the force is always there (gravity 0: the kinematic part alone).
    columns = COLUMNS + (FORCE_COLUMNS if gravity is not None or motion is not None else [])
    if motion is not None:
        columns += (VELOCITY_COLUMNS + (FIELD_COLUMNS if config.magnetometer else [])
                    + STATE_COLUMNS)
    field = config.magnetometer
    # The stream's own gravity: a params file's, or --gravity, else no force columns.
    stream = ImuStream.of(config.model, config.timebase(0), gravity, motion,
                          config.error_model(), field, config.timing, config.faults,
                          config.front_end)
    accelerometer = gravity is not None or motion is not None
    if stream.error_model is not None:
        columns += (GYRO_ERROR_COLUMNS + (ACCEL_ERROR_COLUMNS if accelerometer else [])
                    + (MAG_ERROR_COLUMNS if field else []))
    if config.faults is not None:
        columns += FAULT_COLUMNS
    if config.front_end is not None:
        columns += FRONT_END_COLUMNS + (FRONT_END_FORCE_COLUMNS if accelerometer else [])
    temperature = None if stream.error_model is None else stream.error_model.spec.temperature
    scales: Tuple[str, ...] = ()
    if temperature is not None and temperature.is_measured(accelerometer):
        scales = tuple(sensor for sensor in ('gyro', 'accel') if temperature.is_on(sensor)
                       and (sensor == 'gyro' or accelerometer))
        columns += TEMPERATURE_COLUMNS + [column for sensor in scales
                                          for column in TEMPERATURE_SCALE_COLUMNS[sensor]]
    if stream.timing is not None:
        columns += TIMING_COLUMNS
    blocks = (_rows(block, field, scales) for block in stream.blocks(start, count))
    progress = Progress(count, 'increments')
    if args.format == 'npy':
        if not args.out:
            raise CommandError('--format npy writes a binary file: give it with --out PATH')
        rows = count if stream.timing is None else _message_count(stream.timing, start, count)
        with atomic_output(args.out, binary=True) as stream:
            _write_npy(stream, blocks, columns, rows, progress)
    elif args.out:
        with atomic_output(args.out) as stream:
            _write_csv(stream, blocks, columns, progress)
    else:
        try:
            _write_csv(sys.stdout, blocks, columns, progress)
            sys.stdout.flush()  # now, so that a failure is reported here
        except BrokenPipeError:
            raise
        except OSError as error:  # e.g. redirected to a file on a full disk
            raise CommandError(f'cannot write the standard output: {error.strerror}; '
                               'redirect it elsewhere, or give --out PATH') from None
    progress.close()
    return 0


def _message_count(timing: 'SensorTiming', start: int, count: int) -> int:
    # The rows of a run with a timing, before any is written (the npy header holds them): the
    # messages of samples start ... start+count-1, from the timing alone.
    state, messages = timing.initial_state(), 0
    for first, size in block_ranges(1, start + count - 1, DEFAULT_BLOCK):
        starts, ends, state = timing.intervals(first, size, state)
        delivered, state = timing.deliver(first, starts, ends, state)
        messages += int(numpy.count_nonzero(delivered.samples >= start))
    return messages


def _rows(block: StreamBlock, field: bool,
          scales: Tuple[str, ...]) -> Tuple[numpy.ndarray, numpy.ndarray]:
    # One block's rows: the truth's columns, then the measurement's (with errors), the front
    # end's output, the temperature (with ``scales``: the sensors of its scale columns); with
    # a timing one row per delivered message, its sample's values, then its timing.
    truth = block.exact_samples  # the true means; the front end's output is measured
    delivered = block.delivered
    rows = slice(None) if delivered is None else delivered.rows
    ticks = (numpy.arange(truth.first, truth.first + truth.count, dtype=numpy.int64)
             if delivered is None else delivered.samples)
    # With t0 = 0 the stamp n dt_ns is an exact integer: t = n dt is rounded once.
    times = ns_to_seconds(truth.stamps_ns)
    parts = [times[:, None], truth.increments, truth.quaternions]
    if truth.specific_force is not None:
        parts.append(truth.specific_force)
    states = truth.navigation
    if states is not None:
        parts.append(states.delta_velocity)
        if field:
            parts.append(states.mean_magnetic_field)
        parts += [states.position, states.velocity]
    measured = block.measured
    if measured is not None:
        parts += [measured.measured_increments, measured.gyro_bias_mean_rate,
                  measured.gyro_saturated]
        if truth.specific_force is not None:
            parts += [measured.measured_specific_force, measured.accel_bias_mean_force,
                      measured.accel_saturated]
        if field:
            parts += [measured.measured_magnetic_field, measured.mag_bias_mean_field,
                      measured.mag_saturated]
    if block.faults is not None:
        parts += [block.faults.kinds[:, None], block.faults.axes[:, None]]
    front_end = block.front_end
    if front_end is not None:
        parts.append(front_end.increments)
        if truth.specific_force is not None:
            parts.append(front_end.specific_force)
    if scales:
        parts += [measured.temperature[:, None]] + [
            getattr(measured, f'{sensor}_temperature_scale') for sensor in scales]
    values = numpy.hstack(parts)[rows]
    if delivered is not None:
        values = numpy.hstack([values, numpy.stack(
            [delivered.stamps_ns, delivered.true_starts_ns, delivered.true_instants_ns,
             delivered.delivery_ns, delivered.duplicate, delivered.dropped_before,
             delivered.burst_position], axis=1)])
    return ticks, values


def _write_csv(stream: IO[str], blocks: Iterable[Tuple[numpy.ndarray, numpy.ndarray]],
               columns: List[str], progress: Progress) -> None:
    stream.write(','.join(columns) + '\n')
    done = 0
    for ticks, values in blocks:
        lines = [f'{n},' + ','.join(map(repr, row)) for n, row in
                 zip(ticks.tolist(), values.tolist())]
        stream.write('\n'.join(lines) + '\n')
        done += len(ticks)
        progress.update(done)


def _write_npy(stream: IO[bytes], blocks: Iterable[Tuple[numpy.ndarray, numpy.ndarray]],
               columns: List[str], count: int, progress: Progress) -> None:
    dtype = numpy.dtype([('n', numpy.int64)] + [(c, numpy.float64) for c in columns[1:]])
    header = {'descr': numpy.lib.format.dtype_to_descr(dtype), 'fortran_order': False,
              'shape': (count,)}
    numpy.lib.format.write_array_header_1_0(stream, header)
    done = 0
    for ticks, values in blocks:
        records = numpy.empty(len(ticks), dtype=dtype)
        records['n'] = ticks
        for index, name in enumerate(columns[1:]):
            records[name] = values[:, index]
        stream.write(records.tobytes())
        done += len(ticks)
        progress.update(done)
