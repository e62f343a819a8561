"""
The one module that turns core arrays into ROS messages and back (no rclpy here).

What the virtual gyro publishes is serialized many messages at once (CDR rows, for the node and
for bags alike); estimates are read from message objects.

Quaternion order is converted only through :func:`quat_ref_node.core.algebra.rotation.to_xyzw` and
:func:`quat_ref_node.core.algebra.rotation.from_xyzw`.
"""

from dataclasses import dataclass, fields, replace
import functools
import importlib
from typing import (Dict, Iterable, Iterator, List, Mapping, Optional, Sequence, Tuple,
                    TYPE_CHECKING, Union)

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Quaternion, Vector3Stamped
import numpy
from numpy.typing import NDArray

from . import cdr
from .time_order import TimedRows
from .topics import (DESCRIPTION_TOPICS, ERROR_ONLY_TOPICS, MAGNETOMETER_TOPICS, SAMPLE_TOPICS,
                     STATIC_TOPICS, TICK_TOPICS)
from ..core.algebra.rotation import from_xyzw, to_xyzw
from ..core.algebra.timebase import NS_PER_S
from ..core.diagnostics import Status
from ..core.motion.description import ModelDescription
from ..core.motion.ticks import TickBlock
from ..parameters import GyroConfig

if TYPE_CHECKING:  # the error model needs scipy: loaded only when errors are on
    from ..core.imu.error_model import ErrorModelDescription, MeasuredBlock
    from ..core.imu.stream import StreamBlock

#: The source of every truth/imu_time message: its time_ref is the sample's true instant.
TRUE_INSTANT_SOURCE = 'quat_ref_node true instant'


@dataclass(frozen=True)
class NavigationOutput:
    """
    What the navigation topics of a run need besides the ticks' truth.

    :param body_frame_id: the body frame.
    :param magnetometer: publish imu/mag.
    :param odometry: publish truth/odometry.
    :param body_transform: the IMU has a lever arm or a mounting: /tf carries the body, and
        /tf_static the body -> IMU transform.
    :param lever_arm: the IMU's position in the body frame, m.
    :param mounting: the IMU's orientation in the body frame, scalar first.
    """

    body_frame_id: str
    magnetometer: bool
    odometry: bool
    body_transform: bool
    lever_arm: Tuple[float, float, float]
    mounting: Tuple[float, float, float, float]

    @classmethod
    def of(cls, config: GyroConfig) -> Optional['NavigationOutput']:
        """
        Return the navigation output of a configuration, or None when navigation is off.

        :param config: the configuration.
        """
        if config.motion is None:
            return None
        return cls(config.body_frame_id, config.magnetometer, config.publish_odometry,
                   config.body_transform, tuple(config.motion.lever_arm),
                   tuple(config.motion.mounting))


def published_topic_keys(clock: bool, errors: bool, tf: bool = False,
                         navigation: Optional[NavigationOutput] = None,
                         timing: bool = False, front_end: bool = False,
                         temperature: bool = False) -> Tuple[str, ...]:
    """
    Return the keys of a run's topics: descriptions, static transform, per-tick topics in order.

    ``/diagnostics`` is not among them: it is the live node's, once a second, never in a bag.

    :param clock: sim mode (and bags): ``/clock`` is published.
    :param errors: the sensor-error model is on: its truth and description are published.
    :param tf: the truth also goes out as a transform on ``/tf`` (bags; the node with
        publish_tf).
    :param navigation: the navigation output (imu/mag, truth/odometry, /tf_static), or None;
        with sensor errors its magnetometer adds truth/mag and truth/mag_bias.
    :param timing: a sensor timing is on: truth/imu_time is published.
    :param front_end: a front end is on: truth/imu_front_end is published.
    :param temperature: with sensor errors, a temperature is measured: imu/temperature is
        published.
    """
    magnetometer = navigation is not None and navigation.magnetometer
    wanted = {'clock': clock, 'tf': tf, 'imu_time': timing, 'front_end': front_end,
              'temperature': temperature,
              **dict.fromkeys(MAGNETOMETER_TOPICS, magnetometer),
              'odometry': navigation is not None and navigation.odometry,
              'tf_static': tf and navigation is not None and navigation.body_transform}
    return tuple(key for key in DESCRIPTION_TOPICS + STATIC_TOPICS + TICK_TOPICS
                 if wanted.get(key, True) and (errors or key not in ERROR_ONLY_TOPICS))


def sensor_topics(config: GyroConfig) -> Dict[str, bool]:
    """
    Return the flags of :func:`published_topic_keys` for the sensor's optional topics.

    ``timing``: a sensor timing; ``front_end``: a front end; ``temperature``: sensor errors
    with a temperature a simulated sensor has coefficients for (``TemperatureSpec.is_measured``).

    :param config: the configuration.
    """
    temperature = None if config.errors.error_model == 'none' else config.errors.temperature
    accelerometer = config.modelled_gravity is not None or config.motion is not None
    return {'timing': config.timing is not None, 'front_end': config.front_end is not None,
            'temperature': temperature is not None and temperature.is_measured(accelerometer)}


#: orientation_covariance of a raw gyro stream: element 0 = -1 means "not provided".
ORIENTATION_NOT_PROVIDED = (-1.0,) + (0.0,) * 8
#: All zeros means "covariance unknown": the values are exact, there is no noise model.
COVARIANCE_UNKNOWN = (0.0,) * 9


def message_class(type_name: str) -> type:
    """
    Return the Python class of a ROS message type such as ``'sensor_msgs/msg/Imu'``.

    :param type_name: ``package/msg/Name``, as in :data:`TOPICS`.
    """
    package, _, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def time_from_ns(stamp_ns: int) -> Time:
    """
    Return a builtin_interfaces/Time for an integer-ns stamp (no float on the way).

    :param stamp_ns: ns since the epoch, >= 0.
    """
    seconds, nanoseconds = divmod(int(stamp_ns), NS_PER_S)
    return Time(sec=seconds, nanosec=nanoseconds)


def ns_from_time(stamp: Time) -> int:
    """
    Return the integer-ns value of a builtin_interfaces/Time.

    :param stamp: the message stamp.
    """
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def quaternion_from_message(message: Quaternion) -> NDArray[numpy.float64]:
    """
    Return the scalar-first quaternion of a geometry_msgs/Quaternion.

    :param message: the message.
    """
    return from_xyzw([message.x, message.y, message.z, message.w])


# --- What the virtual gyro publishes, serialized many messages at once (no message objects).

def quaternion_xyzw_default() -> Tuple[float, float, float, float]:
    """Return the (x, y, z, w) of a default-constructed geometry_msgs/Quaternion (identity)."""
    default = Quaternion()
    return (default.x, default.y, default.z, default.w)


def serialized_imu_rows(stamps_ns: NDArray[numpy.int64], rates: NDArray[numpy.float64],
                        specific_force: Optional[NDArray[numpy.float64]], frame_id: str,
                        variances: Optional[Mapping[str, Sequence[float]]] = None
                        ) -> NDArray[numpy.uint8]:
    """
    Return the CDR bytes of a raw-gyro sensor_msgs/Imu per tick, one row each.

    angular_velocity is a mean rate over the tick (increment / dt); linear_acceleration a mean
    specific force (zeros when it is None: gravity off); orientation is not provided
    (orientation_covariance[0] = -1). The covariances are all zero, which means "unknown", or
    carry the white-noise variances on their diagonals. The stamp is the tick's end.

    :param stamps_ns: the ticks' stamps, ns.
    :param rates: mean body rates, rad/s, (N, 3).
    :param specific_force: mean specific forces, m/s^2, (N, 3), or None.
    :param frame_id: the body frame.
    :param variances: ``{'gyro': (x, y, z), 'accel': (x, y, z)}`` diagonals (a sensor
        missing or None: unknown), or None.
    """
    sec, nanosec = cdr.split_stamps(stamps_ns)
    force = 0.0 if specific_force is None else specific_force
    gyro, accel = (COVARIANCE_UNKNOWN if variances is None or variances.get(sensor) is None
                   else tuple(numpy.diag(variances[sensor]).ravel().tolist())
                   for sensor in ('gyro', 'accel'))
    return cdr.imu_layout(frame_id).encode(len(sec), {
        'stamp_sec': sec, 'stamp_nanosec': nanosec,
        'orientation': quaternion_xyzw_default(),
        'orientation_covariance': ORIENTATION_NOT_PROVIDED,
        'angular_velocity': rates, 'angular_velocity_covariance': gyro,
        'linear_acceleration': force, 'linear_acceleration_covariance': accel})


def serialized_imu_estimates(stamps_ns: NDArray[numpy.int64], quaternions: NDArray[numpy.float64],
                             rates: NDArray[numpy.float64], forces: NDArray[numpy.float64],
                             frame_id: str) -> NDArray[numpy.uint8]:
    """
    Return the CDR bytes of an attitude filter's sensor_msgs/Imu, one row each.

    As imu_filter_madgwick publishes it: the input's stamp, frame, rate and force, with the
    estimated orientation (IMU -> reference); every covariance all zeros ("unknown").

    :param stamps_ns: the input messages' stamps, ns.
    :param quaternions: the estimates, (N, 4), scalar first.
    :param rates: the input's angular velocities, rad/s, (N, 3).
    :param forces: the input's linear accelerations, m/s^2, (N, 3).
    :param frame_id: the input's frame.
    """
    sec, nanosec = cdr.split_stamps(stamps_ns)
    return cdr.imu_layout(frame_id).encode(len(sec), {
        'stamp_sec': sec, 'stamp_nanosec': nanosec, 'orientation': to_xyzw(quaternions),
        'orientation_covariance': COVARIANCE_UNKNOWN,
        'angular_velocity': rates, 'angular_velocity_covariance': COVARIANCE_UNKNOWN,
        'linear_acceleration': forces, 'linear_acceleration_covariance': COVARIANCE_UNKNOWN})


def serialized_imu_estimate(stamp_ns: int, quaternion: NDArray[numpy.float64],
                            rate: NDArray[numpy.float64], force: NDArray[numpy.float64],
                            frame_id: str) -> bytes:
    """
    Return the CDR bytes of one estimate of :func:`serialized_imu_estimates` (the live node's).

    :param stamp_ns: the input message's stamp, ns.
    :param quaternion: the estimate, scalar first.
    :param rate: the input's angular velocity, rad/s.
    :param force: the input's linear acceleration, m/s^2.
    :param frame_id: the input's frame.
    """
    return serialized_imu_estimates(numpy.array([stamp_ns], dtype=numpy.int64),
                                    numpy.asarray(quaternion, dtype=float)[None, :],
                                    numpy.asarray(rate, dtype=float)[None, :],
                                    numpy.asarray(force, dtype=float)[None, :],
                                    frame_id)[0].tobytes()


#: A measured IMU message's stamp (ns), frame, mean rate (rad/s) and mean force (m/s^2).
ImuReading = Tuple[int, str, NDArray[numpy.float64], NDArray[numpy.float64]]


def imu_reading(message: object) -> ImuReading:
    """
    Return the stamp, frame, angular velocity and linear acceleration of a sensor_msgs/Imu.

    The values are returned as given, unchecked (the estimator node checks them).

    :param message: the message (rclpy or rosbags).
    """
    return (ns_from_time(message.header.stamp), str(message.header.frame_id),
            numpy.array(field_values(message, ('angular_velocity',)), dtype=float),
            numpy.array(field_values(message, ('linear_acceleration',)), dtype=float))


def serialized_imu(block: TickBlock, frame_id: str) -> NDArray[numpy.uint8]:
    """
    Return the rows of the exact sensor_msgs/Imu of each tick of ``block`` (no sensor errors).

    The exact mean rate and specific force, covariances unknown (the values carry no noise).

    :param block: the ticks.
    :param frame_id: the body frame.
    """
    return serialized_imu_rows(block.stamps_ns, block.rates, block.specific_force, frame_id)


def serialized_errors(measured: 'MeasuredBlock', frame_id: str,
                      variances: Mapping[str, Sequence[float]]
                      ) -> Dict[str, NDArray[numpy.uint8]]:
    """
    Return the rows of the topics that change with sensor errors: imu, truth_imu, imu_bias, ...

    ``imu/data_raw`` carries the measurement with the white-noise variances, ``truth/imu`` the
    exact values (what ``imu/data_raw`` carries without errors), ``truth/imu_bias`` the
    tick-mean bias injected: gyro in angular_velocity, accelerometer in linear_acceleration.
    With a temperature (``measured.temperature``) also ``imu/temperature``: the tick-mean
    temperature as the sensor's reading, variance 0 (unknown: it is exact).
    Without gravity only the gyro is simulated: the accelerometer's values are zeros and its
    covariance unknown. With a simulated magnetometer (a measured field in the block) also
    mag, truth_mag and mag_bias: ``imu/mag`` the measured field with its white-noise variance,
    ``truth/mag`` the exact field, ``truth/mag_bias`` the tick-mean offset injected.

    :param measured: the ticks' truth, measurement and bias.
    :param frame_id: the IMU frame.
    :param variances: the white-noise variance diagonals of the rate and the force (and of
        the field: key ``mag``).
    """
    stamps = measured.stamps_ns
    imu_variances = {'gyro': variances['gyro']}
    if measured.measured_specific_force is not None:
        imu_variances['accel'] = variances['accel']
    rows = {
        'imu': serialized_imu_rows(stamps, measured.measured_rates,
                                   measured.measured_specific_force, frame_id, imu_variances),
        'truth_imu': serialized_imu_rows(stamps, measured.true_rates,
                                         measured.true_specific_force, frame_id),
        'imu_bias': serialized_imu_rows(stamps, measured.gyro_bias_mean_rate,
                                        measured.accel_bias_mean_force, frame_id)}
    if measured.temperature is not None:
        sec, nanosec = cdr.split_stamps(stamps)
        rows['temperature'] = cdr.temperature_layout(frame_id).encode(len(sec), {
            'stamp_sec': sec, 'stamp_nanosec': nanosec, 'temperature': measured.temperature,
            'variance': 0.0})
    if measured.measured_magnetic_field is not None:
        rows.update(
            mag=serialized_magnetic_field_rows(stamps, measured.measured_magnetic_field,
                                               frame_id, variances['mag']),
            truth_mag=serialized_magnetic_field_rows(stamps, measured.true_magnetic_field,
                                                     frame_id),
            mag_bias=serialized_magnetic_field_rows(stamps, measured.mag_bias_mean_field,
                                                    frame_id))
    return rows


def serialized_sensor(block: 'StreamBlock', frame_id: str,
                      variances: Optional[Mapping[str, Sequence[float]]]
                      ) -> Optional[Dict[str, NDArray[numpy.uint8]]]:
    """
    Return the rows of a block's sensor topics on the ticks (the ideal timing), or None.

    With sensor errors :func:`serialized_errors`' rows; with a front end also
    ``truth/imu_front_end``: its exact noiseless output (``block.front_end``), covariances
    unknown, stamped as ``imu/data_raw``. A sensor without a front end carries its true mean
    there. None: neither, the exact values of the ticks.

    :param block: the stream's block.
    :param frame_id: the IMU frame.
    :param variances: with sensor errors, the white-noise variance diagonals, else None.
    """
    rows = ({} if block.measured is None
            else serialized_errors(block.measured, frame_id, variances))
    front_end = block.front_end
    if front_end is not None:
        rows['front_end'] = serialized_imu_rows(front_end.stamps_ns, front_end.rates,
                                                front_end.specific_force, frame_id)
    return rows or None


def serialized_magnetic_field_rows(stamps_ns: NDArray[numpy.int64],
                                   field: NDArray[numpy.float64], frame_id: str,
                                   variances: Optional[Sequence[float]] = None
                                   ) -> NDArray[numpy.uint8]:
    """
    Return the CDR bytes of a sensor_msgs/MagneticField per tick, one row each.

    The exact tick-mean field carries covariance all zeros ("unknown": no noise model); a
    measured field (sensor errors) carries its white-noise variances on the diagonal.

    :param stamps_ns: the ticks' stamps, ns.
    :param field: the mean magnetic field over each tick, IMU frame, T, (N, 3).
    :param frame_id: the IMU frame.
    :param variances: the (x, y, z) variance diagonal, T^2, or None (unknown).
    """
    sec, nanosec = cdr.split_stamps(stamps_ns)
    covariance = (COVARIANCE_UNKNOWN if variances is None
                  else tuple(numpy.diag(variances).ravel().tolist()))
    return cdr.magnetic_field_layout(frame_id).encode(len(sec), {
        'stamp_sec': sec, 'stamp_nanosec': nanosec, 'magnetic_field': field,
        'magnetic_field_covariance': covariance})


def serialized_odometry(block: TickBlock, reference_frame_id: str,
                        body_frame_id: str) -> NDArray[numpy.uint8]:
    """
    Return the CDR bytes of the body's true nav_msgs/Odometry at each tick, one row each.

    REP-105: the pose is the body reference point's position and the body's attitude in the
    reference frame (header frame), the twist its linear velocity and its angular velocity
    relative to the reference frame, both in the body frame (child frame). Covariances are all
    zero: the values are exact.

    :param block: the ticks, with their navigation truth.
    :param reference_frame_id: the header frame.
    :param body_frame_id: the child frame.
    """
    states = block.navigation
    sec, nanosec = cdr.split_stamps(block.stamps_ns)
    return cdr.odometry_layout(reference_frame_id, body_frame_id).encode(len(sec), {
        'stamp_sec': sec, 'stamp_nanosec': nanosec, 'position': states.position,
        'orientation': to_xyzw(states.body_quaternion), 'pose_covariance': 0.0,
        'linear': states.body_velocity, 'angular': states.body_angular_velocity,
        'twist_covariance': 0.0})


def serialized_static_tf(stamp_ns: int, navigation: NavigationOutput,
                         frame_id: str) -> bytes:
    """
    Return the CDR bytes of the fixed body -> IMU transform, for /tf_static.

    The tf2_msgs/TFMessage holds one transform from the body frame (parent) to the IMU frame
    (child): translation the lever arm, rotation the mounting (the IMU's orientation in the
    body), as a tf2 static broadcaster sends it once.

    :param stamp_ns: its stamp (t0), ns.
    :param navigation: the navigation output (body frame, lever arm, mounting).
    :param frame_id: the IMU frame.
    """
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    return bytes(cdr.tf_message_layout(navigation.body_frame_id, frame_id).encode(1, {
        'stamp_sec': sec, 'stamp_nanosec': nanosec,
        'translation': navigation.lever_arm,
        'rotation': to_xyzw(navigation.mounting)})[0])


def serialized_truth(stamps_ns: NDArray[numpy.int64], quaternions: NDArray[numpy.float64],
                     reference_frame_id: str,
                     positions: Optional[NDArray[numpy.float64]] = None
                     ) -> Tuple[NDArray[numpy.uint8], NDArray[numpy.uint8]]:
    """
    Return the CDR bytes of the true attitude at many stamps: (orientations, poses).

    Each geometry_msgs/QuaternionStamped and geometry_msgs/PoseStamped carries the attitude of
    the IMU in the reference frame; the pose's position is the IMU's (zero without
    navigation).

    :param stamps_ns: the stamps, ns.
    :param quaternions: the true attitudes, (N, 4), scalar first.
    :param reference_frame_id: the reference frame.
    :param positions: the IMU's positions, (N, 3), m, or None (zero).
    """
    sec, nanosec = cdr.split_stamps(stamps_ns)
    xyzw = to_xyzw(quaternions)
    stamp = {'stamp_sec': sec, 'stamp_nanosec': nanosec}
    count = len(xyzw)
    orientation = cdr.quaternion_stamped_layout(reference_frame_id).encode(
        count, {**stamp, 'quaternion': xyzw})
    pose = cdr.pose_stamped_layout(reference_frame_id).encode(
        count, {**stamp, 'position': 0.0 if positions is None else positions,
                'orientation': xyzw})
    return orientation, pose


def serialized_tf(stamps_ns: NDArray[numpy.int64], quaternions: NDArray[numpy.float64],
                  frame_id: str, reference_frame_id: str,
                  translations: Optional[NDArray[numpy.float64]] = None
                  ) -> NDArray[numpy.uint8]:
    """
    Return the CDR bytes of the true attitude as a transform at many stamps, one row each.

    Each tf2_msgs/TFMessage holds one geometry_msgs/TransformStamped from the reference frame
    (parent, header frame) to the body frame (child): its rotation is the attitude (body ->
    reference: the body's orientation in the reference frame, as tf2 reads a transform), its
    translation the body's position (zero without navigation).

    :param stamps_ns: the stamps, ns.
    :param quaternions: the true attitudes, (N, 4), scalar first.
    :param frame_id: the body frame, the transform's child.
    :param reference_frame_id: the reference frame, its parent.
    :param translations: the child's positions, (N, 3), m, or None (zero).
    """
    sec, nanosec = cdr.split_stamps(stamps_ns)
    xyzw = to_xyzw(quaternions)
    return cdr.tf_message_layout(reference_frame_id, frame_id).encode(len(xyzw), {
        'stamp_sec': sec, 'stamp_nanosec': nanosec,
        'translation': 0.0 if translations is None else translations, 'rotation': xyzw})


def serialized_clock(stamps_ns: NDArray[numpy.int64]) -> NDArray[numpy.uint8]:
    """
    Return the CDR bytes of a rosgraph_msgs/Clock at each of many stamps, one row each.

    :param stamps_ns: the stamps, ns.
    """
    sec, nanosec = cdr.split_stamps(stamps_ns)
    return cdr.clock_layout().encode(len(sec), {'clock_sec': sec, 'clock_nanosec': nanosec})


def serialized_ticks(stamps_ns: NDArray[numpy.int64], quaternions: NDArray[numpy.float64],
                     block: Optional[TickBlock], frame_id: str, reference_frame_id: str,
                     clock: bool, errors: Optional[Mapping[str, NDArray[numpy.uint8]]] = None,
                     tf: bool = False, navigation: Optional[NavigationOutput] = None
                     ) -> List[Tuple[str, NDArray[numpy.uint8]]]:
    """
    Return what the virtual gyro sends per tick, in :data:`TICK_TOPICS` order, many ticks at once.

    The node publishes these rows and ``quat_ref bag`` writes them, so both carry the same
    messages in the same order.

    :param stamps_ns: the ticks' stamps, ns.
    :param quaternions: the true attitudes there, (N, 4), scalar first.
    :param block: the ticks' increments and forces, or None for tick 0 (truth only, no IMU);
        with navigation the ticks' truth, for tick 0 that of
        :func:`quat_ref_node.core.motion.ticks.initial_truth` (no increments: no IMU).
    :param frame_id: the IMU frame of the IMU messages (and the child frame of /tf, unless the
        IMU has a lever arm or a mounting: then /tf carries the body).
    :param reference_frame_id: the reference frame of the truth messages.
    :param clock: include ``/clock`` (sim mode).
    :param errors: with sensor errors or a front end, the rows of :func:`serialized_sensor` of
        the block; a row set it holds replaces the exact one (``'mag'``: a measured
        magnetometer).
    :param tf: include ``/tf`` (bags; the node with publish_tf).
    :param navigation: the navigation output: the block's navigation truth goes on imu/mag,
        truth/odometry, the poses and /tf; None: the plain model's topics.
    :returns: ``(topic key, CDR rows)`` pairs, one row per tick.
    """
    states = None if navigation is None or block is None else block.navigation
    positions = None if states is None else block.imu_position
    orientation, pose = serialized_truth(stamps_ns, quaternions, reference_frame_id, positions)
    rows = {'clock': serialized_clock(stamps_ns) if clock else None,
            'orientation': orientation, 'pose': pose}
    if tf and states is not None and navigation.body_transform:
        rows['tf'] = serialized_tf(stamps_ns, states.body_quaternion, navigation.body_frame_id,
                                   reference_frame_id, states.position)
    elif tf:
        rows['tf'] = serialized_tf(stamps_ns, quaternions, frame_id, reference_frame_id,
                                   positions)
    if states is not None and navigation.odometry:
        rows['odometry'] = serialized_odometry(block, reference_frame_id,
                                               navigation.body_frame_id)
    has_imu = block is not None and len(block.increments) > 0
    if has_imu and states is not None and navigation.magnetometer:
        rows['mag'] = serialized_magnetic_field_rows(stamps_ns, states.mean_magnetic_field,
                                                     frame_id)
    rows.update(errors or {})
    if has_imu and 'imu' not in rows:
        rows['imu'] = serialized_imu(block, frame_id)
    return [(key, rows[key]) for key in TICK_TOPICS if rows.get(key) is not None]


def serialized_samples(block: 'StreamBlock', t0_ns: int, frame_id: str,
                       variances: Optional[Mapping[str, Sequence[float]]] = None,
                       navigation: Optional[NavigationOutput] = None
                       ) -> Tuple[NDArray[numpy.int64], List[Tuple[str, NDArray[numpy.uint8]]]]:
    """
    Return the sensor's messages of a block with a sensor timing: delivery times and rows.

    One row per message the driver hands over (``block.delivered``), in order, on the
    topics of :data:`SAMPLE_TOPICS` this run has: the values of its sample, stamped as the
    driver stamps it (``truth/imu_front_end`` too: the front end's output of the sample), and
    on ``truth/imu_time`` the stamp with the sample's true instant.

    :param block: the stream's block, with its delivered messages.
    :param t0_ns: the stamp of model time 0, ns.
    :param frame_id: the IMU frame.
    :param variances: with sensor errors, the white-noise variance diagonals (of
        ``ImuErrorModel.covariance_diagonals``); None: the exact values.
    :param navigation: the navigation output (its magnetometer), or None.
    :returns: the delivery time of each message (``t0 +`` model time, ns) and ``(topic key,
        rows)`` pairs in :data:`TICK_TOPICS` order.
    """
    delivered = block.delivered
    rows, stamps = delivered.rows, delivered.stamps_ns + t0_ns
    if block.measured is not None:
        measured = block.measured
        taken = {item.name: getattr(measured, item.name)[rows] for item in fields(measured)
                 if isinstance(getattr(measured, item.name), numpy.ndarray)}
        taken['stamps_ns'] = stamps
        topics = serialized_errors(replace(measured, **taken), frame_id, variances)
    else:
        sensed = block.sensed
        force = None if sensed.specific_force is None else sensed.specific_force[rows]
        topics = {'imu': serialized_imu_rows(stamps, sensed.rates[rows], force, frame_id)}
        if navigation is not None and navigation.magnetometer:
            topics['mag'] = serialized_magnetic_field_rows(
                stamps, sensed.navigation.mean_magnetic_field[rows], frame_id)
    front_end = block.front_end
    if front_end is not None:
        force = None if front_end.specific_force is None else front_end.specific_force[rows]
        topics['front_end'] = serialized_imu_rows(stamps, front_end.rates[rows], force,
                                                  frame_id)
    sec, nanosec = cdr.split_stamps(stamps)
    true_sec, true_nanosec = cdr.split_stamps(delivered.true_instants_ns + t0_ns)
    topics['imu_time'] = cdr.time_reference_layout(frame_id, TRUE_INSTANT_SOURCE).encode(
        len(sec), {'stamp_sec': sec, 'stamp_nanosec': nanosec, 'time_ref_sec': true_sec,
                   'time_ref_nanosec': true_nanosec})
    return (delivered.delivery_ns + t0_ns,
            [(key, topics[key]) for key in TICK_TOPICS if key in topics])


def timed_rows(blocks: Iterable['StreamBlock'], t0_ns: int, frame_id: str,
               reference_frame_id: str, clock: bool, tf: bool,
               variances: Optional[Mapping[str, Sequence[float]]] = None,
               navigation: Optional[NavigationOutput] = None
               ) -> Iterator[Tuple[TimedRows, TimedRows]]:
    """
    Yield, with a sensor timing, each block's per-tick rows and the sensor's messages due then.

    The per-tick rows are :func:`serialized_ticks`' but the sensor's topics
    (:data:`SAMPLE_TOPICS`), which :func:`serialized_samples` gives at their delivery times; a
    message delivered after a block's last tick waits for the next block, and the messages
    left after the last block come last, with no ticks. The node and the bag writer interleave
    each pair in the one time order of :mod:`.time_order`.

    :param blocks: the stream's blocks, from tick 1.
    :param t0_ns: the stamp of model time 0, ns.
    :param frame_id: the IMU frame.
    :param reference_frame_id: the reference frame of the truth.
    :param clock: include ``/clock``.
    :param tf: include ``/tf``.
    :param variances: with sensor errors, the white-noise variance diagonals, else None.
    :param navigation: the navigation output, or None.
    """
    pending = TimedRows.none()
    for block in blocks:
        truth = block.truth
        rows = serialized_ticks(truth.stamps_ns, truth.quaternions, truth, frame_id,
                                reference_frame_id, clock, tf=tf, navigation=navigation)
        ticks = TimedRows(truth.stamps_ns, [(key, topic_rows) for key, topic_rows in rows
                                            if key not in SAMPLE_TOPICS])
        messages = pending.then(TimedRows(*serialized_samples(block, t0_ns, frame_id,
                                                              variances, navigation)))
        due, pending = messages.split(int(truth.stamps_ns[-1]))
        yield ticks, due
    yield TimedRows.none(), pending


def serialized_model(description: Union[ModelDescription, 'ErrorModelDescription']) -> bytes:
    """
    Return the CDR bytes of the std_msgs/String carrying a description as JSON.

    :param description: the model's (``quat_ref/model``) or the error model's
        (``quat_ref/imu_model``).
    """
    return cdr.string_message(description.to_json())


# --- Estimates read by truth_monitor and quat_ref evaluate, and the error they publish.

#: Estimate message types: key -> (ROS type, attribute path of its orientation quaternion).
ESTIMATE_TYPES = {
    'imu': ('sensor_msgs/msg/Imu', ('orientation',)),
    'quaternion_stamped': ('geometry_msgs/msg/QuaternionStamped', ('quaternion',)),
    'pose_stamped': ('geometry_msgs/msg/PoseStamped', ('pose', 'orientation')),
    'pose_with_covariance_stamped': ('geometry_msgs/msg/PoseWithCovarianceStamped',
                                     ('pose', 'pose', 'orientation')),
    'odometry': ('nav_msgs/msg/Odometry', ('pose', 'pose', 'orientation')),
}

#: Estimate types with a covariance of their orientation: key -> (attribute path of the
#: row-major covariance, its row length, the first row and column of the rotation block). The
#: rotation is about the fixed axes of the header frame (REP-103: x, y, z, then rotation about
#: X, Y, Z in a pose covariance).
ORIENTATION_COVARIANCES = {
    'imu': (('orientation_covariance',), 3, 0),
    'pose_with_covariance_stamped': (('pose', 'covariance'), 6, 3),
    'odometry': (('pose', 'covariance'), 6, 3),
}


#: Estimate types with a position (and a velocity): key -> (attribute path of the position in
#: the header frame, attribute path of the linear velocity in the child frame or None). REP-105:
#: nav_msgs/Odometry's twist is in its child frame, the body frame.
TRANSLATION_ESTIMATES = {
    'pose_stamped': (('pose', 'position'), None),
    'pose_with_covariance_stamped': (('pose', 'pose', 'position'), None),
    'odometry': (('pose', 'pose', 'position'), ('twist', 'twist', 'linear')),
}


def estimate_type_of(type_name: str) -> Optional[str]:
    """
    Return the key of :data:`ESTIMATE_TYPES` for a ROS type name, or None if unsupported.

    :param type_name: e.g. ``nav_msgs/msg/Odometry``.
    """
    return next((key for key, (name, _) in ESTIMATE_TYPES.items() if name == type_name), None)


#: An estimate's stamp, scalar-first quaternion and rotation covariance (or None); and its
#: position and body-frame velocity (or None), as :class:`~..core.scoring.feed.EstimateFeed`
#: takes them.
EstimateSample = Tuple[int, NDArray[numpy.float64], Optional[NDArray[numpy.float64]]]
EstimateTranslation = Tuple[NDArray[numpy.float64], Optional[NDArray[numpy.float64]]]


def field_values(message: object, path: Tuple[str, ...]) -> Sequence[float]:
    """
    Return a field of a message as numbers: a vector's x, y, z, a quaternion's x, y, z, w.

    :param message: the message (rclpy or rosbags).
    :param path: the field's attribute path, e.g. ``('pose', 'pose', 'orientation')``.
    """
    value = functools.reduce(getattr, path, message)
    if hasattr(value, 'x'):
        return [value.x, value.y, value.z] + ([value.w] if hasattr(value, 'w') else [])
    return numpy.asarray(value, dtype=float)


def estimate_paths(estimate_type: str) -> Tuple[Tuple[str, ...], ...]:
    """
    Return the attribute paths of the fields an estimate is read from (orientation first).

    :param estimate_type: a key of :data:`ESTIMATE_TYPES`.
    """
    paths = [ESTIMATE_TYPES[estimate_type][1]]
    if estimate_type in ORIENTATION_COVARIANCES:
        paths.append(ORIENTATION_COVARIANCES[estimate_type][0])
    paths.extend(path for path in TRANSLATION_ESTIMATES.get(estimate_type, ()) if path)
    return tuple(paths)


def estimate_rows(estimate_type: str, stamps_ns: Sequence[int],
                  values: Mapping[Tuple[str, ...], NDArray[numpy.float64]]
                  ) -> List[Tuple[Optional[EstimateSample], Optional[EstimateTranslation]]]:
    """
    Return the sample and the translation of each estimate message, given as field arrays.

    The covariance and the translation are returned as given, unchecked
    (quat_ref_node.core.scoring.consistency.nees checks the covariance).

    :param estimate_type: a key of :data:`ESTIMATE_TYPES`.
    :param stamps_ns: the header stamps, ns.
    :param values: each path of :func:`estimate_paths` -> its values, one row per message.
    :returns: per message: the stamp, the scalar-first quaternion and the (3, 3) rotation block
        of the covariance, rad^2 (None for a type without one; NaN if the message's array is
        not of its type's size), or None for an Imu whose orientation is not provided
        (orientation_covariance[0] = -1); and the position in the header frame, m, with the
        linear velocity in the child frame, m/s (or None), or None for a type without a
        position (:data:`TRANSLATION_ESTIMATES`).
    """
    count = len(stamps_ns)
    quaternions = from_xyzw(values[ESTIMATE_TYPES[estimate_type][1]])
    provided = numpy.ones(count, dtype=bool)
    covariances = None
    if estimate_type in ORIENTATION_COVARIANCES:
        path, size, first = ORIENTATION_COVARIANCES[estimate_type]
        flat = values[path]
        if estimate_type == 'imu':
            provided = flat[:, 0] != -1.0
        if flat.shape[1] == size * size:
            covariances = flat.reshape(count, size, size)[:, first:first + 3, first:first + 3]
        else:
            covariances = numpy.full((count, 3, 3), numpy.nan)
    positions = velocities = None
    if estimate_type in TRANSLATION_ESTIMATES:
        position_path, velocity_path = TRANSLATION_ESTIMATES[estimate_type]
        positions = values[position_path]
        velocities = None if velocity_path is None else values[velocity_path]
    rows = []
    for row, stamp in enumerate(stamps_ns):
        sample = None
        if provided[row]:
            sample = (int(stamp), quaternions[row],
                      None if covariances is None else covariances[row].copy())
        translation = None
        if positions is not None:
            translation = (positions[row], None if velocities is None else velocities[row])
        rows.append((sample, translation))
    return rows


def _message_rows(estimate_type: str, message: object
                  ) -> Tuple[Optional[EstimateSample], Optional[EstimateTranslation]]:
    values = {path: numpy.array([field_values(message, path)], dtype=float)
              for path in estimate_paths(estimate_type)}
    return estimate_rows(estimate_type, [ns_from_time(message.header.stamp)], values)[0]


def estimate_sample(estimate_type: str, message: object) -> Optional[EstimateSample]:
    """
    Return ``(stamp ns, scalar-first quaternion, rotation covariance)`` of an estimate message.

    Works for rclpy messages and for messages deserialized by rosbags (same field names); see
    :func:`estimate_rows`.

    :param estimate_type: a key of :data:`ESTIMATE_TYPES`.
    :param message: the message.
    """
    return _message_rows(estimate_type, message)[0]


def estimate_translation(estimate_type: str, message: object) -> Optional[EstimateTranslation]:
    """
    Return ``(position, body-frame velocity)`` of an estimate message, as given (unchecked).

    :param estimate_type: a key of :data:`ESTIMATE_TYPES`.
    :param message: the message (rclpy or rosbags); see :func:`estimate_rows`.
    """
    return _message_rows(estimate_type, message)[1]


def estimate_child_frame(estimate_type: str, message: object) -> Optional[str]:
    """
    Return the child frame of an Odometry estimate, None for the other types (they have none).

    :param estimate_type: a key of :data:`ESTIMATE_TYPES`.
    :param message: the message (rclpy or rosbags).
    """
    return str(message.child_frame_id) if estimate_type == 'odometry' else None


def error_message(stamp_ns: int, vector: Sequence[float], frame_id: str) -> Vector3Stamped:
    """
    Return the geometry_msgs/Vector3Stamped of one error rotation vector.

    :param stamp_ns: the estimate's stamp, ns.
    :param vector: the error vector: the body-frame error rotation vector, rad, or a position
        (m) or velocity (m/s) error in the reference frame.
    :param frame_id: the frame of the vector.
    """
    message = Vector3Stamped()
    message.header.stamp = time_from_ns(stamp_ns)
    message.header.frame_id = frame_id
    message.vector.x, message.vector.y, message.vector.z = (float(v) for v in vector)
    return message


# --- The nodes' /diagnostics.

def diagnostic_array(stamp_ns: int, statuses: Sequence[Status]) -> DiagnosticArray:
    """
    Return the diagnostic_msgs/DiagnosticArray of some statuses.

    :param stamp_ns: the header stamp, ns (the node's clock).
    :param statuses: the statuses (:mod:`quat_ref_node.core.diagnostics`).
    """
    message = DiagnosticArray()
    message.header.stamp = time_from_ns(stamp_ns)
    message.status = [DiagnosticStatus(
        level=bytes([status.level]), name=status.name, message=status.message,
        hardware_id=status.hardware_id,
        values=[KeyValue(key=key, value=value) for key, value in status.values])
        for status in statuses]
    return message
