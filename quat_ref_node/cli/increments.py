"""``quat_ref increments``: exact increments, attitude and specific force per tick."""

import argparse
import sys
from typing import IO, Iterable, List

import numpy

from . import CommandError, EXIT_STATUS
from .common import add_config_options, load_config, Progress
from ..core.errors import require_int
from ..core.ticks import check_ticks, iter_blocks, MODEL_TIME_LIMIT_NS, TickBlock
from ..core.timebase import ns_to_seconds
from ..formats.files import atomic_output

COLUMNS = ['n', 't', 'dtheta_x', 'dtheta_y', 'dtheta_z', 'qw', 'qx', 'qy', 'qz']
FORCE_COLUMNS = ['f_x', 'f_y', 'f_z']


def register(subparsers: argparse._SubParsersAction) -> None:
    """
    Add the ``increments`` subcommand.

    :param subparsers: the ``quat_ref`` subparsers.
    """
    parser = subparsers.add_parser(
        'increments', help='print exact increments and attitude per tick',
        description='Print, for ticks n = N0 ... N0+M-1, the exact angular increment '
                    'dtheta (rad) over [(n-1) dt, n dt], the attitude q = Lambda(n dt) '
                    '(scalar first, body to reference) and, with --gravity, the exact mean '
                    'specific force (m/s^2) over the tick. t = n dt is in seconds.',
        epilog=f'Exit status: 0 on success, {EXIT_STATUS}. Example: quat_ref increments '
               '--k1 0.048 --k2 0.012 --k3 0.012 --dt 0.1 --count 5')
    add_config_options(parser, dt_required=True)
    output = parser.add_argument_group('ticks and output')
    output.add_argument('--count', type=int, required=True, metavar='M',
                        help='number of ticks (>= 1)')
    output.add_argument('--start', type=int, default=1, metavar='N0',
                        help='first tick index (>= 1; default: %(default)s)')
    output.add_argument('--gravity', type=float, metavar='G',
                        help='add the mean specific force f_x, f_y, f_z of a body pivoting in '
                             'gravity G, m/s^2 (reference z up)')
    output.add_argument('--format', choices=('csv', 'npy'), default='csv',
                        help='csv: text, full float64 precision; npy: a structured numpy array '
                             'with the same fields (needs --out) (default: %(default)s)')
    output.add_argument('--out', metavar='PATH',
                        help='output file, written atomically (default: stdout for csv)')
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """
    Compute and write the ticks; return the exit status.

    :param args: the parsed arguments.
    """
    # Gravity is checked here with the rest, before the CSV header goes out.
    config = load_config(args, {'gravity': args.gravity}, dt_required=True)
    count = require_int('count', args.count, 1, 10**12)
    start = require_int('start', args.start, 1, (MODEL_TIME_LIMIT_NS - 1) // config.dt_ns)
    check_ticks(start, count, config.dt_ns)  # the last tick too, before any output
    gravity = None if args.gravity is None else config.gravity
    blocks = iter_blocks(config.model, config.timebase(0), start, count, gravity)
    columns = COLUMNS + (FORCE_COLUMNS if gravity is not None else [])
    progress = Progress(count, 'increments')
    if args.format == 'npy':
        if not args.out:
            raise CommandError('--format npy writes a binary file: give it with --out PATH')
        with atomic_output(args.out, binary=True) as stream:
            _write_npy(stream, blocks, columns, count, progress)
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


def _rows(block: TickBlock) -> List[numpy.ndarray]:
    ticks = numpy.arange(block.first, block.first + block.count, dtype=numpy.int64)
    # With t0 = 0 the stamp n dt_ns is an exact integer: t = n dt is rounded once.
    times = ns_to_seconds(block.stamps_ns)
    parts = [times[:, None], block.increments, block.quaternions]
    if block.specific_force is not None:
        parts.append(block.specific_force)
    return [ticks, numpy.hstack(parts)]


def _write_csv(stream: IO[str], blocks: Iterable[TickBlock], columns: List[str],
               progress: Progress) -> None:
    stream.write(','.join(columns) + '\n')
    done = 0
    for block in blocks:
        ticks, values = _rows(block)
        lines = [f'{n},' + ','.join(map(repr, row)) for n, row in
                 zip(ticks.tolist(), values.tolist())]
        stream.write('\n'.join(lines) + '\n')
        done += block.count
        progress.update(done)


def _write_npy(stream: IO[bytes], blocks: Iterable[TickBlock], columns: List[str], count: int,
               progress: Progress) -> None:
    dtype = numpy.dtype([('n', numpy.int64)] + [(c, numpy.float64) for c in columns[1:]])
    header = {'descr': numpy.lib.format.dtype_to_descr(dtype), 'fortran_order': False,
              'shape': (count,)}
    numpy.lib.format.write_array_header_1_0(stream, header)
    done = 0
    for block in blocks:
        ticks, values = _rows(block)
        records = numpy.empty(block.count, dtype=dtype)
        records['n'] = ticks
        for index, name in enumerate(columns[1:]):
            records[name] = values[:, index]
        stream.write(records.tobytes())
        done += block.count
        progress.update(done)
