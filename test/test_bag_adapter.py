"""
The block-writing adapter to rosbags' Writer, and the message counts of ``quat_ref bag``.

:class:`~quat_ref_node.formats.bag_storage.BagWriter` keeps rosbags' own bookkeeping (``counts``,
``min_timestamp``, ``max_timestamp``) when it writes whole blocks: these tests fail if rosbags
renames those internals or changes what they mean, by comparing with rosbags' own
per-message writer. The count a bag reports is what a reader finds, whatever the per-tick
topics are.
"""

import sqlite3

import numpy
import pytest
from quat_ref_node.core.motion.ticks import compute_block
from quat_ref_node.formats import bag_storage, bags, ros_conversion, topics
from quat_ref_node.parameters import resolve
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
from rosbags.typesys import get_typestore, Stores
import yaml

T0_NS = 1_700_000_000_000_000_123
VALUES = {'k1': 0.048, 'k2': 0.012, 'k3': 0.012, 'dt': 0.01, 'start_time_ns': T0_NS}
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def metadata(path: str) -> dict:
    """Return a bag's metadata.yaml."""
    with open(f'{path}/metadata.yaml', encoding='utf-8') as stream:
        return yaml.safe_load(stream)['rosbag2_bagfile_information']


def raw_messages(path: str) -> list:
    """Return every (topic, log time, bytes) of a bag, in log-time order."""
    with Reader(path) as reader:
        return [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]


def tick_blocks(config, sizes):
    """Return ``[(stamps, [(topic key, rows)])]`` of consecutive blocks of the given sizes."""
    model = config.description(T0_NS).build_model()
    timebase = config.timebase(T0_NS)
    blocks, first = [], 1
    for size in sizes:
        block = compute_block(model, timebase, first, size, config.modelled_gravity)
        blocks.append((block.stamps_ns, ros_conversion.serialized_ticks(
            block.stamps_ns, block.quaternions, block, config.frame_id,
            config.reference_frame_id, clock=True)))
        first += size
    return blocks


def write(path: str, writer_class, storage: StoragePlugin, by_rows: bool) -> None:
    """Write a model message and three blocks of ticks (one empty) through ``writer_class``."""
    config = resolve(VALUES)
    qos = bags.offered_qos(config)
    with writer_class(path, version=9, storage_plugin=storage) as writer:
        connections = {key: writer.add_connection(
            bags.bag_topic(key), topics.TOPICS[key][1], typestore=TYPESTORE,
            offered_qos_profiles=[qos[key]]) for key in bags.bag_topic_keys()}
        model = numpy.frombuffer(ros_conversion.serialized_model(config.description(T0_NS)),
                                 dtype=numpy.uint8)
        blocks = [(numpy.array([T0_NS], dtype=numpy.int64), [('model', model[None, :])])]
        for stamps, rows in blocks + tick_blocks(config, [5, 0, 7]):
            if by_rows:
                writer.write_rows([connections[key] for key, _ in rows], stamps,
                                  [payload for _, payload in rows])
                continue
            for index, stamp in enumerate(stamps.tolist()):
                for key, payload in rows:
                    writer.write(connections[key], stamp, payload[index].tobytes())


def test_rosbags_writer_has_the_internals_the_adapter_relies_on(tmp_path):
    """Writer: STORAGE_PLUGINS, storage, counts and the timestamps; Sqlite3Writer: cursor."""
    assert {StoragePlugin.MCAP, StoragePlugin.SQLITE3} <= set(Writer.STORAGE_PLUGINS)
    writer = Writer(tmp_path / 'fresh', version=9)
    assert writer.storage is None and writer.counts == {}
    assert writer.min_timestamp == 2**63 - 1 and writer.max_timestamp == 0
    adapter = bag_storage.BagWriter(tmp_path / 'adapter', version=9,
                                    storage_plugin=StoragePlugin.SQLITE3)
    adapter.open()
    try:
        assert isinstance(adapter.storage, bag_storage.Sqlite3Storage)
        assert isinstance(adapter.storage, Sqlite3Writer)
        assert isinstance(adapter.storage.cursor, sqlite3.Cursor)
        connection = adapter.add_connection('/clock', 'rosgraph_msgs/msg/Clock',
                                            typestore=TYPESTORE)
        assert adapter.counts == {connection.id: 0}
    finally:
        adapter.abort()


@pytest.mark.parametrize('storage', [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_rows_give_what_per_message_writes_give(tmp_path, storage):
    """Blocks through the adapter: the metadata and messages of rosbags' own write()."""
    ours, theirs = str(tmp_path / 'ours' / 'bag'), str(tmp_path / 'theirs' / 'bag')
    (tmp_path / 'ours').mkdir()
    (tmp_path / 'theirs').mkdir()
    write(ours, bag_storage.BagWriter, storage, by_rows=True)
    write(theirs, Writer, storage, by_rows=False)
    assert metadata(ours) == metadata(theirs)
    assert metadata(ours)['message_count'] == 1 + 4 * 12
    assert metadata(ours)['starting_time']['nanoseconds_since_epoch'] == T0_NS
    assert raw_messages(ours) == raw_messages(theirs)


def reader_counts(path: str) -> dict:
    """Return the message count per topic, counted by reading every message."""
    counts = {}
    for topic, _, _ in raw_messages(path):
        counts[topic] = counts.get(topic, 0) + 1
    return counts


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_the_reported_count_is_what_a_reader_finds(tmp_path, storage):
    """BagResult.messages, metadata.yaml and the messages read back agree."""
    result = bags.write_bag(resolve({**VALUES, 'duration': 0.37}), str(tmp_path / 'bag'),
                            storage, block_ticks=10)
    counts = reader_counts(result.path)
    assert result.ticks == 37
    assert result.messages == sum(counts.values()) == metadata(result.path)['message_count']
    assert counts['/imu/data_raw'] == 37 and counts['/quat_ref/model'] == 1


def test_a_new_per_tick_topic_is_in_the_bag_and_its_count(tmp_path, monkeypatch):
    """One more entry of TICK_TOPICS: a connection, its messages, and a count that includes it."""
    serialized_ticks, tick_topics = ros_conversion.serialized_ticks, topics.TICK_TOPICS

    def with_a_copy_of_the_pose(*args, **kwargs):
        with monkeypatch.context() as before:  # the rows of the topics it knows
            before.setattr(ros_conversion, 'TICK_TOPICS', tick_topics)
            rows = serialized_ticks(*args, **kwargs)
        return rows + [('pose_copy', dict(rows)['pose'])]
    monkeypatch.setitem(topics.TOPICS, 'pose_copy',
                        ('truth/pose_copy', 'geometry_msgs/msg/PoseStamped'))
    monkeypatch.setattr(ros_conversion, 'TICK_TOPICS',
                        topics.TICK_TOPICS + ('pose_copy',))
    monkeypatch.setattr(ros_conversion, 'serialized_ticks', with_a_copy_of_the_pose)
    result = bags.write_bag(resolve({**VALUES, 'duration': 0.2}), str(tmp_path / 'bag'))
    counts = reader_counts(result.path)
    assert counts['/truth/pose_copy'] == counts['/truth/pose'] == 21
    assert result.messages == sum(counts.values()) == 1 + 5 * 21 - 1 + 21
    assert metadata(result.path)['message_count'] == result.messages
