"""
Reading the package's launch files without the ROS launch packages (not installable here).

:data:`GRAMMAR` is the part of the ROS 2 launch XML frontend (Jazzy) that a package's launch
file uses, written from the ``parse`` methods of ``launch`` (``arg``, ``group``, ``let``,
``include``, ``set_env``, ``executable``, conditions) and ``launch_ros`` (``node``, ``param``,
``remap``, ``push-ros-namespace``, ``set_parameter``, ``set_remap``): for each element, the
attributes it reads and the child elements it accepts. :func:`node_commands` evaluates the two
substitutions the files use, follows ``<include>`` (the included file's arguments take the
values of the including file's launch configurations of the same name, command-line ones
too, then the include's ``<arg>`` values, as ``launch`` sets them) and builds each node's
command line as ``launch_ros`` does:
``--ros-args``, the node name and namespace, then one ``--params-file`` per parameter source in
order (the parameters of ``set_parameter`` first, as a ``/**`` file; consecutive ``name`` /
``value`` params as one ``/**`` file, each value typed by YAML; a ``from`` file as it is).
:func:`parameters_set` tells which node parameters each argument sets.
"""

import os
import re
import sys
from typing import Dict, List, Mapping, Optional, Tuple
import xml.etree.ElementTree as ElementTree

import yaml

CONDITIONS = {'if', 'unless'}
#: Actions that may appear in <launch>, <group> and the like.
ACTIONS = {'arg', 'let', 'group', 'include', 'node', 'executable', 'set_env', 'unset_env',
           'push-ros-namespace', 'set_parameter', 'set_remap', 'log'}
#: element: (attributes it reads, child elements it accepts).
GRAMMAR: Dict[str, Tuple[set, set]] = {
    'launch': ({'version', 'deprecated'}, ACTIONS),
    'arg': ({'name', 'default', 'description'} | CONDITIONS, {'choice'}),
    'choice': ({'value'}, set()),
    'let': ({'name', 'value'} | CONDITIONS, set()),
    'group': ({'scoped', 'forwarding'} | CONDITIONS, ACTIONS | {'keep'}),
    'keep': ({'name', 'value'}, set()),
    'include': ({'file'} | CONDITIONS, {'arg'}),
    # An <arg> inside an <include> gives the included file an argument's value.
    'include/arg': ({'name', 'value'}, set()),
    'push-ros-namespace': ({'namespace'} | CONDITIONS, set()),
    'set_parameter': ({'name', 'value'} | CONDITIONS, set()),
    'set_remap': ({'from', 'to'} | CONDITIONS, set()),
    'set_env': ({'name', 'value'} | CONDITIONS, set()),
    'unset_env': ({'name'} | CONDITIONS, set()),
    'log': ({'message', 'level'} | CONDITIONS, set()),
    'executable': ({'cmd', 'cwd', 'name', 'args', 'launch-prefix', 'output', 'shell',
                    'respawn', 'respawn_delay'} | CONDITIONS, {'env'}),
    'node': ({'pkg', 'exec', 'name', 'namespace', 'args', 'ros_args', 'exec_name', 'cwd',
              'launch-prefix', 'output', 'respawn', 'respawn_delay'} | CONDITIONS,
             {'param', 'remap', 'env'}),
    'param': ({'name', 'value', 'from', 'sep', 'allow_substs'}, {'param'}),
    'remap': ({'from', 'to'}, set()),
    'env': ({'name', 'value'}, set()),
}
SUBSTITUTION = re.compile(r'\$\(([a-z-]+)((?: [^()]*)?)\)')
#: Launch substitutions this file may use, all of ros2/launch and launch_ros.
SUBSTITUTIONS = {'var', 'find-pkg-share', 'find-pkg-prefix', 'env', 'eval', 'dirname',
                 'anon', 'not', 'and', 'or', 'equals'}


def parse(path: str) -> ElementTree.Element:
    """Return the root element of the launch file at ``path``."""
    return ElementTree.parse(path).getroot()


def grammar_errors(root: ElementTree.Element) -> List[str]:
    """Return every element, attribute or substitution that the launch XML grammar lacks."""
    errors = []
    if root.tag != 'launch':
        errors.append(f'root element <{root.tag}>, expected <launch>')

    def visit(element: ElementTree.Element, parent: str = '') -> None:
        attributes, children = GRAMMAR.get(f'{parent}/{element.tag}',
                                           GRAMMAR.get(element.tag, (set(), set())))
        if element.tag not in GRAMMAR:
            errors.append(f'unknown element <{element.tag}>')
        errors.extend(f'<{element.tag}> has no attribute {name!r}'
                      for name in sorted(set(element.attrib) - attributes))
        if CONDITIONS <= set(element.attrib):
            errors.append(f'<{element.tag}> has both if and unless')
        for value in element.attrib.values():
            errors.extend(f'unknown substitution $({kind} ...) in {value!r}'
                          for kind, _ in SUBSTITUTION.findall(value)
                          if kind not in SUBSTITUTIONS)
        for child in element:
            if child.tag not in children:
                errors.append(f'<{child.tag}> is not allowed in <{element.tag}>')
            visit(child, element.tag)
    visit(root)
    return errors


def arguments(root: ElementTree.Element) -> Dict[str, ElementTree.Element]:
    """Return the declared <arg> elements of the launch file by name (not an include's)."""
    given = {arg for include in root.iter('include') for arg in include.iter('arg')}
    return {arg.get('name'): arg for arg in root.iter('arg') if arg not in given}


#: Where an argument is a parameter's value: ``(executable, parameter)``, executable None for every
#: node (a ``<set_parameter>``).
Place = Tuple[Optional[str], str]


def parameters_set(root: ElementTree.Element) -> Tuple[Dict[str, List[Place]], List[str]]:
    """
    Return the node parameters each argument sets, as a parameter's whole value ``$(var NAME)``.

    :param root: the parsed launch file.
    :returns: ``{argument: [(executable, parameter), ...]}`` (executable None for a
        ``<set_parameter>``: every node after it in its scope), and ``name=value`` of each
        parameter whose value holds an argument within a longer text.
    """
    found: Dict[str, List[Place]] = {}
    partial: List[str] = []
    for element in root.iter():
        if element.tag == 'set_parameter':
            places = [(None, element)]
        elif element.tag == 'node':
            places = [(element.get('exec'), param) for param in element.iter('param')
                      if 'name' in param.attrib]
        else:
            continue
        for executable, param in places:
            value = param.get('value', '')
            whole = SUBSTITUTION.fullmatch(value)
            if whole and whole.group(1) == 'var':
                place = (executable, param.get('name'))
                found.setdefault(whole.group(2).strip(), []).append(place)
            elif any(kind == 'var' for kind, _ in SUBSTITUTION.findall(value)):
                partial.append(f'{param.get("name")}={value}')
    return found, partial


def substitute(text: str, values: Mapping[str, str], share: str) -> str:
    """Return ``text`` with ``$(var NAME)`` and ``$(find-pkg-share quat_ref_node)`` replaced."""
    def replace(match: 're.Match') -> str:
        kind, argument = match.group(1), match.group(2).strip()
        if kind == 'var':
            return values[argument]
        if kind == 'find-pkg-share' and argument == 'quat_ref_node':
            return share
        raise AssertionError(f'substitution {match.group(0)} is not evaluated here')
    return SUBSTITUTION.sub(replace, text)


def launch_values(root: ElementTree.Element, given: Mapping[str, str],
                  share: str) -> Dict[str, str]:
    """
    Return every argument's value: ``given`` ones, else the defaults; checks choices.

    :param root: the parsed launch file.
    :param given: the values given (names the file does not declare are not used).
    :param share: the package's share folder.
    """
    values: Dict[str, str] = {}
    for name, arg in arguments(root).items():
        value = given.get(name)
        if value is None:
            value = substitute(arg.get('default'), values, share)
        choices = [choice.get('value') for choice in arg.iter('choice')]
        assert not choices or value in choices, (name, value, choices)
        values[name] = value
    return values


def _condition(element: ElementTree.Element, values: Mapping[str, str], share: str) -> bool:
    """Return whether the element's if/unless condition lets it run."""
    for attribute, wanted in (('if', True), ('unless', False)):
        if attribute in element.attrib:
            text = substitute(element.get(attribute), values, share).strip().lower()
            assert text in ('true', 'false', '1', '0'), text
            return (text in ('true', '1')) == wanted
    return True


def _params_file(parameters: Dict[str, object], folder: str, serial: List[int]) -> str:
    """Write ``parameters`` as a ``/**`` params file in ``folder``; return its path."""
    serial[0] += 1
    path = os.path.join(folder, f'launch_params_{serial[0]}.yaml')
    with open(path, 'w', encoding='utf-8') as stream:
        yaml.safe_dump({'/**': {'ros__parameters': parameters}}, stream)
    return path


def node_commands(root: ElementTree.Element, given: Mapping[str, str], share: str,
                  folder: str) -> List[Tuple[str, str, List[str]]]:
    """
    Return ``(package, executable, ros arguments)`` of every node the launch starts.

    :param root: the parsed launch file.
    :param given: the ``name:=value`` launch arguments given on the command line (arguments
        of the included files too).
    :param share: the package's share folder (what find-pkg-share returns).
    :param folder: where the generated params files go.
    """
    commands: List[Tuple[str, str, List[str]]] = []
    declared: set = set()
    serial = [0]

    def run_file(file_root: ElementTree.Element, given_here: Mapping[str, str],
                 namespace: str, global_parameters: Dict[str, object]) -> None:
        values = launch_values(file_root, given_here, share)
        declared.update(values)
        run(file_root, values, namespace, global_parameters)

    def run(element: ElementTree.Element, values: Dict[str, str], namespace: str,
            global_parameters: Dict[str, object]) -> None:
        for child in element:
            if not _condition(child, values, share):
                continue
            if child.tag == 'group':
                run(child, values, namespace, dict(global_parameters))
            elif child.tag == 'include':
                included = parse(substitute(child.get('file'), values, share))
                # Launch configurations are the context's: the command line's, the including
                # file's, then the include's own <arg> values.
                forwarded = {**given, **values, **{
                    arg.get('name'): substitute(arg.get('value'), values, share)
                    for arg in child.iter('arg')}}
                run_file(included, forwarded, namespace, global_parameters)
            elif child.tag == 'push-ros-namespace':
                pushed = substitute(child.get('namespace'), values, share)
                namespace = pushed if pushed.startswith('/') else namespace + '/' + pushed
                namespace = namespace.rstrip('/')
            elif child.tag == 'set_parameter':
                global_parameters[substitute(child.get('name'), values, share)] = yaml.safe_load(
                    substitute(child.get('value'), values, share))
            elif child.tag == 'node':
                commands.append(_node_command(child, namespace, global_parameters, values,
                                              share, folder, serial))
    run_file(root, given, '', {})
    assert set(given) <= declared, set(given) - declared
    return commands


def _node_command(node: ElementTree.Element, namespace: str,
                  global_parameters: Dict[str, object], values: Mapping[str, str], share: str,
                  folder: str, serial: List[int]) -> Tuple[str, str, List[str]]:
    """Return one node's ``(package, executable, ros arguments)``."""
    arguments_ = ['--ros-args']
    name: Optional[str] = node.get('name')
    if name is not None:
        arguments_ += ['-r', '__node:=' + substitute(name, values, share)]
    namespace = substitute(node.get('namespace', ''), values, share) or namespace
    if namespace:
        arguments_ += ['-r', '__ns:=' + ('/' + namespace.lstrip('/'))]
    if global_parameters:
        arguments_ += ['--params-file', _params_file(global_parameters, folder, serial)]
    pending: Dict[str, object] = {}
    for param in node.iter('param'):
        if 'from' in param.attrib:
            if pending:
                arguments_ += ['--params-file', _params_file(pending, folder, serial)]
                pending = {}
            arguments_ += ['--params-file', substitute(param.get('from'), values, share)]
        else:
            pending[substitute(param.get('name'), values, share)] = yaml.safe_load(
                substitute(param.get('value'), values, share))
    if pending:
        arguments_ += ['--params-file', _params_file(pending, folder, serial)]
    for remap in node.iter('remap'):
        arguments_ += ['-r', substitute(remap.get('from'), values, share) + ':='
                       + substitute(remap.get('to'), values, share)]
    return node.get('pkg'), substitute(node.get('exec'), values, share), arguments_


#: A console script of setup.py: ``name = module:function``.
CONSOLE_SCRIPT = re.compile(r"'(\w+) = ([\w.]+):(\w+)'")


def executable_command(executable: str, repository: str) -> List[str]:
    """
    Return the command that runs a console script of ``repository``'s setup.py from its code.

    The interpreter is this one; the caller puts ``repository`` first on PYTHONPATH
    (:func:`checkout_environment`), so that the checkout's own code runs, not an installed copy.

    :param executable: the console script, e.g. ``estimator``.
    :param repository: the checkout.
    """
    with open(os.path.join(repository, 'setup.py'), encoding='utf-8') as stream:
        scripts = {name: (module, function)
                   for name, module, function in CONSOLE_SCRIPT.findall(stream.read())}
    module, function = scripts[executable]
    return [sys.executable, '-c', f'import sys; sys.argv[0] = {executable!r}; '
            f'from {module} import {function}; sys.exit({function}())']


def checkout_environment(repository: str, **variables: str) -> Dict[str, str]:
    """
    Return this process's environment with ``repository`` first on PYTHONPATH.

    :param repository: the checkout.
    :param variables: further variables to set.
    """
    path = os.pathsep.join([repository] + [p for p in [os.environ.get('PYTHONPATH')] if p])
    return dict(os.environ, PYTHONPATH=path, **variables)
