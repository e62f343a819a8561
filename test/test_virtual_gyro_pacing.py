"""The virtual gyro's pacing on a fake steady clock: absolute deadlines, late but never lost."""

import threading

import numpy
import pytest
from quat_ref_node.pacing import late_tolerance_ns, LatenessStats, Pacer

DT_NS = 10_000_000


class FakeTime:
    """A steady clock that only moves when someone waits or works."""

    def __init__(self, start_ns: int = 5_000_000_000) -> None:
        """
        Start the clock.

        :param start_ns: the initial reading, ns.
        """
        self.now_ns = start_ns
        self.waits = []

    def clock(self) -> int:
        """Return the current reading, ns."""
        return self.now_ns

    def advance(self, ns: int) -> None:
        """
        Let ``ns`` pass (work being done).

        :param ns: the time, ns.
        """
        self.now_ns += ns


class FakeStop:
    """A stop event whose waits advance the fake clock instead of sleeping."""

    def __init__(self, time: FakeTime, stop_at_ns: int = -1) -> None:
        """
        Wrap the fake clock.

        :param time: the fake clock.
        :param stop_at_ns: set the event once the clock reaches this reading (-1: never).
        """
        self.time = time
        self.stop_at_ns = stop_at_ns

    def is_set(self) -> bool:
        """Return True once the stop time has come."""
        return 0 <= self.stop_at_ns <= self.time.now_ns

    def wait(self, timeout_s: float) -> bool:
        """
        Advance the clock by the timeout (rounded to ns) or to the stop time.

        :param timeout_s: the requested sleep, s.
        """
        self.time.waits.append(timeout_s)
        target = self.time.now_ns + round(timeout_s * 1e9)
        if self.stop_at_ns >= 0:
            target = min(target, max(self.stop_at_ns, self.time.now_ns))
        self.time.now_ns = target
        return self.is_set()


def emit_ticks(pacer: Pacer, time: FakeTime, stop, ticks: int,
               work_ns=lambda tick: 0) -> list:
    """
    Run the node's loop: wait for each tick, then "publish" it (taking ``work_ns(tick)``).

    :param pacer: the pacer under test, on ``time``.
    :param time: the fake clock.
    :param stop: the stop event.
    :param ticks: the number of ticks to try.
    :param work_ns: the time the publishing of each tick takes, ns.
    :returns: ``(tick, emission time)`` pairs.
    """
    emitted = []
    for tick in range(1, ticks + 1):
        if not pacer.wait_for(tick, stop):
            break
        emitted.append((tick, pacer.clock()))
        time.advance(work_ns(tick))
    return emitted


def test_wall_deadlines_are_exact_integers_from_the_start():
    """Real time: tick n is due at origin + n dt exactly, even after 10^12 ticks."""
    time = FakeTime()
    pacer = Pacer(DT_NS, 1.0, clock=time.clock)
    origin = pacer.start(0)
    assert origin == time.now_ns
    assert pacer.deadline_ns(7) == origin + 7 * DT_NS
    assert pacer.deadline_ns(10**12) == origin + 10**12 * DT_NS


def test_on_time_ticks_are_emitted_at_their_deadlines_and_none_is_late():
    """Without work each tick is emitted exactly at its deadline."""
    time = FakeTime()
    pacer = Pacer(DT_NS, 1.0, clock=time.clock)
    origin = pacer.start(0)
    emitted = emit_ticks(pacer, time, FakeStop(time), 50, lambda tick: 300_000)
    assert emitted == [(n, origin + n * DT_NS) for n in range(1, 51)]
    assert pacer.stats.count == 50 and pacer.stats.late == 0 and pacer.stats.max_ns == 0


def test_a_stall_makes_ticks_late_but_none_is_skipped_or_repeated():
    """A 35 ms stall at tick 3: ticks 4-6 go out late at once, tick 7 is on time again."""
    time = FakeTime()
    pacer = Pacer(DT_NS, 1.0, clock=time.clock)
    origin = pacer.start(0)
    emitted = emit_ticks(pacer, time, FakeStop(time), 10,
                         lambda tick: 35_000_000 if tick == 3 else 0)
    assert [tick for tick, _ in emitted] == list(range(1, 11))
    stall_end = origin + 3 * DT_NS + 35_000_000
    times = dict(emitted)
    assert times[4] == times[5] == times[6] == stall_end
    assert times[7] == origin + 7 * DT_NS
    # Lateness 25, 15, 5 ms, all above the 1 ms tolerance.
    assert pacer.stats.late == 3 and pacer.stats.max_ns == 25_000_000


def test_late_tolerance_is_half_a_period_up_to_1_ms():
    """10 Hz and 100 Hz ticks may be 1 ms late, 1 kHz ticks 0.5 ms."""
    assert late_tolerance_ns(100_000_000) == 1_000_000
    assert late_tolerance_ns(10_000_000) == 1_000_000
    assert late_tolerance_ns(1_000_000) == 500_000


def test_sim_multiplier_scales_the_wall_time_between_ticks():
    """At 4 x real time ticks are dt / 4 apart on the steady clock."""
    time = FakeTime()
    pacer = Pacer(DT_NS, 4.0, clock=time.clock)
    origin = pacer.start(0)
    emitted = emit_ticks(pacer, time, FakeStop(time), 8)
    assert emitted == [(n, origin + n * DT_NS // 4) for n in range(1, 9)]


def test_multiplier_zero_never_waits():
    """As fast as possible: no sleep at all, and no lateness is recorded."""
    time = FakeTime()
    pacer = Pacer(DT_NS, 0.0, clock=time.clock)
    pacer.start(0)
    emitted = emit_ticks(pacer, time, FakeStop(time), 100)
    assert len(emitted) == 100 and time.waits == [] and pacer.stats.count == 0


def test_changing_the_multiplier_re_anchors_after_the_last_tick():
    """After a change the next tick is due one new period after the change."""
    time = FakeTime()
    pacer = Pacer(DT_NS, 1.0, clock=time.clock)
    pacer.start(0)
    emit_ticks(pacer, time, FakeStop(time), 3)
    time.advance(2_000_000)
    changed_at = time.now_ns
    pacer.set_multiplier(2.0)
    assert pacer.multiplier == 2.0
    assert pacer.deadline_ns(4) == changed_at + DT_NS // 2
    assert pacer.deadline_ns(6) == changed_at + 3 * DT_NS // 2
    pacer.set_multiplier(0.0)
    assert pacer.deadline_ns(4) is None


def test_stop_ends_the_wait_without_emitting():
    """A stop during the wait for tick 3 returns False; tick 3 is not emitted."""
    time = FakeTime()
    pacer = Pacer(DT_NS, 1.0, clock=time.clock)
    origin = pacer.start(0)
    emitted = emit_ticks(pacer, time, FakeStop(time, stop_at_ns=origin + 25_000_000), 10)
    assert [tick for tick, _ in emitted] == [1, 2]


def test_a_real_stop_event_interrupts_a_long_wait():
    """With the real clock, setting the event ends a 100 s wait at once."""
    pacer = Pacer(100 * 10**9, 1.0)
    pacer.start(0)
    stop = threading.Event()
    timer = threading.Timer(0.05, stop.set)
    timer.start()
    try:
        assert pacer.wait_for(1, stop) is False
    finally:
        timer.cancel()


@pytest.mark.parametrize('seed', [0, 1])
def test_percentiles_match_numpy_to_one_microsecond(seed):
    """The bounded histogram gives the same percentiles as sorting all values, to 1 µs."""
    lateness = numpy.random.default_rng(seed).gamma(2.0, 40_000.0, 20_000).astype(numpy.int64)
    stats = LatenessStats()
    for value in lateness.tolist():
        stats.record(value, 500_000)
    assert stats.count == 20_000
    assert stats.late == int(numpy.count_nonzero(lateness > 500_000))
    assert stats.max_ns == int(lateness.max())
    for percent in (50, 99):
        exact = numpy.percentile(lateness, percent, method='inverted_cdf')
        assert abs(stats.percentile_ns(percent) - exact) <= 1_000
    assert LatenessStats().percentile_ns(50) == 0
