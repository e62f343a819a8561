"""Files written safely: atomically, removed on a stop signal, with clear errors (no ROS)."""

import contextlib
import errno
import os
import tempfile
from typing import IO, Iterator, Optional

from ..core.errors import QuatRefError, quoted
from ..signals import StopSignals


class OutputError(QuatRefError):
    """A file cannot be written; the message names it, says why and what to do."""


def file_name(path: str) -> str:
    """
    Return how plots and reports name an input file or folder: its name, not its path here.

    A figure or a report drawn on one machine names no folder of it (``/home/me/...``).

    :param path: the file or folder, as given.
    """
    return os.path.basename(os.path.normpath(path))


def mount_point(path: str) -> str:
    """
    Return the mount point of the file system that holds (or would hold) ``path``.

    :param path: a file or folder, which need not exist.
    """
    folder = os.path.abspath(path)
    while not os.path.exists(folder):
        folder = os.path.dirname(folder)
    while not os.path.ismount(folder):
        folder = os.path.dirname(folder)
    return folder


def write_failure(path: str, code: Optional[int], reason: str) -> str:
    """
    Return why writing ``path`` failed and what to do, for an error message.

    :param path: the file or folder being written.
    :param code: the ``errno`` of the failure, or None.
    :param reason: the system's description of it.
    """
    where = mount_point(path)
    explained = {
        errno.ENOSPC: f'no space left on {where}; free some space there or write elsewhere',
        errno.EDQUOT: f'disk quota exceeded on {where}; free some space there or write '
                      'elsewhere',
        errno.EROFS: f'{where} is mounted read-only; write elsewhere',
        errno.EIO: f'input/output error on {where} (a failing disk or a lost network '
                   'mount?); check the device, or write elsewhere',
    }
    return explained.get(code, f'{reason}; check the path, or write elsewhere')


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_output(path: str, binary: bool = False) -> Iterator[IO]:
    """
    Write to a temporary file beside ``path`` and rename it into place only on success.

    A failed write, an exception or a stop signal (SIGINT, SIGTERM under ``quat_ref``) leaves
    nothing behind, and never a half-written ``path``.

    :param path: the final file.
    :param binary: open in binary mode.
    :raises OutputError: if the file cannot be created or written (no space, read-only ...).
    """
    directory = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(directory):
        raise OutputError(f'cannot write {quoted(path)}: folder {quoted(directory)} does not '
                          'exist')
    if os.path.isdir(path):
        raise OutputError(f'cannot write {quoted(path)}: it is a folder; give a file name')
    signals = StopSignals.current()
    temporary = None
    try:
        # A signal must not fall between creating the file and knowing its name.
        with signals.polled():
            try:
                handle, temporary = tempfile.mkstemp(
                    dir=directory, prefix='.' + os.path.basename(path), suffix='.part')
            except OSError as error:
                raise OutputError(f'cannot write {quoted(path)}: {error.strerror} in '
                                  f'{quoted(directory)}') from None
        with os.fdopen(handle, 'wb' if binary else 'w', encoding=None if binary else 'utf-8',
                       newline=None if binary else '') as stream:
            signals.raise_if_stopped()
            os.fchmod(handle, 0o666 & ~_current_umask())  # mkstemp's 0600 is for secrets
            yield stream
        os.replace(temporary, path)
    except OSError as error:
        _remove(temporary)
        raise OutputError(f'cannot write {quoted(path)}: '
                          + write_failure(path, error.errno, error.strerror)) from None
    except BaseException:
        _remove(temporary)
        raise


def _remove(path: Optional[str]) -> None:
    if path is not None:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)
