"""
What a failed assertion on a child process shows: its command, exit status and stderr.

Imported by the tests that start processes; not a test module itself.
"""

import subprocess
import threading
from typing import Callable, IO, List, Optional, Union

#: The most of a child's stderr a failure message quotes, characters (its end: the cause).
STDERR_CHARACTERS = 6000


def child_report(child: Union[subprocess.Popen, subprocess.CompletedProcess],
                 stderr: Optional[str] = None) -> str:
    """
    Return the command, the exit status and the stderr of ``child``, for an assertion message.

    :param child: a process that has ended (its ``returncode`` set) or a ``subprocess.run``
        result.
    :param stderr: what the child wrote on stderr; default: ``child.stderr`` (a run's result).
    """
    text = child.stderr if stderr is None else stderr
    if not isinstance(text, str):
        text = '' if text is None else bytes(text).decode(errors='replace')
    if len(text) > STDERR_CHARACTERS:
        text = f'[... {len(text) - STDERR_CHARACTERS} characters cut]' + text[-STDERR_CHARACTERS:]
    command = ' '.join(str(word) for word in child.args)
    return f'{command!r} exited with status {child.returncode}; its stderr:\n{text}'


class LineReader:
    """Collect a child's output lines in a thread; wait for a condition on them, bounded."""

    def __init__(self, stream: IO[str]) -> None:
        """
        Start reading ``stream`` to its end.

        :param stream: a text-mode pipe of a child (``stdout=PIPE`` or ``stderr=PIPE``).
        """
        self.lines: List[str] = []
        self._changed = threading.Condition()
        self._ended = False
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream: IO[str]) -> None:
        for line in stream:
            with self._changed:
                self.lines.append(line)
                self._changed.notify_all()
        with self._changed:
            self._ended = True
            self._changed.notify_all()

    def wait_until(self, done: Callable[[List[str]], bool], timeout_s: float) -> bool:
        """
        Wait until ``done(lines)`` holds, the stream has ended, or the timeout; return ``done``.

        :param done: the condition on the lines read so far.
        :param timeout_s: the bound, s.
        """
        with self._changed:
            self._changed.wait_for(lambda: done(self.lines) or self._ended, timeout=timeout_s)
            return done(self.lines)

    def text(self, timeout_s: float) -> str:
        """
        Return everything read, once the stream has ended (the child closed it) or the timeout.

        :param timeout_s: the bound, s.
        """
        self._thread.join(timeout=timeout_s)
        with self._changed:
            return ''.join(self.lines)
