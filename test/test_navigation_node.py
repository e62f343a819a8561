"""
The running virtual_gyro publishes the navigation topics byte for byte as ``quat_ref bag``.

An in-process node (sim mode) with Earth rate, a circle, a lever arm, a mounting, the
magnetometer, odometry and publish_tf; a raw subscriber takes every message off the wire. The
bag for the same parameters must hold the same messages (padding aside), /tf_static once and
latched. The bag's values are checked against independent references in
test_navigation_wiring.py. /tf runs with tf2_msgs or its stand-in (tf_stand_in.py).
"""

import pytest
from quat_ref_node.formats import cdr
from quat_ref_node.formats.bags import bag_topic, bag_topic_keys, write_bag
from quat_ref_node.formats.ros_conversion import NavigationOutput
from quat_ref_node.parameters import resolve
from raw_run import raw_run
from rosbags.rosbag2 import Reader


TICKS = 200
T0_NS = 1_700_000_000_000_000_007
VALUES = {'clock_mode': 'sim', 'rate_multiplier': 20.0, 'dt': 0.01, 'duration': TICKS * 0.01,
          'start_time_ns': T0_NS, 'model': 'coning', 'alpha': 0.02, 'omega': 3.0,
          'qos_depth': 1000, 'publish_tf': True, 'earth_rate': True, 'latitude': 0.84,
          'translation': 'circle', 'translation.radius': 15.0, 'translation.speed': 3.0,
          'lever_arm': [0.5, 0.0, 0.2], 'mounting_rpy': [0.0, 0.0, 1.0],
          'magnetometer': True, 'publish_odometry': True}
KEYS = bag_topic_keys(navigation=NavigationOutput.of(resolve(VALUES)))
#: Layouts of the messages, for their padding positions.
LAYOUTS = {'imu': cdr.imu_layout('imu_link'), 'mag': cdr.magnetic_field_layout('imu_link'),
           'orientation': cdr.quaternion_stamped_layout('world'),
           'pose': cdr.pose_stamped_layout('world'),
           'odometry': cdr.odometry_layout('world', 'base_link'),
           'tf': cdr.tf_message_layout('world', 'base_link'),
           'tf_static': cdr.tf_message_layout('base_link', 'imu_link')}


def unpadded(data: bytes, key: str) -> bytes:
    """Return a message's bytes with its alignment padding zeroed (as the bag writes it)."""
    result = bytearray(data)
    for position in (LAYOUTS[key].padding if key in LAYOUTS else ()):
        result[position] = 0
    return bytes(result)


@pytest.fixture(scope='module')
def received():
    """Run the node once; return the bytes received per topic key."""
    expected = {'model': 1, 'tf_static': 1, 'clock': TICKS + 1, 'imu': TICKS,
                'mag': TICKS, 'orientation': TICKS + 1, 'pose': TICKS + 1,
                'odometry': TICKS + 1, 'tf': TICKS + 1}
    with raw_run(VALUES, KEYS, expected) as (gyro, listener):
        assert set(gyro.topic_publishers) == set(KEYS)
        yield listener.received


@pytest.fixture(scope='module')
def bag_messages(tmp_path_factory):
    """Write the bag for the same parameters; return its raw messages per topic key."""
    path = str(tmp_path_factory.mktemp('navigation') / 'bag')
    write_bag(resolve(VALUES), path)
    keys = {bag_topic(key): key for key in KEYS}
    messages = {key: [] for key in KEYS}
    with Reader(path) as reader:
        for connection, _, data in reader.messages():
            messages[keys[connection.topic]].append(bytes(data))
    return messages


def test_the_navigation_topics_are_there():
    """The run has imu/mag, truth/odometry and /tf_static besides the plain topics."""
    assert {'mag', 'odometry', 'tf_static'} <= set(KEYS)


@pytest.mark.parametrize('key', KEYS)
def test_bag_bytes_equal_node_bytes(received, bag_messages, key):
    """Message by message, the bag's CDR equals the node's, padding aside."""
    assert len(received[key]) == len(bag_messages[key])
    for index, (sent, stored) in enumerate(zip(received[key], bag_messages[key])):
        assert unpadded(sent, key) == stored, f'{key} message {index} differs'
