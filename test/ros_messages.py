"""
Test helper: what the virtual gyro publishes, as rclpy message objects built field by field.

The package serializes its messages many at once (``ros_conversion.serialized_*``); these
objects, serialized by rclpy, are the independent reference test_bag.py compares the bytes
with. Not a test module itself.
"""

from typing import List, Sequence, Tuple

from geometry_msgs.msg import PoseStamped, Quaternion, QuaternionStamped
import numpy
from quat_ref_node.core.motion.description import ModelDescription
from quat_ref_node.core.motion.ticks import TickBlock
from quat_ref_node.formats.ros_conversion import time_from_ns
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from std_msgs.msg import String


def imu_message(stamp_ns: int, rate: Sequence[float], force: Sequence[float],
                frame_id: str) -> Imu:
    """
    Return the raw-gyro sensor_msgs/Imu of one tick.

    :param stamp_ns: the stamp of the tick's end, ns.
    :param rate: the mean body rate (x, y, z), rad/s.
    :param force: the mean specific force (x, y, z), m/s^2.
    :param frame_id: the body frame.
    """
    message = Imu()
    message.header.stamp = time_from_ns(stamp_ns)
    message.header.frame_id = frame_id
    message.orientation_covariance[0] = -1.0  # orientation not provided
    message.angular_velocity.x, message.angular_velocity.y, message.angular_velocity.z = rate
    (message.linear_acceleration.x, message.linear_acceleration.y,
     message.linear_acceleration.z) = force
    return message


def imu_messages(block: TickBlock, frame_id: str) -> List[Imu]:
    """
    Return one raw-gyro sensor_msgs/Imu per tick of ``block`` (zero force without gravity).

    :param block: the ticks.
    :param frame_id: the body frame.
    """
    forces = (numpy.zeros((block.count, 3)) if block.specific_force is None
              else block.specific_force)
    return [imu_message(stamp_ns, rate, force, frame_id)
            for stamp_ns, rate, force in zip(block.stamps_ns.tolist(), block.rates.tolist(),
                                             forces.tolist())]


def truth_messages(stamp_ns: int, q: numpy.ndarray,
                   reference_frame_id: str) -> Tuple[QuaternionStamped, PoseStamped]:
    """
    Return ``(QuaternionStamped, PoseStamped)`` of the true attitude at one stamp.

    :param stamp_ns: the stamp, ns.
    :param q: the true attitude, scalar first, body to reference.
    :param reference_frame_id: the reference frame.
    """
    w, x, y, z = (float(c) for c in q)
    orientation = QuaternionStamped()
    orientation.header.stamp = time_from_ns(stamp_ns)
    orientation.header.frame_id = reference_frame_id
    orientation.quaternion = Quaternion(x=x, y=y, z=z, w=w)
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
