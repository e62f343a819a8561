"""
The worked examples of docs/extending.md run as written.

Every ``python`` block of the guide runs as a script in a fresh interpreter (a subprocess of
this Python, in a temporary folder), one test case per block, named after the heading above
it; a block that raises, or fails one of its assertions, fails its case with the script's
output. The guide keeps an example, short enough to read, in each of its numbered sections.
"""

import os
import re
import subprocess
import sys
from typing import List, Tuple

import pytest

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GUIDE = os.path.join(REPOSITORY, 'docs', 'extending.md')
HEADING = re.compile(r'^(#{1,6}) +(.+?) *#*$')
NUMBERED = re.compile(r'^(\d+)\. ')
#: What the guide extends, one numbered section each.
SECTIONS = ('A rotation model', 'A sensor-error stage', 'A stream stage',
            'A translation preset', 'An estimator')
#: Longest example, in lines that are not blank (the guide's examples are meant to be read).
MAX_LINES = 40
#: Longest run of one example, s (they take a few seconds).
TIMEOUT_S = 600


def slug(heading: str) -> str:
    """
    Return a test id for a heading: lower case, words joined by dashes.

    :param heading: the heading's text.
    """
    return '-'.join(re.findall(r'[a-z0-9]+', heading.lower()))


def python_blocks(text: str) -> List[Tuple[str, str, str]]:
    """
    Return ``(id, section, code)`` for each python block, with the headings above it.

    Lines inside any fenced block are code, never headings (a python comment starts with #).
    The id is the slug of the nearest heading (after its section's number when it is a
    subheading), numbered when that heading has several blocks; the section is the nearest
    level-2 heading.

    :param text: the markdown text.
    """
    blocks, heading, section = [], '', ''
    fence, code = None, []
    for line in text.splitlines():
        if fence is None:
            match = HEADING.match(line)
            if match:
                heading = match.group(2)
                if len(match.group(1)) == 2:
                    section = heading
            elif line.startswith('```'):
                fence, code = line[3:].strip(), []
        elif line.startswith('```'):
            if fence == 'python':
                number = NUMBERED.match(section)
                prefix = number.group(1) + ' ' if number and heading != section else ''
                blocks.append((slug(prefix + heading), section, '\n'.join(code) + '\n'))
            fence = None
        else:
            code.append(line)
    assert fence is None, 'docs/extending.md has a code block that is never closed'
    counts = {}
    for name, _, _ in blocks:
        counts[name] = counts.get(name, 0) + 1
    seen, named = {}, []
    for name, section, code in blocks:
        seen[name] = seen.get(name, 0) + 1
        named.append((f'{name}-{seen[name]}' if counts[name] > 1 else name, section, code))
    return named


def read_guide() -> str:
    """Return the text of docs/extending.md."""
    with open(GUIDE, encoding='utf-8') as stream:
        return stream.read()


def run_script(code: str, folder: str) -> subprocess.CompletedProcess:
    """
    Run ``code`` as a script in a new interpreter, in ``folder``; return the finished process.

    :param code: the script.
    :param folder: an empty folder: the working directory, where the script is written.
    """
    path = os.path.join(folder, 'example.py')
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(code)
    environment = dict(os.environ, PYTHONDONTWRITEBYTECODE='1', MPLBACKEND='Agg')
    return subprocess.run([sys.executable, path], cwd=folder, env=environment,
                          stdin=subprocess.DEVNULL, capture_output=True, text=True,
                          timeout=TIMEOUT_S)


BLOCKS = python_blocks(read_guide())


@pytest.mark.parametrize('code', [code for _, _, code in BLOCKS],
                         ids=[name for name, _, _ in BLOCKS])
def test_the_example_runs_as_written(code, tmp_path):
    """The block runs in a fresh interpreter and its assertions hold."""
    finished = run_script(code, str(tmp_path))
    assert finished.returncode == 0, (f'the example exited {finished.returncode}:\n'
                                      f'{finished.stdout}{finished.stderr}')


def test_each_section_has_a_short_example():
    """Sections 1 to 5 are the five extensions, in order, each with an example of <= 40 lines."""
    text = read_guide()
    numbered = [line[3:] for line in text.splitlines() if NUMBERED.match(line[3:])
                and line.startswith('## ')]
    assert [NUMBERED.sub('', title) for title in numbered] == list(SECTIONS)
    sections = {section for _, section, _ in BLOCKS}
    assert set(numbered) <= sections
    lengths = {name: len([line for line in code.splitlines() if line.strip()])
               for name, _, code in BLOCKS}
    assert {name: n for name, n in lengths.items() if not 10 <= n <= MAX_LINES} == {}


def test_a_failing_block_fails_its_case(tmp_path):
    """The runner reports an assertion that fails, and the ids follow the headings."""
    assert run_script('assert 1 + 1 == 3\n', str(tmp_path)).returncode != 0
    assert run_script('import quat_ref_node.core\n', str(tmp_path)).returncode == 0
    text = ('## 1. A model\n\n```python\n# not a heading\nx = 1\n```\n\n```text\n# out\n```\n'
            '### Its check\n```python\ny = 2\n```\n```python\nz = 3\n```\n')
    assert python_blocks(text) == [('1-a-model', '1. A model', '# not a heading\nx = 1\n'),
                                   ('1-its-check-1', '1. A model', 'y = 2\n'),
                                   ('1-its-check-2', '1. A model', 'z = 3\n')]
