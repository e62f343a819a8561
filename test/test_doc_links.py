"""
The README is a newcomer's first page, and every other page is reachable from it.

README.md stays short (at most 300 lines; the rest is in docs/), links every docs/*.md page,
and every relative link of README.md and docs/*.md resolves: to a file that exists and, with
a ``#fragment`` into a Markdown page, to one of that page's headings, by GitHub's anchors.
"""

import glob
import os
import re

import pytest

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
README = os.path.join(REPOSITORY, 'README.md')
#: The README's length a newcomer reads before the docs take over.
MAX_README_LINES = 300
#: ``[text](target)`` and ``![alt](target)``, with an optional title after the target.
LINK = re.compile(r'!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+"[^"]*")?\s*\)')
CODE_SPAN = re.compile(r'`+[^`]*`+')
HEADING = re.compile(r'^(#{1,6})\s+(.*?)\s*#*\s*$')
SCHEME = re.compile(r'^[a-zA-Z][a-zA-Z0-9+.-]*:')


def markdown_pages() -> list:
    """Return README.md and every docs/*.md page, absolute paths."""
    return [README] + sorted(glob.glob(os.path.join(REPOSITORY, 'docs', '*.md')))


def prose_lines(text: str) -> list:
    """
    Return the lines of ``text`` outside fenced code blocks.

    :param text: a Markdown page.
    """
    lines, fence = [], None
    for line in text.splitlines():
        marker = re.match(r'\s*(`{3,}|~{3,})', line)
        if marker and (fence is None or marker.group(1)[0] == fence[0]
                       and len(marker.group(1)) >= len(fence)):
            fence = marker.group(1) if fence is None else None
            continue
        if fence is None:
            lines.append(line)
    return lines


def slug(heading: str) -> str:
    """
    Return GitHub's anchor of a heading's text, without the de-duplicating suffix.

    :param heading: the text after the ``#`` marks.
    """
    text = re.sub(r'!?\[([^\]]*)\]\([^)]*\)', r'\1', heading)
    text = text.replace('`', '').replace('*', '').lower()
    text = re.sub(r'[^\w\- ]', '', text)
    return text.replace(' ', '-')


def anchors(text: str) -> set:
    """
    Return every heading anchor of a page, a repeated one with GitHub's -1, -2 suffixes.

    :param text: a Markdown page.
    """
    found, seen = set(), {}
    for line in prose_lines(text):
        match = HEADING.match(line)
        if match:
            base = slug(match.group(2))
            count = seen.get(base, 0)
            seen[base] = count + 1
            found.add(base if count == 0 else f'{base}-{count}')
    return found


def links(text: str) -> list:
    """
    Return the targets of a page's links outside code, in order.

    :param text: a Markdown page.
    """
    return [target for line in prose_lines(text)
            for target in LINK.findall(CODE_SPAN.sub('code', line))]


def read(path: str) -> str:
    """
    Return a file's text.

    :param path: the file.
    """
    with open(path, encoding='utf-8') as stream:
        return stream.read()


def broken_links(page: str, text: str) -> list:
    """
    Return ``page: target`` for each relative link of ``text`` that does not resolve.

    :param page: the page's absolute path, which relative targets start from.
    :param text: the page's text.
    """
    broken = []
    for target in links(text):
        if SCHEME.match(target):
            continue
        path, _, fragment = target.partition('#')
        full = os.path.normpath(os.path.join(os.path.dirname(page), path))
        if path and not os.path.exists(full):
            broken.append(f'{os.path.relpath(page, REPOSITORY)}: {target} (no such file)')
        elif fragment and (not path or full.endswith('.md')) and (
                fragment not in anchors(read(full) if path else text)):
            broken.append(f'{os.path.relpath(page, REPOSITORY)}: {target} (no such heading)')
    return broken


def test_the_readme_is_at_most_300_lines():
    """What a newcomer needs first; everything else is in docs/."""
    count = len(read(README).splitlines())
    assert 0 < count <= MAX_README_LINES, f'README.md has {count} lines'


def test_the_readme_links_every_docs_page():
    """No page of docs/ is an orphan: each is one click from the README."""
    linked = {os.path.normpath(os.path.join(REPOSITORY, target.partition('#')[0]))
              for target in links(read(README)) if not SCHEME.match(target)}
    pages = markdown_pages()[1:]
    assert len(pages) >= 10
    assert [os.path.relpath(page, REPOSITORY) for page in pages if page not in linked] == []


def test_every_relative_link_resolves_to_a_file_and_a_heading():
    """README.md and every docs/*.md page: each relative link's file, and its #anchor."""
    assert [entry for page in markdown_pages() for entry in broken_links(page, read(page))] == []


@pytest.mark.parametrize('heading, anchor', [
    ('The virtual gyro node: `virtual_gyro`', 'the-virtual-gyro-node-virtual_gyro'),
    ("The sensor in a consumer's units: `quat_ref export`",
     'the-sensor-in-a-consumers-units-quat_ref-export'),
    ('2. The series: Jacobi–Anger', '2-the-series-jacobianger'),
    ('Which algorithm for my motion? `quat_ref bench`, `quat_ref plot`',
     'which-algorithm-for-my-motion-quat_ref-bench-quat_ref-plot'),
])
def test_anchors_are_githubs(heading, anchor):
    """Lower case, punctuation dropped (not letters, digits, _ or -), spaces as hyphens."""
    assert slug(heading) == anchor


def test_a_broken_link_and_a_missing_heading_are_caught(tmp_path):
    """The checks tell a missing file and a missing heading; code and URLs are not links."""
    (tmp_path / 'docs').mkdir()
    (tmp_path / 'docs' / 'a.md').write_text('# A page\n\n## Two words\n\n## Two words\n')
    page = tmp_path / 'README.md'
    text = ('[ok](docs/a.md#two-words-1) [gone](docs/b.md) [bad](docs/a.md#three) '
            '[self](#top) [lost](#bottom) ![figure](docs/a.png) [web](https://example.org/x.md) '
            '`[code](docs/c.md)`\n\n# Top\n\n```text\n[fenced](docs/d.md)\n```\n')
    assert broken_links(str(page), text) == [
        f'{os.path.relpath(str(page), REPOSITORY)}: {target}' for target in (
            'docs/b.md (no such file)', 'docs/a.md#three (no such heading)',
            '#bottom (no such heading)', 'docs/a.png (no such file)')]
    assert anchors('# A\n\n```sh\n# not a heading\n```\n## A\n') == {'a', 'a-1'}
