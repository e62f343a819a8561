"""
Tick pacing on the node's ROS clock (``clock_mode: ros``): beside Gazebo or ``ros2 bag play``.

The ticks lie on the dt grid of that clock: t0 is the first multiple of dt at or after the
clock's first reading (or ``start_time_ns``), and tick ``n`` (stamp ``t0 + n dt``, exact) is
published as soon as the clock reaches its stamp. With ``use_sim_time`` the clock advances by
``/clock`` messages, which may be coarser than dt: the ticks then go out in bursts, every one
of them, in order. A clock that goes back (a bag played again, a simulation reset) ends the run:
ticks cannot go back, and the node says so.
"""

import threading
import time
from typing import Optional, Tuple

from rclpy.clock import Clock, JumpThreshold, TimeJump
from rclpy.duration import Duration

from .pacing import late_tolerance_ns, LatenessStats
from ..core.algebra.timebase import ns_to_seconds
from ..parameters import RATE_MULTIPLIER_SIM_ONLY

#: The longest wait between looks at the clock, s: a stop request is seen within it.
POLL_S = 0.05


class RosClockPacer:
    """
    Deadlines of consecutive ticks on a ROS clock: a :class:`TickPacer`, as :class:`Pacer` is.

    Lateness is measured on the ROS clock: how far it had gone past a tick's stamp when the tick
    went out (with a coarse ``/clock`` that includes the clock's own steps).
    """

    def __init__(self, clock: Clock, dt_ns: int, start_time_ns: int = -1) -> None:
        """
        Watch ``clock``; :meth:`first_stamp_ns` then fixes t0.

        :param clock: the node's ROS clock (sim time with ``use_sim_time``).
        :param dt_ns: the tick length, ns.
        :param start_time_ns: the stamp of tick 0, or -1 for the grid point after the clock's
            first reading.
        """
        self.dt_ns = dt_ns
        self.start_time_ns = start_time_ns
        self.ros_clock = clock
        self.stats = LatenessStats()
        self.t0_ns: Optional[int] = None
        #: (before, after) ns when the clock went back, which ended the run.
        self.jumped_back: Optional[Tuple[int, int]] = None
        #: Since when (steady clock, ns) :meth:`first_stamp_ns` waits for a first reading;
        #: None when it does not wait.
        self.waiting_since_ns: Optional[int] = None
        self._advanced = threading.Event()
        self._stopped = threading.Event()
        self._last_ns = 0
        # Woken at every step of a simulated clock, instead of polling for it.
        self._jump_handle = clock.create_jump_callback(
            JumpThreshold(min_forward=Duration(nanoseconds=1),
                          min_backward=Duration(nanoseconds=-1), on_clock_change=True),
            post_callback=self._on_jump)

    @staticmethod
    def clock() -> int:
        """Return the steady clock, ns (for the run's elapsed time)."""
        return time.monotonic_ns()

    @property
    def multiplier(self) -> float:
        """Return 1: a tick is due when the ROS clock reaches it, whatever that clock's speed."""
        return 1.0

    @staticmethod
    def deadline_ns(tick: int) -> Optional[int]:
        """
        Return None: deadlines are on the ROS clock, not on the steady clock.

        :param tick: the tick index.
        """
        return None

    @property
    def stopped(self) -> bool:
        """Return True once :meth:`stop` was called."""
        return self._stopped.is_set()

    def set_multiplier(self, multiplier: float) -> None:
        """
        Refuse a speed: the ROS clock sets it.

        :param multiplier: the requested speed.
        :raises ValueError: always (:data:`~quat_ref_node.parameters.RATE_MULTIPLIER_SIM_ONLY`).
        """
        raise ValueError(RATE_MULTIPLIER_SIM_ONLY)

    def stop(self) -> None:
        """End the run: wake a waiting tick, which then returns False."""
        self._stopped.set()
        self._advanced.set()

    def close(self) -> None:
        """Stop receiving the clock's jumps."""
        self._jump_handle.unregister()

    def now_ns(self) -> int:
        """Return the ROS clock's time, ns."""
        return self.ros_clock.now().nanoseconds

    def first_stamp_ns(self) -> Optional[int]:
        """
        Wait for the clock's first reading and return t0 on its dt grid (None if stopped).

        A simulated clock reads 0 until its first ``/clock`` message; meanwhile
        :attr:`waiting_since_ns` says since when it waits.
        """
        try:
            while not self.stopped:
                now = self.now_ns()
                if now > 0:
                    self._last_ns = now
                    if self.start_time_ns >= 0:
                        self.t0_ns = self.start_time_ns
                    else:
                        self.t0_ns = -(-now // self.dt_ns) * self.dt_ns
                    return self.t0_ns
                if self.waiting_since_ns is None:
                    self.waiting_since_ns = self.clock()
                self._wait()
            return None
        finally:
            self.waiting_since_ns = None

    def start(self, tick: int = 0) -> int:
        """
        Wait until the clock reaches tick ``tick``'s stamp (t0 is known); return the steady now.

        A stop, or the clock going back, ends the wait early: check :attr:`stopped` after it.

        :param tick: the first tick (0: the one stamped t0).
        """
        if self._reach(self.t0_ns + tick * self.dt_ns) is None:
            self.stop()
        return self.clock()

    def wait_for(self, tick: int) -> bool:
        """
        Wait until the ROS clock reaches tick ``tick``'s stamp; False if stopped or it went back.

        :param tick: the tick index.
        """
        return self.wait_until(tick * self.dt_ns)

    def wait_until(self, model_ns: int) -> bool:
        """
        Wait until the ROS clock reaches ``t0 + model_ns``; False if stopped or it went back.

        :param model_ns: the model time of what is about to be emitted, ns.
        """
        deadline = self.t0_ns + model_ns
        now = self._reach(deadline)
        if now is None:
            return False
        self.stats.record(now - deadline, late_tolerance_ns(self.dt_ns))
        return True

    def _reach(self, deadline_ns: int) -> Optional[int]:
        # The clock's time once it is at or past the deadline; None if stopped or it went back.
        while not self.stopped:
            now = self.now_ns()
            if now < self._last_ns:
                self.jumped_back = (self._last_ns, now)
                return None
            self._last_ns = now
            if now >= deadline_ns:
                return now
            self._wait(deadline_ns - now)
        return None

    def _wait(self, remaining_ns: Optional[int] = None) -> None:
        # A simulated clock wakes us at each step; the system clock runs on without telling,
        # so sleep until the deadline, at most POLL_S.
        timeout = POLL_S
        if remaining_ns is not None and not self.ros_clock.ros_time_is_active:
            timeout = min(POLL_S, ns_to_seconds(remaining_ns))
        self._advanced.wait(timeout)
        self._advanced.clear()

    def _on_jump(self, jump: TimeJump) -> None:
        self._advanced.set()
