"""
A bag from ``quat_ref bag`` holds exactly what the running virtual_gyro node sends.

An in-process virtual_gyro (sim mode) publishes; a subscriber takes the raw CDR bytes off the
wire (``raw=True``); the bag written for the same parameters must hold the same messages, in
the same order, with the same stamps and bytes (alignment padding aside, which CDR leaves
unspecified), and record the QoS profiles the node's publishers really offer. The node runs with
publish_tf, with tf2_msgs or, where it is not installed, a stand-in (tf_stand_in.py).
"""

import pytest
from quat_ref_node.formats import cdr
from quat_ref_node.formats.bags import bag_topic, bag_topic_keys, offered_qos, write_bag
from quat_ref_node.parameters import resolve
from raw_run import raw_run
from rosbags.rosbag2 import Reader


TICKS = 300
T0_NS = 1_700_000_000_000_000_007
VALUES = {'clock_mode': 'sim', 'rate_multiplier': 20.0, 'dt': 0.01, 'duration': TICKS * 0.01,
          'start_time_ns': T0_NS, 'k1': 0.015, 'k2': 0.025, 'k3': 0.005, 'qos_depth': 1000,
          'frame_id': 'imu_link', 'reference_frame_id': 'map', 'publish_tf': True}
#: Layouts of the fixed-size messages, for their padding positions.
LAYOUTS = {'clock': cdr.clock_layout(), 'imu': cdr.imu_layout(VALUES['frame_id']),
           'orientation': cdr.quaternion_stamped_layout(VALUES['reference_frame_id']),
           'pose': cdr.pose_stamped_layout(VALUES['reference_frame_id']),
           'tf': cdr.tf_message_layout(VALUES['reference_frame_id'], VALUES['frame_id'])}


def unpadded(data: bytes, key: str) -> bytes:
    """Return a message's bytes with its alignment padding zeroed (as the bag writes it)."""
    layout = LAYOUTS.get(key)
    result = bytearray(data)
    for position in (layout.padding if layout else ()):
        result[position] = 0
    return bytes(result)


@pytest.fixture(scope='module')
def node_run():
    """Run the node once; return its received bytes and its publishers' offered QoS."""
    expected = {'model': 1, 'clock': TICKS + 1, 'imu': TICKS, 'orientation': TICKS + 1,
                'pose': TICKS + 1, 'tf': TICKS + 1}
    with raw_run(VALUES, bag_topic_keys(), expected) as (_, listener):
        offered = {key: listener.get_publishers_info_by_topic(bag_topic(key))
                   for key in bag_topic_keys()}
        yield listener.received, offered


@pytest.fixture(scope='module')
def bag_messages(tmp_path_factory):
    """Write the bag for the same parameters; return its raw messages per topic key."""
    path = str(tmp_path_factory.mktemp('node') / 'bag')
    write_bag(resolve(VALUES), path)
    keys = {bag_topic(key): key for key in bag_topic_keys()}
    messages = {key: [] for key in bag_topic_keys()}
    with Reader(path) as reader:
        for connection, _, data in reader.messages():
            messages[keys[connection.topic]].append(bytes(data))
    return messages


@pytest.mark.parametrize('key', bag_topic_keys())
def test_bag_bytes_equal_node_bytes(node_run, bag_messages, key):
    """Message by message, the bag's CDR equals the node's, padding aside."""
    received = node_run[0][key]
    assert len(received) == len(bag_messages[key])
    for index, (sent, stored) in enumerate(zip(received, bag_messages[key])):
        assert unpadded(sent, key) == stored, f'{key} message {index} differs'


def test_bag_records_the_qos_the_node_offers(node_run):
    """Each topic's offered QoS in the bag is what discovery reports for the node's publisher."""
    recorded = offered_qos(resolve(VALUES))
    for key, endpoints in node_run[1].items():
        assert len(endpoints) == 1, key
        actual = endpoints[0].qos_profile
        expected = recorded[key]
        assert actual.history.name == expected.history.name, key
        assert actual.depth == expected.depth, key
        assert actual.reliability.name == expected.reliability.name, key
        assert actual.durability.name == expected.durability.name, key
        assert actual.liveliness.name == expected.liveliness.name, key
        for field in ('deadline', 'lifespan', 'liveliness_lease_duration'):
            time = getattr(expected, field)
            assert getattr(actual, field).nanoseconds == time.sec * 10**9 + time.nsec, field
