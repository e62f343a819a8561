"""
What the driver hands over: drops, duplicates and FIFO bursts of the sensor's samples.

Sample ``n`` is taken at its true instant ``tau_n`` (:mod:`.clock`). The driver hands over a
sequence of messages, each one sample, at a delivery time in int64 ns of true time
(docs/timing.md §8):

- **drops**: a two-state Markov chain (Gilbert-Elliott) over the samples, dropped or kept. A
  sample is dropped with probability ``a = p / (L (1 - p))`` after a kept one and ``b = 1 -
  1/L`` after a dropped one, so that ``p`` is the stationary drop rate and ``L`` the mean run
  of consecutive drops (geometric). The chain starts in its stationary law (sample 0's state
  is drawn with ``P(dropped) = p``), so every sample is dropped with probability ``p``.
- **duplicates**: each kept sample is handed over twice, the copy right after it, with
  probability ``duplicate_probability``.
- **FIFO bursts**: with ``read_period_ns > 0`` the driver reads the FIFO at the true instants
  ``read_phase_ns + r read_period_ns`` and hands over every sample taken since the last read,
  in order, at the read time: sample ``n`` at the first read at or after ``tau_n``. Without a
  FIFO each sample is handed over at ``tau_n``.

Each message carries its sample, its delivery time, whether it is a duplicate, how many
samples were dropped just before it, and its position among the messages handed over at the
same time. The chain is computed per sample from uniforms keyed by (seed, stream, sample) and
carried from block to block in a :class:`DeliveryState` with the drops not yet reported and
the last read's messages, so any block partition gives the same bits.
"""

from dataclasses import dataclass
from typing import Optional, Tuple

import numpy
from numpy.typing import NDArray

from .draws import stream_number, uniforms
from ..algebra.timebase import NS_PER_S
from ..errors import ParameterError, require_int, require_real, require_seed

#: The largest stationary drop rate: at most every other sample lost.
MAX_DROP_PROBABILITY = 0.5
#: The longest mean run of consecutive drops, samples.
MAX_DROP_RUN_MEAN = 1e6
#: The longest FIFO read period, ns (as the clock's longest sample period).
MAX_READ_PERIOD_NS = NS_PER_S * 10**6

_DROP_STREAM = stream_number('delivery', 'drop')
_DUPLICATE_STREAM = stream_number('delivery', 'duplicate')


@dataclass(frozen=True)
class DeliveryState:
    """
    What the delivery carries from one block to the next.

    :param next_sample: the first sample of the next block.
    :param dropped: whether the sample before it was dropped (the chain's state).
    :param pending_drops: the samples dropped since the last message handed over.
    :param last_delivery_ns: the delivery time of the last message, ns, or None before any.
    :param last_burst_position: that message's position among those handed over at its time
        (-1 before any).
    """

    next_sample: int
    dropped: bool
    pending_drops: int
    last_delivery_ns: Optional[int]
    last_burst_position: int


@dataclass(frozen=True, eq=False)
class DeliveryPlan:
    """
    The messages the driver hands over for samples ``first ... first+count-1``, in order.

    One element per message in each array:

    :param first: the block's first sample.
    :param count: the block's number of samples.
    :param samples: the sample each message holds, int64.
    :param delivery_ns: when it is handed over, int64 ns of true time.
    :param duplicate: whether it is the second copy of the message before it.
    :param dropped_before: the samples dropped just before it (0 for a duplicate), int64.
    :param burst_position: its position among the messages handed over at the same time (0
        for the first), int64.
    :param bursts: the FIFO reads whose first message is in this block (0 without a FIFO).
    :param burst_stamps_read_time: the driver stamps every message with its delivery time
        (the read time), not per the stamping policy: the common FIFO bug.
    """

    first: int
    count: int
    samples: NDArray[numpy.int64]
    delivery_ns: NDArray[numpy.int64]
    duplicate: NDArray[numpy.bool_]
    dropped_before: NDArray[numpy.int64]
    burst_position: NDArray[numpy.int64]
    bursts: int
    burst_stamps_read_time: bool

    @property
    def drops(self) -> int:
        """Return the number of the block's samples that were dropped."""
        return self.count - int(numpy.count_nonzero(~self.duplicate))

    @property
    def duplicates(self) -> int:
        """Return the number of duplicate messages."""
        return int(numpy.count_nonzero(self.duplicate))

    @property
    def dropped_samples(self) -> NDArray[numpy.int64]:
        """Return the block's dropped samples, in order."""
        block = numpy.arange(self.first, self.first + self.count, dtype=numpy.int64)
        return numpy.setdiff1d(block, self.samples)


@dataclass(frozen=True)
class Delivery:
    """
    The driver's delivery of the sensor's samples; all default is ideal: each once, at tau_n.

    :param drop_probability: p, the stationary rate of dropped samples, in [0, 0.5].
    :param drop_run_mean: L, the mean number of consecutive drops in a run, samples, in
        [1, 1e6] (1: a drop is never followed by another; independent drops: ``1 / (1 - p)``).
    :param duplicate_probability: the probability that a kept sample is handed over twice,
        in [0, 1].
    :param read_period_ns: the FIFO's read period, ns, in [0, 1e15] (0: no FIFO, each sample
        handed over at its instant).
    :param read_phase_ns: the true instant of read 0, ns, in [0, read_period_ns - 1].
    :param burst_stamps_read_time: every message of a burst stamped with the read time (a
        common driver bug; needs a FIFO), carried to the stamping stage in the plan.
    :param seed: the seed of the drop and duplicate streams, in [0, 2**63 - 1].
    """

    drop_probability: float = 0.0
    drop_run_mean: float = 1.0
    duplicate_probability: float = 0.0
    read_period_ns: int = 0
    read_phase_ns: int = 0
    burst_stamps_read_time: bool = False
    seed: int = 0

    def __post_init__(self) -> None:
        """Validate the fields."""
        object.__setattr__(self, 'drop_probability', require_real(
            'drop_probability', self.drop_probability, 0.0, MAX_DROP_PROBABILITY))
        object.__setattr__(self, 'drop_run_mean', require_real(
            'drop_run_mean', self.drop_run_mean, 1.0, MAX_DROP_RUN_MEAN, 'samples'))
        object.__setattr__(self, 'duplicate_probability', require_real(
            'duplicate_probability', self.duplicate_probability, 0.0, 1.0))
        period = require_int('read_period_ns', self.read_period_ns, 0, MAX_READ_PERIOD_NS,
                             'ns (0: no FIFO)')
        object.__setattr__(self, 'read_period_ns', period)
        object.__setattr__(self, 'read_phase_ns', require_int(
            'read_phase_ns', self.read_phase_ns, 0, max(period - 1, 0),
            f'ns (below read_period_ns = {period})'))
        if not isinstance(self.burst_stamps_read_time, (bool, numpy.bool_)):
            raise ParameterError('burst_stamps_read_time', self.burst_stamps_read_time,
                                 'True or False')
        if self.burst_stamps_read_time and period == 0:
            raise ParameterError('burst_stamps_read_time', True,
                                 'False without a FIFO (read_period_ns = 0)')
        object.__setattr__(self, 'burst_stamps_read_time', bool(self.burst_stamps_read_time))
        object.__setattr__(self, 'seed', require_seed('seed', self.seed))

    @property
    def drop_after_kept(self) -> float:
        """Return ``a = p / (L (1 - p))``, the chance of a drop after a kept sample."""
        return self.drop_probability / (self.drop_run_mean * (1.0 - self.drop_probability))

    @property
    def drop_after_dropped(self) -> float:
        """Return ``b = 1 - 1/L``, the chance of a drop after a dropped sample."""
        return 1.0 - 1.0 / self.drop_run_mean

    @property
    def ideal(self) -> bool:
        """Return whether every sample is handed over once, at its instant, and nothing else."""
        return (self.drop_probability == 0.0 and self.duplicate_probability == 0.0
                and self.read_period_ns == 0)

    def initial_state(self) -> DeliveryState:
        """Return the state before sample 1: the chain drawn from its stationary law."""
        dropped = (self.drop_probability > 0.0
                   and bool(uniforms(self.seed, _DROP_STREAM, 0, 1)[0] < self.drop_probability))
        return DeliveryState(next_sample=1, dropped=dropped, pending_drops=0,
                             last_delivery_ns=None, last_burst_position=-1)

    def plan(self, first: int, instants_ns: NDArray[numpy.int64], state: DeliveryState
             ) -> Tuple[DeliveryPlan, DeliveryState]:
        """
        Return the plan of samples ``first ... first+len(instants_ns)-1`` and the new state.

        :param first: the first sample: the state's next sample.
        :param instants_ns: the samples' true instants tau_n, increasing int64 ns
            (:meth:`.SensorClock.instants`).
        :param state: the state after sample ``first - 1``.
        :raises ParameterError: for a block that does not continue the state, or instants
            that are not increasing int64.
        """
        first = require_int('first sample', first, 1)
        if first != state.next_sample:
            raise ParameterError('first sample', first,
                                 f'{state.next_sample}: the sample after the last block')
        instants_ns = _checked_instants(instants_ns)
        count = instants_ns.size
        dropped = self._dropped(first, count, state.dropped)
        kept_offsets = numpy.flatnonzero(~dropped)
        kept = first + kept_offsets
        copies = numpy.ones(kept.size, dtype=numpy.int64)
        if self.duplicate_probability > 0.0:
            draws = uniforms(self.seed, _DUPLICATE_STREAM, first, count)[kept_offsets]
            copies += draws < self.duplicate_probability
        originals = numpy.cumsum(copies) - copies  # each kept sample's first message
        messages = int(copies.sum())
        duplicate = numpy.zeros(messages, dtype=bool)
        duplicate[originals[copies == 2] + 1] = True
        dropped_before = numpy.zeros(messages, dtype=numpy.int64)
        dropped_before[originals] = numpy.diff(kept, prepend=first - 1 - state.pending_drops) - 1
        delivery_ns = numpy.repeat(instants_ns[kept_offsets], copies)
        if self.read_period_ns > 0:
            delivery_ns += (self.read_phase_ns - delivery_ns) % self.read_period_ns
        if messages and state.last_delivery_ns is not None and (
                delivery_ns[0] < state.last_delivery_ns):
            raise ParameterError('instants_ns', instants_ns, 'instants after those of the '
                                 'last block, whose last message was delivered at '
                                 f'{state.last_delivery_ns} ns')
        burst_position, new_reads = _burst_positions(delivery_ns, state)
        plan = DeliveryPlan(first=first, count=count, samples=numpy.repeat(kept, copies),
                            delivery_ns=delivery_ns, duplicate=duplicate,
                            dropped_before=dropped_before, burst_position=burst_position,
                            bursts=new_reads if self.read_period_ns > 0 else 0,
                            burst_stamps_read_time=self.burst_stamps_read_time)
        last = first + count - 1
        return plan, DeliveryState(
            next_sample=first + count,
            dropped=bool(dropped[-1]) if count else state.dropped,
            pending_drops=last - int(kept[-1]) if kept.size else state.pending_drops + count,
            last_delivery_ns=int(delivery_ns[-1]) if messages else state.last_delivery_ns,
            last_burst_position=(int(burst_position[-1]) if messages
                                 else state.last_burst_position))

    def _dropped(self, first: int, count: int, dropped_before: bool) -> NDArray[numpy.bool_]:
        """
        Return whether each sample is dropped: the chain run from the state before it.

        Sample n's uniform u_n maps the previous state s to ``u_n < (b if s else a)``: a
        constant where both thresholds agree (a reset), else s itself or its negation. So s_n
        is the value of the last reset (or the state carried in) flipped by the parity of the
        negations since: exact, in sample order, without a loop.

        :param first: the first sample.
        :param count: the number of samples.
        :param dropped_before: the state of sample ``first - 1``.
        """
        if self.drop_probability == 0.0:
            return numpy.zeros(count, dtype=bool)
        u = uniforms(self.seed, _DROP_STREAM, first, count)
        if_kept = u < self.drop_after_kept
        if_dropped = u < self.drop_after_dropped
        resets = if_kept == if_dropped
        parity = (numpy.cumsum(if_kept & ~if_dropped) & 1).astype(bool)
        # each reset's value less the parity so far, so that flipping by the parity restores it
        values = numpy.concatenate(([dropped_before], (if_kept ^ parity)[resets]))
        return values[numpy.cumsum(resets)] ^ parity


def _checked_instants(instants_ns: object) -> NDArray[numpy.int64]:
    """
    Return the instants as a 1-D int64 array, or raise naming the first that does not increase.

    :param instants_ns: the candidate instants.
    """
    if not (isinstance(instants_ns, numpy.ndarray) and instants_ns.ndim == 1
            and instants_ns.dtype == numpy.int64):
        raise ParameterError('instants_ns', instants_ns, 'a 1-D int64 array of true ns')
    steps = numpy.diff(instants_ns)
    if steps.size and steps.min() <= 0:
        bad = int(numpy.argmax(steps <= 0)) + 1
        raise ParameterError(f'instants_ns[{bad}]', int(instants_ns[bad]),
                             f'an instant after instants_ns[{bad - 1}] = '
                             f'{int(instants_ns[bad - 1])} ns: the instants increase')
    return instants_ns


def _burst_positions(delivery_ns: NDArray[numpy.int64], state: DeliveryState
                     ) -> Tuple[NDArray[numpy.int64], int]:
    """
    Return each message's position among those at its delivery time, and the new times.

    A first delivery time equal to the last block's continues its read.

    :param delivery_ns: the delivery times, non-decreasing, none before the last block's.
    :param state: the state after the last block.
    """
    if delivery_ns.size == 0:
        return numpy.zeros(0, dtype=numpy.int64), 0
    last = state.last_delivery_ns
    indices = numpy.arange(delivery_ns.size, dtype=numpy.int64)
    new_time = numpy.ones(delivery_ns.size, dtype=bool)
    new_time[1:] = delivery_ns[1:] != delivery_ns[:-1]
    starts = numpy.maximum.accumulate(numpy.where(new_time, indices, 0))
    positions = indices - starts
    continued = last is not None and int(delivery_ns[0]) == last
    if continued:
        positions[starts == 0] += state.last_burst_position + 1
    return positions, int(numpy.count_nonzero(new_time)) - int(continued)


__all__ = ['Delivery', 'DeliveryPlan', 'DeliveryState']
