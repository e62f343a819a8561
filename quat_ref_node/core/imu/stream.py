"""
The one stream of measured IMU ticks: the exact truth, block by block, through the sensor.

An :class:`ImuStream` is built once from the resolved configuration. It gives the truth of tick
0, then consecutive blocks of ticks from tick 1, each a :class:`StreamBlock`: the exact truth
(a :class:`~quat_ref_node.core.motion.ticks.TickBlock`) and what the sensor reports of it (a
:class:`~quat_ref_node.core.imu.error_model.MeasuredBlock`, or None for an ideal sensor).
Between the two stand the stream's stages, in order, each carrying its own state from block to
block: the sensor-error model (:class:`SensorErrors`) and its faults (:class:`SensorFaults`).
A stage is anything with ``initial_state()`` and ``apply(block, state) -> (block, state)``
(:class:`StreamStage`), so a band-limited front end joins the list without any consumer
changing. The sensor's timing
(:class:`~quat_ref_node.core.imu.sensor_timing.SensorTiming`, docs/timing.md) brackets the
stages: before them its clock sets the true intervals of the sensor's samples, which the stages
measure instead of the ticks (``StreamBlock.samples``), and after them its driver stamps and
hands over the messages (``StreamBlock.delivered``); the ticks' truth stays on the tick grid.
Every consumer (the node, the bag writer, ``quat_ref increments``, ``allan``, ``bench`` and the
campaign runner) reads this stream and keeps no tick loop of its own. Typical use::

    stream = ImuStream.of(model, Timebase(dt_ns), gravity=9.80665, errors=error_model)
    for block in stream.blocks(1, ticks):
        use(block.truth, block.measured)
"""

from dataclasses import dataclass, replace
from typing import Any, Iterator, List, Optional, Protocol, Sequence, Tuple, TYPE_CHECKING

import numpy
from numpy.typing import NDArray

from ..algebra.rotation import IDENTITY
from ..algebra.timebase import MAX_STAMP_NS, ns_to_seconds, Timebase
from ..algebra.trig_series import Harmonics
from ..errors import DescriptionError, ParameterError
from ..motion.description import ModelDescription
from ..motion.models import ReferenceModel, STANDARD_GRAVITY
from ..motion.navigation import NavigationBlock, NavigationMotion
from ..motion.ticks import (block_ranges, check_ticks, compute_block, DEFAULT_BLOCK, imu_positions,
                            initial_truth, TickBlock)

if TYPE_CHECKING:  # the error model and the timing need scipy: loaded only when they are on
    from .error_model import ErrorModelDescription, ImuErrorModel, MeasuredBlock
    from .faults import FaultedBlock, Faults
    from .front_end_output import FrontEndOutput, FrontEnds
    from .sensor_timing import DeliveredMessages, SensorTiming


@dataclass(frozen=True)
class StreamBlock:
    """
    Consecutive ticks of the stream: their exact truth and what the sensor reports.

    :param truth: the exact values of the ticks.
    :param measured: the sensor's measurement with its injected errors, or None for an ideal
        sensor (the measurement is the truth): of the samples when the sensor has its own
        clock.
    :param samples: with a sensor clock that is not ideal, the exact values of its samples
        ``first ...``, each over its true interval (stamped with its true instant, ``t0 +
        tau_n``); None: the samples are the ticks.
    :param delivered: with a sensor timing, the messages its driver hands over of the block's
        samples, with their stamps and truths; None: each sample once, on its tick, stamped
        exactly.
    :param intervals: with a sensor timing, the samples' true intervals ``(starts, ends)``,
        int64 ns of model time; None: the ticks'.
    :param faults: with faults, the truth of each sample's (the kinds and axes active).
    :param front_end: with a band-limited front end, its exact noiseless output of each sample
        (docs/front_end.md), the shape of the samples; None: the sensor sees the true means.
    """

    truth: TickBlock
    measured: Optional['MeasuredBlock'] = None
    samples: Optional[TickBlock] = None
    delivered: Optional['DeliveredMessages'] = None
    intervals: Optional[Tuple[NDArray[numpy.int64], NDArray[numpy.int64]]] = None
    faults: Optional['FaultedBlock'] = None
    front_end: Optional[TickBlock] = None

    @property
    def exact_samples(self) -> TickBlock:
        """Return the exact samples' true means: its samples, or the ticks on an ideal clock."""
        return self.truth if self.samples is None else self.samples

    @property
    def sensed(self) -> TickBlock:
        """Return what the sensor's errors act on: the front end's output, or the samples."""
        return self.exact_samples if self.front_end is None else self.front_end

    @property
    def first(self) -> int:
        """Return the first tick index."""
        return self.truth.first

    @property
    def count(self) -> int:
        """Return the number of ticks."""
        return self.truth.count


class TruthSource(Protocol):
    """Where the exact ticks come from: a motion, or a sensor at rest."""

    timebase: Timebase

    def initial(self) -> TickBlock:
        """Return the truth of tick 0."""

    def block(self, first: int, count: int) -> TickBlock:
        """Return the exact ticks ``first ... first+count-1``."""


class StreamStage(Protocol):
    """One stage between the truth and what the sensor delivers, with state across blocks."""

    def initial_state(self) -> Any:
        """Return the state before tick 1."""

    def apply(self, block: StreamBlock, state: Any) -> Tuple[StreamBlock, Any]:
        """Return the block as this stage leaves it, and the state to continue with."""


@dataclass(frozen=True)
class MotionTruth:
    """
    The exact ticks of a rotation model, with navigation-grade motion around it or not.

    :param model: the rotation model.
    :param timebase: tick length and stamp origin.
    :param gravity: g, m/s^2, for the specific force of a body pivoting in place, or None to
        leave the force out (with navigation the motion has its own).
    :param motion: the navigation-grade motion around ``model``, or None.
    """

    model: ReferenceModel
    timebase: Timebase
    gravity: Optional[float] = None
    motion: Optional[NavigationMotion] = None

    def initial(self) -> TickBlock:
        """Return the truth of tick 0."""
        return initial_truth(self.model, self.timebase, self.motion)

    def block(self, first: int, count: int) -> TickBlock:
        """Return the exact ticks ``first ... first+count-1``."""
        return compute_block(self.model, self.timebase, first, count, self.gravity,
                             self.motion)

    def between(self, first: int, starts_ns: NDArray[numpy.int64],
                ends_ns: NDArray[numpy.int64]) -> TickBlock:
        """
        Return the exact samples ``first ...`` over the intervals ``[starts_ns, ends_ns]``.

        Each holds the exact mean rate and force over its own interval (``means_between``)
        and the attitude at its end, stamped ``t0 + end``.

        :param first: the first sample.
        :param starts_ns: each interval's start, int64 ns of model time.
        :param ends_ns: each interval's end, int64 ns.
        """
        dt_ns, t0_ns = self.timebase.dt_ns, self.timebase.t0_ns
        stamps = ends_ns + t0_ns
        lengths = ns_to_seconds(ends_ns - starts_ns)[:, None]
        if self.motion is not None:
            means = self.motion.means_between(starts_ns, ends_ns, dt_ns)
            states = self.motion.truth_at_stamps(stamps, t0_ns, dt_ns)
            navigation = NavigationBlock(**vars(means), **vars(states))
            return TickBlock(first=first, stamps_ns=stamps, increments=means.increments,
                             rates=means.increments / lengths,
                             quaternions=states.imu_quaternion,
                             specific_force=means.mean_specific_force, navigation=navigation,
                             imu_position=imu_positions(self.motion, states))
        increments, force = self.model.means_between(starts_ns, ends_ns, dt_ns,
                                                     self.gravity or 0.0)
        return TickBlock(first=first, stamps_ns=stamps, increments=increments,
                         rates=increments / lengths,
                         quaternions=self.model.quaternion_at_stamps(stamps, t0_ns, dt_ns),
                         specific_force=None if self.gravity is None else force)


@dataclass(frozen=True)
class RestTruth:
    """
    A sensor at rest and level: no rotation, the specific force +g on z.

    :param timebase: tick length and stamp origin.
    :param gravity: g, m/s^2.
    """

    timebase: Timebase
    gravity: float = STANDARD_GRAVITY

    def initial(self) -> TickBlock:
        """Return the truth of tick 0: the identity attitude."""
        return self._block(0, 1, empty=True)

    def block(self, first: int, count: int) -> TickBlock:
        """Return ticks ``first ... first+count-1`` at rest."""
        first, count = check_ticks(first, count, self.timebase.dt_ns)
        return self._block(first, count, empty=False)

    def _block(self, first: int, count: int, empty: bool) -> TickBlock:
        zeros = numpy.zeros((0 if empty else count, 3))
        force = numpy.array([0.0, 0.0, self.gravity])
        return TickBlock(first=first, stamps_ns=self.timebase.stamps_ns(first, count),
                         increments=zeros, rates=zeros,
                         quaternions=numpy.tile(IDENTITY, (count, 1)),
                         specific_force=None if empty else numpy.tile(force, (count, 1)))


def sample_intervals(block: StreamBlock, dt_ns: int
                     ) -> Tuple[NDArray[numpy.int64], NDArray[numpy.int64]]:
    """
    Return the block's samples' intervals ``(starts, ends)``, int64 ns of model time.

    :param block: the block (its sensor timing's intervals, or none: the ticks').
    :param dt_ns: the tick length, ns.
    """
    if block.intervals is not None:
        return block.intervals
    ends = dt_ns * numpy.arange(block.first, block.first + block.count, dtype=numpy.int64)
    return ends - dt_ns, ends


@dataclass(frozen=True)
class FrontEndStage:
    """
    The stage of the band-limited front end: the exact noiseless output of each sample.

    :param output: the front ends bound to the model (docs/front_end.md).
    """

    output: 'FrontEndOutput'

    def initial_state(self) -> Any:
        """Return None: the output is the steady state, exact at any sample on its own."""
        return None

    def apply(self, block: StreamBlock, state: Any) -> Tuple[StreamBlock, Any]:
        """Return the block with the front end's output of its samples."""
        starts, ends = sample_intervals(block, self.output.dt_ns)
        return replace(block, front_end=self.output.block(block.exact_samples, starts,
                                                          ends)), state


@dataclass(frozen=True)
class SensorErrors:
    """
    The stage of the sensor-error model: the one place its pipeline is applied.

    :param model: the error pipeline at the stream's tick length.
    :param magnetometer: the magnetometer is simulated: it measures the tick-mean field of the
        navigation-grade motion.
    """

    model: 'ImuErrorModel'
    magnetometer: bool = False

    def initial_state(self) -> Any:
        """Return the error model's state before tick 1."""
        return self.model.initial_state()

    def apply(self, block: StreamBlock, state: Any) -> Tuple[StreamBlock, Any]:
        """Return the block with the sensor's measurement, and the errors' state."""
        field = block.sensed.navigation.mean_magnetic_field if self.magnetometer else None
        measured, state = self.model.apply(self._nominal(block, block.sensed), state, field)
        if block.front_end is not None:
            # The errors act on the front end's output; the truth (truth/imu) stays the means.
            exact = self._nominal(block, block.exact_samples)
            force = exact.specific_force
            measured = replace(measured, true_increments=exact.increments,
                               true_rates=exact.rates, true_specific_force=force,
                               true_velocity_increments=None if force is None
                               else force * self.model.timebase.dt)
        return replace(block, measured=measured), state

    def _nominal(self, block: StreamBlock, values: TickBlock) -> TickBlock:
        if block.samples is None:
            return values
        # The errors act on each sample's mean rate and force as on a tick of the nominal
        # length (docs/timing.md §4): its increment in the sensor's units is mean x dt.
        return replace(values, increments=values.rates * self.model.timebase.dt)


@dataclass(frozen=True)
class SensorFaults:
    """
    The stage of the sensor's faults, on the measurement of the sensor-error stage before it.

    :param faults: the faults (docs/timing.md §9).
    :param dt_ns: the tick length, ns (the samples' intervals without a sensor clock).
    """

    faults: 'Faults'
    dt_ns: int

    def initial_state(self) -> Any:
        """Return the faults' state before sample 1."""
        return self.faults.initial_state()

    def apply(self, block: StreamBlock, state: Any) -> Tuple[StreamBlock, Any]:
        """Return the block with the faulted measurement and its truth, and the state."""
        starts, ends = sample_intervals(block, self.dt_ns)
        measured = block.measured
        faulted, state = self.faults.apply(block.first, ends, ends - starts,
                                           measured.measured_rates,
                                           measured.measured_specific_force, state)
        dt = ns_to_seconds(self.dt_ns)  # the measurement's increments are its mean x dt
        changes: dict = {}
        if faulted.rates is not measured.measured_rates:
            changes.update(measured_rates=faulted.rates, measured_increments=faulted.rates * dt)
        if faulted.force is not measured.measured_specific_force:
            changes.update(measured_specific_force=faulted.force,
                           measured_velocity_increments=faulted.force * dt)
        return replace(block, measured=replace(measured, **changes), faults=faulted), state


class ImuStream:
    """
    The measured IMU: the exact ticks of a truth source through the stream's stages.

    Blocks are consecutive and bit-identical whatever partition computes them: every stage's
    draws are keyed by tick (docs/sensor_errors.md §4).
    """

    def __init__(self, truth: TruthSource, stages: Sequence[StreamStage] = (),
                 timing: Optional['SensorTiming'] = None) -> None:
        """
        Build the stream.

        :param truth: the exact ticks.
        :param stages: the stages, in order, from the truth to what the sensor delivers.
        :param timing: the sensor's clock, stamps and delivery, or None: each sample on its
            tick, stamped exactly, handed over once (the ideal timing is left out as None).
        :raises ParameterError: for a timing of another tick length, or on a truth source
            without samples between ticks (a sensor at rest).
        """
        self.truth = truth
        self.stages = tuple(stages)
        if timing is not None and timing.dt_ns != truth.timebase.dt_ns:
            raise ParameterError('timing dt_ns', timing.dt_ns,
                                 f"the stream's tick length, {truth.timebase.dt_ns} ns")
        if timing is not None and not isinstance(truth, MotionTruth):
            raise ParameterError('timing', 'a sensor timing', 'none for a sensor at rest')
        self.timing = timing

    @classmethod
    def of(cls, model: ReferenceModel, timebase: Timebase, gravity: Optional[float] = None,
           motion: Optional[NavigationMotion] = None, errors: Optional['ImuErrorModel'] = None,
           magnetometer: bool = False, timing: Optional['SensorTiming'] = None,
           faults: Optional['Faults'] = None, front_end: Optional['FrontEnds'] = None
           ) -> 'ImuStream':
        """
        Return the stream of a configuration.

        :param model: the rotation model.
        :param timebase: tick length and stamp origin.
        :param gravity: g, m/s^2, or None (see :class:`MotionTruth`).
        :param motion: the navigation-grade motion around ``model``, or None.
        :param errors: the sensor-error pipeline at this tick length, or None: an ideal sensor.
        :param magnetometer: the motion's magnetometer is on (its field is measured too).
        :param timing: the sensor's timing, or None (see :meth:`__init__`).
        :param faults: the sensor's faults, acting on the errors' measurement, or None.
        :param front_end: the sensors' band-limited front ends, first of the stages (the errors
            act on their output, and the white noise goes through them: ``errors`` is rebuilt
            with them unless it has its own), or None.
        :raises ParameterError: for faults without errors (nothing measured to fault), or a
            front end's internal rate the tick does not divide.
        """
        if front_end is not None and errors is not None and errors.front_end is None:
            errors = errors.with_front_end(front_end)  # its white noise goes through it
        stages: Tuple[StreamStage, ...] = () if errors is None else (
            SensorErrors(errors, magnetometer),)
        if front_end is not None:
            stages = (front_end_stage(front_end, model, timebase, gravity, motion),) + stages
        if faults is not None:
            if errors is None:
                raise ParameterError('faults', 'faults', 'none without a sensor-error model: '
                                     'they act on the measured values')
            stages += (SensorFaults(faults, timebase.dt_ns),)
        return cls(MotionTruth(model, timebase, gravity, motion), stages, timing)

    @classmethod
    def at_rest(cls, errors: 'ImuErrorModel', gravity: float = STANDARD_GRAVITY
                ) -> 'ImuStream':
        """
        Return the stream of a sensor at rest and level (for Allan variance).

        :param errors: the sensor-error pipeline; its tick length is the stream's.
        :param gravity: g, m/s^2.
        """
        return cls(RestTruth(errors.timebase, gravity), (SensorErrors(errors),))

    @classmethod
    def from_descriptions(cls, model: ModelDescription,
                          errors: Optional['ErrorModelDescription'] = None,
                          magnetometer: bool = False) -> 'ImuStream':
        """
        Return the stream a run published, from its latched descriptions, bit for bit.

        :param model: the model description (``quat_ref/model``, or a bag's custom data).
        :param errors: the error model description (``quat_ref/imu_model``), or None: the
            exact values.
        :param magnetometer: also measure the field (the run published ``imu/mag``); the
            gyro's and accelerometer's values do not depend on it.
        """
        gravity = model.gravity if model.gravity > 0.0 else None
        motion = None if model.navigation is None else model.build_motion()
        return cls.of(model.build_model(), model.timebase(), gravity, motion,
                      None if errors is None else errors.build(model.t0_ns), magnetometer,
                      described_timing(model), described_faults(model),
                      described_front_end(model))

    def starting_at(self, t0_ns: int) -> 'ImuStream':
        """
        Return the same stream with tick 0 stamped ``t0_ns`` (stamps change, values do not).

        :param t0_ns: the stamp of tick 0, ns.
        """
        timebase = Timebase(self.timebase.dt_ns, t0_ns)
        return ImuStream(replace(self.truth, timebase=timebase), self.stages, self.timing)

    @property
    def timebase(self) -> Timebase:
        """Return the stream's tick length and stamp origin."""
        return self.truth.timebase

    @property
    def error_model(self) -> Optional['ImuErrorModel']:
        """Return the sensor-error pipeline, or None for an ideal sensor."""
        for stage in self.stages:
            if isinstance(stage, SensorErrors):
                return stage.model
        return None

    @property
    def last_stamped_tick(self) -> int:
        """Return the last tick whose stamp a ROS message holds (int32 seconds)."""
        return (MAX_STAMP_NS - self.timebase.t0_ns) // self.timebase.dt_ns

    def initial_truth(self) -> TickBlock:
        """Return the truth of tick 0 (it covers no interval: no increments, no measurement)."""
        return self.truth.initial()

    def blocks(self, first: int, count: int, block_size: int = DEFAULT_BLOCK,
               first_block: Optional[int] = None) -> Iterator[StreamBlock]:
        """
        Yield ticks ``first ... first+count-1`` in consecutive blocks, through every stage.

        The stages carry state from tick 1 (a Gauss-Markov bias, the quantizer's carry), so
        with any stage the ticks before ``first`` are computed too, and not yielded.

        :param first: the first tick yielded (>= 1).
        :param count: the number of ticks yielded (>= 0).
        :param block_size: ticks per block.
        :param first_block: the size of the first block yielded, if not ``block_size`` (the
            node starts with a small one).
        :raises ParameterError: for a range past the model-time limit or a bad block size.
        """
        first, count = check_ticks(first, count, self.timebase.dt_ns)
        states = [stage.initial_state() for stage in self.stages]
        if self.timing is not None:
            states.append(self.timing.initial_state())
        skipped = first - 1 if states else 0
        for start, size in block_ranges(first - skipped, skipped, block_size):
            self._through_stages(start, size, states)
        for start, size in block_ranges(first, count, block_size, first_block):
            yield self._through_stages(start, size, states)

    def _through_stages(self, first: int, count: int, states: List[Any]) -> StreamBlock:
        # One block: the truth, then each stage in order, its state updated in place; the
        # timing's state, last, is taken before the stages (intervals) and after (delivery).
        block = StreamBlock(self.truth.block(first, count))
        timing = self.timing
        if timing is not None:
            starts, ends, states[-1] = timing.intervals(first, count, states[-1])
            block = replace(block, intervals=(starts, ends))
            if not timing.clock.ideal:
                block = replace(block, samples=self.truth.between(first, starts, ends))
        for index, stage in enumerate(self.stages):
            block, states[index] = stage.apply(block, states[index])
        if timing is not None:
            delivered, states[-1] = timing.deliver(first, starts, ends, states[-1])
            block = replace(block, delivered=delivered)
        return block


def described_timing(model: ModelDescription) -> Optional['SensorTiming']:
    """
    Return the sensor timing a model description carries, or None for the ideal one.

    :param model: the model description.
    :raises DescriptionError: for a timing field out of its range.
    """
    if model.timing is None:
        return None
    from .sensor_timing import SensorTiming  # the stamps' fit needs scipy: only with a timing
    try:
        timing = SensorTiming.of(model.dt_ns, model.timing)
    except ParameterError as error:
        raise DescriptionError(f'timing.{error.name}', error.value, error.allowed) from None
    return None if timing.ideal else timing


def described_faults(model: ModelDescription) -> Optional['Faults']:
    """
    Return the faults a model description carries, or None.

    :param model: the model description.
    :raises DescriptionError: for a fault out of its range.
    """
    if model.faults is None:
        return None
    from .faults import Faults  # its draws need scipy: only with faults
    try:
        return Faults.from_description(model.faults)
    except (ParameterError, TypeError, KeyError):
        raise DescriptionError('faults', model.faults, 'the faults Faults.description '
                               'writes') from None


def front_end_stage(front_end: 'FrontEnds', model: ReferenceModel, timebase: Timebase,
                    gravity: Optional[float], motion: Optional[NavigationMotion]
                    ) -> FrontEndStage:
    """
    Return the stage of a front end on the motion's rate and force.

    Without errors it only gives ``StreamBlock.front_end``.

    The parameters refuse a front end without errors (front_end_rows), so that every
    published sensor value is the measured one; a stream rebuilt from a description without
    its error model still gives the noiseless output.

    :param front_end: the front ends.
    :param model: the rotation model.
    :param timebase: the stream's tick timing.
    :param gravity: g, m/s^2, or None.
    :param motion: the navigation-grade motion (its own rate and force), or None.
    :raises ParameterError: for an internal rate the tick does not divide.
    """
    if motion is not None:
        rate, force = motion.sensor_harmonics()
    else:
        rate, unit = model.rate_harmonics(), model.force_harmonics()
        force = None if gravity is None else Harmonics(
            unit.vectors, unit.base, gravity * unit.cos_coefficients,
            gravity * unit.sin_coefficients)
    return FrontEndStage(front_end.output(rate, force, timebase.dt_ns))


def described_front_end(model: ModelDescription) -> Optional['FrontEnds']:
    """
    Return the front ends a model description carries, or None.

    :param model: the model description.
    :raises DescriptionError: naming ``front_end.<sensor>.<field>`` out of its range.
    """
    if model.front_end is None:
        return None
    from .front_end_output import FrontEnds
    try:
        front_ends = FrontEnds.from_description(model.front_end)
        front_ends.check(model.dt_ns)
    except ParameterError as error:
        raise DescriptionError(f'front_end.{error.name}', error.value, error.allowed) from None
    return front_ends
