"""Plain text tables for the benchmark scripts (imported by them, not run)."""

from typing import List, Tuple


def table(rows: List[Tuple[str, ...]]) -> str:
    """
    Return rows as a plain text table; the first row is the header.

    :param rows: cells as strings.
    """
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = ['  '.join(cell.ljust(w) if i == 0 else cell.rjust(w)
                       for i, (cell, w) in enumerate(zip(row, widths))) for row in rows]
    lines.insert(1, '  '.join('-' * w for w in widths))
    return '\n'.join(lines)
