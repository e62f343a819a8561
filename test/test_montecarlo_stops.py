"""
``quat_ref montecarlo`` stopped by a signal while every worker is inside a stuck estimator.

The estimator (the test's own module) marks a file when a run reaches it and then never
returns. Once a run is stuck, the test sends SIGINT to the command's process group (a
terminal's Ctrl-C) or SIGTERM to the command alone (a service manager): the command must end
with 130 or 143, without a traceback, and leave no process behind, on either engine.
"""

import contextlib
import os
import signal
import subprocess
import sys
import time

import psutil
import pytest
import yaml

QUAT_REF = os.path.join(os.path.dirname(sys.executable), 'quat_ref')
#: Generous: the interpreter starts, imports numpy and starts the workers, on a loaded machine.
START_TIMEOUT = 180.0
#: Far above a stop's few seconds; a command that waits for its stuck runs never ends.
STOP_TIMEOUT = 60.0

STUCK_ESTIMATOR = """
import os
import time


def make_estimator(setup):
    def step(stamps_ns, dtheta, dv, mag):
        marker = os.path.join(setup['options']['folder'], f'stuck-{setup["seed"]}')
        open(marker, 'w').close()
        while True:
            time.sleep(0.1)
    return step
"""


def write_campaign(folder: str) -> str:
    """Write the stuck estimator and a campaign of 4 runs of it; return the campaign's path."""
    with open(os.path.join(folder, 'stuck_estimator.py'), 'w', encoding='utf-8') as stream:
        stream.write(STUCK_ESTIMATOR)
    document = {'motions': [{'name': 'coning', 'model': 'coning', 'alpha': 0.02,
                             'omega': 30.0, 'dt': 0.002}],
                'errors': ['tactical'], 'seeds': {'first': 0, 'count': 4},
                'durations': [0.2],
                'estimators': [{'name': 'stuck', 'entry_point': 'stuck_estimator:make_estimator',
                                'path': folder, 'options': {'folder': folder}}]}
    path = os.path.join(folder, 'campaign.yaml')
    with open(path, 'w', encoding='utf-8') as stream:
        yaml.safe_dump(document, stream)
    return path


def wait_until_stuck(process: subprocess.Popen, folder: str) -> None:
    """Return once a run is inside the stuck estimator; fail if the command ends first."""
    deadline = time.monotonic() + START_TIMEOUT
    while not [name for name in os.listdir(folder) if name.startswith('stuck-')]:
        if process.poll() is not None or time.monotonic() > deadline:
            process.kill()
            raise AssertionError(f'no run reached the estimator: {process.communicate()}')
        time.sleep(0.01)  # polling interval of the condition above, not a synchronization


@pytest.mark.parametrize('engine', [['--engine', 'processes'], ['--engine', 'dask']],
                         ids=['processes', 'dask'])
@pytest.mark.parametrize('number, to_group', [(signal.SIGINT, True), (signal.SIGTERM, False)],
                         ids=['ctrl-c', 'sigterm'])
def test_a_signal_stops_the_command_while_its_estimator_is_stuck(tmp_path, engine, number,
                                                                 to_group):
    """128 + the signal within a minute, no traceback, the stuck workers ended."""
    folder = str(tmp_path)
    command = [QUAT_REF, 'montecarlo', write_campaign(folder), '--out',
               os.path.join(folder, 'results'), '--workers', '2', '--format', 'csv', *engine]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, start_new_session=True)
    descendants = []
    try:
        wait_until_stuck(process, folder)
        descendants = psutil.Process(process.pid).children(recursive=True)
        if to_group:
            os.killpg(process.pid, number)
        else:
            os.kill(process.pid, number)
        try:
            _, stderr = process.communicate(timeout=STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            raise AssertionError(f'still running {STOP_TIMEOUT:g} s after the signal') from None
        assert process.returncode == 128 + number, stderr
        assert 'Traceback' not in stderr, stderr
        assert f'stopped by signal {number} ({signal.Signals(number).name})' in stderr, stderr
        gone, alive = psutil.wait_procs(descendants, timeout=10)
        assert not alive, [(child.pid, child.name()) for child in alive]
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
        for child in descendants:  # a failed test leaves no stuck worker behind
            with contextlib.suppress(psutil.NoSuchProcess):
                child.kill()
