"""
One rule for existing outputs: every command refuses an existing path and writes nothing.

The rule is :class:`quat_ref_node.cli.common.NewOutput`, the type of every output option; the
test finds the output options of every subcommand by their names, so a new
command (or a new option) that writes a file without the rule fails here.
"""

import os

import pytest
from quat_ref_node.cli import build_parser, main
from quat_ref_node.cli.common import NewOutput
from test_cli_messages import REQUIRED

#: First words of an option's name that make it an output (--out, --out-dir, --report,
#: --plot-file, --save ...); --front-end-gyro-output is a choice, not a path.
OUTPUT_WORDS = ('out', 'output', 'report', 'plot', 'save', 'write', 'dump')
#: Output options exempt from the rule, and why (docs/bags.md says so too).
EXEMPT = {('montecarlo', '--out'): 'a results folder the campaign resumes by design'}


def subcommand_parsers() -> dict:
    """Return every subcommand's parser, by name."""
    return dict(build_parser()._subparsers._group_actions[0].choices)


def output_options() -> list:
    """Return (command, option) for every output option of every subcommand."""
    found = []
    for command, parser in sorted(subcommand_parsers().items()):
        for action in parser._actions:
            names = [name for name in action.option_strings if name.startswith('--')]
            if names and (names[0][2:].split('-')[0] in OUTPUT_WORDS
                          or isinstance(action.type, NewOutput)):
                found.append((command, names[0], action))
    return found


def test_every_output_option_follows_the_rule():
    """Each output option of each subcommand has the NewOutput type, or a stated exemption."""
    options = output_options()
    assert {(command, option) for command, option, _ in options} >= {
        ('allan', '--plot'), ('allan', '--report'), ('bag', '--out'), ('bench', '--plot'),
        ('evaluate', '--plot'), ('evaluate', '--report'), ('increments', '--out'),
        ('montecarlo', '--plot'), ('plot', '--out'), ('timing', '--plot')}
    for command, option, action in options:
        if (command, option) in EXEMPT:
            assert not isinstance(action.type, NewOutput)
            continue
        assert isinstance(action.type, NewOutput), f'quat_ref {command} {option}'
        assert action.type.option == option


def arguments(command: str, option: str, path: str) -> list:
    """
    Return the command line of ``command`` with ``option`` set to ``path``.

    :param command: the subcommand.
    :param option: the output option under test.
    :param path: its value.
    """
    required = list(REQUIRED[command])
    if option in required:  # a required output: give it the path under test instead
        index = required.index(option)
        del required[index:index + 2]
    return [command, *required, option, path]


@pytest.mark.parametrize('command, option', [
    (command, option) for command, option, _ in output_options()
    if (command, option) not in EXEMPT])
@pytest.mark.parametrize('kind', ['file', 'folder', 'dangling link'])
def test_an_existing_output_is_refused_naming_it_and_left_alone(capsys, tmp_path, command,
                                                                option, kind):
    """Exit 2 before anything runs: the message names the path and the way on."""
    path = tmp_path / 'existing'
    if kind == 'file':
        path.write_bytes(b'kept')
    elif kind == 'folder':
        path.mkdir()
    else:
        os.symlink(tmp_path / 'nowhere', path)
    with pytest.raises(SystemExit) as stop:
        main(arguments(command, option, str(path)))
    assert stop.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ''
    assert captured.err.splitlines()[0] == (
        f"quat_ref {command}: error: argument {option}: '{path}' exists already; quat_ref "
        f'never overwrites: choose another {option} or delete it')
    assert os.listdir(tmp_path) == ['existing']
    if kind == 'file':
        assert path.read_bytes() == b'kept'


def test_a_new_output_path_is_taken_as_given(tmp_path):
    """The rule only refuses: a path that does not exist comes back unchanged."""
    path = str(tmp_path / 'new.json')
    assert NewOutput('--report')(path) == path
    assert not os.path.lexists(path)
