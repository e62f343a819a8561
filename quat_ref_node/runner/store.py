"""A campaign's results on disk: one file per run (by key), checked when read, and the tables."""

import csv
import hashlib
import json
import math
import os
from typing import Any, Dict, Optional, Sequence, Tuple

from ..core.bounded_json import parse_description
from ..core.campaign.runs import METRICS, parameter_fields, RunResult, TIMINGS
from ..core.errors import DescriptionError, quoted
from ..formats.files import atomic_output, OutputError

#: Table formats: Parquet (pyarrow) or CSV.
FORMATS = ('parquet', 'csv')
#: The ``format`` and ``format_version`` of a result file: a change of its layout is a new
#: version, and files of another are computed again.
RESULT_FILE_FORMAT = 'quat_ref_run_result'
RESULT_FILE_VERSION = 1
#: Largest result file read, bytes (10000 checkpoints of two floats take about 0.5 MB).
MAX_RESULT_FILE_BYTES = 1 << 23
#: Deepest nesting of a result file: the file, its result, the row or a list.
MAX_RESULT_FILE_DEPTH = 3


class ResultStore:
    """
    A results folder: ``runs/KEY.json`` per completed run, written atomically.

    A run is computed again only when its file is missing or does not hold it, so a campaign
    stopped or extended is resumed by running it again; failed runs are not stored (they are
    retried). A file holds its format and version, the run's key and a checksum of the result:
    one damaged, edited or copied from another run is not taken for the run.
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

    def read(self, key: str) -> Tuple[Optional[RunResult], str]:
        """
        Return a run's stored result, or None and why the file does not hold it.

        :param key: the run's key.
        :returns: the result and ``''``; None and ``''`` when there is no file; None and the
            reason when the file is unreadable, of another format or version, another run's,
            or its checksum does not match.
        """
        path = self.path(key)
        try:
            with open(path, encoding='utf-8') as stream:
                text = stream.read(MAX_RESULT_FILE_BYTES + 1)
        except FileNotFoundError:
            return None, ''
        except (OSError, UnicodeDecodeError) as error:
            return None, f'cannot be read ({getattr(error, "strerror", None) or error})'
        try:
            data = parse_description(text, 'result file', RESULT_FILE_FORMAT,
                                     RESULT_FILE_VERSION, MAX_RESULT_FILE_BYTES,
                                     MAX_RESULT_FILE_DEPTH)
        except DescriptionError as error:
            return None, f'is not a usable result file ({error.name}: expected {error.allowed})'
        result = data.get('result')
        if data.get('key') != key or not isinstance(result, dict) or result.get('key') != key:
            return None, f'holds the result of another run (key {str(data.get("key"))[:40]!r})'
        if data.get('checksum') != _checksum(result):
            return None, 'does not match its checksum (edited or damaged)'
        try:
            loaded = RunResult.from_dict(result)
        except (KeyError, TypeError, AttributeError):
            return None, 'does not hold a run result'
        if not loaded.ok:
            return None, 'holds a failed run'
        return loaded, ''

    def save(self, result: RunResult) -> None:
        """
        Store a completed run's result (floats round-trip exactly) with its key and checksum.

        :param result: the result, ``ok``.
        """
        data = result.as_dict()
        document = {'format': RESULT_FILE_FORMAT, 'format_version': RESULT_FILE_VERSION,
                    'key': result.key, 'checksum': _checksum(data), 'result': data}
        with atomic_output(self.path(result.key)) as stream:
            json.dump(document, stream, allow_nan=False)


def _checksum(data: Dict[str, Any]) -> str:
    """Return the SHA-256 of a result's canonical JSON text (floats by their repr)."""
    text = json.dumps(data, sort_keys=True, separators=(',', ':'), allow_nan=False)
    return 'sha256:' + hashlib.sha256(text.encode('utf-8')).hexdigest()


def prepare_writer(table_format: str) -> None:
    """
    Import what :func:`write_table` needs for ``table_format`` (Parquet: pyarrow, 0.7 s).

    A command calls this while its workers start, instead of after them.

    :param table_format: one of :data:`FORMATS`.
    """
    if table_format == 'parquet':
        import pyarrow
        import pyarrow.parquet  # noqa: F401

        pyarrow.array([0])  # pyarrow imports pandas when it builds its first array


def run_columns(timed: bool) -> Tuple[str, ...]:
    """
    Return the columns of the runs table, in order.

    :param timed: the campaign sweeps timings: a ``timing`` column after ``grade``.
    """
    return parameter_fields(timed) + METRICS + TIMINGS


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
