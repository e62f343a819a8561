"""What a virtual gyro emits per tick, computed block by block with bounded memory."""

from dataclasses import dataclass
from typing import Iterator, Optional, Tuple

import numpy
from numpy.typing import NDArray

from .models import GRAVITY, ReferenceModel
from .navigation import NavigationBlock, NavigationMotion
from ..algebra.rotation import rotate
from ..algebra.timebase import MODEL_TIME_LIMIT_NS, Timebase
from ..errors import ParameterError, require_int

#: Ticks per block: large enough to amortize numpy overhead, small enough to bound memory.
DEFAULT_BLOCK = 65536


@dataclass(frozen=True)
class TickBlock:
    """
    Consecutive ticks ``first ... first+count-1``, all arrays with ``count`` rows.

    :param first: the first tick index n.
    :param stamps_ns: stamp of each tick's end, ``t0 + n dt``, int64 ns.
    :param increments: exact angular increment over the tick, rad, (N, 3).
    :param rates: mean body rate over the tick, increment / dt, rad/s, (N, 3).
    :param quaternions: attitude at the tick's end, scalar first, (N, 4): of the IMU (sensor)
        frame, which is the body's unless the IMU is mounted turned.
    :param specific_force: exact mean specific force over the tick, m/s^2, (N, 3), or None
        when gravity is not modelled (with navigation it is always there).
    :param navigation: with navigation-grade motion, its block for these ticks (the rates,
        increments and force above are its own), else None.
    :param imu_position: with navigation, the IMU's position at each tick's end, reference
        frame, m, (N, 3): the body point plus the lever arm turned by the body's attitude.
    """

    first: int
    stamps_ns: NDArray[numpy.int64]
    increments: NDArray[numpy.float64]
    rates: NDArray[numpy.float64]
    quaternions: NDArray[numpy.float64]
    specific_force: Optional[NDArray[numpy.float64]]
    navigation: Optional[NavigationBlock] = None
    imu_position: Optional[NDArray[numpy.float64]] = None

    @property
    def count(self) -> int:
        """Return the number of ticks in the block."""
        return len(self.stamps_ns)


def check_ticks(first: int, count: int, dt_ns: int) -> Tuple[int, int]:
    """
    Return ``(first, count)`` validated, the last tick ending before the model-time limit.

    ``first >= 1``, ``count >= 0`` and ``(first + count - 1) dt_ns < MODEL_TIME_LIMIT_NS``.

    :param first: the first tick index.
    :param count: the number of ticks.
    :param dt_ns: the tick length, ns.
    :raises ParameterError: naming the first bad value.
    """
    first = require_int('first tick', first, 1)
    count = require_int('count', count, 0)
    last_allowed = (MODEL_TIME_LIMIT_NS - 1) // dt_ns
    if first + count - 1 > last_allowed:
        raise ParameterError('last tick', first + count - 1,
                             f'at most {last_allowed}: a tick ending before 2**62 ns (146 '
                             f'years) of model time at dt = {dt_ns} ns')
    return first, count


def imu_positions(motion: NavigationMotion, states: NavigationBlock) -> NDArray[numpy.float64]:
    """
    Return the IMU's positions at the ticks of ``states``: ``r + C(q) r_b``, reference frame.

    :param motion: the motion (its lever arm r_b, body frame).
    :param states: its block of the ticks (body point positions and body attitudes).
    """
    if not any(motion.lever_arm):
        return states.position
    return states.position + rotate(states.body_quaternion, motion.lever_arm)


def initial_truth(model: ReferenceModel, timebase: Timebase,
                  motion: Optional[NavigationMotion] = None) -> TickBlock:
    """
    Return the truth of tick 0, the initial instant: its increments and force are empty.

    Tick 0 covers no interval, so only its attitude (and, with navigation, its positions,
    velocities and attitudes: the states of ``motion.block(0, 1, dt_ns)``) are published.

    :param model: the reference model.
    :param timebase: tick length and stamp origin.
    :param motion: the navigation-grade motion around ``model``, or None.
    """
    empty = numpy.zeros((0, 3))
    stamps = timebase.stamps_ns(0, 1)
    if motion is None:
        return TickBlock(0, stamps, empty, empty,
                         model.quaternion_at_ticks(0, 1, timebase.dt_ns), None)
    states = motion.block(0, 1, timebase.dt_ns)
    return TickBlock(0, stamps, empty, empty, states.imu_quaternion, None, states,
                     imu_positions(motion, states))


def compute_block(model: ReferenceModel, timebase: Timebase, first: int, count: int,
                  gravity: Optional[float] = None,
                  motion: Optional[NavigationMotion] = None) -> TickBlock:
    """
    Compute one block of ticks.

    :param model: the reference model.
    :param timebase: tick length and stamp origin.
    :param first: the first tick index (>= 1: tick 0 is the initial instant, which covers no
        interval; its truth is :func:`initial_truth`).
    :param count: the number of ticks (>= 0).
    :param gravity: g in m/s^2 for the specific force, or None to leave it out.
    :param motion: the navigation-grade motion around ``model`` (its own gravity), or None:
        the model pivoting in place.
    """
    first, count = check_ticks(first, count, timebase.dt_ns)
    dt_ns = timebase.dt_ns
    if motion is not None:
        states = motion.block(first, count, dt_ns)
        return TickBlock(first=first, stamps_ns=timebase.stamps_ns(first, count),
                         increments=states.increments, rates=states.increments / timebase.dt,
                         quaternions=states.imu_quaternion,
                         specific_force=states.mean_specific_force, navigation=states,
                         imu_position=imu_positions(motion, states))
    if gravity is not None:
        gravity = GRAVITY.check(gravity)
    increments, force = model.increments_and_mean_force(first, count, dt_ns, gravity or 0.0)
    if gravity is None:
        force = None
    return TickBlock(first=first, stamps_ns=timebase.stamps_ns(first, count),
                     increments=increments, rates=increments / timebase.dt,
                     quaternions=model.quaternion_at_ticks(first, count, dt_ns),
                     specific_force=force)


def block_ranges(first: int, count: int, block_size: int = DEFAULT_BLOCK,
                 first_block: Optional[int] = None) -> Iterator[Tuple[int, int]]:
    """
    Yield ``(start, size)`` of consecutive blocks covering ticks ``first ... first+count-1``.

    :param first: the first tick.
    :param count: the number of ticks.
    :param block_size: the largest block, ticks.
    :param first_block: the largest first block, if not ``block_size``.
    :raises ParameterError: for a block size or first block below 1.
    """
    block_size = require_int('block_size', block_size, 1)
    end = first + count
    start = first
    size = block_size if first_block is None else require_int('first_block', first_block, 1)
    while start < end:
        size = min(size, end - start)
        yield start, size
        start += size
        size = block_size


def iter_blocks(model: ReferenceModel, timebase: Timebase, first: int, count: int,
                gravity: Optional[float] = None, block_size: int = DEFAULT_BLOCK,
                motion: Optional[NavigationMotion] = None) -> Iterator[TickBlock]:
    """
    Yield consecutive :class:`TickBlock` of at most ``block_size`` ticks covering the range.

    :param model: the reference model.
    :param timebase: tick length and stamp origin.
    :param first: the first tick index.
    :param count: the total number of ticks.
    :param gravity: g in m/s^2, or None.
    :param block_size: the largest block, ticks.
    :param motion: the navigation-grade motion around ``model``, or None.
    """
    first, count = check_ticks(first, count, timebase.dt_ns)
    for start, size in block_ranges(first, count, block_size):
        yield compute_block(model, timebase, start, size, gravity, motion)
