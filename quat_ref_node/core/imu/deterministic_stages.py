"""
The deterministic stages of the IMU error pipeline: nothing is drawn per tick.

Scale factor and misalignment, g-sensitivity, the magnetometer's soft iron, fixed bias and
hard iron, the bias ramp, from the constants the seed drew, and the temperature's bias and
scale factor, from its profile; every sum is elementwise in a fixed order (no BLAS), so a
tick's values do not depend on how ticks are grouped into blocks.
"""

from dataclasses import replace
from typing import Optional, Tuple

import numpy

from .error_terms import Matrix, Vector
from .stage_protocol import Array, ErrorBlock, SensorSignal, StatelessStage
from .temperature import TemperatureSpec


def _matrix_times(matrix: Array, vectors: Array, diagonal: Optional[Array] = None) -> Array:
    """Return ``diag(diagonal) v + matrix v`` per row, elementwise in a fixed order (no BLAS)."""
    total = vectors * diagonal if diagonal is not None else numpy.zeros_like(vectors)
    for column in range(3):
        total = total + vectors[:, column:column + 1] * matrix[:, column]
    return total


class ScaleMisalignmentStage(StatelessStage):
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


class GSensitivityStage(StatelessStage):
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


class FixedBiasStage(StatelessStage):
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


class RateRampStage(StatelessStage):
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


class TemperatureStage(StatelessStage):
    """
    Adds the temperature's bias and scale factor: Δt b̄_n + s̄_n u_n, per axis.

    With x = T - T_ref, b̄_n = b1 <x>_n + b2 <x^2>_n and s̄_n = s1 <x>_n + s2 <x^2>_n, the
    tick means over [(n - 1) Δt, n Δt]: Δt b̄_n is the bias's exact tick integral, s̄_n u_n
    the scale factor's when the rate is constant over the tick. The bias is part of the bias
    truth (at a tick's end b1 x + b2 x^2), s̄_n is recorded as ``temperature_scale``.
    """

    name = 'temperature'

    def __init__(self, sensor: str, temperature: TemperatureSpec, dt: float,
                 dt_ns: int) -> None:
        """
        Keep the profile and the sensor's coefficients.

        :param sensor: ``'gyro'`` or ``'accel'``.
        :param temperature: the profile and coefficients.
        :param dt: the tick length, s.
        :param dt_ns: the tick length, ns.
        """
        super().__init__(sensor)
        self.temperature = temperature
        coefficients = temperature.coefficients(sensor)
        self.bias = tuple(numpy.array(coefficients[k]) for k in ('bias_k1', 'bias_k2'))
        self.scale = tuple(numpy.array(coefficients[k]) for k in ('scale_k1', 'scale_k2'))
        self.dt, self.dt_ns = dt, dt_ns

    def apply(self, block: ErrorBlock, state: None) -> Tuple[ErrorBlock, None]:
        """
        Return the block with the temperature's effect; its offsets computed once per block.

        :param block: the ticks.
        :param state: None.
        """
        if block.temperature is None and block.signal(self.sensor) is not None:
            block = replace(block, temperature=self.temperature.offsets(
                block.first, block.count, self.dt_ns))
        return super().apply(block, state)

    def transform(self, block: ErrorBlock, signal: SensorSignal) -> SensorSignal:
        """Return the signal with the temperature's bias and scale-factor parts added."""
        offsets = block.temperature
        mean, mean_square = offsets.mean[:, None], offsets.mean_square[:, None]
        at_end = offsets.at_end[:, None]
        bias = self.bias[0] * mean + self.bias[1] * mean_square
        scale = self.scale[0] * mean + self.scale[1] * mean_square
        bias_at_end = self.bias[0] * at_end + self.bias[1] * (at_end * at_end)
        added = signal.plus(scale * signal.true).plus(bias * self.dt, bias=True,
                                                      bias_at_end=bias_at_end)
        return replace(added, temperature_scale=scale)
