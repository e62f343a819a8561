"""
The per-tick rows and the sensor's messages of a run with a sensor timing, in one time order.

With a sensor timing (docs/timing.md) the truth goes out per tick on the tick grid and the
sensor's messages at their delivery times (:func:`.ros_conversion.serialized_samples`). Both
are in time order within themselves; :class:`TimedRows` holds either kind, and
:func:`time_order_events` orders them into events (a tick, or the messages of one delivery
time), ticks first at a tie, which :func:`time_order_runs` groups into runs of one kind. A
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


def time_order_events(tick_times: NDArray[numpy.int64], message_times: NDArray[numpy.int64]
                      ) -> Tuple[NDArray[numpy.bool_], NDArray[numpy.int64],
                                 NDArray[numpy.int64]]:
    """
    Return the events of ticks and messages in time order: each tick, each delivery's messages.

    An event is one tick, or the messages of one delivery time (a FIFO read's burst); a tick
    comes before the messages of its time.

    :param tick_times: the ticks' times, increasing, ns.
    :param message_times: the messages' times, non-decreasing, ns.
    :returns: per event, in order: whether it is messages, and its first and end row among
        the ticks' or the messages' rows.
    """
    before = numpy.searchsorted(tick_times, message_times, side='right')  # ticks before each
    new = numpy.ones(len(message_times), dtype=bool)
    new[1:] = (message_times[1:] != message_times[:-1]) | (before[1:] != before[:-1])
    firsts = numpy.flatnonzero(new)
    ends = numpy.append(firsts[1:], len(message_times))
    ticks = numpy.arange(len(tick_times))
    # the e-th delivery follows before[e] ticks; tick i follows the deliveries before it
    delivery_places = before[firsts] + numpy.arange(len(firsts))
    tick_places = ticks + numpy.searchsorted(before[firsts], ticks, side='right')
    count = len(tick_times) + len(firsts)
    is_messages = numpy.zeros(count, dtype=bool)
    starts = numpy.empty(count, dtype=numpy.int64)
    stops = numpy.empty(count, dtype=numpy.int64)
    is_messages[delivery_places] = True
    starts[delivery_places], stops[delivery_places] = firsts, ends
    starts[tick_places], stops[tick_places] = ticks, ticks + 1
    return is_messages, starts, stops


def time_order_runs(ticks: TimedRows, messages: TimedRows
                    ) -> Iterator[Tuple[bool, TimedRows]]:
    """
    Yield runs of ticks and of messages, alternating, in time order (ticks first at a tie).

    :param ticks: the per-tick rows, in time order.
    :param messages: the sensor's messages, in time order.
    :returns: ``(is_messages, rows)`` per run: the events of :func:`time_order_events`, those
        of one kind in a row together.
    """
    is_messages, starts, stops = time_order_events(ticks.times, messages.times)
    changes = numpy.flatnonzero(numpy.diff(is_messages.astype(numpy.int8))) + 1
    for first, last in zip(numpy.concatenate(([0], changes)).tolist(),
                           numpy.concatenate((changes, [len(starts)])).tolist()):
        if last > first:
            kind = bool(is_messages[first])
            yield kind, (messages if kind else ticks).cut(int(starts[first]),
                                                          int(stops[last - 1]))
