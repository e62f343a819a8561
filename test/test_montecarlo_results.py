"""
Tests that a campaign's data is never wrong: estimates, result files, its size, its entries.

A user's estimator that returns NaN, zero, non-unit or complex quaternions fails its run (no
placeholder reaches a table); a result file that is damaged, empty, edited or another run's is
computed again with a one-line note; a campaign is expanded lazily, and one of more runs or
ticks than the limits is refused before anything runs unless the options allow it; a duration
listed twice is refused by name.
"""

import hashlib
import json
import math
import os
import tracemalloc

import numpy
import pytest
from quat_ref_node.cli import main
from quat_ref_node.core.campaign.campaign_file import parse_campaign
from quat_ref_node.core.campaign.computation import compute_run
from quat_ref_node.core.campaign.runs import CampaignError
from quat_ref_node.parameters import read_params_file, resolve
from quat_ref_node.runner.store import ResultStore
import yaml

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TESTS = os.path.dirname(os.path.abspath(__file__))
CONING = {'name': 'coning', 'model': 'coning', 'alpha': 0.02, 'omega': 30.0, 'dt': 0.002}
#: What the bad estimator returns for each ``options.kind``, from a block's true-ish attitudes.
BAD_OUTPUTS = {
    'nan': lambda q: numpy.full_like(q, numpy.nan),
    'zero': numpy.zeros_like,
    'nan_on_some_ticks': lambda q: numpy.where(numpy.arange(len(q))[:, None] % 7 == 3,
                                               numpy.nan, q),
    'infinite': lambda q: numpy.where(numpy.arange(len(q))[:, None] == 5, numpy.inf, q),
    'twice_unit': lambda q: 2.0 * q,
    'complex': lambda q: q + 0.5j,
}

#: A run's error scores, NaN in a failed run's row.
SCORES = ('rms_rad', 'max_rad', 'final_rad', 'drift_rad_per_s', 'tilt_rms_rad', 'yaw_rms_rad')


def bad_estimator(setup):
    """Return a step that holds the initial attitude, spoiled as ``options.kind`` says."""
    spoil = BAD_OUTPUTS[setup['options']['kind']]

    def step(stamps_ns, dtheta, dv, mag):
        return spoil(numpy.tile(setup['initial_attitude'], (len(stamps_ns), 1)))
    return step


def bad(kind: str) -> dict:
    """Return the campaign entry of the bad estimator of one kind."""
    return {'name': kind, 'entry_point': 'test_montecarlo_results:bad_estimator',
            'path': TESTS, 'options': {'kind': kind}}


def campaign_document(seeds: int = 2, estimators=('rotvec2',), duration: float = 0.5) -> dict:
    """Return a small campaign: one motion, one grade, ``seeds`` seeds."""
    return {'motions': [dict(CONING)], 'errors': ['tactical'],
            'seeds': {'first': 0, 'count': seeds}, 'durations': [duration],
            'estimators': list(estimators), 'block_size': 100, 'checkpoints': 10}


def parse(document: dict):
    """Return the campaign of a document."""
    return parse_campaign(document, REPOSITORY,
                          lambda path, node: read_params_file(path, node).values, resolve)


def write(tmp_path, document: dict) -> str:
    """Write a campaign file; return its path."""
    path = tmp_path / 'campaign.yaml'
    path.write_text(yaml.safe_dump(document))
    return str(path)


def montecarlo(campaign: str, out, *options: str) -> int:
    """Run the command on a one-worker process pool with CSV tables; return its status."""
    return main(['montecarlo', campaign, '--out', str(out), '--engine', 'processes',
                 '--workers', '1', '--format', 'csv', *options])


def csv_rows(path) -> list:
    """Return the rows of a CSV table as dicts."""
    import csv
    with open(path, newline='') as stream:
        return list(csv.DictReader(stream))


# --- estimates -----------------------------------------------------------------------------

@pytest.mark.parametrize('kind', sorted(BAD_OUTPUTS))
def test_a_non_finite_non_unit_or_complex_estimate_fails_its_run(kind):
    """The run fails naming the estimator and the tick; no metric is a number."""
    spec = parse(campaign_document(seeds=1, estimators=[bad(kind)])).runs[0]
    result = compute_run(spec, resolve)
    assert result.row['status'] == 'failed', result.row
    message = result.row['message']
    assert f'estimator {kind!r}' in message and 'expected' in message
    assert '\n' not in message
    if kind != 'complex':
        assert 'tick' in message
    assert all(math.isnan(result.row[name]) for name in SCORES)


def test_no_placeholder_of_a_bad_estimator_reaches_the_tables(tmp_path, capsys):
    """Exit 2, the bad runs listed as failed; the summary is the good estimator's alone."""
    document = campaign_document(estimators=['rotvec2', bad('nan'), bad('zero'),
                                             bad('nan_on_some_ticks')])
    out = tmp_path / 'results'
    assert montecarlo(write(tmp_path, document), out) == 2
    error = capsys.readouterr().err
    assert error.count('run failed:') == 6
    rows = csv_rows(out / 'runs.csv')
    assert {(row['estimator'], row['status']) for row in rows} == {
        ('rotvec2', 'ok'), ('nan', 'failed'), ('zero', 'failed'),
        ('nan_on_some_ticks', 'failed')}
    assert all(float(row['max_rad']) >= 0.0 for row in rows if row['status'] == 'ok')
    assert all(row['max_rad'] == 'nan' for row in rows if row['status'] == 'failed')
    summary = csv_rows(out / 'summary.csv')
    assert [row['estimator'] for row in summary] == ['rotvec2']
    assert float(summary[0]['max_rad_mean']) > 0.0


# --- result files --------------------------------------------------------------------------

def edit_rms(text: str) -> str:
    """Return a result file's text with its run's RMS error replaced by 123."""
    data = json.loads(text)
    data['result']['row']['rms_rad'] = 123.0
    return json.dumps(data)


def another_seed(text: str) -> str:
    """Return a result file's text with its run's seed changed."""
    data = json.loads(text)
    data['result']['row']['seed'] = 99
    return json.dumps(data)


#: Ways a result file is spoiled: from its text and another run's file's text.
SPOILS = {
    'empty': lambda text, other: '',
    'truncated': lambda text, other: text[:len(text) // 2],
    'garbage': lambda text, other: '\xff\x00 not JSON',
    'edited_rms': lambda text, other: edit_rms(text),
    'edited_seed': lambda text, other: another_seed(text),
    'another_runs': lambda text, other: other,
    'without_key_version_checksum': lambda text, other: json.dumps(json.loads(text)['result']),
    'another_version': lambda text, other: text.replace('"format_version": 1',
                                                        '"format_version": 2'),
}


def test_each_spoiled_result_file_is_computed_again_with_a_one_line_note(tmp_path, capsys):
    """Each spoiled file is named once (then counted); the rerun restores the tables."""
    campaign = write(tmp_path, campaign_document(seeds=12))
    out = tmp_path / 'results'
    assert montecarlo(campaign, out) == 0
    before = untimed(out / 'runs.csv')
    files = [out / 'runs' / f'{row["key"]}.json' for row in before]
    texts = [path.read_text() for path in files]
    spoils = list(SPOILS.values()) + [SPOILS['truncated']] * 4
    for index, (path, spoil) in enumerate(zip(files, spoils)):
        path.write_text(spoil(texts[index], texts[index - 1]), encoding='utf-8')
    capsys.readouterr()
    assert montecarlo(campaign, out) == 0
    error = capsys.readouterr().err.splitlines()
    for index, path in enumerate(files):
        notes = [line for line in error if str(path) in line]
        assert len(notes) == (index < 10), (path, error)
        assert all('computing it again' in line for line in notes)
    assert 'quat_ref montecarlo: 2 more result files do not hold their runs; computing them ' \
        'again' in error
    assert any('12 runs, 0 already in' in line for line in error)
    assert untimed(out / 'runs.csv') == before
    assert montecarlo(campaign, out) == 0
    assert '12 runs, 12 already in' in capsys.readouterr().err


@pytest.mark.parametrize('kind', sorted(SPOILS))
def test_the_store_says_why_a_file_does_not_hold_its_run(tmp_path, kind):
    """One reason on one line; the intact file is read back as it was written."""
    runs = parse(campaign_document(seeds=2, duration=0.05)).runs
    results = [compute_run(spec, resolve) for spec in runs]
    store = ResultStore(str(tmp_path))
    for result in results:
        store.save(result)
    assert store.read(results[0].key)[0].as_dict() == results[0].as_dict()
    path = store.path(results[0].key)
    with open(path) as stream, open(store.path(results[1].key)) as other:
        spoiled = SPOILS[kind](stream.read(), other.read())
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(spoiled)
    result, reason = store.read(results[0].key)
    assert result is None and reason and '\n' not in reason and len(reason) < 200, reason
    assert store.read('0' * 24) == (None, '')


def untimed(path) -> list:
    """Return the rows of a runs table in CSV, without the timings."""
    return [{k: v for k, v in row.items() if k not in ('compute_s', 'ticks_per_s')}
            for row in csv_rows(path)]


# --- size ----------------------------------------------------------------------------------

def test_a_large_campaign_is_expanded_lazily():
    """Four hundred thousand runs are counted, indexed and iterated without being held."""
    document = campaign_document(seeds=200_000)
    document['durations'] = [0.5, 1.0]
    small = list(parse(campaign_document(seeds=3) | {'durations': [0.5, 1.0]}).runs)
    tracemalloc.start()
    try:
        runs = parse(document).runs
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert len(runs) == 400_000
    assert peak < 20 << 20, f'{peak} bytes held for {len(runs)} runs'
    # The order is the eager one's: durations, then seeds innermost.
    assert [(run.duration, run.seed) for run in small] == [
        (0.5, 0), (0.5, 1), (0.5, 2), (1.0, 0), (1.0, 1), (1.0, 2)]
    assert [runs[index].key() for index in (0, 1, 200_000)] == [
        small[0].key(), small[1].key(), small[3].key()]
    assert runs[-1].seed == 199_999 and runs[-1].duration == 1.0
    assert [run.key() for run, _ in zip(runs, range(3))] == [run.key() for run in small[:3]]


def test_a_run_key_is_the_hash_of_its_parameters_canonical_json():
    """Keys made field by field are the hash of json.dumps of all the parameters at once."""
    document = campaign_document(seeds=2, estimators=['rotvec2', bad('nan')])
    white = {'name': 'white', 'error_model': 'custom', 'gyro': {'noise_density': 2.0e-4}}
    document['errors'] = ['tactical', 'none', white]
    document['durations'] = [0.5, 1.25]
    for run in parse(document).runs:
        text = json.dumps(run.parameters(), sort_keys=True, separators=(',', ':'))
        assert run.key() == hashlib.sha256(text.encode('utf-8')).hexdigest()[:24]


def test_a_campaign_beyond_the_run_limit_is_refused_before_anything_runs(tmp_path, capsys):
    """Ten million seeds: refused at once naming --max-runs; nothing written."""
    campaign = write(tmp_path, campaign_document(seeds=10_000_000))
    out = tmp_path / 'results'
    assert montecarlo(campaign, out) == 2
    error = capsys.readouterr().err
    assert error.count('\n') == 1, error
    assert '10000000 runs' in error and '--max-runs' in error and '100000' in error
    assert not out.exists()


def test_the_run_limit_is_an_option_and_the_plan_is_printed_first(tmp_path, capsys):
    """Three runs over --max-runs 2 are refused; with --max-runs 3 the plan says the ticks."""
    campaign = write(tmp_path, campaign_document(seeds=3))
    out = tmp_path / 'results'
    assert montecarlo(campaign, out, '--max-runs', '2') == 2
    error = capsys.readouterr().err
    assert '3 runs' in error and '--max-runs 2' in error
    assert not out.exists()
    assert montecarlo(campaign, out, '--max-runs', '3') == 0
    plan = capsys.readouterr().err.splitlines()[0]
    assert plan.startswith('quat_ref montecarlo: 3 runs, 0 already in')
    assert '750 ticks' in plan  # 3 runs of 0.5 s at 2 ms


def test_runs_of_a_trillion_ticks_are_refused_unless_allowed(tmp_path, capsys):
    """A tick of 1e-6 s for 1e6 s: refused naming --max-ticks and the ticks, at once."""
    document = campaign_document(seeds=1, duration=1.0e6)
    document['motions'][0]['dt'] = 1.0e-6
    campaign = write(tmp_path, document)
    out = tmp_path / 'results'
    assert montecarlo(campaign, out) == 2
    error = capsys.readouterr().err
    assert error.count('\n') == 1 and '1000000000000 ticks' in error
    assert '--max-ticks' in error
    assert not out.exists()
    short = write(tmp_path, campaign_document(seeds=2))
    assert montecarlo(short, out, '--max-ticks', '499') == 2
    assert '500 ticks' in capsys.readouterr().err
    assert montecarlo(short, out, '--max-ticks', '500') == 0


@pytest.mark.parametrize('option, value', [('--max-runs', '0'), ('--max-ticks', '-1'),
                                           ('--max-runs', '20000000')])
def test_a_limit_out_of_range_is_refused(tmp_path, capsys, option, value):
    """The option is named with its range."""
    campaign = write(tmp_path, campaign_document(seeds=1))
    assert montecarlo(campaign, tmp_path / 'results', option, value) == 2
    error = capsys.readouterr().err
    assert option in error and value in error


# --- entries -------------------------------------------------------------------------------

@pytest.mark.parametrize('durations, entry, allowed', [
    ([1.0, 1.0], 'durations[1]', 'listed once'),
    ([2.0, 1.0, 2], 'durations[2]', 'listed once'),
    ([1.0, 2.0e9], 'durations[1]', 'at most 1e+09')])
def test_a_duration_listed_twice_or_beyond_int64_stamps_is_refused_by_name(
        durations, entry, allowed):
    """Two equal durations would compute the same runs twice and report them once."""
    document = campaign_document()
    document['durations'] = durations
    with pytest.raises(CampaignError) as caught:
        parse(document)
    assert caught.value.name == entry and allowed in str(caught.value)
