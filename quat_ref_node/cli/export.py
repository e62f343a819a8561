"""``quat_ref export``: the IMU error model in the units of the tools that consume it."""

import argparse
import os
import shutil
import sys

from . import CommandError, EXIT_STATUS
from .common import (add_error_options, add_output_option, add_params_file_options,
                     load_config)
from ..formats.imu_exports import FILE_NAMES, FORMATS
from ..parameters import SPECS


def register(subparsers: argparse._SubParsersAction) -> None:
    """
    Add the ``export`` subcommand.

    :param subparsers: the ``quat_ref`` subparsers.
    """
    parser = subparsers.add_parser(
        'export', help="write the sensor error model in a consumer's units (Kalibr, OpenVINS, "
                       'VINS, robot_localization, MATLAB)',
        description='Write the IMU error model (a preset with --error-model, or the sensor '
                    'errors of a params file) as the file a consumer of the IMU reads: kalibr '
                    '(imu.yaml: continuous-time noise densities and bias random walks, topic, '
                    'rate), openvins (kalibr_imu_chain.yaml), vins (VINS-Mono/VINS-Fusion '
                    'acc_n, gyr_n, acc_w, gyr_w), robot_localization (the per-message '
                    'sensor_msgs/Imu covariance robot_localization and fuse read: N^2 / dt '
                    'plus quantization) or matlab (an imuSensor script with gyroparams and '
                    'accelparams). A term the format has no room for is named in a comment '
                    'with its value; the conversions are derived in docs/export.md.',
        epilog='The file is written whole or not at all, and never over an existing file (as '
               f'quat_ref bag). Exit status: 0 on success, {EXIT_STATUS}. Examples: quat_ref '
               'export --format kalibr --error-model tactical --dt 0.005 --out imu.yaml; '
               'quat_ref export --format all --params config/tactical_imu.yaml --out '
               'exported/')
    parser.add_argument('--format', required=True, choices=FORMATS + ('all',),
                        help='the consumer; all: every format, one file each in the folder '
                             '--out (' + ', '.join(f'{name}: {file}' for name, file in
                                                   FILE_NAMES.items()) + ')')
    add_output_option(parser, '--out', metavar='FILE',
                      help='the file to create (a folder to create with --format all); it '
                           'must not exist (default: standard output)')
    source = parser.add_argument_group(
        'sensor', 'The IMU: a params file as the node reads it, overridden by the options.')
    add_params_file_options(source)
    source.add_argument('--dt', type=float, metavar='S',
                        help='tick length (1 / the IMU rate), s, rounded to integer ns '
                             f'(default: the params file, else {SPECS["dt"].default!r})')
    source.add_argument('--gravity', type=float, metavar='G',
                        help='g for VINS g_norm, m/s^2 (default: the params file, else '
                             f'{SPECS["gravity"].default!r})')
    add_error_options(parser)
    parser.set_defaults(handler=run)


def _refuse_existing(path: str) -> None:
    if os.path.lexists(path):
        raise CommandError(f'{path} exists already; quat_ref export never overwrites: choose '
                           'another --out or delete it')


def run(args: argparse.Namespace) -> int:
    """
    Write the export; return 0.

    :param args: the parsed arguments.
    """
    from ..core.algebra.timebase import Timebase
    from ..core.imu.error_model import ImuErrorModel
    from ..formats.files import atomic_output
    from ..formats.imu_exports import export_text, ExportSource
    from ..formats.topics import absolute_name

    if args.format == 'all' and not args.out:
        raise CommandError('--format all writes one file per format: give the folder to '
                           'create with --out DIR')
    config = load_config(args, extra={'gravity': args.gravity})
    if config.errors.is_ideal:
        raise CommandError('the error model has no error to export: give --error-model PRESET '
                           '(consumer, tactical, navigation) or a params file with sensor '
                           'errors')
    model = ImuErrorModel(config.errors, Timebase(config.dt_ns), front_end=config.front_end)
    source = ExportSource(spec=config.errors, dt_ns=config.dt_ns,
                          variances=model.covariance_diagonals(), topic=absolute_name('imu'),
                          gravity=config.gravity)
    if args.format != 'all':
        text = export_text(args.format, source)
        if not args.out:
            sys.stdout.write(text)
            return 0
        with atomic_output(args.out) as stream:
            stream.write(text)
        print(f'wrote {args.out} ({args.format})')
        return 0
    texts = {name: export_text(name, source) for name in FORMATS}
    parent = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(parent):
        raise CommandError(f'cannot write {args.out}: folder {parent} does not exist')
    # Written into OUT.part/ and renamed when complete, as quat_ref bag: OUT is always whole.
    staging = os.path.abspath(args.out) + '.part'
    _refuse_existing(staging)
    os.mkdir(staging)
    try:
        for name, text in texts.items():
            with atomic_output(os.path.join(staging, FILE_NAMES[name])) as stream:
                stream.write(text)
        os.rename(staging, os.path.abspath(args.out))
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    print(f'wrote {args.out}: ' + ', '.join(FILE_NAMES.values()))
    return 0
