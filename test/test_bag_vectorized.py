"""
The package's own topics read vectorized give rosbags' values to the bit, and refuse the rest.

Bags of ``quat_ref bag`` (MCAP and SQLite, with and without the error model, with navigation)
are read twice: through :mod:`quat_ref_node.formats.bag_records` and through rosbags'
deserializer (the fast path switched off); every field, ``quat_ref allan``'s series and
``quat_ref evaluate``'s reports must be identical. Bags written with rosbags' own serializer in
a layout the fast path does not know (big-endian CDR, frames that change length or content)
must be refused by it and read by rosbags.
"""

import argparse
import json

import numpy
import pytest
from quat_ref_node.cli import allan, build_parser, main
from quat_ref_node.formats import bag_records
from quat_ref_node.formats.bags import BagReader, write_bag
from quat_ref_node.parameters import resolve
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

TICKS = 300
BASE = {'dt': 0.01, 'duration': TICKS * 0.01}
THREE_FREQUENCY = {'k1': 0.048, 'k2': 0.012, 'k3': 0.012}
CASES = {
    'plain': THREE_FREQUENCY,
    'errors': {**THREE_FREQUENCY, 'error_model': 'tactical', 'error_seed': 3},
    'navigation': {'model': 'coning', 'alpha': 0.01, 'omega': 6.0, 'earth_rate': True,
                   'translation': 'circle', 'translation.radius': 20.0,
                   'translation.speed': 4.0, 'lever_arm': [0.5, 0.0, 0.2],
                   'body_frame_id': 'base_link', 'magnetometer': True,
                   'publish_odometry': True, 'error_model': 'consumer'},
}
#: The fixed-layout topics of a bag and the evaluate runs of each case.
TOPICS = ('/imu/data_raw', '/truth/imu', '/truth/orientation', '/truth/pose', '/truth/odometry')
ESTIMATES = {'plain': ['/truth/orientation', '/truth/pose'],
             'errors': ['/truth/pose'],
             'navigation': ['/truth/odometry', '/truth/pose']}
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """Return the bags: (case, storage) -> path."""
    folder = tmp_path_factory.mktemp('vectorized')
    paths = {}
    for case, values in CASES.items():
        for storage in ('mcap', 'sqlite3'):
            path = str(folder / f'{case}_{storage}')
            write_bag(resolve({**BASE, **values}), path, storage)
            paths[case, storage] = path
    return paths


def all_columns(path):
    """Return every field of the bag's fixed-layout topics: topic -> Columns."""
    with BagReader(path) as reader:
        found = [reader.find_topic(name) for name in TOPICS]
        return {topic.name: reader.columns(topic, list(bag_records.LAYOUTS[topic.msgtype][2]))
                for topic in found if topic is not None}


def assert_same_columns(fast, slow):
    """Assert two Columns hold the same stamps and values, bit for bit."""
    assert fast.stamps_ns.dtype == slow.stamps_ns.dtype == numpy.int64
    assert fast.stamps_ns.tobytes() == slow.stamps_ns.tobytes()
    assert fast.values.keys() == slow.values.keys()
    for path, values in fast.values.items():
        assert values.dtype == slow.values[path].dtype and values.shape == slow.values[path].shape
        assert values.tobytes() == slow.values[path].tobytes(), path


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
@pytest.mark.parametrize('case', list(CASES))
def test_every_field_is_the_same_through_both_paths(bags, monkeypatch, case, storage):
    """Each fixed-layout topic is read vectorized, with rosbags' values and stamps exactly."""
    fast = all_columns(bags[case, storage])
    monkeypatch.setattr(bag_records, 'topic_rows', lambda storage, topic: None)
    slow = all_columns(bags[case, storage])
    expected = {'/imu/data_raw', '/truth/orientation', '/truth/pose'} | (
        {'/truth/imu'} if case != 'plain' else set()) | (
        {'/truth/odometry'} if case == 'navigation' else set())
    assert set(fast) == set(slow) == expected
    for name in fast:
        assert fast[name].vectorized and not slow[name].vectorized, name
        assert len(fast[name].stamps_ns) == TICKS + (name not in ('/imu/data_raw', '/truth/imu'))
        assert_same_columns(fast[name], slow[name])


def allan_series(path):
    """Return quat_ref allan's series of the bag (its own parsing of the arguments)."""
    args = build_parser().parse_args(['allan', path])
    assert isinstance(args, argparse.Namespace)
    return allan.series_from_bag(args)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
@pytest.mark.parametrize('case', ['errors', 'navigation'])
def test_allan_reads_the_same_series_through_both_paths(bags, monkeypatch, case, storage):
    """The errors analysed, the tick and the notes are the same to the bit."""
    fast = allan_series(bags[case, storage])
    monkeypatch.setattr(bag_records, 'topic_rows', lambda storage, topic: None)
    slow = allan_series(bags[case, storage])
    assert (fast.source, fast.dt_ns, fast.notes) == (slow.source, slow.dt_ns, slow.notes)
    for sensor in ('gyro', 'accel'):
        assert fast.errors[sensor].tobytes() == slow.errors[sensor].tobytes()


def evaluate_report(tmp_path, path, estimate, name):
    """Return the JSON report and the output of quat_ref evaluate of ``estimate``."""
    report = tmp_path / f'{name}.json'
    report.unlink(missing_ok=True)  # quat_ref never overwrites: a new run
    assert main(['evaluate', path, '--estimate', estimate, '--report', str(report)]) == 0
    return report.read_bytes()


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
@pytest.mark.parametrize('case', list(CASES))
def test_evaluate_reports_the_same_through_both_paths(bags, tmp_path, monkeypatch, capsys,
                                                      case, storage):
    """The reports (every error statistic, as JSON) and the printed lines are identical."""
    reads = []
    original = BagReader.columns

    def recording(self, topic, *args, **kwargs):
        columns = original(self, topic, *args, **kwargs)
        reads.append((topic.name, columns.vectorized))
        return columns
    monkeypatch.setattr(BagReader, 'columns', recording)
    for estimate in ESTIMATES[case]:
        fast = evaluate_report(tmp_path, bags[case, storage], estimate, 'fast')
        fast_lines = capsys.readouterr().out
        with monkeypatch.context() as switched:
            switched.setattr(bag_records, 'topic_rows', lambda storage, topic: None)
            slow = evaluate_report(tmp_path, bags[case, storage], estimate, 'slow')
        assert fast == slow
        assert fast_lines.replace('fast.json', 'slow.json') == capsys.readouterr().out
        assert json.loads(fast)['count'] > 0
    assert reads == [(estimate, vectorized) for estimate in ESTIMATES[case]
                     for vectorized in (True, False)]


def write_foreign_bag(path, messages, little_endian=True, storage=StoragePlugin.MCAP):
    """Write Imu messages [(stamp ns, frame_id)] with rosbags' serializer on /imu/data_raw."""
    types = TYPESTORE.types
    with Writer(path, version=9, storage_plugin=storage) as writer:
        connection = writer.add_connection('/imu/data_raw', 'sensor_msgs/msg/Imu',
                                           typestore=TYPESTORE)
        for index, (stamp, frame) in enumerate(messages):
            sec, nanosec = divmod(stamp, 10**9)
            vector = types['geometry_msgs/msg/Vector3']
            message = types['sensor_msgs/msg/Imu'](
                header=types['std_msgs/msg/Header'](
                    stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec),
                    frame_id=frame),
                orientation=types['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0),
                orientation_covariance=numpy.full(9, 0.5 + index),
                angular_velocity=vector(x=0.1 * index, y=-0.2, z=1e-300 * index),
                angular_velocity_covariance=numpy.zeros(9),
                linear_acceleration=vector(x=1.0, y=2.0, z=9.8 + index),
                linear_acceleration_covariance=numpy.zeros(9))
            data = (TYPESTORE.serialize_cdr(message, 'sensor_msgs/msg/Imu') if little_endian
                    else TYPESTORE.serialize_cdr(message, 'sensor_msgs/msg/Imu',
                                                 little_endian=False))
            writer.write(connection, stamp, data)


@pytest.mark.parametrize('storage', [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
@pytest.mark.parametrize('frames, little_endian, vectorized', [
    (['imu_link'] * 4, True, True),  # rosbags' serializer, the package's layout: fast
    (['a_longer_frame'] * 4, True, True),  # another frame, of another length: its layout
    (['imu_link'] * 4, False, False),  # big-endian CDR
    (['imu_link', 'imu', 'imu_link', 'imu'], True, False),  # frames of different lengths
    (['imu_a', 'imu_b', 'imu_a', 'imu_b'], True, False),  # same length, other bytes
])
def test_the_fast_path_refuses_what_is_not_its_layout(tmp_path, frames, little_endian,
                                                      vectorized, storage):
    """Another layout falls back to rosbags; either way the values are the messages'."""
    path = str(tmp_path / 'foreign')
    stamps = [10**9 + 10**7 * n for n in range(len(frames))]
    write_foreign_bag(path, list(zip(stamps, frames)), little_endian, storage)
    with BagReader(path) as reader:
        topic = reader.find_topic('/imu/data_raw')
        columns = reader.columns(topic, [('angular_velocity',), ('linear_acceleration',),
                                         ('orientation_covariance',)])
    assert columns.vectorized == vectorized
    index = numpy.arange(len(frames))
    assert columns.stamps_ns.tolist() == stamps
    assert columns.values[('angular_velocity',)].tolist() == [
        [0.1 * n, -0.2, 1e-300 * n] for n in index]
    assert columns.values[('linear_acceleration',)].tolist() == [
        [1.0, 2.0, 9.8 + n] for n in index]
    assert columns.values[('orientation_covariance',)].tolist() == [
        [0.5 + n] * 9 for n in index]


def test_log_times_out_of_order_fall_back(tmp_path):
    """Messages logged out of stamp order are left to rosbags, which orders them."""
    path = str(tmp_path / 'unordered')
    write_foreign_bag(path, [(second * 10**9, 'imu_link') for second in (3, 1, 2)])
    assert bag_records.topic_rows(bag_records.storage_file(path), '/imu/data_raw') is None
    with BagReader(path) as reader:
        columns = reader.columns(reader.find_topic('/imu/data_raw'), [('angular_velocity',)])
    assert not columns.vectorized
    assert columns.stamps_ns.tolist() == [10**9, 2 * 10**9, 3 * 10**9]
