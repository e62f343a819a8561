"""
A campaign's leaderboard as Markdown and as one self-contained HTML page.

Every number is written with the significant digits the ranking compares (``SIGNIFICANT``)
and every list in a fixed order, and nothing of the machine or the hour is written, so the
same results give the same bytes.
"""

from dataclasses import dataclass
import html
import math
import re
from typing import Callable, List, Optional, Sequence, Tuple

from ..core.campaign.ranking import Board, SIGNIFICANT, Standing, wins

#: The winner's mark, after its rank.
WINNER_MARK = '★'
#: Inline Markdown the notes may use, and their HTML: `code`, **bold**, [text](address).
INLINE_MARKUP = (
    (re.compile(r'`([^`]+)`'), r'<code>\1</code>'),
    (re.compile(r'\*\*([^*]+)\*\*'), r'<strong>\1</strong>'),
    (re.compile(r'\[([^\]]+)\]\(([^)\s]+)\)'), r'<a href="\2">\1</a>'),
)
#: The page's style: system fonts, striped tables, the winner's row highlighted.
STYLE = """
body { font-family: system-ui, -apple-system, 'Segoe UI', sans-serif; max-width: 70em;
       margin: 2em auto; padding: 0 1em; color: #222; line-height: 1.45; }
h1, h2, h3 { line-height: 1.2; }
code, pre { font-family: ui-monospace, 'SFMono-Regular', Menlo, Consolas, monospace;
            font-size: 0.92em; }
pre { background: #f5f5f5; padding: 0.7em 1em; overflow-x: auto; border-radius: 4px; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th { background: #eef1f5; }
td.name, th.name { text-align: left; }
tbody tr:nth-child(even) { background: #fafafa; }
tr.winner { background: #fff4cc !important; font-weight: 600; }
img { max-width: 100%; height: auto; }
""".strip()


@dataclass(frozen=True)
class Leaderboard:
    """
    What a leaderboard page shows.

    :param title: the page's title.
    :param commands: the command lines that reproduce it, in order.
    :param notes: Markdown put after the commands (see :func:`notes_html`), or ``''``.
    :param metric: the ranked metric's name, e.g. ``rms_rad``.
    :param boards: the boards, in the campaign's order.
    :param durations: the campaign's number of durations.
    :param plot: the plot's path relative to the page, or ``''``.
    """

    title: str
    commands: Tuple[str, ...]
    notes: str
    metric: str
    boards: Tuple[Board, ...]
    durations: int
    plot: str = ''


def number(value: float) -> str:
    """
    Return a number with ``SIGNIFICANT`` significant digits, or ``n/a`` if not finite.

    :param value: the number.
    """
    if not math.isfinite(value):
        return 'n/a'
    return f'{value:.{SIGNIFICANT - 1}e}'


def interval(standing: Standing) -> str:
    """
    Return the 95 % interval of a standing's mean as ``low .. high``.

    :param standing: the standing.
    """
    if not math.isfinite(standing.ci_low):
        return 'n/a'
    return f'{number(standing.ci_low)} .. {number(standing.ci_high)}'


#: The split columns besides the ranked metric's: each is left out when it is the one ranked.
SPLITS = ('tilt_rms_rad', 'yaw_rms_rad')


def columns(metric: str) -> Tuple[str, ...]:
    """
    Return the headings of a board's table.

    :param metric: the ranked metric's name.
    """
    return (('rank', 'estimator', f'{metric} mean', 'std over seeds', '95 % CI of the mean',
             'median') + tuple(f'{split} mean' for split in SPLITS if split != metric)
            + ('runs',))


def cells(standing: Standing, metric: str) -> Tuple[str, ...]:
    """
    Return a standing's cells, in the order of :func:`columns`.

    :param standing: the standing.
    :param metric: the ranked metric's name.
    """
    rank = f'{standing.rank} {WINNER_MARK}' if standing.winner else str(standing.rank)
    splits = {'tilt_rms_rad': standing.tilt_rms, 'yaw_rms_rad': standing.yaw_rms}
    return ((rank, standing.estimator, number(standing.mean), number(standing.std),
             interval(standing), number(standing.median))
            + tuple(number(splits[split]) for split in SPLITS if split != metric)
            + (str(standing.runs),))


def motions(board: Leaderboard) -> List[str]:
    """
    Return the motions of the boards, in order, each once.

    :param board: the leaderboard.
    """
    return list(dict.fromkeys(b.motion for b in board.boards))


def _winners_cell(board: Board, markup: Callable[[str], str]) -> str:
    first = [s for s in board.standings if s.winner]
    if not first:
        return 'no run'
    names = ', '.join(markup(s.estimator) for s in first)
    return f'{names} {number(first[0].mean)}'


def _overview(page: Leaderboard) -> Tuple[List[str], List[List[Board]]]:
    """Return the overview's column names and its rows of boards, a row per motion."""
    conditions = list(dict.fromkeys(b.condition(page.durations) for b in page.boards))
    rows = []
    for motion in motions(page):
        by_condition = {b.condition(page.durations): b for b in page.boards
                        if b.motion == motion}
        rows.append([by_condition[c] for c in conditions])
    return conditions, rows


def _wins_line(page: Leaderboard) -> str:
    counted = ', '.join(f'{name} {count}' for name, count in wins(page.boards))
    return (f'Boards won ({len(page.boards)} in all; a shared first place counts for each): '
            f'{counted}.')


def _reading(metric: str) -> str:
    return (f'Each board ranks the estimators by the mean over the seeds of `{metric}` (one '
            'value per run, rad), smallest first; the spread is its standard deviation over '
            'the seeds and the 95 % Student-t interval of the mean. Means equal to the '
            f'{SIGNIFICANT} digits shown share a rank; the winners are marked {WINNER_MARK}.')


def _md(text: str) -> str:
    """Return text for a Markdown table's cell: its bars escaped."""
    return text.replace('|', '\\|')


def markdown(page: Leaderboard) -> str:
    """
    Return the leaderboard as Markdown (GitHub tables).

    :param page: the leaderboard.
    """
    lines = [f'# {page.title}', '', 'Reproduce (byte for byte, the outputs not existing yet):',
             '', '```sh', *page.commands, '```', '']
    if page.notes:
        lines += [page.notes.strip('\n'), '']
    conditions, rows = _overview(page)
    lines += ['## Winners', '', _reading(page.metric), '',
              '| motion | ' + ' | '.join(map(_md, conditions)) + ' |',
              '| --- |' + ' --- |' * len(conditions)]
    for row in rows:
        cells_ = [_winners_cell(b, lambda name: f'**{_md(name)}**') for b in row]
        lines.append(f'| {_md(row[0].motion)} | ' + ' | '.join(cells_) + ' |')
    lines += ['', _wins_line(page), '']
    if page.plot:
        lines += [f'![{page.metric} mean per estimator, motion and grade]({page.plot})', '']
    heads = columns(page.metric)
    for motion in motions(page):
        lines += [f'## {motion}', '']
        for board in (b for b in page.boards if b.motion == motion):
            lines += [f'### {motion} / {board.condition(page.durations)}', '',
                      '| ' + ' | '.join(heads) + ' |', '|' + ' --- |' * len(heads)]
            for standing in board.standings:
                row_cells = [_md(cell) for cell in cells(standing, page.metric)]
                if standing.winner:
                    row_cells = [f'**{cell}**' for cell in row_cells]
                lines.append('| ' + ' | '.join(row_cells) + ' |')
            lines.append('')
    return '\n'.join(lines)


def notes_html(text: str) -> str:
    """
    Return the HTML of notes in a small Markdown: headings, paragraphs, lists, code blocks.

    Blocks are separated by blank lines: ``#``... headings, ```` ``` ```` fenced code, lines
    of ``- `` items, or a paragraph; inline, :data:`INLINE_MARKUP`. Everything else is text,
    escaped.

    :param text: the notes.
    """
    parts: List[str] = []
    lines = text.strip('\n').split('\n')
    index = 0
    while index < len(lines):
        line = lines[index]
        if not line.strip():
            index += 1
            continue
        if line.startswith('```'):
            end = next((i for i in range(index + 1, len(lines))
                        if lines[i].startswith('```')), len(lines))
            code = '\n'.join(lines[index + 1:end])
            parts.append(f'<pre><code>{html.escape(code)}</code></pre>')
            index = end + 1
            continue
        block: List[str] = []
        while index < len(lines) and lines[index].strip() and not (
                block and lines[index].startswith('```')):
            block.append(lines[index])
            index += 1
        parts.append(_block_html(block))
    return '\n'.join(parts)


def _block_html(block: Sequence[str]) -> str:
    """Return one block of notes as HTML: a heading, a list or a paragraph."""
    heading = re.match(r'(#{1,6}) (.*)', block[0])
    if heading and len(block) == 1:
        level = len(heading.group(1))
        return f'<h{level}>{_inline(heading.group(2))}</h{level}>'
    if block[0].startswith('- '):
        items: List[str] = []
        for line in block:
            if line.startswith('- '):
                items.append(line[2:])
            else:
                items[-1] += ' ' + line.strip()
        return '<ul>\n' + '\n'.join(f'<li>{_inline(item)}</li>' for item in items) + '\n</ul>'
    return f'<p>{_inline(" ".join(line.strip() for line in block))}</p>'


def _inline(text: str) -> str:
    text = html.escape(text, quote=True)
    for pattern, replacement in INLINE_MARKUP:
        text = pattern.sub(replacement, text)
    return text


def _row(values: Sequence[str], tag: str, css: Optional[str] = None) -> str:
    opening = [f'<{tag} class="name">' if position == 1 else f'<{tag}>'
               for position in range(len(values))]
    cells_ = ''.join(f'{start}{html.escape(value)}</{tag}>'
                     for start, value in zip(opening, values))
    return f'<tr class="{css}">{cells_}</tr>' if css else f'<tr>{cells_}</tr>'


def page_html(page: Leaderboard) -> str:
    """
    Return the leaderboard as one HTML5 page: inline style, the plot by its relative path.

    :param page: the leaderboard.
    """
    title = html.escape(page.title)
    out = ['<!DOCTYPE html>', '<html lang="en">', '<head>', '<meta charset="utf-8">',
           '<meta name="viewport" content="width=device-width, initial-scale=1">',
           f'<title>{title}</title>', f'<style>\n{STYLE}\n</style>', '</head>', '<body>',
           f'<h1>{title}</h1>', '<p>Reproduce (byte for byte, the outputs not existing '
           'yet):</p>', '<pre><code>' + html.escape('\n'.join(page.commands)) + '</code></pre>']
    if page.notes:
        out.append(notes_html(page.notes))
    conditions, rows = _overview(page)
    out += ['<h2 id="winners">Winners</h2>', f'<p>{_inline(_reading(page.metric))}</p>',
            '<table>', '<thead>',
            '<tr><th class="name">motion</th>'
            + ''.join(f'<th>{html.escape(c)}</th>' for c in conditions) + '</tr>',
            '</thead>', '<tbody>']
    for position, row in enumerate(rows):
        board_cells = ''.join(
            f'<td>{_winners_cell(b, lambda name: f"<strong>{html.escape(name)}</strong>")}'
            '</td>' for b in row)
        out.append(f'<tr><td class="name"><a href="#motion-{position}">'
                   f'{html.escape(row[0].motion)}</a></td>{board_cells}</tr>')
    out += ['</tbody>', '</table>', f'<p>{html.escape(_wins_line(page))}</p>']
    if page.plot:
        out.append(f'<p><img src="{html.escape(page.plot)}" alt="{html.escape(page.metric)} '
                   'mean per estimator, motion and grade"></p>')
    heads = columns(page.metric)
    for position, motion in enumerate(motions(page)):
        out.append(f'<h2 id="motion-{position}">{html.escape(motion)}</h2>')
        for board in (b for b in page.boards if b.motion == motion):
            out += [f'<h3>{html.escape(motion)} / '
                    f'{html.escape(board.condition(page.durations))}</h3>',
                    '<table>', '<thead>', _row(heads, 'th'), '</thead>', '<tbody>']
            out += [_row(cells(s, page.metric), 'td', 'winner' if s.winner else None)
                    for s in board.standings]
            out += ['</tbody>', '</table>']
    out += ['</body>', '</html>', '']
    return '\n'.join(out)
