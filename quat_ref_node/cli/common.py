"""Shared by the subcommands: options, configuration, progress, stop signals, safe output."""

import argparse
import contextlib
import errno
import os
import signal
import sys
import tempfile
import threading
import time
from types import FrameType
from typing import Any, ClassVar, Dict, IO, Iterator, List, Optional

from . import CommandError
from ..core.models import model_parameter_names, MODELS
from ..parameters import GyroConfig, ignored_parameters, read_params_file, resolve, SPECS


def model_option_names() -> list:
    """Return every model parameter name, over all models, in table order."""
    names = {name for model in MODELS for name in model_parameter_names(model)}
    return [spec.name for spec in SPECS.values() if spec.name in names]


def add_config_options(parser: argparse.ArgumentParser, dt_required: bool = False) -> None:
    """
    Add ``--params``, ``--node-name``, ``--model``, each model parameter and ``--dt``.

    Command-line values override the params file, which overrides the defaults.

    :param parser: the subcommand's parser.
    :param dt_required: True where ``--dt`` must be given unless the params file sets it.
    """
    group = parser.add_argument_group(
        'model', 'The rotation. Values override the params file, which overrides the defaults.')
    group.add_argument('--params', metavar='FILE.yaml',
                       help='ROS 2 params file, as the node reads it (--params-file)')
    group.add_argument('--node-name', default='virtual_gyro', metavar='NAME',
                       help='node whose section of the params file to read (default: '
                            '%(default)s)')
    group.add_argument('--model', choices=sorted(MODELS),
                       help=f'reference model (default: {SPECS["model"].default})')
    for name in model_option_names():
        spec = SPECS[name]
        group.add_argument(f'--{name.replace("_", "-")}', dest=name, type=float, metavar='X',
                           help=f'{spec.description} (default: {spec.default!r})')
    hint = (' (required unless the params file sets dt)' if dt_required
            else f' (default: {SPECS["dt"].default!r})')
    group.add_argument('--dt', type=float, metavar='S',
                       help=f'tick length, s, rounded to integer ns{hint}')


def load_config(args: argparse.Namespace, extra: Optional[Dict[str, Any]] = None,
                dt_required: bool = False) -> GyroConfig:
    """
    Merge defaults, the params file and command-line values, and validate them.

    :param args: parsed arguments with the options of :func:`add_config_options`.
    :param extra: further command-line values (e.g. gravity), None entries ignored.
    :param dt_required: raise if neither the params file nor ``--dt`` sets dt.
    """
    values: Dict[str, Any] = {}
    notes: List[str] = []
    if args.params:
        # As the node does: names it does not declare are ignored, with a note that catches
        # typos; rclpy's own parameters (use_sim_time, qos_overrides...) change nothing here.
        section = read_params_file(args.params, args.node_name)
        notes += [note for note in [section.note()] if note]
        values.update(section.values)
    for name in ['model', 'dt'] + model_option_names():
        if getattr(args, name, None) is not None:
            values[name] = getattr(args, name)
    for name, value in (extra or {}).items():
        if value is not None:
            values[name] = value
    if dt_required and 'dt' not in values:
        raise CommandError('give the tick length with --dt S (or set dt in --params FILE)')
    config = resolve({name: value for name, value in values.items() if name in SPECS})
    ignored = ignored_parameters(values, config.model_name, SPECS)
    if ignored:
        notes.append('ignoring ' + '; '.join(ignored))
    for note in notes:
        print(f'quat_ref: note: {note}', file=sys.stderr)
    return config


class Progress:
    """A one-line progress report on stderr, shown only on a terminal and for long work."""

    def __init__(self, total: int, label: str, stream: Optional[IO[str]] = None,
                 min_seconds: float = 1.0) -> None:
        """
        Start counting.

        :param total: the amount of work, in any unit.
        :param label: what is being done.
        :param stream: where to write (default: the current ``sys.stderr``).
        :param min_seconds: show nothing for work that ends sooner.
        """
        self.total = max(total, 1)
        self.label = label
        # Looked up now, not at import: tests and callers may have replaced sys.stderr.
        self.stream = sys.stderr if stream is None else stream
        self.min_seconds = min_seconds
        self.enabled = self.stream.isatty()
        self.start = time.monotonic()
        self.last = 0.0
        self.shown = False

    def update(self, done: int) -> None:
        """
        Report ``done`` units finished.

        :param done: the units finished so far.
        """
        now = time.monotonic()
        if not self.enabled or now - self.start < self.min_seconds or now - self.last < 0.2:
            return
        self.last = now
        self.shown = True
        fraction = done / self.total
        eta = (now - self.start) * (1.0 - fraction) / max(fraction, 1e-9)
        self.stream.write(f'\r{self.label}: {100.0 * fraction:5.1f} % ({done}/{self.total}), '
                          f'{eta:.0f} s left ')
        self.stream.flush()

    def close(self) -> None:
        """End the line, if one was shown."""
        if self.shown:
            self.stream.write('\n')
            self.stream.flush()


class Stopped(BaseException):
    """
    SIGINT or SIGTERM ended the command; raised where it runs, so that every cleanup runs.

    A BaseException, as KeyboardInterrupt is, so that ``except Exception`` does not swallow it.
    """

    def __init__(self, number: int) -> None:
        """
        Record the signal.

        :param number: the signal number.
        """
        super().__init__(number)
        self.number = number

    @property
    def exit_status(self) -> int:
        """Return 128 + the signal number, as a shell reports a process it ended."""
        return 128 + self.number

    def __str__(self) -> str:
        """Return e.g. ``stopped by signal 15 (SIGTERM)``."""
        return f'stopped by signal {self.number} ({signal.Signals(self.number).name})'


class StopSignals:
    """
    The one handler of SIGINT and SIGTERM while a ``quat_ref`` command runs.

    The first signal raises :class:`Stopped` wherever the command is, so ``with`` blocks and
    ``finally`` clauses run: :func:`atomic_output` removes its temporary file, the bag writer
    its staging folder. Inside :meth:`polled` the signal only sets :attr:`number`, for work
    that stops itself at a safe point (``quat_ref bag`` finalizes a shorter bag). Later signals
    are ignored, so that no cleanup is cut short.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)
    #: The installed instance, if a command runs.
    active: ClassVar[Optional['StopSignals']] = None

    def __init__(self) -> None:
        """Install nothing yet."""
        self.number: Optional[int] = None
        self._polling = 0
        self._previous: Dict[int, Any] = {}
        self._outer: Optional[StopSignals] = None

    @classmethod
    def current(cls) -> 'StopSignals':
        """Return the installed instance, or an idle one that never sees a signal."""
        return cls.active or cls()

    def __enter__(self) -> 'StopSignals':
        """Install the handlers (only the main thread receives signals)."""
        if threading.current_thread() is threading.main_thread():
            for number in self.SIGNALS:
                self._previous[number] = signal.signal(number, self._handle)
        self._outer, StopSignals.active = StopSignals.active, self
        return self

    def __exit__(self, *exc_info: object) -> None:
        """Restore the previous handlers."""
        StopSignals.active = self._outer
        for number, handler in self._previous.items():
            signal.signal(number, handler)

    def _handle(self, number: int, frame: Optional[FrameType]) -> None:
        if self.number is not None:
            return
        self.number = number
        if not self._polling:
            raise Stopped(number)

    @contextlib.contextmanager
    def polled(self) -> Iterator['StopSignals']:
        """Within the block a stop signal only sets :attr:`number`; the caller polls it."""
        self._polling += 1
        try:
            yield self
        finally:
            self._polling -= 1

    def __call__(self) -> bool:
        """Return True once a stop signal arrived."""
        return self.number is not None

    def raise_if_stopped(self) -> None:
        """Raise :class:`Stopped` for a signal that arrived while polled."""
        if self.number is not None:
            raise Stopped(self.number)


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
    :raises CommandError: if the file cannot be created or written (no space, read-only ...).
    """
    directory = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(directory):
        raise CommandError(f'cannot write {path!r}: folder {directory!r} does not exist')
    if os.path.isdir(path):
        raise CommandError(f'cannot write {path!r}: it is a folder; give a file name')
    signals = StopSignals.current()
    temporary = None
    try:
        # A signal must not fall between creating the file and knowing its name.
        with signals.polled():
            try:
                handle, temporary = tempfile.mkstemp(
                    dir=directory, prefix='.' + os.path.basename(path), suffix='.part')
            except OSError as error:
                raise CommandError(f'cannot write {path!r}: {error.strerror} in '
                                   f'{directory!r}') from None
        with os.fdopen(handle, 'wb' if binary else 'w', encoding=None if binary else 'utf-8',
                       newline=None if binary else '') as stream:
            signals.raise_if_stopped()
            os.fchmod(handle, 0o666 & ~_current_umask())  # mkstemp's 0600 is for secrets
            yield stream
        os.replace(temporary, path)
    except OSError as error:
        _remove(temporary)
        raise CommandError(f'cannot write {path!r}: '
                           + write_failure(path, error.errno, error.strerror)) from None
    except BaseException:
        _remove(temporary)
        raise


def _remove(path: Optional[str]) -> None:
    if path is not None:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)
