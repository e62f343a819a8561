"""
``quat_ref bench`` with a sensor timing: the algorithms read the messages as delivered.

Each message's exact mean rate times its stamp interval, scored at the stamps. Two closed
forms: a clock of frequency error ``e`` stamped with the true instants samples every
``dt (1 - e)``, so the bench is the ideal bench at that tick (the algorithms' errors depend on
the tick steeply); and on a constant rate a strapdown that trusts the stamps is exact at
every stamp, whatever the skew, drops, duplicates or bursts.
"""

import json

import pytest
from quat_ref_node.cli import main

CONING = {'model': 'coning', 'alpha': 0.02, 'omega': 30.0}
SPIN = {'model': 'precession', 'omega_s': 0.5, 'omega_p': 0.25, 'theta': 0.0}
#: Exact on a rotation about a fixed axis (the Taylor series truncate even there).
ROTATION_VECTOR = 'rotvec1,rotvec2,rotvec3,rotvec4,rotvec5,rotvec_prev'


def bench(tmp_path, capsys, values: dict, *options: str) -> dict:
    """Run ``quat_ref bench --format json`` on a params file of ``values``; return its JSON."""
    path = tmp_path / 'params.yaml'
    path.write_text(json.dumps({'virtual_gyro': {'ros__parameters': values}}))
    assert main(['bench', '--params', str(path), '--format', 'json', *options]) == 0
    return json.loads(capsys.readouterr().out)


def test_a_skewed_clock_with_true_stamps_is_the_ideal_bench_at_its_own_period(
        tmp_path, capsys):
    """200 ppm at dt = 10 ms: samples every 9 998 000 ns; the errors are that tick's."""
    algorithms = ['--algorithms', 'rotvec1,rotvec2,rotvec3', '--duration', '10']
    timed = bench(tmp_path, capsys, {**CONING, 'dt': 0.01, 'timing.frequency_error_ppm': 200.0,
                                     'timing.policy': 'true'}, *algorithms)
    nominal = bench(tmp_path, capsys, {**CONING, 'dt': 0.01}, *algorithms)
    own = bench(tmp_path, capsys, {**CONING, 'dt': 0.009998, 'duration': 9.998}, *algorithms)
    assert timed['timing'] == {'preset': 'ideal', 'frequency_error_ppm': 200.0}
    assert 'timing' not in nominal and own['dt_ns'] == 9_998_000 and own['ticks'] == 1000
    for result, expected, other in zip(timed['results'], own['results'],
                                       nominal['results']):
        assert result['updates'] == expected['updates']
        for field in ('final_angle', 'max_angle', 'angle_drift'):
            assert result[field] == pytest.approx(expected[field], rel=1e-6), field
        # The nominal tick's errors differ by far more: the comparison can fail.
        assert abs(other['final_angle'] / expected['final_angle'] - 1.0) > 1e-4


@pytest.mark.parametrize('timing', [
    {'timing.frequency_error_ppm': 200.0, 'timing.policy': 'sensor'},
    {'timing.preset': 'usb_fifo', 'timing.drop_probability': 0.05,
     'timing.duplicate_probability': 0.05},
    {'timing.preset': 'fifo_read_time_stamps'},
    {'timing.preset': 'arrival_stamps'},
])
def test_on_a_constant_rate_a_strapdown_trusting_the_stamps_is_exact(
        tmp_path, capsys, timing):
    """0.75 rad/s about x for 20 s: every rotation-vector algorithm's error is rounding."""
    result = bench(tmp_path, capsys, {**SPIN, 'dt': 0.01, **timing}, '--duration', '20',
                   '--algorithms', ROTATION_VECTOR)
    assert len(result['results']) == 6
    for record in result['results']:
        # One nominal-dt step wrongly integrated would be 7.5e-3 rad.
        assert record['max_angle'] < 1e-11, record


def test_a_rate_fed_algorithm_is_refused_with_a_timing_and_all_leaves_them_out(
        tmp_path, capsys):
    """It reads the body rate at the tick instants, which no delivered message carries."""
    values = {**SPIN, 'dt': 0.01, 'timing.preset': 'usb_fifo'}
    names = [record['algorithm'] for record in bench(tmp_path, capsys, values, '--duration',
                                                     '1')['results']]
    assert names == ['rotvec1', 'rotvec2', 'rotvec3', 'rotvec4', 'rotvec5', 'rotvec_prev',
                     'taylor1', 'taylor2', 'taylor3', 'taylor4']
    path = tmp_path / 'params.yaml'
    assert main(['bench', '--params', str(path), '--duration', '1', '--algorithms',
                 'rotvec1,rk4_rate']) == 2
    assert ("parameter 'algorithms' = ['rk4_rate'] is invalid; expected increment-fed "
            'algorithms with a sensor timing') in capsys.readouterr().err
