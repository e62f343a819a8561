"""The validated configuration of a virtual gyro, :class:`GyroConfig`, and :func:`resolve`."""

from dataclasses import dataclass, fields
from typing import Any, Dict, Mapping, Optional, TYPE_CHECKING

from .error_rows import error_spec
from .front_end_rows import front_end_settings
from .navigation_config import navigation_motion, navigation_settings
from .table import check_value, defaults, RATE_MULTIPLIER_SIM_ONLY
from .timing_rows import fault_settings, timing_settings
from .vibration_rows import vibration_settings
from .. import __version__
from ..core.algebra.timebase import MAX_STAMP_NS, NS_PER_S, ns_to_seconds, seconds_to_ns, Timebase
from ..core.errors import ParameterError, quoted
from ..core.imu.sensor_specs import ErrorModelSpec
from ..core.imu.stream import ImuStream
from ..core.motion.description import ModelDescription
from ..core.motion.models import make_model, ReferenceModel
from ..core.motion.navigation import IDENTITY, NavigationMotion
from ..core.motion.vibration import VibratedModel, vibration_of

if TYPE_CHECKING:
    from ..core.imu.error_model import ImuErrorModel
    from ..core.imu.faults import Faults
    from ..core.imu.front_end_output import FrontEnds
    from ..core.imu.sensor_timing import SensorTiming


@dataclass(frozen=True)
class GyroConfig:
    """
    The validated configuration of a virtual gyro.

    The fields have no defaults: :func:`resolve` fills them from the parameter table, whose rows
    hold the defaults (a field named as a row is that row's checked value).

    :param model: the reference model, built once by :func:`resolve` (with a vibration.*
        row set, a :class:`~quat_ref_node.core.motion.vibration.VibratedModel`).
    :param dt_ns: the tick length, ns.
    :param start_time_ns: the stamp of tick 0, ns, or -1 for "decide at start".
    :param gravity: g, m/s^2 (0 = not modelled).
    :param frame_id: the IMU frame.
    :param reference_frame_id: the truth frame.
    :param clock_mode: ``'wall'``, ``'sim'`` or ``'ros'`` (its row says what each does).
    :param rate_multiplier: the speed relative to real time, 0 = unthrottled; it applies only
        in sim mode (:data:`RATE_MULTIPLIER_SIM_ONLY`, :attr:`pacing_multiplier`).
    :param duration_ticks: the number of ticks to publish, 0 = forever.
    :param qos_reliability: ``'reliable'`` or ``'best_effort'``.
    :param qos_depth: the QoS depth.
    :param wait_for_subscribers: the node waits for this many imu/data_raw subscribers.
    :param backpressure: sim mode: hold every tick until reliable subscribers acknowledge it.
    :param linger_s: how long the node waits at the end for acknowledgements, s.
    :param publish_tf: the node also publishes the truth as a transform on /tf.
    :param errors: the sensor-error model (ideal: the measurement is the exact truth).
    :param publish_pose: the node publishes truth/pose.
    :param motion: the navigation-grade motion (Earth rate, translation, lever arm, mounting,
        magnetic field) around ``model``, or None when every part of it is off: the body
        pivots in place and every value is the plain model's.
    :param body_frame_id: the body frame (odometry, and /tf with a lever arm or mounting).
    :param magnetometer: publish imu/mag.
    :param publish_odometry: publish truth/odometry.
    :param timing: the sensor's clock, stamps and delivery (docs/timing.md), or None: the
        ideal timing, each sample on its tick, stamped exactly, handed over once.
    :param timing_preset: the timing.preset it started from.
    :param faults: the sensor's faults (docs/timing.md §9), or None.
    :param front_end: the sensors' band-limited front ends (docs/front_end.md), or None.
    """

    model: ReferenceModel
    dt_ns: int
    start_time_ns: int
    gravity: float
    frame_id: str
    reference_frame_id: str
    clock_mode: str
    rate_multiplier: float
    duration_ticks: int
    qos_reliability: str
    qos_depth: int
    wait_for_subscribers: int
    backpressure: bool
    linger_s: float
    publish_tf: bool
    errors: ErrorModelSpec
    publish_pose: bool
    motion: Optional[NavigationMotion]
    body_frame_id: str
    magnetometer: bool
    publish_odometry: bool
    timing: Optional['SensorTiming']
    timing_preset: str
    faults: Optional['Faults']
    front_end: Optional['FrontEnds']

    @property
    def body_transform(self) -> bool:
        """Return True when the IMU is offset or turned in the body: /tf carries the body."""
        return self.motion is not None and (any(self.motion.lever_arm)
                                            or tuple(self.motion.mounting) != IDENTITY)

    @property
    def model_name(self) -> str:
        """Return the model's name."""
        return self.model.name

    @property
    def model_parameters(self) -> Dict[str, float]:
        """Return the model's own parameters."""
        return self.model.parameters()

    @property
    def pacing_multiplier(self) -> float:
        """Return the speed of the steady-clock pacing: rate_multiplier in sim mode, else 1."""
        return self.rate_multiplier if self.refused_change('rate_multiplier') is None else 1.0

    def refused_change(self, name: str) -> Optional[str]:
        """
        Return why a running node refuses a new value of ``name``, or None if it takes it.

        :param name: a writable parameter (rclpy refuses the read-only ones itself).
        """
        if name == 'rate_multiplier' and self.clock_mode != 'sim':
            return RATE_MULTIPLIER_SIM_ONLY
        return None

    def require_ideal_timing(self, user: str) -> None:
        """
        Refuse a sensor timing where it is not built yet: it would be ignored there.

        :param user: who asks (``the live node``, ``quat_ref bench``), for the message.
        :raises ParameterError: naming timing.preset, with what runs the timing instead.
        """
        if self.timing is None:
            return
        raise ParameterError(
            'timing.preset', self.timing_preset,
            f"ideal, with every timing.* unset, in {user}: the sensor's timing is not built "
            'there yet; quat_ref bag and quat_ref increments write runs with it')

    def check_first_stamp(self, t0_ns: int) -> None:
        """
        Refuse a timing whose stamps would fall before the epoch: no ROS message holds them.

        The true instants, the sensor's counts and the arrivals are at or after model time 0,
        so the stamps are at or after ``t0 + time_offset_ns``.

        :param t0_ns: the stamp of tick 0, ns (-1: decided at start; checked then).
        :raises ParameterError: naming timing.time_offset_ns, with the least it may be.
        """
        if self.timing is None or t0_ns < 0:
            return
        offset = self.timing.stamps.time_offset_ns
        if t0_ns + offset < 0:
            raise ParameterError('timing.time_offset_ns', offset, f'at least {-t0_ns} ns for a '
                                 f'run whose tick 0 is stamped {t0_ns} ns (start_time_ns): '
                                 'a stamp before the epoch does not fit a ROS message')

    @property
    def lossless(self) -> bool:
        """Return True when the node holds ticks for reliable subscribers (sim mode)."""
        return (self.backpressure and self.clock_mode == 'sim'
                and self.qos_reliability == 'reliable')

    @property
    def modelled_gravity(self) -> Optional[float]:
        """
        Return g for the core's specific force, or None when gravity is 0.

        None makes the messages carry exact zeros (0 g would give signed zeros).
        """
        return self.gravity if self.gravity > 0.0 else None

    def description(self, t0_ns: int) -> ModelDescription:
        """
        Return the description of this configuration started at ``t0_ns``.

        :param t0_ns: the stamp of tick 0, ns.
        """
        return ModelDescription(model=self.model_name, parameters=self.model_parameters,
                                dt_ns=self.dt_ns, t0_ns=t0_ns, gravity=self.gravity,
                                frame_id=self.frame_id,
                                reference_frame_id=self.reference_frame_id,
                                package_version=__version__,
                                navigation=None if self.motion is None
                                else navigation_settings(self.motion),
                                body_frame_id=None if self.motion is None
                                else self.body_frame_id,
                                timing=None if self.timing is None else self.timing.values(),
                                faults=None if self.faults is None
                                else self.faults.description(),
                                front_end=None if self.front_end is None
                                else self.front_end.description(),
                                vibration=vibration_of(self.model))

    def error_model(self) -> Optional['ImuErrorModel']:
        """
        Return the sensor-error pipeline at this tick length, or None with ``error_model: none``.

        ``custom`` with every term off is a pipeline without stages: the measurement is the
        truth, bit for bit, and the error topics and description are still published.
        """
        if self.errors.error_model == 'none':
            return None
        # Imported here: the pipeline needs scipy, which the quat_ref parser must not load.
        from ..core.imu.error_model import ImuErrorModel
        return ImuErrorModel(self.errors, Timebase(self.dt_ns))

    def imu_stream(self, t0_ns: int = 0) -> 'ImuStream':
        """
        Return the measured IMU of this configuration, started at ``t0_ns``.

        :param t0_ns: the stamp of tick 0, ns (see :meth:`ImuStream.starting_at`).
        """
        return ImuStream.of(self.model, self.timebase(t0_ns), self.modelled_gravity,
                            self.motion, self.error_model(), self.magnetometer, self.timing,
                            self.faults, self.front_end)

    def timebase(self, t0_ns: int) -> Timebase:
        """
        Return the tick timing for a start at ``t0_ns``.

        :param t0_ns: the stamp of tick 0, ns.
        """
        return Timebase(self.dt_ns, t0_ns)


def resolve(values: Mapping[str, Any]) -> GyroConfig:
    """
    Validate a full set of values, cross-field rules included, into a :class:`GyroConfig`.

    Missing names take their defaults.

    :param values: parameter values by name.
    :raises ParameterError: naming the first bad parameter, its value and the allowed range.
    """
    merged = defaults()
    merged.update(values)
    checked = {name: check_value(name, value) for name, value in merged.items()}
    model = make_model(checked['model'], checked)  # cross-field: eta^2 + xi^2 = 1, ...
    vibration, preset_rows = vibration_settings(checked)
    if vibration is not None:
        model = VibratedModel(model, vibration)
        checked.update(preset_rows)
    dt_ns = seconds_to_ns('dt', checked['dt'])
    duration_ticks = round(checked['duration'] * NS_PER_S / dt_ns)
    if checked['duration'] > 0.0 and duration_ticks < 1:
        raise ParameterError('duration', checked['duration'], '0 (forever) or at least one '
                             f'tick (dt = {quoted(ns_to_seconds(dt_ns))} s)')
    check_last_stamp(checked['start_time_ns'], duration_ticks, dt_ns)
    derived = {'model': model, 'dt_ns': dt_ns, 'duration_ticks': duration_ticks,
               'linger_s': checked['linger'], 'motion': navigation_motion(model, checked),
               'errors': error_spec(checked), 'timing': timing_settings(checked, dt_ns),
               'timing_preset': checked['timing.preset'], 'faults': fault_settings(checked),
               'front_end': front_end_settings(checked, dt_ns)}
    named = {field.name: checked[field.name] for field in fields(GyroConfig)
             if field.name not in derived}
    config = GyroConfig(**derived, **named)
    config.check_first_stamp(config.start_time_ns)
    return config


def check_last_stamp(t0_ns: int, ticks: int, dt_ns: int) -> None:
    """
    Refuse a run whose last stamp ``t0 + ticks dt`` would not fit a ROS message.

    :param t0_ns: the stamp of tick 0 (-1: decided at start; checked then).
    :param ticks: the number of ticks (0: forever; then only t0 is checked).
    :param dt_ns: the tick length, ns.
    :raises ParameterError: naming start_time_ns or duration, with the limit.
    """
    if t0_ns < 0:
        return
    last_ns = t0_ns + ticks * dt_ns
    if last_ns <= MAX_STAMP_NS:
        return
    if ticks == 0 or t0_ns > MAX_STAMP_NS:
        raise ParameterError('start_time_ns', t0_ns, f'at most {MAX_STAMP_NS} (the latest stamp '
                             'a ROS message holds: int32 seconds)')
    longest_s = ns_to_seconds((MAX_STAMP_NS - t0_ns) // dt_ns * dt_ns)
    raise ParameterError('duration', ns_to_seconds(ticks * dt_ns),
                         f'at most {quoted(longest_s)} s from start_time_ns {t0_ns}: the last '
                         f'stamp must fit a ROS message (at most {MAX_STAMP_NS} ns, int32 '
                         'seconds)')
