"""
Test helper: bags derived from a ``quat_ref bag`` bag, with estimate topics added.

Messages are built and serialized with rosbags' own types (not quat_ref_node's encoder), as an
estimator recorded by ``ros2 bag record`` would appear. Imported by test_evaluate.py and
test_bag_evo.py; not a test module itself.
"""

from typing import Dict, List, Sequence, Tuple

import numpy
from quat_ref_node.formats.ros_conversion import ESTIMATE_TYPES
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from scipy.spatial.transform import Rotation

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
Messages = Tuple[str, List[Tuple[int, object]]]


def read_truth(path: str) -> Tuple[numpy.ndarray, Rotation]:
    """Return the stamps (ns) and rotations of a bag's /truth/orientation, decoded by rosbags."""
    stamps, xyzw = [], []
    with Reader(path) as reader:
        connections = [c for c in reader.connections if c.topic == '/truth/orientation']
        for connection, _, data in reader.messages(connections):
            message = TYPESTORE.deserialize_cdr(data, connection.msgtype)
            stamps.append(message.header.stamp.sec * 10**9 + message.header.stamp.nanosec)
            q = message.quaternion
            xyzw.append([q.x, q.y, q.z, q.w])
    return numpy.array(stamps, dtype=numpy.int64), Rotation.from_quat(xyzw)


def estimate_messages(kind: str, stamps: Sequence[int], rotations: Rotation) -> Messages:
    """Return ``(msgtype, [(stamp, message)])`` of estimates of a kind of ESTIMATE_TYPES."""
    types = TYPESTORE.types
    messages = []
    zeros9 = numpy.zeros(9)
    zeros36 = numpy.zeros(36)
    for stamp, (x, y, z, w) in zip(stamps, rotations.as_quat()):
        stamp = int(stamp)
        header = types['std_msgs/msg/Header'](
            stamp=types['builtin_interfaces/msg/Time'](sec=stamp // 10**9,
                                                       nanosec=stamp % 10**9),
            frame_id='world')
        quaternion = types['geometry_msgs/msg/Quaternion'](x=x, y=y, z=z, w=w)
        vector = types['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)
        pose = types['geometry_msgs/msg/Pose'](
            position=types['geometry_msgs/msg/Point'](x=0.0, y=0.0, z=0.0),
            orientation=quaternion)
        if kind == 'imu':
            message = types['sensor_msgs/msg/Imu'](
                header=header, orientation=quaternion, orientation_covariance=zeros9,
                angular_velocity=vector, angular_velocity_covariance=zeros9,
                linear_acceleration=vector, linear_acceleration_covariance=zeros9)
        elif kind == 'quaternion_stamped':
            message = types['geometry_msgs/msg/QuaternionStamped'](header=header,
                                                                   quaternion=quaternion)
        elif kind == 'pose_stamped':
            message = types['geometry_msgs/msg/PoseStamped'](header=header, pose=pose)
        else:
            message = types['nav_msgs/msg/Odometry'](
                header=header, child_frame_id='base_link',
                pose=types['geometry_msgs/msg/PoseWithCovariance'](pose=pose,
                                                                   covariance=zeros36),
                twist=types['geometry_msgs/msg/TwistWithCovariance'](
                    twist=types['geometry_msgs/msg/Twist'](linear=vector, angular=vector),
                    covariance=zeros36))
        messages.append((stamp, message))
    return ESTIMATE_TYPES[kind][0], messages


def derive_bag(source: str, destination: str, add: Dict[str, Messages],
               drop: Sequence[str] = ()) -> None:
    """Copy ``source`` to a new MCAP bag without the ``drop`` topics and with ``add`` topics."""
    with Reader(source) as reader, Writer(destination, version=9,
                                          storage_plugin=StoragePlugin.MCAP) as writer:
        copied = {}
        for connection in reader.connections:
            if connection.topic not in drop:
                copied[connection.id] = writer.add_connection(
                    connection.topic, connection.msgtype, typestore=TYPESTORE,
                    offered_qos_profiles=connection.ext.offered_qos_profiles)
        for connection, timestamp, data in reader.messages():
            if connection.id in copied:
                writer.write(copied[connection.id], timestamp, data)
        for topic, (msgtype, messages) in add.items():
            connection = writer.add_connection(topic, msgtype, typestore=TYPESTORE)
            for stamp, message in messages:
                writer.write(connection, stamp, TYPESTORE.serialize_cdr(message, msgtype))
