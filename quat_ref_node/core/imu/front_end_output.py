"""
The band-limited front end of each sensor and its exact noiseless output (docs/front_end.md).

A :class:`FrontEnd` is one sensor's chain: an analog low pass (per-axis bandwidths), an
optional digital decimation filter (CIC or FIR) at an internal sample rate, and the output
type: ``sampled`` (the filtered value at the sample's end instant, as MEMS parts give: it
aliases) or ``integrating`` (the filtered value's mean over the sample's interval: ``dtheta /
L``, ``dv / L``, as navigation IMUs give). The filtered rate and force are finite series
(:func:`~quat_ref_node.core.imu.front_end.filtered`, the steady state), so both outputs are
exact, at any integer-ns intervals. :class:`FrontEnds` holds the gyro's and the
accelerometer's; :meth:`FrontEnds.output` applies them to a motion's rate and force series,
giving each sample's value (docs/front_end.md §3-§5).
"""

from dataclasses import asdict, dataclass, replace
import math
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy
from numpy.typing import NDArray

from .front_end import (ButterworthLowPass, Cascade, Cic, filtered, FirFilter, FirstOrderLowPass,
                        FrequencyResponse, MAX_BUTTERWORTH_ORDER, MAX_CIC_ORDER, MAX_TAPS,
                        positive_real, SecondOrderLowPass)
from ..algebra.timebase import NS_PER_S, ns_to_seconds
from ..algebra.trig_series import Harmonics
from ..errors import ParameterError, quoted, require_int
from ..motion.ticks import TickBlock

#: The sensors with a front end, by their name in parameters and descriptions.
SENSORS = ('gyro', 'accel')
#: The output types.
OUTPUTS = ('integrating', 'sampled')
#: The analog filters.
ANALOG = ('none', 'first_order', 'second_order', 'butterworth')
#: The digital decimation filters.
DIGITAL = ('none', 'cic', 'fir')
#: The damping of a second-order low pass when none is given: the maximally flat one.
DEFAULT_DAMPING = 1.0 / math.sqrt(2.0)
#: The Butterworth order when none is given.
DEFAULT_ORDER = 2
#: The CIC order when none is given.
DEFAULT_CIC_ORDER = 3
#: How far ``dt * sample_rate`` may be from a whole number, relative (its float rounding).
WHOLE_TOLERANCE = 1e-9


def _choice(name: str, value: object, choices: Sequence[str]) -> str:
    if value not in choices:
        raise ParameterError(name, value, 'one of ' + ', '.join(choices))
    return str(value)


def _bandwidths(value: object) -> Tuple[float, float, float]:
    # One bandwidth for the three axes, or one per axis (x, y, z).
    allowed = 'a number > 0 Hz, or three (x, y, z)'
    items = list(value) if isinstance(value, (list, tuple)) else [value]
    if len(items) not in (1, 3):
        raise ParameterError('bandwidth_hz', value, allowed)
    try:
        numbers = [positive_real('bandwidth_hz', item, 'Hz') for item in items]
    except ParameterError:
        raise ParameterError('bandwidth_hz', value, allowed) from None
    return tuple(numbers * 3)[:3] if len(numbers) == 1 else tuple(numbers)


@dataclass(frozen=True)
class FrontEnd:
    """
    One sensor's front end, the same filter kinds on its three axes.

    :param output: ``'integrating'`` (the mean of the filtered value over each sample's
        interval) or ``'sampled'`` (the filtered value at the interval's end).
    :param analog: ``'none'``, ``'first_order'``, ``'second_order'`` or ``'butterworth'``.
    :param bandwidth_hz: the analog filter's -3 dB bandwidth (the second order's natural
        frequency), Hz: one for all axes or three (x, y, z); None without an analog filter.
    :param order: the Butterworth order, 1 .. 8.
    :param damping: the second order's damping ratio, > 0.
    :param digital: ``'none'``, ``'cic'`` (decimating by the internal periods per output
        interval) or ``'fir'`` (its taps at the internal rate).
    :param sample_rate_hz: the internal sample rate of the digital filter, Hz: a whole multiple
        of the output rate (checked by :meth:`decimation`); None without a digital filter.
    :param cic_order: the CIC order, 1 .. 8.
    :param fir_coefficients: the FIR taps, at the internal rate.
    :raises ParameterError: naming the field, its value and its range.
    """

    output: str
    analog: str = 'none'
    bandwidth_hz: Optional[Tuple[float, float, float]] = None
    order: int = DEFAULT_ORDER
    damping: float = DEFAULT_DAMPING
    digital: str = 'none'
    sample_rate_hz: Optional[float] = None
    cic_order: int = DEFAULT_CIC_ORDER
    fir_coefficients: Tuple[float, ...] = ()

    def __post_init__(self) -> None:
        """Validate every field, by name."""
        set_ = object.__setattr__
        set_(self, 'output', _choice('output', self.output, OUTPUTS))
        set_(self, 'analog', _choice('analog', self.analog, ANALOG))
        set_(self, 'digital', _choice('digital', self.digital, DIGITAL))
        if self.analog == 'none':
            if self.bandwidth_hz is not None:
                raise ParameterError('bandwidth_hz', self.bandwidth_hz,
                                     'unset without an analog filter (analog none)')
        else:
            if self.bandwidth_hz is None:
                raise ParameterError('bandwidth_hz', None, f'a number > 0 Hz, or three (x, y, '
                                     f'z), with analog {self.analog}')
            set_(self, 'bandwidth_hz', _bandwidths(self.bandwidth_hz))
        set_(self, 'order', require_int('order', self.order, 1, MAX_BUTTERWORTH_ORDER))
        set_(self, 'damping', positive_real('damping', self.damping, ''))
        set_(self, 'cic_order', require_int('cic_order', self.cic_order, 1, MAX_CIC_ORDER))
        if self.digital == 'none':
            if self.sample_rate_hz is not None:
                raise ParameterError('sample_rate_hz', self.sample_rate_hz,
                                     'unset without a digital filter (digital none)')
        else:
            if self.sample_rate_hz is None:
                raise ParameterError('sample_rate_hz', None, 'a number > 0 Hz (a whole '
                                     f'multiple of the output rate) with digital {self.digital}')
            set_(self, 'sample_rate_hz', positive_real('sample_rate_hz', self.sample_rate_hz,
                                                       'Hz'))
        coefficients = self.fir_coefficients
        if self.digital == 'fir':
            try:
                set_(self, 'fir_coefficients', FirFilter(coefficients, 1.0).coefficients)
            except ParameterError as error:  # FirFilter's 'coefficients', by this field's name
                raise ParameterError('fir_' + error.name, error.value, error.allowed) from None
        elif coefficients:
            raise ParameterError('fir_coefficients', coefficients, 'empty unless digital fir')

    def decimation(self, dt_ns: int) -> int:
        """
        Return the internal periods per output interval ``M = dt sample_rate`` (1 without one).

        :param dt_ns: the output interval (the tick), ns.
        :raises ParameterError: naming sample_rate_hz when ``M`` is not a whole number >= 1.
        """
        if self.sample_rate_hz is None:
            return 1
        exact = dt_ns * self.sample_rate_hz / NS_PER_S
        whole = round(exact)
        if whole < 1 or whole > MAX_TAPS or abs(exact - whole) > WHOLE_TOLERANCE * exact:
            raise ParameterError('sample_rate_hz', self.sample_rate_hz,
                                 f'a whole multiple (1 to {MAX_TAPS}) of the output rate '
                                 f'{quoted(NS_PER_S / dt_ns)} Hz: the tick ({dt_ns} ns) must '
                                 'be a whole number of internal periods')
        return whole

    def response(self, axis: int, dt_ns: int) -> Optional[FrequencyResponse]:
        """
        Return the chain's response on one axis, or None when it has no filter.

        The digital filter runs at ``M / dt`` (:meth:`decimation`), exactly the internal rate.

        :param axis: 0, 1, 2 for x, y, z.
        :param dt_ns: the output interval, ns.
        """
        stages: List[FrequencyResponse] = []
        if self.analog != 'none':
            bandwidth = self.bandwidth_hz[axis]
            stages.append({'first_order': lambda: FirstOrderLowPass(bandwidth),
                           'second_order': lambda: SecondOrderLowPass(bandwidth, self.damping),
                           'butterworth': lambda: ButterworthLowPass(bandwidth, self.order)}
                          [self.analog]())
        if self.digital != 'none':
            decimation = self.decimation(dt_ns)
            rate_hz = decimation * NS_PER_S / dt_ns
            stages.append(Cic(self.cic_order, decimation, rate_hz) if self.digital == 'cic'
                          else FirFilter(self.fir_coefficients, rate_hz))
        if not stages:
            return None
        return stages[0] if len(stages) == 1 else Cascade(stages)

    def series(self, harmonics: Harmonics, dt_ns: int) -> Harmonics:
        """
        Return the filtered steady state of three functions (x, y, z), each by its axis' filter.

        :param harmonics: the input, three columns.
        :param dt_ns: the output interval, ns.
        """
        columns = []
        for axis in range(3):
            column = Harmonics(harmonics.vectors, harmonics.base,
                               harmonics.cos_coefficients[:, axis:axis + 1],
                               harmonics.sin_coefficients[:, axis:axis + 1])
            response = self.response(axis, dt_ns)
            columns.append(column if response is None else filtered(column, response))
        return Harmonics(harmonics.vectors, harmonics.base,
                         numpy.hstack([c.cos_coefficients for c in columns]),
                         numpy.hstack([c.sin_coefficients for c in columns]))

    def description(self) -> Dict[str, Any]:
        """Return the fields as JSON data (:meth:`of` rebuilds the same front end)."""
        data = asdict(self)
        data['bandwidth_hz'] = None if self.bandwidth_hz is None else list(self.bandwidth_hz)
        data['fir_coefficients'] = list(self.fir_coefficients)
        return data

    @classmethod
    def of(cls, values: Mapping[str, Any]) -> 'FrontEnd':
        """
        Return the front end of named fields (those absent keep their defaults).

        :param values: field values by name; ``output`` is required.
        :raises ParameterError: naming an unknown or bad field.
        """
        known = set(cls.__dataclass_fields__)
        for name in values:
            if name not in known:
                raise ParameterError(name, values[name], 'a front-end field: '
                                     + ', '.join(sorted(known)))
        if 'output' not in values:
            raise ParameterError('output', None, 'one of ' + ', '.join(OUTPUTS))
        fields = dict(values)
        if isinstance(fields.get('fir_coefficients'), list):
            fields['fir_coefficients'] = tuple(fields['fir_coefficients'])
        return cls(**fields)


@dataclass(frozen=True)
class FrontEnds:
    """
    The gyro's and the accelerometer's front ends; None: that sensor has none.

    :param gyro: the gyro's, on the body rate.
    :param accel: the accelerometer's, on the specific force.
    """

    gyro: Optional[FrontEnd] = None
    accel: Optional[FrontEnd] = None

    def check(self, dt_ns: int) -> None:
        """
        Refuse an internal rate that is not a whole multiple of the output rate.

        :param dt_ns: the tick length, ns.
        :raises ParameterError: naming ``<sensor>.sample_rate_hz``.
        """
        for sensor in SENSORS:
            front_end = getattr(self, sensor)
            if front_end is not None:
                try:
                    front_end.decimation(dt_ns)
                except ParameterError as error:
                    raise ParameterError(f'{sensor}.{error.name}', error.value,
                                         error.allowed) from None

    def summary(self, sensors: Sequence[str] = SENSORS) -> str:
        """
        Return the front ends of ``sensors`` in a line: each field not at its default.

        :param sensors: the sensors to name (those without a front end are left out).
        """
        parts = []
        for sensor, fields in self.description().items():
            if sensor in sensors:
                defaults = FrontEnd(fields['output']).description()
                parts.append(f'{sensor} ' + ', '.join(
                    f'{name} = {value}' for name, value in fields.items()
                    if name == 'output' or value != defaults[name]))
        return '; '.join(parts)

    def description(self) -> Dict[str, Any]:
        """Return the front ends as JSON data, a sensor without one absent."""
        return {sensor: getattr(self, sensor).description() for sensor in SENSORS
                if getattr(self, sensor) is not None}

    @classmethod
    def from_description(cls, data: Mapping[str, Any]) -> 'FrontEnds':
        """
        Return the front ends of :meth:`description`'s data.

        :param data: ``{sensor: fields}``, sensor one of :data:`SENSORS`.
        :raises ParameterError: naming ``<sensor>.<field>``, or an unknown sensor.
        """
        for sensor in data:
            if sensor not in SENSORS or not isinstance(data[sensor], Mapping):
                raise ParameterError(str(sensor), data[sensor], 'gyro or accel, each a JSON '
                                     "object of the sensor's front-end fields")
        built = {}
        for sensor, values in data.items():
            try:
                built[sensor] = FrontEnd.of(values)
            except ParameterError as error:
                raise ParameterError(f'{sensor}.{error.name}', error.value,
                                     error.allowed) from None
        return cls(**built)

    def output(self, rate: Harmonics, force: Optional[Harmonics],
               dt_ns: int) -> 'FrontEndOutput':
        """
        Return the exact output of these front ends on a motion's rate and force.

        :param rate: the body rate's series (a model's ``rate_harmonics``), rad/s.
        :param force: the specific force's series, m/s^2, or None: no force (the
            accelerometer's front end is unused).
        :param dt_ns: the tick length (the output interval), ns.
        :raises ParameterError: for an internal rate the tick does not divide.
        """
        self.check(dt_ns)
        gyro, accel = self.gyro, self.accel
        return FrontEndOutput(
            None if gyro is None else gyro.series(rate, dt_ns),
            None if gyro is None else gyro.output,
            None if accel is None or force is None else accel.series(force, dt_ns),
            None if accel is None else accel.output, dt_ns)


@dataclass(frozen=True)
class FrontEndOutput:
    """
    The filtered rate and force as series, and each one's output type.

    :param rate: the filtered body rate (rad/s), or None: the gyro measures the true means.
    :param rate_output: its output type.
    :param force: the filtered specific force (m/s^2), or None: the accelerometer measures the
        true means (or there is no force).
    :param force_output: its output type.
    :param dt_ns: the tick length, ns.
    """

    rate: Optional[Harmonics]
    rate_output: Optional[str]
    force: Optional[Harmonics]
    force_output: Optional[str]
    dt_ns: int

    def values(self, series: Harmonics, output: str, starts_ns: NDArray[numpy.int64],
               ends_ns: NDArray[numpy.int64]) -> NDArray[numpy.float64]:
        """
        Return one sensor's output of each sample: its value, (N, 3).

        :param series: the filtered series.
        :param output: ``'sampled'``: at each end; ``'integrating'``: the mean over each
            interval.
        :param starts_ns: the intervals' starts, int64 ns of model time.
        :param ends_ns: their ends, int64 ns.
        """
        if output == 'sampled':
            return series.evaluate_ns(ends_ns)
        lengths = ns_to_seconds(ends_ns - starts_ns)[:, None]
        return series.integrals_between(starts_ns, ends_ns, self.dt_ns) / lengths

    def block(self, sensed: TickBlock, starts_ns: NDArray[numpy.int64],
              ends_ns: NDArray[numpy.int64]) -> TickBlock:
        """
        Return the front end's exact noiseless output of the samples ``sensed`` holds.

        Its rates and force are the output (a sensor without a front end keeps the true means);
        increments are rate x interval; stamps and attitudes are the samples'.

        :param sensed: the exact samples (their true means).
        :param starts_ns: their intervals' starts, int64 ns of model time.
        :param ends_ns: their ends, int64 ns.
        """
        changes: Dict[str, Any] = {}
        if self.rate is not None:
            rates = self.values(self.rate, self.rate_output, starts_ns, ends_ns)
            lengths = ns_to_seconds(ends_ns - starts_ns)[:, None]
            changes.update(rates=rates, increments=rates * lengths)
        if self.force is not None and sensed.specific_force is not None:
            changes['specific_force'] = self.values(self.force, self.force_output, starts_ns,
                                                    ends_ns)
        return replace(sensed, **changes)
