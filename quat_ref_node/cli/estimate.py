"""``quat_ref estimate``: run a library's attitude filter on a bag; write it into a new bag."""

import argparse
import importlib.metadata
import json

from . import CommandError, EXIT_STATUS
from .common import add_output_option
from ..core.errors import import_extra
from ..core.estimators.library_adapters import (ACCEL_TIMINGS, ADAPTERS, EXTRA,
                                                setup_from_description)
from ..formats.topics import TOPICS


def register(subparsers: argparse._SubParsersAction) -> None:
    """
    Add the ``estimate`` subcommand.

    :param subparsers: the ``quat_ref`` subparsers.
    """
    parser = subparsers.add_parser(
        'estimate', help="run a library's attitude filter on a bag's IMU, into a new bag",
        description="Run one of the libraries' attitude filters (docs/estimators.md: "
                    + ', '.join(ADAPTERS) + ') on the measured IMU of a bag written by quat_ref '
                    'bag (or recorded from virtual_gyro with /quat_ref/model), and write a new '
                    "bag: a copy of every message of BAG with the filter's output added, a "
                    'sensor_msgs/Imu per IMU message with its stamp and frame, its rate and '
                    'force, and the estimated orientation (as imu_filter_madgwick publishes '
                    'it), logged right after the IMU message. The filter starts at the true '
                    'attitude at t0, runs at the tick of the model description and is fed '
                    'what the same adapter is fed in a campaign, so quat_ref evaluate scores '
                    'it as quat_ref montecarlo does.',
        epilog='The new bag is written into OUT.part/ and renamed to OUT when complete; an '
               f'existing OUT is refused. Exit status: 0 on success, {EXIT_STATUS}. Example: '
               'quat_ref bag --duration 60 --error-model consumer --out raw_bag; quat_ref '
               'estimate raw_bag --estimator vqf --out vqf_bag; quat_ref evaluate vqf_bag '
               '--estimate /estimate/imu')
    parser.add_argument('bag', metavar='BAG', help='the bag folder to read')
    parser.add_argument('--estimator', required=True, choices=tuple(ADAPTERS),
                        help='the filter: ' + ', '.join(
                            f'{name} ({package})' for name, (_, package) in ADAPTERS.items()))
    add_output_option(parser, '--out', required=True, metavar='DIR',
                      help='the bag folder to create; it must not exist')
    parser.add_argument('--topic', default='estimate/imu', metavar='TOPIC',
                        help='the estimate topic to add (default: %(default)s)')
    parser.add_argument('--imu-topic', default=TOPICS['imu'][0], metavar='TOPIC',
                        help='the measured IMU topic (default: %(default)s)')
    parser.add_argument('--model-topic', default=TOPICS['model'][0], metavar='TOPIC',
                        help='the model description topic (default: %(default)s)')
    parser.add_argument('--options', default='{}', metavar='JSON',
                        help="the filter's options as a JSON object, as a campaign's options: "
                             "its library's keyword parameters, and accel_timing "
                             f"({' or '.join(ACCEL_TIMINGS)}, default paired); e.g. "
                             '\'{"gain": 0.1}\'')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap',
                        help='storage format of the new bag (default: %(default)s)')
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """
    Run the filter and write the new bag; return 0.

    :param args: the parsed arguments.
    """
    from ..formats import bags, ros_conversion

    factory, package = ADAPTERS[args.estimator]
    import_extra(package, EXTRA, f'the {args.estimator} estimator')  # before any work
    try:
        options = json.loads(args.options)
    except ValueError as error:
        raise CommandError(f'--options must be a JSON object ({error})') from None
    if not isinstance(options, dict):
        raise CommandError(f'--options must be a JSON object, not {args.options}')
    topic = args.topic if args.topic.startswith('/') else '/' + args.topic
    try:
        with bags.BagReader(args.bag) as reader:
            description = reader.model_description(args.model_topic)
            if description is None:
                raise CommandError(f'{args.bag} has no {args.model_topic}: the filter starts at '
                                   "the true attitude and runs at the model's tick, which the "
                                   'model description gives; record it with the IMU')
            imu = reader.find_topic(args.imu_topic)
            if imu is None or imu.msgtype != TOPICS['imu'][1]:
                raise CommandError(f'{args.bag} has no {TOPICS["imu"][1]} topic '
                                   f'{args.imu_topic}; give the measured IMU with --imu-topic')
            if reader.find_topic(topic) is not None:
                raise CommandError(f'{args.bag} has a topic {topic} already; choose another '
                                   '--topic')
            columns = reader.columns(imu, [('angular_velocity',), ('linear_acceleration',)])
            rates = columns.values[('angular_velocity',)]
            forces = columns.values[('linear_acceleration',)]
            quaternions = factory(setup_from_description(description, options)).on_rates(
                rates, forces)
            provenance = json.dumps({'estimator': args.estimator, 'library': package,
                                     'version': importlib.metadata.version(package),
                                     'options': options, 'imu_topic': imu.name},
                                    sort_keys=True)
            result = bags.write_estimate_bag(
                reader, args.out, imu.name, topic,
                ros_conversion.serialized_imu_estimates(columns.stamps_ns, quaternions, rates,
                                                        forces, description.frame_id),
                description, provenance, args.storage)
    except bags.BagError as error:
        raise CommandError(str(error)) from None
    print(f'wrote {args.out} ({args.storage}): {result.ticks} estimates of {args.estimator} '
          f'({package} {importlib.metadata.version(package)}) on {topic}, '
          f'{result.messages} messages')
    print(f'next: quat_ref evaluate {args.out} --estimate {topic}')
    return 0
