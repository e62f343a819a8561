"""
The items of an iterator taken ahead in a thread of their own: the node's ticks, off its deadlines.

The pacing thread (:mod:`.pacing`) takes each tick's messages from a :class:`ReadAhead`, so that
computing and serializing the blocks never delays a deadline.
"""

import collections
import itertools
import threading
from types import TracebackType
from typing import Deque, Generic, Iterator, List, Optional, Type, TypeVar

Item = TypeVar('Item')


class ReadAhead(Generic[Item]):
    """
    The items of an iterator, taken in a thread of their own up to ``capacity`` ahead.

    The pacing thread pops prepared ticks while the next block is computed during its
    sleeps, instead of that computation (milliseconds) delaying the ticks behind it. The
    producer holds the GIL while it computes; the consumer gets it within the interpreter's
    switch interval, so a process that paces sets :data:`.pacing.SWITCH_INTERVAL_S`.

    An exception of the iterator is raised by :meth:`__next__` in its place, after the items
    before it. :meth:`close` (or the end of the ``with`` block) stops the producer, which then
    closes the iterator in its own thread.
    """

    def __init__(self, source: Iterator[Item], capacity: int, name: str = 'read-ahead') -> None:
        """
        Start taking items.

        :param source: the iterator.
        :param capacity: the most items taken and not yet consumed (they are taken in batches
            of an eighth); taking resumes when half of them are left.
        :param name: the producer thread's name.
        """
        self._source = source
        self._capacity = capacity
        self._resume_at = capacity // 2
        self._batch = max(1, capacity // 8)
        self._items: Deque[Item] = collections.deque()
        self._changed = threading.Condition()
        self._consumer_waits = False
        self._closed = False
        self._done = False
        self._error: Optional[Exception] = None
        self._thread = threading.Thread(target=self._produce, name=name, daemon=True)
        self._thread.start()

    def __iter__(self) -> 'ReadAhead[Item]':
        """Return the iterator itself."""
        return self

    def __next__(self) -> Item:
        """Return the next item: at once when it is ready (no lock), else when it is."""
        try:
            item = self._items.popleft()
        except IndexError:
            item = self._wait_for_item()
        if len(self._items) == self._resume_at:
            with self._changed:
                self._changed.notify()
        return item

    def __enter__(self) -> 'ReadAhead[Item]':
        """Return the iterator itself."""
        return self

    def __exit__(self, kind: Optional[Type[BaseException]], value: Optional[BaseException],
                 traceback: Optional[TracebackType]) -> None:
        """
        Stop the producer.

        :param kind: the exception's class, if one ended the block.
        :param value: the exception.
        :param traceback: its traceback.
        """
        self.close()

    def close(self) -> None:
        """Stop taking items and wait for the producer to end (after the batch it takes)."""
        with self._changed:
            self._closed = True
            self._changed.notify_all()
        self._thread.join()

    def _wait_for_item(self) -> Item:
        with self._changed:
            while not self._items:
                if self._done:
                    error, self._error = self._error, None
                    if error is not None:
                        raise error
                    raise StopIteration
                self._consumer_waits = True
                self._changed.wait()
                self._consumer_waits = False
            return self._items.popleft()

    def _produce(self) -> None:
        # In batches (one lock per batch, not per item), each when there is room for it.
        try:
            more = True
            while more:
                with self._changed:
                    while len(self._items) > self._capacity - self._batch and not self._closed:
                        self._changed.wait()
                    if self._closed:
                        break
                batch: List[Item] = []
                try:
                    batch.extend(itertools.islice(self._source, self._batch))
                except Exception as error:  # raised to the consumer after the batch
                    self._error = error
                more = self._error is None and len(batch) == self._batch
                with self._changed:
                    self._items.extend(batch)
                    if self._consumer_waits:
                        self._changed.notify()
        finally:
            close = getattr(self._source, 'close', None)
            if close is not None:
                close()
            with self._changed:
                self._done = True
                self._changed.notify_all()
