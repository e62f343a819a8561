"""
``quat_ref bag``: the vectorized CDR encoder, the bag's contents read back by two readers.

The encoder is checked byte for byte against rclpy's serializer of message objects built field
by field (ros_messages.py); bags are read back by rosbags and, independently, by the ``mcap`` and
``mcap-ros2-support`` packages (with CRC validation), and the decoded values are compared with
the core's ticks.
"""

import json
import os
import subprocess
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy
import pytest
from quat_ref_node.core.algebra.rotation import to_xyzw
from quat_ref_node.core.motion.ticks import compute_block
from quat_ref_node.formats import cdr, ros_conversion
from quat_ref_node.formats.bags import BagReader, offered_qos, write_bag
from quat_ref_node.parameters import resolve
from rclpy.serialization import serialize_message
import ros_messages
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import get_typestore, Stores
import yaml

#: Ticks 1 .. TICKS at 100 Hz with a t0 that makes sec and nanosec both nonzero.
TICKS = 700
T0_NS = 1_700_000_000_123_456_789
VALUES = {'k1': 0.048, 'k2': 0.012, 'k3': 0.012, 'dt': 0.01, 'duration': TICKS * 0.01,
          'start_time_ns': T0_NS, 'gravity': 9.80665}


def unpadded(data: bytes, layout: cdr.CdrLayout) -> bytes:
    """Return ``data`` with the layout's alignment bytes zeroed (CDR leaves them unspecified)."""
    result = bytearray(data)
    for position in layout.padding:
        result[position] = 0
    return bytes(result)


def quat_ref(*args: str) -> subprocess.CompletedProcess:
    """Run ``quat_ref`` in a fresh interpreter."""
    return subprocess.run([sys.executable, '-m', 'quat_ref_node.cli', *args],
                          capture_output=True, text=True, timeout=120)


@pytest.fixture(scope='module')
def config():
    """Return the configuration of the test bags."""
    return resolve(VALUES)


@pytest.fixture(scope='module')
def block(config):
    """Return the core's ticks 1 .. TICKS of the test configuration."""
    model = config.description(T0_NS).build_model()
    return compute_block(model, config.timebase(T0_NS), 1, TICKS, config.modelled_gravity)


@pytest.fixture(scope='module')
def mcap_bag(tmp_path_factory, config):
    """Write the test bag in MCAP; return its folder."""
    path = str(tmp_path_factory.mktemp('mcap') / 'bag')
    write_bag(config, path)
    return path


@pytest.mark.parametrize('frame_id', ['imu_link', 'a', '', 'frame_with_longer_name'])
@pytest.mark.parametrize('gravity', [9.80665, None])
def test_encoder_matches_rclpy_serializer(config, frame_id, gravity):
    """Every serialized message equals rclpy's bytes, padding aside; padding is zero."""
    model = config.description(T0_NS).build_model()
    ticks = compute_block(model, config.timebase(T0_NS), 1, 40, gravity)
    imu_rows = ros_conversion.serialized_imu(ticks, frame_id)
    orientation_rows, pose_rows = ros_conversion.serialized_truth(
        ticks.stamps_ns, ticks.quaternions, frame_id)
    clock_rows = ros_conversion.serialized_clock(ticks.stamps_ns)
    layouts = [cdr.imu_layout(frame_id), cdr.quaternion_stamped_layout(frame_id),
               cdr.pose_stamped_layout(frame_id), cdr.clock_layout()]
    objects = ros_messages.imu_messages(ticks, frame_id)
    for row in range(ticks.count):
        stamp = int(ticks.stamps_ns[row])
        orientation, pose = ros_messages.truth_messages(stamp, ticks.quaternions[row], frame_id)
        expected = [objects[row], orientation, pose, ros_messages.clock_message(stamp)]
        ours = [imu_rows[row], orientation_rows[row], pose_rows[row], clock_rows[row]]
        for message, data, layout in zip(expected, ours, layouts):
            data = data.tobytes()
            assert unpadded(serialize_message(message), layout) == data, type(message)
            assert all(data[p] == 0 for p in layout.padding)
    description = config.description(T0_NS)
    assert ros_conversion.serialized_model(description) == serialize_message(
        ros_messages.model_message(description))


def test_padding_is_where_cdr_aligns():
    """The layout puts padding exactly before the 8-byte fields, after the frame string."""
    layout = cdr.imu_layout('imu_link')
    # header: 4 encapsulation + 8 stamp + 4 length + 9 'imu_link\0' = 25; next double at 4 + 24
    assert layout.padding == (25, 26, 27)
    assert layout.size == 4 + 24 + 8 * (4 + 9 + 3 + 9 + 3 + 9)
    # 8 stamp + 4 length + 12 ('imu_link_ab\0') = 24: the doubles follow with no padding
    assert cdr.imu_layout('imu_link_ab').padding == ()


def rosbags_tf_message(typestore, stamp_ns: int, q, parent: str, child: str):
    """Return the tf2_msgs/TFMessage of one attitude, built field by field with rosbags' types."""
    types = typestore.types
    stamp = types['builtin_interfaces/msg/Time'](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
    # Scalar-first q = (w, x, y, z); ROS orders a quaternion x, y, z, w.
    rotation = types['geometry_msgs/msg/Quaternion'](x=q[1], y=q[2], z=q[3], w=q[0])
    translation = types['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)
    transform = types['geometry_msgs/msg/TransformStamped'](
        header=types['std_msgs/msg/Header'](stamp=stamp, frame_id=parent), child_frame_id=child,
        transform=types['geometry_msgs/msg/Transform'](translation=translation,
                                                       rotation=rotation))
    return types['tf2_msgs/msg/TFMessage'](transforms=[transform])


@pytest.mark.parametrize('parent, child', [('world', 'imu_link'), ('map', 'a'),
                                           ('w', 'frame_with_longer_name'), ('odom_', 'imu')])
def test_tf_encoder_matches_rosbags_serializer(config, parent, child):
    """Each /tf row equals rosbags' Jazzy serialization of the same TFMessage, padding aside."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    model = config.description(T0_NS).build_model()
    stamps = config.timebase(T0_NS).stamps_ns(0, 40)
    quaternions = model.quaternion_at_ticks(0, 40, config.dt_ns)
    rows = ros_conversion.serialized_tf(stamps, quaternions, child, parent)
    layout = cdr.tf_message_layout(parent, child)
    assert rows.shape == (40, layout.size)
    for stamp, q, row in zip(stamps.tolist(), quaternions, rows):
        data = row.tobytes()
        expected = bytes(typestore.serialize_cdr(
            rosbags_tf_message(typestore, stamp, q, parent, child), 'tf2_msgs/msg/TFMessage'))
        assert unpadded(expected, layout) == data
        assert all(data[p] == 0 for p in layout.padding)
        decoded = typestore.deserialize_cdr(data, 'tf2_msgs/msg/TFMessage')
        assert len(decoded.transforms) == 1
        assert decoded.transforms[0].header.frame_id == parent
        assert decoded.transforms[0].child_frame_id == child


def test_tf_padding_is_where_cdr_aligns():
    """The TFMessage layout pads after each frame string, before the next 4- or 8-byte field."""
    layout = cdr.tf_message_layout('world', 'imu_link')
    # 4 encapsulation + 4 sequence length + 8 stamp = 16; 4 length + 'world\0' (6) ends at 26,
    # the next length at 28; 4 + 'imu_link\0' (9) ends at 41, the doubles start at 4 + 40.
    assert layout.padding == (26, 27, 41, 42, 43)
    assert layout.size == 44 + 8 * (3 + 4)


def test_bag_tf_is_the_truth_at_every_tick(mcap_bag, config):
    """/tf: one transform world -> imu_link per tick n >= 0, the truth's stamp and rotation."""
    with BagReader(mcap_bag) as reader:
        tf = list(reader.messages('/tf'))
        truth = list(reader.messages('/truth/orientation'))
    assert len(tf) == len(truth) == TICKS + 1
    assert [t for t, _ in tf] == [t for t, _ in truth]
    for (_, message), (_, orientation) in zip(tf, truth):
        assert len(message.transforms) == 1
        transform = message.transforms[0]
        assert transform.header.stamp == orientation.header.stamp
        assert transform.header.frame_id == config.reference_frame_id == 'world'
        assert transform.child_frame_id == config.frame_id == 'imu_link'
        assert (transform.transform.translation.x, transform.transform.translation.y,
                transform.transform.translation.z) == (0.0, 0.0, 0.0)
        rotation = transform.transform.rotation
        assert (rotation.x, rotation.y, rotation.z, rotation.w) == (
            orientation.quaternion.x, orientation.quaternion.y, orientation.quaternion.z,
            orientation.quaternion.w)


def test_encode_refuses_missing_fields():
    """A layout programming error is reported, not silently zero-filled."""
    with pytest.raises(ValueError, match='quaternion'):
        cdr.quaternion_stamped_layout('w').encode(1, {'stamp_sec': 0, 'stamp_nanosec': 0})


def test_bag_topics_metadata_and_qos(mcap_bag, config):
    """metadata.yaml: version 9, the node's topics and types, transient-local model QoS."""
    with open(os.path.join(mcap_bag, 'metadata.yaml'), encoding='utf-8') as stream:
        metadata = yaml.safe_load(stream)['rosbag2_bagfile_information']
    assert metadata['version'] == 9 and metadata['storage_identifier'] == 'mcap'
    assert metadata['relative_file_paths'] == ['bag.mcap']
    assert json.loads(metadata['custom_data']['quat_ref_node.model']) == json.loads(
        config.description(T0_NS).to_json())
    with Reader(mcap_bag) as reader:
        topics = {c.topic: c for c in reader.connections}
        # Without sensor errors: exactly the topics of the exact virtual gyro.
        assert {t: c.msgtype for t, c in topics.items()} == {
            '/quat_ref/model': 'std_msgs/msg/String', '/clock': 'rosgraph_msgs/msg/Clock',
            '/imu/data_raw': 'sensor_msgs/msg/Imu',
            '/truth/orientation': 'geometry_msgs/msg/QuaternionStamped',
            '/truth/pose': 'geometry_msgs/msg/PoseStamped', '/tf': 'tf2_msgs/msg/TFMessage'}
        assert reader.message_count == 5 + 5 * TICKS
        assert reader.start_time == T0_NS
        assert reader.end_time == T0_NS + TICKS * config.dt_ns + 1
        model_qos = topics['/quat_ref/model'].ext.offered_qos_profiles
        assert [q.durability.name for q in model_qos] == ['TRANSIENT_LOCAL']
        assert model_qos[0].reliability.name == 'RELIABLE'
        assert topics['/imu/data_raw'].ext.offered_qos_profiles == [offered_qos(config)['imu']]
        # What a tf2 TransformBroadcaster offers: reliable, volatile.
        tf_qos = topics['/tf'].ext.offered_qos_profiles
        assert [(q.reliability.name, q.durability.name) for q in tf_qos] == [
            ('RELIABLE', 'VOLATILE')]


def test_bag_read_by_rosbags_equals_core(mcap_bag, config, block):
    """The rosbags reader decodes stamps and values that equal the core's ticks exactly."""
    with BagReader(mcap_bag) as reader:
        imu = list(reader.messages('/imu/data_raw'))
        truth = list(reader.messages('/truth/pose'))
        clock = list(reader.messages('/clock'))
        assert reader.model_description('quat_ref/model') == config.description(T0_NS)
    expected_stamps = block.stamps_ns.tolist()
    assert [t for t, _ in imu] == expected_stamps
    assert [ros_conversion.ns_from_time(m.header.stamp) for _, m in imu] == expected_stamps
    rates = numpy.array([[m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z]
                         for _, m in imu])
    forces = numpy.array([[m.linear_acceleration.x, m.linear_acceleration.y,
                           m.linear_acceleration.z] for _, m in imu])
    assert numpy.array_equal(rates, block.rates)
    assert numpy.array_equal(forces, block.specific_force)
    assert all(m.orientation_covariance[0] == -1.0 and m.header.frame_id == 'imu_link'
               for _, m in imu)
    assert [t for t, _ in truth] == [T0_NS] + expected_stamps
    xyzw = numpy.array([[m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
                         m.pose.orientation.w] for _, m in truth])
    assert numpy.array_equal(xyzw[0], [0.0, 0.0, 0.0, 1.0])
    assert numpy.array_equal(xyzw[1:], to_xyzw(block.quaternions))
    assert [ros_conversion.ns_from_time(m.clock) for _, m in clock] == [T0_NS] + expected_stamps


def test_bag_read_by_mcap_packages(mcap_bag, block):
    """The mcap reader validates every CRC and mcap_ros2 decodes the same values."""
    with open(os.path.join(mcap_bag, 'bag.mcap'), 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()], validate_crcs=True)
        header = reader.get_header()
        summary = reader.get_summary()
        decoded = {}
        for _, channel, message, value in reader.iter_decoded_messages(log_time_order=True):
            decoded.setdefault(channel.topic, []).append((message.log_time, value))
        # The non-seeking reader checks the data-section CRC too.
        stream.seek(0)
        records = list(make_reader(stream, validate_crcs=True).iter_messages())
    assert header.profile == 'ros2'
    assert summary.statistics.message_count == 5 + 5 * TICKS == len(records)
    assert {schema.encoding for schema in summary.schemas.values()} == {'ros2msg'}
    for channel in summary.channels.values():
        assert channel.message_encoding == 'cdr'
        assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
        assert parse_qos(channel.metadata['offered_qos_profiles'])
    imu = decoded['/imu/data_raw']
    assert [t for t, _ in imu] == block.stamps_ns.tolist()
    assert numpy.array_equal([[m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z]
                              for _, m in imu], block.rates)
    orientation = decoded['/truth/orientation'][1:]
    assert numpy.array_equal([[m.quaternion.x, m.quaternion.y, m.quaternion.z, m.quaternion.w]
                              for _, m in orientation], to_xyzw(block.quaternions))
    model = decoded['/quat_ref/model']
    assert len(model) == 1 and json.loads(model[0][1].data)['t0_ns'] == T0_NS
    transforms = [m.transforms for _, m in decoded['/tf'][1:]]
    assert all(len(t) == 1 for t in transforms)
    assert numpy.array_equal([[t[0].transform.rotation.x, t[0].transform.rotation.y,
                               t[0].transform.rotation.z, t[0].transform.rotation.w]
                              for t in transforms], to_xyzw(block.quaternions))


def raw_messages(path: str) -> list:
    """Return every (topic, log time, bytes) of a bag, in the order rosbags reads them."""
    with Reader(path) as reader:
        return [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]


def test_same_input_gives_identical_bags(tmp_path, config, mcap_bag):
    """Two runs give the same message bytes; with the same folder name, the same files."""
    again = str(tmp_path / 'bag')
    write_bag(config, again)
    assert raw_messages(again) == raw_messages(mcap_bag)
    for name in ('bag.mcap', 'metadata.yaml'):
        with open(os.path.join(again, name), 'rb') as a, \
                open(os.path.join(mcap_bag, name), 'rb') as b:
            assert a.read() == b.read(), name


def test_sqlite3_bag_holds_the_same_messages(tmp_path, config, mcap_bag):
    """The SQLite storage holds the same messages, stamps and bytes as MCAP."""
    path = str(tmp_path / 'bag')
    write_bag(config, path, storage='sqlite3')
    with open(os.path.join(path, 'metadata.yaml'), encoding='utf-8') as stream:
        metadata = yaml.safe_load(stream)['rosbag2_bagfile_information']
    assert metadata['version'] == 9 and metadata['storage_identifier'] == 'sqlite3'
    assert sorted(raw_messages(path)) == sorted(raw_messages(mcap_bag))


def test_cli_writes_bag_and_refuses_to_overwrite(tmp_path):
    """quat_ref bag writes a readable bag, then refuses an existing path with exit status 2."""
    out = str(tmp_path / 'regress')
    args = ['bag', '--k1', '0.02', '--dt', '0.005', '--duration', '2', '--out', out]
    first = quat_ref(*args)
    assert first.returncode == 0, first.stderr
    assert 'wrote' in first.stdout and '400 ticks' in first.stdout
    with BagReader(out) as reader:
        assert reader.topics()['/imu/data_raw'].count == 400
        assert reader.model_description('quat_ref/model').parameters['k1'] == 0.02
    second = quat_ref(*args)
    assert second.returncode == 2
    assert 'exists already' in second.stderr and 'never overwrites' in second.stderr
    no_duration = quat_ref('bag', '--out', str(tmp_path / 'other'))
    assert no_duration.returncode == 2 and '--duration' in no_duration.stderr
    assert not os.path.exists(str(tmp_path / 'other'))
    empty = quat_ref('bag', '--duration', '1', '--out', '')
    assert empty.returncode == 2 and '--out DIR' in empty.stderr


def test_an_unwritable_out_folder_is_a_clear_error(tmp_path, monkeypatch, capsys):
    """A folder that cannot be created (no permission): exit status 2 and what to do."""
    from quat_ref_node.cli import main
    from quat_ref_node.formats import bags

    def refuse(path, *args, **kwargs):
        raise PermissionError(13, 'Permission denied', path)
    monkeypatch.setattr(bags.os, 'mkdir', refuse)  # root ignores a read-only folder's mode
    status = main(['bag', '--duration', '0.05', '--out', str(tmp_path / 'regress')])
    err = capsys.readouterr().err
    assert status == 2, err
    assert 'cannot create' in err and 'Permission denied' in err and 'writable --out' in err
