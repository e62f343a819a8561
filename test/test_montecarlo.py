"""
Tests of ``quat_ref montecarlo``, its campaign file, runs, summaries and engines.

The campaign file's errors name the entry; one run agrees with a loop written here; partial
summaries merge in any order; the engines (a real 2-worker LocalCluster and the process pool)
give bit-identical results and survive a killed worker and a failing user estimator.
"""

import copy
import json
import math
import os
import random
import signal

import numpy
import pyarrow.parquet
import pytest
from quat_ref_node.cli import main
from quat_ref_node.core.campaign.campaign_file import parse_campaign
from quat_ref_node.core.campaign.computation import compute_run
from quat_ref_node.core.campaign.runs import CampaignError, RunResult, TIMINGS
from quat_ref_node.core.campaign.summary import CampaignSummary
from quat_ref_node.core.imu.error_model import error_model_spec, ImuErrorModel
from quat_ref_node.core.imu.stream import ImuStream
from quat_ref_node.parameters import read_params_file, resolve
from quat_ref_node.runner import engine
from quat_ref_node.runner.engine import EngineOptions, execute
import yaml

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLES = os.path.join(REPOSITORY, 'examples')
CONING = {'name': 'coning', 'model': 'coning', 'alpha': 0.02, 'omega': 30.0, 'dt': 0.002}
USER = {'name': 'arw', 'entry_point': 'montecarlo_estimator:make_estimator',
        'path': EXAMPLES}


def campaign_document(seeds: int = 3, duration: float = 4.0, estimators=None) -> dict:
    """Return a small campaign: one motion, two grades, ``seeds`` seeds, two estimators."""
    return {'motions': [dict(CONING)],
            'errors': ['tactical', {'name': 'white', 'error_model': 'custom',
                                    'gyro': {'noise_density': 2.0e-4}}],
            'seeds': {'first': 10, 'count': seeds}, 'durations': [duration],
            'estimators': estimators or ['rotvec2', dict(USER)],
            'block_size': 700, 'checkpoints': 20}


def parse(document: dict):
    """Return the runs of a campaign document."""
    return parse_campaign(document, REPOSITORY,
                          lambda path, node: read_params_file(path, node).values,
                          resolve).runs


def comparable(result: RunResult) -> str:
    """Return a result without its timings, as exact text (floats by repr)."""
    data = result.as_dict()
    for name in TIMINGS:
        data['row'].pop(name)
    return json.dumps(data, sort_keys=True)


def collect(specs, options: EngineOptions) -> dict:
    """Run ``specs`` on an engine; return comparable results by key (each key once)."""
    results = {}

    def on_result(result: RunResult) -> None:
        assert result.key not in results, 'a run was reported twice'
        results[result.key] = result
    execute(specs, options, on_result, lambda message: None)
    return results


# --- the campaign file ---------------------------------------------------------------------

@pytest.mark.parametrize('change, entry', [
    (lambda d: d['motions'][0].update(dt=-1.0), 'motions[0].dt'),
    (lambda d: d['motions'][0].update(speed=3), 'motions[0].speed'),
    (lambda d: d['motions'].append({'params_file': 'config/none.yaml'}),
     'motions[1].params_file'),
    (lambda d: d['errors'].append('military'), 'errors[2].error_model'),
    (lambda d: d['errors'][1]['gyro'].update(noise_density=-1.0),
     'errors[1].gyro.noise_density'),
    (lambda d: d['estimators'].append('kalman'), 'estimators[2]'),
    (lambda d: d['estimators'].append({'name': 'x', 'entry_point': 'no_such_module:f'}),
     'estimators[2].entry_point'),
    (lambda d: d['estimators'].append('rotvec2'), 'estimators[2].name'),
    (lambda d: d.update(seeds={'first': 0, 'count': 0}), 'seeds.count'),
    (lambda d: d.update(durations=[1.0, 0.0]), 'durations[1]'),
    (lambda d: d.pop('estimators'), 'estimators'),
    (lambda d: d.update(seed=3), 'seed'),
])
def test_a_bad_entry_is_named_with_what_is_allowed(change, entry):
    """Each mistake raises a CampaignError naming the entry, before any run exists."""
    document = campaign_document()
    change(document)
    with pytest.raises(CampaignError) as caught:
        parse(document)
    assert caught.value.name == entry
    assert 'expected' in str(caught.value)


def test_a_bad_campaign_file_exits_2_and_runs_nothing(tmp_path, capsys):
    """The command names the entry and the allowed values, and writes no result."""
    document = campaign_document()
    document['estimators'].append('kalman')
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(document))
    out = tmp_path / 'results'
    assert main(['montecarlo', str(path), '--out', str(out)]) == 2
    error = capsys.readouterr().err
    assert "'estimators[2]' = 'kalman'" in error and 'rotvec2' in error
    assert not out.exists()


def test_params_files_and_every_combination_become_runs():
    """A params file gives its model; runs are the product, keyed by their parameters."""
    document = campaign_document(seeds=2)
    document['motions'].append({'name': 'file', 'params_file': 'config/coning.yaml'})
    document['durations'] = [1.0, 2.0]
    runs = parse(document)
    assert len(runs) == 2 * 2 * 2 * 2 * 2
    assert len({run.key() for run in runs}) == len(runs)
    from_file = dict([run for run in runs if run.motion == 'file'][0].motion_values)
    assert from_file['omega'] == 62.83185307179586 and from_file['dt'] == 0.001
    again = parse(copy.deepcopy(document))
    assert [run.key() for run in again] == [run.key() for run in runs]


# --- one run -------------------------------------------------------------------------------

def hamilton(a, b):
    """Return the Hamilton product of two scalar-first quaternions (written here)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return numpy.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def test_a_run_matches_a_tick_by_tick_loop_written_here():
    """The user estimator's errors: a per-tick exponential loop and hand statistics agree."""
    spec = [run for run in parse(campaign_document(seeds=1, duration=1.0))
            if run.estimator.name == 'arw' and run.grade == 'white'][0]
    result = compute_run(spec, resolve)
    assert result.ok, result.row['message']
    config = resolve(dict(spec.motion_values))
    timebase = config.timebase(0)
    imu = ImuErrorModel(error_model_spec('custom', spec.seed, {'noise_density': 2.0e-4}),
                        timebase)
    ticks = 500
    truth, measured = [], []
    for block in ImuStream.of(config.model, timebase, errors=imu).blocks(1, ticks):
        truth.append(block.truth.quaternions)
        measured.append(block.measured.measured_increments)
    truth, measured = numpy.concatenate(truth), numpy.concatenate(measured)
    q = config.model.quaternion_at_ticks(0, 1, timebase.dt_ns)[0]
    angles, nees_values = [], []
    density = 2.0e-4
    for n in range(ticks):
        phi = measured[n]
        angle = math.sqrt(phi @ phi)
        q = hamilton(q, numpy.concatenate([[math.cos(angle / 2)],
                                           math.sin(angle / 2) / angle * phi]))
        q /= math.sqrt(q @ q)
        error = hamilton([truth[n][0], *-truth[n][1:]], q)
        angles.append(2.0 * math.atan2(math.sqrt(error[1:] @ error[1:]), abs(error[0])))
        frame = hamilton(q, [truth[n][0], *-truth[n][1:]])
        vector = 2.0 * math.atan2(math.sqrt(frame[1:] @ frame[1:]), abs(frame[0])) * numpy.sign(
            frame[0]) * frame[1:] / math.sqrt(frame[1:] @ frame[1:])
        nees_values.append(vector @ vector / (density ** 2 * (n + 1) * timebase.dt))
    angles = numpy.array(angles)
    row = result.row
    assert row['ticks'] == ticks and row['estimates'] == ticks
    assert row['rms_rad'] == pytest.approx(math.sqrt(numpy.mean(angles ** 2)), rel=1e-9)
    assert row['max_rad'] == pytest.approx(angles.max(), rel=1e-9)
    assert row['final_rad'] == pytest.approx(angles[-1], rel=1e-9)
    slope = numpy.polyfit(numpy.arange(1, ticks + 1) * timebase.dt, angles, 1)[0]
    assert row['drift_rad_per_s'] == pytest.approx(slope, rel=1e-7)
    assert row['nees_mean'] == pytest.approx(numpy.mean(nees_values), rel=1e-7)
    marks = [k * ticks // 20 for k in range(1, 21)]
    assert result.checkpoint_angles == pytest.approx([angles[m - 1] for m in marks], rel=1e-9)
    assert result.checkpoint_times == pytest.approx([m * timebase.dt for m in marks])


def test_a_builtin_estimator_without_errors_scores_its_own_truncation_only():
    """rotvec2 on exact increments: the errors are those of quat_ref bench's own run."""
    from quat_ref_node.core.estimators.attitude import ALGORITHMS, evaluate

    document = campaign_document(seeds=1, duration=1.0, estimators=['rotvec2'])
    document['errors'] = ['none']
    spec = parse(document)[0]
    result = compute_run(spec, resolve)
    config = resolve(dict(spec.motion_values))
    bench = evaluate(config.model, config.timebase(0), 500, [ALGORITHMS['rotvec2']],
                     block_size=700)[0]
    assert result.row['max_rad'] == bench.max_angle
    assert result.row['final_rad'] == bench.final_angle
    assert result.row['estimates'] == 250


# --- the summary ---------------------------------------------------------------------------

def test_the_summary_merges_in_any_order_and_counts_a_run_once():
    """Any split and order of partial summaries gives the same table, bit for bit."""
    runs = parse(campaign_document(seeds=4, duration=0.4))
    results = [compute_run(run, resolve) for run in runs]
    whole = CampaignSummary(results).table()
    generator = random.Random(5)
    for _ in range(3):
        shuffled = results[:]
        generator.shuffle(shuffled)
        parts = [CampaignSummary(shuffled[i:i + 3]) for i in range(0, len(shuffled), 3)]
        parts.append(CampaignSummary(shuffled[:2]))  # a retried task reported twice
        while len(parts) > 1:  # a tree of pairs
            parts = [parts[i].merge(parts[i + 1]) if i + 1 < len(parts) else parts[i]
                     for i in range(0, len(parts), 2)]
        assert json.dumps(parts[0].table()) == json.dumps(whole)
    group = [row for row in whole if row['estimator'] == 'rotvec2' and row['grade'] == 'white'][0]
    values = [r.row['rms_rad'] for r in results
              if r.row['estimator'] == 'rotvec2' and r.row['grade'] == 'white']
    mean = sum(values) / 4
    std = math.sqrt(sum((v - mean) ** 2 for v in values) / 3)
    assert group['runs'] == 4
    assert group['rms_rad_mean'] == pytest.approx(mean, rel=1e-12)
    # Student's t, 3 degrees of freedom, 97.5 %: 3.182446305284263 (tables).
    assert group['rms_rad_ci_high'] - mean == pytest.approx(3.182446305284263 * std / 2,
                                                            rel=1e-9)
    assert group['rms_rad_p50'] == pytest.approx(sorted(values)[1] / 2 + sorted(values)[2] / 2)


# --- the engines ---------------------------------------------------------------------------

@pytest.fixture(scope='module')
def cluster():
    """Return a real LocalCluster of 2 worker processes (with nannies, which restart them)."""
    from dask.distributed import LocalCluster
    import logging

    local = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                         dashboard_address=None, silence_logs=logging.CRITICAL)
    yield local
    local.close()


def test_one_two_workers_the_pool_and_other_chunking_give_identical_results(cluster):
    """A run's result depends on its parameters only, not on where or with what it ran."""
    runs = parse(campaign_document(seeds=3, duration=2.0))
    serial = {run.key(): comparable(compute_run(run, resolve)) for run in runs}
    reversed_runs = list(reversed(runs))
    on_cluster = collect(reversed_runs, EngineOptions(scheduler=cluster.scheduler_address))
    pool_one = collect(runs, EngineOptions(engine='processes', workers=1, runs_per_task=5))
    pool_two = collect(runs, EngineOptions(engine='processes', workers=2))
    for results in (on_cluster, pool_one, pool_two):
        assert {key: comparable(result) for key, result in results.items()} == serial
    assert all(result.ok for result in on_cluster.values())


def test_a_worker_killed_mid_campaign_loses_and_duplicates_nothing(cluster):
    """SIGKILL of a busy worker: its task runs again elsewhere; every run once, unchanged."""
    from dask.distributed import Client

    runs = parse(campaign_document(seeds=6, duration=8.0, estimators=['rotvec2']))
    expected = {run.key(): comparable(compute_run(run, resolve)) for run in runs[:2]}
    client = Client(cluster.scheduler_address)
    killed = []

    def on_result(result: RunResult) -> None:
        assert result.key not in seen, 'a run was reported twice'
        seen[result.key] = result
        if killed:
            return
        # A worker with a task in progress: with one thread, its first task is running.
        busy = [address for address, keys in client.processing().items() if keys]
        if busy:
            pids = client.run(os.getpid, workers=busy[:1])
            os.kill(pids[busy[0]], signal.SIGKILL)
            killed.append(busy[0])
    seen = {}
    try:
        execute(runs, EngineOptions(scheduler=cluster.scheduler_address), on_result,
                lambda message: None)
        assert killed, 'no worker was busy when the first result came'
        assert sorted(seen) == sorted(run.key() for run in runs)
        assert all(result.ok for result in seen.values()), [
            r.row['message'] for r in seen.values() if not r.ok]
        for key, text in expected.items():
            assert comparable(seen[key]) == text
        client.wait_for_workers(2, timeout=60)
    finally:
        client.close()


def test_a_failing_user_estimator_fails_its_run_only_and_is_retried_next_time(tmp_path, capsys):
    """Exit 2 naming the run's parameters; the other runs are stored; a rerun retries it."""
    document = campaign_document(seeds=3, duration=0.5, estimators=[
        'rotvec1', {'name': 'flaky', 'entry_point': 'montecarlo_estimator:failing_estimator',
                    'path': EXAMPLES, 'options': {'fail_seed': 11}}])
    document['errors'] = ['tactical']
    path = tmp_path / 'campaign.yaml'
    path.write_text(yaml.safe_dump(document))
    out = tmp_path / 'results'
    arguments = ['montecarlo', str(path), '--out', str(out), '--engine', 'processes',
                 '--workers', '2', '--format', 'csv']
    assert main(arguments) == 2
    error = capsys.readouterr().err
    assert ('run failed: motion=coning grade=tactical seed=11 duration=0.5 s estimator=flaky'
            in error)
    assert 'RuntimeError: this estimator fails on seed 11' in error
    assert len(os.listdir(out / 'runs')) == 5
    rows = (out / 'runs.csv').read_text().splitlines()
    assert len(rows) == 7 and sum(',failed,' in row for row in rows) == 1
    assert main(arguments) == 2
    assert '6 runs, 5 already in' in capsys.readouterr().err


#: A user's module of estimators that end their run in ways no ``except Exception`` sees.
RUDE_ESTIMATORS = """
import numpy


def _rude(error):
    def factory(setup):
        def step(stamps_ns, dtheta, dv, mag):
            if setup['seed'] == 11:
                raise error
            return numpy.tile([1.0, 0.0, 0.0, 0.0], (len(stamps_ns), 1))
        return step
    return factory


exits = _rude(SystemExit(0))
interrupts = _rude(KeyboardInterrupt())


def logs_a_lost_connection(setup):
    import logging
    try:
        raise ConnectionError('Stream is closed')
    except ConnectionError:  # as Dask logs a heartbeat that meets the scheduler closed
        logging.getLogger('distributed.worker').error(
            'Failed to communicate with scheduler during heartbeat.', exc_info=True)
    return lambda stamps_ns, dtheta, dv, mag: numpy.tile([1.0, 0.0, 0.0, 0.0],
                                                         (len(stamps_ns), 1))
"""


def rude_campaign(folder, factory: str) -> str:
    """Write the rude estimators and a campaign of seeds 10, 11, 12 on one; return its path."""
    (folder / 'rude_estimators.py').write_text(RUDE_ESTIMATORS)
    document = campaign_document(seeds=3, duration=0.2, estimators=[
        {'name': 'rude', 'entry_point': f'rude_estimators:{factory}', 'path': str(folder)}])
    document['errors'] = ['tactical']
    path = folder / 'campaign.yaml'
    path.write_text(yaml.safe_dump(document))
    return str(path)


def test_a_local_clusters_workers_print_no_dask_errors(tmp_path, capfd):
    """Dask's ERROR lines and tracebacks from a worker stay off stderr: runs report themselves."""
    out = tmp_path / 'results'
    assert main(['montecarlo', rude_campaign(tmp_path, 'logs_a_lost_connection'), '--out',
                 str(out), '--engine', 'dask', '--workers', '1', '--format', 'csv']) == 0
    error = capfd.readouterr().err
    assert 'Traceback' not in error and 'heartbeat' not in error, error
    assert '3 runs computed' in error


@pytest.mark.parametrize('factory, message', [('exits', 'SystemExit: 0'),
                                              ('interrupts', 'KeyboardInterrupt')])
def test_an_estimator_exiting_or_interrupting_fails_its_run_on_the_pool(tmp_path, capsys,
                                                                        factory, message):
    """SystemExit(0) is no success, KeyboardInterrupt no Ctrl-C: the run fails, exit 2."""
    out = tmp_path / 'results'
    assert main(['montecarlo', rude_campaign(tmp_path, factory), '--out', str(out),
                 '--engine', 'processes', '--workers', '2', '--format', 'csv']) == 2
    error = capsys.readouterr().err
    assert (f'run failed: motion=coning grade=tactical seed=11 duration=0.2 s estimator=rude: '
            f'{message}\n' in error), error
    assert '1 of 3 runs failed' in error
    assert len(os.listdir(out / 'runs')) == 2
    rows = (out / 'runs.csv').read_text().splitlines()
    assert len(rows) == 4 and sum(',failed,' in row for row in rows) == 1


@pytest.mark.parametrize('factory, message', [('exits', 'SystemExit: 0'),
                                              ('interrupts', 'KeyboardInterrupt')])
def test_an_estimator_exiting_or_interrupting_fails_its_run_on_dask(tmp_path, capfd, cluster,
                                                                    factory, message):
    """On a Dask worker too: the run fails at once, no worker dies, no traceback is printed."""
    runs = parse_campaign(yaml.safe_load(open(rude_campaign(tmp_path, factory))),
                          str(tmp_path), lambda path, node: {}, resolve).runs
    results = collect(runs, EngineOptions(scheduler=cluster.scheduler_address))
    failed = [result.row for result in results.values() if not result.ok]
    assert [(row['seed'], row['message']) for row in failed] == [(11, message)]
    assert len(results) == 3
    assert 'Traceback' not in capfd.readouterr().err


def test_a_run_the_engine_never_reported_is_failed(monkeypatch):
    """An engine that ends without a run's result: the run is handed over as failed."""
    runs = parse(campaign_document(seeds=2, duration=0.2, estimators=['rotvec2']))

    def nothing(tasks, options, note, meanwhile):
        yield from ()
    monkeypatch.setattr(engine, '_execute_pool', nothing)
    results = collect(runs, EngineOptions(engine='processes'))
    assert sorted(results) == sorted(run.key() for run in runs)
    assert {result.row['message'] for result in results.values()} == {
        'the engine returned no result for this run'}


@pytest.mark.parametrize('engine, started', [('dask', 'local Dask cluster of 1 workers'),
                                             ('processes', 'local process pool of 1 workers')])
def test_a_one_run_campaign_starts_one_worker(tmp_path, capsys, engine, started):
    """No worker without a task to run: each costs an interpreter and its imports."""
    document = campaign_document(seeds=1, duration=0.2, estimators=['rotvec2'])
    document['errors'] = ['none']
    path = tmp_path / 'campaign.yaml'
    path.write_text(yaml.safe_dump(document))
    assert main(['montecarlo', str(path), '--out', str(tmp_path / 'results'), '--engine',
                 engine, '--workers', '2', '--format', 'csv']) == 0
    assert started in capsys.readouterr().err


@pytest.mark.parametrize('small, started', [
    (10 ** 5, 'local process pool of 1 workers'), (10, 'local Dask cluster of 1 workers')])
def test_auto_takes_the_pool_for_a_small_campaign_and_dask_for_a_larger_one(
        tmp_path, capsys, monkeypatch, small, started):
    """A campaign of 100 ticks is small under the default limit, and larger than 10 ticks."""
    monkeypatch.setattr(engine, 'SMALL_CAMPAIGN_TICKS', small)
    document = campaign_document(seeds=1, duration=0.2, estimators=['rotvec2'])
    document['errors'] = ['none']
    path = tmp_path / 'campaign.yaml'
    path.write_text(yaml.safe_dump(document))
    assert main(['montecarlo', str(path), '--out', str(tmp_path / 'results'), '--workers', '1',
                 '--format', 'csv']) == 0
    error = capsys.readouterr().err
    assert started in error
    assert ('100 ticks to compute: a local process pool starts faster than a Dask cluster'
            in error) == (small > 100)


def test_the_command_on_a_local_cluster_writes_parquet_and_a_rerun_computes_nothing(
        tmp_path, capsys):
    """A LocalCluster of 2, Parquet tables (the default), a plot; the rerun reuses all."""
    path = tmp_path / 'campaign.yaml'
    path.write_text(yaml.safe_dump(campaign_document(seeds=2, duration=0.5)))
    out = tmp_path / 'results'
    plot = tmp_path / 'bands.png'
    arguments = ['montecarlo', str(path), '--out', str(out), '--engine', 'dask',
                 '--workers', '2']
    assert main(arguments + ['--plot', str(plot)]) == 0
    error = capsys.readouterr().err
    assert 'local Dask cluster of 2 workers' in error
    runs = pyarrow.parquet.read_table(out / 'runs.parquet').to_pylist()
    assert len(runs) == 8 and {row['status'] for row in runs} == {'ok'}
    assert len({row['key'] for row in runs}) == 8
    summary = pyarrow.parquet.read_table(out / 'summary.parquet').to_pylist()
    assert len(summary) == 4 and {row['runs'] for row in summary} == {2}
    assert plot.read_bytes().startswith(b'\x89PNG')
    assert main(arguments) == 0
    assert '8 runs, 8 already in' in capsys.readouterr().err
    again = pyarrow.parquet.read_table(out / 'runs.parquet').to_pylist()
    assert json.dumps(again) == json.dumps(runs)  # NaN as NaN
