"""
Every figure the package draws, as PNG: one look for all of them (matplotlib, loaded lazily).

The ``quat_ref`` subcommands compute the data and draw it here: ``plot`` the paper's
quasi-coordinates and trajectories, ``bench`` every algorithm's error angle, ``evaluate`` an
estimate's error against the truth, ``allan`` the Allan deviations in their bands,
``montecarlo`` a campaign's error percentiles and mean NEES, and ``leaderboard`` its
estimators' means and spreads. matplotlib is imported when a
figure is made (:func:`new_figure`), never by importing this module.
"""

from typing import Any, Dict, List, Optional, Sequence

import numpy
from numpy.typing import NDArray

from .files import atomic_output
from ..core.algebra.timebase import ns_to_seconds
from ..core.campaign.ranking import Board
from ..core.campaign.summary import CampaignSummary, nees_mean_bounds
from ..core.errors import import_extra
from ..core.estimators.attitude import AlgorithmResult
from ..core.scoring.consistency import chi_square_interval, NEES_CONFIDENCE, NEES_DOF
from ..core.scoring.tracker import ErrorSamples


def require_matplotlib(needed_by: str) -> None:
    """
    Check, before any work, that matplotlib (the ``plots`` extra) can be imported.

    :param needed_by: what draws, e.g. ``--plot``.
    :raises ExtraError: naming the extra, if it cannot.
    """
    import_extra('matplotlib', 'plots', needed_by)


def new_figure(width: float, height: float) -> Any:
    """
    Return a matplotlib Figure drawn with Agg, without pyplot's global state.

    :param width: inches.
    :param height: inches.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), layout='constrained')
    FigureCanvasAgg(figure)
    return figure


def save_png(figure: Any, path: str) -> None:
    """
    Write the figure as PNG, atomically.

    :param figure: a figure from :func:`new_figure`.
    :param path: the file.
    """
    with atomic_output(path, binary=True) as stream:
        figure.savefig(stream, format='png', dpi=100)


# --- quat_ref plot: the paper's figures.

#: The six configuration-space trajectories of the paper: (horizontal, vertical) components.
TRAJECTORIES = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))


def draw_quasi(times: NDArray, increments: NDArray, title: str) -> Any:
    """
    Return the figure of the increments per axis against time.

    :param times: tick end times, s.
    :param increments: theta*_n, rad, (N, 3).
    :param title: the figure title.
    """
    figure = new_figure(9.0, 7.0)
    axes = figure.subplots(3, 1, sharex=True)
    for axis, (ax, color) in enumerate(zip(axes, ('tab:blue', 'tab:orange', 'tab:green'))):
        ax.plot(times, increments[:, axis], color=color, linewidth=0.8)
        ax.set_ylabel(f'$\\theta^*_{axis + 1}$, rad')
        ax.grid(True, alpha=0.4)
    axes[-1].set_xlabel('t, s')
    figure.suptitle('Quasi-coordinates (exact increments per tick)\n' + title)
    return figure


def draw_trajectories(quaternions: NDArray, title: str) -> Any:
    """
    Return the figure of the six configuration-space trajectories.

    :param quaternions: the attitude at the tick instants, (N, 4), scalar first.
    :param title: the figure title.
    """
    figure = new_figure(12.0, 8.0)
    axes = figure.subplots(2, 3)
    for ax, (horizontal, vertical) in zip(axes.flat, TRAJECTORIES):
        ax.plot(quaternions[:, horizontal], quaternions[:, vertical], linewidth=0.6)
        ax.plot(quaternions[:1, horizontal], quaternions[:1, vertical], 'o', color='tab:red',
                markersize=4, label='t = 0')
        ax.set_xlabel(f'$\\lambda_{horizontal}$')
        ax.set_ylabel(f'$\\lambda_{vertical}$')
        ax.set_title(f'$\\lambda_{vertical}(\\lambda_{horizontal})$')
        ax.set_xlim(-1.05, 1.05)
        ax.set_ylim(-1.05, 1.05)
        ax.set_aspect('equal')
        ax.grid(True, alpha=0.4)
    axes.flat[0].legend(loc='lower left', fontsize='small')
    figure.suptitle('Configuration-space trajectories of the attitude quaternion\n' + title)
    return figure


# --- quat_ref bench: the algorithms against the exact truth.

def draw_errors(results: List[AlgorithmResult], title: str) -> Any:
    """
    Return the figure of every algorithm's error angle against time, log scale.

    :param results: the results.
    :param title: the figure title.
    """
    figure = new_figure(10.0, 6.0)
    ax = figure.subplots()
    styles = ['-', '--', '-.', ':']
    for index, result in enumerate(results):
        positive = result.plot_angles > 0.0
        ax.plot(result.plot_times[positive], result.plot_angles[positive],
                styles[index // 10 % len(styles)], linewidth=1.2,
                label=f'{result.algorithm.name} (T = {result.update_interval:g} s)')
    ax.set_yscale('log')
    ax.set_xlabel('t, s')
    ax.set_ylabel('attitude error angle, rad (largest in each window)')
    ax.grid(True, which='both', alpha=0.35)
    ax.legend(fontsize='small', ncol=2, loc='best')
    ax.set_title('Attitude error against exact truth\n' + title)
    return figure


# --- quat_ref evaluate: an estimate against the truth.

def draw_estimate_errors(kept: List[ErrorSamples], t0_ns: int, title: str,
                         threshold_deg: Optional[float]) -> Any:
    """
    Return the figure of ``quat_ref evaluate``: an estimate's attitude error against time.

    The error rotation vector per axis, its angle (and the threshold), the tilt and the yaw,
    and the NEES of the samples that have one.

    :param kept: the error samples, in order.
    :param t0_ns: the stamp of model time 0, ns.
    :param title: the figure title's second line.
    :param threshold_deg: the error angle drawn as the limit, deg, or None.
    """
    stamps = numpy.concatenate([s.stamps_ns for s in kept])
    times = ns_to_seconds(stamps - t0_ns)
    vectors = numpy.degrees(numpy.concatenate([s.vectors for s in kept]))
    angles = numpy.degrees(numpy.concatenate([s.angles for s in kept]))
    tilt = numpy.degrees(numpy.concatenate([s.tilt for s in kept]))
    yaw = numpy.degrees(numpy.concatenate([s.yaw for s in kept]))
    nees = numpy.concatenate([s.nees for s in kept])
    with_nees = bool(numpy.isfinite(nees).any())
    figure = new_figure(9.0, 10.5 if with_nees else 8.5)
    axes = figure.subplots(4 if with_nees else 3, 1, sharex=True)
    top, middle, split = axes[:3]
    styles: Dict[str, str] = {'x': 'tab:blue', 'y': 'tab:orange', 'z': 'tab:green'}
    for axis, (name, color) in enumerate(styles.items()):
        top.plot(times, vectors[:, axis], color=color, linewidth=0.8, label=f'error {name}')
    top.set_ylabel('error rotation vector (body), deg')
    top.legend(loc='best', fontsize='small')
    middle.plot(times, angles, color='black', linewidth=0.8, label='error angle')
    if threshold_deg is not None:
        middle.axhline(threshold_deg, color='tab:red', linestyle='--',
                       label=f'threshold {threshold_deg:g} deg')
    middle.set_ylabel('error angle, deg')
    middle.legend(loc='best', fontsize='small')
    # The tilt is drawn last: it is often the smaller, and would vanish under the yaw.
    split.plot(times, yaw, color='tab:brown', linewidth=0.8, label='yaw (heading, signed)')
    split.plot(times, tilt, color='tab:purple', linewidth=0.8, label='tilt (roll/pitch)')
    split.set_ylabel('tilt and yaw error, deg')
    split.legend(loc='best', fontsize='small')
    if with_nees:
        _draw_nees(axes[3], times, nees)
    axes[-1].set_xlabel('model time t = stamp - t0, s')
    for ax in axes:
        ax.grid(True, alpha=0.4)
    figure.suptitle(f'Attitude error against exact truth\n{title}')
    return figure


def _draw_nees(ax: Any, times: numpy.ndarray, nees: numpy.ndarray) -> None:
    """Draw the NEES of the samples that have one, with the per-sample interval."""
    used = numpy.isfinite(nees)
    low, high = chi_square_interval(NEES_DOF, NEES_CONFIDENCE)
    ax.semilogy(times[used], numpy.maximum(nees[used], 1e-6), color='tab:gray', linewidth=0.6,
                label='NEES')
    for bound in (low, high):
        ax.axhline(bound, color='tab:red', linestyle='--', linewidth=0.8)
    ax.axhline(NEES_DOF, color='black', linewidth=0.8, label=f'expected {NEES_DOF}')
    ax.set_ylabel('NEES (log)')
    ax.legend(loc='best', fontsize='small',
              title=f'{100.0 * NEES_CONFIDENCE:g} % chi-square({NEES_DOF}): '
                    f'[{low:.3g}, {high:.3g}]', title_fontsize='small')


# --- quat_ref allan: the Allan deviations in their bands.

#: The colour of each axis.
AXIS_COLORS = ('tab:blue', 'tab:orange', 'tab:green')


def draw_allan_curves(axes: Any, curve: Any, confidence: float, axis_names: str, unit: str,
                      label_prefix: str = '') -> None:
    """
    Draw one sensor's measured curves, closed form and band on a log-log axes.

    Axes with equal closed forms share one black curve and grey band.

    :param axes: a matplotlib Axes.
    :param curve: the curves, a ``SensorCurves`` of ``quat_ref allan``.
    :param confidence: the band's probability, for the legend.
    :param axis_names: the name of each axis, in order.
    :param unit: the unit of the Allan deviation.
    :param label_prefix: put before every legend entry.
    """
    percent = f'{100.0 * confidence:g} %'
    for axis, (name, color) in enumerate(zip(axis_names, AXIS_COLORS)):
        axes.loglog(curve.taus, curve.measured[:, axis], color=color, linewidth=1.2,
                    label=f'{label_prefix}measured {name}')
    if curve.closed is not None:
        same = all(numpy.array_equal(curve.closed[:, 0], curve.closed[:, axis],
                                     equal_nan=True) for axis in (1, 2))
        drawn = [(0, 'black', '')] if same else [
            (axis, color, f' {name}')
            for axis, (name, color) in enumerate(zip(axis_names, AXIS_COLORS))]
        for axis, color, name in drawn:
            axes.fill_between(curve.taus, curve.band_low[:, axis], curve.band_high[:, axis],
                              color='grey' if same else color, alpha=0.25, linewidth=0,
                              label=f'{label_prefix}{percent} band{name}')
            axes.loglog(curve.taus, curve.closed[:, axis], color=color, linestyle='--',
                        linewidth=1.0, label=f'{label_prefix}closed form{name}')
    axes.set_xlabel('tau, s')
    axes.set_ylabel(f'Allan deviation, {unit}')
    axes.grid(True, which='both', linewidth=0.3)


def draw_allan(curves: Sequence[Any], title: str, confidence: float, axis_names: str,
               units: Dict[str, str], sensor_names: Dict[str, str]) -> Any:
    """
    Return the log-log figure of ``quat_ref allan``: a panel per sensor.

    :param curves: per sensor, its ``SensorCurves``.
    :param title: the figure title (the input analysed).
    :param confidence: the band's probability.
    :param axis_names: the name of each axis, in order.
    :param units: per sensor, the unit of its Allan deviation.
    :param sensor_names: per sensor, the title of its panel.
    """
    figure = new_figure(8.0, 4.0 * len(curves))
    panels = figure.subplots(len(curves), 1, squeeze=False)[:, 0]
    for panel, curve in zip(panels, curves):
        draw_allan_curves(panel, curve, confidence, axis_names, units[curve.sensor])
        panel.set_title(sensor_names[curve.sensor], fontsize=10)
        panel.legend(fontsize=7, ncol=2)
    figure.suptitle(title, fontsize=8, wrap=True)
    return figure


# --- quat_ref montecarlo: a campaign's runs.

def draw_bands(summary: CampaignSummary, title: str) -> Any:
    """
    Return the figure: error-angle percentiles against time, and the mean NEES in its bounds.

    :param summary: the campaign's completed runs.
    :param title: the figure's title.
    """
    groups = summary.groups()
    fields = summary.group_fields()
    with_nees = {group: summary.bands(group) for group in groups}
    has_nees = any(bands['nees_runs'].any() for bands in with_nees.values())
    figure = new_figure(10.0, 8.0 if has_nees else 5.0)
    axes = figure.subplots(2 if has_nees else 1, 1, squeeze=False)[:, 0]
    for index, (group, bands) in enumerate(with_nees.items()):
        label = ' / '.join(f'{value:g}s' if field == 'duration_s' else str(value)
                           for field, value in zip(fields, group))
        colour = f'C{index % 10}'
        axes[0].plot(bands['times'], bands['p50'], color=colour, label=f'{label} (median)')
        axes[0].fill_between(bands['times'], bands['p5'], bands['p95'], color=colour,
                             alpha=0.2, linewidth=0)
        if has_nees and bands['nees_runs'].any():
            axes[1].plot(bands['times'], bands['nees_mean'], color=colour, label=label)
            runs = int(bands['nees_runs'].max())
            low, high = nees_mean_bounds(runs)
            axes[1].axhspan(low, high, color=colour, alpha=0.1)
    axes[0].set_yscale('log')
    axes[0].set_ylabel('attitude error angle, rad\n(median, band: 5th-95th percentile)')
    axes[0].set_title(title)
    axes[0].grid(True, which='both', alpha=0.35)
    axes[0].legend(fontsize='small', loc='best')
    if has_nees:
        axes[1].axhline(3.0, color='k', linewidth=0.8)
        axes[1].set_yscale('log')
        axes[1].set_ylabel('mean NEES over the runs\n(band: 95 % chi-square bounds)')
        axes[1].grid(True, which='both', alpha=0.35)
        axes[1].legend(fontsize='small', loc='best')
    axes[-1].set_xlabel('t, s')
    return figure


# --- quat_ref leaderboard: a campaign's estimators ranked.

def draw_leaderboard(boards: Sequence[Board], estimators: Sequence[str], durations: int,
                     metric: str, title: str) -> Any:
    """
    Return the figure: a panel per motion, each estimator's mean and spread per condition.

    Each estimator is a marker at its mean over the seeds with a bar of one standard
    deviation, log scale, the conditions (grade, timing, duration) along x; a mean of 0 (exact
    data) is not drawn on the log scale.

    :param boards: the boards, in the campaign's order.
    :param estimators: the estimators, in the legend's order (the campaign's).
    :param durations: the campaign's number of durations (:meth:`Board.condition`).
    :param metric: the ranked metric's name.
    :param title: the figure's title.
    """
    motions = list(dict.fromkeys(board.motion for board in boards))
    conditions = list(dict.fromkeys(board.condition(durations) for board in boards))
    columns = min(2, len(motions))
    rows = -(-len(motions) // columns)
    figure = new_figure(6.0 * columns, 3.6 * rows + 1.0)
    panels = list(figure.subplots(rows, columns, squeeze=False).flat)
    width = 0.8 / max(len(estimators), 1)
    markers = 'osD^v<>Ph*X'
    for panel, motion in zip(panels, motions):
        for index, estimator in enumerate(estimators):
            points = [(position + (index - (len(estimators) - 1) / 2) * width, standing)
                      for position, condition in enumerate(conditions)
                      for board in boards
                      if board.motion == motion and board.condition(durations) == condition
                      for standing in board.standings if standing.estimator == estimator
                      and standing.mean > 0.0]
            if not points:
                continue
            spread = numpy.array([0.0 if not numpy.isfinite(s.std) else s.std
                                  for _, s in points])
            means = numpy.array([s.mean for _, s in points])
            low = numpy.minimum(spread, means * 0.999)  # a log axis takes no bar below zero
            panel.errorbar([x for x, _ in points], means, yerr=[low, spread],
                           fmt=markers[index % len(markers)], color=f'C{index % 10}',
                           markersize=4, capsize=2, linewidth=0.8, label=estimator)
        panel.set_yscale('log')
        panel.set_xticks(range(len(conditions)), conditions)
        panel.set_xlim(-0.5, len(conditions) - 0.5)
        panel.set_title(motion, fontsize=10)
        panel.set_ylabel(f'{metric}, rad')
        panel.grid(True, axis='y', alpha=0.35)
    for panel in panels[len(motions):]:
        panel.set_visible(False)
    handles, labels = figure.axes[0].get_legend_handles_labels()
    figure.legend(handles, labels, loc='outside lower center', ncol=min(len(labels), 9),
                  fontsize='small')
    figure.suptitle(title)
    return figure
