"""
Tests of ``quat_ref bench`` and ``quat_ref plot``.

Outputs parse, figures are valid PNG images, and the data behind the paper's figures has the
properties the paper states (docs/model.md §10).
"""

import csv
import io
import json
import math
import os

import matplotlib.image
import numpy
import pytest
from quat_ref_node.cli import main
from quat_ref_node.cli.bench import FIELDS
from quat_ref_node.cli.plot import quasi_data, trajectory_data
from quat_ref_node.core.estimators.attitude import ALGORITHMS
from quat_ref_node.parameters import read_params_file, resolve

CONFIG = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config')
PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'


def _paper_case(figures: str):
    """Return the model, timebase and tick count of a paper preset, e.g. ``'5_6'``."""
    config = resolve(read_params_file(os.path.join(CONFIG, f'paper_fig{figures}.yaml')).values)
    return config.model, config.timebase(0), config.duration_ticks


def _bench(capsys, *arguments: str):
    status = main(['bench', '--model', 'coning', '--alpha', '0.01', '--omega', '20',
                   '--dt', '0.001', '--duration', '0.5', *arguments])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def _check_png(path: str, width: int, height: int) -> None:
    with open(path, 'rb') as stream:
        assert stream.read(8) == PNG_SIGNATURE
    assert 10_000 < os.path.getsize(path) < 2_000_000
    image = matplotlib.image.imread(path)
    assert image.shape[:2] == (height, width)
    assert numpy.std(image[..., :3]) > 0.05  # something is drawn


def test_bench_json_and_csv_parse_and_agree(capsys):
    """The JSON (strict) and csv carry the same full-precision numbers, a record per algorithm."""
    status, out, _ = _bench(capsys, '--format', 'json')
    assert status == 0
    document = json.loads(out, parse_constant=lambda name: pytest.fail(f'{name} in JSON'))
    assert document['model'] == 'coning' and document['ticks'] == 500
    records = document['results']
    assert [r['algorithm'] for r in records] == list(ALGORITHMS)
    for record in records:
        assert set(FIELDS) <= set(record)
        assert record['updates'] == 500 // ALGORITHMS[record['algorithm']].samples
        assert record['error_order'] == ALGORITHMS[record['algorithm']].error_order
        assert record['max_angle'] >= record['final_angle'] > 0.0
    status, out, _ = _bench(capsys, '--format', 'csv')
    assert status == 0
    rows = list(csv.DictReader(io.StringIO(out)))
    assert list(rows[0]) == FIELDS
    for row, record in zip(rows, records):
        assert row['algorithm'] == record['algorithm']
        for name in FIELDS[1:]:
            assert float(row[name]) == record[name]


def test_bench_table_lists_every_algorithm_per_axis(capsys):
    """The table has the three sections, a row per algorithm, four numbers each, and the best."""
    status, out, _ = _bench(capsys, '--algorithms', 'rotvec1,rotvec2,taylor2,euler_rate')
    assert status == 0
    lines = out.splitlines()
    assert lines[0].startswith('quat_ref bench: coning (alpha = 0.01, omega = 20)')
    for title in ('max |error|, rad', 'final error, rad', 'drift, rad/s'):
        start = next(i for i, line in enumerate(lines) if line.startswith(title))
        assert lines[start].split()[-4:] in (['x', 'y', 'z', 'angle'],
                                             ['x', 'y', 'z', '|drift|'])
        rows = lines[start + 1:start + 5]
        assert [row.split()[0] for row in rows] == ['rotvec1', 'rotvec2', 'taylor2',
                                                    'euler_rate']
        for row in rows:
            assert row.split()[1].startswith('(T=')
            assert len([float(v) for v in row.split()[-4:]]) == 4
    assert 'smallest final error: rotvec2' in out
    assert 'taylor2' in next(line for line in lines if line.startswith('norm error'))


def test_bench_reproduces_the_textbook_two_sample_drift(capsys):
    """End to end: rotvec2's drift under coning is alpha^2 Omega (Omega T)^4 / 960 within 2 %."""
    alpha, omega, dt = 1e-4, 150.0, 0.001
    status = main(['bench', '--model', 'coning', '--alpha', repr(alpha), '--omega',
                   repr(omega), '--dt', repr(dt), '--duration', '8', '--algorithms',
                   'rotvec1,rotvec2', '--format', 'json'])
    assert status == 0
    records = {r['algorithm']: r for r in json.loads(capsys.readouterr().out)['results']}
    for name, samples, k, p in (('rotvec1', 1, 1 / 12, 2), ('rotvec2', 2, 1 / 960, 4)):
        expected = k * alpha ** 2 * omega * (omega * samples * dt) ** p
        assert -records[name]['drift_x'] == pytest.approx(expected, rel=0.02)


def test_bench_plot_is_a_valid_png(capsys, tmp_path):
    """--plot writes a PNG image of the error curves."""
    path = str(tmp_path / 'errors.png')
    status, _, err = _bench(capsys, '--algorithms', 'rotvec1,rotvec3,rk4_rate', '--plot', path)
    assert status == 0 and 'wrote' in err
    _check_png(path, 1000, 600)


@pytest.mark.parametrize('arguments, expected', [
    (['--algorithms', 'rotvec2,rotvec9'], "'rotvec9' is invalid; expected all, or a "
     'comma-separated list of: ' + ', '.join(ALGORITHMS)),
    (['--duration', '0.003', '--algorithms', 'rotvec5'], 'rotvec5 needs at least two updates'),
    (['--duration', '0'], 'give the time span with --duration S > 0'),
])
def test_bench_errors_say_what_to_do(capsys, arguments, expected):
    """Unknown algorithms are refused with the allowed list; too short a run says how long."""
    status, out, err = _bench(capsys, *arguments)
    assert status == 2 and out == ''
    assert expected in err


def test_fig5_6_and_7_8_have_lambda1_equal_lambda2():
    """k2 = k3 with eta = 1: lambda1(t) = lambda2(t) on the whole trajectory (Fig. 5-8)."""
    for figures in ('5_6', '7_8'):
        model, timebase, ticks = _paper_case(figures)
        times, quaternions = trajectory_data(model, timebase, ticks)
        assert len(times) == ticks + 1 == 20001 and times[-1] == pytest.approx(2000.0)
        numpy.testing.assert_allclose(quaternions[:, 1], quaternions[:, 2], rtol=0,
                                      atol=1e-15)
        assert numpy.ptp(quaternions[:, 1]) > 0.5


def _distinct_components(quaternions) -> bool:
    """Return True when no two of lambda1..lambda3 coincide up to sign (all six curves differ)."""
    for i in (1, 2, 3):
        for j in range(i + 1, 4):
            same = numpy.max(numpy.abs(quaternions[:, i] - quaternions[:, j]))
            opposite = numpy.max(numpy.abs(quaternions[:, i] + quaternions[:, j]))
            if min(same, opposite) < 0.1:
                return False
    return True


def test_fig3_4_trajectories_all_differ():
    """Fig. 3-4: all six trajectories differ; the detector does see Fig. 5-6's coincidence."""
    _, quaternions = trajectory_data(*_paper_case('3_4'))
    assert _distinct_components(quaternions)
    _, quaternions = trajectory_data(*_paper_case('5_6'))
    assert not _distinct_components(quaternions)


def test_fig1_2_quasi_coordinates_are_periodic():
    """
    Fig. 1-2: the increments repeat with the period of the frequency lattice.

    k = (0.015, 0.025, 0.005): every rate frequency (k1 +- 2 k2 +- 2 k3, 2 k2 +- 2 k3, ...) is
    a multiple of 0.005 rad/s, so theta*(t + 2 pi / 0.005) = theta*(t). The period is not a
    whole number of ticks: the shifted values are interpolated linearly between ticks
    (error below 1e-7 rad at this dt); a wrong period misses by 1e-3 rad.
    """
    model, timebase, ticks = _paper_case('1_2')
    times, increments = quasi_data(model, timebase, ticks)
    assert len(times) == ticks
    lattice = 0.005
    for k in model.parameters().values():
        assert abs(k / lattice - round(k / lattice)) < 1e-9 or k in (0.0, 1.0)

    def mismatch(period):
        inside = times + period <= times[-1]
        shifted = numpy.stack([numpy.interp(times[inside] + period, times, increments[:, a])
                               for a in range(3)], axis=1)
        return numpy.max(numpy.abs(shifted - increments[inside]))

    assert mismatch(2 * math.pi / lattice) < 1e-7
    assert mismatch(2 * math.pi / lattice * 1.01) > 1e-4
    assert numpy.ptp(increments[:, 0]) > 5e-3
    # lambda2(lambda1) is not the bisector here (it is in Fig. 5-8).
    _, quaternions = trajectory_data(model, timebase, ticks)
    assert numpy.max(numpy.abs(quaternions[:, 1] - quaternions[:, 2])) > 0.1


@pytest.mark.parametrize('figure, width, height', [('quasi', 900, 700),
                                                   ('trajectories', 1200, 800)])
def test_plot_writes_valid_png(capsys, tmp_path, figure, width, height):
    """Both figures of a paper preset are written as PNG images of the stated size."""
    path = str(tmp_path / f'{figure}.png')
    status = main(['plot', '--params', os.path.join(CONFIG, 'paper_fig5_6.yaml'), '--figure',
                   figure, '--out', path, '--duration', '500'])
    assert status == 0
    assert f'wrote {path}: {figure}, 5000 ticks' in capsys.readouterr().out
    _check_png(path, width, height)


def test_plot_without_duration_says_what_to_do(capsys, tmp_path):
    """No duration anywhere: the error names --duration and a preset."""
    status = main(['plot', '--model', 'coning', '--figure', 'quasi', '--out',
                   str(tmp_path / 'x.png')])
    assert status == 2
    assert 'give the time span with --duration S > 0' in capsys.readouterr().err
    assert not os.listdir(tmp_path)


def test_plot_refuses_more_ticks_than_a_figure_can_show(capsys, tmp_path):
    """A hundred million ticks: refused, naming the duration, dt, the limit and what to do."""
    path = str(tmp_path / 'x.png')
    status = main(['plot', '--dt', '0.001', '--duration', '1e5', '--figure', 'quasi', '--out',
                   path])
    err = capsys.readouterr().err
    assert status == 2
    assert err == ('quat_ref plot: error: duration 100000 s at dt = 0.001 s is 100,000,000 '
                   'ticks; quat_ref plot computes at most 10,000,000 (its curves show 200,000 '
                   'of them): shorten --duration to at most 10000 s, or raise --dt to about '
                   '0.01 s\n')
    assert not os.listdir(tmp_path)


def test_plot_tick_limit_is_inclusive(capsys, tmp_path, monkeypatch):
    """Exactly the limit is drawn; one tick more is refused."""
    from quat_ref_node.cli import plot
    monkeypatch.setattr(plot, 'MAX_TICKS', 1000)
    path = str(tmp_path / 'x.png')
    assert main(['plot', '--dt', '0.01', '--duration', '10', '--figure', 'quasi', '--out',
                 path]) == 0
    assert main(['plot', '--dt', '0.01', '--duration', '10.01', '--figure', 'trajectories',
                 '--out', str(tmp_path / 'y.png')]) == 2
    assert 'is 1,001 ticks' in capsys.readouterr().err
    assert os.listdir(tmp_path) == ['x.png']
