"""formation_base.cdr against rclpy's own serialization, on random messages."""
import math
import struct

import pytest
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from hypothesis import given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message

from formation_base import cdr

FINITE = st.floats(allow_nan=False, allow_infinity=True, width=64)
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, width=64)
FRAME = st.text(st.characters(blacklist_categories=('Cs',)), max_size=40)   # NUL too


def _header(draw, msg):
    """A random std_msgs/Header into ``msg``: any int32 / uint32 stamp, any frame id."""
    stamp = msg.header.stamp
    stamp.sec = draw(st.integers(-2**31, 2**31 - 1))
    stamp.nanosec = draw(st.integers(0, 2**32 - 1))
    msg.header.frame_id = draw(FRAME)


def _values(draw, value, count):
    return draw(st.lists(value, min_size=count, max_size=count))


@st.composite
def odometries(draw, value=FINITE):
    msg = Odometry()
    _header(draw, msg)
    msg.child_frame_id = draw(FRAME)
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z, q.x, q.y, q.z, q.w = _values(draw, value, 7)
    msg.pose.covariance = _values(draw, value, 36)
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    v.x, v.y, v.z, w.x, w.y, w.z = _values(draw, value, 6)
    msg.twist.covariance = _values(draw, value, 36)
    return msg


@st.composite
def twists(draw, value=FINITE):
    msg = TwistStamped()
    _header(draw, msg)
    v, w = msg.twist.linear, msg.twist.angular
    v.x, v.y, v.z, w.x, w.y, w.z = _values(draw, value, 6)
    return msg


@st.composite
def vectors(draw, value=FINITE):
    msg = Vector3Stamped()
    _header(draw, msg)
    msg.vector.x, msg.vector.y, msg.vector.z = _values(draw, value, 3)
    return msg


MESSAGES = st.one_of(odometries(), twists(), vectors())
MESSAGES_WITH_NAN = st.one_of(odometries(ANY_FLOAT), twists(ANY_FLOAT), vectors(ANY_FLOAT))


@settings(max_examples=300, deadline=None)
@given(MESSAGES)
def test_decoding_rclpys_bytes_gives_rclpys_message(msg):
    data = serialize_message(msg)
    decoded = cdr.decode(data, type(msg))
    assert decoded == deserialize_message(data, type(msg))   # == msg up to a NUL in a string
    assert type(decoded) is type(msg)


@settings(max_examples=300, deadline=None)
@given(MESSAGES)
def test_encoding_gives_rclpys_bytes_with_the_padding_zeroed(msg):
    ours, theirs = cdr.encode(msg), serialize_message(msg)
    assert len(ours) == len(theirs)
    assert deserialize_message(ours, type(msg)) == deserialize_message(theirs, type(msg))
    # rclpy leaves the alignment padding uninitialised: only there may the bytes differ,
    # and there ours are zero
    assert all(a == b or a == 0 for a, b in zip(ours, theirs))


@settings(max_examples=200, deadline=None)
@given(MESSAGES_WITH_NAN)
def test_nan_and_infinity_pass_through_bit_for_bit(msg):
    data = serialize_message(msg)
    assert cdr.encode(cdr.decode(data, type(msg))) == cdr.encode(
        deserialize_message(data, type(msg)))


def test_a_string_ends_at_its_first_nul_as_rclpy_writes_it():
    msg = TwistStamped()
    msg.header.frame_id = 'ab\x00cd'
    ours, theirs = cdr.encode(msg), serialize_message(msg)
    assert len(ours) == len(theirs) and all(a == b or a == 0 for a, b in zip(ours, theirs))
    assert cdr.decode(cdr.encode(msg), TwistStamped).header.frame_id == 'ab'


def test_the_padding_is_zero_where_rclpy_aligns():
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = 'map', 'r1/base_link'
    data = cdr.encode(msg)
    # body: stamp 8, frame_id 4 + 4 ('map' and NUL), child 4 + 13 -> 33, aligned to 40
    assert data[4 + 33:4 + 40] == bytes(7)
    assert struct.unpack_from('<I', data, 4 + 8) == (4,)
    assert len(data) == len(serialize_message(msg))


@settings(max_examples=200, deadline=None)
@given(MESSAGES, st.data())
def test_cut_short_bytes_are_left_to_rclpy(msg, data):
    full = serialize_message(msg)
    cut = data.draw(st.integers(0, len(full) - 4))   # what stays is not a whole message
    assert cdr.decode(full[:cut], type(msg)) is None


@pytest.mark.parametrize('bad', [
    b'\x00\x00\x00\x00' + bytes(60),      # big-endian CDR: not read here
    b'\x00\x01\x00\x00' + bytes(3),       # too short for a stamp
    b'',
])
def test_bytes_it_does_not_read_give_none(bad):
    assert cdr.decode(bad, TwistStamped) is None


def test_a_string_without_its_nul_or_not_utf8_gives_none():
    msg = TwistStamped()
    msg.header.frame_id = 'abc'
    data = bytearray(cdr.encode(msg))
    assert cdr.decode(bytes(data), TwistStamped) == msg
    no_nul = bytearray(data)
    no_nul[4 + 8 + 4 + 3] = ord('x')
    assert cdr.decode(bytes(no_nul), TwistStamped) is None
    not_utf8 = bytearray(data)
    not_utf8[4 + 8 + 4] = 0xff
    assert cdr.decode(bytes(not_utf8), TwistStamped) is None


def test_extra_bytes_beyond_the_last_word_give_none():
    data = cdr.encode(Vector3Stamped())
    assert cdr.decode(data, Vector3Stamped) == Vector3Stamped()
    assert cdr.decode(data + bytes(8), Vector3Stamped) is None


def test_the_decoded_covariance_is_a_writable_array_of_its_own():
    msg = Odometry()
    msg.pose.covariance[0] = 2.5
    decoded = cdr.decode(serialize_message(msg), Odometry)
    decoded.pose.covariance[1] = 1.0            # rclpy's arrays are writable too
    assert decoded.pose.covariance[0] == 2.5 and math.isclose(decoded.pose.covariance[1], 1.0)


def test_only_the_types_it_knows():
    assert cdr.has_codec(Odometry) and cdr.has_codec(TwistStamped)
    assert not cdr.has_codec(object)
