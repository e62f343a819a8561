"""
The readout stages of the IMU error pipeline: saturation at the range, then quantization.

Saturation clamps each tick to the range and flags it; the ``delta`` quantizer outputs the
differences of an integrated counter (exact in integers, its residual carried from block to
block), the ``rate`` quantizer rounds each sample.
"""

from dataclasses import replace
from typing import Tuple

import numpy
from numpy.typing import NDArray

from .error_terms import Vector
from .stage_protocol import ErrorBlock, SensorSignal, StatelessStage
from ..errors import ParameterError

#: Sub-LSB bits of the delta quantizer's integer accumulator: each tick's input is rounded to
#: 2**-40 LSB before it is accumulated exactly.
SUB_LSB_BITS = 40
#: Ticks accumulated per integer cumulative sum: (2**20 + 1) 2**40 stays below 2**63.
QUANTIZER_CHUNK = 2**20
#: Largest ``|increment| / quantum`` a delta quantizer accepts per tick (float64 integers).
MAX_COUNTS_PER_TICK = 2.0**52


class SaturationStage(StatelessStage):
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


class RateQuantizerStage(StatelessStage):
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
