"""
Tick pacing on a steady clock, and lateness statistics (no ROS imports: testable alone).

Tick ``n`` is due at an absolute deadline ``origin + n dt / multiplier`` on
:func:`time.monotonic_ns`, never at "last tick + period", so waiting errors do not accumulate:
a late tick is emitted late, the next one is due on time again, and no tick is ever skipped or
repeated.
"""

import threading
import time
from typing import Callable, Optional, Tuple

import numpy

#: A tick counts as late when it is emitted more than half a period, or 1 ms, after its deadline.
MAX_LATE_TOLERANCE_NS = 1_000_000
#: Lateness histogram resolution and range; later ticks fall into the last bin.
HISTOGRAM_BIN_NS = 1_000
HISTOGRAM_BINS = 100_000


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


class Pacer:
    """
    Deadlines of consecutive ticks at ``multiplier`` times real time (0 = no waiting).

    Thread-safe: another thread may call :meth:`set_multiplier` while one waits.
    """

    def __init__(self, dt_ns: int, multiplier: float,
                 clock: Callable[[], int] = time.monotonic_ns) -> None:
        """
        Prepare the pacing; :meth:`start` fixes the origin.

        :param dt_ns: the model time between ticks, ns.
        :param multiplier: the speed relative to real time; 0 = as fast as possible.
        :param clock: the steady clock, ns.
        """
        self.dt_ns = dt_ns
        self.clock = clock
        self.stats = LatenessStats()
        self._lock = threading.Lock()
        self._multiplier = multiplier
        self._anchor_tick = 0
        self._anchor_ns = 0
        self._last_tick = 0

    def start(self, tick: int = 0) -> int:
        """
        Make ``tick`` due now; return now on the steady clock, ns.

        :param tick: the tick that is due at once.
        """
        with self._lock:
            self._anchor_tick = self._last_tick = tick
            self._anchor_ns = self.clock()
            return self._anchor_ns

    @property
    def multiplier(self) -> float:
        """Return the current speed relative to real time (0 = as fast as possible)."""
        return self._multiplier

    def set_multiplier(self, multiplier: float) -> None:
        """
        Change the speed; the tick after the last emitted one is due one new period from now.

        :param multiplier: the new speed relative to real time; 0 = as fast as possible.
        """
        with self._lock:
            self._multiplier = multiplier
            self._anchor_tick = self._last_tick
            self._anchor_ns = self.clock()

    def deadline_ns(self, tick: int) -> Optional[int]:
        """
        Return when ``tick`` is due on the steady clock, ns, or None when unpaced.

        :param tick: the tick index.
        """
        return self._due(tick)[0]

    def wait_for(self, tick: int, stop: threading.Event) -> bool:
        """
        Sleep until ``tick`` is due and record its lateness; return False if ``stop`` was set.

        :param tick: the tick about to be emitted.
        :param stop: ends the wait early when set.
        """
        while True:
            deadline, period_ns = self._due(tick)
            now = self.clock()
            if deadline is None or now >= deadline:
                break
            if stop.wait((deadline - now) / 1e9):
                return False
        with self._lock:
            self._last_tick = tick
        if deadline is not None:
            self.stats.record(now - deadline, late_tolerance_ns(period_ns))
        return not stop.is_set()

    def _due(self, tick: int) -> Tuple[Optional[int], float]:
        with self._lock:
            if self._multiplier == 0.0:
                return None, 0.0
            steps = tick - self._anchor_tick
            if self._multiplier == 1.0:
                # Real time: exact integer arithmetic, no rounding ever.
                return self._anchor_ns + steps * self.dt_ns, float(self.dt_ns)
            period_ns = self.dt_ns / self._multiplier
            return self._anchor_ns + round(steps * period_ns), period_ns
