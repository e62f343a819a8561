"""
The documentation is the project's own: no pointer to files a reader does not have.

Every tracked file is searched for the names of documents outside the repository, and every
``docs/model.md §N`` reference (in code, configs, tests and docs) must name a section that
docs/model.md has. The layout table (docs/layout.md) names every module of the package, and
only modules that exist.
"""

import os
import re
import subprocess

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODEL_DOC = os.path.join(REPOSITORY, 'docs', 'model.md')
LAYOUT_DOC = os.path.join(REPOSITORY, 'docs', 'layout.md')
PACKAGE = 'quat_ref_node'
CODE = re.compile(r'`([^`]+)`')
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
    assert {'quat_ref_node/core/estimators/attitude.py', 'test/reference.py',
            'config/coning.yaml', 'docs/model.md'} <= cited


def test_a_reference_to_a_missing_section_is_caught():
    """The reference pattern reads single and joined section numbers."""
    # Spelled apart, so that this file cites no missing section itself.
    text = 'see docs/model.md §4 and §5, docs/model.md ' + '§99; docs/model.md alone'
    numbers = [n for match in REFERENCE.finditer(text)
               for n in re.findall(r'\d+', match.group(1))]
    assert numbers == ['4', '5', '99']
    assert 99 not in sections()


def layout_rows():
    """Return ``(paths, names)`` of each row of docs/layout.md's table, from its backticks."""
    with open(LAYOUT_DOC, encoding='utf-8') as stream:
        text = stream.read()
    rows = []
    for line in text.splitlines():
        cells = line.split(' | ')
        if line.startswith('| `') and len(cells) == 2:
            rows.append((CODE.findall(cells[0]), CODE.findall(cells[1])))
    return rows


def package_modules():
    """Return every tracked .py file of the package, as a path relative to the repository."""
    return sorted(path for path in tracked_files()
                  if path.startswith(PACKAGE + '/') and path.endswith('.py'))


def named_in_layout(module: str, rows) -> bool:
    """
    Return True if the layout names ``module``: its own row, or its name in its folder's row.

    :param module: a path relative to the repository.
    :param rows: the rows of :func:`layout_rows`.
    """
    folder, name = os.path.split(module)
    return any(module in paths or (folder + '/' in paths and name in names)
               for paths, names in rows)


def test_the_layout_names_every_module_of_the_package():
    """Each .py file under quat_ref_node/ is in docs/layout.md's table, so it stays whole."""
    rows = layout_rows()
    modules = package_modules()
    assert len(rows) >= 8 and len(modules) >= 30
    assert [module for module in modules if not named_in_layout(module, rows)] == []


def test_the_layout_names_no_module_that_does_not_exist():
    """Every file.py a package folder's row names exists in that folder."""
    stale = [os.path.join(path, name) for paths, names in layout_rows() for path in paths
             if path.startswith(PACKAGE) for name in names
             if path.endswith('/') and name.endswith('.py')
             and not os.path.isfile(os.path.join(REPOSITORY, path, name))]
    stale += [path for paths, _ in layout_rows() for path in paths
              if path.startswith(PACKAGE) and not os.path.exists(os.path.join(REPOSITORY, path))]
    assert stale == []


def test_a_module_missing_from_the_layout_is_caught():
    """The check reads folder rows and file rows, and tells a missing module."""
    rows = [(['quat_ref_node/core/motion/'], ['models.py', 'docs/model.md']),
            (['quat_ref_node/signals.py'], [])]
    assert named_in_layout('quat_ref_node/core/motion/models.py', rows)
    assert named_in_layout('quat_ref_node/signals.py', rows)
    assert not named_in_layout('quat_ref_node/core/motion/ticks.py', rows)
    assert not named_in_layout('quat_ref_node/core/models.py', rows)
    assert not named_in_layout('quat_ref_node/cli/models.py', rows)
