"""``quat_ref increments``: output format, values against the core, options, errors."""

import io
import os
import subprocess
import sys

import numpy
import pytest
from quat_ref_node.cli import build_parser, main
from quat_ref_node.cli.common import Progress
from quat_ref_node.core import make_model, ParameterError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FIG5_6 = os.path.join(ROOT, 'config', 'paper_fig5_6.yaml')
HEADER = 'n,t,dtheta_x,dtheta_y,dtheta_z,qw,qx,qy,qz'
FORCE_HEADER = HEADER + ',f_x,f_y,f_z'
MODEL_ARGS = ['--k1', '0.031', '--k2', '-0.017', '--k3', '0.022', '--eta', '0.6', '--xi', '0.8']
MODEL = {'k1': 0.031, 'k2': -0.017, 'k3': 0.022, 'eta': 0.6, 'xi': 0.8}


def run(capsys, *argv: str):
    """
    Run ``quat_ref increments`` in-process; return (status, stdout, stderr).

    :param capsys: pytest's capture fixture.
    :param argv: the arguments after ``increments``.
    """
    status = main(['increments', *argv])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def parse_csv(text: str):
    """
    Return the header and the rows as (tick indices, float columns) of a CSV output.

    :param text: the CSV text.
    """
    lines = text.splitlines()
    rows = [line.split(',') for line in lines[1:]]
    ticks = [int(row[0]) for row in rows]
    values = numpy.array([[float(x) for x in row[1:]] for row in rows])
    return lines[0], ticks, values, rows


def expected_values(parameters: dict, first: int, count: int, dt_ns: int, gravity=None):
    """
    Return the core's t, increments, quaternions (and force) per tick, as one array.

    :param parameters: the three-frequency parameters.
    :param first: the first tick.
    :param count: the number of ticks.
    :param dt_ns: the tick length, ns.
    :param gravity: g, or None.
    """
    model = make_model('three_frequency', parameters)
    ticks = numpy.arange(first, first + count)
    parts = [(ticks * dt_ns / 1e9)[:, None], model.increments(first, count, dt_ns),
             model.quaternion_at_ticks(first, count, dt_ns)]
    if gravity is not None:
        parts.append(model.mean_specific_force(first, count, dt_ns, gravity))
    return numpy.hstack(parts)


def test_csv_header_rows_and_values_round_trip(capsys):
    """Header exact, n = N0 ... N0+M-1, every value repr-exact to the core's float64."""
    status, out, err = run(capsys, *MODEL_ARGS, '--dt', '0.01', '--count', '7', '--start', '5')
    assert status == 0 and err == ''
    header, ticks, values, rows = parse_csv(out)
    assert header == HEADER
    assert ticks == list(range(5, 12))
    expected = expected_values(MODEL, 5, 7, 10_000_000)
    numpy.testing.assert_array_equal(values, expected)
    assert [row[1:] for row in rows] == [[repr(x) for x in row] for row in expected.tolist()]


def test_gravity_adds_the_mean_specific_force(capsys):
    """With --gravity the rows gain f_x, f_y, f_z: the exact mean specific force."""
    status, out, _ = run(capsys, *MODEL_ARGS, '--dt', '0.1', '--count', '3', '--gravity',
                         '9.80665')
    header, ticks, values, _ = parse_csv(out)
    assert status == 0 and header == FORCE_HEADER and ticks == [1, 2, 3]
    numpy.testing.assert_array_equal(values, expected_values(MODEL, 1, 3, 100_000_000,
                                                             9.80665))


def test_rows_continue_across_block_boundaries(capsys):
    """More ticks than one block: indices continue and values equal one core evaluation."""
    count = 65_540
    status, out, _ = run(capsys, '--dt', '0.001', '--count', str(count))
    _, ticks, values, _ = parse_csv(out)
    assert status == 0 and ticks == list(range(1, count + 1))
    defaults = {'k1': 0.015, 'k2': 0.025, 'k3': 0.03, 'eta': 1.0, 'xi': 0.0}
    expected = expected_values(defaults, 1, count, 1_000_000)
    numpy.testing.assert_allclose(values, expected, rtol=0, atol=1e-15)


def test_params_file_and_command_line_overrides(capsys):
    """--params reads the paper's Fig. 5-6 case; --k1 and --dt override the file."""
    fig5_6 = {'k1': 0.048, 'k2': 0.012, 'k3': 0.012, 'eta': 1.0, 'xi': 0.0}
    _, out, _ = run(capsys, '--params', FIG5_6, '--count', '4')
    numpy.testing.assert_array_equal(parse_csv(out)[2],
                                     expected_values(fig5_6, 1, 4, 100_000_000))
    _, out, _ = run(capsys, '--params', FIG5_6, '--count', '4', '--k1', '0.05', '--dt', '0.02')
    numpy.testing.assert_array_equal(parse_csv(out)[2],
                                     expected_values({**fig5_6, 'k1': 0.05}, 1, 4, 20_000_000))


def test_params_file_entries_the_node_ignores_are_ignored_with_a_note(capsys, tmp_path):
    """A params file the node accepts is read: rclpy's own names silently, a typo with a note."""
    path = tmp_path / 'stack.yaml'
    path.write_text('/**:\n  ros__parameters:\n    use_sim_time: true\n    dt: 0.1\n'
                    '    qos_overrides:\n      /clock:\n        subscription:\n'
                    '          depth: 1\n'
                    'virtual_gyro:\n  ros__parameters:\n    k1: 0.05\n    alpha: 0.1\n'
                    '    dtt: 0.2\n', encoding='utf-8')
    status, out, err = run(capsys, '--params', str(path), '--count', '2')
    assert status == 0
    defaults = {'k1': 0.05, 'k2': 0.025, 'k3': 0.03, 'eta': 1.0, 'xi': 0.0}
    numpy.testing.assert_array_equal(parse_csv(out)[2],
                                     expected_values(defaults, 1, 2, 100_000_000))
    assert ('quat_ref: note: ignoring alpha (a parameter of model coning, not of '
            'three_frequency); dtt (not a parameter of virtual_gyro; did you mean dt?)') in err
    assert 'use_sim_time' not in err and 'qos_overrides' not in err


def test_a_params_file_without_a_section_for_the_node_is_read_with_a_note(capsys, tmp_path):
    """As the node does: nothing applies, defaults are used, and the note says why."""
    path = tmp_path / 'other.yaml'
    path.write_text('madgwick:\n  ros__parameters:\n    gain: 0.1\n', encoding='utf-8')
    status, out, err = run(capsys, '--params', str(path), '--dt', '0.1', '--count', '1')
    assert status == 0 and out.count('\n') == 2
    assert f"{path} has no section for node 'virtual_gyro' (its sections: madgwick)" in err


def test_dt_defaults_to_the_parameter_table_as_in_the_other_subcommands(capsys):
    """Without --dt (and no dt in a params file) the tick is 0.01 s, the node's default."""
    status, out, err = run(capsys, *MODEL_ARGS, '--count', '3')
    assert status == 0 and err == ''
    header, ticks, values, _ = parse_csv(out)
    assert header == HEADER and ticks == [1, 2, 3]
    numpy.testing.assert_array_equal(values, expected_values(MODEL, 1, 3, 10_000_000))
    assert out == run(capsys, *MODEL_ARGS, '--dt', '0.01', '--count', '3')[1]


def write_params(path, gravity=None):
    """
    Write a params file of MODEL at dt = 0.05 s, with ``gravity`` if given; return its path.

    :param path: the file to write.
    :param gravity: the file's gravity, or None to leave it out.
    """
    lines = ['/**:', '  ros__parameters:', '    dt: 0.05']
    lines += [f'    {name}: {value!r}' for name, value in MODEL.items()]
    if gravity is not None:
        lines.append(f'    gravity: {gravity!r}')
    path.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    return str(path)


def test_a_params_file_gravity_adds_the_force_as_gravity_does(capsys, tmp_path):
    """A params file's gravity gives the f columns; --gravity overrides it; no gravity, none."""
    with_gravity = write_params(tmp_path / 'g.yaml', gravity=3.5)
    status, out, _ = run(capsys, '--params', with_gravity, '--count', '4')
    header, _, values, _ = parse_csv(out)
    assert status == 0 and header == FORCE_HEADER
    numpy.testing.assert_array_equal(values, expected_values(MODEL, 1, 4, 50_000_000, 3.5))
    # The mean of a slowly turning vector of length g is a hair shorter than g.
    norms = numpy.linalg.norm(values[:, 8:], axis=1)
    assert numpy.all((norms <= 3.5) & (norms > 3.5 * (1 - 1e-5)))
    _, out, _ = run(capsys, '--params', with_gravity, '--count', '4', '--gravity', '9.8')
    header, _, values, _ = parse_csv(out)
    assert header == FORCE_HEADER
    numpy.testing.assert_array_equal(values, expected_values(MODEL, 1, 4, 50_000_000, 9.8))
    _, out, _ = run(capsys, '--params', write_params(tmp_path / 'none.yaml'), '--count', '4')
    assert parse_csv(out)[0] == HEADER


def test_increments_and_bag_read_the_same_force_from_a_params_file(capsys, tmp_path):
    """quat_ref bag's linear_acceleration equals increments' f columns for one params file."""
    from pathlib import Path
    from rosbags.highlevel import AnyReader

    params = write_params(tmp_path / 'g.yaml', gravity=3.5)
    bag = str(tmp_path / 'bag')
    assert main(['bag', '--params', params, '--duration', '0.25', '--out', bag]) == 0
    with AnyReader([Path(bag)]) as reader:
        connections = [c for c in reader.connections if c.topic == '/imu/data_raw']
        messages = [reader.deserialize(data, c.msgtype)
                    for c, _, data in reader.messages(connections=connections)]
    forces = [[m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z]
              for m in messages]
    capsys.readouterr()
    _, out, _ = run(capsys, '--params', params, '--count', '5')
    assert len(forces) == 5
    numpy.testing.assert_array_equal(parse_csv(out)[2][:, 8:], forces)


def test_npy_has_the_same_fields_and_values(capsys, tmp_path):
    """--format npy writes a structured array with the CSV's fields and the same values."""
    path = str(tmp_path / 'ticks.npy')
    arguments = [*MODEL_ARGS, '--dt', '0.05', '--count', '9', '--start', '3', '--gravity', '9.8']
    status, out, _ = run(capsys, *arguments, '--format', 'npy', '--out', path)
    assert status == 0 and out == ''
    records = numpy.load(path)
    assert list(records.dtype.names) == FORCE_HEADER.split(',')
    assert records.dtype['n'] == numpy.int64 and records.shape == (9,)
    _, csv_out, _ = run(capsys, *arguments)
    _, ticks, values, _ = parse_csv(csv_out)
    assert records['n'].tolist() == ticks
    numpy.testing.assert_array_equal(
        numpy.stack([records[name] for name in FORCE_HEADER.split(',')[1:]], axis=1), values)
    assert os.listdir(tmp_path) == ['ticks.npy']


def test_out_writes_the_same_csv_and_leaves_no_temporary_file(capsys, tmp_path):
    """--out PATH holds exactly what stdout would show."""
    path = tmp_path / 'ticks.csv'
    arguments = [*MODEL_ARGS, '--dt', '0.1', '--count', '5']
    assert run(capsys, *arguments, '--out', str(path))[:2] == (0, '')
    assert path.read_text(encoding='utf-8') == run(capsys, *arguments)[1]
    assert os.listdir(tmp_path) == ['ticks.csv']


@pytest.mark.parametrize('file_format', ['csv', 'npy'])
def test_failure_while_writing_leaves_no_file(capsys, tmp_path, monkeypatch, file_format):
    """An error after the first block leaves no output, no temporary file: nothing replaced."""
    import quat_ref_node.cli.increments as increments
    real_blocks = increments.ImuStream.blocks

    def failing_blocks(*args, **kwargs):
        blocks = real_blocks(*args, **kwargs)
        yield next(blocks)
        raise ParameterError('test', 1, 'a failure in the second block')

    monkeypatch.setattr(increments.ImuStream, 'blocks', failing_blocks)
    status, _, err = run(capsys, '--dt', '0.1', '--count', '5', '--format', file_format,
                         '--out', str(tmp_path / 'new.out'))
    assert status == 2 and 'second block' in err
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize('arguments, phrase', [
    (['--dt', '0', '--count', '3'], "'dt' = 0.0"),
    (['--dt', '-0.1', '--count', '3'], "'dt' = -0.1"),
    (['--dt', 'nan', '--count', '3'], "'dt' = nan"),
    (['--dt', '0.1', '--count', '0'], "'count' = 0"),
    (['--dt', '0.1', '--count', '3', '--start', '0'], "'start' = 0"),
    (['--dt', '10', '--count', '1000', '--start', '461168000'], "'last tick' = 461168999"),
    (['--dt', '0.1', '--count', '3', '--gravity', '-1'], "'gravity' = -1.0"),
    (['--dt', '0.1', '--count', '3', '--eta', '0.5'], "'eta, xi' = (0.5, 0.0)"),
    (['--dt', '0.1', '--count', '3', '--k1', 'inf'], "'k1' = inf"),
    (['--dt', '0.1', '--count', '3', '--params', '/no/such.yaml'], "'params file'"),
    (['--dt', '0.1', '--count', '3', '--format', 'npy'], '--out'),
    (['--dt', '0.1', '--count', '3', '--out', '/no/such/folder/x.csv'], '/no/such/folder'),
])
def test_errors_exit_2_naming_the_parameter(capsys, arguments, phrase):
    """Bad values exit with status 2, a one-line message naming them, and no output."""
    status, out, err = run(capsys, *arguments)
    assert status == 2 and out == ''
    assert err.startswith('quat_ref increments: error: ') and phrase in err
    assert err.count('\n') == 1


def test_duration_shorter_than_a_tick_in_params_file_is_refused(capsys, tmp_path):
    """A params file with a duration below one tick is refused by name."""
    path = tmp_path / 'short.yaml'
    path.write_text('/**:\n  ros__parameters:\n    dt: 0.1\n    duration: 0.01\n',
                    encoding='utf-8')
    status, _, err = run(capsys, '--params', str(path), '--count', '2')
    assert status == 2 and "'duration' = 0.01" in err


@pytest.mark.parametrize('arguments, phrase', [
    (['--dt', '0.1', '--count', 'many'], '--count'),
    (['--dt', '0.1'], '--count'),
    (['--dt', 'fast', '--count', '2'], '--dt'),
    (['--dt', '0.1', '--count', '2', '--format', 'xml'], '--format'),
    (['--dt', '0.1', '--count', '2', '--model', 'spinning_top'], '--model'),
])
def test_malformed_arguments_exit_2_naming_the_option(capsys, arguments, phrase):
    """The parser refuses malformed options with status 2, naming the option in one line."""
    with pytest.raises(SystemExit) as stop:
        main(['increments', *arguments])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith('quat_ref increments: error: ') and phrase in err.splitlines()[0]


def test_an_unknown_option_before_the_command_is_quat_ref_s_own(capsys):
    """Before the command the option is quat_ref's own, so quat_ref's parser reports it."""
    with pytest.raises(SystemExit) as stop:
        main(['--k4', 'increments', '--count', '1'])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith('quat_ref: error: unrecognized arguments: --k4')


def increments_parser():
    """Return the argparse parser of the increments subcommand."""
    parser = build_parser()
    subparsers = next(a for a in parser._actions if a.dest == 'command')
    return subparsers.choices['increments']


def test_help_lists_every_option_with_units(capsys):
    """--help shows every option with help text; rates in rad/s, dt in s, g in m/s^2."""
    with pytest.raises(SystemExit) as stop:
        main(['increments', '--help'])
    assert stop.value.code == 0
    text = ' '.join(capsys.readouterr().out.split())
    for action in increments_parser()._actions:
        for option in action.option_strings:
            assert option in text
        assert action.help
    options = {o: a.help for a in increments_parser()._actions for o in a.option_strings}
    for name in ('--k1', '--k2', '--k3'):
        assert 'rad/s' in options[name]
    assert ', s,' in options['--dt'] and 'm/s^2' in options['--gravity']
    assert 'ticks' in options['--count'] and 'tick index' in options['--start']
    assert 'csv' in options['--format'] and 'npy' in options['--format']


def test_installed_console_script_gives_the_same_output(capsys):
    """The installed quat_ref script prints what the in-process run prints."""
    script = os.path.join(os.path.dirname(sys.executable), 'quat_ref')
    arguments = ['increments', *MODEL_ARGS, '--dt', '0.1', '--count', '3', '--gravity', '9.8']
    result = subprocess.run([script, *arguments], capture_output=True, text=True, timeout=120,
                            check=False)
    assert result.returncode == 0, result.stderr
    assert result.stdout == run(capsys, *arguments[1:])[1]
    assert result.stdout.splitlines()[0] == FORCE_HEADER


def test_progress_writes_to_the_current_stderr(monkeypatch):
    """Progress looks sys.stderr up when it starts, not when the module was imported."""
    replacement = io.StringIO()
    monkeypatch.setattr(sys, 'stderr', replacement)
    progress = Progress(10, 'test')
    assert progress.stream is replacement and not progress.enabled
