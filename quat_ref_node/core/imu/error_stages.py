"""
The stages of the IMU error pipeline, behind one protocol and a registry of names.

A stage maps an :class:`ErrorBlock` (consecutive ticks of every sensor) and its own carried
state to a new block and state. Deterministic stages (scale factor and misalignment,
g-sensitivity, the magnetometer's soft iron, fixed bias and hard iron, ramp) come first, then
the random ones (Gauss-Markov processes, the bias instability, rate random walk, white noise),
then saturation and quantization. Every random term is the exact integral of its
continuous-time process over the tick, drawn from its own counter-based stream
(:mod:`.sensor_errors_random`); recursions run sequentially (:func:`scipy.signal.lfilter` with
carried state) and every sum is elementwise in a fixed order, so a tick's values do not depend
on how ticks are grouped into blocks.
"""

from dataclasses import dataclass, replace
import math
from typing import Any, Callable, Dict, Optional, Protocol, Sequence, Tuple, Union

import numpy
from numpy.typing import NDArray
from scipy.signal import lfilter

from .draws import normals, stream_number, tick_normals
from .error_terms import IDENTITY, Matrix, SensorTerms, Vector, ZERO_MATRIX
from .sensor_specs import MagSpec, SensorSpec
from ..errors import ParameterError

Array = NDArray[numpy.float64]

#: Sub-LSB bits of the delta quantizer's integer accumulator: each tick's input is rounded to
#: 2**-40 LSB before it is accumulated exactly.
SUB_LSB_BITS = 40
#: Ticks accumulated per integer cumulative sum: (2**20 + 1) 2**40 stays below 2**63.
QUANTIZER_CHUNK = 2**20
#: Largest |increment| / quantum a delta quantizer accepts per tick (float64 integers).
MAX_COUNTS_PER_TICK = 2.0**52
#: Below this x = dt / tau the integrated Gauss-Markov variance uses its series (the closed
#: form cancels); the series' terms fall as (2x)**k / k!.
SERIES_BELOW = 0.5
SERIES_TERMS = range(3, 30)


@dataclass(frozen=True)
class SensorSignal:
    """
    One sensor's values over a block, all (N, 3), in tick integrals (rad or m/s).

    :param true: the exact tick integrals u (angle or velocity increments).
    :param measured: the sensed increments y so far.
    :param bias: the tick integral of the bias injected so far.
    :param bias_at_end: the bias injected so far at each tick's end (rad/s or m/s^2).
    :param saturated: per axis, whether the range clamped the tick.
    """

    true: Array
    measured: Array
    bias: Array
    bias_at_end: Array
    saturated: NDArray[numpy.bool_]

    @classmethod
    def exact(cls, true: Array) -> 'SensorSignal':
        """
        Return the signal of an ideal sensor: measured is the truth (the same array).

        :param true: the exact tick integrals.
        """
        zeros = numpy.zeros_like(true)
        return cls(true=true, measured=true, bias=zeros, bias_at_end=zeros,
                   saturated=numpy.zeros(true.shape, dtype=bool))

    def plus(self, term: Array, bias: bool = False,
             bias_at_end: Optional[Array] = None) -> 'SensorSignal':
        """
        Return the signal with ``term`` added to the measurement (and to the bias truth).

        :param term: the tick integral to add, (N, 3) or (3,).
        :param bias: whether the term is part of the bias truth.
        :param bias_at_end: the term's bias at each tick's end, or None.
        """
        changes = {'measured': self.measured + term}
        if bias:
            changes['bias'] = self.bias + term
        if bias_at_end is not None:
            changes['bias_at_end'] = self.bias_at_end + bias_at_end
        return replace(self, **changes)


@dataclass(frozen=True)
class ErrorBlock:
    """
    Ticks ``first ... first + count - 1`` of every sensor as they pass through the stages.

    :param first: the first tick index.
    :param gyro: the gyro's signal (angle increments).
    :param accel: the accelerometer's signal (velocity increments), or None when the block has
        no specific force.
    :param mag: the magnetometer's signal (tick integrals of the field, T s), or None when the
        block comes without a field.
    """

    first: int
    gyro: SensorSignal
    accel: Optional[SensorSignal]
    mag: Optional[SensorSignal] = None

    @property
    def count(self) -> int:
        """Return the number of ticks."""
        return len(self.gyro.true)

    def signal(self, sensor: str) -> Optional[SensorSignal]:
        """
        Return one sensor's signal.

        :param sensor: ``'gyro'``, ``'accel'`` or ``'mag'``.
        """
        return getattr(self, sensor)

    def with_signal(self, sensor: str, signal: SensorSignal) -> 'ErrorBlock':
        """
        Return the block with one sensor's signal replaced.

        :param sensor: ``'gyro'``, ``'accel'`` or ``'mag'``.
        :param signal: the new signal.
        """
        return replace(self, **{sensor: signal})


@dataclass(frozen=True)
class RealisedSensor:
    """
    The constants one seed draws for one sensor (published, so errors regenerate offline).

    :param scale_factor: s = scale_factor + scale_factor_sigma z.
    :param misalignment: M = misalignment + misalignment_sigma Z (zero diagonal), rad.
    :param transfer: T = I + diag(s) + M (rounded; the model applies u + s u + M u).
    :param g_sensitivity: G (gyro; zero for the accelerometer).
    :param turn_on_bias: the drawn turn-on bias, turn_on_bias_sigma z (added to ``bias``).
    :param markov_initial: beta_0 of each Gauss-Markov process, drawn stationary.
    :param bias_instability_initial: beta_0 of each bias-instability process.
    """

    scale_factor: Vector
    misalignment: Matrix
    transfer: Matrix
    g_sensitivity: Matrix
    turn_on_bias: Vector
    markov_initial: Tuple[Vector, ...]
    bias_instability_initial: Tuple[Vector, ...]


@dataclass(frozen=True)
class RealisedMag:
    """
    The constants one seed draws for the magnetometer (published with the description).

    :param soft_iron: S = soft_iron + soft_iron_sigma Z (elementwise, row by row).
    :param hard_iron_turn_on: the drawn turn-on offset, hard_iron_sigma z (added to
        ``hard_iron``), T.
    :param markov_initial: beta_0 of each Gauss-Markov drift, drawn stationary.
    :param bias_instability_initial: beta_0 of each bias-instability process.
    """

    soft_iron: Matrix
    hard_iron_turn_on: Vector
    markov_initial: Tuple[Vector, ...]
    bias_instability_initial: Tuple[Vector, ...]


#: The constants of one sensor: an inertial sensor's or the magnetometer's.
Realised = Union[RealisedSensor, RealisedMag]


def _calibration_normals(seed: int, sensor: str, term: str, count: int) -> Array:
    return normals(seed, stream_number(sensor, term), 0, count)


def _initial_state(seed: int, sensor: str, term: str, index: int, sigma: Vector) -> Vector:
    z = tick_normals(seed, stream_number(sensor, term, index), 0, 1, 6)[0, :3]
    return tuple(float(s * value) for s, value in zip(sigma, z))


_OFF_DIAGONAL_ELEMENTS = ((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1))


def _drawn_matrix(seed: int, sensor: str, term: str, mean: Matrix, sigma: Matrix) -> Matrix:
    z = _calibration_normals(seed, sensor, term, 9).reshape(3, 3)
    return tuple(tuple(float(m + s * value) for m, s, value in zip(mean[i], sigma[i], z[i]))
                 for i in range(3))


def _initial_states(spec: SensorTerms, seed: int) -> Dict[str, Tuple[Vector, ...]]:
    sensor = spec.sensor
    return {'markov_initial': tuple(_initial_state(seed, sensor, 'markov', j, process.sigma)
                                    for j, process in enumerate(spec.markov)),
            'bias_instability_initial': tuple(
                _initial_state(seed, sensor, 'bias_instability', k, process.sigma)
                for k, process in enumerate(spec.flicker_processes()))}


def realise(spec: SensorTerms, seed: int) -> Realised:
    """
    Return the constants that ``seed`` draws for a sensor (each from its own stream).

    :param spec: the sensor's terms (``spec.sensor`` names the sensor).
    :param seed: the seed.
    """
    sensor = spec.sensor
    if isinstance(spec, MagSpec):
        z = _calibration_normals(seed, sensor, 'hard_iron', 3)
        return RealisedMag(
            soft_iron=_drawn_matrix(seed, sensor, 'soft_iron', spec.soft_iron,
                                    spec.soft_iron_sigma),
            hard_iron_turn_on=tuple(float(sigma * value)
                                    for sigma, value in zip(spec.hard_iron_sigma, z)),
            **_initial_states(spec, seed))
    z = _calibration_normals(seed, sensor, 'scale_factor', 3)
    scale = tuple(float(s + sigma * value)
                  for s, sigma, value in zip(spec.scale_factor, spec.scale_factor_sigma, z))
    z = _calibration_normals(seed, sensor, 'misalignment', len(_OFF_DIAGONAL_ELEMENTS))
    misalignment = [list(row) for row in spec.misalignment]
    for (i, j), value in zip(_OFF_DIAGONAL_ELEMENTS, z):
        misalignment[i][j] = float(misalignment[i][j] + spec.misalignment_sigma[i][j] * value)
    transfer = tuple(tuple((1.0 + scale[i] if i == j else 0.0) + misalignment[i][j]
                           for j in range(3)) for i in range(3))
    g_sensitivity = ZERO_MATRIX
    if sensor == 'gyro':
        g_sensitivity = _drawn_matrix(seed, sensor, 'g_sensitivity', spec.g_sensitivity,
                                      spec.g_sensitivity_sigma)
    z = _calibration_normals(seed, sensor, 'turn_on_bias', 3)
    turn_on = tuple(float(sigma * value) for sigma, value in zip(spec.turn_on_bias_sigma, z))
    return RealisedSensor(
        scale_factor=scale, misalignment=tuple(tuple(row) for row in misalignment),
        transfer=transfer, g_sensitivity=g_sensitivity, turn_on_bias=turn_on,
        **_initial_states(spec, seed))


@dataclass(frozen=True)
class StageContext:
    """
    What a stage factory may use to build one sensor's stage.

    :param sensor: ``'gyro'``, ``'accel'`` or ``'mag'``.
    :param spec: the sensor's terms (a :class:`SensorSpec` or a :class:`MagSpec`).
    :param realised: the constants drawn for it.
    :param seed: the seed of every draw.
    :param dt: the tick length, s (``Timebase.dt``).
    """

    sensor: str
    spec: SensorTerms
    realised: Realised
    seed: int
    dt: float


class ErrorStage(Protocol):
    """One step of the pipeline for one sensor."""

    #: The registry name of the stage.
    name: str
    #: The sensor it acts on.
    sensor: str

    def initial_state(self) -> Any:
        """Return the state before tick 1 (None for a stateless stage)."""

    def apply(self, block: ErrorBlock, state: Any) -> Tuple[ErrorBlock, Any]:
        """
        Return the block with this stage's effect and the state after its last tick.

        :param block: consecutive ticks, continuing those of the previous call.
        :param state: the state returned by the previous call (or :meth:`initial_state`).
        """


#: Builds a sensor's stage from its context, or returns None when its terms are off.
StageFactory = Callable[[StageContext], Optional[ErrorStage]]


class _Stateless:
    """Base of the stages that carry no state between blocks."""

    name = ''

    def __init__(self, sensor: str) -> None:
        """
        Attach the stage to a sensor.

        :param sensor: ``'gyro'``, ``'accel'`` or ``'mag'``.
        """
        self.sensor = sensor

    def initial_state(self) -> None:
        """Return None: nothing is carried."""
        return None

    def apply(self, block: ErrorBlock, state: None) -> Tuple[ErrorBlock, None]:
        """
        Return the block with the stage's effect on its sensor (unchanged if it is absent).

        :param block: the ticks.
        :param state: None.
        """
        signal = block.signal(self.sensor)
        if signal is None:
            return block, None
        return block.with_signal(self.sensor, self.transform(block, signal)), None

    def transform(self, block: ErrorBlock, signal: SensorSignal) -> SensorSignal:
        """
        Return the sensor's new signal.

        :param block: the ticks (for other sensors' values and tick indices).
        :param signal: this sensor's signal.
        """
        raise NotImplementedError


def _matrix_times(matrix: Array, vectors: Array, diagonal: Optional[Array] = None) -> Array:
    """Return ``diag(diagonal) v + matrix v`` per row, elementwise in a fixed order (no BLAS)."""
    total = vectors * diagonal if diagonal is not None else numpy.zeros_like(vectors)
    for column in range(3):
        total = total + vectors[:, column:column + 1] * matrix[:, column]
    return total


class ScaleMisalignmentStage(_Stateless):
    """Adds (T - I) u = s u + M u: scale-factor errors and misalignment."""

    name = 'scale_misalignment'

    def __init__(self, sensor: str, scale: Vector, misalignment: Matrix) -> None:
        """
        Keep the realised constants.

        :param sensor: the sensor.
        :param scale: the scale-factor errors s.
        :param misalignment: the off-diagonal matrix M.
        """
        super().__init__(sensor)
        self.scale = numpy.array(scale)
        self.misalignment = numpy.array(misalignment)

    def transform(self, block: ErrorBlock, signal: SensorSignal) -> SensorSignal:
        """Return the signal with s u + M u added."""
        return signal.plus(_matrix_times(self.misalignment, signal.true, self.scale))


class SoftIronStage(ScaleMisalignmentStage):
    """Adds (S - I) u: the soft-iron matrix S, so the field sensed is S B (before any offset)."""

    name = 'soft_iron'

    def __init__(self, sensor: str, soft_iron: Matrix) -> None:
        """
        Keep S - I as its diagonal and off-diagonal parts.

        :param sensor: the magnetometer.
        :param soft_iron: the realised S.
        """
        super().__init__(sensor, tuple(soft_iron[i][i] - 1.0 for i in range(3)),
                         tuple(tuple(0.0 if i == j else soft_iron[i][j] for j in range(3))
                               for i in range(3)))


class GSensitivityStage(_Stateless):
    """Adds G Δv to the gyro: its sensitivity to specific force (nothing without Δv)."""

    name = 'g_sensitivity'

    def __init__(self, sensor: str, g_sensitivity: Matrix) -> None:
        """
        Keep the realised matrix.

        :param sensor: the gyro.
        :param g_sensitivity: G, (rad/s)/(m/s^2).
        """
        super().__init__(sensor)
        self.g_sensitivity = numpy.array(g_sensitivity)

    def transform(self, block: ErrorBlock, signal: SensorSignal) -> SensorSignal:
        """Return the signal with G Δv added."""
        if block.accel is None:
            return signal
        return signal.plus(_matrix_times(self.g_sensitivity, block.accel.true))


class FixedBiasStage(_Stateless):
    """Adds Δt (b0 + turn-on bias), constant over the run."""

    name = 'fixed_bias'

    def __init__(self, sensor: str, bias: Vector, dt: float) -> None:
        """
        Keep the bias.

        :param sensor: the sensor.
        :param bias: b0 + the turn-on bias, rad/s or m/s^2.
        :param dt: the tick length, s.
        """
        super().__init__(sensor)
        self.bias = numpy.array(bias)
        self.integral = self.bias * dt

    def transform(self, block: ErrorBlock, signal: SensorSignal) -> SensorSignal:
        """Return the signal with the constant bias added."""
        return signal.plus(self.integral, bias=True, bias_at_end=self.bias)


class HardIronStage(FixedBiasStage):
    """Adds Δt (h + turn-on h): the magnetometer's constant hard-iron offset."""

    name = 'hard_iron'


class RateRampStage(_Stateless):
    """Adds the ramp R t integrated over the tick: R Δt t_mid, t_mid = (2n - 1) Δt / 2."""

    name = 'rate_ramp'

    def __init__(self, sensor: str, ramp: Vector, dt: float) -> None:
        """
        Keep the ramp.

        :param sensor: the sensor.
        :param ramp: R, rad/s^2 or m/s^3.
        :param dt: the tick length, s.
        """
        super().__init__(sensor)
        self.ramp = numpy.array(ramp)
        self.dt = dt

    def transform(self, block: ErrorBlock, signal: SensorSignal) -> SensorSignal:
        """Return the signal with the ramp's tick integrals added."""
        ticks = numpy.arange(block.first, block.first + block.count, dtype=numpy.float64)
        mid = ((2.0 * ticks - 1.0) * self.dt * 0.5)[:, None]
        end = (ticks * self.dt)[:, None]
        return signal.plus(self.ramp * self.dt * mid, bias=True, bias_at_end=self.ramp * end)


def integrated_variance_factor(x: float) -> float:
    """
    Return S(x) = x - 2 (1 - e**-x) + (1 - e**-2x) / 2, for Q22 = 2 sigma**2 tau**2 S(x).

    Below :data:`SERIES_BELOW` the series sum_{k>=3} (-1)**(k+1) (2**(k-1) - 2) x**k / k!
    replaces the closed form, whose terms cancel (S ~ x**3 / 3).

    :param x: dt / tau (> 0).
    """
    if x >= SERIES_BELOW:
        return x + 2.0 * math.expm1(-x) - 0.5 * math.expm1(-2.0 * x)
    return math.fsum((-1)**(k + 1) * (2.0**(k - 1) - 2.0) * x**k / math.factorial(k)
                     for k in SERIES_TERMS)


@dataclass(frozen=True)
class ProcessConstants:
    """
    The exact discretisation of one integrated Gauss-Markov or random-walk process, per axis.

    ``beta_n = decay beta_{n-1} + w_n`` and ``Δbeta_n = carry beta_{n-1} + v_n`` with
    ``w = l11 z1`` and ``v = l21 z1 + l22 z2`` (the Cholesky factor of the (w, v) covariance).

    :param decay: a = e**(-dt/tau) (1 for a random walk).
    :param carry: tau (1 - a) (dt for a random walk).
    :param l11: sqrt(Q11).
    :param l21: Q12 / l11.
    :param l22: sqrt(Q22 - Q12**2 / Q11).
    """

    decay: Vector
    carry: Vector
    l11: Vector
    l21: Vector
    l22: Vector


def gauss_markov_constants(sigma: Vector, tau: Vector, dt: float) -> ProcessConstants:
    """
    Return the exact (Van Loan) discretisation of a Gauss-Markov bias and its tick integral.

    Q11 = sigma**2 (1 - a**2), Q12 = sigma**2 tau (1 - a)**2, Q22 = 2 sigma**2 tau**2 S(x).

    :param sigma: stationary standard deviation per axis.
    :param tau: correlation time per axis, s.
    :param dt: the tick length, s.
    """
    rows = []
    for s, t in zip(sigma, tau):
        x = dt / t
        om = -math.expm1(-x)
        variance = s * s
        q11 = variance * -math.expm1(-2.0 * x)
        q12 = variance * t * om * om
        q22 = 2.0 * variance * t * t * integrated_variance_factor(x)
        l11 = math.sqrt(q11)
        l21 = q12 / l11 if l11 > 0.0 else 0.0
        l22 = math.sqrt(max(q22 - l21 * l21, 0.0))
        rows.append((math.exp(-x), t * om, l11, l21, l22))
    return ProcessConstants(*zip(*rows))


def random_walk_constants(density: Vector, dt: float) -> ProcessConstants:
    """
    Return the exact discretisation of a rate random walk K and its tick integral.

    Q = K**2 [[dt, dt**2 / 2], [dt**2 / 2, dt**3 / 3]].

    :param density: K per axis.
    :param dt: the tick length, s.
    """
    root = math.sqrt(dt)
    return ProcessConstants(
        decay=(1.0, 1.0, 1.0), carry=(dt, dt, dt),
        l11=tuple(k * root for k in density),
        l21=tuple(k * dt * root / 2.0 for k in density),
        l22=tuple(k * dt * root / math.sqrt(12.0) for k in density))


class IntegratedProcessStage:
    """
    Adds the tick integrals of Gauss-Markov (or random-walk) biases, each from its stream.

    State per process: (beta at the last tick, the filter's carried state).
    """

    def __init__(self, name: str, sensor: str, seed: int,
                 processes: Sequence[Tuple[ProcessConstants, int, Vector]]) -> None:
        """
        Keep the processes.

        :param name: the registry name.
        :param sensor: the sensor.
        :param seed: the seed.
        :param processes: per process: constants, stream number, beta_0.
        """
        self.name = name
        self.sensor = sensor
        self.seed = seed
        self.processes = [(stream, constants, numpy.array(beta))
                          for constants, stream, beta in processes]

    def initial_state(self) -> Tuple[Tuple[Array, Array], ...]:
        """Return beta_0 of every process and the filter state a beta_0."""
        return tuple((beta, numpy.array(constants.decay) * beta)
                     for _, constants, beta in self.processes)

    def apply(self, block: ErrorBlock, state: Tuple[Tuple[Array, Array], ...]
              ) -> Tuple[ErrorBlock, Tuple[Tuple[Array, Array], ...]]:
        """
        Return the block with every process's tick integral added.

        :param block: the ticks.
        :param state: the carried states.
        """
        signal = block.signal(self.sensor)
        if signal is None:
            return block, state
        count = block.count
        # Axis-major: each axis's recursion runs on contiguous 1-D arrays.
        increments = numpy.zeros((3, count))
        at_end = numpy.zeros((3, count))
        new_state = []
        for (stream, constants, _), (last, carried) in zip(self.processes, state):
            z = tick_normals(self.seed, stream, block.first, count, 6).T  # z1 xyz, z2 xyz
            final_beta = numpy.empty(3)
            filtered = numpy.empty(3)
            for axis in range(3):
                w = z[axis] * constants.l11[axis]
                beta, final = lfilter([1.0], [1.0, -constants.decay[axis]], w,
                                      zi=carried[axis:axis + 1])
                step = z[axis] * constants.l21[axis]  # v = l21 z1 + l22 z2 + carry beta_{n-1}
                step += z[3 + axis] * constants.l22[axis]
                before = numpy.empty(count)
                before[0] = last[axis]
                before[1:] = beta[:-1]
                before *= constants.carry[axis]
                step += before
                increments[axis] += step
                at_end[axis] += beta
                final_beta[axis] = beta[-1]
                filtered[axis] = final[0]
            new_state.append((final_beta, filtered))
        signal = signal.plus(increments.T, bias=True, bias_at_end=at_end.T)
        return block.with_signal(self.sensor, signal), tuple(new_state)


class WhiteNoiseStage(_Stateless):
    """Adds white noise of density N: Δeta_n ~ N(0, N**2 Δt) per axis."""

    name = 'white_noise'

    def __init__(self, sensor: str, seed: int, density: Vector, dt: float) -> None:
        """
        Keep the density.

        :param sensor: the sensor.
        :param seed: the seed.
        :param density: N per axis.
        :param dt: the tick length, s.
        """
        super().__init__(sensor)
        self.seed = seed
        self.stream = stream_number(sensor, 'white_noise')
        self.scale = numpy.array(density) * math.sqrt(dt)

    def transform(self, block: ErrorBlock, signal: SensorSignal) -> SensorSignal:
        """Return the signal with the white noise added."""
        z = tick_normals(self.seed, self.stream, block.first, block.count, 3)
        return signal.plus(self.scale * z)


class SaturationStage(_Stateless):
    """Clamps y to +-range Δt (the tick-mean rule) and flags the clamped ticks per axis."""

    name = 'saturation'

    def __init__(self, sensor: str, limits: Vector, dt: float) -> None:
        """
        Keep the limits.

        :param sensor: the sensor.
        :param limits: the range per axis; 0 = unlimited.
        :param dt: the tick length, s.
        """
        super().__init__(sensor)
        self.limit = numpy.array([value * dt if value > 0.0 else numpy.inf for value in limits])

    def transform(self, block: ErrorBlock, signal: SensorSignal) -> SensorSignal:
        """Return the clamped signal with its flags."""
        measured = signal.measured
        flags = numpy.abs(measured) > self.limit
        return replace(signal, measured=numpy.clip(measured, -self.limit, self.limit),
                       saturated=signal.saturated | flags)


class DeltaQuantizerStage:
    """
    Quantizes the integrated counter: outputs differences of the rounded exact running sum.

    Each input y_n / q is split into whole LSBs and a fraction rounded to 2**-40 LSB; the
    fractions accumulate exactly in int64, and the carried state is the residual
    ``R = A - C 2**40`` of the accumulator A after its rounded count C (half up), in
    [-2**39, 2**39). So ``|sum(y~) - sum(y)| <= q / 2`` plus at most ``(2**-41 + 2**-53
    |y_n| / q) q`` per tick, however ticks are grouped into blocks.
    """

    name = 'quantization'

    def __init__(self, sensor: str, quantum: Vector) -> None:
        """
        Keep the quantum.

        :param sensor: the sensor.
        :param quantum: q per axis, rad or m/s.
        """
        self.sensor = sensor
        self.quantum = numpy.array(quantum)

    def initial_state(self) -> NDArray[numpy.int64]:
        """Return a zero residual."""
        return numpy.zeros(3, dtype=numpy.int64)

    def apply(self, block: ErrorBlock, residual: NDArray[numpy.int64]
              ) -> Tuple[ErrorBlock, NDArray[numpy.int64]]:
        """
        Return the block with quantized measurements and the residual after its last tick.

        :param block: the ticks.
        :param residual: the accumulator's residual, 2**-40 LSB.
        """
        signal = block.signal(self.sensor)
        if signal is None:
            return block, residual
        lsbs = signal.measured / self.quantum
        if not numpy.all(numpy.abs(lsbs) < MAX_COUNTS_PER_TICK):
            raise ParameterError(f'{self.sensor}.quantum', self.quantum.tolist(),
                                 'a quantum above 2**-52 of every tick increment (set a '
                                 'range, or a larger quantum)')
        whole = numpy.floor(lsbs)
        fractions = numpy.rint((lsbs - whole) * 2.0**SUB_LSB_BITS).astype(numpy.int64)
        counts = whole.astype(numpy.int64)
        half = numpy.int64(1 << (SUB_LSB_BITS - 1))
        for start in range(0, block.count, QUANTIZER_CHUNK):
            stop = min(start + QUANTIZER_CHUNK, block.count)
            accumulator = residual + numpy.cumsum(fractions[start:stop], axis=0)
            carried = (accumulator + half) >> SUB_LSB_BITS
            counts[start:stop] += numpy.diff(carried, axis=0,
                                             prepend=numpy.zeros((1, 3), numpy.int64))
            residual = accumulator[-1] - (carried[-1] << SUB_LSB_BITS)
        signal = replace(signal, measured=counts * self.quantum)
        return block.with_signal(self.sensor, signal), residual


class RateQuantizerStage(_Stateless):
    """Rounds each sample's rate to q_r: y~ = q_r Δt rint(y / (q_r Δt)), no carry."""

    name = 'quantization'

    def __init__(self, sensor: str, quantum: Vector, dt: float) -> None:
        """
        Keep the step.

        :param sensor: the sensor.
        :param quantum: q_r per axis, rad/s or m/s^2.
        :param dt: the tick length, s.
        """
        super().__init__(sensor)
        self.step = numpy.array(quantum) * dt

    def transform(self, block: ErrorBlock, signal: SensorSignal) -> SensorSignal:
        """Return the signal rounded to the rate quantum."""
        return replace(signal, measured=self.step * numpy.rint(signal.measured / self.step))


def _scale_misalignment(context: StageContext) -> Optional[ErrorStage]:
    realised = context.realised
    if not isinstance(realised, RealisedSensor) or (
            not any(realised.scale_factor) and not any(map(any, realised.misalignment))):
        return None
    return ScaleMisalignmentStage(context.sensor, realised.scale_factor, realised.misalignment)


def _g_sensitivity(context: StageContext) -> Optional[ErrorStage]:
    realised = context.realised
    if not isinstance(realised, RealisedSensor) or not any(map(any, realised.g_sensitivity)):
        return None
    return GSensitivityStage(context.sensor, realised.g_sensitivity)


def _soft_iron(context: StageContext) -> Optional[ErrorStage]:
    realised = context.realised
    if not isinstance(realised, RealisedMag) or realised.soft_iron == IDENTITY:
        return None
    return SoftIronStage(context.sensor, realised.soft_iron)


def _fixed_bias(context: StageContext) -> Optional[ErrorStage]:
    spec = context.spec
    if not isinstance(spec, SensorSpec):
        return None
    bias = tuple(b + t for b, t in zip(spec.bias, context.realised.turn_on_bias))
    return FixedBiasStage(context.sensor, bias, context.dt) if any(bias) else None


def _hard_iron(context: StageContext) -> Optional[ErrorStage]:
    spec = context.spec
    if not isinstance(spec, MagSpec):
        return None
    offset = tuple(h + t for h, t in zip(spec.hard_iron, context.realised.hard_iron_turn_on))
    return HardIronStage(context.sensor, offset, context.dt) if any(offset) else None


def _rate_ramp(context: StageContext) -> Optional[ErrorStage]:
    ramp = context.spec.rate_ramp
    return RateRampStage(context.sensor, ramp, context.dt) if any(ramp) else None


def _markov(context: StageContext) -> Optional[ErrorStage]:
    spec, sensor = context.spec, context.sensor
    if not spec.markov:
        return None
    return IntegratedProcessStage('markov', sensor, context.seed, [
        (gauss_markov_constants(process.sigma, process.tau, context.dt),
         stream_number(sensor, 'markov', j), beta)
        for j, (process, beta) in enumerate(zip(spec.markov, context.realised.markov_initial))])


def _bias_instability(context: StageContext) -> Optional[ErrorStage]:
    sensor = context.sensor
    processes = context.spec.flicker_processes()
    if not processes:
        return None
    return IntegratedProcessStage('bias_instability', sensor, context.seed, [
        (gauss_markov_constants(process.sigma, process.tau, context.dt),
         stream_number(sensor, 'bias_instability', k), beta)
        for k, (process, beta) in enumerate(zip(processes,
                                                context.realised.bias_instability_initial))])


def _random_walk(context: StageContext) -> Optional[ErrorStage]:
    density = context.spec.random_walk
    if not any(density):
        return None
    return IntegratedProcessStage('random_walk', context.sensor, context.seed, [
        (random_walk_constants(density, context.dt),
         stream_number(context.sensor, 'random_walk'), (0.0, 0.0, 0.0))])


def _white_noise(context: StageContext) -> Optional[ErrorStage]:
    density = context.spec.noise_density
    if not any(density):
        return None
    return WhiteNoiseStage(context.sensor, context.seed, density, context.dt)


def _saturation(context: StageContext) -> Optional[ErrorStage]:
    limits = context.spec.range
    return SaturationStage(context.sensor, limits, context.dt) if any(limits) else None


def _quantization(context: StageContext) -> Optional[ErrorStage]:
    spec = context.spec
    if spec.quantization == 'delta':
        return DeltaQuantizerStage(context.sensor, spec.quantum)
    if spec.quantization == 'rate':
        return RateQuantizerStage(context.sensor, spec.quantum, context.dt)
    return None


#: Stage factories by name; :func:`register_stage` adds more.
STAGES: Dict[str, StageFactory] = {
    'scale_misalignment': _scale_misalignment,
    'g_sensitivity': _g_sensitivity,
    'soft_iron': _soft_iron,
    'fixed_bias': _fixed_bias,
    'hard_iron': _hard_iron,
    'rate_ramp': _rate_ramp,
    'markov': _markov,
    'bias_instability': _bias_instability,
    'random_walk': _random_walk,
    'white_noise': _white_noise,
    'saturation': _saturation,
    'quantization': _quantization,
}
#: The order of the contract: deterministic, random, then saturation before quantization.
DEFAULT_CHAIN: Tuple[str, ...] = tuple(STAGES)


def register_stage(name: str, factory: StageFactory) -> None:
    """
    Register a stage factory under a new name, for use in a model's chain.

    :param name: the stage's name.
    :param factory: builds the stage of one sensor from its context, or returns None.
    :raises ParameterError: if the name is taken.
    """
    if name in STAGES:
        raise ParameterError('stage', name, 'a name not yet registered (registered: '
                             + ', '.join(STAGES) + ')')
    STAGES[name] = factory


def build_stages(chain: Sequence[str], contexts: Sequence[StageContext]
                 ) -> Tuple[ErrorStage, ...]:
    """
    Return the stages of ``chain`` for each sensor context, leaving out those that are off.

    The stages run per name in chain order, the gyro's, then the accelerometer's, then the
    magnetometer's.

    :param chain: stage names, keys of :data:`STAGES`.
    :param contexts: one context per sensor.
    :raises ParameterError: for an unknown stage name.
    """
    for name in chain:
        if name not in STAGES:
            raise ParameterError('stage', name, 'one of ' + ', '.join(STAGES))
    stages = []
    for name in chain:
        for context in contexts:
            stage = STAGES[name](context)
            if stage is not None:
                stages.append(stage)
    return tuple(stages)
