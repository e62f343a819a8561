"""
Sculling through band-limited sensors: each strapdown algorithm's drift against the closed form.

Classical sculling (an angle A sin(W t) about body x, A = 1e-3 rad, and the specific force a
sin(W t) along body y in phase, a = 1 m/s^2) at 1 kHz, at frequencies from 0.5 to 200 Hz,
through first-order front ends on the gyro and the accelerometer (integrating output; one
sampled), and none: every velocity algorithm of ``quat_ref bench --strapdown`` reads the front
ends' exact noiseless output and is scored against the exact truth, which rectifies along z at
a J1(A). The drift is the z velocity error's change between 12 s and 24 s (whole periods)
divided by the time; the closed form is the filter's exact share plus the algorithm's own error
on the effective motion (core/estimators/sculling_drift.py, docs/front_end.md §11).
``--plot FILE.png`` draws the drift against frequency (docs/front_end_sculling.png).

Run: .venv/bin/python bench/front_end_sculling.py [--plot docs/front_end_sculling.png]
"""

import argparse
import math
import time
from typing import Dict, Optional

import numpy
from quat_ref_node.core.estimators.sculling_drift import (ClassicalSculling, effective_sculling,
                                                          filtered_sculling_drift,
                                                          measured_sculling_drifts,
                                                          ScullingDrift, sensor_response)
from quat_ref_node.core.estimators.strapdown import STRAPDOWN_ALGORITHMS
from quat_ref_node.core.imu.front_end_output import FrontEnd, FrontEnds
from quat_ref_node.formats.figures import new_figure, save_png
from tables import table

AMPLITUDE, ACCEL = 1e-3, 1.0
DT_NS = 1_000_000
#: The measuring ticks: 12 s and 24 s, whole periods of every k / 12 Hz.
FIRST, LAST = 12_000, 24_000
#: Frequencies of the tables, Hz.
TABLE_HZ = (0.5, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0)
#: Frequencies of the plot, Hz: about 6 a decade, each a multiple of 1/12 Hz.
PLOT_HZ = tuple(sorted({round(f * 12.0) / 12.0 for f in numpy.geomspace(0.5, 200.0, 17)}))
#: The front ends: label, output, gyro bandwidth, accelerometer bandwidth (None: no filter).
CASES = (('both 30 Hz', 'integrating', 30.0, 30.0),
         ('both 100 Hz', 'integrating', 100.0, 100.0),
         ('gyro 100 Hz, accel 300 Hz', 'integrating', 100.0, 300.0),
         ('gyro 300 Hz, accel 100 Hz', 'integrating', 300.0, 100.0),
         ('no filter', 'integrating', None, None),
         ('sampled, both 100 Hz', 'sampled', 100.0, 100.0))
NAMES = tuple(STRAPDOWN_ALGORITHMS)


def sensor(output: str, bandwidth_hz: Optional[float]) -> FrontEnd:
    """
    Return one sensor's front end.

    :param output: ``integrating`` or ``sampled``.
    :param bandwidth_hz: the first-order bandwidth, or None: no filter.
    """
    return FrontEnd(output, 'none' if bandwidth_hz is None else 'first_order', bandwidth_hz)


def front_ends(output: str, gyro_hz: Optional[float], accel_hz: Optional[float]) -> FrontEnds:
    """
    Return a case's front ends.

    :param output: both sensors' output type.
    :param gyro_hz: the gyro's bandwidth, or None.
    :param accel_hz: the accelerometer's, or None.
    """
    return FrontEnds(sensor(output, gyro_hz), sensor(output, accel_hz))


def motion(frequency_hz: float) -> ClassicalSculling:
    """
    Return the sculling motion at a frequency.

    :param frequency_hz: Hz.
    """
    return ClassicalSculling(AMPLITUDE, ACCEL, 2.0 * math.pi * frequency_hz, 0.0)


def measured(frequency_hz: float, ends: FrontEnds) -> Dict[str, float]:
    """
    Return each algorithm's measured z velocity drift, m/s^2 (estimate minus truth).

    :param frequency_hz: Hz.
    :param ends: the front ends.
    """
    return measured_sculling_drifts(STRAPDOWN_ALGORITHMS.values(), motion(frequency_hz), ends,
                                    DT_NS, FIRST, LAST)


def closed(frequency_hz: float, ends: FrontEnds) -> Dict[str, ScullingDrift]:
    """
    Return each algorithm's closed-form drift (the filter's share, its own).

    :param frequency_hz: Hz.
    :param ends: the front ends.
    """
    return {name: filtered_sculling_drift(name, motion(frequency_hz), ends, DT_NS)
            for name in NAMES}


def case_table(ends: FrontEnds) -> str:
    """
    Return one case's table: the gains, the phase, the filter's share, measured / closed form.

    :param ends: the front ends.
    """
    rows = [('f, Hz', 'G gyro', 'G accel', "psi'", 'filter share', *(f'{n} meas' for n in NAMES),
             *(f'{n} ratio' for n in NAMES), 'rotation own', 'sculling2 own')]
    for frequency in TABLE_HZ:
        true = motion(frequency)
        seen = effective_sculling(true, ends, DT_NS)
        forms, values = closed(frequency, ends), measured(frequency, ends)
        share = forms['rotation'].filter_share
        own = [(values[n] - share) / forms[n].own for n in ('rotation', 'sculling2')]
        gains = [abs(sensor_response(getattr(ends, sensor), axis, true.omega, DT_NS))
                 for sensor, axis in (('gyro', 0), ('accel', 1))]
        rows.append((f'{frequency:g}', *(f'{g:.6f}' for g in gains),
                     f'{seen.psi:+.5f}', f'{share:+.4e}',
                     *(f'{values[n]:+.4e}' for n in NAMES),
                     *(f'{values[n] / forms[n].total:.6f}' for n in NAMES),
                     *(f'{r:.4f}' for r in own)))
    return table(rows)


def draw(path: str) -> None:
    """
    Draw the drift against frequency: the totals, then each algorithm's own share.

    Left: rotation and sculling2 on the integrating cases, measured, with the closed forms
    (filter share plus own, lines). Right: on the gyro 100 Hz, accel 300 Hz front end, each
    algorithm's own share (measured minus the filter's exact share) with its closed form.

    :param path: the PNG file.
    """
    figure = new_figure(12.0, 5.5)
    left, right = figure.subplots(1, 2)
    colors = ['tab:red', 'tab:blue', 'tab:green', 'tab:purple', 'black']
    for color, (label, output, gyro, accel) in zip(colors, CASES[:5]):
        ends = front_ends(output, gyro, accel)
        values = [measured(f, ends) for f in PLOT_HZ]
        forms = [closed(f, ends) for f in PLOT_HZ]
        for name, marker, style in (('rotation', 'o', '-'), ('sculling2', 'x', ':')):
            left.plot(PLOT_HZ, [abs(v[name]) for v in values], marker, color=color,
                      fillstyle='none', markersize=5, label=f'{name}, {label}')
            left.plot(PLOT_HZ, [abs(f[name].total) for f in forms], style, color=color,
                      linewidth=1.0)
    left.plot([], [], '-', color='grey', label='closed form: filter share + own')
    left.set_title('|z velocity drift| under filtered sculling (integrating output)')
    ends = front_ends('integrating', 100.0, 300.0)
    values = [measured(f, ends) for f in PLOT_HZ]
    forms = [closed(f, ends) for f in PLOT_HZ]
    for name, marker in zip(NAMES, ('o', 's', '^', 'x')):
        own = numpy.array([v[name] - f[name].filter_share for v, f in zip(values, forms)])
        line, = right.plot(PLOT_HZ, numpy.abs(own), marker, fillstyle='none', markersize=5,
                           label=name)
        right.plot(PLOT_HZ, [abs(f[name].own) for f in forms], '-', color=line.get_color(),
                   linewidth=0.8)
    right.plot([], [], '-', color='grey', label='closed form (A and A^3 terms)')
    right.set_title("each algorithm's own share, gyro 100 Hz, accel 300 Hz")
    right.set_ylim(1e-16, 1e-2)  # below, rounding
    for axes in (left, right):
        axes.set_xscale('log')
        axes.set_yscale('log')
        axes.set_xlabel('sculling frequency, Hz')
        axes.set_ylabel('|z velocity drift|, m/s^2')
        axes.grid(True, which='both', alpha=0.35)
        axes.legend(fontsize='x-small', ncol=2, loc='lower right')
    figure.suptitle(f'Sculling A = {AMPLITUDE} rad, a = {ACCEL} m/s^2 through first-order '
                    f'front ends, dt = {DT_NS * 1e-9:g} s')
    save_png(figure, path)


def main() -> int:
    """Print the tables (and draw the plot if asked); return 0."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--plot', metavar='FILE.png', help='draw the figure')
    args = parser.parse_args()
    start = time.perf_counter()
    print(f'sculling A = {AMPLITUDE} rad, a = {ACCEL} m/s^2 in phase, dt = {DT_NS * 1e-9:g} s, '
          f'drift between {FIRST * DT_NS * 1e-9:g} s and {LAST * DT_NS * 1e-9:g} s, m/s^2 '
          '(estimate minus truth, z); the truth rectifies at a J1(A) = '
          f'{motion(1.0).rectified_rate():.6e}; ratio = measured / (filter share + own); own = '
          '(measured - filter share) / own closed form')
    for label, output, gyro, accel in CASES:
        print(f'\nfront ends: {label} ({output}, first order)')
        print(case_table(front_ends(output, gyro, accel)))
    if args.plot:
        draw(args.plot)
        print(f'plot: {args.plot}')
    print(f'\n{time.perf_counter() - start:.1f} s')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
