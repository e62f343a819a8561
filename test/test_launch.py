"""
The launch files: valid launch XML, documented arguments, commands the nodes take.

launch/virtual_gyro.launch.xml starts the virtual gyro (and truth_monitor);
launch/used_by.launch.xml includes it with truth_monitor on the output of an estimator node, the
used-by loop.

ros2 launch itself is not installable here (test_colcon_build checks the installed copy), so
the file is read as the launch XML frontend reads it (:mod:`launch_file`): every element and
attribute is one that frontend defines, every argument is declared with a description and used,
every argument that sets a node parameter is named as it and has its default and choices (so
the launch cannot drift from the parameter tables), and the command line each node gets (as
launch_ros builds it, run from this checkout's code) starts that node without a warning,
with the defaults and with every argument changed.
"""

import os
import signal
import subprocess
import time

from child_process import child_report
import launch_file
import pytest
from quat_ref_node.nodes import estimator, truth_monitor
from quat_ref_node.parameters import PARAMETERS, ParameterSpec, ROS_NODE_PARAMETERS, SPECS
import yaml

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAUNCH_FILE = os.path.join(REPOSITORY, 'launch', 'virtual_gyro.launch.xml')
USED_BY = os.path.join(REPOSITORY, 'launch', 'used_by.launch.xml')
DECLARED = {
    'virtual_gyro': {spec.name for spec in PARAMETERS} | set(ROS_NODE_PARAMETERS),
    'truth_monitor': set(truth_monitor.SPECS) | set(ROS_NODE_PARAMETERS),
    'estimator': set(estimator.SPECS) | set(ROS_NODE_PARAMETERS),
}
#: Every argument changed from its default.
CHANGED = {'namespace': 'sim', 'clock_mode': 'sim', 'rate_multiplier': '0.0',
           'use_sim_time': 'true', 'truth_monitor': 'true', 'estimate_topic': '/ekf/pose',
           'estimate_type': 'pose_stamped',
           'params_file': os.path.join(REPOSITORY, 'config', 'paper_fig5_6.yaml')}
#: used_by.launch.xml's own arguments changed, and those of virtual_gyro.launch.xml it passes on.
USED_BY_CHANGED = {'estimator': 'madgwick', 'namespace': 'loop', 'clock_mode': 'sim',
                   'rate_multiplier': '0.0', 'use_sim_time': 'true',
                   'params_file': os.path.join(REPOSITORY, 'config', 'paper_fig5_6.yaml')}
TIMEOUT_S = 120
#: The arguments that set no node parameter: the params file, the namespace, the monitor's start.
LAUNCH_ONLY = {'params_file', 'namespace', 'truth_monitor'}
#: The tables of the parameters an argument may set: each node's, and for a <set_parameter>
#: (every node) rclpy's own use_sim_time, which rclpy declares false.
TABLES = {'virtual_gyro': SPECS, 'truth_monitor': truth_monitor.SPECS,
          'estimator': estimator.SPECS,
          None: {'use_sim_time': ParameterSpec('use_sim_time', False, 'Follow /clock.')}}


@pytest.mark.parametrize('path', [LAUNCH_FILE, USED_BY])
def test_only_elements_and_attributes_of_the_launch_xml_grammar(path):
    """No unknown element, attribute, child or substitution (ros2 launch would refuse it)."""
    assert launch_file.grammar_errors(launch_file.parse(path)) == []


def test_the_grammar_check_can_fail(tmp_path):
    """ROS 1 spellings (type, ns, rosparam) and unknown substitutions are reported."""
    path = tmp_path / 'ros1.launch.xml'
    path.write_text('<launch><node pkg="p" type="t" ns="n"><rosparam/></node>'
                    '<arg name="a" value="$(find p)"/></launch>')
    errors = launch_file.grammar_errors(launch_file.parse(str(path)))
    assert errors == ["<node> has no attribute 'ns'", "<node> has no attribute 'type'",
                      '<rosparam> is not allowed in <node>', 'unknown element <rosparam>',
                      "<arg> has no attribute 'value'",
                      "unknown substitution $(find ...) in '$(find p)'"]
    path.write_text('<launch><include file="f"><arg name="a" default="1"/></include></launch>')
    assert launch_file.grammar_errors(launch_file.parse(str(path))) == [
        "<arg> has no attribute 'default'"]


def test_every_argument_is_documented_used_and_named_in_the_brief():
    """Each <arg> has a description and is used; the issue's five arguments are there."""
    root = launch_file.parse(LAUNCH_FILE)
    declared = launch_file.arguments(root)
    assert {'params_file', 'namespace', 'clock_mode', 'rate_multiplier',
            'use_sim_time'} <= set(declared)
    assert set(CHANGED) == set(declared)
    for name, arg in declared.items():
        assert len(arg.get('description', '').split()) >= 4, name
    with open(LAUNCH_FILE, encoding='utf-8') as stream:
        text = stream.read()
    used = {argument.strip() for kind, argument in launch_file.SUBSTITUTION.findall(text)
            if kind == 'var'}
    assert used == set(declared)


def test_used_by_arguments_are_documented_and_used():
    """used_by.launch.xml's own arguments: the estimator and the namespace, each described."""
    root = launch_file.parse(USED_BY)
    declared = launch_file.arguments(root)
    assert set(declared) == {'estimator', 'namespace'}
    for name, arg in declared.items():
        assert len(arg.get('description', '').split()) >= 4, name
    with open(USED_BY, encoding='utf-8') as stream:
        text = stream.read()
    assert {argument.strip() for kind, argument in launch_file.SUBSTITUTION.findall(text)
            if kind == 'var'} == set(declared)
    included = launch_file.arguments(launch_file.parse(LAUNCH_FILE))
    assert set(USED_BY_CHANGED) == set(declared) | (set(included) - {
        'truth_monitor', 'estimate_topic', 'estimate_type'})


def launched_parameters(arguments, folder):
    """Return the parameters of the params files the launch wrote for one node, merged."""
    found = {}
    for index, word in enumerate(arguments):
        if word == '--params-file' and arguments[index + 1].startswith(str(folder)):
            with open(arguments[index + 1], encoding='utf-8') as stream:
                found.update(yaml.safe_load(stream)['/**']['ros__parameters'])
    return found


@pytest.mark.parametrize('path, cases', [
    (LAUNCH_FILE, [({}, ['virtual_gyro']), (CHANGED, ['virtual_gyro', 'truth_monitor'])]),
    (USED_BY, [(given, ['virtual_gyro', 'truth_monitor', 'estimator'])
               for given in ({}, USED_BY_CHANGED)])])
def test_node_parameters_are_ones_the_nodes_declare(tmp_path, path, cases):
    """Every <param name> and set_parameter is a parameter of the node it reaches."""
    root = launch_file.parse(path)
    for given, executables in cases:
        commands = launch_file.node_commands(root, given, REPOSITORY, str(tmp_path))
        assert [(pkg, executable) for pkg, executable, _ in commands] == [
            ('quat_ref_node', executable) for executable in executables]
        for _, executable, arguments in commands:
            names = set(launched_parameters(arguments, tmp_path))
            assert names <= DECLARED[executable], names - DECLARED[executable]


@pytest.mark.parametrize('given', [{}, USED_BY_CHANGED])
def test_used_by_scores_the_estimators_output_in_one_namespace(tmp_path, given):
    """truth_monitor reads the estimator's output_topic as imu; all three share the namespace."""
    commands = launch_file.node_commands(launch_file.parse(USED_BY), given, REPOSITORY,
                                         str(tmp_path))
    parameters = {executable: launched_parameters(arguments, tmp_path)
                  for _, executable, arguments in commands}
    assert parameters['truth_monitor']['estimate_topic'] == (
        estimator.SPECS['output_topic'].default)
    assert parameters['truth_monitor']['estimate_type'] == 'imu'
    assert parameters['estimator']['estimator'] == given.get('estimator', 'vqf')
    namespaces = {executable: [word for word in arguments if word.startswith('__ns:=')]
                  for _, executable, arguments in commands}
    wanted = ['__ns:=/loop'] if given else []
    assert namespaces == dict.fromkeys(['virtual_gyro', 'truth_monitor', 'estimator'], wanted)
    assert parameters['virtual_gyro'].get('clock_mode', 'wall') == given.get('clock_mode',
                                                                             'wall')


def default_drift(root, tables=TABLES):
    """
    Return each way the launch arguments differ from the parameters they set (empty: none).

    An argument other than :data:`LAUNCH_ONLY` is the whole value of node parameters of its own
    name, its default their default (typed by YAML, as launch_ros types it) and its choices, if
    it lists any, theirs (true and false for a boolean).

    :param root: the parsed launch file.
    :param tables: the parameter rows by name, by executable (None: every node).
    """
    declared = launch_file.arguments(root)
    found, partial = launch_file.parameters_set(root)
    drift = [f'{text}: an argument within a longer value' for text in partial]
    drift += [f'argument {name} sets no parameter'
              for name in sorted(set(declared) - set(found) - LAUNCH_ONLY)]
    for argument, places in sorted(found.items()):
        default = yaml.safe_load(declared[argument].get('default', ''))
        offered = sorted(choice.get('value') for choice in declared[argument].iter('choice'))
        for executable, name in places:
            node = executable or 'every node'
            spec = tables.get(executable, {}).get(name)
            if spec is None:
                drift.append(f'argument {argument} sets {name}, not a parameter of {node}')
                continue
            if name != argument:
                drift.append(f'argument {argument} sets {name} of {node}, named otherwise')
            if (default, type(default)) != (spec.default, type(spec.default)):
                drift.append(f'argument {argument} defaults to {default!r}, {name} of {node} '
                             f'to {spec.default!r}')
            choices = ['false', 'true'] if isinstance(spec.default, bool) else sorted(spec.choices)
            if offered and offered != choices:
                drift.append(f'argument {argument} offers {offered}, {name} of {node} takes '
                             f'{choices}')
    return drift


@pytest.mark.parametrize('path, arguments', [
    (LAUNCH_FILE, {'clock_mode', 'rate_multiplier', 'use_sim_time', 'estimate_topic',
                   'estimate_type'}),
    (USED_BY, {'estimator'})])
def test_arguments_have_the_defaults_and_choices_of_the_parameters_they_set(path, arguments):
    """Each argument that sets a node parameter has its default and choices."""
    root = launch_file.parse(path)
    assert default_drift(root) == []
    assert set(launch_file.parameters_set(root)[0]) == arguments


def test_the_default_check_can_fail(tmp_path):
    """Another default, a missing choice, a typo, another name and a partial value are told."""
    path = tmp_path / 'drift.launch.xml'
    path.write_text(
        '<launch><arg name="rate_multiplier" default="2.0"/><arg name="linger" default="60"/>'
        '<arg name="clock_mode" default="wall"><choice value="wall"/><choice value="sim"/></arg>'
        '<arg name="rate" default="1.0"/><arg name="step" default="0.01"/>'
        '<arg name="extra" default="x"/><arg name="unused" default="1"/>'
        '<node pkg="quat_ref_node" exec="virtual_gyro">'
        '<param name="rate_multiplier" value="$(var rate_multiplier)"/>'
        '<param name="linger" value="$(var linger)"/>'
        '<param name="clock_mode" value="$(var clock_mode)"/>'
        '<param name="rate_multipler" value="$(var rate)"/><param name="dt" value="$(var step)"/>'
        '<param name="frame_id" value="imu_$(var extra)"/></node></launch>')
    assert default_drift(launch_file.parse(str(path))) == [
        'frame_id=imu_$(var extra): an argument within a longer value',
        'argument extra sets no parameter', 'argument unused sets no parameter',
        "argument clock_mode offers ['sim', 'wall'], clock_mode of virtual_gyro takes "
        "['ros', 'sim', 'wall']",
        'argument linger defaults to 60, linger of virtual_gyro to 60.0',
        'argument rate sets rate_multipler, not a parameter of virtual_gyro',
        'argument rate_multiplier defaults to 2.0, rate_multiplier of virtual_gyro to 1.0',
        'argument step sets dt of virtual_gyro, named otherwise']


def run_until_first_log_line(command, environment, cwd):
    """Start ``command``, stop it with SIGINT after its first stderr line; return it, stderr."""
    process = subprocess.Popen(command, cwd=cwd, env=environment, stderr=subprocess.PIPE,
                               stdout=subprocess.DEVNULL, text=True)
    try:
        first = process.stderr.readline()
        process.send_signal(signal.SIGINT)
        rest = process.communicate(timeout=TIMEOUT_S)[1]
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    return process, first + rest


@pytest.mark.parametrize('path, cases', [
    (LAUNCH_FILE, [({}, ['[virtual_gyro]: three_frequency', 'wall clock']),
                   (CHANGED, ['[sim.virtual_gyro]: three_frequency(k1=0.048',
                              'sim time on /clock, as fast as possible',
                              '[sim.truth_monitor]: comparing /ekf/pose (pose_stamped'])]),
    (USED_BY, [({}, ['[virtual_gyro]: three_frequency', '[truth_monitor]: comparing '
                     '/estimate/imu (imu', '[estimator]: vqf (vqf ']),
               (USED_BY_CHANGED, ['[loop.virtual_gyro]: three_frequency(k1=0.048',
                                  '[loop.truth_monitor]: comparing /loop/estimate/imu (imu',
                                  '[loop.estimator]: madgwick (ahrs ',
                                  '/loop/imu/data_raw -> /loop/estimate/imu'])])])
def test_the_nodes_start_from_the_command_lines_the_launch_builds(tmp_path, path, cases):
    """Defaults, then every argument changed: each node starts, says what it does, no warning."""
    root = launch_file.parse(path)
    environment = launch_file.checkout_environment(REPOSITORY)
    for given, expected in cases:
        outputs = []
        for _, executable, arguments in launch_file.node_commands(root, given, REPOSITORY,
                                                                  str(tmp_path)):
            started = time.monotonic()
            process, output = run_until_first_log_line(
                launch_file.executable_command(executable, REPOSITORY) + arguments,
                environment, tmp_path)
            assert process.returncode == 0, child_report(process, output)
            assert 'WARN' not in output and 'ERROR' not in output, output
            assert time.monotonic() - started < TIMEOUT_S
            outputs.append(output)
        for phrase in expected:
            assert any(phrase in output for output in outputs), (phrase, outputs)
