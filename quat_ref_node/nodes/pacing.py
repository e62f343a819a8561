"""
Tick pacing on a steady clock, and lateness statistics (no ROS imports: testable alone).

Tick ``n`` is due when model time reaches ``n dt``; model time runs at ``multiplier`` times the
steady clock (:func:`time.monotonic_ns`) from an anchor. Deadlines are absolute, never "last
tick + period", so waiting errors do not accumulate: a late tick is emitted late, the next one
is due on time again, and no tick is ever skipped or repeated. A change of the multiplier
takes effect at once, from the model time reached at that instant, and wakes a waiting tick.

A wait sleeps until a margin before the deadline and spins on the clock for the rest, so a
tick goes out within microseconds of its deadline and never before it. The OS ends a sleep
late by tens to hundreds of microseconds; the margin follows how late the sleeps of this
machine end (:class:`WakeMargin`), bounded by :data:`MAX_SPIN_NS` and a share of the period,
so the spinning costs little CPU. The rest of the waiting thread's work is kept off the
deadlines: :class:`~.read_ahead.ReadAhead` computes the ticks in a thread of their own, and
:func:`raise_thread_priority` asks the OS to wake the pacing thread first (a pacer that
never finds its tick early reports an overload, on which the thread gives that priority back).
"""

import ctypes
import os
import threading
import time
from typing import Callable, Dict, NamedTuple, Optional, Protocol, runtime_checkable, Tuple

from ..core.algebra.timebase import ns_to_seconds

#: A tick counts as late when it is emitted more than half a period, or 1 ms, after its deadline.
MAX_LATE_TOLERANCE_NS = 1_000_000
#: Lateness histogram resolution and range; later ticks fall into the last bin.
HISTOGRAM_BIN_NS = 1_000
HISTOGRAM_BINS = 100_000
#: The longest single sleep: a wait for a far deadline wakes this often to look again, ns.
MAX_SLEEP_NS = 1_000_000_000
#: A deadline this far away (about 146 years) or farther is "never" (a tiny multiplier).
NEVER_NS = 2**62
#: Waits longer than this sleep on the waker (a stop or a change of speed ends them at once);
#: shorter ones sleep on the clock, which costs less CPU, and see a change when they end.
NEAR_NS = 2_000_000
#: The longest spin before a deadline, and its largest share of the period (the CPU it costs).
MAX_SPIN_NS = 200_000
MAX_SPIN_SHARE = 0.25
#: The margin is this quantile of how late sleeps end: that share of the ticks goes out on
#: time after a spin, the others as late as their sleep overran the margin. The median keeps
#: the median lateness at a few µs and spins a quarter as long as the 80th percentile did
#: (1-2 instead of 8 µs a tick at 4 kHz); the tail is the sleeps', whatever the margin.
WAKE_QUANTILE = 0.5
#: How far one sleep moves the margin estimate at most, ns.
MARGIN_STEP_NS = 10_000
#: The real-time priority asked for the pacing thread (SCHED_FIFO, 1-99): above every normal
#: thread, below the kernel's interrupt threads (50).
PACING_PRIORITY = 10
#: The nice value asked for instead when real-time scheduling is not permitted.
PACING_NICE = -10
#: Ticks due at once for this long, without a sleep or a spin, mean the machine cannot keep
#: up with the rate: a real-time pacing thread then returns to normal priority, so that it
#: does not take a core from every other thread.
OVERLOAD_NS = 1_000_000_000
#: prctl option that sets the calling thread's timer slack (Linux).
PR_SET_TIMERSLACK = 29
#: The GIL switch interval :class:`ReadAhead` needs, s: the pacing thread waits this long at
#: most for the GIL while the producer holds it (Python's default is 5 ms). Shorter costs CPU:
#: each thread waiting for the GIL forces a switch after that long (50 µs: +4 % of a core at
#: 4 kHz, no lower lateness).
SWITCH_INTERVAL_S = 100e-6


def late_tolerance_ns(period_ns: float) -> int:
    """
    Return how late a tick may be emitted before it counts as late.

    :param period_ns: the wall-clock time between deadlines, ns.
    """
    return int(min(period_ns / 2.0, MAX_LATE_TOLERANCE_NS))


class LatenessStats:
    """Count, late count, maximum and percentiles of tick lateness, in bounded memory."""

    def __init__(self) -> None:
        """Start with no ticks."""
        self.count = 0
        self.late = 0
        self.max_ns = 0
        #: Ticks per lateness bin of HISTOGRAM_BIN_NS (at most HISTOGRAM_BINS bins): a dict,
        #: as only a few bins are ever used and an increment costs less than in an array.
        self.histogram: Dict[int, int] = {}

    def record(self, lateness_ns: int, tolerance_ns: int) -> None:
        """
        Add one tick.

        :param lateness_ns: emission time minus deadline, ns (>= 0).
        :param tolerance_ns: the lateness above which the tick counts as late, ns.
        """
        self.count += 1
        if lateness_ns > tolerance_ns:
            self.late += 1
        if lateness_ns > self.max_ns:
            self.max_ns = lateness_ns
        index = min(lateness_ns // HISTOGRAM_BIN_NS, HISTOGRAM_BINS - 1)
        self.histogram[index] = self.histogram.get(index, 0) + 1

    def percentile_ns(self, percent: float) -> int:
        """
        Return the lateness below which ``percent`` % of the ticks fall, to 1 µs (0 if none).

        :param percent: in [0, 100].
        """
        if self.count == 0:
            return 0
        rank = max(1, -(-self.count * percent // 100))
        below = 0
        for index in sorted(self.histogram):
            below += self.histogram[index]
            if below >= rank:
                break
        return min((index + 1) * HISTOGRAM_BIN_NS, self.max_ns)

    def summary(self) -> str:
        """Return e.g. ``'0 late, lateness p50 0.060 ms, p99 0.094 ms, max 0.310 ms'``."""
        return (f'{self.late} late, lateness p50 {self.percentile_ns(50) / 1e6:.3f} ms, '
                f'p99 {self.percentile_ns(99) / 1e6:.3f} ms, max {self.max_ns / 1e6:.3f} ms')


class WakeMargin:
    """
    How long before a deadline a sleep should end: a running quantile of how late sleeps end.

    Each sleep's overrun (the time it ended minus the time asked for) moves the estimate up by
    ``quantile * step`` when it is above it and down by ``(1 - quantile) * step`` when not, so
    the estimate settles where ``quantile`` of the overruns fall below it (the stochastic
    approximation of a quantile); it stays within [0, :data:`MAX_SPIN_NS`].
    """

    def __init__(self, quantile: float = WAKE_QUANTILE, step_ns: int = MARGIN_STEP_NS) -> None:
        """
        Start at 0: a sleep that is never late needs no margin.

        :param quantile: the share of sleeps that should end within the margin, in (0, 1).
        :param step_ns: the largest move of one update, ns.
        """
        self.ns = 0
        self._up = round(quantile * step_ns)
        self._down = step_ns - self._up

    def record(self, overrun_ns: int) -> None:
        """
        Learn from one sleep.

        :param overrun_ns: how much later than asked it ended, ns.
        """
        if overrun_ns > self.ns:
            self.ns = min(self.ns + self._up, MAX_SPIN_NS)
        else:
            self.ns = max(self.ns - self._down, 0)


class Waker(Protocol):
    """What the pacer sleeps on: :class:`threading.Event`, or a fake clock's in tests."""

    def wait(self, timeout: float) -> bool:
        """Sleep up to ``timeout`` s, or until :meth:`set`."""

    def set(self) -> None:  # noqa: A003 (the name threading.Event gives it)
        """Wake the sleeper."""

    def clear(self) -> None:
        """Forget an earlier :meth:`set`."""


class Speed(NamedTuple):
    """
    The pacing from an anchor on: replaced whole by a change of speed, so read without a lock.

    :param anchor_model_ns: the model time reached at ``anchor_ns``.
    :param anchor_ns: the steady-clock reading of the anchor, ns.
    :param multiplier: the speed relative to real time; 0 = as fast as possible.
    :param period_ns: the wall-clock time between deadlines, ns (0 when unpaced).
    :param tolerance_ns: the lateness above which a tick counts as late, ns.
    :param spin_cap_ns: the longest spin before a deadline, ns.
    """

    anchor_model_ns: int
    anchor_ns: int
    multiplier: float
    period_ns: float
    tolerance_ns: int
    spin_cap_ns: int

    @classmethod
    def of(cls, dt_ns: int, anchor_model_ns: int, anchor_ns: int,
           multiplier: float) -> 'Speed':
        """
        Return the pacing of ``dt_ns`` ticks at ``multiplier`` from an anchor.

        :param dt_ns: the model time between ticks, ns.
        :param anchor_model_ns: the model time reached at the anchor, ns.
        :param anchor_ns: the steady-clock reading of the anchor, ns.
        :param multiplier: the speed relative to real time; 0 = as fast as possible.
        """
        period_ns = dt_ns / multiplier if multiplier else 0.0  # inf for the tiniest
        share = period_ns * MAX_SPIN_SHARE
        return cls(anchor_model_ns, anchor_ns, multiplier, period_ns,
                   late_tolerance_ns(period_ns), MAX_SPIN_NS if share >= MAX_SPIN_NS
                   else int(share))


@runtime_checkable
class TickPacer(Protocol):
    """
    What the node uses of a pacer, whatever its clock: :class:`Pacer` and ``RosClockPacer``.

    The node starts the pacing, waits for each tick, reads the lateness and the speed for its
    summary and diagnostics, and stops it. The rest belongs to one clock mode and is used on
    that class alone: ``on_overload`` of :class:`Pacer` (wall mode), ``first_stamp_ns``,
    ``close`` and ``jumped_back`` of ``RosClockPacer`` (ros mode).
    """

    #: The lateness of the ticks emitted so far.
    stats: LatenessStats

    def clock(self) -> int:
        """Return the steady clock, ns (the run's elapsed time, the diagnostics' now)."""

    @property
    def multiplier(self) -> float:
        """Return the current speed relative to real time (0 = as fast as possible)."""

    @property
    def stopped(self) -> bool:
        """Return True once :meth:`stop` was called."""

    def start(self, tick: int = 0) -> int:
        """
        Start the pacing at ``tick``; return now on the steady clock, ns.

        :param tick: the first tick.
        """

    def set_multiplier(self, multiplier: float) -> None:
        """
        Change the speed from now on.

        :param multiplier: the new speed relative to real time; 0 = as fast as possible.
        """

    def stop(self) -> None:
        """End every wait, now and later: :meth:`wait_for` returns False."""

    def deadline_ns(self, tick: int) -> Optional[int]:
        """
        Return when ``tick`` is due on the steady clock, ns, or None when not known there.

        :param tick: the tick index.
        """

    def wait_for(self, tick: int) -> bool:
        """
        Wait until ``tick`` is due and record its lateness; False once stopped.

        :param tick: the tick about to be emitted.
        """

    def wait_until(self, model_ns: int) -> bool:
        """
        Wait until model time ``model_ns`` is due (a tick's or a delivery's); False once stopped.

        :param model_ns: the model time of what is about to be emitted, ns, not before the
            last one emitted.
        """


class Pacer:
    """
    Deadlines of consecutive ticks at ``multiplier`` times real time (0 = no waiting).

    Thread-safe: another thread may call :meth:`set_multiplier` or :meth:`stop` while one
    waits in :meth:`wait_for`; both end the wait at once (a sleep of less than
    :data:`NEAR_NS` runs to its end first). The waiting thread takes no lock.
    """

    def __init__(self, dt_ns: int, multiplier: float,
                 clock: Callable[[], int] = time.monotonic_ns,
                 waker: Optional[Waker] = None,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        """
        Prepare the pacing; :meth:`start` fixes the origin.

        :param dt_ns: the model time between ticks, ns.
        :param multiplier: the speed relative to real time; 0 = as fast as possible.
        :param clock: the steady clock, ns.
        :param waker: what long waits sleep on (default: a new :class:`threading.Event`).
        :param sleep: what short waits sleep with, s (on ``clock``).
        """
        self.dt_ns = dt_ns
        self.clock = clock
        self.stats = LatenessStats()
        self.margin = WakeMargin()
        self._waker = threading.Event() if waker is None else waker
        self._sleep = sleep
        self._lock = threading.Lock()  # between changes of speed
        self._speed = Speed.of(dt_ns, 0, 0, multiplier)
        self._stopped = False
        self._last_ns = 0  # the model time of the last emission
        #: Called once, by the waiting thread, after OVERLOAD_NS with every tick due at once.
        self.on_overload: Optional[Callable[[], None]] = None
        self._early_at = 0  # when a wait last found its tick not yet due

    def start(self, tick: int = 0) -> int:
        """
        Make ``tick`` due now; return now on the steady clock, ns.

        :param tick: the tick that is due at once.
        """
        with self._lock:
            self._last_ns = tick * self.dt_ns
            now = self.clock()
            self._speed = Speed.of(self.dt_ns, tick * self.dt_ns, now, self._speed.multiplier)
            self._early_at = now
            return now

    @property
    def multiplier(self) -> float:
        """Return the current speed relative to real time (0 = as fast as possible)."""
        return self._speed.multiplier

    @property
    def stopped(self) -> bool:
        """Return True once :meth:`stop` was called."""
        return self._stopped

    def set_multiplier(self, multiplier: float) -> None:
        """
        Change the speed from now on, keeping the model time reached now; wake a waiting tick.

        :param multiplier: the new speed relative to real time; 0 = as fast as possible.
        """
        with self._lock:
            now = self.clock()
            self._speed = Speed.of(self.dt_ns, self._model_time_ns(now), now, multiplier)
        self._waker.set()

    def stop(self) -> None:
        """End every wait, now and later: :meth:`wait_for` returns False."""
        # No lock: a signal handler calls this, maybe while its thread holds the lock.
        self._stopped = True
        self._waker.set()

    def deadline_ns(self, tick: int) -> Optional[int]:
        """
        Return when ``tick`` is due on the steady clock, ns, or None when unpaced.

        :param tick: the tick index.
        """
        return self._due(tick * self.dt_ns, self._speed)

    def wait_for(self, tick: int) -> bool:
        """
        Wait until ``tick`` is due, never less, and record its lateness; False once stopped.

        :param tick: the tick about to be emitted.
        """
        return self.wait_until(tick * self.dt_ns)

    def wait_until(self, model_ns: int) -> bool:
        """
        Wait until model time ``model_ns`` is due, never less, and record the lateness.

        :param model_ns: the model time of what is about to be emitted, ns, not before the
            last one emitted.
        """
        while not self._stopped:
            speed = self._speed
            deadline = self._due(model_ns, speed)
            now = self.clock()
            if deadline is None or now >= deadline:
                if deadline is not None and now - self._early_at > OVERLOAD_NS:
                    self._overloaded()
                return self._emitted(model_ns, deadline, now, speed)
            self._early_at = now
            wake_ns = deadline - min(self.margin.ns, speed.spin_cap_ns)
            if now < wake_ns and not self._sleep_until(wake_ns, now, speed):
                continue  # a far sleep: the speed may have changed meanwhile
            # The spin sees a change of speed during a near sleep, and ends at once after a
            # sleep that overran the deadline.
            spun_to = self._spin_until(deadline, speed)
            if spun_to is not None:
                return self._emitted(model_ns, deadline, spun_to, speed)
        return False

    def _emitted(self, model_ns: int, deadline: Optional[int], now: int, speed: Speed) -> bool:
        self._last_ns = model_ns
        if deadline is not None:
            self.stats.record(now - deadline, speed.tolerance_ns)
        return not self._stopped

    def _overloaded(self) -> None:
        callback, self.on_overload = self.on_overload, None
        if callback is not None:
            callback()

    def _sleep_until(self, wake_ns: int, now: int, speed: Speed) -> bool:
        # A far wake-up on the waker, a near one on the clock; an uncut sleep teaches the
        # margin how late sleeps end. True after a near sleep: the deadline is near.
        timeout_ns = min(wake_ns - now, MAX_SLEEP_NS)
        if timeout_ns > NEAR_NS:
            self._waker.clear()
            # A stop or a change after the clear sets the waker; one before it shows here.
            if (self._stopped or self._speed is not speed
                    or self._waker.wait(ns_to_seconds(timeout_ns))):
                return False
            self.margin.record(self.clock() - now - timeout_ns)
            return False
        self._sleep(ns_to_seconds(timeout_ns))
        self.margin.record(self.clock() - now - timeout_ns)
        return True

    def _spin_until(self, deadline: int, speed: Speed) -> Optional[int]:
        # The clock reading at or past the deadline, or None when a stop or a change of speed
        # came first (the deadline may have moved).
        clock = self.clock
        now = clock()
        while now < deadline:
            if self._speed is not speed or self._stopped:
                return None
            now = clock()
        return now

    def _model_time_ns(self, now: int) -> int:
        # Between the last emitted tick and the next: a late tick is due at once, whatever
        # the speed, and unpaced running (multiplier 0) has reached the last emitted tick.
        speed = self._speed
        last = self._last_ns
        if speed.multiplier == 0.0:
            return last
        reached = speed.anchor_model_ns + round((now - speed.anchor_ns) * speed.multiplier)
        return min(max(reached, last), last + self.dt_ns)

    def _due(self, model_ns: int, speed: Speed) -> Optional[int]:
        if speed.multiplier == 0.0:
            return None
        ahead_ns = model_ns - speed.anchor_model_ns
        if speed.multiplier == 1.0:
            # Real time: exact integer arithmetic, no rounding ever.
            return speed.anchor_ns + ahead_ns
        wall_ns = ahead_ns / speed.multiplier
        if wall_ns >= NEVER_NS:
            return speed.anchor_ns + NEVER_NS
        return speed.anchor_ns + round(wall_ns)


def raise_thread_priority(priority: int = PACING_PRIORITY, nice: int = PACING_NICE,
                          set_scheduler: Optional[Callable[..., None]] =
                          getattr(os, 'sched_setscheduler', None),
                          set_nice: Optional[Callable[[int, int, int], None]] =
                          getattr(os, 'setpriority', None)) -> Tuple[bool, str]:
    """
    Ask the OS to wake the calling thread on time; return (real-time?, what it granted: a log).

    Real-time scheduling (SCHED_FIFO at ``priority``) lets the thread preempt every normal
    thread when its sleep ends. Where that is not permitted (it needs CAP_SYS_NICE or an
    rtprio limit), a lower nice value is asked for instead, and the thread's timer slack is
    set to 1 ns (Linux wakes a normal thread up to 50 µs late by default to merge timers).

    :param priority: the SCHED_FIFO priority, 1-99.
    :param nice: the nice value asked for when real-time scheduling is refused.
    :param set_scheduler: :func:`os.sched_setscheduler` (None where the OS has none).
    :param set_nice: :func:`os.setpriority` (None where the OS has none).
    """
    refusal = 'not available here'
    if set_scheduler is not None:
        try:
            set_scheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            return True, f'real-time priority (SCHED_FIFO {priority})'
        except OSError as error:
            refusal = error.strerror or str(error)
    granted = 'normal priority'
    if set_nice is not None:
        try:
            set_nice(os.PRIO_PROCESS, threading.get_native_id(), nice)
            granted = f'nice {nice}'
        except OSError:
            pass
    slack = ', timer slack 1 ns' if _set_timer_slack(1) else ''
    return False, (f'{granted}{slack}: real-time scheduling refused ({refusal}); for lower '
                   f'lateness permit SCHED_FIFO {priority} (CAP_SYS_NICE, or "rtprio '
                   f'{priority}" in /etc/security/limits.conf)')


def restore_normal_priority(set_scheduler: Optional[Callable[..., None]] =
                            getattr(os, 'sched_setscheduler', None)) -> str:
    """
    Return the calling thread to normal scheduling (from real-time); return it, for the log.

    :param set_scheduler: :func:`os.sched_setscheduler` (None where the OS has none).
    """
    if set_scheduler is None:
        return 'normal priority'
    set_scheduler(0, os.SCHED_OTHER, os.sched_param(0))
    return ('normal priority again: every tick has been late for '
            f'{ns_to_seconds(OVERLOAD_NS):g} s, this machine cannot keep up with the rate, and a '
            'real-time thread that never sleeps would take a core from every other thread')


def _set_timer_slack(slack_ns: int) -> bool:
    # The calling thread's timer slack (Linux prctl); False where that is not possible.
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_TIMERSLACK, slack_ns, 0, 0, 0) == 0
    except (OSError, AttributeError, TypeError):  # no C library or no prctl here
        return False
