"""
``quat_ref evaluate`` on damaged or unexpected bags: exit status 2, never a traceback.

A truncated or corrupted file, a model topic of another type, a truth topic without
orientation, a hostile model message: each is an error naming it.
Every message of the estimate topic is used or rejected with a reason, so the counts add up.
"""

import json
import os
import shutil
import sqlite3

from derived_bags import derive_bag, TYPESTORE
import pytest
from quat_ref_node.cli import main
from quat_ref_node.formats.bags import BagError, BagReader, write_bag
from quat_ref_node.parameters import resolve
from rosbags.rosbag2 import Reader, StoragePlugin, Writer

TICKS = 500
CONFIG = {'k1': 0.3, 'k2': -0.2, 'k3': 0.5, 'dt': 0.01, 'duration': TICKS * 0.01}
#: A PoseStamped message's CDR with its frame_id length made huge, as one flipped bit does.
LENGTH_BYTE = 12


@pytest.fixture(scope='module')
def bag_of(tmp_path_factory):
    """Return a function giving the folder of a quat_ref bag in a storage, written once."""
    written = {}

    def bag(storage: str) -> str:
        if storage not in written:
            written[storage] = str(tmp_path_factory.mktemp(storage) / 'bag')
            write_bag(resolve(CONFIG), written[storage], storage)
        return written[storage]
    return bag


def evaluate(capsys, *args):
    """Run ``quat_ref evaluate`` in process; return (status, stdout, stderr)."""
    status = main(['evaluate', *map(str, args)])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def storage_file(folder: str) -> str:
    """Return the path of the bag's one storage file (.mcap or .db3)."""
    return next(os.path.join(folder, name) for name in os.listdir(folder)
                if name != 'metadata.yaml')


def damaged_copy(source: str, destination, damage) -> str:
    """Copy a bag, apply ``damage(path, size)`` to its storage file; return the copy."""
    shutil.copytree(source, destination)
    path = storage_file(str(destination))
    damage(path, os.path.getsize(path))
    return str(destination)


def truncate_to(length):
    """Return a damage that truncates the file to ``length(size)`` bytes."""
    def damage(path, size):
        os.truncate(path, length(size))
    return damage


def flip_at(offset):
    """Return a damage that inverts 16 bytes at ``offset(size)``."""
    def damage(path, size):
        with open(path, 'r+b') as stream:
            stream.seek(min(offset(size), size - 16))
            data = stream.read(16)
            stream.seek(-len(data), os.SEEK_CUR)
            stream.write(bytes(byte ^ 0xFF for byte in data))
    return damage


#: Lengths to truncate to. SQLite ignores a torn last page, so it loses a whole one.
TRUNCATIONS = {'empty': lambda size: 0, '8 bytes': lambda size: 8, '100 bytes': lambda size: 100,
               'half': lambda size: size // 2, 'all but one byte': lambda size: size - 1,
               'all but one page': lambda size: size - 4096}


@pytest.mark.parametrize('storage, truncation', [
    (storage, truncation) for storage in ('mcap', 'sqlite3') for truncation in TRUNCATIONS
    if (storage, truncation) != ('sqlite3', 'all but one byte')])
def test_a_truncated_bag_cannot_be_read(capsys, tmp_path, bag_of, storage, truncation):
    """Truncated anywhere: exit 2, 'cannot read' naming the bag and what to do."""
    damaged = damaged_copy(bag_of(storage), tmp_path / 'damaged',
                           truncate_to(TRUNCATIONS[truncation]))
    status, out, err = evaluate(capsys, damaged, '--estimate', '/truth/pose')
    assert status == 2, err
    assert err.startswith(f'quat_ref evaluate: error: cannot read {damaged}'), err
    assert 'record it again' in err and 'Traceback' not in err and out == ''


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
@pytest.mark.parametrize('eighth', range(9))
def test_corrupted_bytes_are_never_a_traceback(capsys, tmp_path, bag_of, storage, eighth):
    """Bytes inverted anywhere: exit 2 saying what cannot be read, or a result despite them."""
    damaged = damaged_copy(bag_of(storage), tmp_path / 'damaged',
                           flip_at(lambda size: size * eighth // 8))
    status, _, err = evaluate(capsys, damaged, '--estimate', '/truth/pose')
    assert status in (0, 2), err
    assert status == 0 or 'cannot read' in err or 'cannot decode' in err
    assert 'Traceback' not in err


def test_a_chunk_that_fails_its_checksum_is_an_error_while_reading(capsys, tmp_path, bag_of):
    """The damage shows only once the messages are read (lazily): still a clear error."""
    damaged = damaged_copy(bag_of('mcap'), tmp_path / 'damaged', flip_at(lambda size: size // 2))
    with BagReader(damaged) as reader:  # opens: the summary is intact
        with pytest.raises(BagError, match='cannot read /truth/pose in .*record it again'):
            list(reader.messages('/truth/pose'))


def test_a_model_topic_of_another_type_is_named(capsys, bag_of):
    """--model-topic naming a PoseStamped topic: its type and the type it must have."""
    status, _, err = evaluate(capsys, bag_of('mcap'), '--estimate', '/truth/pose',
                              '--model-topic', '/truth/pose')
    assert status == 2, err
    assert ('error: /truth/pose is geometry_msgs/msg/PoseStamped, not std_msgs/msg/String: '
            in err)


def test_a_truth_topic_without_orientation_is_named(capsys, tmp_path, bag_of):
    """The raw IMU as --truth-topic (orientation not provided): it carries no orientation."""
    no_model = str(tmp_path / 'no_model')
    derive_bag(bag_of('mcap'), no_model, {}, drop=['/quat_ref/model'])
    status, _, err = evaluate(capsys, no_model, '--estimate', '/truth/pose', '--truth-topic',
                              '/imu/data_raw')
    assert status == 2, err
    assert 'error: /imu/data_raw carries no orientation' in err and '--truth-topic' in err


@pytest.mark.parametrize('text', [
    '[' * 100_000 + ']' * 100_000,
    '{"a": ' * 100_000 + '0' + '}' * 100_000,
    json.dumps('x' * 5_000_000),
    'x' * 5_000_000,
], ids=['deep array', 'deep object', '5 MB JSON string', '5 MB of text'])
def test_a_hostile_model_message_is_not_a_model_description(capsys, tmp_path, bag_of, text):
    """Nesting too deep to parse or megabytes of text: exit 2 (never 1, 'threshold exceeded')."""
    hostile = str(tmp_path / 'hostile')
    derive_bag(bag_of('mcap'), hostile, {'/quat_ref/model': (
        'std_msgs/msg/String', [(0, TYPESTORE.types['std_msgs/msg/String'](data=text))])},
        drop=['/quat_ref/model'])
    status, _, err = evaluate(capsys, hostile, '--estimate', '/truth/pose', '--threshold-deg',
                              '0')
    assert status == 2, err
    assert 'does not hold a quat_ref_node model description' in err
    assert 'Traceback' not in err and len(err) < 2000


def replace_message(source: str, destination: str, topic: str, index: int, data: bytes) -> None:
    """Copy an MCAP bag with the bytes of message ``index`` of ``topic`` replaced."""
    with Reader(source) as reader, Writer(destination, version=9,
                                          storage_plugin=StoragePlugin.MCAP) as writer:
        copied = {c.id: writer.add_connection(c.topic, c.msgtype, typestore=TYPESTORE)
                  for c in reader.connections}
        seen = 0
        for connection, timestamp, raw in reader.messages():
            if connection.topic == topic:
                raw, seen = (data if seen == index else raw), seen + 1
            writer.write(copied[connection.id], timestamp, raw)


def damage_row(folder: str, topic: str, index: int, change) -> None:
    """Apply ``change(cursor, row id, data)`` to message ``index`` of ``topic`` in SQLite."""
    database = sqlite3.connect(storage_file(folder))
    row, data = database.execute(
        'SELECT messages.id, data FROM messages JOIN topics ON topics.id = topic_id '
        'WHERE name = ? ORDER BY timestamp LIMIT 1 OFFSET ?', (topic, index)).fetchone()
    change(database, row, data)
    database.commit()
    database.close()


def flip_length(database, row, data) -> None:
    """Set the top bit of the frame_id length: the message no longer decodes."""
    data = bytearray(data)
    data[LENGTH_BYTE + 3] ^= 0x80
    database.execute('UPDATE messages SET data = ? WHERE id = ?', (bytes(data), row))


def move_to_no_topic(database, row, data) -> None:
    """Give the message a topic id that does not exist: it is lost to its topic."""
    database.execute('UPDATE messages SET topic_id = 999 WHERE id = ?', (row,))


def assert_counts_add_up(out: str, report: dict, reason: str) -> None:
    """One message of TICKS + 1 is rejected for ``reason``: used + rejected = all of them."""
    assert report['count'] == TICKS and report['rejected_total'] == 1
    assert report['rejected'][reason] == 1
    assert f'/truth/pose (geometry_msgs/msg/PoseStamped, {TICKS + 1} messages)' in out
    assert f'samples: {TICKS} used, 1 rejected (1 {reason})' in out
    assert f'{reason}: 1 message(s) of /truth/pose' in out


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_an_undecodable_message_is_counted_with_its_reason(capsys, tmp_path, bag_of, storage):
    """One message whose CDR is damaged: rejected as 'undecodable', the reason printed."""
    source = bag_of(storage)
    damaged = str(tmp_path / 'damaged')
    if storage == 'mcap':
        replace_message(source, damaged, '/truth/pose', 200, b'\x00\x01\x00\x00garbage')
    else:
        shutil.copytree(source, damaged)
        damage_row(damaged, '/truth/pose', 200, flip_length)
    report = tmp_path / 'report.json'
    status, out, err = evaluate(capsys, damaged, '--estimate', '/truth/pose', '--report',
                                report)
    assert status == 0, err
    assert_counts_add_up(out, json.loads(report.read_text()), 'undecodable')
    assert 'the first, logged at 2000000000 ns:' in out


def test_a_message_missing_from_the_storage_is_counted(capsys, tmp_path, bag_of):
    """A message the metadata lists but the storage lost: rejected as 'missing'."""
    damaged = str(tmp_path / 'damaged')
    shutil.copytree(bag_of('sqlite3'), damaged)
    damage_row(damaged, '/truth/pose', 200, move_to_no_topic)
    report = tmp_path / 'report.json'
    status, out, err = evaluate(capsys, damaged, '--estimate', '/truth/pose', '--report',
                                report)
    assert status == 0, err
    assert_counts_add_up(out, json.loads(report.read_text()), 'missing')
