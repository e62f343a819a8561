"""
Coning through a band-limited gyro: each attitude algorithm's drift against the closed form.

Pure coning (alpha = 0.01 rad) at 1 kHz for 12 s, at cone frequencies from 0.5 to 200 Hz (a
whole number of cone periods, so the error there is the drift alone), through a first-order
gyro front end of 30, 100 and 300 Hz (integrating output), none, and a sampled output: every
attitude algorithm of ``quat_ref bench`` reads the front end's exact noiseless output
(``evaluate(front_end=...)``) and is scored against the exact truth. Its drift is the signed
error angle about the cone axis at the end divided by the time; the closed form is the
filter's exact pseudo-coning plus the algorithm's own coning drift on the effective cone
(core/estimators/filtered_coning.py, docs/front_end.md §10). ``--plot FILE.png`` draws the
drift against frequency (docs/front_end_coning.png).

Run: .venv/bin/python bench/front_end_coning.py [--plot docs/front_end_coning.png]
"""

import argparse
import math
import time
from typing import Dict, Optional, Tuple

import numpy
from quat_ref_node.core.algebra.rotation import conjugate, rotate
from quat_ref_node.core.algebra.timebase import Timebase
from quat_ref_node.core.estimators.attitude import ALGORITHMS, CONING_DRIFT, evaluate
from quat_ref_node.core.estimators.filtered_coning import (algorithm_coning_drift, cone_gains,
                                                           pseudo_coning_drift,
                                                           pseudo_coning_leading)
from quat_ref_node.core.imu.front_end_output import FrontEnd, FrontEnds
from quat_ref_node.core.motion.models import ConingModel
from quat_ref_node.formats.figures import new_figure, save_png
from tables import table

ALPHA = 0.01
DT_NS = 1_000_000
#: 12 s: a whole number of updates of every N = 1 .. 5, and of cone periods at k / 12 Hz.
TICKS = 12_000
#: Cone frequencies of the tables, Hz.
TABLE_HZ = (0.5, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0)
#: Cone frequencies of the plot, Hz: about 6 a decade, each a multiple of 1/12 Hz.
PLOT_HZ = tuple(sorted({round(f * 12.0) / 12.0 for f in numpy.geomspace(0.5, 250.0, 17)}))
#: The front ends: label, output, first-order bandwidth (None: no filter).
CASES = (('integrating, 30 Hz', 'integrating', 30.0),
         ('integrating, 100 Hz', 'integrating', 100.0),
         ('integrating, 300 Hz', 'integrating', 300.0),
         ('integrating, no filter', 'integrating', None),
         ('sampled, 30 Hz', 'sampled', 30.0),
         ('sampled, no filter', 'sampled', None))
#: The algorithms with a closed form of their own (CONING_DRIFT) shown in the ratio tables.
RATIO_NAMES = ('rotvec1', 'rotvec2', 'rotvec3', 'rotvec_prev')


def front_end(output: str, bandwidth_hz: Optional[float]) -> FrontEnd:
    """
    Return the gyro front end of a case.

    :param output: ``integrating`` or ``sampled``.
    :param bandwidth_hz: the first-order bandwidth, or None: no filter.
    """
    return FrontEnd(output, 'none' if bandwidth_hz is None else 'first_order', bandwidth_hz)


def measured_drifts(frequency_hz: float, gyro: FrontEnd) -> Dict[str, float]:
    """
    Return each algorithm's drift about the cone axis, rad/s, signed (+: the estimate lags).

    :param frequency_hz: the cone frequency, Hz.
    :param gyro: the gyro's front end.
    """
    model = ConingModel(alpha=ALPHA, omega=2.0 * math.pi * frequency_hz)
    results = evaluate(model, Timebase(DT_NS), TICKS, ALGORITHMS.values(),
                       front_end=FrontEnds(gyro=gyro))
    # The cone axis (reference x) in the body at whole periods, where the body is as at 0.
    axis = rotate(conjugate(model.quaternion_at_ticks(0, 1, DT_NS)[0]), [1.0, 0.0, 0.0])
    duration = TICKS * DT_NS * 1e-9
    return {r.algorithm.name: -math.copysign(r.final_angle, r.final_error @ axis) / duration
            for r in results}


Forms = Tuple[float, float, float, Dict[str, float]]


def closed_forms(frequency_hz: float, gyro: FrontEnd) -> Forms:
    """
    Return G, the exact and the leading pseudo-coning, and each algorithm's own drift.

    :param frequency_hz: the cone frequency, Hz.
    :param gyro: the gyro's front end.
    """
    omega = 2.0 * math.pi * frequency_hz
    gains = cone_gains(gyro, omega, DT_NS)
    own = {name: algorithm_coning_drift(name, ALPHA, omega, gains, DT_NS)
           for name in CONING_DRIFT}
    return (gains.transverse, pseudo_coning_drift(ALPHA, omega, gains),
            pseudo_coning_leading(ALPHA, omega, gains), own)


def case_table(gyro: FrontEnd) -> str:
    """
    Return the table of one front end: G, the pseudo-coning, measured / closed form.

    :param gyro: the gyro's front end.
    """
    rows = [('f, Hz', 'G', 'pseudo exact', 'leading', *(f'{n} meas' for n in RATIO_NAMES),
             *(f'{n} ratio' for n in RATIO_NAMES), 'rotvec1 own ratio')]
    for frequency in TABLE_HZ:
        gain, exact, leading, own = closed_forms(frequency, gyro)
        measured = measured_drifts(frequency, gyro)
        ratios = [measured[n] / (exact + own[n]) for n in RATIO_NAMES]
        rows.append((f'{frequency:g}', f'{gain:.6f}', f'{exact:.4e}', f'{leading:.4e}',
                     *(f'{measured[n]:.4e}' for n in RATIO_NAMES),
                     *(f'{r:.6f}' for r in ratios),
                     f'{(measured["rotvec1"] - exact) / own["rotvec1"]:.5f}'))
    return table(rows)


def all_algorithms_table(gyro: FrontEnd) -> str:
    """
    Return every algorithm's measured drift for one front end at the table's frequencies.

    :param gyro: the gyro's front end.
    """
    rows = [('algorithm', *(f'{f:g} Hz' for f in TABLE_HZ))]
    columns = [measured_drifts(f, gyro) for f in TABLE_HZ]
    for name in ALGORITHMS:
        rows.append((name, *(f'{c[name]:.3e}' for c in columns)))
    pseudo = [closed_forms(f, gyro)[1] for f in TABLE_HZ]
    rows.append(('closed form (filter)', *(f'{p:.3e}' for p in pseudo)))
    return table(rows)


def draw(path: str) -> None:
    """
    Draw the drift against frequency: the filter's share, then each algorithm's own share.

    Left: rotvec1 and rotvec3 on each integrating front end of the tables, measured, with the
    closed forms (the filter plus rotvec1's own; the filter alone). Right: on the 100 Hz
    front end, every algorithm's own share (measured minus the filter's exact pseudo-coning)
    with the closed forms of CONING_DRIFT.

    :param path: the PNG file.
    """
    figure = new_figure(12.0, 5.5)
    left, right = figure.subplots(1, 2)
    colors = ['tab:red', 'tab:blue', 'tab:green', 'black']
    for color, (label, output, bandwidth) in zip(colors, CASES[:4]):
        gyro = front_end(output, bandwidth)
        measured = [measured_drifts(f, gyro) for f in PLOT_HZ]
        forms = [closed_forms(f, gyro) for f in PLOT_HZ]
        left.plot(PLOT_HZ, [m['rotvec1'] for m in measured], 'o', color=color, fillstyle='none',
                  markersize=5, label=f'rotvec1, {label}')
        left.plot(PLOT_HZ, [f[1] + f[3]['rotvec1'] for f in forms], '-', color=color,
                  linewidth=1.0)
        if bandwidth is not None:
            left.plot(PLOT_HZ, [m['rotvec3'] for m in measured], 'x', color=color,
                      markersize=5, label=f'rotvec3, {label}')
            left.plot(PLOT_HZ, [f[1] for f in forms], ':', color=color, linewidth=1.0)
    left.plot([], [], '-', color='grey', label='closed form: filter + rotvec1 own')
    left.plot([], [], ':', color='grey', label='closed form: filter alone')
    left.set_title('drift under filtered coning (integrating output)')
    gyro = front_end('integrating', 100.0)
    measured = [measured_drifts(f, gyro) for f in PLOT_HZ]
    forms = [closed_forms(f, gyro) for f in PLOT_HZ]
    styles = ['o', 's', '^', 'v', 'D', 'x', '+', '*', 'P', 'h', '<', '>']
    for index, name in enumerate(ALGORITHMS):
        own = numpy.array([m[name] - f[1] for m, f in zip(measured, forms)])
        kept = own != 0.0
        line, = right.plot(numpy.array(PLOT_HZ)[kept], numpy.abs(own[kept]),
                           styles[index % len(styles)], fillstyle='none', markersize=5,
                           label=name)
        if name in CONING_DRIFT:
            right.plot(PLOT_HZ, [f[3][name] for f in forms], '-', color=line.get_color(),
                       linewidth=0.8)
    right.plot([], [], '-', color='grey', label='closed form k G^2 a^2 W (W T)^p')
    right.set_title("each algorithm's own share on the 100 Hz front end")
    right.set_ylim(1e-18, 1.0)  # below, the differences are rounding
    for axes in (left, right):
        axes.set_xscale('log')
        axes.set_yscale('log')
        axes.set_xlabel('cone frequency, Hz')
        axes.set_ylabel('drift about the cone axis, rad/s')
        axes.grid(True, which='both', alpha=0.35)
        axes.legend(fontsize='x-small', ncol=2,
                    loc='lower right' if axes is left else 'upper left')
    figure.suptitle(f'Coning alpha = {ALPHA} rad through a first-order gyro front end, '
                    f'dt = {DT_NS * 1e-9:g} s, {TICKS * DT_NS * 1e-9:g} s')
    save_png(figure, path)


def main() -> int:
    """Print the tables (and draw the plot if asked); return 0."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--plot', metavar='FILE.png', help='draw the figure')
    args = parser.parse_args()
    start = time.perf_counter()
    print(f'coning alpha = {ALPHA} rad, dt = {DT_NS * 1e-9:g} s, {TICKS * DT_NS * 1e-9:g} s; '
          'drift = signed error angle about the cone axis / time, rad/s (+: the estimate '
          'lags); ratio = measured / (exact pseudo-coning + the algorithm own drift on the '
          'effective cone); own ratio = (measured - pseudo) / own')
    for label, output, bandwidth in CASES:
        print(f'\ngyro front end: {label}' + ('' if bandwidth is None else ' first order'))
        print(case_table(front_end(output, bandwidth)))
    print('\nevery algorithm, integrating 30 Hz, measured drift, rad/s')
    print(all_algorithms_table(front_end('integrating', 30.0)))
    if args.plot:
        draw(args.plot)
        print(f'plot: {args.plot}')
    print(f'\n{time.perf_counter() - start:.1f} s')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
