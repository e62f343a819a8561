"""The one time order of ticks and the sensor's messages, against a sort written out here."""

import numpy
import pytest
from quat_ref_node.formats.time_order import time_order_events, time_order_runs, TimedRows


def python_events(tick_times, message_times):
    """Return the events by a stable sort on (time, kind), deliveries grouped by time."""
    items = sorted([(t, 0, i) for i, t in enumerate(tick_times)]
                   + [(t, 1, j) for j, t in enumerate(message_times)])
    events = []
    for time, kind, index in items:
        if kind and events and events[-1][0] and message_times[events[-1][2] - 1] == time:
            events[-1][2] = index + 1
        else:
            events.append([bool(kind), index, index + 1])
    return [tuple(event) for event in events]


@pytest.mark.parametrize('seed', range(20))
def test_the_events_are_those_of_a_stable_sort(seed):
    """Ticks first at a tie; one event per delivery time; every row once, in order."""
    rng = numpy.random.default_rng(seed)
    ticks = numpy.cumsum(rng.integers(1, 4, rng.integers(0, 30))).astype(numpy.int64)
    messages = numpy.sort(rng.integers(0, 90, rng.integers(0, 40))).astype(numpy.int64)
    is_messages, starts, stops = time_order_events(ticks, messages)
    assert list(zip(is_messages.tolist(), starts.tolist(), stops.tolist())) == python_events(
        ticks.tolist(), messages.tolist())
    rows = TimedRows(ticks, [('a', numpy.arange(len(ticks), dtype=numpy.uint8)[:, None])])
    sent = TimedRows(messages, [('b', numpy.arange(len(messages), dtype=numpy.uint8)[:, None])])
    runs = list(time_order_runs(rows, sent))
    assert all(kind != following for (kind, _), (following, _) in zip(runs, runs[1:]))
    times = numpy.concatenate([run.times for _, run in runs]) if runs else numpy.zeros(0)
    assert numpy.array_equal(times, numpy.sort(numpy.concatenate((ticks, messages))))
