"""
Speed and memory of ``quat_ref bag``, and of reading its bags, against rosbags, in one run.

1. ``write_bag`` (what ``quat_ref bag`` runs): core blocks, vectorized CDR, block-written MCAP
   chunks; messages per second for MCAP and SQLite, and the peak of Python + numpy
   allocations (tracemalloc) for two durations, to show that memory does not grow with the bag.
2. A naive loop with rosbags: for each message, build the message object from the core's
   arrays (rosbags types), serialize it with rosbags and ``Writer.write`` it.

3. Reading the bags' fixed-layout topics (every field of imu/data_raw, truth/orientation and
   truth/pose, as ``quat_ref allan`` and ``evaluate`` read them): vectorized
   (:mod:`quat_ref_node.formats.bag_records`), MCAP and SQLite, against rosbags' deserializer,
   the fallback path, on the naive loop's bag.

Each path is warmed up once, then timed as the best of 3 runs.

Targets (issue 4): >= 300,000 messages/s, and >= 10x the naive loop; (issue 19) reading
>= 1,000,000 messages/s from MCAP.

Run: .venv/bin/python bench/bag.py [--ticks 200000]
"""

import argparse
import contextlib
import os
import tempfile
import time
import tracemalloc

import numpy
from quat_ref_node.core.algebra.rotation import to_xyzw
from quat_ref_node.core.motion.ticks import iter_blocks
from quat_ref_node.formats import bag_records
from quat_ref_node.formats.bags import bag_topic, BagReader, offered_qos, write_bag
from quat_ref_node.formats.ros_conversion import ORIENTATION_NOT_PROVIDED
from quat_ref_node.formats.topics import TOPICS
from quat_ref_node.parameters import resolve
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

REPEATS = 3
READ_TOPICS = ('/imu/data_raw', '/truth/orientation', '/truth/pose')
CONFIG = {'k1': 0.015, 'k2': 0.025, 'k3': 0.03, 'dt': 0.001, 'gravity': 9.80665}


def vectorized(out: str, ticks: int, storage: str) -> float:
    """Return the seconds ``write_bag`` takes for ``ticks`` ticks into the new bag ``out``."""
    config = resolve({**CONFIG, 'duration': ticks * CONFIG['dt']})
    start = time.perf_counter()
    write_bag(config, out, storage)
    return time.perf_counter() - start


def peak_memory(out: str, ticks: int) -> int:
    """Return the peak bytes allocated (Python and numpy) while writing ``ticks`` ticks."""
    tracemalloc.start()
    vectorized(out, ticks, 'mcap')
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak


def naive(out: str, ticks: int) -> float:
    """Return the seconds a per-message rosbags loop takes for ``ticks`` ticks (MCAP)."""
    config = resolve({**CONFIG, 'duration': ticks * CONFIG['dt']})
    typestore = get_typestore(Stores.ROS2_JAZZY)
    types = typestore.types
    time_type, header_type = types['builtin_interfaces/msg/Time'], types['std_msgs/msg/Header']
    quaternion_type = types['geometry_msgs/msg/Quaternion']
    vector_type, point_type = types['geometry_msgs/msg/Vector3'], types['geometry_msgs/msg/Point']
    imu_type = types['sensor_msgs/msg/Imu']
    orientation_type = types['geometry_msgs/msg/QuaternionStamped']
    pose_type, pose_stamped_type = types['geometry_msgs/msg/Pose'], types[
        'geometry_msgs/msg/PoseStamped']
    clock_type = types['rosgraph_msgs/msg/Clock']
    tf_type, transform_stamped_type = types['tf2_msgs/msg/TFMessage'], types[
        'geometry_msgs/msg/TransformStamped']
    transform_type = types['geometry_msgs/msg/Transform']
    not_provided, unknown = numpy.array(ORIENTATION_NOT_PROVIDED), numpy.zeros(9)
    model = config.description(0).build_model()
    qos = offered_qos(config)
    start = time.perf_counter()
    with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {key: writer.add_connection(bag_topic(key), TOPICS[key][1],
                                                  typestore=typestore,
                                                  offered_qos_profiles=[qos[key]])
                       for key in ('clock', 'imu', 'orientation', 'pose', 'tf')}
        for block in iter_blocks(model, config.timebase(0), 1, ticks, config.modelled_gravity):
            for stamp, rate, force, xyzw in zip(block.stamps_ns.tolist(), block.rates.tolist(),
                                                block.specific_force.tolist(),
                                                to_xyzw(block.quaternions).tolist()):
                sec, nanosec = divmod(stamp, 10**9)
                stamp_message = time_type(sec=sec, nanosec=nanosec)
                quaternion = quaternion_type(x=xyzw[0], y=xyzw[1], z=xyzw[2], w=xyzw[3])
                messages = {
                    'clock': clock_type(clock=stamp_message),
                    'imu': imu_type(
                        header=header_type(stamp=stamp_message, frame_id=config.frame_id),
                        orientation=quaternion_type(x=0.0, y=0.0, z=0.0, w=1.0),
                        orientation_covariance=not_provided,
                        angular_velocity=vector_type(x=rate[0], y=rate[1], z=rate[2]),
                        angular_velocity_covariance=unknown,
                        linear_acceleration=vector_type(x=force[0], y=force[1], z=force[2]),
                        linear_acceleration_covariance=unknown),
                    'orientation': orientation_type(
                        header=header_type(stamp=stamp_message,
                                           frame_id=config.reference_frame_id),
                        quaternion=quaternion),
                    'pose': pose_stamped_type(
                        header=header_type(stamp=stamp_message,
                                           frame_id=config.reference_frame_id),
                        pose=pose_type(position=point_type(x=0.0, y=0.0, z=0.0),
                                       orientation=quaternion)),
                    'tf': tf_type(transforms=[transform_stamped_type(
                        header=header_type(stamp=stamp_message,
                                           frame_id=config.reference_frame_id),
                        child_frame_id=config.frame_id,
                        transform=transform_type(translation=vector_type(x=0.0, y=0.0, z=0.0),
                                                 rotation=quaternion))]),
                }
                for key, message in messages.items():
                    writer.write(connections[key], stamp,
                                 typestore.serialize_cdr(message, TOPICS[key][1]))
    return time.perf_counter() - start


@contextlib.contextmanager
def rosbags_only():
    """Switch the vectorized reading off: every topic is deserialized by rosbags."""
    vectorized = bag_records.topic_rows
    bag_records.topic_rows = lambda storage, topic: None
    try:
        yield
    finally:
        bag_records.topic_rows = vectorized


def read(path: str) -> float:
    """Return the seconds reading every field of :data:`READ_TOPICS` of the bag takes."""
    with BagReader(path) as reader:
        topics = [reader.find_topic(name) for name in READ_TOPICS]
        start = time.perf_counter()
        for topic in topics:
            reader.columns(topic, list(bag_records.LAYOUTS[topic.msgtype][2]))
        return time.perf_counter() - start


def read_count(path: str) -> int:
    """Return the number of messages of :data:`READ_TOPICS` in the bag."""
    with BagReader(path) as reader:
        return sum(reader.find_topic(name).count for name in READ_TOPICS)


def main() -> None:
    """Measure and print."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--ticks', type=int, default=200_000,
                        help='ticks of the vectorized runs (5 messages each)')
    parser.add_argument('--naive-ticks', type=int, default=20_000,
                        help='ticks of the naive loop (it is slow)')
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix='bench_bag_') as folder:
        # Warm up both paths (imports, typestore, first numpy calls), then take the best of
        # REPEATS runs of each, so that one-time costs and other processes weigh least.
        vectorized(os.path.join(folder, 'warm'), 100, 'mcap')
        naive(os.path.join(folder, 'warm_naive'), 100)
        mcap_s = min(vectorized(os.path.join(folder, f'mcap{run}'), args.ticks, 'mcap')
                     for run in range(REPEATS))
        sqlite_s = min(vectorized(os.path.join(folder, f'sqlite{run}'), args.ticks, 'sqlite3')
                       for run in range(REPEATS))
        naive_s = min(naive(os.path.join(folder, f'naive{run}'), args.naive_ticks)
                      for run in range(REPEATS))
        short_peak = peak_memory(os.path.join(folder, 'short'), args.ticks // 4)
        long_peak = peak_memory(os.path.join(folder, 'long'), args.ticks)
        read_mcap_s = min(read(os.path.join(folder, 'mcap0')) for run in range(REPEATS))
        read_sqlite_s = min(read(os.path.join(folder, 'sqlite0')) for run in range(REPEATS))
        naive_bag = os.path.join(folder, 'naive0')
        with rosbags_only():
            read_rosbags_s = min(read(naive_bag) for run in range(REPEATS))
        read_messages, naive_read_messages = (read_count(os.path.join(folder, 'mcap0')),
                                              read_count(naive_bag))
    # Per tick: /clock, imu/data_raw, truth/orientation, truth/pose, /tf; tick 0 has no IMU.
    messages = 5 * args.ticks + 5
    mcap_rate = messages / mcap_s
    naive_rate = 5 * args.naive_ticks / naive_s
    print(f'quat_ref bag, MCAP:    {messages} messages in {mcap_s:.2f} s = '
          f'{mcap_rate:,.0f} messages/s (target >= 300,000)')
    print(f'quat_ref bag, SQLite:  {messages} messages in {sqlite_s:.2f} s = '
          f'{messages / sqlite_s:,.0f} messages/s')
    print(f'naive rosbags loop:    {5 * args.naive_ticks} messages in {naive_s:.2f} s = '
          f'{naive_rate:,.0f} messages/s')
    print(f'ratio MCAP / naive:    {mcap_rate / naive_rate:.1f} x (target >= 10 x)')
    print(f'peak allocations:      {short_peak / 1e6:.1f} MB for {args.ticks // 4} ticks, '
          f'{long_peak / 1e6:.1f} MB for {args.ticks} ticks (bounded: block by block)')
    read_rate = read_messages / read_mcap_s
    rosbags_rate = naive_read_messages / read_rosbags_s
    print(f'reading, MCAP:         {read_messages} messages in {read_mcap_s:.2f} s = '
          f'{read_rate:,.0f} messages/s (target >= 1,000,000)')
    print(f'reading, SQLite:       {read_messages} messages in {read_sqlite_s:.2f} s = '
          f'{read_messages / read_sqlite_s:,.0f} messages/s')
    print(f'reading with rosbags:  {naive_read_messages} messages in {read_rosbags_s:.2f} s = '
          f'{rosbags_rate:,.0f} messages/s')
    print(f'ratio MCAP / rosbags:  {read_rate / rosbags_rate:.1f} x')


if __name__ == '__main__':
    main()
