"""
The driver's stamps: what each message's stamp says, against the true instant of its sample.

A driver writes sample ``n``'s stamp by one of four policies (docs/timing.md §7), given the
true instants ``tau_n`` of :class:`.clock.SensorClock` (int64 ns of model time):

- ``true``: ``tau_n`` (an ideal driver);
- ``sensor``: ``n dt``, the sensor's own count;
- ``arrival``: the host's arrival time ``a_n = tau_n + L + X_n``, a constant latency ``L``
  and an exponential random part ``X_n = rint(s E_n)``, ``E_n = -ln u_n``, ``u_n`` the uniform
  of sample ``n`` of the latency stream;
- ``fitted``: the arrival times smoothed by a causal fit of the host's time to the sensor's
  count, as good drivers do: a critically damped alpha-beta filter (a second-order loop, both
  poles at ``r = exp(-dt / T)``) tracks ``d_n = a_n - n dt``, the mapping's offset, and its
  rate; the stamp is ``n dt`` plus the fitted offset, re-estimated at every sample, or held as
  a line between re-syncs every ``resync_ns`` of the sensor's count.

A constant time offset against the rest of the robot is added to every stamp. The filter runs
on the exact integer second differences of ``d_n`` (a constant frequency error gives none), as
two first-order sections whose state is carried from block to block with the held line, so
no float time is accumulated and any block partition gives the same bits.
"""

from dataclasses import dataclass, replace
import math
from typing import Tuple

import numpy
from numpy.typing import NDArray
from scipy.signal import sosfilt

from .draws import stream_number, uniforms
from ..algebra.timebase import MODEL_TIME_LIMIT_NS, NS_PER_S
from ..errors import ParameterError, require_int, require_real, require_seed
from ..motion.ticks import check_ticks

#: The stamping policies.
POLICIES = ('true', 'sensor', 'arrival', 'fitted')
#: The largest constant latency, ns (1000 s).
MAX_LATENCY_NS = 10**12
#: The largest mean of the random latency, ns (100 s: its largest draw, 36.7 times the mean,
#: stays far inside int64).
MAX_RANDOM_LATENCY_NS = 1e11
#: The largest time offset, ns (2**60: with the clock's offset and the latency every stamp
#: stays an int64 up to the model-time limit).
MAX_TIME_OFFSET_NS = 2**60
#: The fit's time constant is at most this many periods: its double pole stays far from 1 in
#: float64, so the filter's own rounding stays far below a nanosecond.
MAX_FIT_PERIODS = 10**6

_LATENCY_STREAM = stream_number('clock', 'arrival_latency')


@dataclass(frozen=True)
class StampState:
    """
    What the stamps carry from one block to the next (the fit's fields stay 0 otherwise).

    :param next_sample: the first sample of the next block.
    :param arrival_offsets_ns: ``(d_(n-1), d_(n-2))``, arrival minus count of the two samples
        before it, ns.
    :param filter_state: the state of the fit's two first-order sections.
    :param last_correction_ns: ``y_(n-1) = d_(n-1) - x_(n-1)``, the fit's last correction.
    :param line_sample: k, the sample of the last re-sync.
    :param line_offset_ns: ``d_k``, the arrival minus count there, ns.
    :param line_correction_ns: ``y_k``: the held line's offset is ``x_k = d_k - y_k``.
    :param line_rate_ns: ``v_k``, the held line's rate, ns of host time per sample beyond
        ``dt`` (the sensor's fitted frequency error is ``-v_k / dt``).
    """

    next_sample: int
    arrival_offsets_ns: Tuple[int, int] = (0, 0)
    filter_state: Tuple[float, float] = (0.0, 0.0)
    last_correction_ns: float = 0.0
    line_sample: int = 0
    line_offset_ns: int = 0
    line_correction_ns: float = 0.0
    line_rate_ns: float = 0.0


@dataclass(frozen=True)
class StampedSamples:
    """
    Samples ``first ... first+count-1`` with their stamps and truths, int64 ns, ``count`` each.

    :param first: the first sample.
    :param stamps_ns: what the driver writes (model time: the node adds t0).
    :param instants_ns: the true instants ``tau_n``.
    :param latencies_ns: ``stamps_ns - instants_ns``.
    """

    first: int
    stamps_ns: NDArray[numpy.int64]
    instants_ns: NDArray[numpy.int64]
    latencies_ns: NDArray[numpy.int64]

    @property
    def count(self) -> int:
        """Return the number of samples."""
        return len(self.stamps_ns)


@dataclass(frozen=True)
class DriverStamps:
    """
    The driver's stamping policy; the default, ``true`` without offset, is the ideal driver.

    :param dt_ns: the nominal sample period, ns: the tick length (>= 1).
    :param policy: ``true``, ``sensor``, ``arrival`` or ``fitted``.
    :param latency_ns: L, the constant part of the arrival latency, ns, in [0, 10**12]
        (``arrival`` and ``fitted``).
    :param random_latency_ns: s, the mean (and the standard deviation) of the exponential
        random part of the arrival latency, ns, in [0, 1e11] (``arrival`` and ``fitted``).
    :param fit_time_constant_s: T, the fit's time constant, s, in [dt, 10**6 dt] (checked for
        ``fitted``).
    :param resync_ns: R, ns of the sensor's count between re-syncs of the fitted mapping, in
        [0, 2**62]; 0 re-estimates it at every sample (``fitted``).
    :param time_offset_ns: added to every stamp, ns, in [-2**60, 2**60]: the IMU's offset
        against the rest of the robot.
    :param seed: the seed of the latency stream, in [0, 2**63 - 1].
    """

    dt_ns: int
    policy: str = 'true'
    latency_ns: int = 0
    random_latency_ns: float = 0.0
    fit_time_constant_s: float = 1.0
    resync_ns: int = 0
    time_offset_ns: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        """Validate the fields."""
        dt_ns = require_int('dt_ns', self.dt_ns, 1, NS_PER_S * 10**6, 'ns')
        object.__setattr__(self, 'dt_ns', dt_ns)
        if not isinstance(self.policy, str) or self.policy not in POLICIES:
            raise ParameterError('policy', self.policy, 'one of ' + ', '.join(POLICIES))
        object.__setattr__(self, 'latency_ns', require_int(
            'latency_ns', self.latency_ns, 0, MAX_LATENCY_NS, 'ns'))
        object.__setattr__(self, 'random_latency_ns', require_real(
            'random_latency_ns', self.random_latency_ns, 0.0, MAX_RANDOM_LATENCY_NS, 'ns'))
        if self.policy == 'fitted':
            object.__setattr__(self, 'fit_time_constant_s', require_real(
                'fit_time_constant_s', self.fit_time_constant_s, dt_ns / NS_PER_S,
                MAX_FIT_PERIODS * dt_ns / NS_PER_S,
                f's (dt_ns to 10**6 dt_ns at dt_ns = {dt_ns})'))
        object.__setattr__(self, 'resync_ns', require_int(
            'resync_ns', self.resync_ns, 0, MODEL_TIME_LIMIT_NS, 'ns'))
        object.__setattr__(self, 'time_offset_ns', require_int(
            'time_offset_ns', self.time_offset_ns, -MAX_TIME_OFFSET_NS, MAX_TIME_OFFSET_NS,
            'ns'))
        object.__setattr__(self, 'seed', require_seed('seed', self.seed))

    @property
    def ideal(self) -> bool:
        """Return whether every stamp is its sample's true instant (``n dt`` on ideal clocks)."""
        return self.policy == 'true' and self.time_offset_ns == 0

    @property
    def fit_pole(self) -> float:
        """Return r = exp(-dt / T), the fit's double pole: gains ``1 - r**2``, ``(1 - r)**2``."""
        return math.exp(-self.dt_ns / (self.fit_time_constant_s * NS_PER_S))

    def fit_error_rms_ns(self, held_samples: int = 0) -> float:
        """
        Return the RMS of a settled fitted stamp's error about the mean latency, ns.

        For latency jitter alone (a sensor clock with offset and frequency error only), the
        error ``stamp - tau - L - s`` of a sample ``m`` samples after the last re-sync: the
        filter's steady-state variance ``P_xx + 2 m P_xv + m**2 P_vv`` (docs/timing.md §7)
        for the input's variance ``s**2 + 1/12`` (the random part is rounded to ns), plus the
        1/12 ns**2 of rounding the stamp.

        :param held_samples: m, samples since the last re-sync (0 with ``resync_ns = 0``).
        """
        m = require_int('held_samples', held_samples, 0)
        w = 1.0 - self.fit_pole
        ratio = (w * (10.0 - 14.0 * w + 5.0 * w * w) + 2.0 * m * w * w * (4.0 - 3.0 * w)
                 + 2.0 * m * m * w**3) / (2.0 - w)**3
        return math.sqrt((self.random_latency_ns**2 + 1.0 / 12.0) * ratio + 1.0 / 12.0)

    def initial_state(self) -> StampState:
        """Return the state before sample 1."""
        return StampState(next_sample=1)

    def stamps(self, first: int, instants_ns: NDArray[numpy.int64], state: StampState
               ) -> Tuple[StampedSamples, StampState]:
        """
        Return the stamps of samples ``first ...`` with their truths, and the new state.

        :param first: the first sample: the state's next sample.
        :param instants_ns: the samples' true instants ``tau_n``, int64 ns of model time
            (:meth:`.SensorClock.instants`).
        :param state: the state after sample ``first - 1``.
        :raises ParameterError: for a block that does not continue the state, or instants
            that are not a one-dimensional int64 array.
        """
        instants = numpy.asarray(instants_ns)
        if instants.dtype != numpy.int64 or instants.ndim != 1:
            raise ParameterError('instants_ns', f'{instants.dtype} array of shape '
                                 f'{instants.shape}',
                                 'a one-dimensional int64 array of true instants, ns')
        first, count = check_ticks(first, len(instants), self.dt_ns)
        if first != state.next_sample:
            raise ParameterError('first sample', first,
                                 f'{state.next_sample}: the sample after the last block')
        counts = self.dt_ns * numpy.arange(first, first + count, dtype=numpy.int64)
        if self.policy == 'true':
            stamps = instants.copy()
        elif self.policy == 'sensor':
            stamps = counts
        else:
            stamps = instants + self.latency_ns + self.random_latencies_ns(first, count)
            if self.policy == 'fitted' and count:
                stamps, state = self._fitted(first, counts, stamps, state)
        stamps += self.time_offset_ns
        state = replace(state, next_sample=first + count)
        return StampedSamples(first, stamps, instants, stamps - instants), state

    def random_latencies_ns(self, first: int, count: int) -> NDArray[numpy.int64]:
        """
        Return ``X_n = rint(s E_n)``, ``E_n = -ln u_n``, for ``n = first ...`` (zeros if s = 0).

        :param first: the first sample (>= 0).
        :param count: the number of samples.
        """
        if self.random_latency_ns == 0.0:
            return numpy.zeros(count, dtype=numpy.int64)
        draws = uniforms(self.seed, _LATENCY_STREAM, first, count)
        return numpy.rint(-self.random_latency_ns * numpy.log(draws)).astype(numpy.int64)

    def resyncs(self, first: int, count: int) -> NDArray[numpy.bool_]:
        """
        Return which of samples ``first ...`` re-sync the fitted mapping.

        Sample 1 does, and each first sample whose count ``n dt`` reaches a multiple of R;
        every sample does with R = 0.

        :param first: the first sample (>= 1).
        :param count: the number of samples.
        """
        if self.resync_ns == 0:
            return numpy.ones(count, dtype=bool)
        samples = numpy.arange(first, first + count, dtype=numpy.int64)
        periods = samples * self.dt_ns // self.resync_ns
        return (periods != (samples - 1) * self.dt_ns // self.resync_ns) | (samples == 1)

    def _fitted(self, first: int, counts: NDArray[numpy.int64], arrivals: NDArray[numpy.int64],
                state: StampState) -> Tuple[NDArray[numpy.int64], StampState]:
        # The alpha-beta filter in its error form: y = d - x obeys y_n = 2r y_(n-1)
        # - r**2 y_(n-2) + r**2 (d_n - 2 d_(n-1) + d_(n-2)); the rate follows from y and d.
        count = len(counts)
        offsets = arrivals - counts
        # at sample 1 the filter starts at rest: x = d_1, no rate (d_(-1) = d_0 = d_1, y = 0)
        before = (int(offsets[0]),) * 2 if first == 1 else state.arrival_offsets_ns
        extended = numpy.concatenate((before[::-1], offsets))
        steps = numpy.diff(extended)  # d_(n-1) - d_(n-2), then d_n - d_(n-1) of each sample
        pole = self.fit_pole
        sections = numpy.array([[pole * pole, 0.0, 0.0, 1.0, -pole, 0.0],
                                [1.0, 0.0, 0.0, 1.0, -pole, 0.0]])
        initial = numpy.array([[state.filter_state[0], 0.0], [state.filter_state[1], 0.0]])
        corrections, final = sosfilt(sections, numpy.diff(steps).astype(numpy.float64),
                                     zi=initial)
        rates = (steps[1:] - numpy.diff(corrections, prepend=state.last_correction_ns)
                 - 2.0 * (1.0 - pole) / pole * corrections)
        indices = numpy.arange(count)
        held = numpy.maximum.accumulate(numpy.where(self.resyncs(first, count), indices, -1))
        since = held >= 0  # the samples from the block's first re-sync on
        at = held.clip(0)
        line_samples = numpy.where(since, first + at, state.line_sample)
        line_offsets = numpy.where(since, offsets[at], state.line_offset_ns)
        line_corrections = numpy.where(since, corrections[at], state.line_correction_ns)
        line_rates = numpy.where(since, rates[at], state.line_rate_ns)
        extrapolated = line_rates * (first + indices - line_samples) - line_corrections
        stamps = counts + line_offsets + numpy.rint(extrapolated).astype(numpy.int64)
        return stamps, replace(
            state, arrival_offsets_ns=(int(extended[-1]), int(extended[-2])),
            filter_state=(float(final[0, 0]), float(final[1, 0])),
            last_correction_ns=float(corrections[-1]), line_sample=int(line_samples[-1]),
            line_offset_ns=int(line_offsets[-1]), line_correction_ns=float(line_corrections[-1]),
            line_rate_ns=float(line_rates[-1]))


__all__ = ['DriverStamps', 'POLICIES', 'StampedSamples', 'StampState']
