"""
Tick pacing on a steady clock, and lateness statistics (no ROS imports: testable alone).

Tick ``n`` is due when model time reaches ``n dt``; model time runs at ``multiplier`` times the
steady clock (:func:`time.monotonic_ns`) from an anchor. Deadlines are absolute, never "last
tick + period", so waiting errors do not accumulate: a late tick is emitted late, the next one
is due on time again, and no tick is ever skipped or repeated. A change of the multiplier
takes effect at once, from the model time reached at that instant, and wakes a waiting tick.
"""

import threading
import time
from typing import Callable, Optional, Protocol, Tuple

import numpy

#: A tick counts as late when it is emitted more than half a period, or 1 ms, after its deadline.
MAX_LATE_TOLERANCE_NS = 1_000_000
#: Lateness histogram resolution and range; later ticks fall into the last bin.
HISTOGRAM_BIN_NS = 1_000
HISTOGRAM_BINS = 100_000
#: The longest single sleep: a wait for a far deadline wakes this often to look again.
MAX_SLEEP_S = 1.0
#: A deadline this far away (about 146 years) or farther is "never" (a tiny multiplier).
NEVER_NS = 2**62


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
        self.histogram = numpy.zeros(HISTOGRAM_BINS, dtype=numpy.int64)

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
        self.histogram[min(lateness_ns // HISTOGRAM_BIN_NS, HISTOGRAM_BINS - 1)] += 1

    def percentile_ns(self, percent: float) -> int:
        """
        Return the lateness below which ``percent`` % of the ticks fall, to 1 µs (0 if none).

        :param percent: in [0, 100].
        """
        if self.count == 0:
            return 0
        rank = max(1, int(numpy.ceil(self.count * percent / 100.0)))
        index = int(numpy.searchsorted(numpy.cumsum(self.histogram), rank))
        return min((index + 1) * HISTOGRAM_BIN_NS, self.max_ns)

    def summary(self) -> str:
        """Return e.g. ``'0 late, lateness p50 0.060 ms, p99 0.094 ms, max 0.310 ms'``."""
        return (f'{self.late} late, lateness p50 {self.percentile_ns(50) / 1e6:.3f} ms, '
                f'p99 {self.percentile_ns(99) / 1e6:.3f} ms, max {self.max_ns / 1e6:.3f} ms')


class Waker(Protocol):
    """What the pacer sleeps on: :class:`threading.Event`, or a fake clock's in tests."""

    def wait(self, timeout: float) -> bool:
        """Sleep up to ``timeout`` s, or until :meth:`set`."""

    def set(self) -> None:  # noqa: A003 (the name threading.Event gives it)
        """Wake the sleeper."""

    def clear(self) -> None:
        """Forget an earlier :meth:`set`."""


class Pacer:
    """
    Deadlines of consecutive ticks at ``multiplier`` times real time (0 = no waiting).

    Thread-safe: another thread may call :meth:`set_multiplier` or :meth:`stop` while one
    waits in :meth:`wait_for`; both wake it at once.
    """

    def __init__(self, dt_ns: int, multiplier: float,
                 clock: Callable[[], int] = time.monotonic_ns,
                 waker: Optional[Waker] = None) -> None:
        """
        Prepare the pacing; :meth:`start` fixes the origin.

        :param dt_ns: the model time between ticks, ns.
        :param multiplier: the speed relative to real time; 0 = as fast as possible.
        :param clock: the steady clock, ns.
        :param waker: what waits sleep on (default: a new :class:`threading.Event`).
        """
        self.dt_ns = dt_ns
        self.clock = clock
        self.stats = LatenessStats()
        self._waker = threading.Event() if waker is None else waker
        self._lock = threading.Lock()
        self._multiplier = multiplier
        self._stopped = False
        # Model time anchor_model_ns was reached at anchor_ns on the steady clock.
        self._anchor_model_ns = 0
        self._anchor_ns = 0
        self._last_tick = 0

    def start(self, tick: int = 0) -> int:
        """
        Make ``tick`` due now; return now on the steady clock, ns.

        :param tick: the tick that is due at once.
        """
        with self._lock:
            self._last_tick = tick
            self._anchor_model_ns = tick * self.dt_ns
            self._anchor_ns = self.clock()
            return self._anchor_ns

    @property
    def multiplier(self) -> float:
        """Return the current speed relative to real time (0 = as fast as possible)."""
        return self._multiplier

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
            self._anchor_model_ns = self._model_time_ns(now)
            self._anchor_ns = now
            self._multiplier = multiplier
        self._waker.set()

    def stop(self) -> None:
        """End every wait, now and later: :meth:`wait_for` returns False."""
        self._stopped = True
        self._waker.set()

    def deadline_ns(self, tick: int) -> Optional[int]:
        """
        Return when ``tick`` is due on the steady clock, ns, or None when unpaced.

        :param tick: the tick index.
        """
        with self._lock:
            return self._due(tick)[0]

    def wait_for(self, tick: int) -> bool:
        """
        Sleep until ``tick`` is due and record its lateness; return False once stopped.

        :param tick: the tick about to be emitted.
        """
        while True:
            self._waker.clear()  # before reading the state: a later change wakes the wait
            if self._stopped:
                return False
            with self._lock:
                deadline, period_ns = self._due(tick)
            now = self.clock()
            if deadline is None or now >= deadline:
                break
            self._waker.wait(min((deadline - now) / 1e9, MAX_SLEEP_S))
        with self._lock:
            self._last_tick = tick
        if deadline is not None:
            self.stats.record(now - deadline, late_tolerance_ns(period_ns))
        return not self._stopped

    def _model_time_ns(self, now: int) -> int:
        # Between the last emitted tick and the next: a late tick is due at once, whatever
        # the speed, and unpaced running (multiplier 0) has reached the last emitted tick.
        last = self._last_tick * self.dt_ns
        if self._multiplier == 0.0:
            return last
        reached = self._anchor_model_ns + round((now - self._anchor_ns) * self._multiplier)
        return min(max(reached, last), last + self.dt_ns)

    def _due(self, tick: int) -> Tuple[Optional[int], float]:
        if self._multiplier == 0.0:
            return None, 0.0
        ahead_ns = tick * self.dt_ns - self._anchor_model_ns
        if self._multiplier == 1.0:
            # Real time: exact integer arithmetic, no rounding ever.
            return self._anchor_ns + ahead_ns, float(self.dt_ns)
        period_ns = self.dt_ns / self._multiplier
        wall_ns = ahead_ns / self._multiplier
        if wall_ns >= NEVER_NS:
            return self._anchor_ns + NEVER_NS, period_ns
        return self._anchor_ns + round(wall_ns), period_ns
