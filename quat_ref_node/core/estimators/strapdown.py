"""
Strapdown velocity and position algorithms in an Earth-fixed local tangent frame (ENU).

The reference frame turns with the Earth at ``omega_ie`` (constant in the frame), gravity is
``g_n`` (constant), the body carries a gyro and an accelerometer whose exact increments over
each tick are ``dtheta = int omega_ib dt`` and ``dv = int f_b dt`` (body frame, f the specific
force, ``f_b = C^T (r'' + 2 omega_ie x r' + omega_ie x (omega_ie x r) - g_n)``). Every algorithm
here updates attitude, velocity and position once per update interval ``T = N h`` from the N
increments of that interval (and, for one of them, those of the previous interval), as in
docs/model.md §12:

* attitude: ``q_k = exp(-zeta / 2) o q_{k-1} o exp(phi_k / 2)``, ``zeta = omega_ie T`` the
  frame's turn over the update (exact: omega_ie is constant), ``phi_k`` the rotation vector
  with its coning term;
* velocity: ``v_k = v_{k-1} + dv_n + dv_g``: ``dv_n = (I - zeta x / 2) C_{k-1} dv_sf`` carries
  the body-frame increment ``dv_sf = upsilon + dv_rot + dv_scul`` into the frame (the first
  order algorithm takes ``dv_n = C_{k-1} upsilon``), ``dv_g`` integrates gravity, Coriolis and
  centripetal terms by the explicit midpoint rule (second order);
* position: trapezoid, ``r_k = r_{k-1} + (v_{k-1} + v_k) T / 2`` (exact while the velocity is
  linear in time over the update).

Given the attitudes, the velocity and position recursion is affine with a constant matrix, so
each block of updates is solved at once by a doubling scan (:func:`affine_scan`); attitudes use
the blocked prefix product of :mod:`quat_ref_node.core.estimators.attitude`. Memory is bounded by
the block, whatever the length of the run.
"""

from dataclasses import dataclass, field
import math
from typing import Callable, Dict, Iterable, List, NamedTuple, Tuple

import numpy
from numpy.typing import ArrayLike, NDArray

from .attitude import CONING_COEFFICIENTS, cumulative_product, select_named
from ..algebra.rotation import from_rotation_vector, multiply, normalize, rotate
from ..algebra.timebase import ns_to_seconds
from ..errors import ParameterError, require_int, require_real
from ..motion.models import GRAVITY
from ..motion.navigation import EARTH_ROTATION_RATE
from ..scoring.attitude_errors import attitude_error
from ..scoring.error_statistics import LinearFit

Array = NDArray[numpy.float64]

#: ``compensate(dtheta, dv, previous_dtheta, previous_dv) -> (phi, dv_sf)``: ``dtheta`` and
#: ``dv`` are (M, N, 3), the increments of M updates; ``previous_*`` are (M, 3), the increments
#: of the tick just before each update (zero before the first tick). Returns the rotation
#: vectors (M, 3) and the body-frame velocity increments (M, 3).
Compensation = Callable[[Array, Array, Array, Array], Tuple[Array, Array]]


@dataclass(frozen=True)
class StrapdownAlgorithm:
    """
    One velocity / position algorithm: what it compensates, where it comes from.

    :param name: the short name.
    :param summary: what it computes, in one line.
    :param source: where it comes from.
    :param samples: ticks per update, N (the update interval is ``T = N h``).
    :param compensate: builds the rotation vector and body velocity increment, see
        :data:`Compensation`.
    :param rotation_terms: True when the algorithm carries the rotation terms (``dv_rot`` and
        the frame's ``-zeta x / 2``), False for the first-order one.
    """

    name: str
    summary: str
    source: str
    samples: int
    compensate: Compensation = field(repr=False, compare=False)
    rotation_terms: bool = True


def _first_order(dtheta: Array, dv: Array, previous_dtheta: Array,
                 previous_dv: Array) -> Tuple[Array, Array]:
    """Return ``phi = dtheta`` and ``dv_sf = dv`` (one sample, no compensation)."""
    return dtheta[:, 0], dv[:, 0]


def _rotation_only(dtheta: Array, dv: Array, previous_dtheta: Array,
                   previous_dv: Array) -> Tuple[Array, Array]:
    """Return ``phi = dtheta``, ``dv_sf = dv + dtheta x dv / 2`` (no sculling term)."""
    alpha, upsilon = dtheta[:, 0], dv[:, 0]
    return alpha, upsilon + 0.5 * numpy.cross(alpha, upsilon)


def _sculling_previous(dtheta: Array, dv: Array, previous_dtheta: Array,
                       previous_dv: Array) -> Tuple[Array, Array]:
    """
    Return Savage's one-sample forms with the previous interval's samples.

    ``phi = a + a_p x a / 12``, ``dv_sf = u + a x u / 2 + (a_p x u + u_p x a) / 12``.
    """
    alpha, upsilon = dtheta[:, 0], dv[:, 0]
    phi = alpha + numpy.cross(previous_dtheta, alpha) / 12.0
    sculling = (numpy.cross(previous_dtheta, upsilon) + numpy.cross(previous_dv, alpha)) / 12.0
    return phi, upsilon + 0.5 * numpy.cross(alpha, upsilon) + sculling


def _sculling_two(dtheta: Array, dv: Array, previous_dtheta: Array,
                  previous_dv: Array) -> Tuple[Array, Array]:
    """
    Return the two-sample forms, ``c = 2/3``.

    ``phi = a + c a_1 x a_2``, ``dv_sf = u + a x u / 2 + c (a_1 x u_2 + u_1 x a_2)``, with
    ``a = a_1 + a_2``, ``u = u_1 + u_2``.
    """
    (weight,) = CONING_COEFFICIENTS[2]
    alpha, upsilon = dtheta.sum(axis=1), dv.sum(axis=1)
    phi = alpha + weight * numpy.cross(dtheta[:, 0], dtheta[:, 1])
    sculling = weight * (numpy.cross(dtheta[:, 0], dv[:, 1]) + numpy.cross(dv[:, 0], dtheta[:, 1]))
    return phi, upsilon + 0.5 * numpy.cross(alpha, upsilon) + sculling


_SAVAGE = 'Savage (1998), strapdown integration algorithm design, part 2 (docs/model.md §12)'

#: Every velocity / position algorithm, by name.
STRAPDOWN_ALGORITHMS: Dict[str, StrapdownAlgorithm] = {a.name: a for a in [
    StrapdownAlgorithm(
        'first_order', 'phi = dtheta, v += C_(k-1) dv: no coning, rotation or sculling term',
        'textbook first-order update', 1, _first_order, rotation_terms=False),
    StrapdownAlgorithm(
        'rotation', 'phi = dtheta, dv_sf = dv + dtheta x dv / 2: rotation term, no sculling',
        _SAVAGE + ', without the sculling term', 1, _rotation_only),
    StrapdownAlgorithm(
        'sculling_prev', 'N = 1 with the previous interval: coning dtheta_p x dtheta / 12, '
        'sculling (dtheta_p x dv + dv_p x dtheta) / 12', _SAVAGE, 1, _sculling_previous),
    StrapdownAlgorithm(
        'sculling2', 'N = 2: coning (2/3) a1 x a2, sculling (2/3) (a1 x u2 + u1 x a2)',
        _SAVAGE + '; the two-sample coefficient of Miller (1983) and Ignagni (1996)', 2,
        _sculling_two),
]}


def select_strapdown(names: str) -> List[StrapdownAlgorithm]:
    """
    Return the algorithms of a comma-separated list, or all of them for ``'all'``.

    :param names: e.g. ``'first_order,sculling2'`` or ``'all'``.
    :raises ParameterError: for an unknown or empty name, quoting the allowed names.
    """
    return select_named(names, STRAPDOWN_ALGORITHMS)


def _vector(name: str, value: ArrayLike, shape: Tuple[int, ...], what: str) -> Array:
    """Return ``value`` as a finite float array of ``shape``, or raise ParameterError."""
    try:
        array = numpy.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, value, what) from None
    if array.shape != shape or not numpy.all(numpy.isfinite(array)):
        shown = value if array.size <= 8 else f'an array of shape {array.shape}'
        raise ParameterError(name, shown, what)
    return array


def _series(name: str, value: ArrayLike, count: int = -1) -> Array:
    """Return ``value`` as a finite (K, 3) float array (K = count unless -1), or raise."""
    what = ('a finite array of shape (K, 3)' if count < 0 else
            f'a finite array of shape ({count}, 3), one row per tick')
    try:
        array = numpy.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, value, what) from None
    if array.ndim != 2 or array.shape[1] != 3 or (count >= 0 and len(array) != count) or (
            not numpy.all(numpy.isfinite(array))):
        raise ParameterError(name, f'an array of shape {array.shape}', what)
    return array


@dataclass(frozen=True)
class LocalFrame:
    """
    An Earth-fixed local tangent frame: its rotation rate and gravity, both in the frame.

    :param earth_rate: omega_ie, rad/s, (3,); zero for a non-rotating frame.
    :param gravity: g_n, m/s^2, (3,).
    """

    earth_rate: Array
    gravity: Array


def local_frame(latitude: float, earth_rate: float = EARTH_ROTATION_RATE,
                gravity: float = GRAVITY.default) -> LocalFrame:
    """
    Return the ENU frame at ``latitude``: ``omega_ie = Omega (0, cos lat, sin lat)``, ``g_n``.

    :param latitude: geodetic latitude, rad, in [-pi/2, pi/2].
    :param earth_rate: the Earth's rate Omega, rad/s, >= 0 (0 for a non-rotating frame).
    :param gravity: the magnitude g of ``g_n = (0, 0, -g)``, m/s^2, >= 0.
    """
    latitude = require_real('latitude', latitude, -math.pi / 2, math.pi / 2, 'rad')
    earth_rate = require_real('earth_rate', earth_rate, 0.0, 1.0, 'rad/s')
    gravity = require_real('gravity', gravity, 0.0, 100.0, 'm/s^2')
    return LocalFrame(earth_rate * numpy.array([0.0, math.cos(latitude), math.sin(latitude)]),
                      numpy.array([0.0, 0.0, -gravity]))


class NavigationStates(NamedTuple):
    """
    Attitudes, velocities and positions at some ticks.

    :param quaternions: body to frame, scalar first, (M, 4).
    :param velocities: relative to the Earth, in the frame, m/s, (M, 3).
    :param positions: in the frame, m, (M, 3).
    """

    quaternions: Array
    velocities: Array
    positions: Array


@dataclass(frozen=True)
class NavigationUpdates:
    """
    The state after each of consecutive updates.

    :param ticks: the tick at which each update ends (update k ends at tick ``k N``), int64.
    :param states: the attitudes, velocities and positions there.
    """

    ticks: NDArray[numpy.int64]
    states: NavigationStates


def _cross_matrix(vector: Array) -> Array:
    """Return W with ``W u = vector x u``."""
    x, y, z = vector
    return numpy.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _translation_matrices(frame: LocalFrame, interval: float) -> Tuple[Array, Array, Array]:
    """
    Return ``(M, B, c)`` of one update ``(r, v)_k = M (r, v)_{k-1} + B dv_n + c``.

    The terms of ``v' = a - 2 W v - W^2 r + g`` (W the cross matrix of omega_ie) other than the
    specific force are integrated by the explicit midpoint rule, the midpoint predicted from
    the start of the update: ``v_m = v + (dv_n + T F(r, v)) / 2``, ``r_m = r + T v / 2``,
    ``v_k = v + dv_n + T F(r_m, v_m)`` with ``F(r, v) = g - 2 W v - W^2 r``; the position is
    the trapezoid ``r_k = r + T (v + v_k) / 2``. Written out, with T the interval:

    ``v_k = (I - 2TW + 3/2 T^2 W^2) v + (T^2 W^3 - T W^2) r + (I - TW) (dv_n + T g)``.
    """
    t = interval
    identity = numpy.eye(3)
    w = _cross_matrix(frame.earth_rate)
    w2 = w @ w
    v_from_v = identity - 2.0 * t * w + 1.5 * t * t * w2
    v_from_r = t * t * (w2 @ w) - t * w2
    v_from_dv = identity - t * w
    v_constant = v_from_dv @ (t * frame.gravity)
    matrix = numpy.block([[identity + 0.5 * t * v_from_r, 0.5 * t * (identity + v_from_v)],
                          [v_from_r, v_from_v]])
    forcing = numpy.vstack([0.5 * t * v_from_dv, v_from_dv])
    constant = numpy.concatenate([0.5 * t * v_constant, v_constant])
    return matrix, forcing, constant


def affine_scan(matrix: ArrayLike, initial: ArrayLike, inputs: ArrayLike) -> Array:
    """
    Return ``x_1 .. x_M`` of ``x_k = A x_{k-1} + u_k`` for a constant matrix A.

    A doubling (Hillis-Steele) scan: after the pass with offset d, each entry holds the sum of
    ``A^j u_{k-j}`` over its last 2d inputs; ``log2(M)`` vectorized passes instead of M steps,
    and a rounding error that grows with the depth, not with M.

    :param matrix: A, (n, n).
    :param initial: x_0, (n,).
    :param inputs: u_1 .. u_M, (M, n).
    :returns: x_1 .. x_M, (M, n).
    """
    power = numpy.asarray(matrix, dtype=float)
    result = numpy.array(inputs, dtype=float)
    if len(result) == 0:
        return result
    result[0] += power @ numpy.asarray(initial, dtype=float)
    offset = 1
    while offset < len(result):
        result[offset:] += result[:-offset] @ power.T
        power = power @ power
        offset *= 2
    return result


class StrapdownPropagator:
    """Run one velocity / position algorithm over a stream of ticks fed block by block."""

    def __init__(self, algorithm: StrapdownAlgorithm, initial: NavigationStates,
                 frame: LocalFrame, dt_ns: int) -> None:
        """
        Start at tick 0.

        :param algorithm: the algorithm.
        :param initial: the true state at tick 0, each array with one row (or unbatched).
        :param frame: the reference frame's Earth rate and gravity.
        :param dt_ns: the tick h, ns, >= 1.
        """
        self.algorithm = algorithm
        self.dt_ns = require_int('dt_ns', dt_ns, 1, 10**12, 'ns')
        interval = ns_to_seconds(algorithm.samples * self.dt_ns)
        quaternion = _vector('initial.quaternions', numpy.reshape(initial.quaternions, -1),
                             (4,), 'a finite nonzero quaternion (w, x, y, z)')
        if not numpy.any(quaternion):
            raise ParameterError('initial.quaternions', quaternion.tolist(),
                                 'a finite nonzero quaternion (w, x, y, z)')
        velocity = _vector('initial.velocities', numpy.reshape(initial.velocities, -1), (3,),
                           'a finite velocity (3,), m/s')
        position = _vector('initial.positions', numpy.reshape(initial.positions, -1), (3,),
                           'a finite position (3,), m')
        self.frame = frame
        self.zeta = frame.earth_rate * interval
        self.matrix, self.forcing, self.constant = _translation_matrices(frame, interval)
        self.attitude = normalize(quaternion)
        # The attitude with the frame's turn left out: q_k = exp(-k zeta / 2) o body_product_k.
        self._body_product = self.attitude
        self.translation = numpy.concatenate([position, velocity])
        self.updates = 0
        self._previous = numpy.zeros((2, 3))
        self._pending = numpy.zeros((0, 2, 3))

    def feed(self, dtheta: ArrayLike, dv: ArrayLike) -> NavigationUpdates:
        """
        Consume the next ticks and return the updates they complete.

        :param dtheta: the exact angular increments of the ticks, in order, rad, (K, 3).
        :param dv: the exact velocity increments (integrated specific force) of the same
            ticks, body frame, m/s, (K, 3).
        """
        dtheta = _series('dtheta', dtheta)
        dv = _series('dv', dv, len(dtheta))
        data = numpy.concatenate([self._pending, numpy.stack([dtheta, dv], axis=1)])
        n = self.algorithm.samples
        count = len(data) // n
        self._pending = data[count * n:].copy()
        ticks = n * (self.updates + 1 + numpy.arange(count, dtype=numpy.int64))
        if count == 0:
            return NavigationUpdates(ticks, NavigationStates(
                numpy.zeros((0, 4)), numpy.zeros((0, 3)), numpy.zeros((0, 3))))
        window = data[:count * n].reshape(count, n, 2, 3)
        previous = numpy.concatenate([self._previous[None], window[:-1, -1]])
        self._previous = window[-1, -1].copy()
        phi, dv_sf = self.algorithm.compensate(window[:, :, 0], window[:, :, 1],
                                               previous[:, 0], previous[:, 1])
        body = normalize(multiply(self._body_product,
                                  cumulative_product(from_rotation_vector(phi))))
        index = self.updates + 1 + numpy.arange(count)
        attitudes = normalize(multiply(from_rotation_vector(-index[:, None] * self.zeta), body))
        starts = numpy.concatenate([self.attitude[None], attitudes[:-1]])
        dv_n = rotate(starts, dv_sf)
        if self.algorithm.rotation_terms:
            dv_n = dv_n - 0.5 * numpy.cross(self.zeta, dv_n)
        inputs = dv_n @ self.forcing.T + self.constant
        translation = affine_scan(self.matrix, self.translation, inputs)
        self._body_product = body[-1]
        self.attitude = attitudes[-1]
        self.translation = translation[-1]
        self.updates += count
        return NavigationUpdates(ticks, NavigationStates(attitudes, translation[:, 3:],
                                                         translation[:, :3]))


#: ``truth(ticks) -> NavigationStates``: the true state at the given ticks (int64, (M,)).
TruthSource = Callable[[NDArray[numpy.int64]], NavigationStates]


@dataclass(frozen=True)
class StrapdownResult:
    """
    The errors (estimate minus truth, in the frame) of one algorithm over a run.

    :param algorithm: the algorithm.
    :param update_interval: T = N h, s.
    :param updates: the number of updates.
    :param max_velocity_error: the largest ``|error|`` per axis, m/s, (3,).
    :param final_velocity_error: after the last update, m/s, (3,).
    :param velocity_drift: least-squares slope of the velocity error, m/s^2, (3,).
    :param max_position_error: the largest ``|error|`` per axis, m, (3,).
    :param final_position_error: after the last update, m, (3,).
    :param position_drift: least-squares slope of the position error, m/s, (3,).
    :param max_attitude_angle: the largest attitude error angle, rad.
    :param final_attitude_error: body-frame rotation vector of conj(truth) o estimate, rad.
    """

    algorithm: StrapdownAlgorithm
    update_interval: float
    updates: int
    max_velocity_error: Array
    final_velocity_error: Array
    velocity_drift: Array
    max_position_error: Array
    final_position_error: Array
    position_drift: Array
    max_attitude_angle: float
    final_attitude_error: Array


class _Tracker:
    """Accumulate one algorithm's error statistics as its updates arrive."""

    def __init__(self, algorithm: StrapdownAlgorithm, dt_ns: int) -> None:
        self.algorithm = algorithm
        self.dt_ns = dt_ns
        self.fit = LinearFit(6)
        self.max_error = numpy.zeros(6)
        self.final_error = numpy.full(6, numpy.nan)
        self.max_angle = 0.0
        self.final_attitude = numpy.full(3, numpy.nan)
        self.updates = 0

    def add(self, updates: NavigationUpdates, truth: NavigationStates) -> None:
        count = len(updates.ticks)
        if count == 0:
            return
        true_q = _series_of('truth quaternions', truth.quaternions, count, 4)
        true_v = _series_of('truth velocities', truth.velocities, count, 3)
        true_r = _series_of('truth positions', truth.positions, count, 3)
        error = numpy.column_stack([updates.states.velocities - true_v,
                                    updates.states.positions - true_r])
        attitude = attitude_error(true_q, updates.states.quaternions)
        self.fit.add(ns_to_seconds(updates.ticks * self.dt_ns), error)
        self.max_error = numpy.maximum(self.max_error, numpy.max(numpy.abs(error), axis=0))
        self.final_error = error[-1]
        self.max_angle = max(self.max_angle, float(numpy.max(numpy.linalg.norm(attitude,
                                                                               axis=1))))
        self.final_attitude = attitude[-1]
        self.updates += count

    def result(self) -> StrapdownResult:
        slopes = self.fit.slopes()
        return StrapdownResult(
            algorithm=self.algorithm,
            update_interval=ns_to_seconds(self.algorithm.samples * self.dt_ns),
            updates=self.updates, max_velocity_error=self.max_error[:3],
            final_velocity_error=self.final_error[:3], velocity_drift=slopes[:3],
            max_position_error=self.max_error[3:], final_position_error=self.final_error[3:],
            position_drift=slopes[3:], max_attitude_angle=self.max_angle,
            final_attitude_error=self.final_attitude)


def _series_of(name: str, value: ArrayLike, count: int, width: int) -> Array:
    """Return a truth array as finite (count, width) floats, or raise ParameterError."""
    array = numpy.asarray(value, dtype=float)
    if array.shape != (count, width) or not numpy.all(numpy.isfinite(array)):
        raise ParameterError(name, f'an array of shape {array.shape}',
                             f'a finite array of shape ({count}, {width}), one row per update')
    return array


def evaluate_strapdown(algorithms: Iterable[StrapdownAlgorithm], initial: NavigationStates,
                       frame: LocalFrame, dt_ns: int,
                       blocks: Iterable[Tuple[ArrayLike, ArrayLike]],
                       truth: TruthSource) -> List[StrapdownResult]:
    """
    Run every algorithm from the true state at tick 0 over a stream of ticks; return errors.

    :param algorithms: the algorithms.
    :param initial: the true state at tick 0.
    :param frame: the reference frame's Earth rate and gravity.
    :param dt_ns: the tick h, ns.
    :param blocks: ``(dtheta, dv)`` of consecutive ticks from tick 1 on, each (K, 3): the exact
        increments, block by block, so memory stays bounded however long the run.
    :param truth: the true state at the update ends, see :data:`TruthSource`.
    """
    propagators = [StrapdownPropagator(a, initial, frame, dt_ns) for a in algorithms]
    trackers = [_Tracker(p.algorithm, p.dt_ns) for p in propagators]
    for dtheta, dv in blocks:
        dtheta, dv = _series('dtheta', dtheta), _series('dv', dv)
        for propagator, tracker in zip(propagators, trackers):
            updates = propagator.feed(dtheta, dv)
            if len(updates.ticks):
                tracker.add(updates, truth(updates.ticks))
    return [tracker.result() for tracker in trackers]
