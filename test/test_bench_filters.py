"""
``quat_ref bench --filters``: the libraries' attitude filters beside the strapdown algorithms.

Each filter's row holds the error angles of its library called here directly on the exact
gyro and accelerometer (test_library_adapters.py's ``direct``: the library's own API, the
units and the force pairing written again there), computed here against the exact truth; bad
uses are refused before anything runs, with one line saying what to do.
"""

import json
import math

import numpy
import pytest
from quat_ref_node.cli import main
from test_library_adapters import campaign, direct, measured_run, PRECESSION, runs
import yaml

FILTERS = ('vqf', 'madgwick', 'gtsam')


def error_angles(truth, estimates):
    """
    Return the angle of conj(truth) * estimate per row, by atan2 (exact data: small angles).

    The product's vector part is w_t v_e - w_e v_t - v_t x v_e, its scalar w_t w_e + v_t . v_e.
    """
    estimates = estimates / numpy.linalg.norm(estimates, axis=1, keepdims=True)
    wt, vt, we, ve = truth[:, :1], truth[:, 1:], estimates[:, :1], estimates[:, 1:]
    vector = wt * ve - we * vt - numpy.cross(vt, ve)
    scalar = numpy.abs(numpy.sum(truth * estimates, axis=1))
    return 2.0 * numpy.arctan2(numpy.linalg.norm(vector, axis=1), scalar)


def params_file(tmp_path, **values):
    """Write config/precession.yaml's parameters with ``values`` over them; return its path."""
    with open(PRECESSION, encoding='utf-8') as stream:
        document = yaml.safe_load(stream)
    document['/**']['ros__parameters'].update(values)
    path = tmp_path / 'params.yaml'
    path.write_text(yaml.safe_dump(document))
    return str(path)


def bench(capsys, *arguments):
    """Run ``quat_ref bench ARGUMENTS``; return (status, stdout, stderr)."""
    status = main(['bench', *arguments])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_each_filters_row_is_its_librarys_direct_call_on_the_exact_imu(capsys):
    status, out, _ = bench(capsys, '--params', PRECESSION, '--duration', '2', '--algorithms',
                           'rotvec2', '--filters', ','.join(FILTERS), '--format', 'json')
    assert status == 0
    report = json.loads(out)
    assert [r['algorithm'] for r in report['results']] == ['rotvec2']
    records = {r['filter']: r for r in report['filters']}
    assert list(records) == list(FILTERS)
    for name in FILTERS:
        spec = runs(campaign([name], grade='none', duration=2.0))[0]
        setup, truth, dtheta, dv = measured_run(spec)
        angles = error_angles(truth, direct(name, setup, dtheta / setup['dt'],
                                            dv / setup['dt']))
        record = records[name]
        assert record['estimates'] == len(angles) == 200
        assert record['final_rad'] == pytest.approx(angles[-1], rel=1e-9, abs=1e-12)
        assert record['max_rad'] == pytest.approx(angles.max(), rel=1e-9)
        assert record['rms_rad'] == pytest.approx(math.sqrt(numpy.mean(angles ** 2)), rel=1e-9)


def test_the_table_adds_one_row_per_filter_and_the_best(capsys):
    status, out, _ = bench(capsys, '--params', PRECESSION, '--duration', '1', '--algorithms',
                           'rotvec1', '--filters', 'mahony,madgwick')
    assert status == 0
    lines = out.splitlines()
    start = lines.index('error angle, rad                 rms       max     final  tilt rms'
                        '   yaw rms   drift/s')
    rows = lines[start + 1:start + 3]
    assert [row.split()[0] for row in rows] == ['mahony', 'madgwick']
    rms = {row.split()[0]: float(row.split()[3]) for row in rows}
    best = min(rms, key=rms.get)
    assert lines[start + 3].startswith(f'smallest rms error of the filters: {best} (')


def test_without_filters_the_report_is_unchanged(capsys):
    arguments = ('--params', PRECESSION, '--duration', '1', '--algorithms', 'rotvec1')
    assert 'library filters' not in bench(capsys, *arguments)[1]
    assert 'filters' not in json.loads(bench(capsys, *arguments, '--format', 'json')[1])


@pytest.mark.parametrize('values, arguments, message', [
    ({}, ['--filters', 'kalman'], "--filters: parameter 'algorithms' = 'kalman' is invalid"),
    ({}, ['--filters', 'vqf', '--format', 'csv'], 'give --format json or table'),
    ({'gravity': 0.0}, ['--filters', 'vqf'], 'give the motion a gravity'),
    ({'timing.preset': 'usb_fifo'}, ['--filters', 'vqf'], 'leave out the timing.*'),
    ({}, ['--filters', 'vqf', '--strapdown', 'all'], 'leave it out with --strapdown'),
])
def test_bad_uses_are_one_line_before_anything_runs(capsys, tmp_path, values, arguments,
                                                    message):
    status, out, err = bench(capsys, '--params', params_file(tmp_path, **values), '--duration',
                             '1', *arguments)
    assert status == 2
    assert out == ''
    assert message in err
    assert len(err.strip().splitlines()) == 1
