"""
``quat_ref`` stopped by SIGINT or SIGTERM leaves no unfinished file; a bug is exit status 3.

The subprocess tests signal a real ``quat_ref increments --out`` once its temporary file has
data in it; the in-process tests send SIGTERM to this process from inside the first write of
every command that writes a file.
"""

import glob
import os
import signal
import subprocess
import sys
import time

from child_process import child_report
import pytest
from quat_ref_node.cli import main
from quat_ref_node.formats import files
from quat_ref_node.formats.bags import write_bag
from quat_ref_node.parameters import resolve
from wrapped_file import WrappedFile

QUAT_REF = os.path.join(os.path.dirname(sys.executable), 'quat_ref')
#: Far more ticks than are written before the signal arrives (about 7 GB of npy).
LONG_RUN = ['increments', '--count', '100000000', '--dt', '0.001']
#: Generous: the interpreter starts and imports numpy first, on a loaded machine.
START_TIMEOUT = 120.0


def wait_for_temporary_file(process: subprocess.Popen, folder: str, name: str) -> str:
    """Return the path of ``.NAME*.part`` in ``folder`` once it holds data."""
    deadline = time.monotonic() + START_TIMEOUT
    while True:
        found = [p for p in glob.glob(os.path.join(folder, f'.{name}*part'))
                 if os.path.getsize(p) > 0]
        if found:
            return found[0]
        if process.poll() is not None or time.monotonic() > deadline:
            process.kill()
            _, stderr = process.communicate()
            raise AssertionError(f'no temporary file with data: {child_report(process, stderr)}')
        time.sleep(0.01)  # polling interval of the condition above, not a synchronization


@pytest.mark.parametrize('file_format', ['npy', 'csv'])
@pytest.mark.parametrize('number', [signal.SIGTERM, signal.SIGINT])
def test_signal_removes_the_unfinished_output(tmp_path, file_format, number):
    """The temporary file is removed, the exit status is 128 + signal, with one line why."""
    out = tmp_path / f'ticks.{file_format}'
    process = subprocess.Popen([QUAT_REF, *LONG_RUN, '--format', file_format, '--out',
                                str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    wait_for_temporary_file(process, str(tmp_path), out.name)
    process.send_signal(number)
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 128 + number, child_report(process, stderr)
    assert stderr == (f'quat_ref increments: stopped by signal {int(number)} '
                      f'({signal.Signals(number).name}); files not finished were removed\n')
    assert stdout == ''
    assert os.listdir(tmp_path) == []


class SignallingStream(WrappedFile):
    """An output file whose first write sends SIGTERM to this process, as ``kill`` would."""

    def __init__(self, stream, sent: list) -> None:
        """Wrap ``stream``; append its name to ``sent`` when the signal goes out."""
        super().__init__(stream)
        self._sent = sent

    def write(self, data):
        """Send SIGTERM once, then write."""
        if not self._sent:
            self._sent.append(self._stream.name)
            os.kill(os.getpid(), signal.SIGTERM)
        return self._stream.write(data)


class UnhandledSignal(Exception):
    """SIGTERM reached the test's own handler: quat_ref had none installed."""


@pytest.fixture
def sigterm_reaches_the_test():
    """Make a SIGTERM that quat_ref does not handle fail the test instead of killing pytest."""
    def fail(number, frame):
        raise UnhandledSignal(f'signal {number} was not handled by quat_ref')

    previous = signal.signal(signal.SIGTERM, fail)
    yield
    signal.signal(signal.SIGTERM, previous)


@pytest.fixture(scope='module')
def small_bag(tmp_path_factory):
    """Return a short quat_ref bag to evaluate."""
    path = str(tmp_path_factory.mktemp('bag') / 'bag')
    write_bag(resolve({'dt': 0.01, 'duration': 1.0}), path)
    return path


@pytest.mark.parametrize('command', [
    ['increments', '--dt', '0.1', '--count', '50000', '--out', '{out}/ticks.csv'],
    ['increments', '--dt', '0.1', '--count', '50000', '--format', 'npy', '--out',
     '{out}/ticks.npy'],
    ['evaluate', '{bag}', '--estimate', '/truth/pose', '--report', '{out}/report.json'],
    ['evaluate', '{bag}', '--estimate', '/truth/pose', '--plot', '{out}/error.png'],
    ['bench', '--model', 'coning', '--dt', '0.01', '--duration', '1', '--algorithms',
     'rotvec1', '--plot', '{out}/bench.png'],
    ['plot', '--dt', '0.1', '--duration', '10', '--figure', 'quasi', '--out', '{out}/fig.png'],
])
def test_every_writer_removes_its_file_when_stopped(capsys, monkeypatch, tmp_path, small_bag,
                                                    sigterm_reaches_the_test, command):
    """SIGTERM while any command writes its file: exit 143, no file, no temporary file."""
    out = tmp_path / 'out'
    out.mkdir()
    sent = []
    real_fdopen = os.fdopen
    monkeypatch.setattr(files.os, 'fdopen',
                        lambda *args, **kwargs: SignallingStream(real_fdopen(*args, **kwargs),
                                                                 sent))
    status = main([part.format(out=out, bag=small_bag) for part in command])
    err = capsys.readouterr().err
    assert len(sent) == 1, 'the command wrote nothing'
    assert status == 143, err
    assert err.endswith(f'quat_ref {command[0]}: stopped by signal 15 (SIGTERM); files not '
                        'finished were removed\n')
    assert os.listdir(out) == []


def test_an_unexpected_exception_is_exit_status_3_with_its_traceback(capsys, monkeypatch,
                                                                     small_bag):
    """A bug in a handler is reported as one, and never as status 1 (evaluate: threshold)."""
    from quat_ref_node.cli import evaluate

    def broken(args):
        raise RuntimeError('a bug for the test')

    monkeypatch.setattr(evaluate, 'run', broken)
    status = main(['evaluate', small_bag, '--estimate', '/truth/pose', '--threshold-deg', '1'])
    err = capsys.readouterr().err
    assert status == 3
    assert 'Traceback (most recent call last)' in err and 'RuntimeError: a bug for the test' in err
    assert 'quat_ref evaluate: internal error: this is a bug in quat_ref_node' in err


@pytest.mark.parametrize('command', ['increments', 'bag', 'evaluate', 'bench', 'plot'])
def test_help_documents_the_exit_statuses(capsys, command):
    """Every command's --help says what 2, 3, 130 and 143 mean."""
    with pytest.raises(SystemExit):
        main([command, '--help'])
    text = ' '.join(capsys.readouterr().out.split())
    for phrase in ('2 for a usage or input error', '3 for an internal error', '130 or 143'):
        assert phrase in text, command
