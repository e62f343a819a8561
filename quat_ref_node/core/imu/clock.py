"""
The sensor's own clock: the true instants of its samples, integer ns of model time.

The sensor takes sample ``n`` when its own clock reads ``n dt``; true time is model time (the
ROS clock of the run). Its true instant (docs/timing.md)::

    tau_n = offset_ns + n dt_ns - S_n - R_n + J_n

- ``S_n``, the frequency error ``e = frequency_error_ppm 1e-6`` (positive: the sensor's clock
  runs fast, its samples come early): ``n dt e`` rounded to the nearest ns, halves up, computed
  in exact integer arithmetic (``SensorClock._skews_ns``);
- ``R_n``, the random-walk frequency drift: the time the drifting frequency ``y`` has gained
  by sample ``n``, rounded to the nearest ns, halves up;
- ``J_n = rint(jitter_ns z_n)``, white sampling jitter, ``z_n`` the normal of sample ``n`` of
  the jitter stream.

The drift is integrated exactly over each nominal period (the rate random walk's
discretisation, :func:`.random_stages.random_walk_constants`): ``y_n = y_(n-1) + w_n`` and
the time gained ``g_n = dt y_(n-1) + v_n``, ``(w, v)`` from the normals of sample ``n`` of
the drift stream. It is a cumulative sum, carried from block to block in a
:class:`ClockState`: ``y`` in float64, added in sample order whatever the blocks (the same
operations on the same numbers); the time gained split into whole ns and a fraction rounded to
2**-40 ns, each summed exactly in int64, so no float time is accumulated and any block
partition gives the same bits. Samples start at 1, as ticks do; ``tau_0`` is the formula at
``n = 0``, ``offset_ns + J_0``, where sample 1's interval starts.
"""

from dataclasses import dataclass, replace
from fractions import Fraction
from typing import Tuple

import numpy
from numpy.typing import NDArray

from .draws import stream_number, tick_normals
from .random_stages import random_walk_constants
from ..algebra.timebase import NS_PER_S
from ..errors import ParameterError, require_int, require_real, require_seed
from ..motion.ticks import check_ticks

#: The frequency error is taken to this many parts of one: the nearest 1e-6 ppm.
FREQUENCY_PARTS = 10**12
#: The largest frequency error, ppm (1 %: a MEMS sensor's internal oscillator).
MAX_FREQUENCY_ERROR_PPM = 10_000.0
#: The largest random-walk drift density, ppm/sqrt(s) (60 ppm in an hour, one sigma).
MAX_DRIFT_DENSITY = 1.0
#: The largest jitter, as a fraction of the period: the generator's normals lie within
#: +-8.21, so two neighbours' jitter differs by at most 0.821 dt (+ 1 ns of rounding).
MAX_JITTER_FRACTION = 0.05
#: The largest offset, ns (2**61: every instant stays an int64 up to the model-time limit).
MAX_OFFSET_NS = 2**61
#: Fraction bits of the drift's time gained: each sample's rounded to 2**-40 ns.
DRIFT_FRACTION_BITS = 40
#: Samples computed at once: the integer sums stay below 2**62 (see ``_skews_ns``).
CHUNK = 2**20

_JITTER_STREAM = stream_number('clock', 'sampling_jitter')
_DRIFT_STREAM = stream_number('clock', 'frequency_drift')
_FRACTION_ONE = 1 << DRIFT_FRACTION_BITS


@dataclass(frozen=True)
class ClockState:
    """
    What the clock carries from one block to the next.

    :param next_sample: the first sample of the next block.
    :param last_instant_ns: the true instant of the sample before it, ns.
    :param frequency_drift: the drift's fractional frequency y at that sample.
    :param drift_whole_ns: the whole ns of the time the drift has gained by then.
    :param drift_fraction: the rest, in units of 2**-40 ns, in [0, 2**40).
    """

    next_sample: int
    last_instant_ns: int
    frequency_drift: float
    drift_whole_ns: int
    drift_fraction: int


@dataclass(frozen=True)
class SensorClock:
    """
    The sensor's sampling clock against true time; all zero is the ideal clock, tau_n = n dt.

    :param dt_ns: the nominal sample period, ns: the tick length (>= 1).
    :param offset_ns: the true instant of the sensor's sample 0 without jitter, ns, in
        [-2**61, 2**61].
    :param frequency_error_ppm: e, ppm, in [-10000, 10000]: the sensor's period is
        ``dt (1 - e)`` in true time, so positive runs fast and samples early (to first order
        the fractional frequency error; exactly, e is defined on the period). Taken to the
        nearest 1e-6 ppm (the decimal given, to six places).
    :param drift_density: q, ppm/sqrt(s), in [0, 1]: the frequency's random walk, ``Var y(t) =
        q**2 t`` after a time t of the sensor's clock (its Allan deviation is ``q sqrt(t/3)``).
    :param jitter_ns: the RMS of the white sampling jitter, ns, in [0, dt_ns / 20].
    :param seed: the seed of the jitter and drift streams, in [0, 2**63 - 1].
    """

    dt_ns: int
    offset_ns: int = 0
    frequency_error_ppm: float = 0.0
    drift_density: float = 0.0
    jitter_ns: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        """Validate the fields."""
        dt_ns = require_int('dt_ns', self.dt_ns, 1, NS_PER_S * 10**6, 'ns')
        object.__setattr__(self, 'dt_ns', dt_ns)
        object.__setattr__(self, 'offset_ns', require_int(
            'offset_ns', self.offset_ns, -MAX_OFFSET_NS, MAX_OFFSET_NS, 'ns'))
        object.__setattr__(self, 'frequency_error_ppm', require_real(
            'frequency_error_ppm', self.frequency_error_ppm, -MAX_FREQUENCY_ERROR_PPM,
            MAX_FREQUENCY_ERROR_PPM, 'ppm'))
        object.__setattr__(self, 'drift_density', require_real(
            'drift_density', self.drift_density, 0.0, MAX_DRIFT_DENSITY, 'ppm/sqrt(s)'))
        object.__setattr__(self, 'jitter_ns', require_real(
            'jitter_ns', self.jitter_ns, 0.0, MAX_JITTER_FRACTION * dt_ns,
            f'ns (dt_ns / 20 at dt_ns = {dt_ns})'))
        object.__setattr__(self, 'seed', require_seed('seed', self.seed))

    @property
    def frequency_parts(self) -> int:
        """Return e in parts of :data:`FREQUENCY_PARTS`: the ppm given, to 1e-6 ppm."""
        return round(Fraction(self.frequency_error_ppm) * (FREQUENCY_PARTS // 10**6))

    @property
    def ideal(self) -> bool:
        """Return whether every instant is ``n dt_ns`` exactly (no offset, error or noise)."""
        return (self.offset_ns == 0 and self.frequency_parts == 0 and self.drift_density == 0.0
                and self.jitter_ns == 0.0)

    def initial_state(self) -> ClockState:
        """Return the state before sample 1: ``tau_0 = offset_ns + J_0``, no drift yet."""
        return ClockState(next_sample=1,
                          last_instant_ns=self.offset_ns + int(self.jitters_ns(0, 1)[0]),
                          frequency_drift=0.0, drift_whole_ns=0, drift_fraction=0)

    def instants(self, first: int, count: int, state: ClockState
                 ) -> Tuple[NDArray[numpy.int64], ClockState]:
        """
        Return the true instants of samples ``first ... first+count-1``, ns, and the new state.

        :param first: the first sample: the state's next sample.
        :param count: the number of samples.
        :param state: the state after sample ``first - 1``.
        :raises ParameterError: for a block that does not continue the state, or a drift that
            would make the instants stop increasing.
        """
        first, count = check_ticks(first, count, self.dt_ns)
        if first != state.next_sample:
            raise ParameterError('first sample', first,
                                 f'{state.next_sample}: the sample after the last block')
        instants = numpy.empty(count, dtype=numpy.int64)
        for start in range(0, count, CHUNK):
            size = min(CHUNK, count - start)
            chunk, state = self._chunk(first + start, size, state)
            instants[start:start + size] = chunk
        return instants, state

    def intervals(self, first: int, count: int, state: ClockState
                  ) -> Tuple[NDArray[numpy.int64], NDArray[numpy.int64], ClockState]:
        """
        Return ``(starts_ns, ends_ns, state)``: sample n covers ``[tau_(n-1), tau_n]``.

        :param first: the first sample: the state's next sample.
        :param count: the number of samples.
        :param state: the state after sample ``first - 1``.
        """
        before = state.last_instant_ns
        ends, state = self.instants(first, count, state)
        starts = numpy.empty_like(ends)
        starts[:1] = before
        starts[1:] = ends[:-1]
        return starts, ends, state

    def _skews_ns(self, first: int, count: int) -> NDArray[numpy.int64]:
        """
        Return ``S_n``, ``n dt e`` to the nearest ns, halves up, for ``n = first ...``.

        ``S_n = floor((n P + D) / 2D)``, ``P = 2 dt_ns E``, ``D = 10**12``, ``e = E / D``:
        the block's first numerator is split exactly in Python integers, the rest steps by
        ``P = C 2D + r``, ``0 <= r < 2D``, so only ``i r < 2**20 2**41`` meets int64.

        :param first: the first sample (>= 0).
        :param count: the number of samples (<= :data:`CHUNK`).
        """
        twice = 2 * FREQUENCY_PARTS
        whole_step, remainder_step = divmod(2 * self.dt_ns * self.frequency_parts, twice)
        base_whole, base_remainder = divmod(first * 2 * self.dt_ns * self.frequency_parts
                                            + FREQUENCY_PARTS, twice)
        steps = numpy.arange(count, dtype=numpy.int64)
        return base_whole + steps * whole_step + (base_remainder + steps * remainder_step) // twice

    def jitters_ns(self, first: int, count: int) -> NDArray[numpy.int64]:
        """
        Return ``J_n = rint(jitter_ns z_n)`` for ``n = first ...`` (zeros without jitter).

        :param first: the first sample (>= 0).
        :param count: the number of samples.
        """
        if self.jitter_ns == 0.0:
            return numpy.zeros(count, dtype=numpy.int64)
        z = tick_normals(self.seed, _JITTER_STREAM, first, count, 1)[:, 0]
        return numpy.rint(self.jitter_ns * z).astype(numpy.int64)

    def _chunk(self, first: int, count: int, state: ClockState
               ) -> Tuple[NDArray[numpy.int64], ClockState]:
        samples = numpy.arange(first, first + count, dtype=numpy.int64)
        instants = self.offset_ns + samples * self.dt_ns
        instants -= self._skews_ns(first, count)
        instants += self.jitters_ns(first, count)
        if self.drift_density > 0.0:
            gained, state = self._drift(first, count, state)
            instants -= gained
        steps = numpy.diff(instants, prepend=state.last_instant_ns)
        if steps.min() <= 0:
            bad = int(numpy.argmax(steps <= 0))
            name, value = (('drift_density', self.drift_density) if self.drift_density > 0.0
                           else ('jitter_ns', self.jitter_ns))
            before = state.last_instant_ns if bad == 0 else int(instants[bad - 1])
            raise ParameterError(name, value, 'a clock whose instants increase: sample '
                                 f'{first + bad} came at {int(instants[bad])} ns, not after '
                                 f'sample {first + bad - 1} at {before} ns (dt_ns = '
                                 f'{self.dt_ns})')
        return instants, replace(state, next_sample=first + count,
                                 last_instant_ns=int(instants[-1]))

    def _drift(self, first: int, count: int, state: ClockState
               ) -> Tuple[NDArray[numpy.int64], ClockState]:
        # R_n for the chunk, and the state with y, whole ns and fraction after its last sample.
        dt = self.dt_ns / NS_PER_S
        constants = random_walk_constants((self.drift_density * 1e-6,), dt)
        z = tick_normals(self.seed, _DRIFT_STREAM, first, count, 2)
        frequency = numpy.empty(count + 1)
        frequency[0] = state.frequency_drift
        frequency[1:] = constants.l11[0] * z[:, 0]
        numpy.cumsum(frequency, out=frequency)  # in sample order: y_(first-1) ... y_last
        gained_ns = (constants.l21[0] * z[:, 0] + constants.l22[0] * z[:, 1]) * NS_PER_S
        gained_ns += self.dt_ns * frequency[:-1]
        whole = numpy.floor(gained_ns)
        fraction = numpy.rint((gained_ns - whole) * _FRACTION_ONE).astype(numpy.int64)
        whole_sums = numpy.cumsum(whole.astype(numpy.int64)) + state.drift_whole_ns
        fraction_sums = numpy.cumsum(fraction) + state.drift_fraction
        rounded = whole_sums + ((fraction_sums + _FRACTION_ONE // 2) >> DRIFT_FRACTION_BITS)
        carry, fraction_left = divmod(int(fraction_sums[-1]), _FRACTION_ONE)
        return rounded, replace(state, frequency_drift=float(frequency[-1]),
                                drift_whole_ns=int(whole_sums[-1]) + carry,
                                drift_fraction=fraction_left)


__all__ = ['ClockState', 'SensorClock']
