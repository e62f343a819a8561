"""``quat_ref plot``: the source paper's figures, quasi-coordinates and trajectories."""

import argparse
from typing import Any, Callable, Optional, Tuple

import numpy
from numpy.typing import NDArray

from . import CommandError, EXIT_STATUS
from .common import (add_config_options, add_output_option, configured_ticks, load_config,
                     MAX_TICKS, model_title, Progress)
from ..core.algebra.timebase import ns_to_seconds, Timebase
from ..core.motion.models import ReferenceModel
from ..core.motion.ticks import iter_blocks
from ..formats.figures import draw_quasi, draw_trajectories, require_matplotlib, save_png

#: At most this many points per curve; longer runs draw every k-th tick.
MAX_POINTS = 200_000

FIGURES = ('quasi', 'trajectories')


def register(subparsers: argparse._SubParsersAction) -> None:
    """
    Add the ``plot`` subcommand.

    :param subparsers: the ``quat_ref`` subparsers.
    """
    parser = subparsers.add_parser(
        'plot', help="draw the paper's figures (quasi-coordinates, trajectories) as PNG",
        description="Draw the source paper's figures for a model: 'quasi' plots the exact "
                    'increments (quasi-coordinates) theta*_n per axis against time; '
                    "'trajectories' plots the six configuration-space trajectories "
                    'l1(l0), l2(l0), l3(l0), l2(l1), l3(l1), l3(l2) of the attitude '
                    'quaternion at the tick instants.',
        epilog=f'Exit status: 0 on success, {EXIT_STATUS}. Example: quat_ref plot --params '
               'config/paper_fig5_6.yaml --figure trajectories --out fig6.png (presets: '
               'config/paper_fig1_2.yaml ... paper_fig7_8.yaml)')
    add_config_options(parser)
    output = parser.add_argument_group('figure')
    output.add_argument('--figure', choices=FIGURES, required=True,
                        help='quasi: increments per axis against time; trajectories: the six '
                             'quaternion-component trajectories')
    add_output_option(output, '--out', required=True, metavar='FILE.png',
                      help='the PNG file, written atomically')
    output.add_argument('--duration', type=float, metavar='S',
                        help="time span, s (default: the params file's duration); at most "
                             f'{MAX_TICKS:,} ticks (duration / dt), of which the curves show '
                             f'{MAX_POINTS:,} evenly spaced ones')
    parser.set_defaults(handler=run)


def check_plotted_ticks(ticks: int, dt_ns: int) -> None:
    """
    Refuse more than :data:`MAX_TICKS` ticks, saying how to stay within the limit.

    :param ticks: the ticks the figure would cover.
    :param dt_ns: the tick length, ns.
    :raises CommandError: above the limit.
    """
    if ticks > MAX_TICKS:
        dt = ns_to_seconds(dt_ns)
        raise CommandError(
            f'duration {ticks * dt:g} s at dt = {dt:g} s is {ticks:,} ticks; quat_ref plot '
            f'computes at most {MAX_TICKS:,} (its curves show {MAX_POINTS:,} of them): '
            f'shorten --duration to at most {MAX_TICKS * dt:g} s, or raise --dt to about '
            f'{ticks * dt / MAX_TICKS:.3g} s')


def sampled_ticks(model: ReferenceModel, timebase: Timebase, ticks: int,
                  select: Callable[[Any], NDArray], stride: int,
                  progress: Optional[Progress] = None) -> Tuple[NDArray, NDArray]:
    """
    Return ``(t, values)`` at every ``stride``-th tick of 1 ... ticks, block by block.

    :param model: the model.
    :param timebase: the tick timing (stamp origin 0).
    :param ticks: the last tick.
    :param select: picks the values from a :class:`quat_ref_node.core.motion.ticks.TickBlock`.
    :param stride: keep ticks whose index is a multiple of it.
    :param progress: reports ticks done.
    """
    times, values = [], []
    for block in iter_blocks(model, timebase, 1, ticks):
        index = numpy.arange(block.first, block.first + block.count)
        keep = index % stride == 0
        times.append(ns_to_seconds(block.stamps_ns[keep]))
        values.append(select(block)[keep])
        if progress is not None:
            progress.update(block.first + block.count - 1)
    return numpy.concatenate(times), numpy.concatenate(values)


def quasi_data(model: ReferenceModel, timebase: Timebase, ticks: int,
               progress: Optional[Progress] = None) -> Tuple[NDArray, NDArray]:
    """
    Return the tick end times (s) and the exact increments theta*_n (rad) behind 'quasi'.

    :param model: the model.
    :param timebase: the tick timing.
    :param ticks: the number of ticks.
    :param progress: reports ticks done.
    """
    stride = max(1, -(-ticks // MAX_POINTS))
    return sampled_ticks(model, timebase, ticks, lambda block: block.increments, stride,
                         progress)


def trajectory_data(model: ReferenceModel, timebase: Timebase, ticks: int,
                    progress: Optional[Progress] = None) -> Tuple[NDArray, NDArray]:
    """
    Return the times (s) and quaternions behind 'trajectories', tick 0 included.

    :param model: the model.
    :param timebase: the tick timing.
    :param ticks: the number of ticks.
    :param progress: reports ticks done.
    """
    stride = max(1, -(-ticks // MAX_POINTS))
    times, quaternions = sampled_ticks(model, timebase, ticks, lambda block: block.quaternions,
                                       stride, progress)
    start = model.quaternion_at_ticks(0, 1, timebase.dt_ns)
    return numpy.concatenate([[0.0], times]), numpy.concatenate([start, quaternions])


def run(args: argparse.Namespace) -> int:
    """
    Compute the figure's data and write the PNG; return the exit status.

    :param args: the parsed arguments.
    """
    require_matplotlib('the figure')
    config = load_config(args, extra={'duration': args.duration})
    ticks = configured_ticks(config, args.duration, 'plot --params config/paper_fig1_2.yaml')
    check_plotted_ticks(ticks, config.dt_ns)
    model = config.model
    timebase = config.timebase(0)
    title = f'{model_title(config)}, {ns_to_seconds(ticks * config.dt_ns):g} s'
    progress = Progress(ticks, f'plot {args.figure}')
    if args.figure == 'quasi':
        times, increments = quasi_data(model, timebase, ticks, progress)
        figure = draw_quasi(times, increments, title)
    else:
        _, quaternions = trajectory_data(model, timebase, ticks, progress)
        figure = draw_trajectories(quaternions, title)
    progress.close()
    save_png(figure, args.out)
    print(f'wrote {args.out}: {args.figure}, {ticks} ticks of {title}')
    return 0
