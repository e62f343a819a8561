"""
Campaigns that sweep the sensor timing (``timings:``): closed forms, identities, refusals.

On a constant rate about a fixed axis the exact attitude at any instant is known, so what an
estimator makes of the delivered messages has a closed form: a strapdown that integrates each
message's rate over its stamp interval is exact at every stamp whatever the timing; one that
sums the sensor's increments (rate x nominal dt) is off by the rate times the time the stamps
differ from the nominal count: ``s |w| t`` for a clock of frequency error ``s`` stamped with
the samples' true instants, nothing with the sensor's own count, ``|w| dt`` per dropped sample.
Stamped with its own count, a skewed clock costs an oscillating rate ``s |w| t`` (coning).
"""

import csv
import json
import math
import os
import subprocess
import sys

import pytest
from quat_ref_node.core.campaign.campaign_file import parse_campaign
from quat_ref_node.core.campaign.computation import compute_run
from quat_ref_node.core.campaign.runs import CampaignError, TIMINGS
from quat_ref_node.parameters import NAVIGATION_PARAMETERS, read_params_file, resolve
import yaml

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLES = os.path.join(REPOSITORY, 'examples')
#: A spin about the body x axis at omega_s + omega_p = 0.75 rad/s (precession, theta 0).
RATE = 0.75
SPIN = {'name': 'spin', 'model': 'precession', 'omega_s': 0.5, 'omega_p': 0.25, 'theta': 0.0,
        'dt': 0.01}
#: The sums of the sensor's increments, trusting the nominal dt (examples/).
NOMINAL = {'name': 'nominal', 'entry_point': 'montecarlo_estimator:make_estimator',
           'path': EXAMPLES}
SKEW = 200e-6
TIMINGS_SWEPT = ['ideal',
                 {'name': 'skew_true', 'frequency_error_ppm': SKEW * 1e6, 'policy': 'true'},
                 {'name': 'skew_sensor', 'frequency_error_ppm': SKEW * 1e6,
                  'policy': 'sensor'},
                 {'name': 'drops', 'drop_probability': 0.05}]


def document(**changes) -> dict:
    """Return the spin campaign: an exact sensor, two seeds, 100 s, rotvec2 and nominal."""
    values = {'motions': [dict(SPIN)], 'errors': ['none'], 'seeds': [1, 2],
              'durations': [100.0], 'estimators': ['rotvec2', dict(NOMINAL)],
              'timings': TIMINGS_SWEPT, 'checkpoints': 20}
    values.update(changes)
    return {key: value for key, value in values.items() if value is not None}


def parse(values: dict):
    """Return the runs of a campaign document."""
    return parse_campaign(values, REPOSITORY,
                          lambda path, node: read_params_file(path, node).values, resolve,
                          [row.name for row in NAVIGATION_PARAMETERS]).runs


def fold(angle: float) -> float:
    """Return the rotation angle in [0, pi] of a rotation by ``angle`` about one axis."""
    return abs(math.remainder(angle, 2.0 * math.pi))


@pytest.fixture(scope='module')
def results():
    """Return the spin campaign's results by (timing, estimator, seed)."""
    runs = parse(document())
    assert runs.timed and len(runs) == 4 * 2 * 2
    return {(spec.timing.name, spec.estimator.name, spec.seed): compute_run(spec, resolve)
            for spec in runs}


def test_a_strapdown_trusting_the_stamps_is_exact_on_a_constant_rate_whatever_the_timing(
        results):
    """rotvec2 on rate x stamp interval: every estimate equals the truth at its stamp."""
    for (timing, estimator, seed), result in results.items():
        assert result.ok, result.row['message']
        if estimator == 'rotvec2':
            # 5000 updates of rounding; one nominal-dt step off would be 2e-4 rad.
            assert result.row['max_rad'] < 1e-12, (timing, seed, result.row['max_rad'])


def test_a_skewed_clock_stamped_with_true_instants_costs_the_nominal_sum_s_w_t(results):
    """The nominal sum against the truth at tau_n = n dt (1 - s): error s |w| n dt, growing."""
    for seed in (1, 2):
        result = results[('skew_true', 'nominal', seed)]
        ticks = result.row['ticks']
        assert ticks == 10000 and result.row['estimates'] == ticks
        # S_n = n dt s is a whole number of ns here (2e7 ns at the end): exact.
        assert result.row['final_rad'] == pytest.approx(SKEW * RATE * 100.0, rel=1e-9)
        # Against the stamps tau_n = n dt (1 - s): the slope is s |w| / (1 - s).
        assert result.row['drift_rad_per_s'] == pytest.approx(SKEW * RATE / (1.0 - SKEW),
                                                              rel=1e-9)
        for time_s, angle in zip(result.checkpoint_times, result.checkpoint_angles):
            assert angle == pytest.approx(SKEW * RATE * time_s, rel=1e-9, abs=1e-12)
        # The sensor's own count as stamps: the nominal sum is right at them.
        assert results[('skew_sensor', 'nominal', seed)].row['max_rad'] < 1e-12
        assert results[('ideal', 'nominal', seed)].row['max_rad'] < 1e-12


def test_each_drop_costs_the_nominal_sum_one_tick_of_rotation(results):
    """|w| dt per dropped sample, folded into [0, pi]; about 5 % of the samples are dropped."""
    for seed in (1, 2):
        result = results[('drops', 'nominal', seed)]
        dropped = result.row['ticks'] - result.row['estimates']  # no duplicates here
        assert abs(dropped - 500) < 5 * math.sqrt(10000 * 0.05 * 0.95), dropped
        assert result.row['final_rad'] == pytest.approx(fold(RATE * 0.01 * dropped),
                                                        abs=1e-9)
    assert (results[('drops', 'nominal', 1)].row['estimates']
            != results[('drops', 'nominal', 2)].row['estimates'])  # each run's own seed


def comparable(result, drop=('key', 'timing') + TIMINGS) -> str:
    """Return a result's row and checkpoints without its key, timing name and timings."""
    data = result.as_dict()
    for name in drop:
        data['row'].pop(name, None)
    data.pop('key')
    return json.dumps(data, sort_keys=True)


def test_the_ideal_timing_gives_the_rows_of_a_campaign_without_timings(results):
    """Every metric and checkpoint bit for bit; the timing's name is in the key, as a grade's."""
    plain = parse(document(timings=None))
    assert not plain.timed and len(plain) == 4
    for spec in plain:
        assert spec.timing is None and 'timing' not in spec.parameters()
        result = compute_run(spec, resolve)
        assert 'timing' not in result.row
        timed = results[('ideal', spec.estimator.name, spec.seed)]
        assert timed.row['timing'] == 'ideal' and timed.key != result.key
        assert comparable(timed) == comparable(result)


@pytest.mark.parametrize('timings, message', [
    ([], "parameter 'timings' = [] is invalid; expected a non-empty list of sensor timings"),
    (['ideal', 'gps_pps'], "parameter 'timings[1].preset' = 'gps_pps' is invalid; expected "
     'one of ideal, mcu_uart, usb_fifo, arrival_stamps, fifo_read_time_stamps'),
    ([{'name': 'j', 'jitter_ns': 6.0e5}], "parameter 'timings[0].jitter_ns' = 600000.0 is "
     'invalid; expected a finite real number in [0.0, 500000.0] ns (dt_ns / 20 at dt_ns = '
     '10000000)'),
    (['ideal', {'name': 'd', 'drop_probability': 0.7}], 'parameter '
     "'timings[1].drop_probability' = 0.7 is invalid; expected a finite real number in "
     '[0.0, 0.5]'),
    (['ideal', {'name': 'p', 'policy': 'gps'}], "parameter 'timings[1].policy' = 'gps' is "
     'invalid; expected one of true, sensor, arrival, fitted'),
    ([{'name': 's', 'seed': 4}], "parameter 'timings[0].seed' = 4 is invalid; expected no "
     "seed: each run's timing draws take its seed (seeds:)"),
    ([{'name': 'x', 'skew_ppm': 4}], "parameter 'timings[0].skew_ppm' = 4 is invalid; "
     'expected one of name, preset, offset_ns'),
    (['usb_fifo', 'usb_fifo'], "parameter 'timings[1].name' = 'usb_fifo' is invalid; "
     'expected a name not used by an earlier entry'),
    ([{'name': 'late', 'time_offset_ns': -5}], "parameter 'timings[0].time_offset_ns' = -5 "
     'is invalid; expected an integer in [0, 2**60] in a campaign'),
])
def test_a_bad_timing_entry_is_refused_by_name(timings, message):
    """Each names its entry, its value and the range: one line, nothing runs."""
    with pytest.raises(CampaignError) as raised:
        parse(document(timings=timings))
    assert str(raised.value).startswith(message), str(raised.value)
    assert '\n' not in str(raised.value)


def test_a_jittered_timing_needs_an_offset_that_keeps_every_seeds_sample_0_after_time_0():
    """The least offset over all the campaign's seeds is named, and it is enough."""
    def timings(offset_ns: int) -> list:
        return [{'name': 'j', 'jitter_ns': 1000.0, 'offset_ns': offset_ns}]
    seeds = {'first': 1, 'count': 10}
    with pytest.raises(CampaignError) as raised:
        parse(document(seeds=seeds, timings=timings(1000)))
    assert str(raised.value) == (
        "parameter 'timings[0].offset_ns' = 1000 is invalid; expected at least 1455 ns: with "
        'jitter_ns 1000 seed 7 takes sample 0 455 ns before model time 0, where a run starts')
    with pytest.raises(CampaignError, match='at least 1455 ns'):
        parse(document(seeds=seeds, timings=timings(1454)))
    runs = parse(document(seeds=seeds, timings=timings(1455)))
    result = compute_run(runs[7 - 1], resolve)
    assert result.ok and result.row['seed'] == 7, result.row['message']


def run_command(campaign: str, out: str, engine: list) -> tuple:
    """Run the campaign on an engine; return runs.csv's header and rows (no timings), summary."""
    # This tree's package, in the command and its workers (not an installed one).
    environment = {**os.environ, 'PYTHONPATH': REPOSITORY}
    completed = subprocess.run([sys.executable, '-m', 'quat_ref_node.cli', 'montecarlo',
                                campaign, '--out', out, '--format', 'csv', *engine],
                               capture_output=True, text=True, timeout=600, cwd=REPOSITORY,
                               env=environment)
    assert completed.returncode == 0, completed.stderr
    with open(os.path.join(out, 'runs.csv'), encoding='utf-8', newline='') as stream:
        rows = list(csv.reader(stream))
    timings = [rows[0].index(name) for name in TIMINGS]
    rows = [[cell for index, cell in enumerate(row) if index not in timings] for row in rows]
    with open(os.path.join(out, 'summary.csv'), encoding='utf-8') as stream:
        return rows, stream.read(), completed.stdout


def test_the_pool_and_two_dask_workers_write_the_same_bytes_for_a_timing_sweep(tmp_path):
    """Coning, jitter, FIFO bursts, drops and duplicates: every field the same on both."""
    values = document(
        motions=[{'name': 'coning', 'model': 'coning', 'alpha': 0.02, 'omega': 30.0,
                  'dt': 0.002}],
        errors=['tactical'], seeds={'first': 10, 'count': 3}, durations=[20.0],
        timings=['ideal', {'name': 'fifo', 'preset': 'usb_fifo', 'jitter_ns': 2000.0,
                           'offset_ns': 20000, 'drop_probability': 0.01,
                           'duplicate_probability': 0.01},
                 {'name': 'arrival', 'preset': 'arrival_stamps'}])
    campaign = str(tmp_path / 'campaign.yaml')
    with open(campaign, 'w', encoding='utf-8') as stream:
        yaml.safe_dump(values, stream)
    pool = run_command(campaign, str(tmp_path / 'pool'), ['--engine', 'processes',
                                                          '--workers', '1'])
    dask = run_command(campaign, str(tmp_path / 'dask'), ['--engine', 'dask', '--workers',
                                                          '2', '--runs-per-task', '4'])
    header = pool[0][0]
    assert header[:4] == ['key', 'motion', 'grade', 'timing'], header
    assert len(pool[0]) == 1 + 3 * 2 * 3
    assert {row[header.index('status')] for row in pool[0][1:]} == {'ok'}
    assert pool[0] == dask[0]
    assert pool[1] == dask[1]
    assert pool[1].splitlines()[0].startswith('estimator,grade,timing,motion,duration_s,runs')
    assert 'rotvec2 / tactical / fifo / coning / 20 s: 3 runs' in pool[2]


def test_a_skewed_clock_with_true_stamps_scores_as_the_ideal_campaign_at_its_own_period():
    """Coning: 200 ppm at dt = 10 ms samples every 9 998 000 ns; the errors are that tick's."""
    coning = {'name': 'coning', 'model': 'coning', 'alpha': 0.02, 'omega': 30.0}
    common = {'errors': ['none'], 'seeds': [5], 'estimators': ['rotvec1', 'rotvec2']}
    timed = parse(document(motions=[{**coning, 'dt': 0.01}], durations=[10.0], timings=[
        {'name': 'skew_true', 'frequency_error_ppm': SKEW * 1e6, 'policy': 'true'}], **common))
    own = parse(document(motions=[{**coning, 'dt': 0.009998}], durations=[9.998], timings=None,
                         **common))
    nominal = parse(document(motions=[{**coning, 'dt': 0.01}], durations=[10.0], timings=None,
                             **common))
    for spec, expected_spec, other_spec in zip(timed, own, nominal):
        result, expected, other = (compute_run(spec, resolve), compute_run(expected_spec, resolve),
                                   compute_run(other_spec, resolve))
        assert result.row['ticks'] == expected.row['ticks'] == 1000
        assert result.row['estimates'] == expected.row['estimates']
        for field in ('rms_rad', 'max_rad', 'final_rad', 'tilt_rms_rad', 'yaw_rms_rad'):
            assert result.row[field] == pytest.approx(expected.row[field], rel=1e-6), field
        # At the nominal tick the errors differ by far more: the comparison can fail.
        assert abs(other.row['final_rad'] / expected.row['final_rad'] - 1.0) > 1e-4


def test_a_skewed_clock_stamped_with_its_count_costs_coning_s_times_its_oscillating_rate():
    """
    Stamps ``n dt`` from a clock ``s`` fast: the error grows as ``s |w_osc| t``.

    The estimate at stamp ``sigma`` integrates the rates sampled at ``tau = sigma (1 - s)``
    over the stamp intervals: about one axis its error is ``int_0^sigma w(u (1 - s)) - w(u)
    du = s (theta(sigma) - sigma w(sigma))`` to first order in s (by parts). A constant rate
    costs nothing (the spin above); coning's transverse rate, of constant magnitude
    ``Omega sin(alpha)`` and turning, costs ``s Omega sin(alpha) t``, within ``s |theta_perp|
    <= 2 s sin(alpha)``.
    """
    alpha, omega, duration = 0.1, 3.0, 200.0
    coning = {'name': 'coning', 'model': 'coning', 'alpha': alpha, 'omega': omega, 'dt': 0.01}
    runs = parse(document(motions=[coning], durations=[duration], seeds=[1], timings=[
        {'name': 'skew_sensor', 'frequency_error_ppm': SKEW * 1e6, 'policy': 'sensor'}]))
    ideal = parse(document(motions=[coning], durations=[duration], seeds=[1], timings=None))
    rate = omega * math.sin(alpha)
    for spec, ideal_spec in zip(runs, ideal):
        result = compute_run(spec, resolve)
        assert result.row['final_rad'] == pytest.approx(SKEW * rate * duration,
                                                        abs=2 * SKEW * math.sin(alpha))
        assert result.row['drift_rad_per_s'] == pytest.approx(SKEW * rate, rel=2e-3)
        # Without the skew both estimators do far better: the skew's error is what is seen.
        assert compute_run(ideal_spec, resolve).row['final_rad'] < 0.05 * SKEW * rate * duration


def test_stamps_on_the_ticks_give_a_user_estimator_the_ideal_runs_bits_navigation_included():
    """
    The sensor's count on an exact clock stamps n dt: the same inputs, truth and rows.

    The navigation-grade motion (Earth rate, a circle, lever arm, mounting, magnetometer) and
    a filter reading dtheta, dv and mag: the timed path's messages, their values and the
    truth at their stamps are the ticks' own, bit for bit.
    """
    common = {'motions': [{'params_file': 'config/navigation.yaml'}], 'errors': ['tactical'],
              'seeds': [3], 'durations': [5.0], 'estimators': [{
                  'name': 'complementary', 'path': EXAMPLES,
                  'entry_point': 'navigation_estimator:make_estimator'}]}
    timed, = parse(document(**common, timings=[{'name': 'count', 'policy': 'sensor'}]))
    plain, = parse(document(**common, timings=None))
    assert timed.timing.at(10_000_000, 3) is not None  # not ideal: the timed path runs
    timed_result, plain_result = compute_run(timed, resolve), compute_run(plain, resolve)
    assert timed_result.ok and timed_result.row['estimates'] == plain_result.row['ticks']
    assert comparable(timed_result) == comparable(plain_result)
