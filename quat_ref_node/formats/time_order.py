"""
The per-tick rows and the sensor's messages of a run with a sensor timing, in one time order.

With a sensor timing (docs/timing.md) the truth goes out per tick on the tick grid and the
sensor's messages at their delivery times (:func:`.ros_conversion.serialized_samples`). Both
are in time order within themselves; :class:`TimedRows` holds either kind, and
:func:`time_order_runs` interleaves them into runs of one kind, ticks first at a tie. A
message delivered after a block's last tick waits for the next block (:meth:`TimedRows.split`),
so the order holds across blocks. The bag writer and the node use this one order.
"""

from dataclasses import dataclass
from typing import Iterator, List, Tuple

import numpy
from numpy.typing import NDArray

#: Serialized messages per topic key: one row each, in publishing order of the keys.
TopicRows = List[Tuple[str, NDArray[numpy.uint8]]]


@dataclass(frozen=True)
class TimedRows:
    """
    Rows of messages with their times, ns, in time order: one row per time in every topic.

    :param times: when each row goes out (a tick's stamp, a message's delivery time), ns.
    :param rows: ``(topic key, CDR rows)`` pairs, one row per time each.
    """

    times: NDArray[numpy.int64]
    rows: TopicRows

    @classmethod
    def none(cls) -> 'TimedRows':
        """Return no rows."""
        return cls(numpy.zeros(0, dtype=numpy.int64), [])

    def __len__(self) -> int:
        """Return the number of rows."""
        return len(self.times)

    def then(self, later: 'TimedRows') -> 'TimedRows':
        """
        Return these rows followed by ``later``'s (the same topics).

        :param later: rows that follow these in time.
        """
        if not len(self):
            return later
        return TimedRows(numpy.concatenate((self.times, later.times)),
                         [(key, numpy.concatenate((mine, theirs)))
                          for (key, mine), (_, theirs) in zip(self.rows, later.rows)])

    def cut(self, start: int, end: int) -> 'TimedRows':
        """
        Return rows ``start ... end - 1``.

        :param start: the first row.
        :param end: the row after the last.
        """
        return TimedRows(self.times[start:end],
                         [(key, rows[start:end]) for key, rows in self.rows])

    def split(self, last_ns: int) -> Tuple['TimedRows', 'TimedRows']:
        """
        Return the rows at or before ``last_ns``, and those after.

        :param last_ns: the time of the last row of the first part, ns.
        """
        cut = int(numpy.searchsorted(self.times, last_ns, side='right'))
        return self.cut(0, cut), self.cut(cut, len(self))


def time_order_runs(ticks: TimedRows, messages: TimedRows
                    ) -> Iterator[Tuple[bool, TimedRows]]:
    """
    Yield runs of ticks and of messages, alternating, in time order (ticks first at a tie).

    :param ticks: the per-tick rows, in time order.
    :param messages: the sensor's messages, in time order.
    :returns: ``(is_messages, rows)`` per run.
    """
    before = numpy.searchsorted(ticks.times, messages.times, side='right')  # ticks before each
    tick, message = 0, 0
    while message < len(before) or tick < len(ticks):
        tick_end = int(before[message]) if message < len(before) else len(ticks)
        if tick_end > tick:
            yield False, ticks.cut(tick, tick_end)
            tick = tick_end
        if message < len(before):
            message_end = int(numpy.searchsorted(before, before[message], side='right'))
            yield True, messages.cut(message, message_end)
            message = message_end
