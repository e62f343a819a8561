"""
What every stage of the IMU error pipeline shares: the signals, the protocol and the context.

A stage (:class:`ErrorStage`) maps an :class:`ErrorBlock` (consecutive ticks of every sensor)
and its own carried state to a new block and state; a factory builds it for one sensor from a
:class:`StageContext`. :class:`StatelessStage` is the base of the stages that carry no state.
"""

from dataclasses import dataclass, replace
from typing import Any, Callable, Optional, Protocol, Tuple

import numpy
from numpy.typing import NDArray

from .error_terms import SensorTerms
from .realised_constants import Realised

Array = NDArray[numpy.float64]


@dataclass(frozen=True)
class SensorSignal:
    """
    One sensor's values over a block, all (N, 3), in tick integrals (rad or m/s).

    :param true: the exact tick integrals u (angle or velocity increments).
    :param measured: the sensed increments y so far.
    :param bias: the tick integral of the bias injected so far.
    :param bias_at_end: the bias injected so far at each tick's end (rad/s or m/s^2).
    :param saturated: per axis, whether the range clamped the tick.
    :param temperature_scale: the tick-mean scale-factor error the temperature injected, or
        None without it.
    """

    true: Array
    measured: Array
    bias: Array
    bias_at_end: Array
    saturated: NDArray[numpy.bool_]
    temperature_scale: Optional[Array] = None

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
    :param temperature: the offsets T - T_ref of its ticks (a
        :class:`~.temperature.TemperatureOffsets`), once a temperature stage computed them.
    """

    first: int
    gyro: SensorSignal
    accel: Optional[SensorSignal]
    mag: Optional[SensorSignal] = None
    temperature: Any = None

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
class StageContext:
    """
    What a stage factory may use to build one sensor's stage.

    :param sensor: ``'gyro'``, ``'accel'`` or ``'mag'``.
    :param spec: the sensor's terms (a :class:`SensorSpec` or a :class:`MagSpec`).
    :param realised: the constants drawn for it.
    :param seed: the seed of every draw.
    :param dt: the tick length, s (``Timebase.dt``).
    :param dt_ns: the tick length, ns (``Timebase.dt_ns``; 0 when not given).
    :param temperature: the IMU's temperature and coefficients (a
        :class:`~.temperature.TemperatureSpec`), or None.
    :param front_end: the sensor's band-limited front end (a
        :class:`~.front_end_output.FrontEnd`), or None: its white noise goes through it.
    """

    sensor: str
    spec: SensorTerms
    realised: Realised
    seed: int
    dt: float
    dt_ns: int = 0
    temperature: Any = None
    front_end: Any = None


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


class StatelessStage:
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
