"""
Strapdown attitude algorithms, and their errors against a reference model's exact truth.

Every algorithm here updates the attitude once per *update interval* ``T = N h`` (h the tick,
N the algorithm's ``samples``) by right-multiplying a *step quaternion* built from the data of
that interval: ``Lambda_k = Lambda_{k-1} o dq_k`` (body-frame increments, docs/model.md §2).
The steps of many updates are computed at once with numpy, and the products by a blocked
parallel-prefix product (:func:`cumulative_product`), so a million updates take about a
second, truth and error statistics included.

Most algorithms read the exact angular increments ``dtheta_n`` (the quasi-coordinates); the two
``*_rate`` integrators read body-rate samples at the tick instants instead, for contrast.

Normalization: an algorithm's step may be a non-unit quaternion (the Taylor updates, Euler,
RK4). The attitude of a product depends only on the directions of its factors, because the
product is bilinear: normalizing after every update changes the norm and nothing else. So
:class:`Propagator` carries unit quaternions (no overflow, no loss of digits) and tracks the
norm the unnormalized algorithm would have separately; the attitude error is therefore the same
with or without normalization, and the norm error is reported on its own.

Attitude error: the rotation vector of ``conj(truth) o estimate`` (body frame, rad); its norm is
the error angle.
"""

from dataclasses import dataclass, field
import math
from typing import (Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple,
                    TYPE_CHECKING, TypeVar)

import numpy
from numpy.typing import ArrayLike, NDArray

from ..algebra.rotation import from_rotation_vector, IDENTITY, multiply, normalize
from ..algebra.timebase import ns_to_seconds, Timebase
from ..errors import ParameterError, quoted, require_int
from ..imu.stream import ImuStream
from ..motion.models import ReferenceModel
from ..motion.ticks import DEFAULT_BLOCK
from ..scoring.attitude_errors import attitude_error
from ..scoring.error_statistics import LinearFit

if TYPE_CHECKING:  # the timing's stamps need scipy: loaded only where a run has a timing
    from ..imu.front_end_output import FrontEnds
    from ..imu.sensor_timing import SensorTiming

#: An entry of a registry of algorithms, selected by name.
Named = TypeVar('Named')

Array = NDArray[numpy.float64]

#: The algorithm reads the exact increments over the ticks.
INCREMENTS = 'increments'
#: The algorithm reads body-rate samples at the tick instants.
RATES = 'rates'

#: ``step(window, previous, h) -> (M, 4)``: the step quaternions of M updates. ``window`` is
#: (M, N, 3) increments, or (M, N + 1, 3) rate samples (both ends included); ``previous`` is
#: (M, 3), the increment just before each window (zero before the first tick); h is the tick, s.
StepFunction = Callable[[Array, Array, float], Array]


@dataclass(frozen=True)
class Algorithm:
    """
    One attitude algorithm: what it reads, how it builds a step, where it comes from.

    :param name: the short name used on the command line.
    :param summary: what it computes, in one line.
    :param source: where it comes from.
    :param error_order: its error, as theory states it.
    :param samples: ticks per update, N (the update interval is ``T = N h``).
    :param reads: :data:`INCREMENTS` or :data:`RATES`.
    :param step: the step function, see :data:`StepFunction`.
    :param unit_steps: True when every step is a unit quaternion by construction (the norm
        stays 1 up to rounding); False for the truncated series, Euler and RK4.
    """

    name: str
    summary: str
    source: str
    error_order: str
    samples: int
    reads: str
    step: StepFunction = field(repr=False, compare=False)
    unit_steps: bool = True


def _pure(vectors: Array) -> Array:
    """Return the pure quaternions ``(0, v)``."""
    return numpy.concatenate([numpy.zeros(vectors.shape[:-1] + (1,)), vectors], axis=-1)


def _plus_one(quaternions: Array) -> Array:
    """Return ``1 + q``."""
    result = numpy.array(quaternions, dtype=float)
    result[..., 0] += 1.0
    return result


def _rotation_vector_step(coefficients: Sequence[float]) -> StepFunction:
    """
    Return the N-sample coning-compensated rotation-vector step, ``N = len(coefficients) + 1``.

    ``phi = sum dtheta_i + (sum_{i<N} c_i dtheta_i) x dtheta_N`` and ``dq = exp(phi / 2)``.
    """
    weights = numpy.asarray(coefficients, dtype=float)

    def step(window: Array, previous: Array, h: float) -> Array:
        phi = window.sum(axis=1)
        if len(weights):
            weighted = numpy.einsum('i,mij->mj', weights, window[:, :-1])
            phi = phi + numpy.cross(weighted, window[:, -1])
        return from_rotation_vector(phi)

    return step


def _one_plus_previous_step(window: Array, previous: Array, h: float) -> Array:
    """Return ``exp(phi / 2)`` with ``phi = dtheta_n + (1/12) dtheta_{n-1} x dtheta_n``."""
    current = window[:, 0]
    return from_rotation_vector(current + numpy.cross(previous, current) / 12.0)


def _taylor_step(order: int) -> StepFunction:
    """
    Return the quaternion Taylor step ``sum_{j<=order} x^j / j!`` with ``x = (0, dtheta) / 2``.

    ``x^2 = -|dtheta|^2 / 4`` is a scalar, so the even terms form the scalar part and the odd
    terms the vector part: no division by the angle, no special case at zero.
    """
    even = range(0, order + 1, 2)
    odd = range(1, order + 1, 2)

    def step(window: Array, previous: Array, h: float) -> Array:
        increment = window[:, 0]
        square = -0.25 * numpy.sum(increment * increment, axis=-1, keepdims=True)  # x^2
        scalar = sum(square ** (j // 2) / math.factorial(j) for j in even)
        vector = sum(square ** (j // 2) / math.factorial(j) for j in odd)
        return numpy.concatenate([scalar, 0.5 * vector * increment], axis=-1)

    return step


def _euler_step(window: Array, previous: Array, h: float) -> Array:
    """Return ``1 + (h / 2) (0, omega(t_{n-1}))``: forward Euler on ``dq/dt = q o (0, w) / 2``."""
    return _plus_one(_pure(0.5 * h * window[:, 0]))


def _rk4_step(window: Array, previous: Array, h: float) -> Array:
    """
    Return one classical Runge-Kutta step of length ``T = 2 h`` on ``dq/dt = q o (0, w) / 2``.

    The right-hand side is linear in q, so each stage is ``q`` times a quaternion, and the whole
    step is ``q o M`` with M built here from the rates at ``t_{n-2}``, ``t_{n-1}`` (the
    half-step) and ``t_n``.
    """
    step_length = 2.0 * h
    start, middle, end = (_pure(0.5 * window[:, j]) for j in range(3))
    k1 = start
    k2 = multiply(_plus_one(0.5 * step_length * k1), middle)
    k3 = multiply(_plus_one(0.5 * step_length * k2), middle)
    k4 = multiply(_plus_one(step_length * k3), end)
    return _plus_one(step_length / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4))


#: Coning-compensation coefficients c_1 .. c_{N-1} (docs/model.md §12).
CONING_COEFFICIENTS: Dict[int, Tuple[float, ...]] = {
    2: (2.0 / 3.0,),
    3: (9.0 / 20.0, 27.0 / 20.0),
    4: (54.0 / 105.0, 92.0 / 105.0, 214.0 / 105.0),
    5: (250.0 / 504.0, 525.0 / 504.0, 650.0 / 504.0, 1375.0 / 504.0),
}

#: Leading drift under pure coning, ``k alpha^2 Omega (Omega T)^p``, as (k, p), by algorithm.
#: N = 1..4 from docs/model.md §12; N = 5 and the one-plus-previous correction from the same
#: small-alpha expansion (rotation-vector coning term ``alpha^2 (x - sin x) / 2`` per update,
#: x = Omega T), done with sympy.
CONING_DRIFT: Dict[str, Tuple[float, int]] = {
    'rotvec1': (1.0 / 12.0, 2),
    'rotvec2': (1.0 / 960.0, 4),
    'rotvec3': (1.0 / 204120.0, 6),
    'rotvec4': (1.0 / 82575360.0, 8),
    'rotvec5': (1.0 / 54140625000.0, 10),
    'rotvec_prev': (1.0 / 60.0, 4),
}

#: Order p of the attitude error O(T^p) under a general smooth motion (no special axis), as
#: measured on the three-frequency and precession models (test/test_algorithms.py checks it).
#: rotvec1 misses the non-commutativity term; the N >= 3 coning coefficients are tuned for
#: coning, not for a general rate, and so fall back to third order; rotvec2 (c = 2/3) is
#: fourth order in general; the Taylor updates are bounded by rotvec1, whose exponential they
#: truncate.
GENERAL_ORDER: Dict[str, int] = {
    'rotvec1': 2, 'rotvec2': 4, 'rotvec3': 3, 'rotvec4': 3, 'rotvec5': 3, 'rotvec_prev': 3,
    'taylor1': 2, 'taylor2': 2, 'taylor3': 2, 'taylor4': 2, 'euler_rate': 1, 'rk4_rate': 4,
}

_CONING_SOURCE = ('Bortz (1971) rotation vector with the optimal coning correction of Miller '
                  '(1983) and Ignagni (1990); coefficients of docs/model.md §12')


def _orders(name: str) -> str:
    """Return the error orders of algorithm ``name`` as a phrase."""
    phrase = f'general motion O(T^{GENERAL_ORDER[name]})'
    if name in CONING_DRIFT:
        k, p = CONING_DRIFT[name]
        phrase += f'; coning drift alpha^2 Omega (Omega T)^{p} / {round(1.0 / k)}'
    return phrase


def _build_algorithms() -> Dict[str, Algorithm]:
    algorithms = [Algorithm(
        'rotvec1', '1-sample rotation vector: Lambda_n = Lambda_{n-1} o exp(dtheta_n / 2)',
        'Bortz (1971); the exact exponential of one increment, no coning correction',
        'exact for a fixed axis; ' + _orders('rotvec1'), 1, INCREMENTS,
        _rotation_vector_step(()))]
    for samples, coefficients in CONING_COEFFICIENTS.items():
        name = f'rotvec{samples}'
        algorithms.append(Algorithm(
            name, f'{samples}-sample coning-compensated rotation vector, T = {samples} h, c = '
            + ', '.join(f'{c:.6g}' for c in coefficients), _CONING_SOURCE,
            'exact for a fixed axis; ' + _orders(name), samples, INCREMENTS,
            _rotation_vector_step(coefficients)))
    algorithms.append(Algorithm(
        'rotvec_prev', 'one-plus-previous: phi = dtheta_n + (1/12) dtheta_{n-1} x dtheta_n',
        'Savage (1998), previous-interval coning term; starts with dtheta_0 = 0',
        'exact for a fixed axis; ' + _orders('rotvec_prev'), 1, INCREMENTS,
        _one_plus_previous_step))
    for order in range(1, 5):
        fixed_axis = 2 if order <= 2 else 4
        name = f'taylor{order}'
        algorithms.append(Algorithm(
            name, f'quaternion Taylor update of order {order}: Lambda_n = Lambda_(n-1) o '
            f'sum_(j<={order}) ((0, dtheta_n) / 2)^j / j!, not normalized',
            'truncated exponential series (Branets and Shmyglevsky, 1973)',
            f'quaternion with its norm O(h^{order}) for a fixed axis, attitude '
            f'O(h^{fixed_axis}) there (the odd terms set the angle); ' + _orders(name),
            1, INCREMENTS, _taylor_step(order), unit_steps=False))
    algorithms.append(Algorithm(
        'euler_rate', 'forward Euler on dq/dt = q o (0, omega) / 2, rate sampled at t_{n-1}',
        'textbook explicit Euler, fed with body-rate samples instead of increments',
        _orders('euler_rate'), 1, RATES, _euler_step, unit_steps=False))
    algorithms.append(Algorithm(
        'rk4_rate', 'classical Runge-Kutta, step T = 2 h, rates at t_{n-2}, t_{n-1}, t_n',
        'textbook RK4, fed with body-rate samples; the middle tick is the half step',
        _orders('rk4_rate'), 2, RATES, _rk4_step, unit_steps=False))
    return {algorithm.name: algorithm for algorithm in algorithms}


#: Every algorithm, by name, in the order the bench reports them.
ALGORITHMS: Dict[str, Algorithm] = _build_algorithms()


def select_named(names: str, registry: Mapping[str, Named]) -> List[Named]:
    """
    Return the entries of a comma-separated list of names, or all of them for ``'all'``.

    :param names: e.g. ``'rotvec1,rotvec2'`` or ``'all'``; repeats count once.
    :param registry: the entries by name, in the order ``'all'`` gives them.
    :raises ParameterError: for an unknown or empty name, quoting the allowed names.
    """
    allowed = 'all, or a comma-separated list of: ' + ', '.join(registry)
    if not isinstance(names, str):
        raise ParameterError('algorithms', names, allowed)
    if names.strip() == 'all':
        return list(registry.values())
    chosen = [name.strip() for name in names.split(',')]
    for name in chosen:
        if name not in registry:
            raise ParameterError('algorithms', name, allowed)
    return [registry[name] for name in dict.fromkeys(chosen)]


def select_algorithms(names: str) -> List[Algorithm]:
    """
    Return the attitude algorithms of a comma-separated list, or all of them for ``'all'``.

    :param names: e.g. ``'rotvec1,rotvec2'`` or ``'all'``.
    :raises ParameterError: for an unknown or empty name, quoting the allowed names.
    """
    return select_named(names, ALGORITHMS)


#: Fan-out of the prefix-product tree: wide enough for few numpy calls, narrow enough that
#: each call works on long arrays (16 measured fastest, about 8 ms per 65536 factors).
_FAN_OUT = 16


def cumulative_product(quaternions: ArrayLike) -> Array:
    """
    Return the running products ``q_0, q_0 o q_1, q_0 o q_1 o q_2, ...``.

    A parallel prefix with fan-out 16: the factors are cut into rows of 16; the running
    products inside all rows advance together (one vectorized product per column), the row
    totals are prefixed the same way, recursively, and one vectorized product per level joins
    them. About ``16 log_16(M)`` numpy calls instead of M, and a rounding error that grows with
    the depth of the tree instead of with M.

    :param quaternions: factors, shape (M, 4).
    :returns: running products, shape (M, 4).
    """
    factors = numpy.asarray(quaternions, dtype=float)
    count = len(factors)
    if count <= _FAN_OUT:
        result = factors.copy()
        for index in range(1, count):
            result[index] = multiply(result[index - 1], factors[index])
        return result
    rows = -(-count // _FAN_OUT)
    padded = numpy.tile(IDENTITY, (rows * _FAN_OUT, 1))
    padded[:count] = factors
    # columns[j, r] is factor j of row r; contiguous per column.
    columns = padded.reshape(rows, _FAN_OUT, 4).transpose(1, 0, 2).copy()
    for column in range(1, _FAN_OUT):
        columns[column] = multiply(columns[column - 1], columns[column])
    totals = cumulative_product(columns[-1])
    offsets = numpy.concatenate([IDENTITY[None, :], totals[:-1]])
    joined = multiply(offsets[None, :, :], columns)
    return joined.transpose(1, 0, 2).reshape(-1, 4)[:count]


@dataclass(frozen=True)
class Updates:
    """
    The attitude after each of consecutive updates.

    :param ticks: the tick at which each update ends (update k ends at tick ``k N``), int64.
    :param quaternions: the attitudes, unit, (M, 4).
    :param norms: the norm the unnormalized algorithm would carry, (M,).
    """

    ticks: NDArray[numpy.int64]
    quaternions: Array
    norms: Array


class Propagator:
    """Run one algorithm over a stream of ticks fed block by block, from tick 0."""

    def __init__(self, algorithm: Algorithm, initial: ArrayLike, dt: float,
                 initial_rate: Optional[ArrayLike] = None) -> None:
        """
        Start at tick 0.

        :param algorithm: the algorithm.
        :param initial: the attitude at tick 0 (the truth), (4,).
        :param dt: the tick length h, s.
        :param initial_rate: the body rate at tick 0, (3,); needed by rate-fed algorithms.
        """
        self.algorithm = algorithm
        self.dt = dt
        self.attitude = normalize(initial)
        self.log_norm = 0.0
        self.updates = 0
        self._previous = numpy.zeros(3)
        self._pending = numpy.zeros((0, 3))
        if algorithm.reads == RATES:
            if initial_rate is None:
                raise ParameterError('initial_rate', None,
                                     f'the rate at tick 0 for {quoted(algorithm.name)}')
            self._pending = numpy.asarray(initial_rate, dtype=float).reshape(1, 3)

    def feed(self, samples: ArrayLike) -> Updates:
        """
        Consume the next ticks and return the updates they complete.

        :param samples: per tick, in order: the increments over the ticks (:data:`INCREMENTS`)
            or the rates at the ticks' ends (:data:`RATES`), (K, 3).
        """
        data = numpy.concatenate([self._pending, numpy.asarray(samples, dtype=float)])
        n = self.algorithm.samples
        if self.algorithm.reads == RATES:
            count = (len(data) - 1) // n
            index = n * numpy.arange(count)[:, None] + numpy.arange(n + 1)[None, :]
            window = data[index]
            previous = numpy.zeros((count, 3))
        else:
            count = len(data) // n
            window = data[:count * n].reshape(count, n, 3)
            previous = numpy.concatenate([self._previous[None, :], data[n - 1:count * n - 1:n]])
            previous = previous[:count]
            if count:
                self._previous = data[count * n - 1].copy()
        self._pending = data[count * n:].copy()
        ticks = n * (self.updates + 1 + numpy.arange(count, dtype=numpy.int64))
        if count == 0:
            return Updates(ticks, numpy.zeros((0, 4)), numpy.zeros(0))
        steps = self.algorithm.step(window, previous, self.dt)
        step_norms = numpy.linalg.norm(steps, axis=-1)
        log_norms = self.log_norm + numpy.cumsum(numpy.log(step_norms))
        attitudes = normalize(multiply(self.attitude,
                                       cumulative_product(steps / step_norms[:, None])))
        self.attitude = attitudes[-1]
        self.log_norm = float(log_norms[-1])
        self.updates += count
        return Updates(ticks, attitudes, numpy.exp(log_norms))


class _Envelope:
    """The largest error angle in each of about ``points`` consecutive windows, for plots."""

    def __init__(self, total: int, points: int) -> None:
        self.stride = max(1, -(-total // max(points, 1)))
        self.times: List[float] = []
        self.peaks: List[float] = []
        self._t = numpy.zeros(0)
        self._y = numpy.zeros(0)

    def add(self, t: Array, y: Array) -> None:
        self._t = numpy.concatenate([self._t, t])
        self._y = numpy.concatenate([self._y, y])
        full = len(self._t) // self.stride * self.stride
        if full:
            self.times.extend(self._t[self.stride - 1:full:self.stride].tolist())
            self.peaks.extend(self._y[:full].reshape(-1, self.stride).max(axis=1).tolist())
            self._t, self._y = self._t[full:], self._y[full:]

    def finish(self) -> Tuple[Array, Array]:
        if len(self._t):
            self.times.append(float(self._t[-1]))
            self.peaks.append(float(self._y.max()))
            self._t, self._y = self._t[:0], self._y[:0]
        return numpy.array(self.times), numpy.array(self.peaks)


@dataclass(frozen=True)
class AlgorithmResult:
    """
    The errors of one algorithm over a run.

    :param algorithm: the algorithm.
    :param update_interval: T = N h, s.
    :param updates: the number of updates.
    :param max_error: the largest ``|error|`` per body axis, rad, (3,).
    :param max_angle: the largest error angle, rad.
    :param final_error: the error rotation vector after the last update, rad, (3,).
    :param final_angle: the error angle after the last update, rad.
    :param drift: least-squares slope of each error component against time, rad/s, (3,).
    :param angle_drift: least-squares slope of the error angle, rad/s.
    :param max_norm_error: the largest ``| |Lambda| - 1 |`` of the unnormalized algorithm.
    :param plot_times: times of the plotted points, s.
    :param plot_angles: the largest error angle up to each plotted point since the previous.
    """

    algorithm: Algorithm
    update_interval: float
    updates: int
    max_error: Array
    max_angle: float
    final_error: Array
    final_angle: float
    drift: Array
    angle_drift: float
    max_norm_error: float
    plot_times: Array
    plot_angles: Array


class _Tracker:
    """Accumulate one algorithm's error statistics as its updates arrive."""

    def __init__(self, algorithm: Algorithm, dt_ns: int, total_updates: int,
                 points: int) -> None:
        self.algorithm = algorithm
        self.dt_ns = dt_ns
        self.fit = LinearFit(4)
        self.envelope = _Envelope(total_updates, points)
        self.max_error = numpy.zeros(3)
        self.max_angle = 0.0
        self.max_norm_error = 0.0
        self.final_error = numpy.full(3, numpy.nan)
        self.updates = 0

    def add(self, updates: Updates, truth: Array, stamps_ns: NDArray[numpy.int64]) -> None:
        if len(updates.ticks) == 0:
            return
        error = attitude_error(truth, updates.quaternions)
        angle = numpy.linalg.norm(error, axis=1)
        times = ns_to_seconds(stamps_ns)
        self.fit.add(times, numpy.column_stack([error, angle]))
        self.envelope.add(times, angle)
        self.max_error = numpy.maximum(self.max_error, numpy.max(numpy.abs(error), axis=0))
        self.max_angle = max(self.max_angle, float(numpy.max(angle)))
        self.max_norm_error = max(self.max_norm_error,
                                  float(numpy.max(numpy.abs(updates.norms - 1.0))))
        self.final_error = error[-1]
        self.updates += len(updates.ticks)

    def result(self) -> AlgorithmResult:
        slopes = self.fit.slopes()
        plot_times, plot_angles = self.envelope.finish()
        return AlgorithmResult(
            algorithm=self.algorithm, update_interval=ns_to_seconds(
                self.algorithm.samples * self.dt_ns),
            updates=self.updates, max_error=self.max_error, max_angle=self.max_angle,
            final_error=self.final_error, final_angle=float(numpy.linalg.norm(self.final_error)),
            drift=slopes[:3], angle_drift=float(slopes[3]), max_norm_error=self.max_norm_error,
            plot_times=plot_times, plot_angles=plot_angles)


def stamp_increments(rates: Array, stamps_ns: NDArray[numpy.int64], previous_ns: int) -> Array:
    """
    Return what a strapdown trusting the stamps integrates: each rate times its stamp interval.

    Message k's increment is ``rate_k (stamp_k - stamp_(k-1))``: a duplicate, stamped as its
    original, adds nothing; a dropped sample's time is covered by the next one's rate; a stamp
    earlier than the one before gives a negative interval, integrated as it is.

    :param rates: each message's rate, rad/s, (M, 3).
    :param stamps_ns: each message's stamp, int64 ns, (M,).
    :param previous_ns: the stamp before the first (0, the initial attitude's, at the start).
    """
    return rates * ns_to_seconds(numpy.diff(stamps_ns, prepend=previous_ns))[:, None]


def require_stamps_from_start(stamps_ns: NDArray[numpy.int64]) -> None:
    """
    Refuse stamps before model time 0: an estimate there has no truth to be scored against.

    :param stamps_ns: the stamps of the estimates, int64 ns of model time.
    :raises ParameterError: naming the earliest.
    """
    if len(stamps_ns) and stamps_ns.min() < 0:
        raise ParameterError('timing stamp', int(stamps_ns.min()), 'a stamp at or after model '
                             'time 0, where the truth starts')


def evaluate(model: ReferenceModel, timebase: Timebase, ticks: int,
             algorithms: Iterable[Algorithm], plot_points: int = 2000,
             block_size: int = DEFAULT_BLOCK,
             progress: Optional[Callable[[int], None]] = None,
             timing: Optional['SensorTiming'] = None,
             front_end: Optional['FrontEnds'] = None) -> List[AlgorithmResult]:
    """
    Run every algorithm from the true attitude at tick 0 over ``ticks`` ticks; return errors.

    The increments come from the model exactly (the measured-IMU stream's truth,
    :class:`quat_ref_node.core.imu.stream.ImuStream`), block by block, so memory stays
    bounded however long the run; every algorithm sees the same blocks. Ticks after the last
    complete update of an algorithm are not used by it.

    With a sensor timing the algorithms read the messages the driver delivers: each sample's
    exact mean rate over its true interval times its stamp interval
    (:func:`stamp_increments`), and each update is scored against the exact attitude at the
    stamp of its last message: what a strapdown that trusts the stamps achieves.

    With a gyro front end (docs/front_end.md) the algorithms read its exact noiseless output
    instead of the true means: the increment-fed ones its increments (``StreamBlock.sensed``:
    with an integrating output the filtered increments, with a sampled one the filtered rate
    at each tick's end times the tick), the rate-fed ones its rates, starting from its output
    of the sample that ends at tick 0; the truth stays the exact attitude. So the error holds
    the filter's own pseudo-coning (docs/front_end.md §10) besides the algorithm's.

    :param model: the reference model.
    :param timebase: the tick length (its stamp origin is irrelevant here).
    :param ticks: the number of ticks, >= 1.
    :param algorithms: the algorithms to run.
    :param plot_points: about how many points of the error angle to keep per algorithm.
    :param block_size: ticks per block.
    :param progress: called with the number of ticks done after each block.
    :param timing: the sensor's timing, or None: each sample on its tick, stamped exactly.
    :param front_end: the sensors' front ends (only the gyro's counts here), or None: the
        algorithms read the exact means.
    :raises ParameterError: for a rate-fed algorithm with a timing (a message carries no rate
        at the tick instants), a stamp before model time 0, or a front end's internal rate
        the tick does not divide.
    """
    ticks = require_int('ticks', ticks, 1, 10**10)
    algorithms = list(algorithms)
    dt_ns = timebase.dt_ns
    rate_harmonics = model.rate_harmonics()
    initial = model.quaternion_at_ticks(0, 1, dt_ns)[0]
    if front_end is not None and front_end.gyro is None:
        front_end = None  # only the gyro's front end acts on an attitude algorithm
    if front_end is None:
        initial_rate = rate_harmonics.evaluate_ticks(0, 1, dt_ns)[0]
    else:
        filtered = front_end.output(rate_harmonics, None, dt_ns)
        initial_rate = filtered.values(filtered.rate, filtered.rate_output,
                                       numpy.array([-dt_ns]), numpy.array([0]))[0]
    propagators = [Propagator(a, initial, timebase.dt, initial_rate) for a in algorithms]
    trackers = [_Tracker(a, dt_ns, ticks // a.samples, plot_points) for a in algorithms]
    needs_rates = any(a.reads == RATES for a in algorithms)
    if timing is not None and needs_rates:
        raise ParameterError('algorithms', [a.name for a in algorithms if a.reads == RATES],
                             'increment-fed algorithms with a sensor timing: a *_rate '
                             'integrator reads the body rate at the tick instants, which no '
                             'delivered message carries')
    done = messages = last_stamp_ns = 0
    stream = ImuStream.of(model, timebase, timing=timing, front_end=front_end)
    for block in stream.blocks(1, ticks, block_size):
        truth = block.truth
        if timing is None and front_end is not None:
            for propagator, tracker in zip(propagators, trackers):
                sensed = block.sensed
                updates = propagator.feed(sensed.rates if propagator.algorithm.reads == RATES
                                          else sensed.increments)
                tracker.add(updates, truth.quaternions[updates.ticks - truth.first],
                            updates.ticks * dt_ns)
        elif timing is None:
            rates = (rate_harmonics.evaluate_ticks(truth.first, truth.count, dt_ns)
                     if needs_rates else None)
            for propagator, tracker in zip(propagators, trackers):
                samples = rates if propagator.algorithm.reads == RATES else truth.increments
                updates = propagator.feed(samples)
                tracker.add(updates, truth.quaternions[updates.ticks - truth.first],
                            updates.ticks * dt_ns)
        else:
            delivered = block.delivered
            stamps = delivered.stamps_ns
            increments = stamp_increments(block.sensed.rates[delivered.rows], stamps,
                                          last_stamp_ns)
            for propagator, tracker in zip(propagators, trackers):
                updates = propagator.feed(increments)
                at = stamps[updates.ticks - messages - 1]
                require_stamps_from_start(at)
                tracker.add(updates, model.quaternion_at_stamps(at, timebase.t0_ns, dt_ns), at)
            messages += delivered.messages
            if delivered.messages:
                last_stamp_ns = int(stamps[-1])
        done += truth.count
        if progress is not None:
            progress(done)
    return [tracker.result() for tracker in trackers]
