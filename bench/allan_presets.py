"""
The gyro Allan deviation of the three error-model presets, measured and in closed form.

A seeded run of each preset for a gyro at rest, long enough to show its bias-instability floor
(consumer at dt = 0.1 s for 1e5 s, its 16-bit rate register still dithered by the noise;
tactical and navigation at dt = 1 s for 1e6 s; 1,000,000 ticks each), analysed as ``quat_ref
allan`` does: overlapping Allan deviation of the x axis, the closed form and its 95 % band.
Prints measured against closed form at each decade of tau and N, B, K read off the curve;
``--plot FILE.png`` draws the figure of docs/sensor_errors.md (docs/allan_presets.png).

Run: .venv/bin/python bench/allan_presets.py [--plot docs/allan_presets.png]
"""

import argparse
import time
from typing import List, Tuple

import numpy
from quat_ref_node.core.imu.allan_analysis import (closed_form_band, measured_deviation,
                                                   simulate_at_rest, TAUS_PER_DECADE)
from quat_ref_node.core.imu.allan_variance import (averaging_factors, datasheet_value,
                                                   read_noise_coefficients)
from quat_ref_node.core.imu.error_model import preset
from quat_ref_node.formats.figures import new_figure, save_png
from tables import table

#: Preset, tick length (ns) and ticks of each run.
RUNS = (('consumer', 100_000_000, 1_000_000), ('tactical', 1_000_000_000, 1_000_000),
        ('navigation', 1_000_000_000, 1_000_000))
SEED = 1
CONFIDENCE = 0.95
COLORS = {'consumer': 'tab:red', 'tactical': 'tab:blue', 'navigation': 'tab:green'}


def span(seconds: float) -> str:
    """
    Return a duration as ``1e5 s``.

    :param seconds: the duration, s (a power of ten here).
    """
    mantissa, exponent = f'{seconds:.0e}'.split('e')
    return f'{mantissa}e{int(exponent)} s'


def analyse(name: str, dt_ns: int, ticks: int) -> Tuple[numpy.ndarray, ...]:
    """
    Return taus, measured, closed form, band low and band high of the x gyro of a preset.

    :param name: the preset.
    :param dt_ns: the tick length, ns.
    :param ticks: the number of ticks.
    """
    spec = preset(name, seed=SEED)
    dt = dt_ns * 1e-9
    errors = simulate_at_rest(spec, dt_ns, ticks)['gyro']
    factors = averaging_factors(ticks + 1, TAUS_PER_DECADE, 0.1)
    measured = measured_deviation(errors, dt, factors)[:, 0]
    closed, low, high, _, _ = closed_form_band(spec.gyro, factors, dt, ticks + 1, CONFIDENCE)
    return factors * dt, measured, closed[:, 0], low[:, 0], high[:, 0]


def coefficient_cells(taus: numpy.ndarray, measured: numpy.ndarray) -> List[str]:
    """
    Return N, B and K read off a curve, in datasheet units, with their tau ranges.

    :param taus: averaging times, s.
    :param measured: the Allan deviation, rad/s.
    """
    found = read_noise_coefficients(taus, measured)
    cells = []
    for name in ('noise_density', 'bias_instability', 'random_walk'):
        fitted = getattr(found, name)
        if fitted is None:
            cells.append('not found')
            continue
        value, unit = datasheet_value('gyro', name, fitted.value)
        cells.append(f'{value:.3g} {unit} ({fitted.tau_min:.3g} .. {fitted.tau_max:.3g} s)')
    return cells


def main() -> int:
    """Run the three presets, print the table and draw the figure if asked; return 0."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--plot', metavar='FILE.png', help='draw the figure')
    args = parser.parse_args()
    figure = new_figure(8.0, 5.0)
    axes = figure.subplots()
    rows = [('preset, tau s', 'measured', 'closed form', '95 % band', 'in band')]
    coefficients = [('preset (dt, T)', 'N', 'B', 'K', 'run, s')]
    for name, dt_ns, ticks in RUNS:
        start = time.perf_counter()
        taus, measured, closed, low, high = analyse(name, dt_ns, ticks)
        seconds = time.perf_counter() - start
        for row in numpy.flatnonzero(numpy.log10(taus / taus[0]) % 1.0 == 0.0):
            inside = 'yes' if low[row] <= measured[row] <= high[row] else 'NO'
            rows.append((f'{name} {taus[row]:g}', f'{measured[row]:.4g}', f'{closed[row]:.4g}',
                         f'{low[row]:.4g} .. {high[row]:.4g}', inside))
        dt = dt_ns * 1e-9
        coefficients.append((f'{name} (dt = {dt:g} s, {span(ticks * dt)})',
                             *coefficient_cells(taus, measured), f'{seconds:.1f}'))
        color = COLORS[name]
        axes.fill_between(taus, low, high, color=color, alpha=0.2, linewidth=0)
        axes.loglog(taus, closed, color=color, linestyle='--', linewidth=1.0)
        axes.loglog(taus, measured, color=color, linewidth=1.2,
                    label=f'{name} (dt = {dt:g} s, {span(ticks * dt)})')
    print(f'gyro x at rest, seed {SEED}: Allan deviation, rad/s')
    print(table(rows))
    print()
    print('read off the measured curve')
    print(table(coefficients))
    if args.plot:
        axes.plot([], [], color='black', linestyle='--', linewidth=1.0, label='closed form')
        axes.fill_between([], [], [], color='grey', alpha=0.3, linewidth=0,
                          label=f'{100 * CONFIDENCE:g} % band of the measured curve')
        axes.set_xlabel('tau, s')
        axes.set_ylabel('gyro Allan deviation, rad/s')
        axes.set_title(f'Error-model presets, gyro x at rest (seed {SEED})', fontsize=10)
        axes.grid(True, which='both', linewidth=0.3)
        axes.legend(fontsize=8)
        save_png(figure, args.plot)
        print(f'plot: {args.plot}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
