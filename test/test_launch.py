"""
launch/virtual_gyro.launch.xml: valid launch XML, documented arguments, commands the nodes take.

ros2 launch itself is not installable here (test_colcon_build checks the installed copy), so
the file is read as the launch XML frontend reads it (:mod:`launch_file`): every element and
attribute is one that frontend defines, every argument is declared with a description and used,
every argument that sets a node parameter is named as it and has its default and choices (so
the launch cannot drift from the parameter tables), and the command line each node gets (as
launch_ros builds it) starts that node without a warning, with the defaults and with every
argument changed.
"""

import os
import signal
import subprocess
import sys
import time

from child_process import child_report
import launch_file
from quat_ref_node.nodes import truth_monitor
from quat_ref_node.parameters import PARAMETERS, ParameterSpec, ROS_NODE_PARAMETERS, SPECS
import yaml

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAUNCH_FILE = os.path.join(REPOSITORY, 'launch', 'virtual_gyro.launch.xml')
BIN = os.path.dirname(sys.executable)
DECLARED = {
    'virtual_gyro': {spec.name for spec in PARAMETERS} | set(ROS_NODE_PARAMETERS),
    'truth_monitor': set(truth_monitor.SPECS) | set(ROS_NODE_PARAMETERS),
}
#: Every argument changed from its default.
CHANGED = {'namespace': 'sim', 'clock_mode': 'sim', 'rate_multiplier': '0.0',
           'use_sim_time': 'true', 'truth_monitor': 'true', 'estimate_topic': '/ekf/pose',
           'estimate_type': 'pose_stamped',
           'params_file': os.path.join(REPOSITORY, 'config', 'paper_fig5_6.yaml')}
TIMEOUT_S = 120
#: The arguments that set no node parameter: the params file, the namespace, the monitor's start.
LAUNCH_ONLY = {'params_file', 'namespace', 'truth_monitor'}
#: The tables of the parameters an argument may set: each node's, and for a <set_parameter>
#: (every node) rclpy's own use_sim_time, which rclpy declares false.
TABLES = {'virtual_gyro': SPECS, 'truth_monitor': truth_monitor.SPECS,
          None: {'use_sim_time': ParameterSpec('use_sim_time', False, 'Follow /clock.')}}


def test_only_elements_and_attributes_of_the_launch_xml_grammar():
    """No unknown element, attribute, child or substitution (ros2 launch would refuse it)."""
    assert launch_file.grammar_errors(launch_file.parse(LAUNCH_FILE)) == []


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


def test_node_parameters_are_ones_the_nodes_declare(tmp_path):
    """Every <param name> and set_parameter is a parameter of the node it reaches."""
    root = launch_file.parse(LAUNCH_FILE)
    for given in ({}, CHANGED):
        commands = launch_file.node_commands(root, given, REPOSITORY, str(tmp_path))
        assert [(pkg, executable) for pkg, executable, _ in commands] == (
            [('quat_ref_node', 'virtual_gyro')]
            + [('quat_ref_node', 'truth_monitor')] * (given == CHANGED))
        for _, executable, arguments in commands:
            files = [arguments[i + 1] for i, word in enumerate(arguments)
                     if word == '--params-file']
            for path in files:
                if path.startswith(str(tmp_path)):
                    with open(path, encoding='utf-8') as stream:
                        names = set(yaml.safe_load(stream)['/**']['ros__parameters'])
                    assert names <= DECLARED[executable], names - DECLARED[executable]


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


def test_arguments_have_the_defaults_and_choices_of_the_parameters_they_set():
    """clock_mode, rate_multiplier, use_sim_time, estimate_topic and estimate_type do."""
    root = launch_file.parse(LAUNCH_FILE)
    assert default_drift(root) == []
    assert set(launch_file.parameters_set(root)[0]) == {
        'clock_mode', 'rate_multiplier', 'use_sim_time', 'estimate_topic', 'estimate_type'}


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


def test_the_nodes_start_from_the_command_lines_the_launch_builds(tmp_path):
    """Defaults, then every argument changed: each node starts, says what it does, no warning."""
    root = launch_file.parse(LAUNCH_FILE)
    environment = dict(os.environ)
    cases = [({}, ['[virtual_gyro]: three_frequency', 'wall clock']),
             (CHANGED, ['[sim.virtual_gyro]: three_frequency(k1=0.048',
                        'sim time on /clock, as fast as possible',
                        '[sim.truth_monitor]: comparing /ekf/pose (pose_stamped'])]
    for given, expected in cases:
        outputs = []
        for _, executable, arguments in launch_file.node_commands(root, given, REPOSITORY,
                                                                  str(tmp_path)):
            started = time.monotonic()
            process, output = run_until_first_log_line(
                [os.path.join(BIN, executable), *arguments], environment, tmp_path)
            assert process.returncode == 0, child_report(process, output)
            assert 'WARN' not in output and 'ERROR' not in output, output
            assert time.monotonic() - started < TIMEOUT_S
            outputs.append(output)
        for phrase in expected:
            assert any(phrase in output for output in outputs), (phrase, outputs)
