"""
SIGINT and SIGTERM as requests to stop, for the ``quat_ref`` commands and the nodes alike.

No ROS imports. A command lets the first signal raise :class:`Stopped` where it runs, so that
every ``with`` block and ``finally`` clause cleans up; work that stops itself at a safe point
(a bag, a node's tick loop) polls instead, or is called back. Later signals never raise, so
that no clean-up is cut short.
"""

import contextlib
import signal
import threading
from types import FrameType
from typing import Any, Callable, ClassVar, Dict, Iterator, Optional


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
    The one handler of SIGINT and SIGTERM while a command or a node runs.

    The first signal raises :class:`Stopped` wherever the command is, so ``with`` blocks and
    ``finally`` clauses run: :func:`~quat_ref_node.formats.files.atomic_output` removes its
    temporary file, the bag writer its staging folder. Inside :meth:`polled` the signal only
    sets :attr:`number`, for work that stops itself at a safe point (``quat_ref bag`` finalizes
    a shorter bag). With ``on_first`` nothing ever raises: the first signal calls it, every
    later one ``on_again`` (a node ends its run, then skips its waits). Otherwise later
    signals are ignored, so that no clean-up is cut short.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)
    #: The installed instance, if a command runs.
    active: ClassVar[Optional['StopSignals']] = None

    def __init__(self, on_first: Optional[Callable[[], None]] = None,
                 on_again: Callable[[], None] = lambda: None) -> None:
        """
        Install nothing yet.

        :param on_first: called by the first signal instead of raising :class:`Stopped`.
        :param on_again: called by every later signal, when ``on_first`` is given.
        """
        self.number: Optional[int] = None
        self.on_first = on_first
        self.on_again = on_again
        self._polling = 0
        self._previous: Dict[int, Any] = {}
        self._outer: Optional[StopSignals] = None
        #: A handler runs; a signal now only marks that it came (see :meth:`_handle`).
        self._handling = False
        self._again = False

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
        # Python runs a handler between two bytecodes of the main thread, inside another
        # handler too: a callback run there would wait forever for a lock (an Event's) that the
        # interrupted callback holds. A signal during a callback is kept for after it instead.
        if self._handling:
            self._again = True
            return
        first = self.number is None
        if first:
            self.number = number
        if self.on_first is None:
            if first and not self._polling:
                raise Stopped(number)
            return
        callback = self.on_first if first else self.on_again
        while True:
            self._handling = True
            try:
                callback()
            finally:
                self._handling = False
            # A signal after this look runs its own handler: no callback holds a lock then.
            if not self._again:
                return
            self._again = False
            callback = self.on_again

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
        """Raise :class:`Stopped` for a signal that arrived while polled (never with callbacks)."""
        if self.number is not None and self.on_first is None:
            raise Stopped(self.number)
