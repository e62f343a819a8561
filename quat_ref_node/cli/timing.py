"""``quat_ref timing``: the timing of a bag's IMU messages against its injected truth."""

import argparse
from typing import List

import numpy

from . import CommandError, EXIT_STATUS
from .common import add_output_option
from ..core.errors import require_real
from ..formats.topics import absolute_name

#: The bounds' default false-alarm rate: each printed bound misses the true value this rarely.
FALSE_ALARM = 1e-3


def register(subparsers: argparse._SubParsersAction) -> None:
    """
    Add the ``timing`` subcommand.

    :param subparsers: the ``quat_ref`` subparsers.
    """
    parser = subparsers.add_parser(
        'timing', help="report a bag's IMU stamps, drops, duplicates and bursts against truth",
        description='Read a bag written with a sensor timing (timing.* parameters, '
                    'docs/timing.md) and report what its imu/data_raw messages say of time: '
                    'the stamp intervals against the true ones, the offset and skew of the '
                    'stamps and of the sensor clock recovered by least squares with their '
                    'bounds, and the drops, duplicates and FIFO bursts, checked against the '
                    'rates the bag was made with, each at the false-alarm rate. The truth comes '
                    "from the bag's own latched description, "
                    'regenerated bit for bit, and is first checked against the stamps, '
                    'delivery times and truth/imu_time the bag holds.',
        epilog=f'Exit status: 0 on success, 1 when the bag differs from its regenerated '
               f'truth, {EXIT_STATUS}. Example: quat_ref bag --params usb.yaml --duration 60 '
               '--out usb_bag; quat_ref timing usb_bag --plot intervals.png')
    parser.add_argument('bag', metavar='BAG', help='the bag folder')
    add_output_option(parser, '--plot', metavar='PNG',
                      help='also draw the histograms of the stamp and the true intervals')
    parser.add_argument('--false-alarm', type=float, default=FALSE_ALARM, metavar='P',
                        help='the probability that a bound misses the true value, or that a '
                             'rate check fails although the rate is the configured one, in '
                             '(0, 0.5) (default: %(default)g)')
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """
    Report the bag's timing; return the exit status.

    :param args: the parsed arguments.
    """
    from ..core.imu.stream import described_timing
    from ..core.scoring.timing_analysis import analyse_timing, check_rates
    from ..formats.bags import BagReader
    from ..formats.figures import require_matplotlib
    false_alarm = require_real('--false-alarm', args.false_alarm, 1e-12, 0.5)
    if args.plot:
        require_matplotlib('quat_ref timing --plot')
    with BagReader(args.bag) as reader:
        description = reader.model_description(absolute_name('model'))
        if description is None:
            raise CommandError(f'{args.bag} has no {absolute_name("model")}: write it with '
                               'quat_ref bag')
        timing = described_timing(description)
        if timing is None:
            raise CommandError(f'{args.bag} was written with the ideal timing: every stamp is '
                               "its tick's, nothing is dropped; give timing.* parameters to "
                               'quat_ref bag (docs/timing.md)')
        recorded = [(log, message.header.stamp.sec * 10**9 + message.header.stamp.nanosec)
                    for log, message in reader.messages(absolute_name('imu'))]
        true = [message.time_ref.sec * 10**9 + message.time_ref.nanosec
                for _, message in reader.messages(absolute_name('imu_time'))]
        ticks = sum(1 for _ in reader.messages(absolute_name('orientation'))) - 1
    delivered = _regenerated(timing, ticks)
    t0 = description.t0_ns
    checks = [('stamps', [stamp for _, stamp in recorded], delivered['stamps_ns'] + t0),
              ('delivery times', [log for log, _ in recorded], delivered['delivery_ns'] + t0),
              ('true instants', true, delivered['true_instants_ns'] + t0)]
    differences = [_difference(name, numpy.asarray(values, dtype=numpy.int64), expected)
                   for name, values, expected in checks]
    differences = [text for text in differences if text]
    analysis = analyse_timing(dt_ns=description.dt_ns, false_alarm=false_alarm, **delivered)
    delivery = timing.delivery
    rates = check_rates(analysis.counts, delivery.drop_probability, delivery.drop_run_mean,
                        delivery.duplicate_probability, false_alarm)
    print('\n'.join(_report(args.bag, ticks, timing, analysis, rates, differences)))
    if args.plot:
        _plot(analysis, args.plot, args.bag)
        print(f'wrote {args.plot}')
    return 1 if differences else 0


def _regenerated(timing, ticks: int) -> dict:
    # Every delivered message of samples 1 ... ticks, from the timing alone.
    from ..core.motion.ticks import block_ranges, DEFAULT_BLOCK
    names = ('samples', 'stamps_ns', 'true_instants_ns', 'true_starts_ns', 'delivery_ns',
             'duplicate', 'dropped_before', 'burst_position')
    parts: dict = {name: [] for name in names}
    state = timing.initial_state()
    for first, size in block_ranges(1, ticks, DEFAULT_BLOCK):
        starts, ends, state = timing.intervals(first, size, state)
        messages, state = timing.deliver(first, starts, ends, state)
        for name in names:
            parts[name].append(getattr(messages, name))
    return {name: numpy.concatenate(values) for name, values in parts.items()}


def _difference(name: str, values: numpy.ndarray, expected: numpy.ndarray) -> str:
    # '' when the bag holds what its description regenerates, else the first difference.
    if len(values) != len(expected):
        return f'{name}: the bag holds {len(values)}, its description gives {len(expected)}'
    wrong = numpy.flatnonzero(values != expected)
    if not wrong.size:
        return ''
    index = int(wrong[0])
    return (f'{name}: message {index} holds {int(values[index])} ns, its description gives '
            f'{int(expected[index])} ns ({wrong.size} differ)')


def _report(bag: str, ticks: int, timing, analysis, rates, differences: List[str]) -> List[str]:
    counts = analysis.counts
    stamp, clock = analysis.stamp_fit, analysis.clock_fit
    stamps, truth = analysis.stamp_interval_summary, analysis.true_interval_summary
    lines = [f'{bag}: {ticks} samples of dt = {analysis.dt_ns} ns, {counts.messages} messages',
             '  truth: ' + ('the bag holds what its description regenerates (stamps, '
                            'delivery times, true instants)' if not differences
                            else 'THE BAG DIFFERS from its description: ' + '; '.join(
                                differences)),
             f'  stamp intervals: mean {stamps.mean_ns:.1f} ns, std {stamps.std_ns:.1f} ns, '
             f'min {stamps.min_ns} ns, max {stamps.max_ns} ns',
             f'  true intervals:  mean {truth.mean_ns:.1f} ns, std {truth.std_ns:.1f} ns, '
             f'min {truth.min_ns} ns, max {truth.max_ns} ns',
             f'  stamps - true instants: offset {stamp.offset_ns:.1f} +- '
             f'{stamp.offset_bound_ns:.1f} ns, skew {stamp.slope_ppm:.4f} +- '
             f'{stamp.slope_bound_ppm:.4f} ppm, residual RMS {stamp.residual_rms_ns:.1f} ns',
             f'  sensor clock: offset {clock.offset_ns:.1f} +- {clock.offset_bound_ns:.1f} ns, '
             f'frequency error {analysis.frequency_error_ppm:.4f} +- '
             f'{clock.slope_bound_ppm:.4f} ppm (configured '
             f'{timing.clock.frequency_error_ppm:g} ppm)',
             f'  drops {counts.drops}, duplicates {counts.duplicates}, bursts {counts.bursts}'
             + ('' if counts.read_period_ns is None
                else f' (read period {counts.read_period_ns} ns)')]
    for name, test in (('drops', rates.drops), ('duplicates', rates.duplicates),
                       ('drop runs', rates.drop_runs)):
        lines.append(f'  {name} against their configured rate: observed {test.observed:g}, '
                     f'expected {test.expected:g}, p = {test.p_value:.3g}: '
                     + ('consistent' if test.passed else 'NOT consistent'))
    return lines


def _plot(analysis, path: str, bag: str) -> None:
    from ..formats.figures import new_figure, save_png
    figure = new_figure(8.0, 4.5)
    axes = figure.add_subplot(1, 1, 1)
    edges_us = numpy.asarray(analysis.histogram_edges_ns) / 1e3
    for counts, label in ((analysis.true_interval_histogram, 'true intervals'),
                          (analysis.stamp_interval_histogram, 'stamp intervals')):
        axes.stairs(counts, edges_us, label=label)
    axes.set_xlabel('interval, µs')
    axes.set_ylabel('messages')
    axes.set_yscale('symlog')
    axes.set_title(f'{bag}: stamp and true intervals')
    axes.legend()
    save_png(figure, path)
