"""
White noise through a sensor's front end, exact: the analog filter's state discretised.

The sensing element's white noise (density N, the autocorrelation ``N**2 delta(t)`` of the
no-front-end noise, whose tick mean has the variance ``N**2 / dt``) enters the analog filter;
its output goes through the digital filter at the internal rate, then the output type
(docs/front_end.md §12). The analog filters are rational: each axis is a state space ``(A, B,
C)`` (:func:`analog_state_space`), augmented with the integral of its output over one step
``s`` (the internal period, or the tick without a digital filter). Over a step the state and
that integral move by ``Phi`` and a normal noise of covariance ``Qd``, both exact (Van Loan:
``expm`` of one block matrix, :func:`step_discretisation`). Every step's normals are the
counter-based draws of the stream ``(seed, band_limited_noise of the sensor, step)``, so any
block partition gives the same bits; the process starts stationary (its initial state and the
digital filter's past samples drawn from their own stream), so the output is stationary from
tick 1. :func:`output_autocovariance` gives the exact autocovariance of the output sequence and
:func:`band_limited_allan_variance` its Allan variance, independent of the simulation.
"""

from dataclasses import dataclass
import math
from typing import Any, List, Optional, Tuple

import numpy
from numpy.typing import NDArray
from scipy.linalg import expm, solve_discrete_lyapunov
from scipy.signal import lfilter

from .draws import stream_number, tick_normals
from .error_terms import Vector
from .front_end import ButterworthLowPass
from .front_end_output import FrontEnd
from .stage_protocol import ErrorBlock, SensorSignal
from ..algebra.timebase import NS_PER_S

Array = NDArray[numpy.float64]
#: The stream index of the steps, and of the start (the initial state and the digital
#: filter's past samples), within the term's streams.
STEPS_INDEX, START_INDEX = 0, 1
#: The autocovariance is summed until ``Phi**k`` falls below this (relative): rounding.
DECAYED = 1e-20
#: A Butterworth pole with an imaginary part below this (relative) is the real one.
REAL_POLE = 1e-9


def _series(first: Tuple[Array, Array, Array],
            second: Tuple[Array, Array, Array]) -> Tuple[Array, Array, Array]:
    # The second system driven by the first's output.
    a1, b1, c1 = first
    a2, b2, c2 = second
    n1, n2 = len(a1), len(a2)
    a = numpy.block([[a1, numpy.zeros((n1, n2))], [b2 @ c1, a2]])
    return a, numpy.vstack([b1, numpy.zeros((n2, 1))]), numpy.hstack([numpy.zeros((1, n1)), c2])


def _first_order(wc: float) -> Tuple[Array, Array, Array]:
    return numpy.array([[-wc]]), numpy.array([[wc]]), numpy.array([[1.0]])


def _second_order(wn: float, damping: float) -> Tuple[Array, Array, Array]:
    # States y and y' / wn: every entry of the order of wn.
    return (wn * numpy.array([[0.0, 1.0], [-1.0, -2.0 * damping]]),
            numpy.array([[0.0], [wn]]), numpy.array([[1.0, 0.0]]))


def analog_state_space(front_end: FrontEnd, axis: int) -> Tuple[Array, Array, Array]:
    """
    Return ``(A, B, C)`` of one axis' analog filter, ``H(s) = C (s I - A)^-1 B``; n = 0: none.

    The Butterworth filter is its sections in series: each conjugate pair of poles a second
    order of natural frequency ``wc`` and damping ``-Re(p) / wc``, the real pole a first order.

    :param front_end: the sensor's front end.
    :param axis: 0, 1, 2 for x, y, z.
    """
    if front_end.analog == 'none':
        return numpy.zeros((0, 0)), numpy.zeros((0, 1)), numpy.zeros((1, 0))
    bandwidth = front_end.bandwidth_hz[axis]
    wc = 2.0 * math.pi * bandwidth
    if front_end.analog == 'first_order':
        return _first_order(wc)
    if front_end.analog == 'second_order':
        return _second_order(wc, front_end.damping)
    sections = []
    for pole in ButterworthLowPass(bandwidth, front_end.order).poles():
        if abs(pole.imag) <= REAL_POLE * wc:
            sections.append(_first_order(wc))
        elif pole.imag > 0.0:
            sections.append(_second_order(wc, -pole.real / wc))
    system = sections[0]
    for section in sections[1:]:
        system = _series(system, section)
    return system


def digital_taps(front_end: FrontEnd, decimation: int) -> Array:
    """
    Return the digital filter's taps at the internal rate (``[1]`` without one).

    The CIC is the boxcar of ``decimation`` taps ``1 / decimation``, convolved ``cic_order``
    times with itself.

    :param front_end: the sensor's front end.
    :param decimation: the internal periods per tick, M.
    """
    if front_end.digital == 'fir':
        return numpy.array(front_end.fir_coefficients)
    if front_end.digital == 'none':
        return numpy.ones(1)
    boxcar = numpy.full(decimation, 1.0 / decimation)
    taps = boxcar
    for _ in range(front_end.cic_order - 1):
        taps = numpy.convolve(taps, boxcar)
    return taps


def has_filter(front_end: Optional[FrontEnd]) -> bool:
    """
    Return True if a front end filters at all (an analog or a digital filter).

    :param front_end: the sensor's front end, or None.
    """
    return front_end is not None and (front_end.analog != 'none'
                                      or front_end.digital != 'none')


@dataclass(frozen=True)
class StepDiscretisation:
    """
    The exact step of one axis: the state ``x`` and the integral ``z`` of its output.

    ``x_j = Phi x_{j-1} + e_x``, ``z_j = Gamma x_{j-1} + e_z``, ``(e_x, e_z) ~ N(0, Qd)``.

    :param transition: Phi, (n, n).
    :param integral: Gamma, (1, n).
    :param covariance: Qd, (n + 1, n + 1): x first, z last.
    :param output: C, (1, n).
    :param stationary: P, the state's stationary covariance, ``P = Phi P Phi^T + Qd_xx``.
    :param step: s, the step, s.
    """

    transition: Array
    integral: Array
    covariance: Array
    output: Array
    stationary: Array
    step: float


def step_discretisation(system: Tuple[Array, Array, Array], density: float,
                        step: float) -> StepDiscretisation:
    """
    Return the exact discretisation over ``step`` of a state space driven by white noise.

    Van Loan: with ``F = [[A, 0], [C, 0]]`` (the state and its output's integral), ``G = [B;
    0]`` and ``M = [[-F, G N**2 G^T], [0, F^T]] s``, ``expm(M) = [[., Phi^-1 Qd], [0,
    Phi^T]]``.

    :param system: ``(A, B, C)``.
    :param density: N, the white noise's density.
    :param step: s, seconds.
    """
    a, b, c = system
    n = len(a)
    f = numpy.zeros((n + 1, n + 1))
    f[:n, :n], f[n, :n] = a, c[0]
    g = numpy.zeros((n + 1, 1))
    g[:n] = b
    if n == 0:
        g[0, 0] = 1.0  # no filter: z integrates the noise itself
    d = n + 1
    block = numpy.zeros((2 * d, 2 * d))
    block[:d, :d], block[:d, d:], block[d:, d:] = -f, density * density * (g @ g.T), f.T
    exponential = expm(block * step)
    phi = exponential[d:, d:].T
    covariance = phi @ exponential[:d, d:]
    covariance = (covariance + covariance.T) / 2.0
    transition = phi[:n, :n]
    stationary = (solve_discrete_lyapunov(transition, covariance[:n, :n]) if n
                  else numpy.zeros((0, 0)))
    return StepDiscretisation(transition, phi[n:, :n], covariance, c,
                              (stationary + stationary.T) / 2.0, step)


def _root(covariance: Array) -> Array:
    # A square root S S^T = Q that holds for a numerically singular Q (a narrow filter).
    values, vectors = numpy.linalg.eigh(covariance)
    return vectors * numpy.sqrt(numpy.clip(values, 0.0, None))


@dataclass(frozen=True)
class NoisePath:
    """
    One sensor's band-limited noise: each axis' discretisation, the taps and the output.

    :param axes: the three axes' steps.
    :param taps: the digital filter's taps at the internal rate.
    :param decimation: internal steps per tick, M.
    :param sampled: the output is the value at the tick's end (else its mean over the tick).
    :param dt: the tick, s.
    :param roots: per axis, the square root of the covariance of the step's drawn noise.
    """

    axes: Tuple[StepDiscretisation, ...]
    taps: Array
    decimation: int
    sampled: bool
    dt: float
    roots: Tuple[Array, ...] = ()

    @classmethod
    def of(cls, front_end: FrontEnd, density: Vector, dt_ns: int) -> 'NoisePath':
        """
        Return the noise path of a front end at a tick length.

        :param front_end: the sensor's front end.
        :param density: N per axis.
        :param dt_ns: the tick, ns.
        """
        decimation = front_end.decimation(dt_ns)
        step = dt_ns / decimation / NS_PER_S
        axes = tuple(step_discretisation(analog_state_space(front_end, axis), density[axis],
                                         step) for axis in range(3))
        sampled = front_end.output == 'sampled'
        point = sampled and front_end.analog != 'none'
        # Sampled: the state's noise alone; else with the step's integral (x first, z last).
        roots = tuple(_root(a.covariance[:-1, :-1] if point else a.covariance) for a in axes)
        return cls(axes, digital_taps(front_end, decimation), decimation, sampled,
                   dt_ns / NS_PER_S, roots)

    @property
    def order(self) -> int:
        """Return n, the analog state's dimension."""
        return len(self.axes[0].transition)

    @property
    def point_samples(self) -> bool:
        """Return True if each internal sample is the state's output at its instant."""
        return self.sampled and self.order > 0

    @property
    def draws(self) -> int:
        """Return the normals each axis draws per step: n, plus 1 for the step's integral."""
        return self.order + (0 if self.point_samples else 1)


def _steps(path: NoisePath, state: Array, normals: Array) -> Tuple[Array, Array]:
    """
    Return the internal samples of consecutive steps, (K, 3), and the state after the last.

    :param path: the noise path.
    :param state: the analog state before the first step, (3, n).
    :param normals: the steps' standard normals, (K, 3, draws).
    """
    n, point = path.order, path.point_samples
    count = len(normals)
    noise = numpy.zeros((count, 3, path.draws))
    for axis, root in enumerate(path.roots):
        for i in range(path.draws):  # elementwise, so each step's bits do not depend on K
            for k in range(path.draws):
                noise[:, axis, i] += root[i, k] * normals[:, axis, k]
    before = numpy.empty((count, 3, n))  # x_{j-1}
    after = numpy.empty((count, 3, n))  # x_j
    x = state.copy()
    if n == 1 and count:
        phi = numpy.array([step.transition[0, 0] for step in path.axes])
        for axis in range(3):
            after[:, axis, 0] = lfilter([1.0], [1.0, -phi[axis]], noise[:, axis, 0],
                                        zi=[phi[axis] * x[axis, 0]])[0]
        before[0] = x
        before[1:] = after[:-1]
    elif n:
        phi = numpy.array([step.transition for step in path.axes])
        for j in range(count):
            before[j] = x
            x = numpy.einsum('aij,aj->ai', phi, x) + noise[j, :, :n]
            after[j] = x
    samples = numpy.empty((count, 3))
    for axis, step in enumerate(path.axes):
        if point:
            samples[:, axis] = _point_output(step, after[:, axis, :])
        else:
            total = noise[:, axis, n].copy()
            for i in range(n):
                total += step.integral[0, i] * before[:, axis, i]
            samples[:, axis] = total / step.step
    return samples, (after[-1] if count else state)


def _point_output(step: StepDiscretisation, states: Array) -> Array:
    total = numpy.zeros(len(states))
    for i in range(states.shape[1]):  # elementwise, as in _steps
        total += step.output[0, i] * states[:, i]
    return total


@dataclass(frozen=True)
class NoiseState:
    """
    What the band-limited noise carries from block to block.

    :param analog: the analog state after the last step, (3, n).
    :param digital: the digital filter's input, the last ``taps - 1`` internal samples,
        oldest first, (taps - 1, 3).
    """

    analog: Array
    digital: Array


class BandLimitedNoiseStage:
    """
    The white noise of density N through the sensor's front end (docs/front_end.md §12).

    Adds the output (the value at each tick's end, or its mean over the tick) times the tick
    to the measurement, not to the bias truth, as the white noise without a front end.
    """

    name = 'white_noise'

    def __init__(self, sensor: str, seed: int, density: Vector, front_end: FrontEnd,
                 dt_ns: int) -> None:
        """
        Discretise the front end's filters.

        :param sensor: ``'gyro'`` or ``'accel'``.
        :param seed: the seed.
        :param density: N per axis.
        :param front_end: the sensor's front end (with a filter: :func:`has_filter`).
        :param dt_ns: the tick, ns.
        """
        self.sensor = sensor
        self.seed = seed
        self.path = NoisePath.of(front_end, density, dt_ns)
        self.streams = (stream_number(sensor, 'band_limited_noise', STEPS_INDEX),
                        stream_number(sensor, 'band_limited_noise', START_INDEX))

    def initial_state(self) -> NoiseState:
        """
        Return the stationary start: the analog state and the digital filter's past samples.

        The state ``L - 1`` steps before tick 0's end (``L`` taps) is drawn from its
        stationary law (word set 0 of the start stream), then runs those steps (word sets 1
        ...), whose samples fill the digital filter: all jointly stationary.
        """
        path = self.path
        n, past = path.order, len(path.taps) - 1
        start = tick_normals(self.seed, self.streams[1], 0, 1, 3 * max(n, 1))[0]
        state = numpy.zeros((3, n))
        for axis, step in enumerate(path.axes):
            state[axis] = _root(step.stationary) @ start[axis * max(n, 1):][:n]
        digital = numpy.zeros((0, 3))
        if past:
            normals = tick_normals(self.seed, self.streams[1], 1, past, 3 * path.draws)
            digital, state = _steps(path, state, normals.reshape(past, 3, path.draws))
        return NoiseState(state, digital)

    def apply(self, block: ErrorBlock, state: NoiseState) -> Tuple[ErrorBlock, NoiseState]:
        """
        Return the block with the noise added to its sensor, and the state after its ticks.

        :param block: the ticks.
        :param state: the state after the previous block.
        """
        signal: Optional[SensorSignal] = block.signal(self.sensor)
        if signal is None:
            return block, state
        path = self.path
        m = path.decimation
        count = block.count * m
        normals = tick_normals(self.seed, self.streams[0], (block.first - 1) * m + 1, count,
                               3 * path.draws).reshape(count, 3, path.draws)
        samples, analog = _steps(path, state.analog, normals)
        digital = state.digital
        if len(path.taps) > 1:
            samples, digital = _fir(path.taps, digital, samples)
        ticks = samples.reshape(block.count, m, 3)
        values = ticks[:, -1, :] if path.sampled else _mean(ticks)
        return (block.with_signal(self.sensor, signal.plus(values * path.dt)),
                NoiseState(analog, digital))


def _fir(taps: Array, past: Array, samples: Array) -> Tuple[Array, Array]:
    # y_j = sum_k h_k u_(j-k), summed over k in order for every j (lfilter's FIR path adds
    # its carried state after a convolution: its bits depend on the blocks).
    spread = len(taps) - 1
    extended = numpy.concatenate([past, samples])
    count = len(samples)
    total = taps[0] * extended[spread:]
    for k in range(1, spread + 1):
        total += taps[k] * extended[spread - k:spread - k + count]
    return total, extended[len(extended) - spread:]


def _mean(ticks: Array) -> Array:
    # The tick's mean of its M internal samples, summed in order (bits independent of K).
    total = ticks[:, 0, :].copy()
    for i in range(1, ticks.shape[1]):
        total += ticks[:, i, :]
    return total / ticks.shape[1]


def _internal_autocovariance(step: StepDiscretisation, point: bool, lags: int) -> Array:
    # r(l), l = 0 .. up to lags - 1, of one axis' internal samples, cut where Phi**l has
    # decayed to rounding (beyond, r is zero).
    n = len(step.transition)
    p, phi = step.stationary, step.transition
    if n == 0:
        return numpy.array([step.covariance[0, 0] / step.step**2])
    radius = float(numpy.max(numpy.abs(numpy.linalg.eigvals(phi))))
    reach = lags if radius >= 1.0 or radius == 0.0 else min(
        lags, 2 * int(math.log(DECAYED) / math.log(radius)) + 2 * n + 3)
    r = numpy.zeros(max(reach, 2))
    if point:
        head, scale = step.output, 1.0
        r[0] = (head @ p @ head.T)[0, 0]
        vector = p @ head.T  # Phi^l P C^T at l = 0
    else:
        head, scale, q = step.integral, 1.0 / step.step**2, step.covariance
        r[0] = ((head @ p @ head.T)[0, 0] + q[n, n]) * scale
        vector = phi @ p @ head.T + q[:n, n:]  # Cov(x_j, z_j)
        r[1] = (head @ vector)[0, 0] * scale
    for lag in range(1 if point else 2, len(r)):
        vector = phi @ vector
        r[lag] = scale * (head @ vector)[0, 0]
    return r[:max(reach, 1)]


def output_autocovariance(path: NoisePath, lags: int) -> Array:
    """
    Return the exact autocovariance ``R(k)`` of the output's noise, k = 0 .. lags - 1, (K, 3).

    Internal samples ``u_j``: ``r(l) = C Phi^l P C^T`` (sampled), ``Gamma Phi^(l-1) (Phi P
    Gamma^T + Qd_xz) / s**2`` for l >= 1 and ``(Gamma P Gamma^T + Qd_zz) / s**2`` at 0 (the
    step's mean); the digital taps ``h``: ``r_v(l) = sum_k c_k r(l - k)``, ``c`` the taps'
    autocorrelation; the tick: ``R(k) = r_v(k M)`` (sampled) or ``sum_l (M - |l|) r_v(k M +
    l) / M**2`` (the mean of M samples).

    :param path: the noise path.
    :param lags: the number of lags, K.
    """
    m, taps = path.decimation, path.taps
    spread = len(taps) - 1
    correlation = numpy.correlate(taps, taps, 'full')  # c_k, k = -spread .. spread
    weights = (m - numpy.abs(numpy.arange(-(m - 1), m))) / (m * m)
    result = numpy.zeros((lags, 3))
    for axis, step in enumerate(path.axes):
        r = _internal_autocovariance(step, path.point_samples, lags * m + m + spread)
        r = numpy.concatenate([r, numpy.zeros(spread + m)])  # zero beyond its reach
        filtered = _centred(r, correlation)  # r_v(l), l >= 0
        if not path.sampled:
            filtered = _centred(filtered, weights)
        values = filtered[::m][:lags]
        result[:len(values), axis] = values
    return result


def _centred(one_sided: Array, kernel: Array) -> Array:
    # The even sequence one_sided(|l|) convolved with a symmetric kernel, at l >= 0.
    two_sided = numpy.concatenate([one_sided[:0:-1], one_sided])
    return numpy.convolve(two_sided, kernel, 'same')[len(one_sided) - 1:]


def allan_of_autocovariance(autocovariance: Array, factors: NDArray[numpy.int64]) -> Array:
    """
    Return the Allan variance of cluster averages of ``m`` samples of autocovariance R.

    ``AVAR(m) = [m R(0) + 2 sum_{k=1}^{m-1} (m - k) R(k) - sum_{|k|<m} (m - |k|) R(m + k)] /
    m**2``: the variance of one average less the covariance of two adjacent ones.

    :param autocovariance: R(k), k = 0 .. K - 1 (zero beyond), (K, 3); K >= 2 max(m).
    :param factors: the averaging factors m >= 1.
    """
    r = autocovariance
    k = numpy.arange(len(r))[:, None]
    s0 = numpy.cumsum(numpy.vstack([numpy.zeros((1, 3)), r[1:]]), axis=0)  # sum_{1..K} R
    s1 = numpy.cumsum(k * numpy.vstack([numpy.zeros((1, 3)), r[1:]]), axis=0)
    result = numpy.empty((len(factors), 3))
    for row, m in enumerate(int(f) for f in factors):
        own = m * r[0] + 2.0 * (m * s0[m - 1] - s1[m - 1])
        cross = s1[m] + 2.0 * m * (s0[2 * m - 1] - s0[m]) - (s1[2 * m - 1] - s1[m])
        result[row] = (own - cross) / (m * m)
    return result


def band_limited_allan_variance(front_end: FrontEnd, density: Vector, dt_ns: int,
                                factors: Any) -> Array:
    """
    Return the exact Allan variance of the white noise through a front end, per axis.

    At ``tau = m dt``, from :func:`output_autocovariance` by :func:`allan_of_autocovariance`;
    at long tau it tends to ``N**2 / tau`` times the squared DC gain (1 but for a FIR).

    :param front_end: the sensor's front end.
    :param density: N per axis.
    :param dt_ns: the tick, ns.
    :param factors: the averaging factors m (integers >= 1).
    """
    factors = numpy.asarray(factors, dtype=numpy.int64)
    path = NoisePath.of(front_end, density, dt_ns)
    return allan_of_autocovariance(output_autocovariance(path, 2 * int(numpy.max(factors))),
                                   factors)


def noise_variance(front_end: FrontEnd, density: Vector, dt_ns: int) -> Tuple[float, ...]:
    """
    Return the variance per axis of the output's noise, R(0): the published covariance.

    :param front_end: the sensor's front end.
    :param density: N per axis.
    :param dt_ns: the tick, ns.
    """
    path = NoisePath.of(front_end, density, dt_ns)
    return tuple(float(v) for v in output_autocovariance(path, 1)[0])


__all__: List[str] = ['analog_state_space', 'band_limited_allan_variance',
                      'BandLimitedNoiseStage', 'digital_taps', 'has_filter', 'NoisePath',
                      'noise_variance', 'output_autocovariance', 'step_discretisation']
