"""
The one module that turns core arrays into ROS messages and back (no rclpy here).

Quaternion order is converted only through :func:`quat_ref_node.core.rotation.to_xyzw` and
:func:`quat_ref_node.core.rotation.from_xyzw`.
"""

from typing import List

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, Quaternion, QuaternionStamped
import numpy
from numpy.typing import NDArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from std_msgs.msg import String

from .core.description import ModelDescription
from .core.rotation import from_xyzw, to_xyzw
from .core.ticks import TickBlock
from .core.timebase import NS_PER_S

#: Every topic the virtual gyro publishes: key -> (default name, ROS type). Names are relative,
#: so a namespace or a remapping moves them.
TOPICS = {
    'imu': ('imu/data_raw', 'sensor_msgs/msg/Imu'),
    'orientation': ('truth/orientation', 'geometry_msgs/msg/QuaternionStamped'),
    'pose': ('truth/pose', 'geometry_msgs/msg/PoseStamped'),
    'model': ('quat_ref/model', 'std_msgs/msg/String'),
    'clock': ('/clock', 'rosgraph_msgs/msg/Clock'),
}

#: orientation_covariance of a raw gyro stream: element 0 = -1 means "not provided".
ORIENTATION_NOT_PROVIDED = (-1.0,) + (0.0,) * 8
#: All zeros means "covariance unknown": the values are exact, there is no noise model.
COVARIANCE_UNKNOWN = (0.0,) * 9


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


def quaternion_message(q: NDArray[numpy.float64]) -> Quaternion:
    """
    Return a geometry_msgs/Quaternion from a scalar-first quaternion.

    :param q: shape (4,), scalar first.
    """
    x, y, z, w = to_xyzw(q).tolist()
    return Quaternion(x=x, y=y, z=z, w=w)


def quaternion_from_message(message: Quaternion) -> NDArray[numpy.float64]:
    """
    Return the scalar-first quaternion of a geometry_msgs/Quaternion.

    :param message: the message.
    """
    return from_xyzw([message.x, message.y, message.z, message.w])


def imu_messages(block: TickBlock, frame_id: str) -> List[Imu]:
    """
    Return one raw-gyro sensor_msgs/Imu per tick of ``block``.

    angular_velocity is the exact mean rate over the tick (increment / dt);
    linear_acceleration the exact mean specific force (zero when gravity is off);
    orientation is not provided (orientation_covariance[0] = -1).

    :param block: the ticks.
    :param frame_id: the body frame.
    """
    rates = block.rates.tolist()
    if block.specific_force is None:
        forces = [[0.0, 0.0, 0.0]] * block.count
    else:
        forces = block.specific_force.tolist()
    messages = []
    for stamp_ns, rate, force in zip(block.stamps_ns.tolist(), rates, forces):
        message = Imu()
        message.header.stamp = time_from_ns(stamp_ns)
        message.header.frame_id = frame_id
        message.orientation_covariance = ORIENTATION_NOT_PROVIDED
        message.angular_velocity.x, message.angular_velocity.y, message.angular_velocity.z = rate
        message.angular_velocity_covariance = COVARIANCE_UNKNOWN
        (message.linear_acceleration.x, message.linear_acceleration.y,
         message.linear_acceleration.z) = force
        message.linear_acceleration_covariance = COVARIANCE_UNKNOWN
        messages.append(message)
    return messages


def truth_messages(stamp_ns: int, q: NDArray[numpy.float64],
                   reference_frame_id: str) -> tuple:
    """
    Return ``(QuaternionStamped, PoseStamped)`` of the true attitude at one stamp.

    :param stamp_ns: the stamp, ns.
    :param q: the true attitude, scalar first, body to reference.
    :param reference_frame_id: the reference frame.
    """
    orientation = QuaternionStamped()
    orientation.header.stamp = time_from_ns(stamp_ns)
    orientation.header.frame_id = reference_frame_id
    orientation.quaternion = quaternion_message(q)
    pose = PoseStamped()
    pose.header = orientation.header
    pose.pose.orientation = orientation.quaternion
    return orientation, pose


def clock_message(stamp_ns: int) -> Clock:
    """
    Return a rosgraph_msgs/Clock at ``stamp_ns``.

    :param stamp_ns: the stamp, ns.
    """
    return Clock(clock=time_from_ns(stamp_ns))


def model_message(description: ModelDescription) -> String:
    """
    Return the std_msgs/String carrying the model description as JSON.

    :param description: the description.
    """
    return String(data=description.to_json())
