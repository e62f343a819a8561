"""
The sensor's faults: an axis stuck, a bias step, saturation, a dead axis, spikes.

Each fault acts on one axis of one sensor (``gyro``: the measured angular rate, rad/s;
``accel``: the measured specific force, m/s^2) of each sample's measured mean value
(docs/timing.md §9). Sample ``n`` is in a fault's window when its true instant ``tau_n`` (int64
ns of model time, :class:`.clock.SensorClock`) lies in it:

- ``stuck``: the axis holds the value it had at the last sample before the window (at sample
  1, the first sample's own value);
- ``bias_step``: ``value`` is added;
- ``saturation``: the axis is clamped to ``[-value, value]``;
- ``dead_zero``, ``dead_nan``: the axis reads 0.0 or NaN, as a real driver sends;
- ``spike``: ``+value`` or ``-value`` (the sign drawn) is added at one sample.

A fault is **scheduled**, its window ``[start_ns, start_ns + duration_ns)`` (duration 0: to the
end; a scheduled spike fires at the first sample at or after ``start_ns``), or **drawn**: an
event starts at sample ``n`` with probability ``1 - exp(-rate (tau_n - tau_(n-1)))``, from the
uniform of word ``n`` of its own stream, and lasts ``[tau_n, tau_n + duration_ns)`` (a spike:
sample ``n``); overlapping episodes merge. The faults act in the order listed, each on the
values the ones before it left. What is carried from block to block (the last instant, each
drawn episode's end, each stuck fault's held and last values) is a :class:`FaultState`, so any
block partition gives the same bits. The truth of each sample is a mask of the kinds active
(:data:`KIND_BITS`) and one of the axes they act on (:func:`axis_bit`).
"""

from dataclasses import dataclass, fields, replace
from decimal import Decimal, InvalidOperation, ROUND_HALF_UP
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple

import numpy
from numpy.typing import NDArray

from .draws import stream_number, uniforms
from ..algebra.timebase import MODEL_TIME_LIMIT_NS, NS_PER_S
from ..errors import ParameterError, quoted, require_int, require_real, require_seed

#: The fault kinds, in the order of their truth bits.
KINDS = ('stuck', 'bias_step', 'saturation', 'dead_zero', 'dead_nan', 'spike')
#: Truth mask bits of the kinds: a sample's ``kinds`` has the bit of each kind active at it.
STUCK, BIAS_STEP, SATURATION, DEAD_ZERO, DEAD_NAN, SPIKE = (1 << k for k in range(len(KINDS)))
KIND_BITS: Dict[str, int] = dict(zip(KINDS, (STUCK, BIAS_STEP, SATURATION, DEAD_ZERO,
                                             DEAD_NAN, SPIKE)))
#: The sensors a fault acts on, and their axes.
SENSORS = ('gyro', 'accel')
AXES = ('x', 'y', 'z')
#: The kinds whose ``value`` is used (bias, clamp limit, spike amplitude); the others take 0.
VALUED_KINDS = ('bias_step', 'saturation', 'spike')
#: The largest ``|value|``, rad/s or m/s^2: far beyond any sensor's range.
MAX_VALUE = 1e6
#: The largest drawn rate, events per second of true time.
MAX_RATE = 1e6
#: The most faults in one list (each drawn one owns a stream index).
MAX_FAULTS = 1000
#: The grammar of a fault as a ROS parameter string (docs/timing.md §9).
GRAMMAR = ("'KIND SENSOR.AXIS (at START_S | rate PER_S) [for DURATION_S] [value VALUE]', KIND "
           'one of ' + ', '.join(KINDS) + ', SENSOR gyro or accel, AXIS x, y or z; at: a '
           'start in [0, 4.6e9] s; rate: in [0, 1e6] events/s; for: a duration in s, 0 or '
           'inf to the end (scheduled), > 0 (drawn), none for a spike; value: needed by '
           'bias_step, saturation and spike, |value| <= 1e6 (saturation, spike: >= 0), '
           'none otherwise')

_ONSET_TERM, _SIGN_TERM = 'fault_onset', 'fault_sign'
_NEVER = numpy.iinfo(numpy.int64).min  # the end of no episode: before every instant


def axis_bit(sensor: str, axis: str) -> int:
    """
    Return the bit of one axis in the truth's ``axes`` mask: gyro x, y, z 1, 2, 4; accel 8 ...

    :param sensor: ``'gyro'`` or ``'accel'``.
    :param axis: ``'x'``, ``'y'`` or ``'z'``.
    """
    return 1 << (3 * SENSORS.index(sensor) + AXES.index(axis))


@dataclass(frozen=True)
class FaultSpec:
    """
    One fault of one axis: scheduled (``start_ns``) or drawn (``rate``), exactly one given.

    :param kind: one of :data:`KINDS`.
    :param sensor: ``'gyro'`` or ``'accel'``.
    :param axis: ``'x'``, ``'y'`` or ``'z'``.
    :param start_ns: a scheduled fault's start, ns of model time, in [0, 2**62 - 1], or None.
    :param rate: a drawn fault's events per second of true time, in [0, 1e6], or None.
    :param duration_ns: the window's length, ns, in [0, 2**62]: scheduled, 0 for no end;
        drawn, at least 1 (each episode's); a spike's is 0 (one sample).
    :param value: the bias (any sign), clamp limit or spike amplitude (both >= 0), at most
        1e6 rad/s or m/s^2 in size; 0 for stuck and dead kinds.
    """

    kind: str
    sensor: str
    axis: str
    start_ns: Optional[int] = None
    rate: Optional[float] = None
    duration_ns: int = 0
    value: float = 0.0

    def __post_init__(self) -> None:
        """Validate the fields."""
        for name, choices in (('kind', KINDS), ('sensor', SENSORS), ('axis', AXES)):
            if getattr(self, name) not in choices:
                raise ParameterError(name, getattr(self, name), 'one of ' + ', '.join(choices))
        if (self.start_ns is None) == (self.rate is None):
            raise ParameterError('start_ns', self.start_ns,
                                 f'exactly one of start_ns and rate (rate = {quoted(self.rate)})')
        if self.start_ns is not None:
            object.__setattr__(self, 'start_ns', require_int(
                'start_ns', self.start_ns, 0, MODEL_TIME_LIMIT_NS - 1, 'ns'))
        else:
            object.__setattr__(self, 'rate', require_real('rate', self.rate, 0.0, MAX_RATE,
                                                          'events/s'))
        if self.kind == 'spike':
            low, high, why = 0, 0, 'ns (a spike is one sample)'
        elif self.rate is not None:
            low, high, why = 1, MODEL_TIME_LIMIT_NS, 'ns (each drawn episode)'
        else:
            low, high, why = 0, MODEL_TIME_LIMIT_NS, 'ns (0: to the end)'
        object.__setattr__(self, 'duration_ns', require_int('duration_ns', self.duration_ns,
                                                            low, high, why))
        if self.kind in VALUED_KINDS:
            low = -MAX_VALUE if self.kind == 'bias_step' else 0.0
            value = require_real('value', self.value, low, MAX_VALUE,
                                 f'rad/s or m/s^2 ({self.kind})')
        else:
            value = require_real('value', self.value, 0.0, 0.0, f'(unused by {self.kind})')
        object.__setattr__(self, 'value', value)

    @property
    def drawn(self) -> bool:
        """Return whether the fault's events are drawn with a rate."""
        return self.rate is not None

    def description(self) -> Dict[str, Any]:
        """Return the fields as JSON-ready data; ``FaultSpec(**data)`` rebuilds it."""
        return {'kind': self.kind, 'sensor': self.sensor, 'axis': self.axis,
                'start_ns': self.start_ns, 'rate': self.rate,
                'duration_ns': self.duration_ns, 'value': self.value}


@dataclass(frozen=True)
class FaultTrack:
    """
    What one fault carries from one block to the next.

    :param until_ns: a drawn window's end of its latest episode, ns (None before any).
    :param held: a stuck fault's held value if the last sample was in its window, else None.
    :param previous: a stuck fault's input at the last sample (None before sample 1).
    """

    until_ns: Optional[int] = None
    held: Optional[float] = None
    previous: Optional[float] = None


@dataclass(frozen=True)
class FaultState:
    """
    What the faults carry from one block to the next.

    :param next_sample: the first sample of the next block.
    :param last_end_ns: the true instant of the last sample, ns (None before sample 1).
    :param tracks: one :class:`FaultTrack` per fault, in the order listed.
    """

    next_sample: int
    last_end_ns: Optional[int]
    tracks: Tuple[FaultTrack, ...]


@dataclass(frozen=True, eq=False)
class FaultedBlock:
    """
    The faulted measurements of samples ``first ... first+count-1`` and their truth.

    :param first: the block's first sample.
    :param rates: the angular rates, (count, 3) rad/s: the input array itself if no gyro fault
        is listed, else a new one.
    :param force: the specific forces, (count, 3) m/s^2, likewise (or None if given None).
    :param kinds: per sample, the bits (:data:`KIND_BITS`) of the kinds active, uint8.
    :param axes: per sample, the bits (:func:`axis_bit`) of the axes a fault acts on, uint8.
    """

    first: int
    rates: NDArray[numpy.float64]
    force: Optional[NDArray[numpy.float64]]
    kinds: NDArray[numpy.uint8]
    axes: NDArray[numpy.uint8]

    @property
    def count(self) -> int:
        """Return the block's number of samples."""
        return self.kinds.size


@dataclass(frozen=True)
class Faults:
    """
    The sensor's faults, applied in the order listed; none (the default) is the ideal sensor.

    :param faults: the faults, at most :data:`MAX_FAULTS`; a drawn one's streams are indexed
        by its position.
    :param seed: the seed of the drawn onsets and spike signs, in [0, 2**63 - 1].
    """

    faults: Tuple[FaultSpec, ...] = ()
    seed: int = 0

    def __post_init__(self) -> None:
        """Validate the fields."""
        if not isinstance(self.faults, (tuple, list)) or len(self.faults) > MAX_FAULTS or not all(
                isinstance(fault, FaultSpec) for fault in self.faults):
            raise ParameterError('faults', self.faults,
                                 f'a sequence of at most {MAX_FAULTS} FaultSpec')
        object.__setattr__(self, 'faults', tuple(self.faults))
        object.__setattr__(self, 'seed', require_seed('seed', self.seed))

    @property
    def ideal(self) -> bool:
        """Return whether no fault is listed: every measurement passes unchanged."""
        return not self.faults

    def description(self) -> Dict[str, Any]:
        """Return the faults and seed as JSON-ready data; :meth:`from_description` rebuilds it."""
        return {'seed': self.seed, 'faults': [fault.description() for fault in self.faults]}

    @classmethod
    def from_description(cls, description: Mapping[str, Any]) -> 'Faults':
        """
        Rebuild the faults from :meth:`description`'s data (e.g. parsed back from JSON).

        :param description: the data.
        :raises ParameterError: naming the first bad or unknown entry.
        """
        if not isinstance(description, Mapping) or set(description) != {'seed', 'faults'}:
            raise ParameterError('faults description', description,
                                 "a mapping of 'seed' and 'faults'")
        entries = description['faults']
        if not isinstance(entries, (list, tuple)):
            raise ParameterError('faults', entries, 'a list of fault mappings')
        keys = [field.name for field in fields(FaultSpec)]
        for index, entry in enumerate(entries):
            if not isinstance(entry, Mapping) or not set(entry) <= set(keys):
                raise ParameterError(f'faults[{index}]', entry,
                                     'a mapping with keys among ' + ', '.join(keys))
        return cls(tuple(FaultSpec(**entry) for entry in entries), description['seed'])

    def initial_state(self) -> FaultState:
        """Return the state before sample 1."""
        return FaultState(next_sample=1, last_end_ns=None,
                          tracks=tuple(FaultTrack() for _ in self.faults))

    def apply(self, first: int, ends_ns: NDArray[numpy.int64], lengths_ns: NDArray[numpy.int64],
              rates: NDArray[numpy.float64], force: Optional[NDArray[numpy.float64]],
              state: FaultState) -> Tuple[FaultedBlock, FaultState]:
        """
        Return the faulted samples ``first ... first+len(ends_ns)-1`` and the new state.

        The inputs are never modified.

        :param first: the first sample: the state's next sample.
        :param ends_ns: the samples' true instants tau_n, increasing int64 ns.
        :param lengths_ns: their intervals' lengths ``tau_n - tau_(n-1)``, positive int64 ns.
        :param rates: the measured angular rates, (count, 3) float64 rad/s.
        :param force: the measured specific forces, (count, 3) float64 m/s^2, or None if no
            accelerometer fault is listed.
        :param state: the state after sample ``first - 1``.
        :raises ParameterError: for a block that does not continue the state, or arrays of the
            wrong shape or type.
        """
        first = require_int('first sample', first, 1)
        if first != state.next_sample or len(state.tracks) != len(self.faults):
            raise ParameterError('first sample', first,
                                 f'{state.next_sample}: the sample after the last block')
        count = _checked_block(ends_ns, lengths_ns, rates, force, state.last_end_ns)
        if force is None and any(fault.sensor == 'accel' for fault in self.faults):
            raise ParameterError('force', force, 'a (count, 3) float64 array: an accel fault '
                                 'is listed')
        kinds = numpy.zeros(count, dtype=numpy.uint8)
        axes = numpy.zeros(count, dtype=numpy.uint8)
        last_end_ns = int(ends_ns[-1]) if count else state.last_end_ns
        if self.ideal or count == 0:
            return (FaultedBlock(first, rates, force, kinds, axes),
                    replace(state, next_sample=first + count, last_end_ns=last_end_ns))
        outputs = {'gyro': rates, 'accel': force}
        for sensor in {fault.sensor for fault in self.faults}:
            outputs[sensor] = outputs[sensor].copy()
        tracks = []
        for index, (fault, track) in enumerate(zip(self.faults, state.tracks)):
            active, until_ns = self._active(index, fault, first, ends_ns, lengths_ns, state,
                                            track)
            column = outputs[fault.sensor][:, AXES.index(fault.axis)]  # a view: set in place
            track = replace(track, until_ns=until_ns)
            if fault.kind == 'stuck':
                track = _hold(column, active, track, first)
            elif fault.kind == 'bias_step':
                column[active] += fault.value
            elif fault.kind == 'saturation':
                column[active] = numpy.clip(column[active], -fault.value, fault.value)
            elif fault.kind in ('dead_zero', 'dead_nan'):
                column[active] = 0.0 if fault.kind == 'dead_zero' else numpy.nan
            else:
                positive = uniforms(self.seed, _stream(_SIGN_TERM, index), first, count) < 0.5
                column[active] += numpy.where(positive, fault.value, -fault.value)[active]
            kinds[active] |= KIND_BITS[fault.kind]
            axes[active] |= axis_bit(fault.sensor, fault.axis)
            tracks.append(track)
        block = FaultedBlock(first, outputs['gyro'], outputs['accel'], kinds, axes)
        return block, FaultState(first + count, last_end_ns, tuple(tracks))

    def _active(self, index: int, fault: FaultSpec, first: int, ends_ns: NDArray[numpy.int64],
                lengths_ns: NDArray[numpy.int64], state: FaultState, track: FaultTrack
                ) -> Tuple[NDArray[numpy.bool_], Optional[int]]:
        """
        Return whether the fault acts at each sample, and a drawn window's latest episode end.

        :param index: the fault's position in the list (its streams' index).
        :param fault: the fault.
        :param first: the block's first sample.
        :param ends_ns: the samples' true instants.
        :param lengths_ns: their intervals' lengths.
        :param state: the state after the last block.
        :param track: the fault's own state.
        """
        if not fault.drawn:
            after = ends_ns >= fault.start_ns
            if fault.kind == 'spike':  # the first sample at or after the start: one crossing
                before = numpy.concatenate((
                    [state.last_end_ns is None or state.last_end_ns < fault.start_ns],
                    ends_ns[:-1] < fault.start_ns))
                return after & before, None
            if fault.duration_ns == 0:
                return after, None
            return after & (ends_ns < fault.start_ns + fault.duration_ns), None
        if fault.rate == 0.0:
            return numpy.zeros(ends_ns.size, dtype=bool), track.until_ns
        chance = -numpy.expm1(lengths_ns * (-fault.rate / NS_PER_S))
        onsets = uniforms(self.seed, _stream(_ONSET_TERM, index), first, ends_ns.size) < chance
        if fault.kind == 'spike':
            return onsets, None
        episode_ends = numpy.where(onsets, ends_ns + fault.duration_ns, _NEVER)
        carried = _NEVER if track.until_ns is None else track.until_ns
        latest = numpy.maximum.accumulate(numpy.concatenate(([carried], episode_ends)))[1:]
        return latest > ends_ns, None if latest[-1] == _NEVER else int(latest[-1])


def _stream(term: str, index: int) -> int:
    """Return the stream of one fault's term: sensor 6 ``faults``, the fault's position."""
    return stream_number('faults', term, index)


def _hold(column: NDArray[numpy.float64], active: NDArray[numpy.bool_], track: FaultTrack,
          first: int) -> FaultTrack:
    """
    Hold the column at its value before each run of the window, in place; return the track.

    :param column: the axis's values, modified in place.
    :param active: whether each sample is in the window.
    :param track: the fault's state after the last block.
    :param first: the block's first sample.
    """
    values = column.copy()
    # the value before each sample; sample 1 has none, so a window from it holds its own
    before = numpy.concatenate(([values[0] if first == 1 else track.previous], values[:-1]))
    was_held = track.held is not None
    starts = active & ~numpy.concatenate(([was_held], active[:-1]))
    run_start = numpy.maximum.accumulate(numpy.where(starts, numpy.arange(values.size), -1))
    held = numpy.where(run_start >= 0, before[run_start],
                       track.held if was_held else numpy.nan)
    column[active] = held[active]
    return replace(track, previous=float(values[-1]),
                   held=float(held[-1]) if active[-1] else None)


def _checked_block(ends_ns: object, lengths_ns: object, rates: object, force: object,
                   last_end_ns: Optional[int]) -> int:
    """
    Return the block's sample count, or raise naming the first array that does not fit.

    :param ends_ns: the candidate instants: 1-D int64, increasing, after the last block's.
    :param lengths_ns: the candidate lengths: int64 of the same size, positive.
    :param rates: the candidate rates: (count, 3) float64.
    :param force: the candidate forces: (count, 3) float64, or None.
    :param last_end_ns: the last block's last instant, or None.
    """
    if not (isinstance(ends_ns, numpy.ndarray) and ends_ns.ndim == 1
            and ends_ns.dtype == numpy.int64):
        raise ParameterError('ends_ns', ends_ns, 'a 1-D int64 array of true ns')
    count = ends_ns.size
    carried = numpy.array([] if last_end_ns is None else [last_end_ns], dtype=numpy.int64)
    if numpy.any(numpy.diff(numpy.concatenate((carried, ends_ns))) <= 0):
        raise ParameterError('ends_ns', ends_ns, 'increasing instants, after the last '
                             f"block's last one ({last_end_ns} ns)")
    if not (isinstance(lengths_ns, numpy.ndarray) and lengths_ns.shape == (count,)
            and lengths_ns.dtype == numpy.int64 and numpy.all(lengths_ns > 0)):
        raise ParameterError('lengths_ns', lengths_ns,
                             f'a ({count},) int64 array of positive ns')
    for name, array in (('rates', rates), ('force', force)):
        if not (array is None and name == 'force') and not (
                isinstance(array, numpy.ndarray) and array.shape == (count, 3)
                and array.dtype == numpy.float64):
            raise ParameterError(name, array, f'a ({count}, 3) float64 array')
    return count


def _seconds_to_ns(word: str) -> int:
    """
    Return a decimal number of seconds as ns, to the nearest, halves up.

    :param word: the number as written.
    :raises ValueError: if it is not a finite decimal in [0, 2**62 ns].
    """
    try:
        seconds = Decimal(word)
    except InvalidOperation:
        raise ValueError(word) from None
    if not seconds.is_finite() or seconds < 0 or seconds > MODEL_TIME_LIMIT_NS / NS_PER_S:
        raise ValueError(word)
    return int((seconds * NS_PER_S).to_integral_value(rounding=ROUND_HALF_UP))


def parse_fault(text: str, name: str = 'faults.schedule') -> FaultSpec:
    """
    Return the fault a ROS parameter string describes (grammar: :data:`GRAMMAR`).

    E.g. ``'stuck gyro.x at 10.0 for 5.0'``, ``'spike gyro.y rate 0.5 value 2.0'``. Seconds
    are decimals taken exactly to the nearest ns.

    :param text: the string.
    :param name: the parameter's name, for the message.
    :raises ParameterError: naming the parameter, quoting the string, with the grammar and
        the range it breaks.
    """
    def refuse(why: str) -> ParameterError:
        return ParameterError(name, text, f'{why}; a fault is {GRAMMAR}')

    if not isinstance(text, str):
        raise refuse('a string')
    words = text.split()
    if len(words) < 4 or words[2] not in ('at', 'rate'):
        raise refuse("KIND SENSOR.AXIS then 'at' or 'rate' and a number")
    kind, target, mode, number = words[:4]
    sensor, _, axis = target.partition('.')
    options: Dict[str, str] = {}
    rest = words[4:]
    while rest:
        if rest[0] not in ('for', 'value') or rest[0] in options or len(rest) < 2 or (
                rest[0] == 'for' and 'value' in options):
            raise refuse(f"'for' and 'value', each once and in that order, each with a "
                         f'number, not {quoted(rest[0])}')
        options[rest[0]] = rest[1]
        rest = rest[2:]
    spec: Dict[str, Any] = {'kind': kind, 'sensor': sensor, 'axis': axis}
    try:
        if mode == 'at':
            spec['start_ns'] = _seconds_to_ns(number)
        else:
            spec['rate'] = float(number)
        if 'for' in options:  # inf: no end, as 0
            spec['duration_ns'] = 0 if options['for'] == 'inf' else _seconds_to_ns(
                options['for'])
        if 'value' in options:
            spec['value'] = float(options['value'])
    except ValueError:
        raise refuse('numbers, seconds in [0, 4.6e9] after at and for') from None
    if kind in VALUED_KINDS and 'value' not in options:
        raise refuse(f'a value for {kind}')
    if kind in KINDS and kind not in VALUED_KINDS and 'value' in options:
        raise refuse(f'no value for {kind}')
    try:
        return FaultSpec(**spec)
    except ParameterError as error:
        raise refuse(f'{error.name}: {error.allowed}') from None


def parse_faults(texts: Sequence[str], seed: int = 0, name: str = 'faults.schedule') -> Faults:
    """
    Return the faults of a list of ROS parameter strings (:func:`parse_fault`), in order.

    :param texts: the strings.
    :param seed: the seed of the drawn events.
    :param name: the parameter's name; each string's message names ``name[i]``.
    """
    return Faults(tuple(parse_fault(text, f'{name}[{index}]')
                        for index, text in enumerate(texts)), seed)


__all__ = ['AXES', 'BIAS_STEP', 'DEAD_NAN', 'DEAD_ZERO', 'FaultSpec', 'FaultState',
           'FaultTrack', 'FaultedBlock', 'Faults', 'GRAMMAR', 'KINDS', 'KIND_BITS', 'SATURATION',
           'SENSORS', 'SPIKE', 'STUCK', 'axis_bit', 'parse_fault', 'parse_faults']
