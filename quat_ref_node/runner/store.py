"""A campaign's results on disk: one file per run (by key), the tables and the plots."""

import csv
import json
import math
import os
from typing import Any, Dict, Sequence

from ..core.campaign.runs import (CampaignSummary, GROUP_FIELDS, METRICS, nees_mean_bounds,
                                  PARAMETER_FIELDS, RunResult, TIMINGS)
from ..formats.files import atomic_output, OutputError

#: Table formats: Parquet (pyarrow) or CSV.
FORMATS = ('parquet', 'csv')
#: The columns of the runs table, in order.
RUN_COLUMNS = PARAMETER_FIELDS + METRICS + TIMINGS


class ResultStore:
    """
    A results folder: ``runs/KEY.json`` per completed run, written atomically.

    A run is computed again only when its file is missing, so a campaign stopped or
    extended is resumed by running it again; failed runs are not stored (they are retried).
    """

    def __init__(self, folder: str) -> None:
        """
        Open (and create) the folder.

        :param folder: the results folder.
        :raises OutputError: if it cannot be created.
        """
        self.folder = folder
        self.runs_folder = os.path.join(folder, 'runs')
        try:
            os.makedirs(self.runs_folder, exist_ok=True)
        except OSError as error:
            raise OutputError(f'cannot create {self.runs_folder!r}: {error.strerror}; give '
                              '--out a folder you can write') from None

    def path(self, key: str) -> str:
        """
        Return the file of a run.

        :param key: the run's key.
        """
        return os.path.join(self.runs_folder, f'{key}.json')

    def has(self, key: str) -> bool:
        """
        Return True when the run's result is stored.

        :param key: the run's key.
        """
        return os.path.isfile(self.path(key))

    def load(self, key: str) -> RunResult:
        """
        Return a stored result.

        :param key: the run's key.
        """
        with open(self.path(key), encoding='utf-8') as stream:
            return RunResult.from_dict(json.load(stream))

    def save(self, result: RunResult) -> None:
        """
        Store a completed run's result (floats round-trip exactly).

        :param result: the result, ``ok``.
        """
        with atomic_output(self.path(result.key)) as stream:
            json.dump(result.as_dict(), stream, allow_nan=False)


def write_table(rows: Sequence[Dict[str, Any]], columns: Sequence[str], path: str,
                table_format: str) -> None:
    """
    Write rows as Parquet (pyarrow, columns typed from the values) or CSV (floats as repr).

    :param rows: the rows.
    :param columns: the columns, in order.
    :param path: the file.
    :param table_format: one of :data:`FORMATS`.
    """
    if table_format == 'parquet':
        import pyarrow
        import pyarrow.parquet

        table = pyarrow.table({column: [row.get(column) for row in rows]
                               for column in columns})
        with atomic_output(path, binary=True) as stream:
            pyarrow.parquet.write_table(table, stream)
        return
    with atomic_output(path) as stream:
        writer = csv.writer(stream, lineterminator='\n')
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_cell(row.get(column)) for column in columns])


def _cell(value: Any) -> Any:
    if isinstance(value, float):
        return 'nan' if math.isnan(value) else repr(value)
    return value


def draw_bands(summary: CampaignSummary, title: str) -> Any:
    """
    Return the figure: error-angle percentiles against time, and the mean NEES in its bounds.

    :param summary: the campaign's completed runs.
    :param title: the figure's title.
    """
    from ..formats.figures import new_figure

    groups = summary.groups()
    with_nees = {group: summary.bands(group) for group in groups}
    has_nees = any(bands['nees_runs'].any() for bands in with_nees.values())
    figure = new_figure(10.0, 8.0 if has_nees else 5.0)
    axes = figure.subplots(2 if has_nees else 1, 1, squeeze=False)[:, 0]
    for index, (group, bands) in enumerate(with_nees.items()):
        label = ' / '.join(f'{value:g}s' if field == 'duration_s' else str(value)
                           for field, value in zip(GROUP_FIELDS, group))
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
