"""
A full or failing disk while ``quat_ref`` writes: exit status 2, a clear message, nothing left.

Failures are simulated in-process (a file that runs out of room, SQLite's "database or disk is
full") and also produced for real on a 1 MiB tmpfs, which the tests mount (they run as root,
as CI does).
"""

import errno
import os
import pathlib
import sqlite3
import subprocess
import sys

import pytest
from quat_ref_node.cli import main
from quat_ref_node.formats import bag_storage
from quat_ref_node.formats.files import mount_point
from wrapped_file import WrappedFile

QUAT_REF = os.path.join(os.path.dirname(sys.executable), 'quat_ref')
#: A bag of 6000 ticks: about 4 MB.
BAG = ['bag', '--dt', '0.01', '--duration', '60']


class Room:
    """The bytes left on a simulated disk."""

    def __init__(self, left: int) -> None:
        """Start with ``left`` bytes."""
        self.left = left

    def take(self, size: int) -> None:
        """Use ``size`` bytes, or raise ENOSPC as a full disk does."""
        if size > self.left:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.left -= size


class FileOnFullDisk(WrappedFile):
    """A file opened for writing on a disk with little room left."""

    def __init__(self, stream, room: Room) -> None:
        """Wrap ``stream``."""
        super().__init__(stream)
        self._room = room

    def write(self, data):
        """Write, while there is room."""
        self._room.take(len(data))
        return self._stream.write(data)


@pytest.fixture
def disk_with_room(monkeypatch):
    """Return a function that leaves N bytes for every file opened for writing by a Path."""
    def leave(size: int) -> None:
        room = Room(size)
        real_open = pathlib.Path.open

        def open_on_full_disk(path, mode='r', *args, **kwargs):
            stream = real_open(path, mode, *args, **kwargs)
            return stream if set(mode).isdisjoint('wxa+') else FileOnFullDisk(stream, room)
        monkeypatch.setattr(pathlib.Path, 'open', open_on_full_disk)
    return leave


def run(capsys, *argv: str):
    """Run ``quat_ref`` in-process; return (status, stdout, stderr)."""
    status = main(list(argv))
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def assert_no_space_error(status: int, err: str, out: str, folder) -> None:
    """Exit 2, the message names the bag and the file system, and nothing is left."""
    assert status == 2, err
    assert err.startswith(f'quat_ref bag: error: cannot write the bag {out} (nothing was '
                          f'kept): no space left on {mount_point(str(folder))}; free some '
                          'space there or write elsewhere'), err
    assert 'Traceback' not in err and err.count('\n') == 1
    assert os.listdir(folder) == []


@pytest.mark.parametrize('room', [0, 1000, 1_000_000])
def test_mcap_bag_on_a_full_disk(capsys, tmp_path, disk_with_room, room):
    """The disk fills at the header, in the schemas, between chunks: a clear error."""
    out = str(tmp_path / 'full')
    disk_with_room(room)
    status, _, err = run(capsys, *BAG, '--out', out)
    assert_no_space_error(status, err, out, tmp_path)


def sqlite_full() -> sqlite3.OperationalError:
    """Return the error SQLite raises when the disk is full."""
    error = sqlite3.OperationalError('database or disk is full')
    error.sqlite_errorcode, error.sqlite_errorname = 13, 'SQLITE_FULL'
    return error


def test_sqlite3_bag_on_a_full_disk(capsys, tmp_path, monkeypatch):
    """The error SQLite raises when the disk fills while inserting ticks: a clear error."""
    def insert_fails(*args, **kwargs):
        raise sqlite_full()
    monkeypatch.setattr(bag_storage.Sqlite3Storage, 'write_rows', insert_fails)
    out = str(tmp_path / 'full')
    status, _, err = run(capsys, *BAG, '--storage', 'sqlite3', '--out', out)
    assert_no_space_error(status, err, out, tmp_path)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_no_room_for_the_metadata(capsys, tmp_path, monkeypatch, storage):
    """The messages fit but metadata.yaml does not: a clear error, nothing left."""
    def no_room(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(pathlib.Path, 'write_text', no_room)
    out = str(tmp_path / 'full')
    status, _, err = run(capsys, *BAG, '--storage', storage, '--out', out)
    assert_no_space_error(status, err, out, tmp_path)


@pytest.mark.parametrize('code, phrase', [
    (errno.EDQUOT, 'disk quota exceeded on'),
    (errno.EIO, 'input/output error on'),
    (errno.EROFS, 'is mounted read-only'),
])
def test_other_storage_failures_say_what_happened(capsys, tmp_path, monkeypatch, code,
                                                  phrase):
    """A quota, an I/O error, a read-only file system: each is named, with what to do."""
    def fails(*args, **kwargs):
        raise OSError(code, os.strerror(code))
    monkeypatch.setattr(bag_storage.McapStorage, 'write_rows', fails)
    out = str(tmp_path / 'failed')
    status, _, err = run(capsys, *BAG, '--out', out)
    assert status == 2 and phrase in err and 'write elsewhere' in err and out in err, err
    assert os.listdir(tmp_path) == []


@pytest.fixture
def tiny_disk(tmp_path):
    """Mount a 1 MiB tmpfs; return its folder."""
    folder = tmp_path / 'disk'
    folder.mkdir()
    mounted = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=1m', 'tmpfs', str(folder)],
                             capture_output=True, text=True)
    assert mounted.returncode == 0, f'cannot mount a tmpfs (run as root): {mounted.stderr}'
    yield folder
    subprocess.run(['umount', str(folder)], check=True)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_bag_on_a_really_full_tmpfs(capsys, tiny_disk, storage):
    """A 4 MB bag on a 1 MiB file system: exit 2, 'no space left on' it, nothing left."""
    out = str(tiny_disk / 'bag')
    status, _, err = run(capsys, *BAG, '--storage', storage, '--out', out)
    assert_no_space_error(status, err, out, tiny_disk)


@pytest.mark.parametrize('file_format', ['npy', 'csv'])
def test_increments_out_on_a_really_full_tmpfs(capsys, tiny_disk, file_format):
    """An increments --out of 72 MB on 1 MiB: exit 2, no file, no temporary file."""
    out = str(tiny_disk / f'ticks.{file_format}')
    status, _, err = run(capsys, 'increments', '--dt', '0.001', '--count', '1000000',
                         '--format', file_format, '--out', out)
    assert status == 2, err
    assert err == (f'quat_ref increments: error: cannot write {out!r}: no space left on '
                   f'{tiny_disk}; free some space there or write elsewhere\n')
    assert os.listdir(tiny_disk) == []


def test_increments_stdout_on_a_really_full_tmpfs(tiny_disk):
    """CSV on standard output redirected to a full file system: exit 2, one line why."""
    with open(tiny_disk / 'ticks.csv', 'w', encoding='utf-8') as stdout:
        result = subprocess.run([QUAT_REF, 'increments', '--dt', '0.001', '--count', '1000000'],
                                stdout=stdout, stderr=subprocess.PIPE, text=True, timeout=120)
    assert result.returncode == 2, result.stderr
    assert result.stderr == ('quat_ref increments: error: cannot write the standard output: '
                             'No space left on device; redirect it elsewhere, or give --out '
                             'PATH\n')
