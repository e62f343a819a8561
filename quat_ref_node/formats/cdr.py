"""
Vectorized CDR serialization of fixed-layout ROS 2 messages (pure numpy, no message imports).

ROS 2 (rmw_fastrtps) sends plain CDR, little endian: a 4-byte encapsulation header, then each
field aligned to its own size, counted from the end of the header. A message whose strings are
constant (a fixed ``frame_id``) therefore has a fixed layout: one byte template plus a few
numeric fields at fixed offsets. :class:`CdrLayout` describes such a layout once and serializes
many messages at once into a ``(count, size)`` byte matrix, which is what makes writing bags at
millions of messages per second possible in Python.

Alignment padding is written as zeros. CDR leaves its value unspecified and rclpy's serializer
leaves it uninitialized, so a byte comparison with other serializers must skip
:attr:`CdrLayout.padding`.
"""

from typing import List, Mapping, Tuple

import numpy
from numpy.typing import ArrayLike, NDArray

from ..core.algebra.timebase import MAX_STAMP_NS, NS_PER_S
from ..core.errors import quoted

#: Encapsulation header of little-endian plain CDR (``CDR_LE``), as rmw_fastrtps writes it.
ENCAPSULATION = b'\x00\x01\x00\x00'


class CdrLayout:
    """
    A message layout built field by field, in the order of the message definition.

    Numeric fields are named and filled by :meth:`encode`; strings are constants of the layout.
    """

    def __init__(self) -> None:
        """Start an empty layout (just the encapsulation header)."""
        self._template = bytearray(ENCAPSULATION)
        self._fields: List[Tuple[str, str, int, int]] = []
        self._padding: List[int] = []

    def _align(self, alignment: int) -> None:
        while (len(self._template) - len(ENCAPSULATION)) % alignment:
            self._padding.append(len(self._template))
            self._template.append(0)

    def _field(self, name: str, kind: str, count: int) -> None:
        size = numpy.dtype(kind).itemsize
        self._align(size)
        if any(existing == name for existing, _, _, _ in self._fields):
            raise ValueError(f'field {quoted(name)} appears twice in the layout')
        self._fields.append((name, kind, len(self._template), count))
        self._template.extend(bytes(size * count))

    def int32(self, name: str) -> 'CdrLayout':
        """
        Append an int32 field.

        :param name: the field's name in :meth:`encode`.
        """
        self._field(name, '<i4', 1)
        return self

    def uint32(self, name: str) -> 'CdrLayout':
        """
        Append a uint32 field.

        :param name: the field's name in :meth:`encode`.
        """
        self._field(name, '<u4', 1)
        return self

    def float64(self, name: str, count: int = 1) -> 'CdrLayout':
        """
        Append ``count`` consecutive float64 values (a scalar, a struct of doubles or an array).

        :param name: the field's name in :meth:`encode`.
        :param count: how many doubles.
        """
        self._field(name, '<f8', count)
        return self

    def time(self, name: str) -> 'CdrLayout':
        """
        Append a builtin_interfaces/Time: fields ``NAME_sec`` (int32) and ``NAME_nanosec``.

        :param name: the prefix of the two fields.
        """
        return self.int32(f'{name}_sec').uint32(f'{name}_nanosec')

    def sequence_length(self, length: int) -> 'CdrLayout':
        """
        Append the constant length of a sequence whose elements the layout appends next.

        :param length: the number of elements.
        """
        self._align(4)
        self._template.extend(length.to_bytes(4, 'little'))
        return self

    def string(self, text: str) -> 'CdrLayout':
        """
        Append a constant string: uint32 length (with the terminating NUL), UTF-8 bytes, NUL.

        :param text: the string.
        """
        data = text.encode('utf-8') + b'\x00'
        self._align(4)
        self._template.extend(len(data).to_bytes(4, 'little'))
        self._template.extend(data)
        return self

    @property
    def size(self) -> int:
        """Return the serialized size of one message, bytes."""
        return len(self._template)

    @property
    def padding(self) -> Tuple[int, ...]:
        """Return the positions of the alignment bytes, whose value CDR leaves unspecified."""
        return tuple(self._padding)

    @property
    def field_names(self) -> Tuple[str, ...]:
        """Return the names :meth:`encode` expects."""
        return tuple(name for name, _, _, _ in self._fields)

    def dtype(self) -> numpy.dtype:
        """Return the structured dtype of one serialized message (itemsize = :attr:`size`)."""
        return numpy.dtype({
            'names': [name for name, _, _, _ in self._fields],
            'formats': [kind if count == 1 else (kind, (count,))
                        for _, kind, _, count in self._fields],
            'offsets': [offset for _, _, offset, _ in self._fields],
            'itemsize': self.size,
        })

    def encode(self, count: int, values: Mapping[str, ArrayLike]) -> NDArray[numpy.uint8]:
        """
        Serialize ``count`` messages.

        :param count: the number of messages.
        :param values: every field of the layout: an array with ``count`` rows, or one value
            (broadcast to every message).
        :returns: the messages, shape (count, :attr:`size`), one row per message.
        :raises ValueError: if a field is missing or unknown.
        """
        names = set(self.field_names)
        if set(values) != names:
            raise ValueError(f'fields missing: {sorted(names - set(values))}, unknown: '
                             f'{sorted(set(values) - names)}')
        rows = numpy.empty((count, self.size), dtype=numpy.uint8)
        rows[:] = numpy.frombuffer(bytes(self._template), dtype=numpy.uint8)
        records = rows.view(self.dtype()).reshape(count)
        for name, value in values.items():
            records[name] = value
        return rows


def split_stamps(stamps_ns: ArrayLike) -> Tuple[NDArray[numpy.int64], NDArray[numpy.int64]]:
    """
    Return ``(sec, nanosec)`` of integer-ns stamps, as builtin_interfaces/Time splits them.

    :param stamps_ns: stamps, ns since the epoch, in [0, MAX_STAMP_NS].
    :raises ValueError: for a stamp the message cannot hold (its seconds are int32): refused
        here rather than silently wrapped.
    """
    stamps = numpy.asarray(stamps_ns, dtype=numpy.int64)
    if stamps.size and (stamps.min() < 0 or stamps.max() > MAX_STAMP_NS):
        raise ValueError(f'stamps must lie in [0, {MAX_STAMP_NS}] ns (int32 seconds); got '
                         f'[{stamps.min()}, {stamps.max()}]')
    return numpy.divmod(stamps, NS_PER_S)


def header(layout: CdrLayout, frame_id: str) -> CdrLayout:
    """
    Append a std_msgs/Header with a constant frame: fields ``stamp_sec``, ``stamp_nanosec``.

    :param layout: the layout to extend.
    :param frame_id: the frame.
    """
    return layout.time('stamp').string(frame_id)


def imu_layout(frame_id: str) -> CdrLayout:
    """
    Return the layout of sensor_msgs/Imu.

    :param frame_id: the constant header frame.
    """
    return (header(CdrLayout(), frame_id)
            .float64('orientation', 4).float64('orientation_covariance', 9)
            .float64('angular_velocity', 3).float64('angular_velocity_covariance', 9)
            .float64('linear_acceleration', 3).float64('linear_acceleration_covariance', 9))


def quaternion_stamped_layout(frame_id: str) -> CdrLayout:
    """
    Return the layout of geometry_msgs/QuaternionStamped (``quaternion`` is x, y, z, w).

    :param frame_id: the constant header frame.
    """
    return header(CdrLayout(), frame_id).float64('quaternion', 4)


def pose_stamped_layout(frame_id: str) -> CdrLayout:
    """
    Return the layout of geometry_msgs/PoseStamped.

    :param frame_id: the constant header frame.
    """
    return header(CdrLayout(), frame_id).float64('position', 3).float64('orientation', 4)


def tf_message_layout(parent_frame_id: str, child_frame_id: str) -> CdrLayout:
    """
    Return the layout of a tf2_msgs/TFMessage holding one geometry_msgs/TransformStamped.

    ``translation`` is x, y, z; ``rotation`` is x, y, z, w.

    :param parent_frame_id: the header frame, the transform's parent.
    :param child_frame_id: the frame whose pose in the parent the transform gives.
    """
    return (header(CdrLayout().sequence_length(1), parent_frame_id).string(child_frame_id)
            .float64('translation', 3).float64('rotation', 4))


def magnetic_field_layout(frame_id: str) -> CdrLayout:
    """
    Return the layout of sensor_msgs/MagneticField (``magnetic_field`` is x, y, z, T).

    :param frame_id: the constant header frame.
    """
    return (header(CdrLayout(), frame_id).float64('magnetic_field', 3)
            .float64('magnetic_field_covariance', 9))


def odometry_layout(frame_id: str, child_frame_id: str) -> CdrLayout:
    """
    Return the layout of nav_msgs/Odometry.

    Fields: ``position`` (x, y, z), ``orientation`` (x, y, z, w), ``pose_covariance`` (36),
    ``linear`` and ``angular`` (the twist, x, y, z each), ``twist_covariance`` (36).

    :param frame_id: the constant header frame, the pose's frame.
    :param child_frame_id: the constant child frame, the twist's frame.
    """
    return (header(CdrLayout(), frame_id).string(child_frame_id)
            .float64('position', 3).float64('orientation', 4).float64('pose_covariance', 36)
            .float64('linear', 3).float64('angular', 3).float64('twist_covariance', 36))


def time_reference_layout(frame_id: str, source: str) -> CdrLayout:
    """
    Return the layout of sensor_msgs/TimeReference: fields ``stamp`` and ``time_ref`` (Time).

    :param frame_id: the constant header frame.
    :param source: the constant name of the time reference.
    """
    return header(CdrLayout(), frame_id).time('time_ref').string(source)


def temperature_layout(frame_id: str) -> CdrLayout:
    """
    Return the layout of sensor_msgs/Temperature: fields ``temperature`` (deg C), ``variance``.

    :param frame_id: the constant header frame.
    """
    return header(CdrLayout(), frame_id).float64('temperature').float64('variance')


def clock_layout() -> CdrLayout:
    """Return the layout of rosgraph_msgs/Clock: fields ``clock_sec``, ``clock_nanosec``."""
    return CdrLayout().time('clock')


def string_message(text: str) -> bytes:
    """
    Return one serialized std_msgs/String.

    :param text: the string's data.
    """
    return bytes(CdrLayout().string(text).encode(1, {})[0])
