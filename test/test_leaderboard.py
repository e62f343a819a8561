"""
Tests of ``quat_ref leaderboard``: the same results give the same bytes, the right numbers.

A reduced copy of examples/leaderboard.yaml (two motions, three seeds of 1 s) is computed once;
its pages rendered twice are byte-identical (the PNG too), and every cell of every board is
recomputed here from the run results of runs.csv (mean, standard deviation, Student-t interval
from scipy.stats, median) and the ranking checked against them. The committed
docs/leaderboard.md is checked against the committed campaign file on the paper's four cases
(every grade, estimator and seed, as the campaign runs them): their sections and their rows of
the winners are rendered again byte for byte, with the documented command's header. Bad
inputs are refused with one line each.
"""

import csv
from html.parser import HTMLParser
import math
import os
import shutil
import statistics

import pytest
from quat_ref_node.cli import main
from quat_ref_node.formats.leaderboard_pages import notes_html
import scipy.stats
import yaml

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLE = os.path.join(REPOSITORY, 'examples', 'leaderboard.yaml')
NOTES = os.path.join(REPOSITORY, 'examples', 'leaderboard_notes.md')
COMMITTED = os.path.join(REPOSITORY, 'docs', 'leaderboard.md')
#: The motions of the committed campaign whose rows are rendered again: the paper's four cases
#: (200 ticks a run: 20 s of the campaign's 2 minutes).
RERUN_MOTIONS = ('paper_fig1_2', 'paper_fig3_4', 'paper_fig5_6', 'paper_fig7_8')
#: The commands docs/leaderboard.md gives, as its first lines show them.
COMMANDS = ['quat_ref montecarlo examples/leaderboard.yaml --out leaderboard_results',
            'quat_ref leaderboard examples/leaderboard.yaml --results leaderboard_results '
            '--markdown docs/leaderboard.md --html docs/leaderboard.html '
            '--plot docs/leaderboard.png --notes examples/leaderboard_notes.md']
#: The elements HTML writes without an end tag.
VOID = {'meta', 'img', 'br', 'hr', 'link'}


def example_document() -> dict:
    """Return the committed campaign file's document."""
    with open(EXAMPLE, encoding='utf-8') as stream:
        return yaml.safe_load(stream)


def motion_name(entry: dict) -> str:
    """Return a motion entry's name, as the campaign names it (its file's, without .yaml)."""
    return entry.get('name') or os.path.splitext(os.path.basename(entry['params_file']))[0]


def montecarlo(campaign: str, out: str) -> None:
    """Compute a campaign on a process pool with CSV tables."""
    assert main(['montecarlo', campaign, '--out', out, '--engine', 'processes', '--workers',
                 '2', '--format', 'csv']) == 0


def render(campaign: str, results: str, folder: str, *extra: str) -> dict:
    """Render the three outputs into ``folder``; return their bytes by extension."""
    os.makedirs(folder)
    paths = {ext: os.path.join(folder, f'leaderboard.{ext}') for ext in ('md', 'html', 'png')}
    assert main(['leaderboard', campaign, '--results', results, '--markdown', paths['md'],
                 '--html', paths['html'], '--plot', paths['png'], *extra]) == 0
    found = {}
    for ext, path in paths.items():
        with open(path, 'rb') as stream:
            found[ext] = stream.read()
    return found


@pytest.fixture(scope='module')
def small(tmp_path_factory):
    """Return the reduced leaderboard's campaign file and results folder, computed once."""
    folder = tmp_path_factory.mktemp('leaderboard')
    document = example_document()
    examples = os.path.dirname(EXAMPLE)
    motions = [dict(entry, params_file=os.path.join(examples, entry['params_file']))
               for entry in document['motions']
               if motion_name(entry) in ('paper_fig3_4', 'navigation')]
    document.update(motions=motions, seeds={'first': 0, 'count': 3}, durations=[1.0])
    campaign = folder / 'small.yaml'
    campaign.write_text(yaml.safe_dump(document))
    results = str(folder / 'small_results')
    montecarlo(str(campaign), results)
    return str(campaign), results


def boards(markdown: str) -> dict:
    """Return each board of a Markdown leaderboard: its rows of cells, bold marks removed."""
    found: dict = {}
    current = None
    for line in markdown.splitlines():
        if line.startswith('### '):
            current = found.setdefault(tuple(line[4:].split(' / ')), [])
        elif line.startswith('## '):
            current = None
        elif current is not None and line.startswith('| ') and not line.startswith(
                ('| rank', '| ---')):
            current.append([cell.strip().strip('*') for cell in line[2:-2].split(' | ')])
    return found


def sig(value: float) -> str:
    """Return a number with three significant digits, as the tables write it."""
    return f'{value:.2e}'


def expected_board(rows: list) -> list:
    """
    Return a board's rows computed here from its runs: ranked by rms_rad's mean, 3 digits.

    :param rows: the runs.csv rows of one motion and grade.
    """
    by_estimator: dict = {}
    for row in rows:
        by_estimator.setdefault(row['estimator'], []).append(row)
    lines = []
    for name, runs in by_estimator.items():
        rms = [float(run['rms_rad']) for run in runs]
        mean = statistics.fmean(rms)
        spread = statistics.stdev(rms)
        half = scipy.stats.t.ppf(0.975, len(rms) - 1) * spread / math.sqrt(len(rms))
        tilt = statistics.fmean(float(run['tilt_rms_rad']) for run in runs)
        yaw = statistics.fmean(float(run['yaw_rms_rad']) for run in runs)
        lines.append((float(sig(mean)), name, [
            name, sig(mean), sig(spread), f'{sig(mean - half)} .. {sig(mean + half)}',
            sig(statistics.median(rms)), sig(tilt), sig(yaw), str(len(rms))]))
    lines.sort(key=lambda line: (line[0], line[1]))
    ranked = []
    for mean, _, cells in lines:
        rank = 1 + sum(1 for other, _, _ in lines if other < mean)
        ranked.append([f'{rank} ★' if rank == 1 else str(rank)] + cells)
    return ranked


def same_spread(shown: list, expected: list) -> bool:
    """Return whether a row's std and interval are the expected ones to their digits."""
    mean = float(expected[2])
    pairs = [(shown[3], expected[3]), *zip(shown[4].split(' .. '), expected[4].split(' .. '))]
    return all(abs(float(a) - float(b)) <= 1e-12 * mean + 5e-3 * abs(float(b))
               for a, b in pairs)


def test_rendered_twice_the_pages_and_the_plot_are_the_same_bytes(small, tmp_path, monkeypatch):
    """The same results, rendered again to the same paths: md, html and png identical."""
    campaign, results = small
    monkeypatch.chdir(tmp_path)
    first = render(campaign, results, 'out')
    shutil.rmtree('out')
    again = render(campaign, results, 'out')
    assert first == again
    assert first['png'].startswith(b'\x89PNG') and len(first['png']) > 10000
    text = first['md'].decode('utf-8')
    assert '--markdown out/leaderboard.md --html out/leaderboard.html ' in text
    assert '![rms_rad mean per estimator, motion and grade](leaderboard.png)' in text
    assert '<img src="leaderboard.png"' in first['html'].decode('utf-8')


def test_every_cell_is_the_runs_statistics_recomputed_here(small, tmp_path):
    """Mean, std, interval, median, tilt and yaw of each estimator, and the ranks: from runs."""
    campaign, results = small
    text = render(campaign, results, str(tmp_path / 'out'))['md'].decode('utf-8')
    with open(os.path.join(results, 'runs.csv'), newline='', encoding='utf-8') as stream:
        runs = list(csv.DictReader(stream))
    found = boards(text)
    assert len(found) == 8 and {len(rows) for rows in found.values()} == {9}
    for (motion, grade), rows in found.items():
        board_runs = [run for run in runs if run['motion'] == motion and run['grade'] == grade]
        assert len(board_runs) == 27
        expected = expected_board(board_runs)
        # The spread of equal values is 0 here and numpy's rounding, 1e-16 of the mean, there.
        assert [same_spread(row, want) for row, want in zip(rows, expected)] == [True] * 9
        assert [row[:3] + row[5:] for row in rows] == [row[:3] + row[5:] for row in expected]
    # The winners' table names each board's first places, with their mean.
    for (motion, grade), rows in found.items():
        winners = ', '.join(f'**{row[1]}**' for row in rows if row[0].endswith('★'))
        assert f'{winners} {rows[0][2]}' in text


def test_another_metric_ranks_by_its_mean_and_is_not_repeated(small, tmp_path):
    """--metric yaw_rms_rad: each board sorted by the runs' yaw RMS mean, one yaw column."""
    campaign, results = small
    board = str(tmp_path / 'yaw.md')
    assert main(['leaderboard', campaign, '--results', results, '--metric', 'yaw_rms_rad',
                 '--markdown', board]) == 0
    with open(board, encoding='utf-8') as stream:
        text = stream.read()
    assert ('| rank | estimator | yaw_rms_rad mean | std over seeds | 95 % CI of the mean | '
            'median | tilt_rms_rad mean | runs |') in text
    with open(os.path.join(results, 'runs.csv'), newline='', encoding='utf-8') as stream:
        runs = list(csv.DictReader(stream))
    for (motion, grade), rows in boards(text).items():
        means = {}
        for run in runs:
            if run['motion'] == motion and run['grade'] == grade:
                means.setdefault(run['estimator'], []).append(float(run['yaw_rms_rad']))
        order = sorted(means, key=lambda name: (float(sig(statistics.fmean(means[name]))),
                                                name))
        assert [row[1] for row in rows] == order
        assert [row[2] for row in rows] == [sig(statistics.fmean(means[n])) for n in order]


def test_the_html_page_is_well_formed_and_self_contained(small, tmp_path):
    """Every element closed in order, one style inline, no script and no outside address."""
    campaign, results = small
    pages = render(campaign, results, str(tmp_path / 'out'))
    page = pages['html'].decode('utf-8')

    class Checker(HTMLParser):
        def __init__(self):
            super().__init__()
            self.open = []
            self.tags = []

        def handle_starttag(self, tag, attrs):
            self.tags.append((tag, dict(attrs)))
            if tag not in VOID:
                self.open.append(tag)

        def handle_endtag(self, tag):
            assert self.open and self.open.pop() == tag, (tag, self.open)

    checker = Checker()
    checker.feed(page)
    checker.close()
    assert checker.open == []
    names = [tag for tag, _ in checker.tags]
    assert names[:2] == ['html', 'head'] and names.count('style') == 1
    assert 'script' not in names and 'link' not in names
    assert page.startswith('<!DOCTYPE html>\n')
    sources = [attrs['src'] for tag, attrs in checker.tags if tag == 'img']
    assert sources == ['leaderboard.png']
    assert all(not attrs.get('href', '#').startswith(('http', '//'))
               for _, attrs in checker.tags)
    assert page.count('<tr class="winner">') == sum(
        1 for rows in boards(pages['md'].decode('utf-8')).values() for row in rows
        if '★' in row[0])


def test_the_committed_leaderboard_is_what_the_committed_campaign_gives(tmp_path,
                                                                        monkeypatch):
    """The paper's cases of examples/leaderboard.yaml: their sections and rows, byte for byte."""
    document = example_document()
    document['motions'] = [entry for entry in document['motions']
                           if motion_name(entry) in RERUN_MOTIONS]
    assert [motion_name(entry) for entry in document['motions']] == list(RERUN_MOTIONS)
    for folder in ('examples', 'config', 'docs'):
        os.makedirs(tmp_path / folder)
    (tmp_path / 'examples' / 'leaderboard.yaml').write_text(yaml.safe_dump(document))
    shutil.copy(NOTES, tmp_path / 'examples')
    for motion in RERUN_MOTIONS:
        shutil.copy(os.path.join(REPOSITORY, 'config', f'{motion}.yaml'), tmp_path / 'config')
    monkeypatch.chdir(tmp_path)
    montecarlo('examples/leaderboard.yaml', 'leaderboard_results')
    assert main(COMMANDS[1].split()[1:]) == 0
    rendered = (tmp_path / 'docs' / 'leaderboard.md').read_text(encoding='utf-8')
    with open(COMMITTED, encoding='utf-8') as stream:
        committed = stream.read()
    header = committed[:committed.index('## Winners')]
    assert rendered.startswith(header)
    assert header.splitlines()[4:7] == ['```sh', *COMMANDS]
    for motion in RERUN_MOTIONS:
        assert section(rendered, motion) == section(committed, motion)
        row = next(line for line in rendered.splitlines() if line.startswith(f'| {motion} |'))
        assert row in committed.splitlines()


def section(markdown: str, motion: str) -> str:
    """Return a motion's section of a Markdown leaderboard: its heading to the next one."""
    start = markdown.index(f'\n## {motion}\n')
    end = markdown.find('\n## ', start + 1)
    return markdown[start:] if end < 0 else markdown[start:end]


# --- bad inputs ----------------------------------------------------------------------------

def refused(capsys, argv) -> str:
    """Run quat_ref leaderboard, expect exit status 2 and one line; return it."""
    assert main(['leaderboard', *argv]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def test_a_missing_results_folder_is_refused_naming_the_way_on(small, tmp_path, capsys):
    """No such folder: the message gives the montecarlo command that makes it."""
    campaign, _ = small
    missing = str(tmp_path / 'nowhere')
    line = refused(capsys, [campaign, '--results', missing, '--markdown',
                            str(tmp_path / 'b.md')])
    assert line == (f"quat_ref leaderboard: error: results folder '{missing}' does not exist: "
                    f'run quat_ref montecarlo {campaign} --out {missing} first, or give '
                    '--results the folder it wrote')
    assert not (tmp_path / 'b.md').exists()


def test_a_folder_that_is_no_campaigns_results_is_refused(small, tmp_path, capsys):
    """A folder without runs/, one of another campaign, one with a run missing."""
    campaign, results = small
    plain = tmp_path / 'plain'
    plain.mkdir()
    output = ['--markdown', str(tmp_path / 'b.md')]
    assert refused(capsys, [campaign, '--results', str(plain), *output]) == (
        f"quat_ref leaderboard: error: '{plain}' is not a campaign results folder (it has no "
        'runs folder): give --results the folder quat_ref montecarlo wrote')
    (plain / 'runs').mkdir()
    (plain / 'runs' / 'abc.json').write_text('{}')
    assert refused(capsys, [campaign, '--results', str(plain), *output]) == (
        f"quat_ref leaderboard: error: '{plain}' holds no run of {campaign} (the results of "
        f'another campaign?): run quat_ref montecarlo {campaign} --out {plain}')
    partial = tmp_path / 'partial'
    shutil.copytree(results, partial)
    victim = sorted(os.listdir(partial / 'runs'))[5]
    os.remove(partial / 'runs' / victim)
    line = refused(capsys, [campaign, '--results', str(partial), *output])
    assert line.startswith(f'quat_ref leaderboard: error: 1 of 216 runs of {campaign} have no '
                           f"result in '{partial}' (first: motion=")
    assert line.endswith(f'{victim} is missing): run quat_ref montecarlo {campaign} --out '
                         f'{partial} to compute them')
    assert not (tmp_path / 'b.md').exists()


def test_no_output_an_existing_output_and_bad_notes_are_refused(small, tmp_path, capsys):
    """Nothing to write; an existing file (exit 2 from argparse); unreadable notes."""
    campaign, results = small
    assert refused(capsys, [campaign, '--results', results]) == (
        'quat_ref leaderboard: error: nothing to write: give --markdown, --html or --plot')
    assert refused(capsys, [campaign, '--results', results, '--markdown',
                            str(tmp_path / 'b'), '--html', str(tmp_path / 'b')]) == (
        'quat_ref leaderboard: error: --markdown, --html and --plot name the same file: give '
        'each its own')
    existing = tmp_path / 'there.md'
    existing.write_text('kept')
    with pytest.raises(SystemExit) as stop:
        main(['leaderboard', campaign, '--results', results, '--markdown', str(existing)])
    assert stop.value.code == 2
    assert f"'{existing}' exists already; quat_ref never overwrites" in capsys.readouterr().err
    assert existing.read_text() == 'kept'
    notes = tmp_path / 'notes.md'
    notes.write_bytes(b'\xff\xfe')
    assert refused(capsys, [campaign, '--results', results, '--markdown',
                            str(tmp_path / 'b.md'), '--notes', str(notes)]) == (
        f"quat_ref leaderboard: error: --notes '{notes}': is not UTF-8 text")


def test_the_notes_markdown_becomes_escaped_html():
    """Headings, paragraphs, lists, code blocks and inline marks; everything else escaped."""
    text = ('## How to read\n\nA <b> & `x < 1`, **bold**, [docs](docs/a.md)\ncontinued.\n\n'
            '- one\n- two `t`\n  wrapped\n\n```sh\nquat_ref a <b>\n```\n')
    assert notes_html(text) == (
        '<h2>How to read</h2>\n'
        '<p>A &lt;b&gt; &amp; <code>x &lt; 1</code>, <strong>bold</strong>, '
        '<a href="docs/a.md">docs</a> continued.</p>\n'
        '<ul>\n<li>one</li>\n<li>two <code>t</code> wrapped</li>\n</ul>\n'
        '<pre><code>quat_ref a &lt;b&gt;</code></pre>')
