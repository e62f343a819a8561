"""
The storage back-ends of the bag writer: whole blocks of ticks at once, MCAP and SQLite.

rosbags' own per-message ``write()`` tops out near 250,000 messages/s even with no
serialization at all, so :class:`McapStorage` builds each chunk (message records and message
index) with numpy from the CDR rows of :mod:`.ros_conversion`, and :class:`Sqlite3Storage`
inserts with one ``executemany`` per block; :class:`BagWriter` is rosbags'
:class:`~rosbags.rosbag2.Writer` that hands a block to them. :mod:`.bags` writes and reads
whole bags with them.
"""

from dataclasses import dataclass
from pathlib import Path
import struct
from typing import Dict, List, Sequence, Tuple
import zlib

import numpy
from numpy.typing import NDArray
from rosbags.interfaces import Connection
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionMode
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer

from .. import __version__
from ..core.errors import QuatRefError


class BagError(QuatRefError):
    """A bag cannot be written or read; the message says why and what to do."""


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
