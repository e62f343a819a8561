"""
The package's extras: each command that needs one says in one line which, where it is missing.

Each command runs in a fresh interpreter whose ``sitecustomize`` (put first on PYTHONPATH by the
test) blocks the extra's modules on ``sys.meta_path``, as a venv from ``make run`` lacks them;
the runtime commands (``quat_ref bag`` and ``evaluate``, the node's modules) still work with
every extra blocked. The extras the messages name are setup.py's, with the same packages as
requirements-extras.txt pins.
"""

import importlib.metadata
import os
import re
import subprocess
import sys

import pytest

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: The blocker: a meta-path finder that refuses the top-level modules named in
#: QUAT_REF_TEST_BLOCKED, as if they were not installed.
SITECUSTOMIZE = """
import os
import sys

BLOCKED = set(os.environ['QUAT_REF_TEST_BLOCKED'].split(','))


class Blocker:
    def find_spec(self, name, path=None, target=None):
        if name.partition('.')[0] in BLOCKED:
            raise ModuleNotFoundError(f'No module named {name!r} (blocked)', name=name)
        return None


sys.meta_path.insert(0, Blocker())
"""

#: Every extra's modules, as the commands import them.
EXTRA_MODULES = {'allan': ('allantools',),
                 'campaigns': ('distributed', 'dask', 'pyarrow', 'bokeh'),
                 'plots': ('matplotlib',),
                 'estimators': ('vqf', 'imufusion', 'ahrs', 'gtsam')}
CAMPAIGN = os.path.join(REPOSITORY, 'examples', 'campaign.yaml')


def run_blocked(tmp_path, blocked, *args):
    """Run ``python ARGS`` with the modules ``blocked`` unimportable; return the process."""
    folder = tmp_path / 'blocker'
    folder.mkdir(exist_ok=True)
    (folder / 'sitecustomize.py').write_text(SITECUSTOMIZE)
    environment = dict(os.environ, QUAT_REF_TEST_BLOCKED=','.join(blocked),
                       PYTHONPATH=os.pathsep.join(
                           [str(folder)] + [p for p in [os.environ.get('PYTHONPATH')] if p]))
    return subprocess.run([sys.executable, *args], capture_output=True, text=True,
                          timeout=300, cwd=tmp_path, env=environment)


def quat_ref_blocked(tmp_path, blocked, *args):
    """Run ``quat_ref ARGS`` with the modules ``blocked`` unimportable."""
    return run_blocked(tmp_path, blocked, '-m', 'quat_ref_node.cli', *args)


def test_the_blocker_blocks_what_it_names_only(tmp_path):
    """Under the blocker allantools cannot be imported, numpy still can."""
    result = run_blocked(tmp_path, ['allantools'], '-c', 'import numpy; import allantools')
    assert result.returncode == 1
    assert "ModuleNotFoundError: No module named 'allantools' (blocked)" in result.stderr
    assert 'import numpy' not in result.stderr.splitlines()[-2]


@pytest.mark.parametrize('extra, module, args', [
    ('allan', 'allantools', ['allan', '--error-model', 'tactical', '--duration', '10']),
    ('plots', 'matplotlib', ['plot', '--figure', 'quasi', '--out', 'quasi.png']),
    ('plots', 'matplotlib', ['bench', '--duration', '1', '--plot', 'bench.png']),
    ('plots', 'matplotlib', ['evaluate', 'no_bag', '--estimate', '/imu', '--plot', 'e.png']),
    ('plots', 'matplotlib', ['montecarlo', CAMPAIGN, '--format', 'csv', '--plot', 'mc.png']),
    ('plots', 'matplotlib', ['leaderboard', CAMPAIGN, '--plot', 'board.png']),
    ('campaigns', 'pyarrow', ['montecarlo', CAMPAIGN]),
    ('estimators', 'vqf', ['estimate', 'no_bag', '--estimator', 'vqf', '--out', 'new_bag']),
    ('campaigns', 'distributed', ['montecarlo', CAMPAIGN, '--format', 'csv',
                                  '--engine', 'dask']),
    ('campaigns', 'distributed', ['montecarlo', CAMPAIGN, '--format', 'csv',
                                  '--scheduler', 'tcp://127.0.0.1:8786']),
])
def test_a_command_names_the_missing_extra_in_one_line(tmp_path, extra, module, args):
    """Exit 2 before any work, one line: the extra, its module, pip and make; nothing written."""
    result = quat_ref_blocked(tmp_path, EXTRA_MODULES[extra], *args)
    command = f'quat_ref {args[0]}'
    assert result.returncode == 2, result.stderr
    assert result.stdout == ''
    assert result.stderr.count('\n') == 1, result.stderr
    assert re.fullmatch(
        re.escape(f'{command}: error: ') + r'[^\n]+ needs the '
        + re.escape(f"'{extra}' extra ({module} cannot be imported): pip install "
                    f"'quat_ref_node[{extra}]', or in a checkout: make extras") + '\n',
        result.stderr), result.stderr
    assert sorted(os.listdir(tmp_path)) == ['blocker']


def test_the_runtime_commands_and_the_node_need_no_extra(tmp_path):
    """With every extra blocked: quat_ref bag writes a bag, evaluate scores it, the node loads."""
    blocked = [module for modules in EXTRA_MODULES.values() for module in modules]
    written = quat_ref_blocked(tmp_path, blocked, 'bag', '--duration', '0.5', '--error-model',
                               'tactical', '--out', 'bag')
    assert written.returncode == 0, written.stderr
    scored = quat_ref_blocked(tmp_path, blocked, 'evaluate', 'bag',
                              '--estimate', '/truth/orientation')
    assert scored.returncode == 0, scored.stderr
    assert 'max' in scored.stdout
    loaded = run_blocked(tmp_path, blocked, '-c', 'import quat_ref_node.nodes.virtual_gyro, '
                         'quat_ref_node.nodes.truth_monitor')
    assert loaded.returncode == 0, loaded.stderr


def requirement_names(lines):
    """Return the distribution names of requirement lines (no options, comments, extras)."""
    names = set()
    for line in lines:
        line = line.split('#', 1)[0].strip()
        if line and not line.startswith('-'):
            names.add(re.split(r'[\[=<>;! ]', line, maxsplit=1)[0].lower())
    return names


def test_setup_py_extras_are_what_requirements_extras_pins():
    """The extras of the installed metadata hold requirements-extras.txt's packages, no more."""
    declared = importlib.metadata.metadata('quat_ref_node').get_all('Requires-Dist')
    extras = {}
    for requirement in declared:
        found = re.search(r'extra == "(\w+)"', requirement)
        if found and found.group(1) != 'test':
            extras.setdefault(found.group(1), set()).update(requirement_names([requirement]))
    assert sorted(extras) == sorted(EXTRA_MODULES)
    with open(os.path.join(REPOSITORY, 'requirements-extras.txt'), encoding='utf-8') as stream:
        pinned = requirement_names(stream)
    assert set().union(*extras.values()) == pinned
    with open(os.path.join(REPOSITORY, 'requirements.txt'), encoding='utf-8') as stream:
        assert not requirement_names(stream) & pinned
