"""``quat_ref leaderboard``: a campaign's estimators ranked, as Markdown, HTML and a plot."""

import argparse
from dataclasses import replace
import os
import shlex
import sys
from typing import List, Optional, Tuple, TYPE_CHECKING

from . import CommandError, EXIT_STATUS
from .common import add_output_option, default_results_folder, load_campaign
from ..core.campaign.ranking import DEFAULT_RANKING_METRIC, rank_boards, RANKING_METRICS
from ..core.campaign.runs import RunGrid, RunResult
from ..core.campaign.summary import CampaignSummary
from ..core.errors import quoted
from ..formats.files import atomic_output, file_name

if TYPE_CHECKING:  # the pages are imported when written
    from ..formats.leaderboard_pages import Leaderboard

#: Largest notes file read, bytes.
MAX_NOTES_BYTES = 1 << 16
#: The outputs, in the order they are written and named in the commands.
OUTPUTS = ('markdown', 'html', 'plot')


def register(subparsers: argparse._SubParsersAction) -> None:
    """
    Add the ``leaderboard`` subcommand.

    :param subparsers: the ``quat_ref`` subparsers.
    """
    parser = subparsers.add_parser(
        'leaderboard', help="rank a campaign's estimators: Markdown, HTML and a plot",
        description='Rank the estimators of a campaign whose runs quat_ref montecarlo has '
                    'computed: per motion and error grade (and timing and duration), by the '
                    "mean over the seeds of one run's metric, with its spread, the winner "
                    'marked (docs/leaderboard.md). The same results give the same bytes.',
        epilog=f'Exit status: 0 on success, {EXIT_STATUS}. Example: quat_ref leaderboard '
               'examples/leaderboard.yaml --results leaderboard_results --markdown board.md '
               '--html board.html --plot board.png.')
    parser.add_argument('campaign', metavar='CAMPAIGN.yaml',
                        help='the campaign file the results are of')
    parser.add_argument('--results', metavar='DIR',
                        help='its results folder, every run computed (default: that of '
                             'quat_ref montecarlo without --out: the campaign file name '
                             'without .yaml, plus _results)')
    parser.add_argument('--metric', choices=RANKING_METRICS, default=DEFAULT_RANKING_METRIC,
                        help="the run's metric ranked by its mean over the seeds (default: "
                             '%(default)s)')
    add_output_option(parser, '--markdown', metavar='FILE.md', help='write the tables')
    add_output_option(parser, '--html', metavar='FILE.html',
                      help='write them as one page (inline style, the plot by its relative '
                           'path)')
    add_output_option(parser, '--plot', metavar='FILE.png',
                      help="draw each estimator's mean and spread per motion and grade")
    parser.add_argument('--notes', metavar='NOTES.md',
                        help='Markdown put after the commands, in both pages: # headings, '
                             'paragraphs, "- " lists, ``` code blocks, `code`, **bold**, '
                             '[links](address)')
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """
    Rank the campaign's results and write the outputs; return the exit status.

    :param args: the parsed arguments.
    """
    from ..formats.leaderboard_pages import Leaderboard, markdown, page_html

    paths = [os.path.abspath(getattr(args, output)) for output in OUTPUTS
             if getattr(args, output)]
    if not paths:
        raise CommandError('nothing to write: give --markdown, --html or --plot')
    if len(set(paths)) < len(paths):
        raise CommandError('--markdown, --html and --plot name the same file: give each its '
                           'own')
    if args.plot:
        from ..formats.figures import require_matplotlib

        require_matplotlib('--plot')
    notes = _read_notes(args.notes) if args.notes else ''
    campaign = load_campaign(args.campaign)
    folder = args.results or default_results_folder(args.campaign)
    summary = CampaignSummary(_stored_results(campaign.runs, folder, args.campaign))
    boards = tuple(rank_boards(summary, campaign.runs, args.metric))
    durations = len(campaign.runs.durations)
    name = file_name(args.campaign)
    page = Leaderboard(title=f'Leaderboard of {name}', commands=_commands(args, folder),
                       notes=notes, metric=args.metric, boards=boards, durations=durations)
    if args.markdown:
        _write_text(args.markdown, markdown(_with_plot(page, args.plot, args.markdown)))
    if args.html:
        _write_text(args.html, page_html(_with_plot(page, args.plot, args.html)))
    if args.plot:
        from ..formats.figures import draw_leaderboard, save_png

        title = f'quat_ref leaderboard {file_name(args.campaign)}: {args.metric}, mean ± std'
        estimators = [estimator.name for estimator in campaign.runs.estimators]
        save_png(draw_leaderboard(boards, estimators, durations, args.metric, title), args.plot)
    written = ', '.join(getattr(args, output) for output in OUTPUTS if getattr(args, output))
    print(f'quat_ref leaderboard: {len(boards)} boards of {len(summary.runs)} runs; wrote '
          f'{written}', file=sys.stderr)
    return 0


def _stored_results(runs: RunGrid, folder: str, campaign: str) -> List[RunResult]:
    """Return every run's stored result; refuse a folder that lacks any (naming the first)."""
    from ..runner.store import ResultStore

    way_on = f'run quat_ref montecarlo {campaign} --out {folder}'
    if not os.path.isdir(folder):
        raise CommandError(f'results folder {quoted(folder)} does not exist: {way_on} first, '
                           'or give --results the folder it wrote')
    if not os.path.isdir(os.path.join(folder, 'runs')):
        raise CommandError(f'{quoted(folder)} is not a campaign results folder (it has no '
                           f'runs folder): give --results the folder quat_ref montecarlo '
                           'wrote')
    store = ResultStore(folder)
    results: List[RunResult] = []
    missing = 0
    first: Optional[str] = None
    for spec in runs:
        result, reason = store.read(spec.key())
        if result is None:
            missing += 1
            if first is None:
                first = f'{spec.label()}: {store.path(spec.key())} ' + (reason or 'is missing')
            continue
        results.append(result)
    if not results:
        raise CommandError(f'{quoted(folder)} holds no run of {campaign} (the results of '
                           f'another campaign?): {way_on}')
    if missing:
        raise CommandError(f'{missing} of {len(runs)} runs of {campaign} have no result in '
                           f'{quoted(folder)} (first: {first}): {way_on} to compute them')
    return results


def _commands(args: argparse.Namespace, folder: str) -> Tuple[str, str]:
    """Return the command lines that compute the results and write these outputs."""
    board = ['quat_ref', 'leaderboard', args.campaign, '--results', folder]
    if args.metric != DEFAULT_RANKING_METRIC:
        board += ['--metric', args.metric]
    for output in OUTPUTS:
        if getattr(args, output):
            board += [f'--{output}', getattr(args, output)]
    if args.notes:
        board += ['--notes', args.notes]
    return (shlex.join(['quat_ref', 'montecarlo', args.campaign, '--out', folder]),
            shlex.join(board))


def _with_plot(page: 'Leaderboard', plot: Optional[str], output: str) -> 'Leaderboard':
    """Return the page naming the plot by its path relative to the page's folder."""
    if not plot:
        return page
    relative = os.path.relpath(os.path.abspath(plot),
                               os.path.dirname(os.path.abspath(output)))
    return replace(page, plot=relative.replace(os.sep, '/'))


def _read_notes(path: str) -> str:
    """Return the notes file's text; refuse one unreadable, not UTF-8 or too long."""
    try:
        with open(path, encoding='utf-8') as stream:
            text = stream.read(MAX_NOTES_BYTES + 1)
    except OSError as error:
        raise CommandError(f'--notes {quoted(path)}: cannot be read ({error.strerror})'
                           ) from None
    except UnicodeDecodeError:
        raise CommandError(f'--notes {quoted(path)}: is not UTF-8 text') from None
    if len(text) > MAX_NOTES_BYTES:
        raise CommandError(f'--notes {quoted(path)}: longer than {MAX_NOTES_BYTES} characters')
    return text


def _write_text(path: str, text: str) -> None:
    with atomic_output(path) as stream:
        stream.write(text)
