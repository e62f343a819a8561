"""
``quat_ref montecarlo`` gives the same bytes on the process pool and on 1 or 2 Dask workers.

Its own process leaves the heavy imports of a run to the workers (a start of seconds).

Each engine runs in a command of its own, as a user runs it: a process that never imported
Dask (whose import sets one thread for the linear algebra in the environment its children
inherit) starts the pool. The runs have 5e4 ticks in one block, so the sums of the error
statistics (numpy.dot) are long enough to be split among the linear algebra's threads.
"""

import csv
import json
import os
import subprocess
import sys

import yaml

QUAT_REF = os.path.join(os.path.dirname(sys.executable), 'quat_ref')
REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: The only machine-dependent fields of a run's row.
TIMINGS = ('compute_s', 'ticks_per_s')


def run_campaign(campaign: str, out: str, engine: list) -> list:
    """Run the campaign on an engine; return the rows of runs.csv without their timings."""
    completed = subprocess.run([QUAT_REF, 'montecarlo', campaign, '--out', out, '--format',
                                'csv', *engine], capture_output=True, text=True, timeout=900)
    assert completed.returncode == 0, completed.stderr
    with open(os.path.join(out, 'runs.csv'), encoding='utf-8', newline='') as stream:
        rows = list(csv.DictReader(stream))
    for row in rows:
        for name in TIMINGS:
            row.pop(name)
    return rows


def test_the_pool_and_one_or_two_dask_workers_write_the_same_bytes(tmp_path):
    """12 runs: every field of every row, the summary too, identical on the three engines."""
    document = {'motions': [{'name': 'coning', 'model': 'coning', 'alpha': 0.02,
                             'omega': 30.0, 'dt': 0.002}],
                'errors': ['tactical', {'name': 'white', 'error_model': 'custom',
                                        'gyro': {'noise_density': 2.0e-4}}],
                'seeds': {'first': 10, 'count': 3}, 'durations': [100.0],
                'estimators': ['rotvec2', {
                    'name': 'arw', 'entry_point': 'montecarlo_estimator:make_estimator',
                    'path': os.path.join(REPOSITORY, 'examples')}]}
    campaign = str(tmp_path / 'campaign.yaml')
    with open(campaign, 'w', encoding='utf-8') as stream:
        yaml.safe_dump(document, stream)
    engines = {'pool': ['--engine', 'processes', '--workers', '2'],
               'dask 1': ['--engine', 'dask', '--workers', '1'],
               'dask 2': ['--engine', 'dask', '--workers', '2']}
    rows = {}
    summaries = {}
    for name, engine in engines.items():
        out = str(tmp_path / name.replace(' ', '_'))
        rows[name] = run_campaign(campaign, out, engine)
        with open(os.path.join(out, 'summary.csv'), 'rb') as stream:
            summaries[name] = stream.read()
    assert len(rows['pool']) == 12 and {row['status'] for row in rows['pool']} == {'ok'}
    for name in ('dask 1', 'dask 2'):
        differing = [(row['key'], field, row[field], other[field])
                     for row, other in zip(rows['pool'], rows[name])
                     for field in row if row[field] != other[field]]
        assert not differing, (name, differing)
        assert summaries[name] == summaries['pool'], name


#: Runs the command in this interpreter and prints the heavy modules its process imported.
IMPORTED = """
import json, sys
from quat_ref_node.cli import main
status = main(sys.argv[1:])
print(json.dumps([status, sorted(name for name in ('scipy.signal', 'scipy.stats')
                                  if name in sys.modules)]))
"""


def test_the_command_process_does_not_import_what_only_the_workers_need(tmp_path):
    """scipy.stats (seconds of imports) is needed nowhere; scipy.signal only on the workers."""
    document = {'motions': [{'name': 'coning', 'model': 'coning', 'alpha': 0.02,
                             'omega': 30.0, 'dt': 0.01}],
                'errors': ['tactical'], 'seeds': [0, 1], 'durations': [1.0],
                'estimators': ['rotvec2']}
    campaign = str(tmp_path / 'campaign.yaml')
    with open(campaign, 'w', encoding='utf-8') as stream:
        yaml.safe_dump(document, stream)
    completed = subprocess.run(
        [sys.executable, '-c', IMPORTED, 'montecarlo', campaign, '--out',
         str(tmp_path / 'results'), '--engine', 'processes', '--workers', '1'],
        capture_output=True, text=True, timeout=600)
    assert completed.returncode == 0, completed.stderr
    status, imported = json.loads(completed.stdout.splitlines()[-1])
    assert status == 0 and imported == [], (imported, completed.stderr)
