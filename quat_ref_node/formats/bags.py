"""
Rosbag2 bags of what the virtual gyro publishes: fast writing and reading for evaluation.

Writing uses rosbags' :class:`~rosbags.rosbag2.Writer` (connections, message definitions and
type hashes, ``metadata.yaml`` version 9) with storage back-ends that take a whole block of
ticks at once. rosbags' own per-message ``write()`` tops out near 250,000 messages/s even with
no serialization at all, so the MCAP back-end here builds each chunk (message records and
message index) with numpy from the CDR rows of :mod:`quat_ref_node.ros_conversion`, and the
SQLite back-end inserts with one ``executemany`` per block.

A bag is written into ``OUT.part/NAME`` and renamed to ``OUT`` only once complete: ``OUT``
always holds a finished, readable bag. A stop request (SIGINT, SIGTERM) ends the bag at a tick
boundary and finalizes it; a process killed outright leaves ``OUT.part``. A failure to write
(a full disk, an I/O error) removes ``OUT.part`` and is a :class:`BagError` that says why.
"""

import contextlib
from dataclasses import dataclass
import errno
import os
from pathlib import Path
import shutil
import sqlite3
import struct
from typing import Callable, Dict, Iterator, List, Optional, Sequence, Tuple
import zlib

import numpy
from numpy.typing import NDArray
from rosbags.highlevel import AnyReader
from rosbags.interfaces import (Connection, Qos, QosDurability, QosHistory, QosLiveliness,
                                QosReliability, QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionMode
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
from rosbags.typesys import get_typestore, Stores

from . import ros_conversion
from .files import write_failure
from .. import __version__
from ..core.errors import QuatRefError
from ..core.imu.stream import ImuStream
from ..core.motion.description import ModelDescription
from ..core.motion.ticks import TickBlock
from ..parameters import GyroConfig

#: Storage formats: name -> rosbags plugin. MCAP is the default of ROS 2 Jazzy.
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}

#: Ticks computed and written per block: bounds memory (about 10 MB) and stop latency.
BLOCK_TICKS = 16384

#: Infinite deadline, lifespan and lease (RMW_DURATION_INFINITE), as a default publisher reports.
INFINITE = QosTime(9223372036, 854775807)


class BagError(QuatRefError):
    """A bag cannot be written or read; the message says why and what to do."""


def bag_topic_keys(errors: bool = False,
                   navigation: Optional[ros_conversion.NavigationOutput] = None
                   ) -> Tuple[str, ...]:
    """
    Return the keys of a bag's topics, in the order their connections are created.

    The descriptions, the static transform, then the per-tick topics
    (:data:`ros_conversion.TICK_TOPICS`, read at each call): what the node publishes in sim
    mode with publish_tf, so a topic added there is in every bag, with its QoS and its message
    count. A bag always holds ``/tf``, so that ``ros2 bag play`` lets RViz draw the IMU.

    :param errors: the sensor-error model is on (its truth topics and description are added).
    :param navigation: the navigation output (imu/mag, truth/odometry, /tf_static), or None.
    """
    return ros_conversion.published_topic_keys(clock=True, errors=errors, tf=True,
                                               navigation=navigation)


def bag_topic(key: str) -> str:
    """
    Return the fully qualified name of topic ``key`` of :data:`ros_conversion.TOPICS`.

    Bags store absolute names, as ``ros2 bag record`` does for a node in the root namespace.

    :param key: the topic key.
    """
    name = ros_conversion.TOPICS[key][0]
    return name if name.startswith('/') else '/' + name


def offered_qos(config: GyroConfig) -> Dict[str, Qos]:
    """
    Return the QoS each publisher of the node offers, as ``ros2 bag record`` stores it.

    That is what DDS discovery reports for the publisher: reliability, durability, liveliness
    and infinite deadline, lifespan and lease; history and depth are not discoverable, so they
    appear as ``unknown`` and 0. Data topics use the configured reliability, volatile; the model
    description and ``/tf_static`` are reliable and transient local, so late subscribers still
    get them (as a tf2 static broadcaster offers it); ``/tf`` is reliable and volatile, as a
    tf2 TransformBroadcaster offers it.

    :param config: the configuration.
    """
    reliability = {'reliable': QosReliability.RELIABLE,
                   'best_effort': QosReliability.BEST_EFFORT}[config.qos_reliability]

    def profile(reliable: QosReliability, durability: QosDurability) -> Qos:
        return Qos(QosHistory.UNKNOWN, 0, reliable, durability, INFINITE, INFINITE,
                   QosLiveliness.AUTOMATIC, INFINITE, False)
    qos = {key: profile(reliability, QosDurability.VOLATILE)
           for key in bag_topic_keys(config.errors.error_model != 'none',
                                     ros_conversion.NavigationOutput.of(config))}
    for key in ros_conversion.DESCRIPTION_TOPICS + ros_conversion.STATIC_TOPICS:
        if key in qos:
            qos[key] = profile(QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL)
    qos['tf'] = profile(QosReliability.RELIABLE, QosDurability.VOLATILE)
    return qos


# --- MCAP records (https://mcap.dev/spec), built as bytes.

MAGIC = b'\x89MCAP0\r\n'
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
OP_CHUNK, OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS = 0x06, 0x07, 0x08, 0x0B
OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 0x0C, 0x0D, 0x0E, 0x0F
#: Bytes of a message record before its data: opcode, length, channel, sequence, two times.
MESSAGE_PREFIX = struct.calcsize('<BQHIQQ')
#: Target uncompressed chunk size, bytes.
CHUNK_BYTES = 1 << 20
#: A message index entry: log time and offset of the record in the chunk's records.
INDEX_ENTRY = numpy.dtype([('log_time', '<u8'), ('offset', '<u8')])


def _string(text: str) -> bytes:
    data = text.encode('utf-8')
    return struct.pack('<I', len(data)) + data


def _string_map(entries: Sequence[Tuple[str, str]]) -> bytes:
    body = b''.join(_string(key) + _string(value) for key, value in entries)
    return struct.pack('<I', len(body)) + body


def _record(opcode: int, body: bytes) -> bytes:
    return struct.pack('<BQ', opcode, len(body)) + body


@dataclass
class _Chunk:
    """The records of the chunk being filled, and its message index per channel."""

    parts: List[bytes]
    size: int
    start: int
    end: int
    index: Dict[int, List[NDArray]]


class McapStorage:
    """
    MCAP storage for rosbags' Writer (ros2 profile, uncompressed chunks, full summary).

    Besides the per-message :meth:`write` of rosbags' storage protocol it has
    :meth:`write_rows`, which appends many messages at once with numpy.
    """

    def __init__(self, path: Path, compression: CompressionMode) -> None:
        """
        Create ``path/NAME.mcap`` and write the header.

        :param path: the bag directory.
        :param compression: must be none.
        """
        if compression != CompressionMode.NONE:
            raise BagError('the MCAP writer of quat_ref_node writes uncompressed chunks only')
        self.path = path / f'{path.name}.mcap'
        self._file = self.path.open('xb')
        self._crc = 0
        self._schemas: Dict[str, Tuple[int, bytes]] = {}
        self._channels: List[bytes] = []
        self._chunk_indexes: List[bytes] = []
        self._counts: Dict[int, int] = {}
        self._start, self._end = 2**64 - 1, 0
        self._chunk = self._new_chunk()
        self._write(MAGIC)
        self._write(_record(OP_HEADER, _string('ros2') + _string(f'quat_ref_node {__version__}')))

    @staticmethod
    def _new_chunk() -> _Chunk:
        return _Chunk([], 0, 2**64 - 1, 0, {})

    def _write(self, data: bytes) -> None:
        self._crc = zlib.crc32(data, self._crc)
        self._file.write(data)

    def add_msgtype(self, connection: Connection) -> None:
        """
        Write the schema of a message type (ros2msg or ros2idl text).

        :param connection: a connection of that type.
        """
        encoding = 'ros2idl' if connection.msgdef.data.startswith('=' * 80 + '\nIDL: ') \
            else 'ros2msg'
        schema_id = len(self._schemas) + 1
        definition = connection.msgdef.data.encode('utf-8')
        record = _record(OP_SCHEMA, struct.pack('<H', schema_id) + _string(connection.msgtype)
                         + _string(encoding) + struct.pack('<I', len(definition)) + definition)
        self._schemas[connection.msgtype] = (schema_id, record)
        self._write(record)

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        """
        Write the channel of a connection, with its QoS and type hash as Jazzy stores them.

        :param connection: the connection.
        :param offered_qos_profiles: the YAML of its offered QoS profiles.
        """
        schema_id = self._schemas[connection.msgtype][0]
        record = _record(OP_CHANNEL, struct.pack('<HH', connection.id, schema_id)
                         + _string(connection.topic) + _string('cdr')
                         + _string_map([('offered_qos_profiles', offered_qos_profiles),
                                        ('topic_type_hash', connection.digest)]))
        self._channels.append(record)
        self._counts[connection.id] = 0
        self._write(record)

    def write(self, connection: Connection, timestamp: int, data: bytes) -> None:
        """
        Append one message.

        :param connection: its connection.
        :param timestamp: its log time, ns.
        :param data: its serialized bytes.
        """
        self.write_rows([connection], numpy.array([timestamp], dtype=numpy.int64),
                        [numpy.frombuffer(data, dtype=numpy.uint8)[None, :]])

    def write_rows(self, connections: Sequence[Connection], stamps: NDArray[numpy.int64],
                   payloads: Sequence[NDArray[numpy.uint8]]) -> None:
        """
        Append ``len(stamps)`` rows of messages, one per connection in each row.

        Row i holds, in connection order, ``payloads[k][i]`` logged at ``stamps[i]``.

        :param connections: the connections, one per payload matrix.
        :param stamps: log time of each row, ns, non-decreasing.
        :param payloads: serialized messages, shape (rows, size_k) each.
        """
        sizes = [MESSAGE_PREFIX + payload.shape[1] for payload in payloads]
        row_bytes = sum(sizes)
        template = numpy.zeros(row_bytes, dtype=numpy.uint8)
        column = 0
        columns = []
        for connection, size in zip(connections, sizes):
            template[column:column + 15] = numpy.frombuffer(
                struct.pack('<BQHI', OP_MESSAGE, size - 9, connection.id, 0), dtype=numpy.uint8)
            columns.append(column)
            column += size
        first = 0
        while first < len(stamps):
            room = max(1, (CHUNK_BYTES - self._chunk.size) // row_bytes)
            last = min(len(stamps), first + room)
            rows = numpy.empty((last - first, row_bytes), dtype=numpy.uint8)
            rows[:] = template
            times = stamps[first:last].astype('<u8')
            time_bytes = times.view(numpy.uint8).reshape(-1, 8)
            base = self._chunk.size + row_bytes * numpy.arange(last - first, dtype=numpy.uint64)
            for connection, payload, start, size in zip(connections, payloads, columns, sizes):
                rows[:, start + 15:start + 23] = time_bytes
                rows[:, start + 23:start + 31] = time_bytes
                rows[:, start + MESSAGE_PREFIX:start + size] = payload[first:last]
                entries = numpy.empty(last - first, dtype=INDEX_ENTRY)
                entries['log_time'] = times
                entries['offset'] = base + start
                self._chunk.index.setdefault(connection.id, []).append(entries)
                self._counts[connection.id] += last - first
            self._chunk.parts.append(rows.tobytes())
            self._chunk.size += rows.size
            self._chunk.start = min(self._chunk.start, int(times[0]))
            self._chunk.end = max(self._chunk.end, int(times[-1]))
            if self._chunk.size >= CHUNK_BYTES:
                self._close_chunk()
            first = last

    def _close_chunk(self) -> None:
        chunk = self._chunk
        if not chunk.size:
            return
        self._start, self._end = min(self._start, chunk.start), max(self._end, chunk.end)
        records = b''.join(chunk.parts)
        chunk_start = self._file.tell()
        self._write(_record(OP_CHUNK, struct.pack(
            '<QQQI', chunk.start, chunk.end, len(records), zlib.crc32(records))
            + _string('') + struct.pack('<Q', len(records)) + records))
        chunk_length = self._file.tell() - chunk_start
        offsets = []
        for channel_id in sorted(chunk.index):
            entries = numpy.concatenate(chunk.index[channel_id]).tobytes()
            offsets.append(struct.pack('<HQ', channel_id, self._file.tell()))
            self._write(_record(OP_MESSAGE_INDEX,
                                struct.pack('<HI', channel_id, len(entries)) + entries))
        index_length = self._file.tell() - chunk_start - chunk_length
        offset_map = b''.join(offsets)
        self._chunk_indexes.append(_record(OP_CHUNK_INDEX, struct.pack(
            '<QQQQI', chunk.start, chunk.end, chunk_start, chunk_length, len(offset_map))
            + offset_map + struct.pack('<Q', index_length) + _string('')
            + struct.pack('<QQ', len(records), len(records))))
        self._chunk = self._new_chunk()

    def close(self, version: int, metadata: str) -> None:
        """
        Write the last chunk, the rosbag2 metadata record, the summary and the footer.

        :param version: the rosbag2 metadata version (unused: it is in ``metadata``).
        :param metadata: the bag's metadata as YAML.
        """
        self._close_chunk()
        metadata_start = self._file.tell()
        self._write(_record(OP_METADATA, _string('rosbag2') + _string_map(
            [('serialized_metadata', metadata), ('ROS_DISTRO', 'jazzy')])))
        metadata_index = _record(OP_METADATA_INDEX, struct.pack(
            '<QQ', metadata_start, self._file.tell() - metadata_start) + _string('rosbag2'))
        self._write(_record(OP_DATA_END, struct.pack('<I', self._crc)))
        if not self._counts or not sum(self._counts.values()):
            self._start = self._end = 0
        channel_counts = b''.join(struct.pack('<HQ', channel, count)
                                  for channel, count in sorted(self._counts.items()))
        statistics = _record(OP_STATISTICS, struct.pack(
            '<QHIIIIQQI', sum(self._counts.values()), len(self._schemas), len(self._channels),
            0, 1, len(self._chunk_indexes), self._start, self._end, len(channel_counts))
            + channel_counts)
        groups = [(OP_SCHEMA, [record for _, record in self._schemas.values()]),
                  (OP_CHANNEL, self._channels), (OP_STATISTICS, [statistics]),
                  (OP_CHUNK_INDEX, self._chunk_indexes), (OP_METADATA_INDEX, [metadata_index])]
        summary_start = self._file.tell()
        summary = bytearray()
        offsets = bytearray()
        for opcode, records in groups:
            if records:
                group = b''.join(records)
                offsets += _record(OP_SUMMARY_OFFSET, struct.pack(
                    '<BQQ', opcode, summary_start + len(summary), len(group)))
                summary += group
        summary_offset_start = summary_start + len(summary)
        summary += offsets
        footer_fields = struct.pack('<BQQQ', OP_FOOTER, 20, summary_start, summary_offset_start)
        summary_crc = zlib.crc32(footer_fields, zlib.crc32(summary))
        self._write(bytes(summary) + footer_fields + struct.pack('<I', summary_crc) + MAGIC)
        self._file.close()

    def abort(self) -> None:
        """Close the file as it is (no summary): what a killed process would leave."""
        self._file.close()


# --- The adapter that writes whole blocks through rosbags' Writer.

class Sqlite3Storage(Sqlite3Writer):
    """
    rosbags' SQLite storage with :meth:`write_rows` (one executemany per block).

    Part of the adapter of :class:`BagWriter`: it relies on ``Sqlite3Writer.cursor`` and on the
    columns of its ``messages`` table.
    """

    def write_rows(self, connections: Sequence[Connection], stamps: NDArray[numpy.int64],
                   payloads: Sequence[NDArray[numpy.uint8]]) -> None:
        """
        Append rows of messages; see :meth:`McapStorage.write_rows`.

        :param connections: the connections, one per payload matrix.
        :param stamps: log time of each row, ns.
        :param payloads: serialized messages, shape (rows, size_k) each.
        """
        columns = [(connection.id, payload.tobytes(), payload.shape[1])
                   for connection, payload in zip(connections, payloads)]
        self.cursor.executemany(
            'INSERT INTO messages (topic_id, timestamp, data) VALUES(?, ?, ?)',
            ((topic, stamp, data[row * size:(row + 1) * size])
             for row, stamp in enumerate(stamps.tolist()) for topic, data, size in columns))


class BagWriter(Writer):
    """
    rosbags' Writer that also writes whole blocks of messages: the only user of its internals.

    rosbags' per-message :meth:`~rosbags.rosbag2.Writer.write` is kept (and used for single
    messages); :meth:`write_rows` hands a block to the storage at once and keeps the Writer's
    bookkeeping, which :meth:`~rosbags.rosbag2.Writer.close` turns into ``metadata.yaml``, as
    ``write`` would. It relies on these internals of rosbags 0.11.9 (the version
    requirements.txt pins; test/test_bag_adapter.py fails if they change):

    * ``Writer.STORAGE_PLUGINS``: the storage class per plugin, which ``open`` instantiates with
      ``(path, compression)`` and stores as ``Writer.storage``; the storages here implement
      rosbags' ``StorageWriter`` protocol, plus ``write_rows``;
    * ``Writer.counts`` (messages per connection id), ``Writer.min_timestamp`` and
      ``Writer.max_timestamp``: what ``close`` writes as message counts, starting time and
      duration;
    * ``Sqlite3Writer.cursor`` and its ``messages`` table (:class:`Sqlite3Storage`).
    """

    STORAGE_PLUGINS = {StoragePlugin.MCAP: McapStorage, StoragePlugin.SQLITE3: Sqlite3Storage}

    def write_rows(self, connections: Sequence[Connection], stamps: NDArray[numpy.int64],
                   payloads: Sequence[NDArray[numpy.uint8]]) -> None:
        """
        Write rows of messages, one per connection per row, in row order.

        :param connections: the connections, one per payload matrix.
        :param stamps: log time of each row, ns, non-decreasing.
        :param payloads: serialized messages, shape (rows, size_k) each.
        """
        if not len(stamps):
            return
        self.storage.write_rows(connections, stamps, payloads)
        for connection in connections:
            self.counts[connection.id] += len(stamps)
        self.min_timestamp = min(self.min_timestamp, int(stamps[0]))
        self.max_timestamp = max(self.max_timestamp, int(stamps[-1]))

    @property
    def message_count(self) -> int:
        """Return the number of messages written so far, all topics (as metadata.yaml says)."""
        return sum(self.counts.values())


# --- Writing a bag.

@dataclass(frozen=True)
class BagResult:
    """
    What :func:`write_bag` wrote.

    :param path: the finished bag.
    :param ticks: IMU ticks written (ticks 1 ... ticks).
    :param messages: messages written, all topics.
    :param interrupted: True when a stop request ended the bag early.
    """

    path: str
    ticks: int
    messages: int
    interrupted: bool


#: SQLite primary result codes of storage failures, as the errno they stand for.
SQLITE_FAILURES = {13: errno.ENOSPC, 10: errno.EIO}  # SQLITE_FULL, SQLITE_IOERR


def _storage_failure(error: BaseException) -> Optional[Tuple[Optional[int], str]]:
    """Return ``(errno, reason)`` of a failure of the storage, None for any other error."""
    if isinstance(error, OSError):
        return error.errno, error.strerror or str(error)
    if isinstance(error, sqlite3.Error):
        code = getattr(error, 'sqlite_errorcode', 0) & 0xFF  # the primary of an extended code
        return SQLITE_FAILURES.get(code), str(error)
    return None


def staging_path(out: str) -> str:
    """
    Return the folder a bag is written into before it is renamed to ``out``.

    :param out: the bag's final path.
    """
    return os.path.abspath(out) + '.part'


def write_bag(config: GyroConfig, out: str, storage: str = 'mcap', ticks: Optional[int] = None,
              should_stop: Callable[[], bool] = lambda: False,
              progress: Callable[[int], None] = lambda done: None,
              block_ticks: int = BLOCK_TICKS) -> BagResult:
    """
    Write the bag of what the virtual gyro publishes in sim mode for ``config``.

    The bag holds ``quat_ref/model``, then what the node publishes at tick 0 (stamp t0: its
    per-tick topics but the IMU), then for each tick n = 1 ... ticks its per-tick topics at
    ``t0 + n dt``, in the node's publishing order (:data:`ros_conversion.TICK_TOPICS`), each
    message logged at its own stamp. t0 is ``start_time_ns``, 0 when it is -1.

    :param config: the configuration (its ``duration_ticks`` is the default tick count).
    :param out: the bag folder to create; it must not exist.
    :param storage: a key of :data:`STORAGES`.
    :param ticks: the number of ticks (default: ``config.duration_ticks``, which must be > 0).
    :param should_stop: polled between blocks; True ends and finalizes the bag early.
    :param progress: called with the number of ticks written so far.
    :param block_ticks: ticks computed and written at once.
    :raises BagError: if ``out`` or its staging folder exists, the storage is unknown, or
        writing fails (no space left, I/O error ...), which leaves nothing behind.
    """
    if storage not in STORAGES:
        raise BagError(f'unknown storage {storage!r}; expected one of {", ".join(STORAGES)}')
    ticks = config.duration_ticks if ticks is None else ticks
    if ticks < 1:
        raise BagError('a bag needs a duration: give --duration S (or set duration in the '
                       'params file)')
    final, staging = _output_paths(out)
    description = config.description(max(config.start_time_ns, 0))
    stream = config.imu_stream(description.t0_ns)
    errors = stream.error_model
    writer = _staged_writer(final, staging, STORAGES[storage], description,
                            None if errors is None else errors.description().to_json())
    try:
        connections = _open_connections(writer, offered_qos(config))
        written, interrupted = _write_messages(writer, connections, config, stream,
                                               description, ticks, should_stop, progress,
                                               block_ticks)
        writer.close()
        os.rename(writer.path, final)
    except BaseException as error:
        _remove_staging(writer, staging)
        failure = _storage_failure(error)
        if failure is None:
            raise
        kept = f'delete {staging}' if os.path.lexists(staging) else 'nothing was kept'
        raise BagError(f'cannot write the bag {out} ({kept}): '
                       + write_failure(staging, *failure)) from None
    os.rmdir(staging)
    return BagResult(final, written, writer.message_count, interrupted)


def _output_paths(out: str) -> Tuple[str, str]:
    """
    Return the final and the staging folder of a bag to write at ``out``.

    :param out: the bag folder to create, as given.
    :raises BagError: if it is empty, it or its staging folder exists, or its folder does not.
    """
    if not out:
        raise BagError('give the bag folder to create with --out DIR')
    final = os.path.abspath(out)
    staging = staging_path(out)
    if os.path.lexists(final):
        raise BagError(f'{out} exists already; quat_ref bag never overwrites: choose another '
                       '--out or delete it')
    if os.path.lexists(staging):
        raise BagError(f'{staging} exists: it is left by a bag writer that was killed (or is '
                       'still running); delete it and run again')
    if not os.path.isdir(os.path.dirname(final)):
        raise BagError(f'cannot write {out}: folder {os.path.dirname(final)} does not exist')
    return final, staging


def _staged_writer(final: str, staging: str, plugin: StoragePlugin,
                   description: ModelDescription, imu_model: Optional[str]) -> BagWriter:
    """
    Create the staging folder; return a writer of the bag in it, not open yet.

    :param final: the bag's final folder (its name is the bag's name).
    :param staging: the staging folder.
    :param plugin: the storage.
    :param description: the model, kept in the bag's custom data too.
    :param imu_model: the error model's description as JSON (also kept there), or None.
    :raises BagError: if the staging folder cannot be created.
    """
    try:
        os.mkdir(staging)
    except OSError as error:
        raise BagError(f'cannot create {staging}: {error.strerror}; choose a writable --out '
                       'folder') from None
    writer = BagWriter(os.path.join(staging, os.path.basename(final)), version=9,
                       storage_plugin=plugin)
    writer.set_custom_data('quat_ref_node.model', description.to_json())
    if imu_model is not None:
        writer.set_custom_data('quat_ref_node.imu_model', imu_model)
    writer.set_custom_data('quat_ref_node.version', __version__)
    return writer


def _open_connections(writer: BagWriter, qos: Dict[str, Qos]) -> Dict[str, Connection]:
    """
    Open the writer; return a connection per topic key, created in :func:`bag_topic_keys` order.

    :param writer: the writer.
    :param qos: the offered QoS per topic key.
    """
    typestore = get_typestore(Stores.ROS2_JAZZY)
    writer.open()
    return {key: writer.add_connection(bag_topic(key), ros_conversion.TOPICS[key][1],
                                       typestore=typestore, offered_qos_profiles=[qos[key]])
            for key in qos}


def _write_messages(writer: BagWriter, connections: Dict[str, Connection], config: GyroConfig,
                    stream: ImuStream, description: ModelDescription,
                    ticks: int, should_stop: Callable[[], bool],
                    progress: Callable[[int], None], block_ticks: int) -> Tuple[int, bool]:
    """
    Write the model, tick 0 and ticks 1 ... ``ticks`` (see :func:`write_bag`).

    :param writer: the open writer.
    :param connections: its connections per topic key.
    :param config: the configuration (model, frames, tick length, gravity).
    :param stream: its measured IMU (``config.imu_stream(t0)``).
    :param description: the model description and its t0.
    :param ticks: the number of ticks after tick 0.
    :param should_stop: polled between blocks; True ends the ticks early.
    :param progress: called with the number of ticks written so far.
    :param block_ticks: ticks computed and written at once.
    :returns: the ticks written after tick 0, and whether a stop request ended them early.
    """
    t0_ns = description.t0_ns
    navigation = ros_conversion.NavigationOutput.of(config)
    writer.write(connections['model'], t0_ns, ros_conversion.serialized_model(description))
    errors = stream.error_model
    if errors is not None:
        writer.write(connections['imu_model'], t0_ns,
                     ros_conversion.serialized_model(errors.description()))
        variances = errors.covariance_diagonals()
    if 'tf_static' in connections:
        writer.write(connections['tf_static'], t0_ns, ros_conversion.serialized_static_tf(
            t0_ns, navigation, config.frame_id))

    def write_ticks(stamps_ns: NDArray[numpy.int64], quaternions: NDArray[numpy.float64],
                    rows: Optional[Dict[str, NDArray[numpy.uint8]]] = None,
                    block: Optional[TickBlock] = None) -> None:
        keys, columns = zip(*ros_conversion.serialized_ticks(
            stamps_ns, quaternions, block, config.frame_id, config.reference_frame_id,
            clock=True, errors=rows, tf=True, navigation=navigation))
        writer.write_rows([connections[key] for key in keys], stamps_ns, list(columns))

    start = stream.initial_truth()
    write_ticks(start.stamps_ns, start.quaternions,
                block=None if config.motion is None else start)
    written = 0
    for block in stream.blocks(1, ticks, block_ticks):
        if should_stop():
            return written, True
        rows = (None if block.measured is None else
                ros_conversion.serialized_errors(block.measured, config.frame_id, variances))
        write_ticks(block.truth.stamps_ns, block.truth.quaternions, rows, block.truth)
        written += block.count
        progress(written)
    return written, False


def _remove_staging(writer: BagWriter, staging: str) -> None:
    """
    Abort the writer and remove the staging folder, as far as a failing disk allows.

    :param writer: the writer, open or not.
    :param staging: the staging folder.
    """
    with contextlib.suppress(Exception):  # on a full disk closing fails too
        writer.abort()
    shutil.rmtree(staging, ignore_errors=True)


# --- Reading.

@dataclass(frozen=True)
class Topic:
    """
    One topic of a bag.

    :param name: its name.
    :param msgtype: its ROS type, e.g. ``sensor_msgs/msg/Imu``.
    :param count: its number of messages.
    """

    name: str
    msgtype: str
    count: int


#: The type of the model description topic.
MODEL_TYPE = ros_conversion.TOPICS['model'][1]

#: At most this many characters of a reader's error are quoted (it may quote the data).
QUOTED = 200

#: What to do about a bag that cannot be read.
DAMAGED = ('the bag is damaged (truncated or corrupted, e.g. by a full disk or a recorder that '
           'was killed): record it again')


def _quote(error: BaseException) -> str:
    text = f'{type(error).__name__}: {error}'
    return text if len(text) <= QUOTED else text[:QUOTED] + '...'


class BagReader:
    """
    A rosbag2 bag opened for reading (MCAP or SQLite), with clear errors.

    Any failure of the rosbags reader, at opening or later while iterating, is a
    :class:`BagError` naming the bag: a damaged file makes rosbags raise anything from
    ``struct.error`` to ``TypeError`` or ``sqlite3.DatabaseError``.
    """

    def __init__(self, path: str) -> None:
        """
        Open the bag.

        :param path: the bag folder (with metadata.yaml).
        :raises BagError: if it does not exist or cannot be read as a rosbag2 bag.
        """
        if not os.path.exists(path):
            raise BagError(f'no bag at {path}')
        try:
            self._reader = AnyReader([Path(path)],
                                     default_typestore=get_typestore(Stores.ROS2_JAZZY))
            self._reader.open()
        except Exception as error:
            raise BagError(f'cannot read {path} as a rosbag2 bag ({_quote(error)}); a bag is a '
                           'folder with metadata.yaml, as ros2 bag record and quat_ref bag '
                           f'write it; if it is one, {DAMAGED}') from None
        self.path = path

    def close(self) -> None:
        """Close the bag (a damaged file may fail to close: there is nothing to save)."""
        with contextlib.suppress(Exception):
            self._reader.close()

    def __enter__(self) -> 'BagReader':
        """Return the open reader."""
        return self

    def __exit__(self, *exc_info: object) -> None:
        """Close the bag."""
        self.close()

    def topics(self) -> Dict[str, Topic]:
        """Return the bag's topics by name."""
        return {name: Topic(name, info.msgtype or '', info.msgcount)
                for name, info in self._reader.topics.items()}

    def find_topic(self, name: str) -> Optional[Topic]:
        """
        Return the topic called ``name`` (a leading ``/`` is optional), or None.

        :param name: the topic name.
        """
        topics = self.topics()
        return topics.get(name if name.startswith('/') else '/' + name) or topics.get(name)

    def messages(self, topic: str,
                 undecodable: Optional[Callable[[int, str], None]] = None
                 ) -> Iterator[Tuple[int, object]]:
        """
        Yield ``(log time ns, deserialized message)`` of one topic, in log-time order.

        :param topic: the exact topic name.
        :param undecodable: called with the log time and the reason for each message whose
            bytes cannot be deserialized, which is then skipped; without it such a message is
            an error.
        :raises BagError: if the bag cannot be read, or a message cannot be decoded and
            ``undecodable`` is None.
        """
        connections = [c for c in self._reader.connections if c.topic == topic]
        records = iter(self._reader.messages(connections))
        while True:
            try:
                connection, timestamp, data = next(records)
            except StopIteration:
                return
            except Exception as error:
                raise BagError(f'cannot read {topic} in {self.path} ({_quote(error)}); '
                               + DAMAGED) from None
            try:
                message = self._reader.deserialize(data, connection.msgtype)
            except Exception as error:
                if undecodable is None:
                    raise BagError(f'cannot decode the {connection.msgtype} message of {topic} '
                                   f'logged at {timestamp} ns in {self.path} ({_quote(error)}); '
                                   + DAMAGED) from None
                undecodable(timestamp, _quote(error))
                continue
            yield timestamp, message

    def model_description(self, topic: str) -> Optional[ModelDescription]:
        """
        Return the first model description on ``topic``, or None if the topic is absent.

        :param topic: the model topic.
        :raises BagError: if the topic is not a std_msgs/msg/String or its first message is not
            a quat_ref_node model description.
        """
        found = self.find_topic(topic)
        if found is None:
            return None
        if found.msgtype != MODEL_TYPE:
            raise BagError(f'{found.name} is {found.msgtype}, not {MODEL_TYPE}: it cannot hold '
                           'a quat_ref_node model description, which virtual_gyro and quat_ref '
                           'bag publish on /quat_ref/model')
        for _, message in self.messages(found.name):
            try:
                return ModelDescription.from_json(message.data)
            except Exception as error:  # whatever the text, even nested too deep to parse
                raise BagError(f'{found.name} in {self.path} does not hold a quat_ref_node '
                               f'model description ({_quote(error)})') from None
        return None
