"""
The documentation is the project's own: no pointer to files a reader does not have.

Every tracked file is searched for the names of documents outside the repository, and every
``docs/model.md §N`` reference (in code, configs, tests and docs) must name a section that
docs/model.md has.
"""

import os
import re
import subprocess

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODEL_DOC = os.path.join(REPOSITORY, 'docs', 'model.md')
#: Documents that readers of the project never have (spelled so that this file matches none).
FOREIGN = [b'MODEL' + b'.md', b'ERRORS' + b'.md', b'shared' + b'/']
REFERENCE = re.compile(r'docs/model\.md((?:,? (?:and |or )?§\d+)+)')
HEADING = re.compile(r'^## (\d+)\. \S', re.MULTILINE)


def tracked_files():
    """Return the repository's tracked files, relative paths."""
    listed = subprocess.run(['git', 'ls-files', '-z'], cwd=REPOSITORY, capture_output=True,
                            check=True, timeout=60).stdout.decode('utf-8')
    return [path for path in listed.split('\0') if path]


def sections():
    """Return the section numbers of docs/model.md."""
    with open(MODEL_DOC, encoding='utf-8') as stream:
        return [int(number) for number in HEADING.findall(stream.read())]


def test_no_tracked_file_points_at_documents_outside_the_repository():
    """No MODEL.md, ERRORS.md or shared/ anywhere but in this test (spelled apart here)."""
    found = []
    for path in tracked_files():
        if path == 'test/test_docs.py' or not os.path.isfile(os.path.join(REPOSITORY, path)):
            continue
        with open(os.path.join(REPOSITORY, path), 'rb') as stream:
            data = stream.read()
        found += [f'{path}: {name.decode()}' for name in FOREIGN if name in data]
    assert found == []


def test_model_doc_sections_are_numbered_in_order():
    """docs/model.md has sections 1 .. N, each once, in order."""
    numbers = sections()
    assert numbers == list(range(1, len(numbers) + 1)) and len(numbers) >= 10


def references():
    """Return ``(path, section)`` for every ``docs/model.md §N`` and every §N in the doc."""
    found = []
    for path in dict.fromkeys(tracked_files() + ['docs/model.md']):
        full = os.path.join(REPOSITORY, path)
        if not path.endswith(('.py', '.md', '.yaml', '.xml', '.rst', '.txt')) or not (
                os.path.isfile(full)):
            continue
        with open(full, encoding='utf-8') as stream:
            text = stream.read()
        pattern = re.compile(r'§(\d+)') if path == 'docs/model.md' else REFERENCE
        for match in pattern.finditer(text):
            found += [(path, int(n)) for n in re.findall(r'\d+', match.group(1))]
    return found


def test_every_model_doc_reference_names_an_existing_section():
    """Code, configs and tests cite sections that exist; the doc's own cross-references too."""
    found = references()
    existing = set(sections())
    assert [(path, n) for path, n in found if n not in existing] == []
    cited = {path for path, _ in found}
    assert {'quat_ref_node/core/algorithms.py', 'test/reference.py',
            'config/coning.yaml', 'docs/model.md'} <= cited


def test_a_reference_to_a_missing_section_is_caught():
    """The reference pattern reads single and joined section numbers."""
    # Spelled apart, so that this file cites no missing section itself.
    text = 'see docs/model.md §4 and §5, docs/model.md ' + '§99; docs/model.md alone'
    numbers = [n for match in REFERENCE.finditer(text)
               for n in re.findall(r'\d+', match.group(1))]
    assert numbers == ['4', '5', '99']
    assert 99 not in sections()
