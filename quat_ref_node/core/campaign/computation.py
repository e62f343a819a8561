"""
One run of a campaign: the measured-IMU stream into the estimator, scored against the truth.

The ticks come block by block from the stream (exact), the sensor errors from the seed
(counter-based draws, so a tick's error does not depend on the blocks); a built-in algorithm or
a user's step function (docs/montecarlo.md) sees the measured increments, velocity increments
and field, and is scored against the IMU's exact attitude. With a sensor timing it sees the
messages as the driver delivers them, with their stamps, and each estimate is scored against
the exact attitude at its stamp.
"""

import json
import math
import time
from typing import Any, Callable, Dict, Mapping, Optional, Tuple, TYPE_CHECKING, Union

import numpy
from numpy.typing import NDArray

from .campaign_file import load_factory
from .runs import EstimatorError, first_fields, METRICS, run_ticks, RunResult, RunSpec
from ..algebra.rotation import conjugate, multiply, to_rotation_vector
from ..algebra.timebase import ns_to_seconds
from ..errors import quoted
from ..estimators.attitude import (ALGORITHMS, Propagator, require_stamps_from_start,
                                   stamp_increments)
from ..imu.stream import ImuStream, MotionTruth, StreamBlock
from ..scoring.attitude_errors import attitude_error, tilt_and_yaw
from ..scoring.consistency import nees, NeesStatistics
from ..scoring.error_statistics import ErrorStatistics

if TYPE_CHECKING:
    from ..imu.front_end_output import FrontEnds

Array = NDArray[numpy.float64]

#: ``step(stamps_ns, dtheta, dv, mag) -> quaternions or (quaternions, covariances)``.
StepFunction = Callable[..., Any]
#: numpy dtype kinds of a user's outputs taken as numbers: integers and floats.
REAL_KINDS = 'iuf'
#: Largest departure of an estimate's norm from 1: the attitude is a unit quaternion, and
#: one of another norm is a mistake (float32 rounding is 1e-7).
UNIT_TOLERANCE = 1e-6


class _Builtin:
    """A built-in algorithm behind the estimator interface (estimates at its update ticks)."""

    def __init__(self, name: str, initial: Array, dt: float) -> None:
        self.propagator = Propagator(ALGORITHMS[name], initial, dt)
        self.last_stamp_ns = 0  # the initial attitude's: model time 0

    def __call__(self, first: int, measured: Array) -> Tuple[NDArray[numpy.int64], Array,
                                                             Optional[Array]]:
        updates = self.propagator.feed(measured)
        return updates.ticks, updates.quaternions, None

    def stamped(self, rates: Array, stamps_ns: NDArray[numpy.int64]
                ) -> Tuple[NDArray[numpy.int64], Array]:
        """
        Integrate delivered messages over their stamp intervals (:func:`stamp_increments`).

        :param rates: each message's measured rate, rad/s, (M, 3).
        :param stamps_ns: each message's stamp, int64 ns of model time, (M,).
        :returns: the messages completing an update (from 1, counted over the run) and the
            estimates there.
        """
        increments = stamp_increments(rates, stamps_ns, self.last_stamp_ns)
        if len(stamps_ns):
            self.last_stamp_ns = int(stamps_ns[-1])
        updates = self.propagator.feed(increments)
        return updates.ticks, updates.quaternions


class _User:
    """A user's step function, checked: a real unit quaternion (and covariance) per input."""

    def __init__(self, step: StepFunction, name: str, unit: str = 'tick') -> None:
        self.step = step
        self.name = name
        self.unit = unit  # what an estimate is of, in the messages: a tick or a message

    def __call__(self, first: int, stamps: NDArray[numpy.int64], dtheta: Array,
                 dv: Optional[Array], mag: Optional[Array]
                 ) -> Tuple[NDArray[numpy.int64], Array, Optional[Array]]:
        count = len(stamps)
        output = self.step(stamps, dtheta, dv, mag)
        covariances = None
        if isinstance(output, tuple):
            if len(output) != 2:
                raise EstimatorError(f'estimator {quoted(self.name)} returned a tuple of '
                                     f'{len(output)}; expected quaternions or (quaternions, '
                                     'covariances)')
            output, covariances = output
        quaternions = self._real('quaternions', output, (count, 4), f'one per {self.unit}')
        self._check_unit(first, quaternions)
        if covariances is not None:
            covariances = self._real('covariances', covariances, (count, 3, 3), '')
        ticks = numpy.arange(first, first + count, dtype=numpy.int64)
        return ticks, quaternions, covariances

    def _real(self, what: str, output: Any, shape: Tuple[int, ...], per: str) -> Array:
        """Return an output as float64, refusing other shapes and complex or other values."""
        values = numpy.asarray(output)
        if values.dtype.kind not in REAL_KINDS:
            # A cast would drop imaginary parts (or fail on objects) without a word.
            raise EstimatorError(f'estimator {quoted(self.name)} returned {what} of dtype '
                                 f'{values.dtype}; expected real numbers (float or integer)')
        if values.shape != shape:
            shown = ', '.join(map(str, shape))
            raise EstimatorError(f'estimator {quoted(self.name)} returned {what} of shape '
                                 f'{values.shape}; expected ({shown})' + (f', {per}' if per
                                                                          else ''))
        return values.astype(float, copy=False)

    def _check_unit(self, first: int, quaternions: Array) -> None:
        """Refuse a block with a quaternion that is not finite or not of unit norm."""
        with numpy.errstate(all='ignore'):
            deviations = numpy.abs(numpy.linalg.norm(quaternions, axis=1) - 1.0)
        bad = ~(deviations <= UNIT_TOLERANCE)  # NaN compares false: bad too
        if not bad.any():
            return
        index = int(numpy.argmax(bad))
        others = int(bad.sum()) - 1
        raise EstimatorError(
            f'estimator {quoted(self.name)} returned {quoted(quaternions[index].tolist())} at '
            f'{self.unit} {first + index}' + (f' (and {others} more in its block)' if others
                                              else '')
            + f'; expected finite unit quaternions, | |q| - 1 | <= {UNIT_TOLERANCE:g}')


def checkpoint_ticks(ticks: int, checkpoints: int) -> NDArray[numpy.int64]:
    """
    Return the checkpoint ticks of a run: ``k ticks // P`` for k = 1..P, distinct and >= 1.

    :param ticks: the run's ticks.
    :param checkpoints: P.
    """
    marks = numpy.arange(1, checkpoints + 1, dtype=numpy.int64) * ticks // checkpoints
    return numpy.unique(marks[marks >= 1])


class _Checkpoints:
    """The error angle and NEES of the latest estimate at or before each checkpoint tick."""

    def __init__(self, marks: NDArray[numpy.int64]) -> None:
        self.marks = marks
        self.angles = numpy.full(len(marks), numpy.nan)
        self.nees = numpy.full(len(marks), numpy.nan)
        self.last_angle = math.nan
        self.last_nees = math.nan
        self.filled = 0

    def add(self, end_tick: int, ticks: NDArray[numpy.int64], angles: Array,
            values: Array) -> None:
        """Fill the checkpoints up to ``end_tick`` (the block's last) from its estimates."""
        # The marks before this block were filled by the blocks before it.
        end = int(numpy.searchsorted(self.marks, end_tick, side='right'))
        for index in range(self.filled, end):
            position = numpy.searchsorted(ticks, self.marks[index], side='right') - 1
            if position >= 0:
                self.angles[index], self.nees[index] = angles[position], values[position]
            else:
                self.angles[index], self.nees[index] = self.last_angle, self.last_nees
        self.filled = end
        if len(ticks):
            self.last_angle, self.last_nees = float(angles[-1]), float(values[-1])


def _setup(spec: RunSpec, config: Any, initial: Array, errors: Any) -> Dict[str, Any]:
    """Return what a user's factory is called with (docs/montecarlo.md)."""
    return {'initial_attitude': initial.copy(), 'dt_ns': config.dt_ns,
            'dt': ns_to_seconds(config.dt_ns), 'gravity': config.modelled_gravity,
            'seed': spec.seed, 'options': dict(spec.estimator.options),
            'gyro_noise_density': tuple(errors.gyro.noise_density),
            'accel_noise_density': tuple(errors.accel.noise_density),
            'mag_noise_density': tuple(errors.mag.noise_density),
            'navigation': None if config.motion is None else config.description(0).navigation,
            'motion': spec.motion, 'grade': spec.grade,
            'timing': None if spec.timing is None else spec.timing.as_dict(),
            'front_end': json.loads(spec.front_end) if spec.front_end else None}


def compute_run(spec: RunSpec, resolve: Callable[[Mapping[str, Any]], Any]) -> RunResult:
    """
    Compute one run from its spec alone; a failure is returned as a ``failed`` row.

    The ticks come block by block from the model (exact), the sensor errors from the seed
    (counter-based draws, so a tick's error does not depend on the blocks); the estimator
    sees the measured increments and is scored against the exact truth.

    :param spec: the run.
    :param resolve: turns the motion's values into a configuration
        (:func:`quat_ref_node.parameters.resolve`).
    """
    start = time.perf_counter()
    row = first_fields(spec)
    try:
        result = _compute(spec, resolve, row)
    except Exception as error:  # a user's estimator may raise anything: the run fails alone
        row.update(status='failed', message=f'{type(error).__name__}: {error}')
        row.update(dict.fromkeys(METRICS, math.nan))
        result = RunResult(key=row['key'], row=row)
    elapsed = time.perf_counter() - start
    row.update(compute_s=elapsed, ticks_per_s=row['ticks'] / elapsed if elapsed > 0 else 0.0)
    return result


#: A run's estimator: a built-in algorithm or a user's step function.
Estimator = Union[_Builtin, _User]
#: A block's estimates: the ticks (or messages' samples) they are of, the truth they are
#: scored against and its stamps, the quaternions and the covariances (or None).
Estimates = Tuple[NDArray[numpy.int64], Array, NDArray[numpy.int64], Array, Optional[Array]]


def _on_ticks(block: StreamBlock, estimator: Estimator, dt_ns: int) -> Estimates:
    """Run the estimator on a block's ticks (the ideal timing); score at the ticks' ends."""
    measured = block.measured
    if isinstance(estimator, _Builtin):
        ticks, quaternions, covariances = estimator(block.first, measured.measured_increments)
    else:
        ticks, quaternions, covariances = estimator(
            block.first, block.truth.stamps_ns, measured.measured_increments,
            measured.measured_velocity_increments, measured.measured_magnetic_field)
    return (ticks, block.truth.quaternions[ticks - block.first], ticks * dt_ns, quaternions,
            covariances)


def _on_messages(block: StreamBlock, estimator: Estimator, before: int,
                 truth: MotionTruth) -> Estimates:
    """
    Run the estimator on a block's delivered messages; score each at its stamp.

    :param block: the block, with its ``delivered`` messages.
    :param estimator: a :class:`_Builtin` or :class:`_User`.
    :param before: the messages of the blocks before.
    :param truth: the stream's truth, for the attitude at the stamps.
    """
    delivered, measured = block.delivered, block.measured
    rows, stamps = delivered.rows, delivered.stamps_ns
    if isinstance(estimator, _Builtin):
        done, quaternions = estimator.stamped(measured.measured_rates[rows], stamps)
        covariances = None
    else:
        dv, mag = measured.measured_velocity_increments, measured.measured_magnetic_field
        done, quaternions, covariances = estimator(
            before + 1, stamps, measured.measured_increments[rows],
            None if dv is None else dv[rows], None if mag is None else mag[rows])
    index = done - before - 1
    stamps = stamps[index]
    require_stamps_from_start(stamps)
    return (delivered.samples[index], truth_at_stamps(truth, stamps), stamps, quaternions,
            covariances)


def truth_at_stamps(truth: MotionTruth, stamps_ns: NDArray[numpy.int64]) -> Array:
    """
    Return the IMU's exact attitude at stamps of model time (on the ticks, the ticks' bits).

    :param truth: the stream's truth (its model, timebase and navigation-grade motion).
    :param stamps_ns: the stamps, int64 ns, at or after model time 0.
    """
    t0_ns, dt_ns = truth.timebase.t0_ns, truth.timebase.dt_ns
    if truth.motion is not None:
        return truth.motion.truth_at_stamps(stamps_ns, t0_ns, dt_ns).imu_quaternion
    return truth.model.quaternion_at_stamps(stamps_ns, t0_ns, dt_ns)


def _compute(spec: RunSpec, resolve: Callable[[Mapping[str, Any]], Any],
             row: Dict[str, Any]) -> RunResult:
    from ..imu.error_model import ErrorModelSpec, ImuErrorModel

    config = resolve(dict(spec.motion_values))
    dt_ns = config.dt_ns
    ticks = run_ticks(spec.duration, dt_ns)
    row['ticks'] = ticks
    timebase = config.timebase(0)
    errors = ErrorModelSpec.from_dict({**json.loads(spec.errors), 'seed': spec.seed})
    timing = None if spec.timing is None else spec.timing.at(dt_ns, spec.seed)
    stream = ImuStream.of(config.model, timebase, config.modelled_gravity, config.motion,
                          ImuErrorModel(errors, timebase), config.magnetometer, timing,
                          front_end=_front_ends(spec.front_end))
    initial = stream.initial_truth().quaternions[0]
    if spec.estimator.builtin:
        estimator: Estimator = _Builtin(spec.estimator.builtin, initial, timebase.dt)
    else:
        factory = load_factory(spec.estimator.entry_point, spec.estimator.path)
        estimator = _User(factory(_setup(spec, config, initial, errors)), spec.estimator.name,
                          'tick' if timing is None else 'message')
    statistics = {part: ErrorStatistics() for part in ('angle', 'tilt', 'yaw')}
    nees_statistics = NeesStatistics()
    marks = checkpoint_ticks(ticks, spec.checkpoints)
    checkpoints = _Checkpoints(marks)
    estimates = messages = 0
    for block in stream.blocks(1, ticks, spec.block_size):
        if timing is None:
            scored = _on_ticks(block, estimator, dt_ns)
        else:
            scored = _on_messages(block, estimator, messages, stream.truth)
            messages += block.delivered.messages
        estimates += len(scored[0])
        values = _score(*scored[1:], statistics, nees_statistics)
        checkpoints.add(block.first + block.count - 1, scored[0], values[0], values[1])
    angle = statistics['angle'].summary()
    tilt = statistics['tilt'].split_summary() or {}
    yaw = statistics['yaw'].split_summary() or {}
    nees_summary = nees_statistics.summary()
    row.update(
        rms_rad=_or_nan(angle['rms_rad']), max_rad=_or_nan(angle['max_rad']),
        final_rad=_or_nan(angle['final_rad']),
        drift_rad_per_s=_or_nan(angle['drift_rate_rad_per_s']),
        tilt_rms_rad=_or_nan(tilt.get('rms_rad')), tilt_max_rad=_or_nan(tilt.get('max_rad')),
        tilt_final_rad=_or_nan(tilt.get('final_rad')),
        yaw_rms_rad=_or_nan(yaw.get('rms_rad')), yaw_max_rad=_or_nan(yaw.get('max_rad')),
        yaw_final_rad=_or_nan(yaw.get('final_rad')),
        nees_mean=_or_nan(None if nees_summary is None else nees_summary['mean']),
        nees_count=nees_statistics.count, estimates=estimates)
    return RunResult(key=row['key'], row=row,
                     checkpoint_times=ns_to_seconds(marks * dt_ns).tolist(),
                     checkpoint_angles=checkpoints.angles.tolist(),
                     checkpoint_nees=checkpoints.nees.tolist())


def _front_ends(front_end: str) -> Optional['FrontEnds']:
    """Return a grade's front ends of their JSON description, or None for ``''``."""
    if not front_end:
        return None
    from ..imu.front_end_output import FrontEnds
    return FrontEnds.from_description(json.loads(front_end))


def _or_nan(value: Optional[float]) -> float:
    return math.nan if value is None else float(value)


def _score(truth: Array, stamps: NDArray[numpy.int64], quaternions: Array,
           covariances: Optional[Array], statistics: Dict[str, ErrorStatistics],
           nees_statistics: NeesStatistics) -> Tuple[Array, Array]:
    """Add one block's estimates to the statistics; return their angles and NEES."""
    if len(stamps) == 0:
        return numpy.zeros(0), numpy.zeros(0)
    angles = numpy.linalg.norm(attitude_error(truth, quaternions), axis=1)
    tilt, yaw = tilt_and_yaw(truth, quaternions)
    statistics['angle'].add(stamps, angles)
    statistics['tilt'].add(stamps, tilt)
    statistics['yaw'].add(stamps, yaw)
    values = numpy.full(len(stamps), numpy.nan)
    if covariances is not None:
        # The covariance is about the reference axes: the error there is e o conj(truth).
        frame_errors = to_rotation_vector(multiply(quaternions, conjugate(truth)))
        values, reasons = nees(frame_errors, covariances)
        nees_statistics.add(values, reasons)
    return angles, values
