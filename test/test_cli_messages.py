"""
Error messages are one line: argparse's, YAML's, and any quoting a long value.

Every command's argparse error is ``PROG: error: WHAT`` and a pointer to ``PROG --help``, not
the usage (54 lines for quat_ref increments); a value quoted in a message is cut with its
length.
"""

import ast
import glob
import json
import os
import subprocess
import sys

import pytest
from quat_ref_node.cli import build_parser, main
from quat_ref_node.core.errors import MAX_QUOTED_CHARS, ParameterError, quoted

#: Each subcommand's required arguments, so that only the option under test is wrong.
REQUIRED = {'allan': ['run_bag'], 'bag': ['--out', 'bag'], 'bench': [],
            'export': ['--format', 'kalibr'],
            'estimate': ['bag', '--estimator', 'vqf', '--out', 'new_bag'],
            'evaluate': ['bag', '--estimate', '/pose'], 'increments': ['--count', '1'],
            'leaderboard': ['campaign.yaml'], 'montecarlo': ['campaign.yaml'],
            'plot': ['--figure', 'quasi', '--out', 'f.png'], 'timing': ['bag']}
NODE_COMMANDS = ('virtual_gyro', 'truth_monitor')
PACKAGE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                       'quat_ref_node')
TIMEOUT_S = 120.0


def usage_error(capsys, argv) -> list:
    """
    Run quat_ref with ``argv``, expect argparse's exit 2; return the lines on stderr.

    :param capsys: pytest's capture fixture.
    :param argv: the arguments after ``quat_ref``.
    """
    with pytest.raises(SystemExit) as stop:
        main(list(argv))
    assert stop.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ''
    return captured.err.splitlines()


def pointer(prog: str) -> str:
    """
    Return the line after an argparse error: where to read the options.

    :param prog: the command, e.g. ``quat_ref increments``.
    """
    return f'{prog}: run "{prog} --help" for the options'


def test_required_names_every_subcommand():
    """REQUIRED covers every subcommand, so the tests below cover a new one too."""
    assert sorted(REQUIRED) == sorted(build_parser()._subparsers._group_actions[0].choices)


@pytest.mark.parametrize('command', sorted(REQUIRED))
def test_an_unknown_option_is_one_line_and_the_help_pointer(capsys, command):
    """quat_ref COMMAND --k4 1: the subcommand's name, the option, and no usage."""
    lines = usage_error(capsys, [command, *REQUIRED[command], '--k4', '1'])
    assert lines == [f'quat_ref {command}: error: unrecognized arguments: --k4 1',
                     pointer(f'quat_ref {command}')]


@pytest.mark.parametrize('arguments, message', [
    (['--dt', '0.1'], 'the following arguments are required: --count'),
    (['--count', 'many'], "argument --count: invalid int value: 'many'"),
    (['--count', '1', '--format', 'xml'],
     "argument --format: invalid choice: 'xml' (choose from 'csv', 'npy')"),
])
def test_a_malformed_option_is_one_line_and_the_help_pointer(capsys, arguments, message):
    """A missing, mistyped or unknown value: what argparse says, in one line."""
    lines = usage_error(capsys, ['increments', *arguments])
    assert lines == [f'quat_ref increments: error: {message}', pointer('quat_ref increments')]


@pytest.mark.parametrize('argv, message', [
    ([], 'the following arguments are required: COMMAND'),
    (['--k4', 'increments', '--count', '1'], 'unrecognized arguments: --k4'),
])
def test_the_top_level_errors_are_one_line_too(capsys, argv, message):
    """Before the command, quat_ref's own parser: the same shape."""
    assert usage_error(capsys, argv) == [f'quat_ref: error: {message}', pointer('quat_ref')]


def test_a_long_value_in_an_argparse_error_is_cut(capsys):
    """A 1000-character value: its start, an ellipsis and its length."""
    value = 'x' * 1000
    lines = usage_error(capsys, ['increments', '--count', '1', '--k1', value])
    assert lines[0] == ('quat_ref increments: error: argument --k1: invalid float value: '
                        f"'{value[:MAX_QUOTED_CHARS - 1]}... (1002 characters)")
    assert len(lines) == 2
    lines = usage_error(capsys, ['increments', '--count', '1', 'y' * 500])
    assert lines[0].endswith(f"{'y' * MAX_QUOTED_CHARS}... (500 characters)")


@pytest.mark.parametrize('command', NODE_COMMANDS)
def test_the_nodes_commands_errors_are_one_line_too(command):
    """virtual_gyro --bogus, truth_monitor --bogus: the same two lines, exit status 2."""
    result = subprocess.run([os.path.join(os.path.dirname(sys.executable), command), '--bogus'],
                            capture_output=True, text=True, timeout=TIMEOUT_S)
    assert result.returncode == 2
    assert result.stderr.splitlines() == [f'{command}: error: unrecognized arguments: --bogus',
                                          pointer(command)]


def test_quoted_cuts_a_long_value_and_gives_its_length():
    """Short values whole; a long one cut after MAX_QUOTED_CHARS characters."""
    assert quoted('abc') == "'abc'" and quoted([1.0, 2.0]) == '[1.0, 2.0]'
    long_list = [1.0] * 10_000
    text = quoted(long_list)
    assert text == f'{repr(long_list)[:MAX_QUOTED_CHARS]}... ({len(repr(long_list))} characters)'


def test_every_raised_message_quotes_through_the_helper():
    """No raise builds its message with repr or !r: each quoted value is cut by quoted()."""
    found = []
    for path in sorted(glob.glob(os.path.join(PACKAGE, '**', '*.py'), recursive=True)):
        with open(path, encoding='utf-8') as stream:
            tree = ast.parse(stream.read())
        for node in ast.walk(tree):
            if not isinstance(node, ast.Raise) or node.exc is None:
                continue
            for part in ast.walk(node.exc):
                if (isinstance(part, ast.FormattedValue) and part.conversion == ord('r')) or (
                        isinstance(part, ast.Call) and isinstance(part.func, ast.Name)
                        and part.func.id == 'repr'):
                    found.append(f'{os.path.relpath(path, PACKAGE)}:{part.lineno}: '
                                 f'{ast.unparse(part)}')
    assert not found, 'quote with quoted(value), not repr:\n' + '\n'.join(found)


def test_a_10000_term_parameter_gives_a_short_line(tmp_path, capsys):
    """translation.terms of 10,000 numbers: a line of a few hundred characters, not 50 kB."""
    path = tmp_path / 'terms.yaml'
    path.write_text('/**:\n  ros__parameters:\n    translation: harmonics\n'
                    '    translation.terms: [' + ', '.join(['1.0'] * 10_000) + ']\n')
    status = main(['increments', '--params', str(path), '--count', '1'])
    err = capsys.readouterr().err
    assert status == 2 and len(err.splitlines()) == 1
    assert len(err) < 2 * MAX_QUOTED_CHARS + 200
    assert "parameter 'translation.terms' = [1.0, 1.0" in err and '(50000 characters)' in err
    with pytest.raises(ParameterError) as error:
        raise ParameterError('x', 'y' * 100_000, 'short')
    assert len(str(error.value)) < 2 * MAX_QUOTED_CHARS


@pytest.mark.parametrize('text', [
    '/**:\n  ros__parameters:\n    k1: [0.1\n',
    '/**:\n  ros__parameters:\n    k1: 0.1\n   dt: 1\n',
    '/**:\n  ros__parameters:\n    k1: 0.1\n    k1: 0.2\n',
])
def test_a_malformed_params_file_is_one_line(tmp_path, capsys, text):
    """Not the parser's 5 to 7 lines of context: the file, the line and column, what to do."""
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    status = main(['increments', '--params', str(path), '--count', '1'])
    err = capsys.readouterr().err
    assert status == 2 and len(err.splitlines()) == 1
    assert err.startswith(f"quat_ref increments: error: parameter 'params file' = '{path}' "
                          'is invalid; expected valid YAML (line ')
    assert err.rstrip().endswith('fix the file there')


def test_plots_and_reports_name_a_bag_by_its_name_not_its_path(tmp_path, capsys, monkeypatch):
    """quat_ref allan on /tmp/.../deep/run_bag: its table, report and plot say run_bag."""
    import quat_ref_node.formats.figures as figures

    bag = tmp_path / 'deep' / 'run_bag'
    bag.parent.mkdir()
    assert main(['bag', '--params', os.path.join(os.path.dirname(PACKAGE), 'config',
                                                 'tactical_imu.yaml'),
                 '--duration', '2', '--out', str(bag)]) == 0
    titles = []
    monkeypatch.setattr(figures, 'draw_allan', lambda curves, title, *rest: titles.append(title))
    monkeypatch.setattr(figures, 'save_png', lambda figure, path: None)
    report = tmp_path / 'report.json'
    capsys.readouterr()
    assert main(['allan', str(bag), '--report', str(report), '--plot', 'unused.png']) == 0
    out = capsys.readouterr().out
    source = json.loads(report.read_text())['source']
    assert source.startswith('bag run_bag: ') and titles == [source]
    assert str(tmp_path) not in out.replace(str(report), '')


def test_a_campaign_plot_is_titled_with_the_file_name(tmp_path, capsys, monkeypatch):
    """quat_ref montecarlo /tmp/.../deep/small.yaml --plot: the title names small.yaml."""
    import quat_ref_node.formats.figures as figures

    campaign = tmp_path / 'deep' / 'small.yaml'
    campaign.parent.mkdir()
    campaign.write_text('motions:\n  - {model: coning, alpha: 0.1, omega: 1.0, dt: 0.01}\n'
                        'errors: [tactical]\nseeds: [1]\ndurations: [0.5]\n'
                        'estimators: [rotvec2]\n')
    titles = []
    monkeypatch.setattr(figures, 'draw_bands', lambda summary, title: titles.append(title))
    monkeypatch.setattr(figures, 'save_png', lambda figure, path: None)
    assert main(['montecarlo', str(campaign), '--engine', 'processes', '--workers', '1',
                 '--format', 'csv', '--out', str(tmp_path / 'results'),
                 '--plot', 'unused.png']) == 0
    assert titles == ['quat_ref montecarlo small.yaml']
