"""
The core is pure numpy, and the quat_ref command loads its heavy dependencies lazily.

Each room imports only the rooms below it (inside the core too: algebra, motion, imu, scoring,
estimators, campaign), no module is in an import cycle, and no subcommand module imports
another.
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
#: The rooms inside the core, lowest first: each may import those before it, not after.
CORE_LAYERS = ('algebra', 'motion', 'imu', 'scoring', 'estimators', 'campaign')
#: What the core's own modules (beside its rooms) may import of the core.
CORE_MODULES = {'errors': set(), 'bounded_json': {'errors'}, 'diagnostics': {'algebra', 'errors'}}
PACKAGE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                       'quat_ref_node')


def package_modules() -> dict:
    """Return every module of quat_ref_node by dotted name, with its file, subfolders too."""
    modules = {}
    for path in glob.glob(os.path.join(PACKAGE, '**', '*.py'), recursive=True):
        parts = os.path.relpath(path, os.path.dirname(PACKAGE))[:-3].split(os.sep)
        if parts[-1] == '__init__':
            parts = parts[:-1]
        modules['.'.join(parts)] = path
    return modules


def imports_of(name: str, path: str, modules) -> list:
    """
    Return ``(kind, name)`` of every import of a module, at any depth of its code.

    ('third', top) for a top-level package outside quat_ref_node; ('module', dotted) for a
    module of quat_ref_node, relative imports resolved (``from . import x`` names module x
    when it is one).

    :param name: the module's dotted name.
    :param path: its file.
    :param modules: every module of the package, by dotted name.
    """
    package = name if path.endswith('__init__.py') else name.rsplit('.', 1)[0]
    found = []
    for node in ast.walk(ast.parse(open(path, encoding='utf-8').read())):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
            names = [[] for _ in targets]
        elif isinstance(node, ast.ImportFrom):
            base = package.split('.')
            if node.level:
                base = base[:len(base) - (node.level - 1)]
            else:
                base = []
            targets = ['.'.join(base + (node.module.split('.') if node.module else []))]
            names = [[alias.name for alias in node.names]]
        else:
            continue
        for target, imported in zip(targets, names):
            if target.split('.')[0] != 'quat_ref_node':
                found.append(('third', target.split('.')[0]))
                continue
            submodules = [f'{target}.{item}' for item in imported
                          if f'{target}.{item}' in modules]
            found += [('module', module) for module in submodules or [target]]
    return found


def room_of(module: str) -> str:
    """
    Return a module's room: the first name below quat_ref_node (``__version__`` for the root).

    :param module: its dotted name.
    """
    parts = module.split('.')
    return parts[1] if len(parts) > 1 else '__version__'


@pytest.mark.parametrize('room', sorted(ROOMS))
def test_each_room_imports_only_what_it_may(room):
    """core: numpy/scipy; formats: no rclpy, no nodes or cli; nodes: no cli; cli: no nodes."""
    third_party, rooms = ROOMS[room]
    modules = package_modules()
    mine = {name: path for name, path in modules.items() if room_of(name) == room}
    assert mine, room
    wrong = []
    for name, path in mine.items():
        for kind, target in imports_of(name, path, modules):
            allowed = (target in sys.stdlib_module_names or target in third_party
                       if kind == 'third' else room_of(target) in rooms | {room})
            if not allowed:
                wrong.append(f'{name}: {kind} {target}')
    assert wrong == [], f'{room} imports what it may not: {wrong}'


def core_place(module: str):
    """
    Return where a core module stands: ('layer', index) in a room, or ('module', its name).

    :param module: a dotted name below quat_ref_node.core.
    """
    parts = module.split('.')
    if len(parts) == 2:
        return ('package', '')
    if parts[2] in CORE_LAYERS:
        return ('layer', CORE_LAYERS.index(parts[2]))
    return ('module', parts[2])


def test_the_core_rooms_import_only_the_rooms_below_them():
    """Core rooms: algebra <- motion <- imu <- scoring <- estimators <- campaign."""
    modules = package_modules()
    core = {name: path for name, path in modules.items() if room_of(name) == 'core'}
    assert {name.split('.')[2] for name in core if len(name.split('.')) > 2} >= set(
        CORE_LAYERS) | set(CORE_MODULES)
    wrong = []
    for name, path in core.items():
        kind, place = core_place(name)
        for target_kind, target in imports_of(name, path, modules):
            if target_kind != 'module' or room_of(target) != 'core':
                continue
            target_place = core_place(target)
            if kind == 'package':
                continue  # core/__init__.py gathers the public names
            if target_place[0] == 'package':
                wrong.append(f'{name} imports the core package {target}')
            elif kind == 'layer':
                if target_place[0] == 'layer' and target_place[1] > place:
                    wrong.append(f'{name} imports {target}, a room above it')
                elif target_place[0] == 'module' and target_place[1] not in CORE_MODULES:
                    wrong.append(f'{name} imports {target}')
            else:
                below = CORE_MODULES.get(place, set())
                target_name = (CORE_LAYERS[target_place[1]] if target_place[0] == 'layer'
                               else target_place[1])
                if target_name != place and target_name not in below:
                    wrong.append(f'{name} imports {target}, which it may not')
    assert wrong == [], f'core modules import above their room: {wrong}'


def import_cycles(graph: dict) -> list:
    """
    Return the cycles of an import graph: its strongly connected parts of two or more modules.

    :param graph: module -> the set of modules it imports.
    """
    index, low, stack, on_stack, parts = {}, {}, [], set(), []

    def visit(module):
        index[module] = low[module] = len(index)
        stack.append(module)
        on_stack.add(module)
        for target in sorted(graph.get(module, ())):
            if target not in index:
                visit(target)
                low[module] = min(low[module], low[target])
            elif target in on_stack:
                low[module] = min(low[module], index[target])
        if low[module] == index[module]:
            part = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                part.append(member)
                if member == module:
                    break
            if len(part) > 1:
                parts.append(sorted(part))

    for module in sorted(graph):
        if module not in index:
            visit(module)
    return parts


def package_import_graph() -> dict:
    """Return module -> modules of quat_ref_node it imports (packages of a module aside)."""
    modules = package_modules()
    return {name: {target for kind, target in imports_of(name, path, modules)
                   if kind == 'module' and target != name
                   and not name.startswith(target + '.')}
            for name, path in modules.items()}


def test_no_module_of_the_package_is_in_an_import_cycle():
    """The import graph of every module, lazy imports too, has no cycle."""
    cycles = import_cycles(package_import_graph())
    assert cycles == [], f'import cycles: {cycles}'


def test_the_cycle_check_finds_a_cycle():
    """Two modules importing each other, and a longer loop, are found; a chain is not."""
    assert import_cycles({'a': {'b'}, 'b': {'a'}, 'c': {'a'}}) == [['a', 'b']]
    assert import_cycles({'a': {'b'}, 'b': {'c'}, 'c': {'a'}}) == [['a', 'b', 'c']]
    assert import_cycles({'a': {'b'}, 'b': {'c'}, 'c': set()}) == []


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


def test_no_two_rooms_share_a_name():
    """Each module and folder of the package has a name of its own (``__init__`` aside)."""
    seen = {}
    for name in package_modules():
        room = name.split('.')[-1]
        if room != '__main__' and '.' in name:
            seen.setdefault(room, []).append(name)
    assert {'algebra', 'stream', 'bags', 'virtual_gyro'} <= set(seen)
    shared = {name: places for name, places in seen.items() if len(places) > 1}
    assert shared == {}, f'rooms that share a name: {shared}'
