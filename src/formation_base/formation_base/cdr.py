"""A fast CDR codec for the messages every control period carries.

rclpy converts a message between its Python object and CDR bytes field by field, through
C and back into the generated classes, and for a ``nav_msgs/Odometry`` that is a cost of
its own in every node that takes one: measured here 80-108 us to deserialize one and 15
us to serialize it, against 35 and 12 us with this module (docs/design.md, A codec of
its own). It reads and writes the CDR bytes of ``Odometry``, ``TwistStamped`` and
``Vector3Stamped`` with ``struct`` and builds the same message objects rclpy would:
``decode(serialize_message(m))`` equals ``deserialize_message`` of the same bytes, and
``encode(m)`` is ``serialize_message(m)`` byte for byte, except that the alignment
padding, which rclpy leaves uninitialised, is zero.

The layout is little-endian plain CDR (encapsulation ``CDR_LE``, what rmw_fastrtps_cpp
writes): each primitive aligned to its own size, counted from the end of the 4-byte
encapsulation header; a string is its length with the terminating NUL (uint32), its
UTF-8 bytes and the NUL.

``decode`` returns None for bytes it does not read exactly (another encapsulation, a
wrong length, bad UTF-8, a missing NUL): the caller then hands them to rclpy
(formation_base.in_process.FormationNode does, and drops what rclpy cannot read either).
No rclpy import: only the message classes.
"""
from __future__ import annotations

import struct
from typing import Any, Callable, Dict, Optional, Tuple

import numpy as np
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry

CDR_LE = b'\x00\x01'        # the encapsulation kind; then two bytes of options
HEADER = CDR_LE + b'\x00\x00'
_BODY = len(HEADER)          # alignment counts from here

_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')            # builtin_interfaces/Time: sec, nanosec
_POSE = struct.Struct('<7d')             # position x y z, orientation x y z w
_VECTOR3 = struct.Struct('<3d')
_TWIST = struct.Struct('<6d')            # linear x y z, angular x y z
COVARIANCE_SIZE = 36                     # float64[36], row-major 6x6


class _Reader:
    """Reads CDR fields in order; raises ValueError on anything it does not expect."""
    __slots__ = ('data', 'pos')

    def __init__(self, data: bytes):
        if data[:2] != CDR_LE or len(data) < _BODY:
            raise ValueError('not little-endian plain CDR')
        self.data = data
        self.pos = _BODY

    def _align(self, size: int) -> None:
        self.pos += -(self.pos - _BODY) % size

    def unpack(self, layout: struct.Struct, alignment: int) -> tuple:
        self._align(alignment)
        values = layout.unpack_from(self.data, self.pos)
        self.pos += layout.size
        return values

    def string(self) -> str:
        size, = self.unpack(_U32, 4)          # with the NUL
        end = self.pos + size
        if size == 0 or end > len(self.data) or self.data[end - 1] != 0:
            raise ValueError('bad string')
        text = self.data[self.pos:end - 1].decode('utf-8')
        self.pos = end
        return text

    def doubles(self, count: int) -> np.ndarray:
        self._align(8)      # numpy raises ValueError for a buffer too short
        values = np.frombuffer(self.data, '<f8', count, self.pos).astype(np.float64)
        self.pos += 8 * count
        return values

    def end(self) -> None:
        """Every byte was read (each of these types ends with a double: no tail padding)."""
        if self.pos != len(self.data):
            raise ValueError('wrong length')


class _Writer:
    """Writes CDR fields in order, padding with zero bytes."""
    __slots__ = ('out',)

    def __init__(self):
        self.out = bytearray(HEADER)

    def _align(self, size: int) -> None:
        self.out += bytes(-(len(self.out) - _BODY) % size)

    def pack(self, layout: struct.Struct, alignment: int, *values) -> None:
        self._align(alignment)
        self.out += layout.pack(*values)

    def string(self, text: str) -> None:
        raw = text.encode('utf-8').split(b'\x00', 1)[0]   # a C string, as rclpy writes it
        self.pack(_U32, 4, len(raw) + 1)
        self.out += raw
        self.out += b'\x00'

    def doubles(self, values) -> None:
        self._align(8)
        self.out += np.asarray(values, '<f8').tobytes()


def _read_header(reader: _Reader, header) -> None:
    """std_msgs/Header into ``header`` (a message's own)."""
    header.stamp.sec, header.stamp.nanosec = reader.unpack(_STAMP, 4)
    header.frame_id = reader.string()


def _write_header(writer: _Writer, header) -> None:
    writer.pack(_STAMP, 4, header.stamp.sec, header.stamp.nanosec)
    writer.string(header.frame_id)


def _read_twist(reader: _Reader, twist) -> None:
    """geometry_msgs/Twist into ``twist`` (a message's own)."""
    v, w = twist.linear, twist.angular
    v.x, v.y, v.z, w.x, w.y, w.z = reader.unpack(_TWIST, 8)


def _write_twist(writer: _Writer, twist) -> None:
    v, w = twist.linear, twist.angular
    writer.pack(_TWIST, 8, v.x, v.y, v.z, w.x, w.y, w.z)


def _decode_odometry(reader: _Reader) -> Odometry:
    msg = Odometry()
    _read_header(reader, msg.header)
    msg.child_frame_id = reader.string()
    pose = msg.pose.pose
    (pose.position.x, pose.position.y, pose.position.z, pose.orientation.x,
     pose.orientation.y, pose.orientation.z, pose.orientation.w) = reader.unpack(_POSE, 8)
    msg.pose.covariance = reader.doubles(COVARIANCE_SIZE)
    _read_twist(reader, msg.twist.twist)
    msg.twist.covariance = reader.doubles(COVARIANCE_SIZE)
    return msg


def _encode_odometry(writer: _Writer, msg: Odometry) -> None:
    _write_header(writer, msg.header)
    writer.string(msg.child_frame_id)
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    writer.pack(_POSE, 8, p.x, p.y, p.z, q.x, q.y, q.z, q.w)
    writer.doubles(msg.pose.covariance)
    _write_twist(writer, msg.twist.twist)
    writer.doubles(msg.twist.covariance)


def _decode_twist_stamped(reader: _Reader) -> TwistStamped:
    msg = TwistStamped()
    _read_header(reader, msg.header)
    _read_twist(reader, msg.twist)
    return msg


def _encode_twist_stamped(writer: _Writer, msg: TwistStamped) -> None:
    _write_header(writer, msg.header)
    _write_twist(writer, msg.twist)


def _decode_vector3_stamped(reader: _Reader) -> Vector3Stamped:
    msg = Vector3Stamped()
    _read_header(reader, msg.header)
    msg.vector.x, msg.vector.y, msg.vector.z = reader.unpack(_VECTOR3, 8)
    return msg


def _encode_vector3_stamped(writer: _Writer, msg: Vector3Stamped) -> None:
    _write_header(writer, msg.header)
    writer.pack(_VECTOR3, 8, msg.vector.x, msg.vector.y, msg.vector.z)


_CODECS: Dict[type, Tuple[Callable[[_Reader], Any], Callable[[_Writer, Any], None]]] = {
    Odometry: (_decode_odometry, _encode_odometry),
    TwistStamped: (_decode_twist_stamped, _encode_twist_stamped),
    Vector3Stamped: (_decode_vector3_stamped, _encode_vector3_stamped),
}

def has_codec(msg_type: type) -> bool:
    """True for the types this module reads and writes."""
    return msg_type in _CODECS


def decode(data: bytes, msg_type: type) -> Optional[Any]:
    """The ``msg_type`` message of CDR ``data``, or None if they are not read exactly."""
    try:
        reader = _Reader(data)
        msg = _CODECS[msg_type][0](reader)
        reader.end()
    except (ValueError, struct.error, UnicodeDecodeError):
        return None
    return msg


def encode(msg: Any) -> bytes:
    """The CDR bytes of ``msg`` (of a type ``has_codec`` knows), padding zeroed."""
    writer = _Writer()
    _CODECS[type(msg)][1](writer, msg)
    return bytes(writer.out)

