"""
Params files are read as rcl reads them, and every YAML file refuses a key given twice.

The types of the scalars are checked against the real parser: a node started with
``--params-file`` reads the same file, and its parameters' values and types must be the
package's, one by one.
"""

import math
import os
import subprocess
import sys

import pytest
from quat_ref_node.cli import main
from quat_ref_node.cli.montecarlo import load_campaign
from quat_ref_node.core.campaign.runs import CampaignError
from quat_ref_node.core.errors import ParamsFileError
from quat_ref_node.parameters import read_params_file
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
import ros_test_domain

#: Scalars whose type depends on the reader: YAML 1.1 (PyYAML) and rcl disagree on many.
SCALARS = [
    '2.0e1', '1e3', '.5', '-.5e-2', '1.5e+3', '0x10', '-0x10', '0X1F', '010', '08', '00',
    '+5', '-0', '0b101', '0o17', '1_000', '1:20', '2001-12-14', '9223372036854775807',
    '9223372036854775808', '-9223372036854775808', '1e400', '1e-400', '1e-310',
    '2.2250738585072014e-308', '0e-999', '0x1p3', '0x1.8p1', 'true', 'True', 'TRUE', 'yes',
    'y', 'Y', 'n', 'no', 'on', 'Off', 'false', 'tRUE', 'null', '~', 'nan', '.nan', '.NaN',
    'inf', '-.inf', '+.Inf', 'Infinity', '-.nan', '+.nan', "'5'", '"true"', '!!str 5',
    '!!str true', '!!float 5', 'hello', '1 2', '1e', '0x', 'nan(12)',
]
#: A node's command starts, reads its params file and exits within this, on a loaded machine.
TIMEOUT_S = 120.0
LISTS = ['[1, 2, 3]', '[1.0, 2e1]', '[true, no]', "[a, '5']", "[!!str 1, '2']"]


def write(tmp_path, body: str, name: str = 'params.yaml') -> str:
    """
    Write a params file of ``/**`` ros__parameters and return its path.

    :param tmp_path: pytest's temporary folder.
    :param body: the lines under ros__parameters, indented by four spaces.
    :param name: the file name.
    """
    path = tmp_path / name
    path.write_text('/**:\n  ros__parameters:\n' + body, encoding='utf-8')
    return str(path)


def rclpy_values(path: str, namespace: str = '') -> dict:
    """
    Return the parameters a node started with ``--params-file path`` gets: name -> value.

    :param path: the params file.
    :param namespace: the node's namespace.
    """
    context = Context()
    rclpy.init(args=['probe', '--ros-args', '--params-file', path], context=context,
               domain_id=ros_test_domain.domain_id(),
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = Node('probe', namespace=namespace, context=context,
                    automatically_declare_parameters_from_overrides=True)
        values = {name: parameter.value for name, parameter in node._parameters.items()}
        node.destroy_node()
    finally:
        context.try_shutdown()
    return {name: list(value) if not isinstance(value, (str, bytes)) and hasattr(
        value, '__len__') else value for name, value in values.items()}


def same(ours, theirs) -> bool:
    """
    Return True when two values are equal and of the same type (NaN equal to NaN).

    :param ours: the package's value.
    :param theirs: rclpy's value.
    """
    if isinstance(ours, list) and isinstance(theirs, list):
        return len(ours) == len(theirs) and all(map(same, ours, theirs))
    if type(ours) is not type(theirs):
        return False
    return (isinstance(ours, float) and math.isnan(ours) and math.isnan(theirs)) or ours == theirs


def test_scalars_and_lists_are_typed_as_the_node_types_them(tmp_path):
    """Each value and its type, as a node given the same --params-file declares them."""
    entries = SCALARS + LISTS
    path = write(tmp_path, ''.join(f'    p{index}: {text}\n'
                                   for index, text in enumerate(entries)))
    ours = read_params_file(path).values
    theirs = rclpy_values(path)
    wrong = [f'{text}: ours {ours[f"p{index}"]!r}, rcl {theirs[f"p{index}"]!r}'
             for index, text in enumerate(entries)
             if not same(ours[f'p{index}'], theirs[f'p{index}'])]
    assert not wrong, '\n'.join(wrong)


def test_the_typing_is_rcl_s_not_yaml_1_1_s(tmp_path):
    """A few where PyYAML differs: 2.0e1 and 1e3 are doubles, y is true, null a string."""
    values = read_params_file(write(tmp_path, '    a: 2.0e1\n    b: 1e3\n    c: y\n'
                                              '    d: null\n    e: 1_000\n')).values
    assert values == {'a': 20.0, 'b': 1000.0, 'c': True, 'd': 'null', 'e': '1_000'}
    assert isinstance(values['a'], float) and isinstance(values['b'], float)


def test_quat_ref_takes_a_number_in_exponent_form_as_the_node_does(tmp_path, capsys):
    """translation.radius: 2.0e1 is 20 m for quat_ref bench as for the node."""
    path = write(tmp_path, '    translation: circle\n    translation.radius: 2.0e1\n'
                           '    translation.speed: 2.0\n    duration: 1.0\n')
    assert read_params_file(path).values['translation.radius'] == 20.0
    status = main(['bench', '--params', path, '--strapdown', 'all'])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert 'radius = 20.0' in captured.out


@pytest.mark.parametrize('body, phrase', [
    ('    a: [1, 2.5]\n', 'line 3, column 12: a list of one type: float'),
    ('    a: []\n', 'line 3, column 8: a list of at least one item'),
    ('    a:\n', "line 3, column 7: a value (write '' for an empty string)"),
    ('    a: &x 5\n    b: *x\n', 'line 4, column 8: no alias'),
    ('    a: [[1], [2]]\n', 'line 3, column 9: a list of numbers, booleans or strings'),
])
def test_what_rcl_refuses_is_refused_in_one_line(tmp_path, body, phrase):
    """Mixed lists, empty lists and values, aliases, nested lists: the node would not start."""
    path = write(tmp_path, body)
    message = params_file_refusal(path)
    assert phrase in message and repr(path) in message and '\n' not in message
    with pytest.raises((RuntimeError, ValueError)):  # rcl's parse error, or rclpy's: no type
        rclpy_values(path)


def test_nested_keys_are_namespaces_of_node_names_as_in_rcl(tmp_path):
    """robot: {probe: {ros__parameters: ...}} is the node robot/probe; /** applies to all."""
    path = tmp_path / 'nested.yaml'
    path.write_text('robot:\n  probe:\n    ros__parameters:\n      x: 1\n'
                    '/**:\n  ros__parameters:\n    y: 2.5\n', encoding='utf-8')
    section = read_params_file(str(path), 'probe')
    assert section.values == {'x': 1, 'y': 2.5}
    assert section.matched == ('/**', 'robot/probe') and section.keys == section.matched
    theirs = rclpy_values(str(path), '/robot')
    assert {name: theirs[name] for name in ('x', 'y')} == section.values


def test_a_value_outside_ros__parameters_is_refused_as_rcl_refuses_it(tmp_path):
    """other: 5 beside the sections: rcl stops the node; so does the package's reader."""
    path = tmp_path / 'stray.yaml'
    path.write_text('/**:\n  ros__parameters:\n    y: 2\nother: 5\n', encoding='utf-8')
    with pytest.raises(ParamsFileError, match="not a value at 'other'"):
        read_params_file(str(path))
    with pytest.raises(RuntimeError, match='Cannot have a value before ros__parameters'):
        rclpy_values(str(path))


def params_file_refusal(path) -> str:
    """Return the one message read_params_file refuses the file at ``path`` with."""
    with pytest.raises(ParamsFileError) as error:
        read_params_file(str(path))
    return str(error.value)


@pytest.mark.parametrize('text, where', [
    ('/**:\n  ros__parameters:\n    k1: 0.1\n    k1: 0.2\n', "line 4, column 5: key 'k1' "
     'given twice (first at line 3)'),
    ('/**:\n  ros__parameters: {dt: 0.1}\n/**:\n  ros__parameters: {dt: 0.2}\n',
     "line 3, column 1: key '/**' given twice (first at line 1)"),
    ('/**:\n  ros__parameters:\n    gyro:\n      bias: 1\n      bias: 2\n',
     "line 5, column 7: key 'bias' given twice (first at line 4)"),
])
def test_a_key_given_twice_in_a_params_file_is_refused(tmp_path, text, where):
    """The file, the line and the key, in one line; no silent last-one-wins."""
    path = tmp_path / 'twice.yaml'
    path.write_text(text, encoding='utf-8')
    message = params_file_refusal(path)
    assert where in message and repr(str(path)) in message and '\n' not in message


def test_a_key_given_twice_in_a_campaign_file_is_refused(tmp_path):
    """The campaign file too: seeds given twice would otherwise keep the second silently."""
    path = tmp_path / 'campaign.yaml'
    path.write_text('motions:\n  - {model: coning, alpha: 0.1, omega: 1.0, dt: 0.01}\n'
                    'errors: [white]\nseeds: 2\nseeds: 3\ndurations: [1.0]\n'
                    'estimators: [rotvec2]\n', encoding='utf-8')
    with pytest.raises(CampaignError) as error:
        load_campaign(str(path))
    message = str(error.value)
    assert "line 5, column 1: key 'seeds' given twice (first at line 4)" in message
    assert repr(str(path)) in message and '\n' not in message


@pytest.mark.parametrize('text, where', [
    ('/**:\n  ros__parameters:\n    k1: [0.1\n', 'line 4, column 1:'),
    ('/**:\n  ros__parameters:\n    k1: 0.1\n   dt: 1\n', 'line 4, column 4:'),
    ('/**:\n\tros__parameters: {}\n', 'line 2, column 1:'),
])
def test_malformed_yaml_is_one_line_with_the_line_and_column(tmp_path, text, where):
    """No parser context over several lines: the file, where, what, and to fix it there."""
    path = tmp_path / 'bad.yaml'
    path.write_text(text, encoding='utf-8')
    message = params_file_refusal(path)
    assert where in message and message.endswith('fix the file there')
    assert '\n' not in message


@pytest.mark.parametrize('command', ['virtual_gyro', 'truth_monitor'])
def test_the_nodes_refuse_a_key_given_twice_before_rcl_takes_one(tmp_path, command):
    """The nodes' commands refuse the file (rcl keeps one of the two silently): exit status 2."""
    path = tmp_path / 'twice.yaml'
    path.write_text('/**:\n  ros__parameters:\n    dt: 0.01\n    dt: 0.02\n', encoding='utf-8')
    result = subprocess.run([os.path.join(os.path.dirname(sys.executable), command),
                             '--ros-args', '--params-file', str(path), '-p', 'duration:=0.1'],
                            capture_output=True, text=True, timeout=TIMEOUT_S)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.splitlines()
    assert lines[0].startswith(f"{command}: error: parameter 'params file' = '{path}' is invalid")
    assert "line 4, column 5: key 'dt' given twice (first at line 3)" in lines[0]
    assert lines[1:] == [f'{command}: run "{command} --help" for the options']
