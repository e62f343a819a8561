"""A campaign's results on disk: one file per run (by key), and the tables."""

import csv
import json
import math
import os
from typing import Any, Dict, Sequence

from ..core.campaign.runs import METRICS, PARAMETER_FIELDS, RunResult, TIMINGS
from ..core.errors import quoted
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
            raise OutputError(f'cannot create {quoted(self.runs_folder)}: {error.strerror}; give '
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
