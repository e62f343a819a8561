"""
The virtual gyro's pacing on a fake steady clock: absolute deadlines, late but never lost.

Also the read-ahead of the ticks and the request for real-time priority.
"""

import ctypes
import os
import threading

import numpy
import pytest
from quat_ref_node.nodes.pacing import (late_tolerance_ns, LatenessStats, MARGIN_STEP_NS,
                                        MAX_SLEEP_NS, MAX_SPIN_NS, MAX_SPIN_SHARE, OVERLOAD_NS,
                                        Pacer, raise_thread_priority, restore_normal_priority,
                                        WAKE_QUANTILE, WakeMargin)
from quat_ref_node.nodes.read_ahead import ReadAhead

#: prctl option that reads the calling thread's timer slack (Linux).
PR_GET_TIMERSLACK = 30

DT_NS = 10_000_000


class FakeTime:
    """A steady clock that only moves when someone waits or works (or reads it, if asked)."""

    def __init__(self, start_ns: int = 5_000_000_000, read_step_ns: int = 0) -> None:
        """
        Start the clock.

        :param start_ns: the initial reading, ns.
        :param read_step_ns: how far each reading moves the clock (a spin's clock reads).
        """
        self.now_ns = start_ns
        self.read_step_ns = read_step_ns
        self.reads = 0
        self.waits = []
        #: Called with the number of readings so far at each reading, if set.
        self.on_read = None

    def clock(self) -> int:
        """Return the current reading, ns."""
        self.reads += 1
        self.now_ns += self.read_step_ns
        if self.on_read is not None:
            self.on_read(self.reads)
        return self.now_ns

    def advance(self, ns: int) -> None:
        """
        Let ``ns`` pass (work being done).

        :param ns: the time, ns.
        """
        self.now_ns += ns


class FakeWaker:
    """The pacer's sleep on the fake clock: a wait advances the clock instead of sleeping."""

    def __init__(self, time: FakeTime, stop_at_ns: int = -1, overrun_ns=lambda: 0) -> None:
        """
        Wrap the fake clock.

        :param time: the fake clock.
        :param stop_at_ns: stop the pacer once the clock reaches this reading (-1: never).
        :param overrun_ns: how much later than asked each sleep ends, ns (the OS's wake-up).
        """
        self.time = time
        self.stop_at_ns = stop_at_ns
        self.overrun_ns = overrun_ns
        self.pacer = None

    def wait(self, timeout_s: float) -> bool:
        """
        Advance the clock by the timeout (rounded to ns), or to the stop time and stop.

        :param timeout_s: the requested sleep, s.
        """
        self.time.waits.append(timeout_s)
        target = self.time.now_ns + round(timeout_s * 1e9)
        if 0 <= self.stop_at_ns <= target:
            self.time.now_ns = max(self.stop_at_ns, self.time.now_ns)
            self.pacer.stop()
            return True
        self.time.now_ns = target
        return False

    def sleep(self, timeout_s: float) -> None:
        """
        Advance the clock by the timeout plus the overrun: a short sleep on the clock.

        :param timeout_s: the requested sleep, s.
        """
        self.time.waits.append(timeout_s)
        self.time.now_ns += round(timeout_s * 1e9) + self.overrun_ns()

    def set(self) -> None:  # noqa: A003 (the name threading.Event gives it)
        """Nothing sleeps for real: there is no one to wake."""

    def clear(self) -> None:
        """Nothing to forget."""


def fake_pacer(multiplier: float, stop_at_ns: int = -1, dt_ns: int = DT_NS,
               read_step_ns: int = 0, overrun_ns=lambda: 0):
    """
    Return ``(pacer, time)``: a pacer of ``dt_ns`` ticks on a fake clock.

    :param multiplier: the pacer's speed.
    :param stop_at_ns: the fake clock reading at which the pacer is stopped (-1: never).
    :param dt_ns: the tick length, ns.
    :param read_step_ns: how far each clock reading moves the fake clock, ns.
    :param overrun_ns: how much later than asked each short sleep ends, ns.
    """
    time = FakeTime(read_step_ns=read_step_ns)
    waker = FakeWaker(time, stop_at_ns, overrun_ns)
    pacer = Pacer(dt_ns, multiplier, clock=time.clock, waker=waker, sleep=waker.sleep)
    waker.pacer = pacer
    return pacer, time


def emit_ticks(pacer: Pacer, time: FakeTime, ticks: int, work_ns=lambda tick: 0) -> list:
    """
    Run the node's loop: wait for each tick, then "publish" it (taking ``work_ns(tick)``).

    :param pacer: the pacer under test, on ``time``.
    :param time: the fake clock.
    :param ticks: the number of ticks to try.
    :param work_ns: the time the publishing of each tick takes, ns.
    :returns: ``(tick, emission time)`` pairs.
    """
    emitted = []
    for tick in range(1, ticks + 1):
        if not pacer.wait_for(tick):
            break
        emitted.append((tick, pacer.clock()))
        time.advance(work_ns(tick))
    return emitted


def test_wall_deadlines_are_exact_integers_from_the_start():
    """Real time: tick n is due at origin + n dt exactly, even after 10^12 ticks."""
    pacer, time = fake_pacer(1.0)
    origin = pacer.start(0)
    assert origin == time.now_ns
    assert pacer.deadline_ns(7) == origin + 7 * DT_NS
    assert pacer.deadline_ns(10**12) == origin + 10**12 * DT_NS


def test_on_time_ticks_are_emitted_at_their_deadlines_and_none_is_late():
    """Without work each tick is emitted exactly at its deadline."""
    pacer, time = fake_pacer(1.0)
    origin = pacer.start(0)
    emitted = emit_ticks(pacer, time, 50, lambda tick: 300_000)
    assert emitted == [(n, origin + n * DT_NS) for n in range(1, 51)]
    assert pacer.stats.count == 50 and pacer.stats.late == 0 and pacer.stats.max_ns == 0


def test_a_stall_makes_ticks_late_but_none_is_skipped_or_repeated():
    """A 35 ms stall at tick 3: ticks 4-6 go out late at once, tick 7 is on time again."""
    pacer, time = fake_pacer(1.0)
    origin = pacer.start(0)
    emitted = emit_ticks(pacer, time, 10, lambda tick: 35_000_000 if tick == 3 else 0)
    assert [tick for tick, _ in emitted] == list(range(1, 11))
    stall_end = origin + 3 * DT_NS + 35_000_000
    times = dict(emitted)
    assert times[4] == times[5] == times[6] == stall_end
    assert times[7] == origin + 7 * DT_NS
    # Lateness 25, 15, 5 ms, all above the 1 ms tolerance.
    assert pacer.stats.late == 3 and pacer.stats.max_ns == 25_000_000


@pytest.mark.parametrize('multiplier', [1.0, 2.5])
def test_deliveries_between_ticks_are_emitted_at_their_own_deadlines(multiplier):
    """A sensor timing's deliveries (any model ns) go out exactly then, between the ticks."""
    pacer, time = fake_pacer(multiplier)
    origin = pacer.start(0)
    due = [(True, DT_NS), (False, DT_NS), (False, DT_NS + 3_333_337), (True, 2 * DT_NS),
           (False, 4 * DT_NS - 1), (True, 3 * DT_NS + DT_NS)]
    emitted = []
    for is_tick, model_ns in due:
        assert pacer.wait_for(model_ns // DT_NS) if is_tick else pacer.wait_until(model_ns)
        emitted.append(pacer.clock())
    assert emitted == [origin + round(model_ns / multiplier) for _, model_ns in due]
    assert pacer.stats.count == len(due) and pacer.stats.late == 0


def test_late_tolerance_is_half_a_period_up_to_1_ms():
    """10 Hz and 100 Hz ticks may be 1 ms late, 1 kHz ticks 0.5 ms."""
    assert late_tolerance_ns(100_000_000) == 1_000_000
    assert late_tolerance_ns(10_000_000) == 1_000_000
    assert late_tolerance_ns(1_000_000) == 500_000


def test_sim_multiplier_scales_the_wall_time_between_ticks():
    """At 4 x real time ticks are dt / 4 apart on the steady clock."""
    pacer, time = fake_pacer(4.0)
    origin = pacer.start(0)
    emitted = emit_ticks(pacer, time, 8)
    assert emitted == [(n, origin + n * DT_NS // 4) for n in range(1, 9)]


def test_multiplier_zero_never_waits():
    """As fast as possible: no sleep at all, and no lateness is recorded."""
    pacer, time = fake_pacer(0.0)
    pacer.start(0)
    emitted = emit_ticks(pacer, time, 100)
    assert len(emitted) == 100 and time.waits == [] and pacer.stats.count == 0


def test_a_change_of_multiplier_keeps_the_model_time_reached():
    """2 ms after tick 3 at real time, 2x: tick 4 is due after the remaining 8 ms / 2."""
    pacer, time = fake_pacer(1.0)
    pacer.start(0)
    emit_ticks(pacer, time, 3)
    time.advance(2_000_000)
    changed_at = time.now_ns
    pacer.set_multiplier(2.0)
    assert pacer.multiplier == 2.0
    assert pacer.deadline_ns(4) == changed_at + 4_000_000
    assert pacer.deadline_ns(6) == changed_at + 4_000_000 + DT_NS
    pacer.set_multiplier(0.0)
    assert pacer.deadline_ns(4) is None
    # From unpaced running the next tick is a whole new period away.
    time.advance(7_000_000)
    pacer.set_multiplier(1.0)
    assert pacer.deadline_ns(4) == time.now_ns + DT_NS


def test_a_late_tick_stays_due_at_once_after_a_change():
    """Model time never runs past the next tick: if it is overdue, it is due now."""
    pacer, time = fake_pacer(1.0)
    pacer.start(0)
    emit_ticks(pacer, time, 2)
    time.advance(3 * DT_NS)
    pacer.set_multiplier(0.5)
    assert pacer.deadline_ns(3) == time.now_ns
    assert pacer.deadline_ns(4) == time.now_ns + 2 * DT_NS


@pytest.mark.parametrize('multiplier', [1e-300, 5e-324, 1e-6])
def test_a_tiny_multiplier_waits_without_overflow(multiplier):
    """The smallest multipliers in range make the next tick due "never", without a crash."""
    pacer, time = fake_pacer(multiplier, stop_at_ns=FakeTime().now_ns + 3 * 10**9)
    origin = pacer.start(0)
    assert pacer.deadline_ns(1) >= origin + DT_NS * 10**5
    assert emit_ticks(pacer, time, 2) == []
    assert max(time.waits) <= MAX_SLEEP_NS / 1e9


def test_stop_ends_the_wait_without_emitting():
    """A stop during the wait for tick 3 returns False; tick 3 is not emitted."""
    pacer, time = fake_pacer(1.0, stop_at_ns=FakeTime().now_ns + 25_000_000)
    pacer.start(0)
    emitted = emit_ticks(pacer, time, 10)
    assert [tick for tick, _ in emitted] == [1, 2]
    assert pacer.stopped and not pacer.wait_for(3)


def in_thread(pacer: Pacer, tick: int) -> threading.Thread:
    """
    Return a started thread that waits for ``tick`` and records the result in ``thread.result``.

    :param pacer: the pacer, on the real clock.
    :param tick: the tick to wait for.
    """
    def wait() -> None:
        thread.result = pacer.wait_for(tick)
    thread = threading.Thread(target=wait)
    thread.result = None
    thread.start()
    return thread


def test_a_real_stop_interrupts_a_long_wait():
    """With the real clock, stop() ends a 100 s wait at once."""
    pacer = Pacer(100 * 10**9, 1.0)
    pacer.start(0)
    waiting = in_thread(pacer, 1)
    pacer.stop()
    waiting.join(timeout=30.0)
    assert not waiting.is_alive() and waiting.result is False


@pytest.mark.parametrize('slow', [1e-6, 1e-300])
def test_a_runtime_change_wakes_the_waiting_tick(slow):
    """Waiting at a tiny multiplier, a change to 1e6 x real time emits the tick at once."""
    pacer = Pacer(DT_NS, slow)
    pacer.start(0)
    waiting = in_thread(pacer, 1)
    pacer.set_multiplier(1.0e6)
    waiting.join(timeout=30.0)
    assert not waiting.is_alive() and waiting.result is True
    assert pacer.stats.count == 1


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


def spin_ticks(pacer: Pacer, time: FakeTime, ticks: int) -> list:
    """
    Wait for ticks 1 ... ``ticks``; return ``(tick, emission, deadline, clock readings)`` each.

    The emission is the fake clock when wait_for returns (read without moving it).

    :param pacer: the pacer under test, on ``time``.
    :param time: the fake clock.
    :param ticks: the number of ticks.
    """
    emitted = []
    for tick in range(1, ticks + 1):
        reads = time.reads
        deadline = pacer.deadline_ns(tick)
        if not pacer.wait_for(tick):
            break
        emitted.append((tick, time.now_ns, deadline, time.reads - reads))
    return emitted


def test_sleep_then_spin_never_emits_before_the_deadline_and_mostly_on_it():
    """Sleeps overrun by 0-400 µs: no tick early, the margin's quantile within a reading of it."""
    rng = numpy.random.default_rng(12)
    overruns = iter(rng.gamma(2.0, 40_000.0, 100_000).astype(int).tolist())
    pacer, time = fake_pacer(1.0, dt_ns=1_000_000, read_step_ns=1_000,
                             overrun_ns=lambda: next(overruns))
    origin = pacer.start(0)
    emitted = spin_ticks(pacer, time, 3000)
    assert [tick for tick, *_ in emitted] == list(range(1, 3001))
    assert all(deadline == origin + tick * 1_000_000 for tick, _, deadline, _ in emitted)
    assert all(emission >= deadline for _, emission, deadline, _ in emitted)
    settled = emitted[300:]
    on_time = sum(emission - deadline <= 1_000 for _, emission, deadline, _ in settled)
    assert abs(on_time / len(settled) - WAKE_QUANTILE) <= 0.1
    # The spin is bounded: at most the margin's readings, plus the few of the wait itself.
    assert max(reads for *_, reads in emitted) <= MAX_SPIN_NS // 1_000 + 10
    assert pacer.stats.count == 3000


def test_the_spin_takes_at_most_a_share_of_the_period():
    """Sleeps always 300 µs late at 4 kHz: the margin spins at most a quarter period."""
    pacer, time = fake_pacer(1.0, dt_ns=250_000, read_step_ns=1_000,
                             overrun_ns=lambda: 300_000)
    pacer.start(0)
    emitted = spin_ticks(pacer, time, 500)
    assert len(emitted) == 500
    assert all(emission >= deadline for _, emission, deadline, _ in emitted)
    assert pacer.margin.ns == MAX_SPIN_NS  # it learned the overrun, up to its cap
    assert max(reads for *_, reads in emitted) <= int(250_000 * MAX_SPIN_SHARE) // 1_000 + 10


def test_a_stop_during_the_spin_ends_the_wait_without_emitting():
    """The spin looks at the stop at every clock reading."""
    pacer, time = fake_pacer(1.0, dt_ns=1_000_000, read_step_ns=1_000,
                             overrun_ns=lambda: 0)
    pacer.start(0)
    pacer.margin.ns = 100_000  # spin the last 100 µs
    time.on_read = lambda reads: pacer.stop() if time.now_ns >= pacer.deadline_ns(1) - 50_000 \
        else None
    assert not pacer.wait_for(1)
    assert time.now_ns < pacer.deadline_ns(1) and pacer.stats.count == 0


def test_a_slower_speed_during_the_spin_moves_the_emission_to_the_new_deadline():
    """A change to half speed 50 µs before the deadline: the tick waits for its new one."""
    pacer, time = fake_pacer(1.0, dt_ns=1_000_000, read_step_ns=1_000,
                             overrun_ns=lambda: 0)
    origin = pacer.start(0)
    pacer.margin.ns = 100_000
    changed = []

    def slow_down(reads: int) -> None:
        if not changed and time.now_ns >= origin + 950_000:
            changed.append(time.now_ns)
            pacer.set_multiplier(0.5)
    time.on_read = slow_down
    assert pacer.wait_for(1)
    # About 50 µs of model time were left; at half speed they take about 100 µs.
    moved = pacer.deadline_ns(1)
    assert changed and moved >= origin + 1_000_000 + 40_000
    assert time.now_ns >= moved


@pytest.mark.parametrize('seed', [3, 4])
def test_the_margin_covers_the_quantile_of_the_overruns(seed):
    """Overruns uniform in [0, 150] µs: once settled, WAKE_QUANTILE of them are within it."""
    margin = WakeMargin()
    overruns = numpy.random.default_rng(seed).uniform(0.0, 150_000.0, 40_000).astype(int)
    covered = []
    for overrun in overruns.tolist():
        covered.append(overrun <= margin.ns)
        margin.record(overrun)
    assert abs(numpy.mean(covered[1000:]) - WAKE_QUANTILE) <= 0.01
    # The estimate wanders around the quantile by about a step.
    assert abs(margin.ns - numpy.quantile(overruns, WAKE_QUANTILE)) <= 3 * MARGIN_STEP_NS
    for _ in range(1000):
        margin.record(10**9)
    assert margin.ns == MAX_SPIN_NS
    for _ in range(1000):
        margin.record(0)
    assert margin.ns == 0


def test_read_ahead_gives_every_item_in_order_and_closes_the_source_in_its_thread():
    """All items, in order; the exhausted source is closed by the producer thread."""
    closed_in = []

    def source():
        try:
            yield from range(1000)
        finally:
            closed_in.append(threading.current_thread().name)
    with ReadAhead(source(), 64, 'producer') as items:
        assert list(items) == list(range(1000))
    assert closed_in == ['producer']


def test_read_ahead_takes_at_most_capacity_items_ahead():
    """The producer never runs more than ``capacity`` items ahead of the consumer."""
    taken = []

    def source():
        for item in range(2000):
            taken.append(item)
            yield item
    consumed = 0
    with ReadAhead(source(), 64) as items:
        for item in items:
            assert item == consumed
            consumed += 1
            assert len(taken) - consumed <= 64
    assert consumed == 2000


def test_read_ahead_raises_the_sources_error_after_the_items_before_it():
    """An exception of the source comes out in its place, once."""
    def source():
        yield from range(100)
        raise ValueError('block 2 failed')
    items = ReadAhead(source(), 32)
    assert [next(items) for _ in range(100)] == list(range(100))
    with pytest.raises(ValueError, match='block 2 failed'):
        next(items)
    with pytest.raises(StopIteration):
        next(items)
    items.close()


def test_closing_a_read_ahead_stops_a_producer_waiting_for_room():
    """close() after two items: the producer, full, ends and closes the source."""
    closed = threading.Event()

    def source():
        try:
            yield from range(10**9)
        finally:
            closed.set()
    items = ReadAhead(source(), 16)
    assert next(items) == 0 and next(items) == 1
    items.close()
    assert closed.is_set()


def test_a_waiting_consumer_gets_an_item_as_soon_as_it_is_taken():
    """The consumer blocks on an empty read-ahead until the producer's batch arrives."""
    release = threading.Event()

    def source():
        release.wait()
        yield from range(8)
    items = ReadAhead(source(), 8)  # batches of one
    got = []
    consumer = threading.Thread(target=lambda: got.append(next(items)))
    consumer.start()
    release.set()
    consumer.join(timeout=30.0)
    assert got == [0]
    assert list(items) == list(range(1, 8))
    items.close()


def in_new_thread(function):
    """
    Return what ``function()`` returns when called in a thread of its own.

    :param function: the function.
    """
    result = []
    thread = threading.Thread(target=lambda: result.append(function()))
    thread.start()
    thread.join(timeout=30.0)
    return result[0]


def test_raise_thread_priority_asks_for_sched_fifo_for_the_calling_thread():
    """The request goes to the calling thread (pid 0) with the FIFO policy and priority."""
    calls = []
    realtime, text = raise_thread_priority(12, set_scheduler=lambda *args: calls.append(args))
    [(pid, policy, parameters)] = calls
    assert (pid, policy, parameters.sched_priority) == (0, os.SCHED_FIFO, 12)
    assert realtime and text == 'real-time priority (SCHED_FIFO 12)'


def test_a_refused_priority_falls_back_to_nice_and_timer_slack_and_says_so():
    """Not permitted: a lower nice value is asked for, the timer slack set, one clear line."""
    def refuse(*args):
        raise PermissionError(1, 'Operation not permitted')
    nice_calls = []

    def fallback():
        granted = raise_thread_priority(10, -7, set_scheduler=refuse,
                                        set_nice=lambda *args: nice_calls.append(args))
        return granted, ctypes.CDLL(None).prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0)
    (realtime, text), slack = in_new_thread(fallback)
    assert not realtime
    [(which, thread_id, nice)] = nice_calls
    assert which == os.PRIO_PROCESS and thread_id > 0 and nice == -7
    assert slack == 1
    assert text.startswith('nice -7, timer slack 1 ns: real-time scheduling refused '
                           '(Operation not permitted)')
    assert 'CAP_SYS_NICE' in text and '\n' not in text
    realtime, text = in_new_thread(lambda: raise_thread_priority(10, set_scheduler=refuse,
                                                                 set_nice=refuse))
    assert not realtime
    assert text.startswith('normal priority, timer slack 1 ns: real-time scheduling refused')


def test_the_real_call_changes_the_calling_thread_only_and_can_be_undone():
    """What the OS grants (here or not) matches the answer, only the caller changes."""
    def raise_and_restore():
        realtime, text = raise_thread_priority()
        raised = os.sched_getscheduler(0)
        restored = restore_normal_priority() if realtime else ''
        return realtime, text, raised, os.sched_getscheduler(0), restored
    before = os.sched_getscheduler(0)
    realtime, text, raised, after, restored = in_new_thread(raise_and_restore)
    assert (raised == os.SCHED_FIFO) == realtime == text.startswith('real-time priority')
    assert after == os.SCHED_OTHER and os.sched_getscheduler(0) == before
    assert not realtime or restored.startswith('normal priority again')


def test_an_overload_is_reported_once_after_a_second_of_late_ticks():
    """Every tick takes 2 dt: after OVERLOAD_NS without an early wait the callback runs once."""
    pacer, time = fake_pacer(1.0, dt_ns=1_000_000)
    calls = []
    pacer.on_overload = lambda: calls.append(time.now_ns)
    origin = pacer.start(0)
    emit_ticks(pacer, time, 100, lambda tick: 900_000)  # on time: no overload
    assert calls == []
    for tick in range(101, 1301):
        assert pacer.wait_for(tick)
        time.advance(2_000_000)
    assert len(calls) == 1
    # The last early wait was tick 101's, at 100.9 ms; the report is the first late tick
    # more than OVERLOAD_NS after it (ticks go out 2 ms apart).
    early = origin + 100_900_000
    assert early + OVERLOAD_NS < calls[0] <= early + OVERLOAD_NS + 2_000_000
