"""
Rosbag2 bags of what the virtual gyro publishes: fast writing and reading for evaluation.

Writing uses rosbags' :class:`~rosbags.rosbag2.Writer` (connections, message definitions and
type hashes, ``metadata.yaml`` version 9) with storage back-ends that take a whole block of
ticks at once (:mod:`.bag_storage`); the ticks come from the measured-IMU stream.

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
from typing import Any, Callable, Dict, Iterator, Optional, Sequence, Tuple

import numpy
from numpy.typing import NDArray
from rosbags.highlevel import AnyReader
from rosbags.interfaces import (Connection, Qos, QosDurability, QosHistory, QosLiveliness,
                                QosReliability, QosTime)
from rosbags.rosbag2 import StoragePlugin
from rosbags.typesys import get_typestore, Stores

from . import bag_records, ros_conversion, topics
from .bag_storage import BagError, BagWriter
from .files import write_failure
from .time_order import time_order_runs, TimedRows
from .topics import absolute_name
from .. import __version__
from ..core.algebra.timebase import NS_PER_S
from ..core.errors import quoted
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


def bag_topic_keys(errors: bool = False,
                   navigation: Optional[ros_conversion.NavigationOutput] = None,
                   timing: bool = False, front_end: bool = False,
                   temperature: bool = False) -> Tuple[str, ...]:
    """
    Return the keys of a bag's topics, in the order their connections are created.

    The descriptions, the static transform, then the per-tick topics
    (:data:`topics.TICK_TOPICS`, read at each call): what the node publishes in sim
    mode with publish_tf, so a topic added there is in every bag, with its QoS and its message
    count. A bag always holds ``/tf``, so that ``ros2 bag play`` lets RViz draw the IMU.

    :param errors: the sensor-error model is on (its truth topics and description are added).
    :param navigation: the navigation output (imu/mag, truth/odometry, /tf_static), or None.
    :param timing: a sensor timing is on (truth/imu_time is added).
    :param front_end: a front end is on (truth/imu_front_end is added).
    :param temperature: with errors, a temperature is measured (imu/temperature is added).
    """
    return ros_conversion.published_topic_keys(clock=True, errors=errors, tf=True,
                                               navigation=navigation, timing=timing,
                                               front_end=front_end, temperature=temperature)


def bag_topic(key: str) -> str:
    """
    Return the fully qualified name of topic ``key`` of :data:`topics.TOPICS`.

    Bags store absolute names, as ``ros2 bag record`` does for a node in the root namespace.

    :param key: the topic key.
    """
    return absolute_name(key)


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
                                     ros_conversion.NavigationOutput.of(config),
                                     **ros_conversion.sensor_topics(config))}
    for key in topics.DESCRIPTION_TOPICS + topics.STATIC_TOPICS:
        if key in qos:
            qos[key] = profile(QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL)
    qos['tf'] = profile(QosReliability.RELIABLE, QosDurability.VOLATILE)
    return qos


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
    ``t0 + n dt``, in the node's publishing order (:data:`topics.TICK_TOPICS`), each
    message logged at its own stamp. t0 is ``start_time_ns``, 0 when it is -1. With a sensor
    timing the sensor's messages (:data:`topics.SAMPLE_TOPICS`) of samples 1 ... ticks are
    logged apart, at their delivery times, as a recorder receives them, with the driver's
    stamps; at a tie the tick's messages come first.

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
    plugin = _storage_plugin(storage)
    ticks = config.duration_ticks if ticks is None else ticks
    if ticks < 1:
        raise BagError('a bag needs a duration: give --duration S (or set duration in the '
                       'params file)')
    final, staging = output_paths(out)
    description = config.description(max(config.start_time_ns, 0))
    config.check_first_stamp(description.t0_ns)
    stream = config.imu_stream(description.t0_ns)
    errors = stream.error_model
    writer = _staged_writer(final, staging, plugin, description,
                            None if errors is None else errors.description().to_json())

    def write() -> Tuple[int, bool]:
        connections = _open_connections(writer, offered_qos(config))
        return _write_messages(writer, connections, config, stream, description, ticks,
                               should_stop, progress, block_ticks)
    written, interrupted = _finish_staged(writer, staging, final, out, write)
    return BagResult(final, written, writer.message_count, interrupted)


def output_paths(out: str, command: str = 'quat_ref bag') -> Tuple[str, str]:
    """
    Return the final and the staging folder of a bag to write at ``out``.

    :param out: the bag folder to create, as given.
    :param command: the command that writes it, for the message.
    :raises BagError: if it is empty, it or its staging folder exists, or its folder does not.
    """
    if not out:
        raise BagError('give the bag folder to create with --out DIR')
    final = os.path.abspath(out)
    staging = staging_path(out)
    if os.path.lexists(final):
        raise BagError(f'{out} exists already; {command} never overwrites: choose another '
                       '--out or delete it')
    if os.path.lexists(staging):
        raise BagError(f'{staging} exists: it is left by a bag writer that was killed (or is '
                       'still running); delete it and run again')
    if not os.path.isdir(os.path.dirname(final)):
        raise BagError(f'cannot write {out}: folder {os.path.dirname(final)} does not exist')
    return final, staging


def _storage_plugin(storage: str) -> StoragePlugin:
    """
    Return the storage back-end of a name, or raise a :class:`BagError` naming the choices.

    :param storage: a key of :data:`STORAGES`.
    """
    if storage not in STORAGES:
        raise BagError(f'unknown storage {quoted(storage)}; expected one of {", ".join(STORAGES)}')
    return STORAGES[storage]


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
    return {key: writer.add_connection(bag_topic(key), topics.TOPICS[key][1],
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
    errors, variances = stream.error_model, None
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
    if stream.timing is not None:
        return _write_timed(writer, connections, config, stream, t0_ns, ticks, should_stop,
                            progress, block_ticks)
    written = 0
    for block in stream.blocks(1, ticks, block_ticks):
        if should_stop():
            return written, True
        rows = ros_conversion.serialized_sensor(block, config.frame_id, variances)
        write_ticks(block.truth.stamps_ns, block.truth.quaternions, rows, block.truth)
        written += block.count
        progress(written)
    return written, False


def _write_timed(writer: BagWriter, connections: Dict[str, Connection], config: GyroConfig,
                 stream: ImuStream, t0_ns: int, ticks: int, should_stop: Callable[[], bool],
                 progress: Callable[[int], None], block_ticks: int) -> Tuple[int, bool]:
    # Ticks 1 ... ticks on the grid and the sensor's messages at their delivery times, in one
    # time order (time_order); a message delivered after a block's last tick waits for the next.
    errors = stream.error_model
    written = 0
    for tick_rows, due in ros_conversion.timed_rows(
            stream.blocks(1, ticks, block_ticks), t0_ns, config.frame_id,
            config.reference_frame_id, clock=True, tf=True,
            variances=None if errors is None else errors.covariance_diagonals(),
            navigation=ros_conversion.NavigationOutput.of(config)):
        if len(tick_rows) and should_stop():  # the messages left after the last tick go too
            return written, True
        _write_runs(writer, connections, tick_rows, due)
        if len(tick_rows):
            written += len(tick_rows)
            progress(written)
    return written, False


def _write_runs(writer: BagWriter, connections: Dict[str, Connection], ticks: TimedRows,
                messages: TimedRows) -> None:
    # Each run of one kind at once, logged at its times.
    for _, run in time_order_runs(ticks, messages):
        if run.rows:
            writer.write_rows([connections[key] for key, _ in run.rows], run.times,
                              [rows for _, rows in run.rows])


def _finish_staged(writer: BagWriter, staging: str, final: str, out: str,
                   write: Callable[[], Any]) -> Any:
    """
    Run ``write`` on a staged writer, then close it and rename it to ``final``; return its value.

    On any failure the staging folder goes; a storage failure (no space, I/O error) becomes a
    :class:`BagError` that names the bag and what was kept, anything else is raised as is.

    :param writer: the writer of :func:`_staged_writer`.
    :param staging: its staging folder.
    :param final: the bag's final path.
    :param out: the bag as the user named it.
    :param write: writes the messages.
    """
    try:
        result = write()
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
    return result


def _remove_staging(writer: BagWriter, staging: str) -> None:
    """
    Abort the writer and remove the staging folder, as far as a failing disk allows.

    :param writer: the writer, open or not.
    :param staging: the staging folder.
    """
    with contextlib.suppress(Exception):  # on a full disk closing fails too
        writer.abort()
    shutil.rmtree(staging, ignore_errors=True)


def write_estimate_bag(source: 'BagReader', out: str, imu_topic: str, estimate_topic: str,
                       estimates: NDArray[numpy.uint8], description: ModelDescription,
                       provenance: str, storage: str = 'mcap') -> BagResult:
    """
    Write a copy of a bag with an estimate topic added (``quat_ref estimate``).

    Every message of ``source`` is copied as stored (topic, type, QoS, log time and bytes); the
    estimate of each message of ``imu_topic`` is logged right after it, at its log time. The
    bag is staged and renamed as :func:`write_bag`'s.

    :param source: the bag to copy.
    :param out: the bag folder to create; it must not exist.
    :param imu_topic: the IMU topic the estimates are of, its exact name.
    :param estimate_topic: the estimate topic's name, absolute (sensor_msgs/msg/Imu).
    :param estimates: the serialized estimates, one row per message of ``imu_topic``.
    :param description: the model (kept in the bag's custom data, as :func:`write_bag` does).
    :param provenance: JSON of the estimator that made them, kept there too.
    :param storage: a key of :data:`STORAGES`.
    :raises BagError: as :func:`write_bag`, or if the estimates do not match the IMU messages.
    """
    plugin = _storage_plugin(storage)
    final, staging = output_paths(out, 'quat_ref estimate')
    writer = _staged_writer(final, staging, plugin, description, None)
    writer.set_custom_data('quat_ref_node.estimate', provenance)
    typestore = get_typestore(Stores.ROS2_JAZZY)

    def write() -> int:
        writer.open()
        copies, estimate = {}, None
        for connection in source.connections:
            ext = connection.ext
            copies[connection.id] = writer.add_connection(
                connection.topic, connection.msgtype, typestore=typestore,
                serialization_format=ext.serialization_format,
                offered_qos_profiles=ext.offered_qos_profiles)
            if connection.topic == imu_topic and estimate is None:
                estimate = writer.add_connection(
                    estimate_topic, topics.TOPICS['imu'][1], typestore=typestore,
                    offered_qos_profiles=ext.offered_qos_profiles)
        row = 0
        for connection, timestamp, data in source.records():
            writer.write(copies[connection.id], timestamp, data)
            if connection.topic == imu_topic:
                if row == len(estimates):
                    raise BagError(f'{imu_topic} has more messages than were estimated')
                writer.write(estimate, timestamp, estimates[row].tobytes())
                row += 1
        if row != len(estimates):
            raise BagError(f'{imu_topic} has {row} messages, {len(estimates)} were estimated')
        return row
    row = _finish_staged(writer, staging, final, out, write)
    return BagResult(final, row, writer.message_count, False)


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
MODEL_TYPE = topics.TOPICS['model'][1]

#: At most this many characters of a reader's error are quoted (it may quote the data).
QUOTED = 200

#: What to do about a bag that cannot be read.
DAMAGED = ('the bag is damaged (truncated or corrupted, e.g. by a full disk or a recorder that '
           'was killed): record it again')


@dataclass(frozen=True)
class Columns:
    """
    Fields of a topic's messages as arrays, one row per message in log-time order.

    :param stamps_ns: the header stamps, ns.
    :param values: attribute path (e.g. ``('pose', 'orientation')``) -> values, (count, k):
        a vector's x, y, z, a quaternion's x, y, z, w, an array's elements.
    :param vectorized: True when read from the CDR rows (:mod:`.bag_records`), False when
        deserialized by rosbags message by message.
    """

    stamps_ns: NDArray[numpy.int64]
    values: Dict[bag_records.Path, NDArray[numpy.float64]]
    vectorized: bool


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
        #: The bag's file for the vectorized reading (:func:`bag_records.storage_file`), once.
        self._storage: Optional[Tuple[Optional[Tuple[str, str]]]] = None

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

    def records(self) -> Iterator[Tuple[Connection, int, bytes]]:
        """
        Yield every message as stored: ``(connection, log time ns, CDR bytes)``, in log time.

        :raises BagError: if the bag cannot be read.
        """
        records = iter(self._reader.messages())
        while True:
            try:
                yield next(records)
            except StopIteration:
                return
            except Exception as error:
                raise BagError(f'cannot read {self.path} ({_quote(error)}); ' + DAMAGED
                               ) from None

    @property
    def connections(self) -> Sequence[Connection]:
        """Return what the bag's topics are: name, type, QoS and serialization of each."""
        return tuple(self._reader.connections)

    def columns(self, topic: Topic, paths: Sequence[bag_records.Path],
                undecodable: Optional[Callable[[int, str], None]] = None,
                progress: Callable[[int], None] = lambda done: None) -> Columns:
        """
        Return the header stamps and the fields ``paths`` of every message of ``topic``.

        The package's own fixed-layout topics are read vectorized (:mod:`.bag_records`); any
        other topic, or one that differs from those layouts, is deserialized by rosbags
        (:meth:`messages`), with the same values to the bit.

        :param topic: the topic (its type says which fields it has).
        :param paths: the attribute paths of the fields, as in the message definition.
        :param undecodable: as in :meth:`messages` (a vectorized topic has no undecodable
            message: each one matched the layout).
        :param progress: called with the number of messages read so far.
        :raises BagError: as :meth:`messages`.
        """
        if self._storage is None:
            self._storage = (bag_records.storage_file(self.path),)
        storage = self._storage[0]
        rows = None if storage is None else bag_records.topic_rows(storage, topic.name)
        records = None if rows is None else bag_records.fixed_records(topic.msgtype, rows[1])
        if records is not None:
            fields = bag_records.LAYOUTS[topic.msgtype][2]
            if all(path in fields for path in paths):
                stamps = (records['stamp_sec'].astype(numpy.int64) * NS_PER_S
                          + records['stamp_nanosec'])
                progress(len(stamps))
                return Columns(stamps, {path: records[fields[path]].astype(numpy.float64)
                                        for path in paths}, True)
        stamps, values = [], {path: [] for path in paths}
        for _, message in self.messages(topic.name, undecodable):
            stamps.append(ros_conversion.ns_from_time(message.header.stamp))
            for path in paths:
                values[path].append(ros_conversion.field_values(message, path))
            progress(len(stamps))
        return Columns(numpy.array(stamps, dtype=numpy.int64),
                       {path: numpy.array(rows, dtype=numpy.float64).reshape(len(stamps), -1)
                        if stamps else numpy.empty((0, 0)) for path, rows in values.items()},
                       False)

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
