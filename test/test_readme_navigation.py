"""
The example of docs/navigation.md ("Navigation-grade truth"), run as written.

Its ``sh`` block records a bag with ``quat_ref bag`` and ``config/navigation.yaml``; its
``python`` block reads the bag back; what that prints must be the page's ``text`` block, so
the example a reader copies stays true.
"""

import os
import re
import shlex
import subprocess
import sys

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NAVIGATION_DOC = os.path.join(REPOSITORY, 'docs', 'navigation.md')
BLOCK = re.compile(r'```(\w+)\n(.*?)```', re.DOTALL)


def section_blocks():
    """Return ``[(language, text)]`` of the code blocks of docs/navigation.md."""
    with open(NAVIGATION_DOC, encoding='utf-8') as stream:
        return BLOCK.findall(stream.read())


def run_quat_ref(block: str, directory) -> str:
    """
    Run the one ``quat_ref`` command of an ``sh`` block in ``directory``; return its stdout.

    :param block: the block's text.
    :param directory: the working directory.
    """
    (command,) = block.strip().splitlines()
    arguments = shlex.split(command)
    assert arguments[0] == '.venv/bin/quat_ref'
    # The installed command of this interpreter, with the repository's config file.
    arguments = [os.path.join(os.path.dirname(sys.executable), 'quat_ref')] + [
        os.path.join(REPOSITORY, argument) if argument.startswith('config/') else argument
        for argument in arguments[1:]]
    return subprocess.run(arguments, cwd=directory, check=True, capture_output=True,
                          text=True, timeout=300).stdout


def test_the_navigation_example_prints_what_it_says(tmp_path):
    """Record the bag, read it back: the output is the page's, line for line."""
    blocks = section_blocks()
    assert [language for language, _ in blocks] == ['sh', 'python', 'text', 'sh', 'text']
    run_quat_ref(blocks[0][1], tmp_path)
    (tmp_path / 'read_nav.py').write_text(blocks[1][1])
    printed = subprocess.run([sys.executable, 'read_nav.py'], cwd=tmp_path, check=True,
                             capture_output=True, text=True, timeout=300).stdout
    assert printed == blocks[2][1]


def test_the_documented_strapdown_table_is_what_the_bench_prints(tmp_path):
    """The page's part of the strapdown bench's table: those lines, as printed."""
    blocks = section_blocks()
    printed = run_quat_ref(blocks[3][1], tmp_path)
    assert '\n' + blocks[4][1] in printed
