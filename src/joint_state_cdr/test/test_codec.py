"""The CDR codec against rclpy's own serialization and rosbags' independent CDR serializer."""

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from joint_state_cdr import (CdrError, JointStateDecoder, JointStateEncoder, decode_float64, decode_joint_state,
                             encode_float64, encode_joint_state)

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
ROSBAGS_JS = TYPESTORE.types['sensor_msgs/msg/JointState']
ROSBAGS_HEADER = TYPESTORE.types['std_msgs/msg/Header']
ROSBAGS_TIME = TYPESTORE.types['builtin_interfaces/msg/Time']
# CDR strings end at their NUL; UTF-8 cannot carry lone surrogates.
NAME = st.text(st.characters(blacklist_categories=('Cs',), blacklist_characters='\x00'), max_size=12)
FLOAT = st.floats(allow_nan=True, allow_infinity=True, width=64)


def ros_message(stamp_ns, names, position, velocity, effort, frame_id=''):
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.frame_id = frame_id
    msg.name, msg.position, msg.velocity, msg.effort = list(names), list(position), list(velocity), list(effort)
    return msg


def rosbags_bytes(stamp_ns, names, position, velocity, effort, frame_id='', little_endian=True):
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    msg = ROSBAGS_JS(header=ROSBAGS_HEADER(stamp=ROSBAGS_TIME(sec=sec, nanosec=nanosec), frame_id=frame_id),
                     name=list(names), position=np.asarray(position, dtype=float),
                     velocity=np.asarray(velocity, dtype=float), effort=np.asarray(effort, dtype=float))
    return bytes(TYPESTORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState', little_endian=little_endian))


def assert_same_bits(actual, expected):
    np.testing.assert_array_equal(np.asarray(actual, dtype=float).view(np.uint64),
                                  np.asarray(expected, dtype=float).view(np.uint64))


def assert_matches_rclpy(data, msg):
    """``data`` equals rclpy's serialization of ``msg`` byte for byte where rclpy writes bytes.

    rmw_fastrtps leaves CDR padding uninitialized and sizes its buffer by an upper estimate (the
    tail is unwritten): those bytes are the only ones allowed to differ, and they are 0 in ``data``.
    """
    ref = serialize_message(msg)
    assert len(ref) >= len(data)
    differ = [i for i in range(len(data)) if data[i] != ref[i]]
    assert all(data[i] == 0 for i in differ), differ
    back = deserialize_message(data, JointState)
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == (msg.header.stamp.sec, msg.header.stamp.nanosec)
    assert back.header.frame_id == msg.header.frame_id and list(back.name) == list(msg.name)
    for field in ('position', 'velocity', 'effort'):
        assert_same_bits(getattr(back, field), getattr(msg, field))


def assert_decoded(decoded, stamp_ns, names, position, velocity, effort, frame_id=''):
    assert decoded.stamp_ns == stamp_ns and decoded.frame_id == frame_id and decoded.name == list(names)
    for field, expected in (('position', position), ('velocity', velocity), ('effort', effort)):
        array = getattr(decoded, field)
        assert array.dtype == np.float64 and array.shape == (len(expected),)
        assert_same_bits(array, expected)


@pytest.mark.parametrize('n', range(13))
def test_bytes_equal_rclpy_and_rosbags_and_round_trip(n):
    names = [f'joint_{i}' for i in range(n)]
    position, velocity, effort = np.linspace(-1, 1, n), np.arange(n) * 0.25, np.full(n, 1e-300)
    stamp = 1_734_000_123_456_789_012 % (2 ** 31 * 1_000_000_000)
    for v, e in ((velocity, effort), ([], []), (velocity, [])):
        data = encode_joint_state(stamp, names, position, v, e, frame_id='base')
        assert data == rosbags_bytes(stamp, names, position, v, e, 'base')
        assert_matches_rclpy(data, ros_message(stamp, names, position, v, e, 'base'))
        assert_decoded(decode_joint_state(data), stamp, names, position, v, e, 'base')
        assert_decoded(decode_joint_state(serialize_message(ros_message(stamp, names, position, v, e, 'base'))),
                       stamp, names, position, v, e, 'base')


def test_empty_and_non_ascii_names():
    names = ['', 'épaule', '肘', '🤖 wrist', 'a' * 33, '']
    q = np.arange(6.0)
    data = encode_joint_state(5, names, q, q, frame_id='Bâse')
    assert data == rosbags_bytes(5, names, q, q, [], 'Bâse')
    assert_matches_rclpy(data, ros_message(5, names, q, q, [], 'Bâse'))
    assert_decoded(decode_joint_state(data), 5, names, q, q, [], 'Bâse')


@settings(max_examples=150, deadline=None)
@given(names=st.lists(NAME, max_size=8), frame_id=NAME, data=st.data(),
       stamp=st.integers(-2 ** 31 * 1_000_000_000, (2 ** 31 - 1) * 1_000_000_000 + 999_999_999))
def test_hypothesis_values_and_names(names, frame_id, data, stamp):
    n = len(names)
    arrays = [data.draw(st.one_of(st.just([]), st.lists(FLOAT, min_size=n, max_size=n))) for _ in range(3)]
    encoded = encode_joint_state(stamp, names, *arrays, frame_id=frame_id)
    assert encoded == rosbags_bytes(stamp, names, *arrays, frame_id)
    assert_matches_rclpy(encoded, ros_message(stamp, names, *arrays, frame_id))
    assert_decoded(decode_joint_state(encoded), stamp, names, *arrays, frame_id)
    big = rosbags_bytes(stamp, names, *arrays, frame_id, little_endian=False)
    assert_decoded(decode_joint_state(big), stamp, names, *arrays, frame_id)


def test_big_endian_decode():
    names, q = ['a', 'bb', 'ccc'], [1.5, -2.0, math.pi]
    data = rosbags_bytes(7_000_000_001, names, q, [], q, 'f', little_endian=False)
    assert data[:2] == b'\x00\x00'
    assert_decoded(decode_joint_state(data), 7_000_000_001, names, q, [], q, 'f')
    assert decode_float64(b'\x00\x00\x00\x00' + struct.pack('>d', -0.25)) == -0.25


def test_encoder_reuses_names_until_they_change():
    encoder = JointStateEncoder(['a', 'b'])
    decoder = JointStateDecoder()
    for k, names in enumerate([['a', 'b'], ['a', 'b'], ['x', 'y'], ['x', 'y', 'z'], ['x', 'y', 'z'], []]):
        q = np.arange(len(names), dtype=float) + k
        data = encoder.encode(k, position=q, names=names)
        assert encoder.names == names
        assert data == encode_joint_state(k, names, q)
        assert_decoded(decoder.decode(data), k, names, q, [], [])
    # Same name bytes, other frame_id (and back): the decoder's cache must not mix them up.
    for frame_id in ('', 'x', ''):
        assert decoder.decode(encode_joint_state(1, ['n'], [1.0], frame_id=frame_id)).frame_id == frame_id
    assert decoder.decode(rosbags_bytes(2, ['n'], [1.0], [], [], little_endian=False)).position.tolist() == [1.0]


MESSAGE = st.tuples(st.integers(0, 10 ** 12), st.lists(st.sampled_from(['a', 'bb', 'joint_1']), max_size=3),
                    st.lists(st.just(1.5), max_size=3), st.lists(st.just(-2.0), max_size=3), st.booleans())


@settings(max_examples=100, deadline=None)
@given(st.lists(MESSAGE, max_size=12))
def test_a_stream_decoder_equals_the_one_shot_decoder_on_any_sequence(messages):
    """The decoder's layout cache never carries over a part of an earlier message."""
    decoder = JointStateDecoder()
    for stamp, names, position, velocity, big in messages:
        data = rosbags_bytes(stamp, names, position, velocity, [], little_endian=not big)
        assert_decoded(decoder.decode(data), stamp, names, position, velocity, [])
        with pytest.raises(CdrError):
            decoder.decode(data[:-1])


def test_decoded_arrays_are_writable_copies():
    data = encode_joint_state(0, ['a'], [1.0], [2.0])
    decoded = decode_joint_state(data)
    decoded.velocity[0] = 5.0
    assert decode_joint_state(data).velocity.tolist() == [2.0]


def test_float64():
    for value in (0.0, -1.5, 1e-300, math.inf, 2 * math.pi / 5):
        data = encode_float64(value)
        assert data == serialize_message(Float64(data=value))
        assert decode_float64(data) == value
        assert deserialize_message(data, Float64).data == value
    assert math.isnan(decode_float64(encode_float64(math.nan)))


def test_every_truncation_raises_a_clear_error():
    data = encode_joint_state(3, ['shoulder', 'elbow'], [1.0, 2.0], [3.0, 4.0], [5.0, 6.0], frame_id='base')
    for end in range(len(data)):
        with pytest.raises(CdrError, match=r'^JointState: '):
            decode_joint_state(data[:end])
    for end in range(12):
        with pytest.raises(CdrError, match=r'^Float64: '):
            decode_float64(encode_float64(1.0)[:end])


def test_malformed_bytes_raise_value_errors():
    good = bytearray(encode_joint_state(3, ['a'], [1.0]))
    named = encode_joint_state(0, ['ab'])
    cases = {
        'not plain CDR': b'\x00\x07\x00\x00' + bytes(good[4:]),         # XCDR2
        'not NUL-terminated': good[:16] + b'\x02' + good[17:],          # frame_id's NUL replaced
        'not UTF-8': named[:28] + b'\xff\xfe\x00' + named[31:],         # name[0] = b'\xff\xfe'
        'length 0': good[:12] + b'\x00\x00\x00\x00' + good[16:],
        'truncated in name': good[:20] + b'\xff\xff\xff\x7f' + good[24:],  # a garbage name count
        'nanosec': good[:8] + struct.pack('<I', 1_000_000_000) + good[12:],
    }
    for what, data in cases.items():
        with pytest.raises(ValueError, match=what):
            decode_joint_state(bytes(data))
    with pytest.raises(ValueError, match='does not fit'):
        encode_joint_state(2 ** 31 * 1_000_000_000, [])


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=200), st.booleans())
def test_garbage_decodes_or_raises_cdr_error(junk, with_header):
    data = (b'\x00\x01\x00\x00' + junk) if with_header else junk
    for decode in (decode_joint_state, decode_float64):
        try:
            decode(data)
        except CdrError as exc:
            assert str(exc)
