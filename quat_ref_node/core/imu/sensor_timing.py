"""
The sensor's timing as one configuration: its clock, the driver's stamps and its delivery.

:class:`SensorTiming` gathers the three parts of docs/timing.md (the clock §2, the stamps §7,
the delivery §8), with one seed, into what the measured-IMU stream needs: the true intervals
of the samples of a block (:meth:`SensorTiming.intervals`) and, once the samples are
measured, the messages the driver hands over of them with their stamps and truths
(:meth:`SensorTiming.deliver`, a :class:`DeliveredMessages`). Its presets
(:data:`TIMING_PRESETS`) are the drivers users meet; ``ideal``, every part at its default, is
today's tick grid, stamped exactly, and the stream then leaves the timing out altogether.
"""

from dataclasses import asdict, dataclass
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy
from numpy.typing import NDArray

from .clock import ClockState, SensorClock
from .delivery import Delivery, DeliveryPlan, DeliveryState
from .stamps import DriverStamps, StampState
from .timing_presets import SEED_NAME, TIMING_FIELDS, TIMING_PRESETS
from ..errors import ParameterError, require_seed


@dataclass(frozen=True)
class TimingState:
    """
    What the timing carries from one block to the next: each part's state.

    :param clock: the clock's (the next sample, the last instant, the drift).
    :param stamps: the stamps' (the fit's filter and held line).
    :param delivery: the delivery's (the drop chain, the drops not yet reported, the read).
    """

    clock: ClockState
    stamps: StampState
    delivery: DeliveryState


@dataclass(frozen=True, eq=False)
class DeliveredMessages(DeliveryPlan):
    """
    The delivery plan of one block of samples, with each message's stamp and sample truth.

    The plan's fields (the samples, delivery times, duplicates, drops before each, burst
    positions, bursts) and one element per message in each added array; ``rows`` selects the
    block's sample each holds, so a consumer takes the sample's values with ``values[rows]``.

    :param rows: the index of each message's sample in the block, ``samples - first``, int64.
    :param stamps_ns: the stamp the driver writes, int64 ns of model time (the node adds t0).
    :param true_starts_ns: the true start ``tau_(n-1)`` of the sample's interval, int64 ns.
    :param true_instants_ns: its true instant ``tau_n``, the interval's end, int64 ns.
    """

    rows: NDArray[numpy.int64]
    stamps_ns: NDArray[numpy.int64]
    true_starts_ns: NDArray[numpy.int64]
    true_instants_ns: NDArray[numpy.int64]

    @property
    def messages(self) -> int:
        """Return the number of messages."""
        return len(self.rows)


@dataclass(frozen=True)
class SensorTiming:
    """
    The sensor's clock, the driver's stamps and its delivery, at one tick length and seed.

    :param clock: when the sensor samples (docs/timing.md §2).
    :param stamps: what the driver writes in each stamp (§7).
    :param delivery: what it hands over, and when (§8).
    """

    clock: SensorClock
    stamps: DriverStamps
    delivery: Delivery

    def __post_init__(self) -> None:
        """Refuse parts of different tick lengths, or a first interval before model time 0."""
        if self.stamps.dt_ns != self.clock.dt_ns:
            raise ParameterError('dt_ns', self.stamps.dt_ns,
                                 f"the clock's tick length, {self.clock.dt_ns} ns")
        start = self.clock.initial_state().last_instant_ns
        if start < 0:
            # tau_0 starts sample 1's interval; model time, and the models, start at 0.
            raise ParameterError(
                'offset_ns', self.clock.offset_ns,
                f'at least {self.clock.offset_ns - start} ns: with jitter_ns '
                f'{self.clock.jitter_ns:g} and seed {self.clock.seed} sample 0 is taken '
                f'{-start} ns before model time 0, where the run starts')

    @classmethod
    def of(cls, dt_ns: int, values: Mapping[str, Any]) -> 'SensorTiming':
        """
        Return the timing of flat values: the fields of the three parts, and ``seed``.

        :param dt_ns: the tick length, ns.
        :param values: field values by name (:data:`TIMING_FIELDS`); a name absent takes its
            part's default.
        :raises ParameterError: for an unknown name or a value out of its range, named.
        """
        unknown = sorted(set(values) - set(TIMING_FIELDS) - {SEED_NAME})
        if unknown:
            raise ParameterError(unknown[0], values[unknown[0]], 'a field of the timing: '
                                 + ', '.join((*TIMING_FIELDS, SEED_NAME)))
        seed = require_seed(SEED_NAME, values.get(SEED_NAME, 0))
        parts = {}
        for part, kind in _PARTS:
            given = {name: values[name] for name, owner in TIMING_FIELDS.items()
                     if owner == part and name in values}
            if part != 'delivery':
                given['dt_ns'] = dt_ns
            parts[part] = kind(**given, seed=seed)
        return cls(**parts)

    @classmethod
    def ideal_at(cls, dt_ns: int) -> 'SensorTiming':
        """
        Return the ideal timing: each sample on its tick, stamped exactly, handed over once.

        :param dt_ns: the tick length, ns.
        """
        return cls.of(dt_ns, {})

    @property
    def dt_ns(self) -> int:
        """Return the tick length, ns: the sensor's nominal sample period."""
        return self.clock.dt_ns

    @property
    def seed(self) -> int:
        """Return the seed of every timing draw."""
        return self.clock.seed

    @property
    def ideal(self) -> bool:
        """Return whether the timing changes nothing: every part ideal."""
        return self.clock.ideal and self.stamps.ideal and self.delivery.ideal

    def values(self) -> Dict[str, Any]:
        """Return the flat values that :meth:`of` takes back: every field that is not default."""
        defaults = SensorTiming.ideal_at(self.dt_ns)
        result: Dict[str, Any] = {}
        for part, _ in _PARTS:
            mine, plain = asdict(getattr(self, part)), asdict(getattr(defaults, part))
            result.update({name: mine[name] for name, owner in TIMING_FIELDS.items()
                           if owner == part and mine[name] != plain[name]})
        if self.seed:
            result[SEED_NAME] = self.seed
        return result

    def initial_state(self) -> TimingState:
        """Return the state before sample 1."""
        return TimingState(self.clock.initial_state(), self.stamps.initial_state(),
                           self.delivery.initial_state())

    def intervals(self, first: int, count: int, state: TimingState
                  ) -> Tuple[NDArray[numpy.int64], NDArray[numpy.int64], TimingState]:
        """
        Return the true intervals ``[tau_(n-1), tau_n]`` of samples ``first ...``, and the state.

        :param first: the first sample: the state's next sample.
        :param count: the number of samples.
        :param state: the state after sample ``first - 1``.
        """
        starts, ends, clock = self.clock.intervals(first, count, state.clock)
        return starts, ends, TimingState(clock, state.stamps, state.delivery)

    def deliver(self, first: int, starts_ns: NDArray[numpy.int64],
                instants_ns: NDArray[numpy.int64], state: TimingState
                ) -> Tuple[DeliveredMessages, TimingState]:
        """
        Return the messages handed over of samples ``first ...`` and the state after them.

        The stamps come from the driver's policy, except in a burst of a driver that stamps
        with the read time (``burst_stamps_read_time``): there the stamp is the delivery time
        plus the time offset.

        :param first: the first sample: the state's next sample.
        :param starts_ns: the samples' true starts ``tau_(n-1)``, int64 ns.
        :param instants_ns: their true instants ``tau_n``, increasing int64 ns.
        :param state: the state after sample ``first - 1``.
        """
        stamped, stamps_state = self.stamps.stamps(first, instants_ns, state.stamps)
        plan, delivery_state = self.delivery.plan(first, instants_ns, state.delivery)
        rows = plan.samples - first
        stamps = (plan.delivery_ns + self.stamps.time_offset_ns if plan.burst_stamps_read_time
                  else stamped.stamps_ns[rows])
        messages = DeliveredMessages(**vars(plan), rows=rows, stamps_ns=stamps,
                                     true_starts_ns=starts_ns[rows],
                                     true_instants_ns=instants_ns[rows])
        return messages, TimingState(state.clock, stamps_state, delivery_state)


#: The parts of the timing: (attribute, class), in :data:`TIMING_FIELDS`' order.
_PARTS = (('clock', SensorClock), ('stamps', DriverStamps), ('delivery', Delivery))


def timing_of(preset: str, dt_ns: int, overrides: Mapping[str, Any],
              seed: int = 0, name: str = 'timing') -> Optional[SensorTiming]:
    """
    Return the timing of a preset with values overridden, or None when it is ideal.

    :param preset: a key of :data:`TIMING_PRESETS`.
    :param dt_ns: the tick length, ns.
    :param overrides: field values that replace the preset's.
    :param seed: the seed of every timing draw.
    :param name: the parameters' prefix, for the messages (``timing``).
    :raises ParameterError: naming ``<name>.<field>`` and its allowed range.
    """
    if preset not in TIMING_PRESETS:
        raise ParameterError(f'{name}.preset', preset, 'one of ' + ', '.join(TIMING_PRESETS))
    values = {**TIMING_PRESETS[preset](dt_ns), **overrides, SEED_NAME: seed}
    try:
        timing = SensorTiming.of(dt_ns, values)
    except ParameterError as error:
        raise ParameterError(f'{name}.{error.name}', error.value, error.allowed) from None
    return None if timing.ideal else timing


__all__ = ['DeliveredMessages', 'SensorTiming', 'timing_of', 'TimingState']
