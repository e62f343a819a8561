"""
The core is pure numpy, and the quat_ref command loads its heavy dependencies lazily.

Each room imports only the rooms below it, and no subcommand module imports another.
"""

import ast
import glob
import os
import subprocess
import sys

import pytest


def modules_loaded_by(statements: str, packages: set) -> list:
    """
    Return the modules of ``packages`` that a fresh interpreter has loaded after ``statements``.

    :param statements: Python code to run first.
    :param packages: top-level package names to look for.
    """
    code = (f'import sys\n{statements}\n'
            f'print(",".join(sorted(m for m in sys.modules if m.split(".")[0] in {packages!r})))')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            check=True)
    return [name for name in result.stdout.strip().split(',') if name]


def test_core_does_not_import_ros():
    """A fresh interpreter that imports the whole core has no ROS module loaded."""
    loaded = modules_loaded_by(
        'import quat_ref_node.core\n'
        'import quat_ref_node.core.motion.models, quat_ref_node.core.motion.ticks\n'
        'import quat_ref_node.core.algebra.rotation, quat_ref_node.core.motion.description\n'
        'import quat_ref_node.core.estimators.attitude, quat_ref_node.core.scoring.feed\n'
        'import quat_ref_node.core.diagnostics, quat_ref_node.core.motion.navigation\n'
        'import quat_ref_node.parameters',
        {'rclpy', 'rosidl_parser', 'sensor_msgs', 'geometry_msgs', 'std_msgs',
         'builtin_interfaces', 'rosgraph_msgs', 'nav_msgs', 'diagnostic_msgs', 'rosbags'})
    assert loaded == [], f'core imported ROS modules: {loaded}'


def test_quat_ref_parser_does_not_import_heavy_modules():
    """Building the quat_ref parser (every subcommand module) loads no ROS, bags or plots."""
    loaded = modules_loaded_by(
        'from quat_ref_node.cli import build_parser\nbuild_parser()',
        {'rclpy', 'rosbags', 'matplotlib', 'scipy', 'mcap', 'sympy', 'mpmath', 'allantools',
         'dask', 'distributed', 'pyarrow', 'bokeh'})
    assert loaded == [], f'quat_ref imported heavy modules: {loaded}'


#: What each room of the package may import, besides the standard library and itself: third
#: party top-level packages, and other rooms of quat_ref_node (by their first name below it).
ROOMS = {
    'core': ({'numpy', 'scipy', 'allantools'}, set()),
    'parameters': ({'yaml'}, {'core', '__version__'}),
    'signals': (set(), {'core'}),
    'formats': ({'numpy', 'rosbags', 'matplotlib', 'builtin_interfaces', 'diagnostic_msgs',
                 'geometry_msgs', 'nav_msgs', 'rosgraph_msgs', 'sensor_msgs', 'std_msgs'},
                {'core', 'parameters', 'signals', '__version__'}),
    'nodes': ({'numpy', 'rclpy', 'rcl_interfaces', 'geometry_msgs', 'std_msgs', 'sensor_msgs'},
              {'core', 'parameters', 'signals', 'formats', '__version__'}),
    'runner': ({'dask', 'distributed', 'bokeh', 'pyarrow'}, {'core', 'parameters', 'formats'}),
    'cli': ({'numpy', 'allantools', 'yaml'},
            {'core', 'parameters', 'signals', 'formats', 'runner', '__version__'}),
}
PACKAGE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                       'quat_ref_node')


def imports_of(path: str, room: str) -> list:
    """
    Return ``(kind, name)`` of every import in a module: ('third', top) or ('room', first).

    :param path: the module file.
    :param room: its room (the first name below quat_ref_node).
    """
    found = []
    for node in ast.walk(ast.parse(open(path, encoding='utf-8').read())):
        if isinstance(node, ast.Import):
            found += [('third', alias.name.split('.')[0]) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            found.append(('third', node.module.split('.')[0]))
        elif isinstance(node, ast.ImportFrom):
            inside_room = os.path.dirname(path) != PACKAGE
            base = [room] if inside_room else []
            parts = base[:len(base) - (node.level - 1)] if node.level > 1 else base
            target = parts + (node.module.split('.') if node.module else [])
            names = [alias.name for alias in node.names] if not target else [target[0]]
            found += [('room', name) for name in names]
    return found


@pytest.mark.parametrize('room', sorted(ROOMS))
def test_each_room_imports_only_what_it_may(room):
    """core: numpy/scipy; formats: no rclpy, no nodes or cli; nodes: no cli; cli: no nodes."""
    third_party, rooms = ROOMS[room]
    folder = os.path.join(PACKAGE, room)
    paths = (glob.glob(os.path.join(folder, '*.py')) if os.path.isdir(folder)
             else [folder + '.py'])
    assert paths, room
    wrong = []
    for path in paths:
        for kind, name in imports_of(path, room):
            allowed = (name in sys.stdlib_module_names or name in third_party if kind == 'third'
                       else name == room or name in rooms)
            if not allowed:
                wrong.append(f'{os.path.relpath(path, PACKAGE)}: {kind} {name}')
    assert wrong == [], f'{room} imports what it may not: {wrong}'


def test_formats_load_no_rclpy_and_nodes_no_cli():
    """Messages, bags and files work without rclpy; the nodes run without the quat_ref command."""
    assert modules_loaded_by(
        'import quat_ref_node.formats.bags, quat_ref_node.formats.ros_conversion\n'
        'import quat_ref_node.formats.files, quat_ref_node.formats.figures', {'rclpy'}) == []
    loaded = modules_loaded_by(
        'import quat_ref_node.nodes.virtual_gyro, quat_ref_node.nodes.truth_monitor',
        {'quat_ref_node'})
    assert not [name for name in loaded if name.startswith('quat_ref_node.cli')], loaded


#: The modules of quat_ref_node/cli that are no subcommand: what subcommands share, and ``-m``.
CLI_SHARED = {'__init__', '__main__', 'common'}


def cli_modules_imported(path: str) -> set:
    """
    Return the modules of quat_ref_node.cli that a module of it imports, by name.

    :param path: the module file, in quat_ref_node/cli.
    """
    found = set()
    for node in ast.walk(ast.parse(open(path, encoding='utf-8').read())):
        if isinstance(node, ast.Import):
            targets = [(alias.name.split('.'), []) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = ['quat_ref_node', 'cli'][:3 - node.level] if node.level else []
            module = base + (node.module.split('.') if node.module else [])
            targets = [(module, [alias.name for alias in node.names])]
        else:
            continue
        for module, names in targets:
            if module[:2] != ['quat_ref_node', 'cli']:
                continue
            found.update(module[2:3] or names)  # ``from . import x`` may name a module
    return found


def test_no_subcommand_module_imports_another():
    """A cli/<subcommand>.py imports only cli/__init__.py and cli/common.py of the command."""
    paths = glob.glob(os.path.join(PACKAGE, 'cli', '*.py'))
    names = {os.path.splitext(os.path.basename(path))[0] for path in paths}
    subcommands = names - CLI_SHARED
    assert {'plot', 'bench', 'allan', 'montecarlo'} <= subcommands
    wrong = {}
    for path in paths:
        name = os.path.splitext(os.path.basename(path))[0]
        imported = cli_modules_imported(path) & (subcommands - {name})
        if name in subcommands and imported:
            wrong[name] = sorted(imported)
    assert wrong == {}, ('subcommand modules import other subcommands (move what they share to '
                         f'cli/common.py, figures to formats/): {wrong}')
