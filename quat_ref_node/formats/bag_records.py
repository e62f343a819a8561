"""
The package's own topics read back vectorized: a bag's CDR rows of one topic as numpy arrays.

rosbags deserializes each message into an object (about 10,000 messages/s). The topics the
virtual gyro publishes have a fixed layout (:mod:`.cdr`): :func:`topic_rows` reads a topic's
serialized messages straight from a single-file, uncompressed bag (SQLite with one query, MCAP
through its chunk and message indexes with numpy gathers), and :func:`fixed_records` views them
as the layout's structured array, after checking every constant byte (encapsulation, string
lengths and frames, sequence lengths) against the layout the first message's frames give.

Either returns None for anything else, and the reader then falls back to rosbags: another
storage layout (compressed chunks, several files, no summary), messages of different sizes,
log times not strictly increasing (whose order rosbags decides), another message type, or a
message that differs from the layout (another frame length, big-endian or another alignment).
"""

import mmap
import os
import sqlite3
import struct
from typing import Callable, Dict, Optional, Tuple

import numpy
from numpy.lib.stride_tricks import as_strided, sliding_window_view
from numpy.typing import NDArray

from . import cdr
from .bag_storage import (INDEX_ENTRY, MAGIC, MESSAGE_PREFIX, OP_CHANNEL, OP_CHUNK,
                          OP_CHUNK_INDEX, OP_FOOTER, OP_MESSAGE, OP_MESSAGE_INDEX)

#: A topic's messages: their log times (ns, strictly increasing) and their bytes, one row each.
Rows = Tuple[NDArray[numpy.int64], NDArray[numpy.uint8]]

#: A field of a message: its attribute path, as rosbags and rclpy messages nest it.
Path = Tuple[str, ...]

#: The fixed layouts read vectorized: ROS type -> (layout from its frames, number of frames,
#: the layout's field of each attribute path). Vectors are x, y, z; quaternions x, y, z, w.
LAYOUTS: Dict[str, Tuple[Callable[..., cdr.CdrLayout], int, Dict[Path, str]]] = {
    'sensor_msgs/msg/Imu': (cdr.imu_layout, 1, {
        (name,): name for name in ('orientation', 'orientation_covariance', 'angular_velocity',
                                   'angular_velocity_covariance', 'linear_acceleration',
                                   'linear_acceleration_covariance')}),
    'geometry_msgs/msg/QuaternionStamped': (cdr.quaternion_stamped_layout, 1, {
        ('quaternion',): 'quaternion'}),
    'geometry_msgs/msg/PoseStamped': (cdr.pose_stamped_layout, 1, {
        ('pose', 'position'): 'position', ('pose', 'orientation'): 'orientation'}),
    'nav_msgs/msg/Odometry': (cdr.odometry_layout, 2, {
        ('pose', 'pose', 'position'): 'position', ('pose', 'pose', 'orientation'): 'orientation',
        ('pose', 'covariance'): 'pose_covariance', ('twist', 'twist', 'linear'): 'linear',
        ('twist', 'twist', 'angular'): 'angular', ('twist', 'covariance'): 'twist_covariance'}),
}

#: A message record's length field counts these bytes before the data: channel, sequence, times.
MESSAGE_FIELDS = MESSAGE_PREFIX - struct.calcsize('<BQ')
#: Footer record: opcode, length, summary start, summary offset start, summary CRC.
FOOTER = struct.Struct('<BQQQI')


#: The storage of each file name extension of a bag's data.
STORAGE_EXTENSIONS = {'.mcap': 'mcap', '.db3': 'sqlite3'}


def storage_file(bag: str) -> Optional[Tuple[str, str]]:
    """
    Return the storage and the path of a bag's one data file, or None for another bag.

    A bag split into several files, or compressed file by file (``.mcap.zstd``), is left to
    rosbags; so is one compressed message by message, whose bytes match no layout.

    :param bag: the bag folder, as rosbags opened it.
    """
    found = [name for name in sorted(os.listdir(bag))
             if os.path.splitext(name)[1] in STORAGE_EXTENSIONS]
    if len(found) != 1:
        return None
    return STORAGE_EXTENSIONS[os.path.splitext(found[0])[1]], os.path.join(bag, found[0])


def topic_rows(storage: Tuple[str, str], topic: str) -> Optional[Rows]:
    """
    Return the log times and serialized messages of ``topic``, or None to read it with rosbags.

    :param storage: the bag's :func:`storage_file`.
    :param topic: the exact topic name.
    """
    reader = {'mcap': _mcap_rows, 'sqlite3': _sqlite_rows}[storage[0]]
    try:
        rows = reader(storage[1], topic)
    except Exception:  # a damaged file fails anyhow: rosbags' reading says how, and where
        return None
    if rows is None or (len(rows[0]) > 1 and not (numpy.diff(rows[0]) > 0).all()):
        return None
    return rows


def _sqlite_rows(path: str, topic: str) -> Optional[Rows]:
    connection = sqlite3.connect(f'file:{path}?mode=ro', uri=True)
    try:
        found = connection.execute(
            'SELECT timestamp, data FROM messages WHERE topic_id IN '
            '(SELECT id FROM topics WHERE name = ?) ORDER BY timestamp, id', (topic,)).fetchall()
    finally:
        connection.close()
    if not found:
        return None
    times, blobs = zip(*found)
    size = len(blobs[0])
    if any(len(blob) != size for blob in blobs):
        return None
    rows = numpy.frombuffer(b''.join(blobs), dtype=numpy.uint8).reshape(len(blobs), size)
    return numpy.array(times, dtype=numpy.int64), rows


def _string(data: NDArray[numpy.uint8], offset: int) -> Tuple[str, int]:
    """Return an MCAP string at ``offset`` and the offset after it."""
    length = int(data[offset:offset + 4].view('<u4')[0])
    start = offset + 4
    return bytes(data[start:start + length]).decode('utf-8'), start + length


def _u64(data: NDArray[numpy.uint8], offset: int) -> int:
    return int(data[offset:offset + 8].view('<u8')[0])


def _summary(data: NDArray[numpy.uint8]) -> Optional[Tuple[Dict[str, Optional[int]], list]]:
    """Return the channels (topic -> id, None if several) and the chunk indexes, or None."""
    end = len(data) - len(MAGIC)
    if end < FOOTER.size + len(MAGIC) or bytes(data[end:]) != MAGIC:
        return None
    opcode, _, start, _, _ = FOOTER.unpack(bytes(data[end - FOOTER.size:end]))
    if opcode != OP_FOOTER or not start:
        return None
    channels, chunks = {}, []
    offset = start
    while offset < end - FOOTER.size:
        opcode, length = int(data[offset]), _u64(data, offset + 1)
        body = offset + 9
        if opcode == OP_CHANNEL:
            channel = int(data[body:body + 2].view('<u2')[0])
            topic, _ = _string(data, body + 4)
            # A topic of several channels (publishers of different types) is left to rosbags.
            channels[topic] = None if topic in channels else channel
        elif opcode == OP_CHUNK_INDEX:
            chunk_start = _u64(data, body + 16)
            size = int(data[body + 32:body + 36].view('<u4')[0])
            entries = data[body + 36:body + 36 + size]
            indexes = dict(zip(entries.reshape(-1, 10)[:, :2].copy().view('<u2')[:, 0].tolist(),
                               entries.reshape(-1, 10)[:, 2:].copy().view('<u8')[:, 0].tolist()))
            compression, _ = _string(data, body + 36 + size + 8)
            chunks.append((chunk_start, indexes, compression))
        offset = body + length
    return channels, chunks


def _gather(data: NDArray[numpy.uint8], positions: NDArray[numpy.int64],
            out: NDArray[numpy.uint8]) -> None:
    """Copy ``out``'s width of bytes from each position into its rows (strided if even)."""
    width = out.shape[1]
    if positions[0] < 0 or positions[-1] + width > len(data):
        raise ValueError('a message index points past the end of the file')
    steps = numpy.diff(positions)
    if len(steps) and steps[0] >= width and (steps == steps[0]).all():
        out[:] = as_strided(data[positions[0]:], shape=out.shape, strides=(int(steps[0]), 1))
    else:
        out[:] = sliding_window_view(data, width)[positions]


def _mcap_rows(path: str, topic: str) -> Optional[Rows]:
    with open(path, 'rb') as stream, mmap.mmap(stream.fileno(), 0,
                                               access=mmap.ACCESS_READ) as view:
        data = numpy.frombuffer(view, dtype=numpy.uint8)
        try:
            return _mcap_topic_rows(data, topic)
        finally:
            del data  # the map closes only when no array refers to it


def _mcap_topic_rows(data: NDArray[numpy.uint8], topic: str) -> Optional[Rows]:
    summary = _summary(data)
    if summary is None or summary[0].get(topic) is None:
        return None
    channel, chunks = summary[0][topic], summary[1]
    blocks, times = [], []
    for chunk_start, indexes, compression in chunks:
        if channel not in indexes:
            continue
        if compression or int(data[chunk_start]) != OP_CHUNK:
            return None
        compression_length = int(data[chunk_start + 37:chunk_start + 41].view('<u4')[0])
        records = chunk_start + 41 + compression_length + 8
        index = indexes[channel]
        if int(data[index]) != OP_MESSAGE_INDEX:
            return None
        size = int(data[index + 11:index + 15].view('<u4')[0])
        entries = numpy.frombuffer(bytes(data[index + 15:index + 15 + size]), dtype=INDEX_ENTRY)
        if not len(entries):
            continue
        blocks.append(records + entries['offset'].astype(numpy.int64))
        times.append(entries['log_time'].astype(numpy.int64))
    if not blocks:
        return None
    width = _u64(data, int(blocks[0][0]) + 1) - MESSAGE_FIELDS + MESSAGE_PREFIX
    rows = numpy.empty((sum(map(len, blocks)), width), dtype=numpy.uint8)
    done = 0
    for positions in blocks:
        _gather(data, positions, rows[done:done + len(positions)])
        done += len(positions)
    lengths = rows[:, 1:9].copy().view('<u8')[:, 0]
    if ((rows[:, 0] != OP_MESSAGE).any() or (lengths != int(lengths[0])).any()
            or (rows[:, 9:11].copy().view('<u2')[:, 0] != channel).any()):
        return None
    return numpy.concatenate(times), rows[:, MESSAGE_PREFIX:]


def _frames(row: NDArray[numpy.uint8], count: int) -> Optional[Tuple[str, ...]]:
    """Return the ``count`` strings after a header's stamp, as a fixed layout places them."""
    frames, offset = [], len(cdr.ENCAPSULATION) + 8
    for _ in range(count):
        offset += -(offset - len(cdr.ENCAPSULATION)) % 4
        length = int(row[offset:offset + 4].view('<u4')[0]) if offset + 4 <= len(row) else 0
        end = offset + 4 + length
        if not 0 < length <= len(row) - offset - 4 or row[end - 1] != 0:
            return None
        try:
            frames.append(bytes(row[offset + 4:end - 1]).decode('utf-8'))
        except UnicodeDecodeError:
            return None
        offset = end
    return tuple(frames)


def fixed_records(msgtype: str, rows: NDArray[numpy.uint8]) -> Optional[numpy.ndarray]:
    """
    Return the messages as the structured array of the package's layout of ``msgtype``, or None.

    :param msgtype: the ROS type of the topic.
    :param rows: its serialized messages, one per row (at least one).
    :returns: None if the type has no fixed layout here, or a message differs from the layout
        in any byte that is not a field or alignment padding.
    """
    if msgtype not in LAYOUTS or not len(rows):
        return None
    build, count, _ = LAYOUTS[msgtype]
    frames = _frames(rows[0], count)
    if frames is None:
        return None
    layout = build(*frames)
    if layout.size != rows.shape[1]:
        return None
    template = layout.encode(1, dict.fromkeys(layout.field_names, 0))[0]
    constant = numpy.ones(layout.size + 1, dtype=bool)
    constant[[*layout.padding, layout.size]] = False
    for kind, offset, *_ in layout.dtype().fields.values():
        constant[offset:offset + kind.itemsize] = False
    # Compared run by run of constant bytes: a handful of slices, not a gather of every byte.
    edges = numpy.flatnonzero(numpy.diff(numpy.concatenate([[False], constant]).astype(int)))
    for start, end in zip(edges[::2], edges[1::2]):
        if not (rows[:, start:end] == template[start:end]).all():
            return None
    return rows.view(layout.dtype()).reshape(len(rows))
