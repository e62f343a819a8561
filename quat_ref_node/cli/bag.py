"""``quat_ref bag``: write a rosbag2 bag of exactly what the virtual gyro publishes."""

import argparse
import os
import sys
import time

from . import CommandError, EXIT_STATUS
from .common import (add_config_options, add_error_options, add_front_end_options,
                     add_output_option, add_timing_options, load_config, Progress)
from ..core.algebra.timebase import ns_to_seconds
from ..core.motion.models import STANDARD_GRAVITY
from ..signals import StopSignals


def register(subparsers: argparse._SubParsersAction) -> None:
    """
    Add the ``bag`` subcommand.

    :param subparsers: the ``quat_ref`` subparsers.
    """
    parser = subparsers.add_parser(
        'bag', help='write a rosbag2 bag of what the virtual gyro publishes',
        description='Write a rosbag2 bag (Jazzy layout, metadata version 9) holding exactly '
                    'what the virtual_gyro node publishes in sim mode for the configuration: '
                    'quat_ref/model, then /clock and the truth at t0, then per tick /clock, '
                    'imu/data_raw, truth/orientation and truth/pose, with the same stamps and '
                    'CDR bytes, each logged at its own stamp. t0 is start_time_ns (0 when it '
                    'is -1), so the same input gives the same bag, byte for byte. With sensor '
                    'errors (--error-model) the bag adds quat_ref/imu_model, truth/imu and '
                    'truth/imu_bias, and imu/data_raw carries the measurement.',
        epilog='The bag is written into OUT.part/ and renamed to OUT when complete, so OUT '
               'is always a finished bag. Ctrl-C (SIGINT) or SIGTERM ends it early at a tick '
               'boundary and still finalizes it (exit status 130 or 143). A process killed '
               'with kill -9 leaves only OUT.part/: an MCAP file without summary and no '
               'metadata.yaml (SQLite: no committed messages); delete it and run again. '
               'A full or failing disk is an error (exit status 2) that leaves neither OUT nor '
               f'OUT.part/. Exit status: 0 on success, {EXIT_STATUS}. Example: quat_ref bag '
               '--params config/quat_ref.yaml --duration 60 --out regress_bag; a tactical '
               'IMU: add --error-model tactical --error-seed 7')
    add_config_options(parser)
    add_error_options(parser)
    add_timing_options(parser)
    add_front_end_options(parser)
    output = parser.add_argument_group('bag')
    output.add_argument('--duration', type=float, metavar='S',
                        help='model time to record, s: round(S / dt) ticks (required unless '
                             'the params file sets duration)')
    add_output_option(output, '--out', required=True, metavar='DIR',
                      help='the bag folder to create; it must not exist')
    output.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap',
                        help='storage format (default: %(default)s, as on Jazzy)')
    output.add_argument('--gravity', type=float, metavar='G',
                        help='gravity for the specific force, m/s^2; 0 = zero acceleration '
                             f'(default: the params file, else {STANDARD_GRAVITY:g})')
    output.add_argument('--start-time-ns', type=int, metavar='NS',
                        help='stamp of model time 0, ns (default: the params file, else 0)')
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """
    Write the bag; return the exit status (0, or 128 + signal when stopped early).

    :param args: the parsed arguments.
    """
    from ..formats import bags

    config = load_config(args, extra={'duration': args.duration, 'gravity': args.gravity,
                                      'start_time_ns': args.start_time_ns})
    if config.duration_ticks < 1:
        raise CommandError('give the model time to record with --duration S (or set duration '
                           'in --params FILE)')
    progress = Progress(config.duration_ticks, f'bag {args.out}')
    start = time.monotonic()
    try:
        with StopSignals.current().polled() as stop:
            result = bags.write_bag(config, args.out, args.storage, should_stop=stop,
                                    progress=progress.update)
    except bags.BagError as error:
        raise CommandError(str(error)) from None
    finally:
        progress.close()
    seconds = time.monotonic() - start
    size = sum(entry.stat().st_size for entry in os.scandir(result.path))
    if result.interrupted:
        print(f'quat_ref bag: stopped by signal {stop.number}: the bag ends at tick '
              f'{result.ticks} of {config.duration_ticks} and is finalized', file=sys.stderr)
    print(f'wrote {args.out} ({args.storage}): {result.ticks} ticks of '
          f'{ns_to_seconds(config.dt_ns):g} s ({ns_to_seconds(result.ticks * config.dt_ns):g} '
          f's of model time), {result.messages} messages, {size / 1e6:.1f} MB in '
          f'{seconds:.2f} s')
    with bags.BagReader(result.path) as reader:
        counts = ', '.join(f'{topic.name} ({topic.count})' for topic in reader.topics().values())
    print(f'topics: {counts}')
    print(f'next: ros2 bag play {args.out} into the estimator under test, record its output '
          'with /quat_ref/model, then: quat_ref evaluate RUN_BAG --estimate TOPIC '
          '--threshold-deg X')
    return 128 + stop.number if result.interrupted else 0
