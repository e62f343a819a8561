"""
``quat_ref montecarlo`` stopped by Ctrl-C, on both engines, then run again.

Each test starts a real command in its own session, waits until the first run's result file
is in the results folder, and sends SIGINT to the whole process group, as a terminal's Ctrl-C
does (the workers receive it too). The command must exit 130 without a traceback, leave only
complete result files and no process behind; the rerun computes the missing runs only and
ends with every run once.
"""

import csv
import json
import os
import signal
import subprocess
import sys
import time

from child_process import child_report
import psutil
import pytest
import yaml

QUAT_REF = os.path.join(os.path.dirname(sys.executable), 'quat_ref')
#: Generous: the interpreter starts, imports numpy and starts the workers, on a loaded machine.
START_TIMEOUT = 180.0
#: Runs in the campaign: far more than finish between the first result and the signal.
SEEDS = 8
ESTIMATORS = ['rotvec1', 'rotvec2']
RUNS = SEEDS * len(ESTIMATORS)


def write_campaign(folder) -> str:
    """Write a campaign of RUNS runs of a few tenths of a second each; return its path."""
    document = {'motions': [{'name': 'coning', 'model': 'coning', 'alpha': 0.02,
                             'omega': 30.0, 'dt': 0.001}],
                'errors': ['tactical'],
                'seeds': {'first': 0, 'count': SEEDS}, 'durations': [10.0],
                'estimators': ESTIMATORS, 'checkpoints': 10}
    path = os.path.join(folder, 'campaign.yaml')
    with open(path, 'w', encoding='utf-8') as stream:
        yaml.safe_dump(document, stream)
    return path


def result_files(out: str) -> list:
    """Return the names of the result files (not the temporary ones) in the runs folder."""
    runs = os.path.join(out, 'runs')
    if not os.path.isdir(runs):
        return []
    return sorted(name for name in os.listdir(runs) if name.endswith('.json')
                  and not name.startswith('.'))


def wait_for_first_result(process: subprocess.Popen, out: str) -> None:
    """Return once the results folder holds a run's file; fail if the command ends first."""
    deadline = time.monotonic() + START_TIMEOUT
    while not result_files(out):
        if process.poll() is not None or time.monotonic() > deadline:
            process.kill()
            _, stderr = process.communicate()
            raise AssertionError(f'no result file appeared: {child_report(process, stderr)}')
        time.sleep(0.01)  # polling interval of the condition above, not a synchronization


def command(campaign: str, out: str, engine: list) -> list:
    """Return the command line of the campaign on an engine, 2 workers, CSV tables."""
    return [QUAT_REF, 'montecarlo', campaign, '--out', out, '--workers', '2',
            '--format', 'csv', *engine]


@pytest.mark.parametrize('engine', [['--engine', 'dask'], ['--engine', 'processes']],
                         ids=['dask', 'processes'])
def test_ctrl_c_stops_cleanly_and_a_rerun_computes_only_the_missing_runs(tmp_path, engine):
    """Exit 130, no traceback, whole files, no process left; the rerun completes the set."""
    campaign = write_campaign(str(tmp_path))
    out = str(tmp_path / 'results')
    process = subprocess.Popen(command(campaign, out, engine), stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, start_new_session=True)
    wait_for_first_result(process, out)
    descendants = psutil.Process(process.pid).children(recursive=True)
    assert descendants, 'no worker process was started'
    os.killpg(process.pid, signal.SIGINT)  # the session's leader: its group is the command's
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, child_report(process, stderr)
    assert 'Traceback' not in stderr, stderr
    assert 'quat_ref montecarlo: stopped by signal 2 (SIGINT)' in stderr, stderr
    # A child that outlives the command is a leak; the survivors of a short wait are listed.
    gone, alive = psutil.wait_procs(descendants, timeout=5)
    assert not alive, [(child.pid, child.name()) for child in alive]

    runs = os.path.join(out, 'runs')
    names = os.listdir(runs)
    assert not [name for name in names if name.startswith('.')], names  # temporary files
    kept = {}
    for name in names:
        with open(os.path.join(runs, name), encoding='utf-8') as stream:
            row = json.load(stream)['result']['row']  # a half-written file would not parse
        assert row['status'] == 'ok' and f'{row["key"]}.json' == name
        kept[name] = os.stat(os.path.join(runs, name)).st_mtime_ns
    assert 0 < len(kept) < RUNS, f'{len(kept)} of {RUNS} runs done: the signal came too late'

    again = subprocess.run(command(campaign, out, engine), capture_output=True, text=True,
                           timeout=600)
    assert again.returncode == 0, child_report(again)
    assert (f'{RUNS} runs, {len(kept)} already in {out}, {RUNS - len(kept)} to compute'
            in again.stderr), again.stderr
    assert f'{RUNS - len(kept)} runs computed' in again.stderr, again.stderr
    assert sorted(os.listdir(runs)) == result_files(out) and len(result_files(out)) == RUNS
    for name, modified in kept.items():  # the stored runs were not computed again
        assert os.stat(os.path.join(runs, name)).st_mtime_ns == modified
    with open(os.path.join(out, 'runs.csv'), encoding='utf-8', newline='') as stream:
        rows = list(csv.DictReader(stream))
    keys = [row['key'] for row in rows]
    statuses = {row['status'] for row in rows}
    assert len(keys) == RUNS and len(set(keys)) == RUNS and statuses == {'ok'}
    assert {f'{key}.json' for key in keys} == set(result_files(out))
