"""
The random stages of the IMU error pipeline: integrated bias processes and white noise.

Gauss-Markov processes, the bias instability (a sum of them) and the rate random walk are
integrated exactly over the tick; every random term is drawn from its own counter-based stream
(:mod:`.draws`), and the recursions run sequentially (:func:`scipy.signal.lfilter` with carried
state), so a tick's values do not depend on how ticks are grouped into blocks.
"""

from dataclasses import dataclass
import math
from typing import Sequence, Tuple

import numpy
from scipy.signal import lfilter

from .draws import stream_number, tick_normals
from .error_terms import Vector
from .stage_protocol import Array, ErrorBlock, SensorSignal, StatelessStage

#: Below this x = dt / tau the integrated Gauss-Markov variance uses its series (the closed
#: form cancels); the series' terms fall as (2x)**k / k!.
SERIES_BELOW = 0.5
SERIES_TERMS = range(3, 30)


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


class WhiteNoiseStage(StatelessStage):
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
